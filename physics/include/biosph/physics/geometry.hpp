#pragma once
// Geometry helpers for setting up a case: fill a box with particles on a lattice, put layers of
// dummy wall particles around or under a region (moving walls get a velocity), then write the
// particles into a ParticleBuffer.

#include "biosph/kernels/fields.hpp"
#include "biosph/kernels/particle_buffer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace biosph::physics {

/// Which sides of a region get walls: lower[a], upper[a] per axis.
template <int Dim>
struct Sides {
  std::array<bool, Dim> lower{}, upper{};
};

template <kernels::Real T, int Dim>
class ParticleSet {
 public:
  using Vec = std::array<T, Dim>;

  /// Lattice particles at lower + (i + 1/2) dx inside [lower, upper), of density rho and mass
  /// rho dx^Dim, with velocity v and field::Flags bits `flags` (e.g. flag::prescribed for a
  /// clamped root). Boxes whose faces are multiples of dx share one lattice and tile without
  /// seam (the case loader puts faces there: docs/case-file.md, "The lattice").
  void add_box(const Vec& lower, const Vec& upper, T dx, kernels::Phase phase, T rho,
               const Vec& v = {}, std::uint8_t flags = 0) {
    check(lower, upper, dx, "add_box");
    std::array<long, Dim> n{};
    for (int a = 0; a < Dim; ++a)
      n[a] = std::lround(double(upper[a] - lower[a]) / double(dx));
    for_each_lattice_point(lower, n, dx, [&](const Vec& x) { push(x, v, phase, rho, dx, flags); });
  }

  /// One particle at x, of density rho and mass rho dx^Dim (a body made point by point).
  void add_point(const Vec& x, kernels::Phase phase, T rho, T dx, const Vec& v = {},
                 std::uint8_t flags = 0) {
    push(x, v, phase, rho, dx, flags);
  }

  /// Lattice particles inside the half-ellipsoid sum_a ((x_a - c_a) / s_a)^2 <= 1 with
  /// x_axis >= c_axis: a dome on a base plane through the centre c (a biofilm colony on a
  /// wall). Points sit at c + (i + 1/2) dx on every axis, so the base layer is dx/2 above the
  /// plane and the dome is symmetric about c.
  void add_half_ellipsoid(const Vec& centre, const Vec& semi_axes, int axis, T dx,
                          kernels::Phase phase, T rho, const Vec& v = {}, std::uint8_t flags = 0) {
    if (!(dx > T(0)))
      throw std::invalid_argument("add_half_ellipsoid: spacing dx must be > 0");
    if (axis < 0 || axis >= Dim)
      throw std::invalid_argument("add_half_ellipsoid: axis " + std::to_string(axis) +
                                  " is not an axis");
    Vec lo;
    std::array<long, Dim> n{};
    for (int a = 0; a < Dim; ++a) {
      if (!(semi_axes[a] > T(0)))
        throw std::invalid_argument("add_half_ellipsoid: semi-axes must be > 0");
      const long half = long(std::ceil(double(semi_axes[a]) / double(dx)));
      n[a] = a == axis ? half : 2 * half;
      lo[a] = centre[a] - (a == axis ? T(0) : T(half) * dx);
    }
    for_each_lattice_point(lo, n, dx, [&](const Vec& x) {
      double r = 0;
      for (int a = 0; a < Dim; ++a) {
        const double q = double(x[a] - centre[a]) / double(semi_axes[a]);
        r += q * q;
      }
      if (r <= 1.0)
        push(x, v, phase, rho, dx, flags);
    });
  }

  /// `layers` layers of wall particles (spacing dx) outside the region [lower, upper] on the
  /// chosen sides: on a walled axis they extend `layers dx` beyond the region, corners included
  /// where two walled sides meet; along an axis without walls they span the region only (e.g.
  /// a periodic axis). v_s is the wall's velocity (a moving plate).
  void add_walls(const Vec& lower, const Vec& upper, T dx, int layers, const Sides<Dim>& sides,
                 T rho, const Vec& wall_velocity = {}) {
    check(lower, upper, dx, "add_walls");
    if (layers < 1)
      throw std::invalid_argument("add_walls: need at least one layer, got " +
                                  std::to_string(layers));
    Vec lo = lower, hi = upper;
    std::array<long, Dim> n{};
    for (int a = 0; a < Dim; ++a) {
      if (sides.lower[a])
        lo[a] -= T(layers) * dx;
      if (sides.upper[a])
        hi[a] += T(layers) * dx;
      n[a] = std::lround(double(hi[a] - lo[a]) / double(dx));
    }
    for_each_lattice_point(lo, n, dx, [&](const Vec& x) {
      bool outside = false;
      for (int a = 0; a < Dim; ++a)
        outside =
            outside || (sides.lower[a] && x[a] < lower[a]) || (sides.upper[a] && x[a] > upper[a]);
      if (outside)
        push(x, wall_velocity, kernels::Phase::wall, rho, dx, 0);
    });
  }

  /// Removes the particles from index `from` on whose position satisfies pred (a fluid carved
  /// out where a solid body lies); earlier particles keep their indices. Returns how many went.
  template <class Pred>
  std::size_t remove_if(Pred&& pred, std::size_t from = 0) {
    std::size_t kept = from;
    for (std::size_t i = from; i < x_.size(); ++i) {
      if (pred(x_[i]))
        continue;
      x_[kept] = x_[i];
      v_[kept] = v_[i];
      phase_[kept] = phase_[i];
      flags_[kept] = flags_[i];
      rho_[kept] = rho_[i];
      mass_[kept] = mass_[i];
      ++kept;
    }
    const std::size_t removed = x_.size() - kept;
    x_.resize(kept);
    v_.resize(kept);
    phase_.resize(kept);
    flags_.resize(kept);
    rho_.resize(kept);
    mass_.resize(kept);
    return removed;
  }

  /// How many of the particles with index in [from, to) have a position satisfying pred.
  template <class Pred>
  std::size_t count_if(Pred&& pred, std::size_t from, std::size_t to) const {
    std::size_t n = 0;
    for (std::size_t i = from; i < std::min(to, x_.size()); ++i)
      n += pred(x_[i]) ? 1 : 0;
    return n;
  }

  std::size_t size() const { return x_.size(); }
  std::size_t count(kernels::Phase p) const {
    std::size_t c = 0;
    for (auto q : phase_)
      c += q == p;
    return c;
  }

  /// Replaces the buffer's particles with this set (stable ids 0..n-1 in insertion order). Fields
  /// that start from others take their start values (ParticleBuffer::start_fields): the set is
  /// the reference configuration of a total-Lagrangian solid (X = x, F = I), a wall's mirrored
  /// velocity its own.
  void write(kernels::ParticleBuffer<T, Dim>& buf) const {
    namespace f = kernels::field;
    buf.resize(0); // the new particles start from zero in every field
    buf.resize(size());
    for (std::size_t i = 0; i < size(); ++i) {
      for (int a = 0; a < Dim; ++a) {
        buf.template span<f::Position>(a)[i] = x_[i][a];
        buf.template span<f::Velocity>(a)[i] = v_[i][a];
      }
      buf.template span<f::Mass>()[i] = mass_[i];
      buf.template span<f::Density>()[i] = rho_[i];
      buf.template span<f::PhaseTag>()[i] = std::uint8_t(phase_[i]);
      buf.template span<f::Flags>()[i] = flags_[i];
      buf.template span<f::Id>()[i] = i;
    }
    buf.start_fields();
  }

 private:
  static void check(const Vec& lower, const Vec& upper, T dx, const char* what) {
    if (!(dx > T(0)))
      throw std::invalid_argument(std::string(what) + ": spacing dx must be > 0");
    for (int a = 0; a < Dim; ++a)
      if (!(upper[a] > lower[a]))
        throw std::invalid_argument(std::string(what) + ": empty region along axis " +
                                    std::to_string(a));
  }
  template <class F>
  static void for_each_lattice_point(const Vec& lo, const std::array<long, Dim>& n, T dx, F&& f) {
    std::array<long, Dim> i{};
    long total = 1;
    for (int a = 0; a < Dim; ++a)
      total *= n[a];
    for (long k = 0; k < total; ++k) {
      long rest = k;
      Vec x;
      for (int a = 0; a < Dim; ++a) {
        i[a] = rest % n[a];
        rest /= n[a];
        x[a] = lo[a] + (T(i[a]) + T(0.5)) * dx;
      }
      f(x);
    }
  }
  void push(const Vec& x, const Vec& v, kernels::Phase p, T rho, T dx, std::uint8_t flags) {
    x_.push_back(x);
    flags_.push_back(flags);
    v_.push_back(v);
    phase_.push_back(p);
    rho_.push_back(rho);
    mass_.push_back(rho * T(std::pow(double(dx), Dim)));
  }

  std::vector<Vec> x_, v_;
  std::vector<kernels::Phase> phase_;
  std::vector<std::uint8_t> flags_;
  std::vector<T> rho_, mass_;
};

} // namespace biosph::physics
