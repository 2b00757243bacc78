#pragma once
// The pressure of the fluid at rest under gravity, p_h(x) = rho_f |g| (top - height(x)), and
// the hydrostatic split that subtracts it from every pressure the SPH sums carry.
//
// The split (docs/fsi.md, "The hydrostatic split"): with p = p_h + p', and grad p_h = rho_f g
// exactly, the momentum equation -grad p / rho + g reads -grad p' / rho + g (1 - rho_f / rho).
// The continuum is the same; the discretisation is not. The sums then differentiate only p',
// the part the flow makes, and the known linear part is differentiated exactly. In example 3.1
// p_h is ~3 Pa against a flow load of ~0.03 Pa on a 1 Pa block, so a 1 % error of the SPH
// gradient of p_h on the bent block or across the interface is as large as the load itself.
// Every formula with rho g in it becomes one with (rho - rho_f) g (Eq. 28 and the solid's wall
// stress), and the equations of state store p - f(t) p_h(x), f the body force's ramp.
// Where the fluid has a free surface the split moves the surface condition (the truncated
// kernel holds p' = 0 there, not p = 0), and a solid with a dry side would lose the fluid's
// weight on it (p' = 0 where no fluid is means p = p_h): it suits closed channels with the
// solid immersed all round, and is off by default.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <optional>

namespace biosph::physics {

/// The pressure of the fluid at rest: p(x) = rho |g| (top - height(x)), height along -g.
template <int Dim>
struct HydrostaticField {
  std::array<double, Dim> gravity{}; ///< [m/s^2], not zero
  double rho = 0;                    ///< the fluid's rest density [kg/m^3]
  double top = 0;                    ///< the free surface's (or lid's) height [m]

  /// rho |g| (top - height) = rho (|g| top + g . x), also above top (negative there): the
  /// linear field whose gradient is rho g everywhere.
  template <class Position>
  double linear(const Position& x) const {
    double p = g() * top;
    for (int a = 0; a < Dim; ++a)
      p += gravity[a] * double(x[a]);
    return rho * p;
  }
  /// The pressure at x: 0 above top.
  template <class Position>
  double at(const Position& x) const {
    return std::max(0.0, linear(x));
  }
  template <class Position>
  double height(const Position& x) const {
    double g_dot_x = 0;
    for (int a = 0; a < Dim; ++a)
      g_dot_x += gravity[a] * double(x[a]);
    return -g_dot_x / g();
  }
  double g() const {
    double g2 = 0;
    for (int a = 0; a < Dim; ++a)
      g2 += gravity[a] * gravity[a];
    return std::sqrt(g2);
  }
};

/// The position of particle i of SoA coordinates x, as an array.
template <class T, std::size_t Dim>
std::array<T, Dim> position_of(const std::array<const T*, Dim>& x, std::size_t i) {
  std::array<T, Dim> r;
  for (std::size_t a = 0; a < Dim; ++a)
    r[a] = x[a][i];
  return r;
}

/// What the hydrostatic split subtracts at one time: f p_h(x), f the body force's ramp
/// fraction; nothing without the split (no field). p_h is linear, so at() is one dot product.
template <int Dim>
class PressureReference {
 public:
  PressureReference() = default;
  PressureReference(const std::optional<HydrostaticField<Dim>>& field, double fraction) {
    if (!field)
      return;
    on_ = true;
    density_ = field->rho;
    offset_ = fraction * field->rho * field->g() * field->top;
    for (int a = 0; a < Dim; ++a) {
      gravity_[a] = fraction * field->gravity[a];
      slope_[a] = field->rho * gravity_[a];
    }
  }
  template <class Position>
  double at(const Position& x) const {
    double p = offset_;
    for (int a = 0; a < Dim; ++a)
      p += slope_[a] * double(x[a]);
    return p;
  }
  /// rho_f, the density whose weight p_h carries; 0 without the split.
  double density() const { return density_; }
  /// The gravity p_h balances, ramped; zero without the split.
  const std::array<double, Dim>& gravity() const { return gravity_; }
  explicit operator bool() const { return on_; }

 private:
  bool on_ = false;
  double density_ = 0, offset_ = 0;
  std::array<double, Dim> gravity_{}, slope_{};
};

} // namespace biosph::physics
