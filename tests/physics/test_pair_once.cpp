// The each-pair-once driver (kernels/pair_once.hpp) on the fluid's continuity and momentum
// passes, against the scalar gather (the reference, which visits every pair from both sides):
// a jittered box of fluid, wall, solid and detached particles, with random densities,
// pressures, masses and velocities, in 2D and 3D, periodic and not, and the chunks cut so
// small that most chunk edges and many batches cross one. Also: the bits on 1 and 2 threads,
// momentum conservation, the chunks recut for a rebuilt cell list, and the stages' choice of
// driver.

#include "biosph/graph/parallel.hpp"
#include "biosph/physics/fluid.hpp"
#include "biosph/physics/interface.hpp"
#include "support/point_sets.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

using namespace biosph;
using namespace biosph::kernels;
namespace bt = biosph::test;

namespace {

template <int Dim>
struct MixedBox {
  using T = double;
  static constexpr T dx = 1;
  SmoothingKernel<T, Dim> kernel = SmoothingKernel<T, Dim>::from_spacing(dx, 1.5);
  physics::FluidParams fluid;
  ParticleBuffer<T, Dim> buf;
  CellList<T, Dim> cells;

  MixedBox(int n, bool periodic)
      : cells(set(n, periodic).grid) {
    bt::fill(buf, set(n, periodic), dx);
    fluid.sound_speed = 10;
    fluid.dynamic_viscosity = 1e-3;
    fluid.interface_solids = true;
    std::mt19937 rng(3);
    std::uniform_real_distribution<T> u(-1, 1);
    std::uniform_int_distribution<int> phase(0, 9);
    for (std::size_t k = 0; k < buf.size(); ++k) {
      const int p = phase(rng); // 6 in 10 fluid, then wall, biofilm, detached
      buf.template span<field::PhaseTag>()[k] = std::uint8_t(p < 6   ? Phase::fluid
                                                             : p < 8 ? Phase::wall
                                                             : p < 9 ? Phase::biofilm
                                                                     : Phase::detached);
      buf.template span<field::Mass>()[k] = 1000 * (1 + T(0.1) * u(rng));
      buf.template span<field::Density>()[k] = 1000 * (1 + T(0.01) * u(rng));
      buf.template span<field::Pressure>()[k] = 100 * u(rng);
      buf.template span<physics::field::InterfaceDensity>()[k] = 1000 * (1 + T(0.01) * u(rng));
      buf.template span<physics::field::InterfacePressure>()[k] = 100 * u(rng);
      buf.template span<field::DensityRate>()[k] = 12345; // left alone where not wanted
      for (int d = 0; d < Dim; ++d) {
        buf.template span<field::Velocity>(d)[k] = u(rng);
        buf.template span<physics::field::MirrorVelocity>(d)[k] = u(rng);
        buf.template span<field::Acceleration>(d)[k] = u(rng); // the momentum pass adds to it
      }
    }
    cells.rebuild(buf);
  }
  static bt::PointSet<T, Dim> set(int n, bool periodic) {
    const SmoothingKernel<T, Dim> w = SmoothingKernel<T, Dim>::from_spacing(dx, 1.5);
    return bt::lattice<T, Dim>(n, dx, w.support() + T(0.2), T(0.6), periodic);
  }

  /// density rate, then acceleration, of every particle
  std::vector<T> outputs() const {
    std::vector<T> out(buf.template span<field::DensityRate>().begin(),
                       buf.template span<field::DensityRate>().end());
    for (int d = 0; d < Dim; ++d)
      out.insert(out.end(), buf.template span<field::Acceleration>(d).begin(),
                 buf.template span<field::Acceleration>(d).end());
    return out;
  }
  /// Both passes: the scalar gather, or each pair once with `runner`.
  std::vector<T> run(Backend backend, const PairOnceRunner<T>& runner = PairOnceRunner<T>()) {
    MixedBox copy = *this;
    const auto continuity = physics::make_view<physics::FluidContinuityView<T, Dim>>(copy.buf);
    const auto momentum = physics::make_view<physics::MomentumView<T, Dim>>(copy.buf);
    if (backend == Backend::scalar) {
      physics::fluid_continuity(copy.cells, kernel, continuity, fluid, backend, all_cells(cells));
      physics::fluid_momentum(copy.cells, kernel, momentum, fluid, backend, all_cells(cells));
    } else {
      physics::fluid_continuity_each_pair_once(copy.cells, kernel, continuity, fluid, runner);
      physics::fluid_momentum_each_pair_once(copy.cells, kernel, momentum, fluid, runner);
    }
    return copy.outputs();
  }
};

/// `chunks` chunks of at least `min_particles` each, on oneTBB.
template <class T>
PairOnceRunner<T> chunked(std::size_t chunks, std::size_t min_particles) {
  PairOnceRunner<T> r(graph::parallel_chunks(1));
  r.scratch->max_chunks = chunks;
  r.scratch->min_chunk_particles = min_particles;
  return r;
}

template <int Dim>
void check_against_gather(int n, bool periodic) {
  MixedBox<Dim> box(n, periodic);
  const auto reference = box.run(Backend::scalar);
  const auto& phase = box.buf.template span<field::PhaseTag>();
  const std::size_t count = box.buf.size();
  double largest = 0;
  for (double v : reference)
    largest = std::max(largest, std::abs(v));
  for (std::size_t chunks : {1, 3, 8, 40}) {
    const auto once = box.run(Backend::simd, chunked<double>(chunks, 16));
    double worst = 0;
    std::size_t changed = 0, touched = 0;
    for (std::size_t i = 0; i < reference.size(); ++i) {
      const std::size_t k = i % count;
      const bool wanted =
          phase[k] == std::uint8_t(Phase::fluid) || phase[k] == std::uint8_t(Phase::detached);
      if (!wanted) { // walls and solids keep their own rate and acceleration, bit for bit
        touched += std::memcmp(&once[i], &reference[i], sizeof(double)) != 0;
        continue;
      }
      worst = std::max(worst, std::abs(once[i] - reference[i]));
      changed +=
          once[i] !=
          (i < count ? 12345.0 : box.buf.template span<field::Acceleration>(int(i / count - 1))[k]);
    }
    // Each sum has 20-90 terms, each within a few ulp: well under 45 ulp (1e-14) of the largest
    // value in all (the differences seen are below one ulp).
    const std::string scene = std::to_string(Dim) + "D " + (periodic ? "periodic" : "walled");
    MESSAGE(scene << ", " << chunks << " chunks: largest difference " << worst / largest
                  << " of the largest value");
    CHECK(worst <= 1e-14 * largest);
    CHECK(touched == 0);
    CHECK(changed > count / 2); // the passes did write the fluid's sums
  }
}

} // namespace

TEST_CASE("each pair once: the fluid's continuity and momentum equal the scalar gather's") {
  check_against_gather<2>(30, true);
  check_against_gather<2>(30, false);
  check_against_gather<3>(11, true);
}

TEST_CASE("each pair once gives the same bits on 1 and 2 threads for a fixed chunk count") {
  MixedBox<2> box(40, true);
  const auto serial = [] {
    PairOnceRunner<double> r; // serial_for
    r.scratch->min_chunk_particles = 100;
    return r;
  }();
  std::vector<double> one, two;
  {
    graph::ThreadLimit limit{1};
    one = box.run(Backend::simd, serial);
  }
  {
    graph::ThreadLimit limit{2};
    two = box.run(Backend::simd, chunked<double>(8, 100));
  }
  REQUIRE(one.size() == two.size());
  CHECK(std::memcmp(one.data(), two.data(), one.size() * sizeof(double)) == 0);
  // and a second pass on the same scratch repeats itself
  const auto runner = chunked<double>(8, 100);
  CHECK(box.run(Backend::simd, runner) == box.run(Backend::simd, runner));
}

TEST_CASE("each pair once conserves the fluid's momentum pair by pair") {
  MixedBox<2> box(30, true);
  auto phase = box.buf.template span<field::PhaseTag>();
  std::fill(phase.begin(), phase.end(), std::uint8_t(Phase::fluid));
  auto a0 = box.buf.template span<field::Acceleration>(0);
  auto a1 = box.buf.template span<field::Acceleration>(1);
  std::fill(a0.begin(), a0.end(), 0.0);
  std::fill(a1.begin(), a1.end(), 0.0);
  const auto out = box.run(Backend::simd, chunked<double>(8, 16));
  const std::size_t n = box.buf.size();
  const auto& m = box.buf.template span<field::Mass>();
  for (int d = 0; d < 2; ++d) {
    double total = 0, scale = 0;
    for (std::size_t i = 0; i < n; ++i) {
      total += m[i] * out[(d + 1) * n + i];
      scale += std::abs(m[i] * out[(d + 1) * n + i]);
    }
    MESSAGE("sum m a along " << d << ": " << total / scale << " of sum m |a|");
    CHECK(std::abs(total) <= 1e-13 * scale);
  }
}

TEST_CASE("each pair once recuts its chunks for a cell list rebuilt in place") {
  MixedBox<2> box(30, true);
  const auto runner = chunked<double>(8, 16);
  const auto largest = [](const std::vector<double>& v) {
    double m = 0;
    for (double x : v)
      m = std::max(m, std::abs(x));
    return m;
  };
  const auto worst = [](const std::vector<double>& a, const std::vector<double>& b) {
    double w = 0;
    for (std::size_t i = 0; i < a.size(); ++i)
      w = std::max(w, std::abs(a[i] - b[i]));
    return w;
  };
  const auto first = box.run(Backend::simd, runner);
  const auto table = runner.scratch->table;
  CHECK(worst(first, box.run(Backend::scalar)) <= 1e-14 * largest(first));
  // The particles move by up to 0.45 dx and the same cell list is rebuilt in place: the same
  // particle count, so the same chunk count, but other cells, ranges and reach.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.45, 0.45);
  for (int d = 0; d < 2; ++d)
    for (double& x : box.buf.template span<field::Position>(d))
      x += u(rng);
  box.cells.rebuild(box.buf);
  REQUIRE(box.cells.table_id() != table);
  const auto moved = box.run(Backend::simd, runner);
  CHECK(runner.scratch->table == box.cells.table_id());
  const auto reference = box.run(Backend::scalar);
  MESSAGE("after the rebuild: largest difference " << worst(moved, reference) / largest(reference)
                                                   << " of the largest value");
  CHECK(worst(moved, reference) <= 1e-14 * largest(reference));
}

TEST_CASE("the fluid's pair stages run each pair once over all cells and the gather over a part") {
  MixedBox<2> box(30, true);
  const auto reference = box.run(Backend::scalar);
  double largest = 0;
  for (double v : reference)
    largest = std::max(largest, std::abs(v));
  // Through the stages: all cells at once (as the pipeline calls a whole stage), or blocks of
  // 7 cells, as a host with its own loop would; either way the sums equal the gather's.
  for (bool whole : {true, false}) {
    MixedBox<2> copy = box;
    const physics::FluidContinuityStage<double, 2> continuity{box.kernel, box.fluid};
    const physics::FluidMomentumStage<double, 2> momentum{box.kernel, box.fluid};
    const auto cv = physics::make_view<physics::FluidContinuityView<double, 2>>(copy.buf);
    const auto mv = physics::make_view<physics::MomentumView<double, 2>>(copy.buf);
    const std::size_t cells = copy.cells.cell_count(), step = whole ? cells : 7;
    for (std::size_t b = 0; b < cells; b += step) {
      const CellBlock block{b, std::min(cells, b + step)};
      continuity(cv, copy.cells, block, physics::StepInfo{});
      momentum(mv, copy.cells, block, physics::StepInfo{});
    }
    const auto out = copy.outputs();
    double worst = 0;
    for (std::size_t i = 0; i < out.size(); ++i)
      worst = std::max(worst, std::abs(out[i] - reference[i]));
    MESSAGE(std::string(whole ? "all cells" : "blocks of 7 cells")
            << ": largest difference " << worst / largest);
    CHECK(worst <= 1e-14 * largest);
    // each pair once ran only for the whole call: its scratch holds chunks only then
    CHECK(momentum.runner.scratch->chunks.empty() == !whole);
  }
}

// The wall extrapolation's and the interface force's SIMD gathers skip the batches that hold
// no fluid particle (contributes_any): the walls' and solids' p_w, v_w, interface flags and
// the solids' accelerations are still the scalar gather's, up to the order of the additions.
TEST_CASE("wall extrapolation and interface force: the SIMD gathers that skip batches without "
          "fluid are the scalar ones") {
  for (const bool periodic : {false, true}) {
    MixedBox<2> box(30, periodic);
    auto sums = [&](Backend backend) {
      MixedBox<2> copy = box;
      const auto wall = physics::make_view<physics::WallView<double, 2>>(copy.buf);
      physics::wall_extrapolation(copy.cells, box.kernel, wall, box.fluid, {0.0, -9.81}, {},
                                  backend, all_cells(copy.cells));
      const auto force = physics::make_view<physics::InterfaceView<double, 2>>(copy.buf);
      physics::interface_force(copy.cells, box.kernel, force, box.fluid, true, backend,
                               all_cells(copy.cells));
      std::vector<double> out;
      auto add = [&](const auto& span) { out.insert(out.end(), span.begin(), span.end()); };
      add(copy.buf.span<field::Pressure>());
      add(copy.buf.span<physics::field::InterfacePressure>());
      for (int d = 0; d < 2; ++d) {
        add(copy.buf.span<physics::field::MirrorVelocity>(d));
        add(copy.buf.span<field::Acceleration>(d));
      }
      for (const std::uint8_t f : copy.buf.span<field::Flags>())
        out.push_back(f);
      return out;
    };
    const auto scalar = sums(Backend::scalar), simd = sums(Backend::simd);
    REQUIRE(scalar.size() == simd.size());
    double largest = 0, worst = 0;
    for (std::size_t i = 0; i < scalar.size(); ++i) {
      largest = std::max(largest, std::abs(scalar[i]));
      worst = std::max(worst, std::abs(simd[i] - scalar[i]));
    }
    CAPTURE(periodic);
    CHECK(largest > 0);
    CHECK(worst <= 1e-14 * largest);
  }
}

// The interface force walks only the solid particles that the wall extrapolation flagged as
// having a fluid neighbour (flag::fluid_interface): the others would add zeros. A square of
// solid 12 particles wide in the mixed box has an inside with no fluid in reach; visiting
// every solid (all flagged) must give the same bits, on both backends.
TEST_CASE("interface force: solids without a fluid neighbour are skipped, with the bits of "
          "visiting every solid") {
  MixedBox<2> box(30, false);
  const auto x = box.buf.span<field::Position>(0), y = box.buf.span<field::Position>(1);
  const double centre = 15.0;
  for (std::size_t k = 0; k < box.buf.size(); ++k)
    if (std::abs(x[k] - centre) < 6 && std::abs(y[k] - centre) < 6)
      box.buf.span<field::PhaseTag>()[k] = std::uint8_t(Phase::biofilm);
  for (const Backend backend : {Backend::scalar, Backend::simd}) {
    MixedBox<2> copy = box;
    const auto wall = physics::make_view<physics::WallView<double, 2>>(copy.buf);
    physics::wall_extrapolation(copy.cells, box.kernel, wall, box.fluid, {0.0, -9.81}, {}, backend,
                                all_cells(copy.cells));
    std::size_t inside = 0, interface = 0;
    for (std::size_t k = 0; k < copy.buf.size(); ++k)
      if (copy.buf.span<field::PhaseTag>()[k] == std::uint8_t(Phase::biofilm))
        ++(copy.buf.span<field::Flags>()[k] & flag::fluid_interface ? interface : inside);
    CAPTURE(inside);
    CAPTURE(interface);
    REQUIRE(inside > 20); // the skip has particles to skip, and the force some to act on
    REQUIRE(interface > 20);
    MixedBox<2> every = copy;
    for (std::size_t k = 0; k < every.buf.size(); ++k)
      if (every.buf.span<field::PhaseTag>()[k] == std::uint8_t(Phase::biofilm))
        every.buf.span<field::Flags>()[k] |= flag::fluid_interface;
    for (MixedBox<2>* b : {&copy, &every}) {
      const auto force = physics::make_view<physics::InterfaceView<double, 2>>(b->buf);
      physics::interface_force(b->cells, box.kernel, force, box.fluid, true, backend,
                               all_cells(b->cells));
    }
    std::size_t differ = 0, moved = 0;
    for (int d = 0; d < 2; ++d)
      for (std::size_t k = 0; k < copy.buf.size(); ++k) {
        const double a = copy.buf.span<field::Acceleration>(d)[k];
        differ += a != every.buf.span<field::Acceleration>(d)[k];
        moved += a != box.buf.span<field::Acceleration>(d)[k];
      }
    CAPTURE(backend == Backend::simd);
    CHECK(differ == 0);
    CHECK(moved > 20); // the force acted
  }
}

namespace {

/// An evaluator E walked `Block` particles a at a time (kernels::pair_block_of).
template <class E, std::size_t Block>
struct Blocked : E {
  static constexpr std::size_t pair_block = Block;
};

/// The fluid's momentum and continuity evaluators over the box's fields, as fluid.cpp makes
/// them.
template <int Dim>
struct BoxEvaluators {
  using T = double;
  physics::FluidMomentum<T, Dim> momentum;
  physics::FluidContinuityRate<T, Dim> continuity;
  explicit BoxEvaluators(MixedBox<Dim>& box) {
    auto& buf = box.buf;
    physics::FluidFacing<T> f;
    f.mass = buf.template span<field::Mass>().data();
    f.density = buf.template span<field::Density>().data();
    f.pressure = buf.template span<field::Pressure>().data();
    f.phase = buf.template span<field::PhaseTag>().data();
    f.interface_density = buf.template span<physics::field::InterfaceDensity>().data();
    f.interface_pressure = buf.template span<physics::field::InterfacePressure>().data();
    f.rest_density = box.fluid.rho0;
    f.solids = true;
    momentum.facing = f;
    continuity.facing = f;
    for (int d = 0; d < Dim; ++d) {
      momentum.mirror_velocity[d] = buf.template span<physics::field::MirrorVelocity>(d).data();
      momentum.acceleration[d] = buf.template span<field::Acceleration>(d).data();
      continuity.velocity[d] = buf.template span<field::Velocity>(d).data();
    }
    momentum.two_mu = T(2 * box.fluid.dynamic_viscosity);
    momentum.eps = T(0.01) * box.kernel.h() * box.kernel.h();
    continuity.mass = f.mass;
    continuity.density_rate = buf.template span<field::DensityRate>().data();
  }
};

/// Runs `eval` on a copy of the box (the scalar gather, or each pair once `Block` at a time)
/// and returns the density rate, then the acceleration, of every particle.
template <std::size_t Block, int Dim, class E>
std::vector<double> run_blocked(const MixedBox<Dim>& box, bool scalar,
                                E BoxEvaluators<Dim>::*which) {
  MixedBox<Dim> copy = box;
  BoxEvaluators<Dim> evals(copy);
  PositionArrays<double, Dim> x;
  for (int d = 0; d < Dim; ++d)
    x[d] = copy.buf.template span<field::Position>(d).data();
  with_shape(box.kernel, [&](const auto& shaped) {
    if (scalar) {
      gather_scalar(copy.cells, x, shaped, evals.*which, all_cells(copy.cells));
    } else {
      PairOnceScratch<double> scratch;
      scratch.min_chunk_particles = 16; // 8 chunks: many groups at a chunk's edge
      const Blocked<E, Block> eval{evals.*which};
      each_pair_once<xsimd::default_arch>(copy.cells, x, shaped, eval, scratch, serial_for,
                                          copy.buf.size());
    }
  });
  return copy.outputs();
}

template <int Dim, class E>
void check_blocks(bool periodic, E BoxEvaluators<Dim>::*which, const char* name) {
  MixedBox<Dim> box(Dim == 2 ? 30 : 11, periodic);
  // groups that the blocks of 4 leave 0, 1, 2 and 3 particles of, and groups of 4 or more
  std::array<std::size_t, 4> rest{};
  std::size_t large = 0;
  for (std::size_t k = 0; k < box.cells.cell_count(); ++k) {
    const auto [first, last] = box.cells.cell_particles(k);
    ++rest[(last - first) % 4];
    large += last - first >= 4;
  }
  for (std::size_t r = 1; r < 4; ++r)
    REQUIRE(rest[r] > 0);
  REQUIRE(large > 0);
  // the pass's own output: the density rate, or the acceleration (which it adds to)
  const std::size_t n = box.buf.size();
  const bool rates = std::is_same_v<E, physics::FluidContinuityRate<double, Dim>>;
  const std::size_t from = rates ? 0 : n, to = rates ? n : (Dim + 1) * n;
  const auto before = box.outputs();
  const auto reference = run_blocked<1>(box, true, which);
  double largest = 0;
  for (std::size_t i = from; i < to; ++i)
    largest = std::max(largest, std::abs(reference[i]));
  const std::array<std::vector<double>, 4> blocked{
      run_blocked<1>(box, false, which), run_blocked<2>(box, false, which),
      run_blocked<3>(box, false, which), run_blocked<4>(box, false, which)};
  for (std::size_t b = 0; b < blocked.size(); ++b) {
    double worst = 0;
    std::size_t changed = 0, disturbed = 0;
    for (std::size_t i = 0; i < reference.size(); ++i) {
      if (i < from || i >= to) { // the other pass's fields are left alone
        disturbed += blocked[b][i] != before[i];
        continue;
      }
      worst = std::max(worst, std::abs(blocked[b][i] - reference[i]));
      changed += blocked[b][i] != before[i];
    }
    const std::string scene = std::string(name) + ", " + std::to_string(Dim) + "D " +
                              (periodic ? "periodic" : "walled") + ", blocks of " +
                              std::to_string(b + 1);
    MESSAGE(scene << ": largest difference " << worst / largest << " of the largest value");
    CHECK(worst <= 1e-14 * largest); // as check_against_gather
    CHECK(changed > (to - from) / 2);
    CHECK(disturbed == 0);
  }
}

} // namespace

// each_pair_once walks `pair_block` particles a of a group together, each taking the lanes
// b > a of their shared batches; a lane counted for the wrong a would double or drop a pair.
TEST_CASE("each pair once: blocks of 1 to 4 particles a give the scalar gather's sums") {
  check_blocks<2>(true, &BoxEvaluators<2>::momentum, "momentum");
  check_blocks<2>(false, &BoxEvaluators<2>::continuity, "continuity");
  check_blocks<3>(true, &BoxEvaluators<3>::momentum, "momentum");
  check_blocks<3>(false, &BoxEvaluators<3>::continuity, "continuity");
}
