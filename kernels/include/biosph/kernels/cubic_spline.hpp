#pragma once
// Cubic spline kernel (Monaghan & Lattanzio 1985), MODEL.md sec. 2:
//   W(q) = sigma_d / h^d * { 1 - 1.5 q^2 + 0.75 q^3   (0 <= q < 1)
//                            0.25 (2 - q)^3           (1 <= q < 2)
//                            0                        (q >= 2) },   q = r / h,
//   sigma_2 = 10 / (7 pi), sigma_3 = 1 / pi; support radius 2h; h = (h/dx) dx, h/dx = 1.5.
// Evaluated from r^2 for a scalar or an xsimd batch. It returns W and F = W'(r) / r, so that
// grad_a W_ab = F r_ab (MODEL.md sec. 1) needs no division by r and is finite at r = 0.

#include "biosph/kernels/simd.hpp"

#include <numbers>
#include <stdexcept>
#include <string>

namespace biosph::kernels {

/// Default smoothing-length ratio h/dx (MODEL.md sec. 2, the paper's sec. 2.2).
inline constexpr double default_h_over_dx = 1.5;

template <class V>
struct KernelValue {
  V w; ///< W(r, h) [1/m^d]
  V f; ///< W'(r) / r [1/m^(d+2)], so grad_a W_ab = f * r_ab
};

template <Real T, int Dim>
class CubicSpline {
  static_assert(Dim == 2 || Dim == 3, "biosph supports 2D and 3D");

 public:
  /// h: smoothing length [m] (> 0).
  explicit CubicSpline(T h)
      : h_(h) {
    if (!(h > T(0)) || !std::isfinite(double(h)))
      throw std::invalid_argument(
          "CubicSpline: smoothing length h must be positive and finite, got " +
          std::to_string(double(h)));
    const double sigma = Dim == 2 ? 10.0 / (7.0 * std::numbers::pi) : 1.0 / std::numbers::pi;
    const double hd = Dim == 2 ? double(h) * h : double(h) * h * h;
    inv_h2_ = T(1.0 / (double(h) * h));
    w_scale_ = T(sigma / hd);
    f_scale_ = T(sigma / (hd * double(h) * h));
  }

  /// The kernel for particle spacing dx and ratio h_over_dx (h = h_over_dx * dx).
  static CubicSpline from_spacing(T dx, T h_over_dx = T(default_h_over_dx)) {
    if (!(h_over_dx >= T(1.0) && h_over_dx <= T(3.0)))
      throw std::invalid_argument("CubicSpline: h/dx must lie in [1, 3], got " +
                                  std::to_string(double(h_over_dx)));
    return CubicSpline(h_over_dx * dx);
  }

  T h() const { return h_; }
  /// Support radius 2h: W and F are exactly zero at and beyond it.
  T support() const { return T(2) * h_; }

  /// W and F at squared distance r2, for a scalar or a batch.
  template <class V>
  KernelValue<V> operator()(const V& r2) const {
    using S = scalar_t<V>;
    const V q2 = r2 * V(inv_h2_);
    // q and 1/q from one reciprocal square root; the floor keeps r = 0 (a particle's own term in
    // the summation density) finite: there W = W(0) and F r_ab = 0.
    const V q2_safe = max(q2, V(S(1e-30)));
    const V q_inv = inverse_sqrt(q2_safe);
    const V q = q2_safe * q_inv;
    const V t = V(S(2)) - q;
    const V w_inner = V(S(1)) + q2 * (V(S(-1.5)) + V(S(0.75)) * q);
    const V w_outer = V(S(0.25)) * t * t * t;
    const V f_inner = V(S(-3)) + V(S(2.25)) * q;   // w'(q)/q on [0, 1)
    const V f_outer = V(S(-0.75)) * t * t * q_inv; // w'(q)/q on [1, 2)
    const auto inner = q2 < V(S(1));
    const auto inside = q2 < V(S(4));
    const V zero(S(0));
    return {select(inner, w_inner, select(inside, w_outer, zero)) * V(w_scale_),
            select(inner, f_inner, select(inside, f_outer, zero)) * V(f_scale_)};
  }

  /// W alone at squared distance r2: one square root instead of the reciprocal square root and
  /// its refinement that F needs (the summation density reads only W).
  template <class V>
  V value_squared(const V& r2) const {
    using S = scalar_t<V>;
    const V q2 = r2 * V(inv_h2_);
    const V q = sqrt(q2);
    const V t = V(S(2)) - q;
    const V w_inner = V(S(1)) + q2 * (V(S(-1.5)) + V(S(0.75)) * q);
    const V w_outer = V(S(0.25)) * t * t * t;
    return select(q2 < V(S(1)), w_inner, select(q2 < V(S(4)), w_outer, V(S(0)))) * V(w_scale_);
  }

  /// W(r) for a scalar distance.
  T value(T r) const { return (*this)(r * r).w; }
  /// dW/dr for a scalar distance.
  T derivative(T r) const { return (*this)(r * r).f * r; }

 private:
  T h_;
  T inv_h2_;
  T w_scale_; // sigma_d / h^d
  T f_scale_; // sigma_d / h^(d+2)
};

} // namespace biosph::kernels
