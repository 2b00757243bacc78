#pragma once
// What every physics model on the integrator shares: the particle spacing and kernel, the
// body force with its ramp, the re-sort skin, and the integrator settings they imply.

#include "biosph/graph/integrator.hpp"
#include "biosph/kernels/smoothing_kernel.hpp"

#include <array>
#include <optional>

namespace biosph::graph {

template <kernels::Real T, int Dim>
struct Discretisation {
  T dx = 0;                                    ///< particle spacing [m]
  T h_over_dx = T(kernels::default_h_over_dx); ///< MODEL.md sec. 2
  /// The cubic spline is the paper's; Wendland C2 does not pair up under compression (a
  /// hydrostatic tank with side walls settles only with it at h = 1.5 dx, docs/fluid.md).
  kernels::KernelShape kernel_shape = kernels::KernelShape::cubic_spline;
  std::array<T, Dim> g{}; ///< gravity + driving force [m/s^2]
  double g_ramp = 0;      ///< ramp g in over this time [s]
  /// rho_f / rho_s: the share of a flux drive's acceleration a solid takes (BodyForce).
  double solid_drive_scale = 1;
  /// zeta [1/s] of a damping acceleration -zeta v on fluid and solid (BodyForce); 0 = none.
  double damping = 0;
  T skin = 0; ///< re-sort distance [m]
  /// The hydrostatic split (physics/hydrostatic_field.hpp): when set, every pressure the sums
  /// carry is p - p_h(x) and the body force is g - (rho_f / rho) g_gravity.
  std::optional<physics::HydrostaticField<Dim>> hydrostatic_split;

  /// The body force every stage that depends on g, its ramp or the split shares.
  physics::BodyForce<T, Dim> body_force() const {
    return {g, g_ramp, hydrostatic_split, solid_drive_scale, T(damping)};
  }

  kernels::SmoothingKernel<T, Dim> kernel() const {
    return kernels::SmoothingKernel<T, Dim>::from_spacing(dx, h_over_dx, kernel_shape);
  }
  /// The cell list's search radius: support 2h plus twice the skin.
  T cutoff() const { return kernel().support() + T(2) * skin; }

  /// Skin and body force; the model adds which state variables it advances.
  typename VelocityVerlet<T, Dim>::Settings base_settings() const {
    typename VelocityVerlet<T, Dim>::Settings s;
    s.skin = skin;
    s.body_force = body_force();
    return s;
  }
};

} // namespace biosph::graph
