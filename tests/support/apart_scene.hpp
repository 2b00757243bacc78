#pragma once
// The "apart" scene of the coupling tests (verification/test_solid.cpp, test_interface.cpp): a
// fluid box on a wall and, far from it, a free pre-stressed solid block. With no pair between
// them, a graph holding both must give what each gives on its own, so these tests compare one
// run of the whole scene with a run of each half, particle by particle (matched by id).

#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/physics/fields.hpp"
#include "biosph/physics/geometry.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>

namespace biosph::test {

/// Writes the scene, or one half of it, into buf: a 0.1 m fluid box on a wall of three layers,
/// and a 0.1 m solid block at (0.5, 0.2). The block's velocity and shear stress follow its own
/// particle count, so they are the same with or without the fluid. Fluid and walls come first,
/// the block after them: in the whole scene its ids are shifted by the fluid half's size.
inline void build_apart_scene(bool fluid, bool solid, double dx,
                              kernels::ParticleBuffer<double, 2>& buf) {
  physics::ParticleSet<double, 2> set;
  if (fluid) {
    set.add_box({0, 0}, {0.1, 0.1}, dx, kernels::Phase::fluid, 1000);
    set.add_walls({0, 0}, {0.1, 0.1}, dx, 3, {{false, true}, {false, false}}, 1000);
  }
  if (solid)
    set.add_box({0.5, 0.2}, {0.6, 0.3}, dx, kernels::Phase::biofilm, 1000);
  set.write(buf);
  namespace field = kernels::field;
  double k = 0;
  for (std::size_t i = 0; i < buf.size(); ++i)
    if (buf.span<field::PhaseTag>()[i] == std::uint8_t(kernels::Phase::biofilm)) {
      buf.span<field::Velocity>(0)[i] = 1e-3 * std::sin(k);
      buf.span<physics::field::Stress>(2)[i] = 50 * std::cos(k);
      k += 1;
    }
}

/// The index of the particle with this id, or buf.size() when there is none.
template <class T, int Dim>
std::size_t index_of_id(kernels::ParticleBuffer<T, Dim>& buf, std::uint64_t id) {
  for (std::size_t i = 0; i < buf.size(); ++i)
    if (buf.template span<kernels::field::Id>()[i] == id)
      return i;
  return buf.size();
}

struct ApartDifference {
  double fluid = 0;       // largest |position| or |velocity| difference over fluid and walls
  double solid = 0;       // the same over the block, and |stress| there
  double solid_speed = 0; // the block's largest |v_y| in the whole run: something to compare
  bool matched = true;    // every particle of the whole scene found in its half
};

/// Compares the whole scene `both` with its halves run alone, particle by particle.
inline ApartDifference compare_apart(kernels::ParticleBuffer<double, 2>& both,
                                     kernels::ParticleBuffer<double, 2>& fluid_only,
                                     kernels::ParticleBuffer<double, 2>& solid_only) {
  namespace field = kernels::field;
  ApartDifference out;
  const std::size_t nf = fluid_only.size();
  for (std::uint64_t id = 0; id < both.size(); ++id) {
    const bool is_fluid = id < nf;
    auto& other = is_fluid ? fluid_only : solid_only;
    const std::size_t i = index_of_id(both, id), j = index_of_id(other, is_fluid ? id : id - nf);
    if (i == both.size() || j == other.size()) {
      out.matched = false;
      continue;
    }
    double& worst = is_fluid ? out.fluid : out.solid;
    for (int d = 0; d < 2; ++d) {
      worst = std::max(
          worst, std::abs(both.span<field::Position>(d)[i] - other.span<field::Position>(d)[j]));
      worst = std::max(
          worst, std::abs(both.span<field::Velocity>(d)[i] - other.span<field::Velocity>(d)[j]));
    }
    if (!is_fluid) {
      for (int c = 0; c < 3; ++c)
        out.solid = std::max(out.solid, std::abs(both.span<physics::field::Stress>(c)[i] -
                                                 other.span<physics::field::Stress>(c)[j]));
      out.solid_speed = std::max(out.solid_speed, std::abs(both.span<field::Velocity>(1)[i]));
    }
  }
  return out;
}

} // namespace biosph::test
