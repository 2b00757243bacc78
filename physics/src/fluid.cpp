// Instantiates the fluid passes of fluid.hpp for float/double, 2D/3D, with the scalar driver
// and the SIMD driver of the build's instruction set (as kernels/src/operators.cpp does).

#include "biosph/physics/fluid.hpp"

#include <xsimd/xsimd.hpp>

namespace biosph::physics {

namespace {
using Arch = xsimd::default_arch;

/// The fluid-facing fields of a view (MODEL.md sec. 7); a view without pressure or interface
/// fields (the continuity pass) leaves those null, since only mass_at() is used there.
template <class View>
auto facing_of(const View& view, const FluidParams& fluid) {
  using T = typename View::real_type;
  FluidFacing<T> f;
  f.mass = view.template get<fld::Mass>();
  f.density = view.template get<fld::Density>();
  f.phase = view.template get<fld::PhaseTag>();
  if constexpr (View::template has<fld::Pressure>())
    f.pressure = view.template get<fld::Pressure>();
  if constexpr (View::template has<fld::InterfacePressure>()) {
    f.interface_density = view.template get<fld::InterfaceDensity>();
    f.interface_pressure = view.template get<fld::InterfacePressure>();
  }
  f.rest_density = fluid.rho0;
  f.solids = fluid.interface_solids;
  return f;
}

template <kernels::Real T, int Dim>
FluidContinuityRate<T, Dim> continuity_of(const FluidContinuityView<T, Dim>& view,
                                          const FluidParams& fluid) {
  FluidContinuityRate<T, Dim> eval;
  eval.velocity = view.template get_all<fld::Velocity>();
  eval.mass = view.template get<fld::Mass>();
  eval.density_rate = view.template get<fld::DensityRate>();
  eval.facing = facing_of(view, fluid);
  return eval;
}

template <kernels::Real T, int Dim>
FluidMomentum<T, Dim> momentum_of(const MomentumView<T, Dim>& view, const FluidParams& fluid,
                                  const kernels::SmoothingKernel<T, Dim>& kernel) {
  fluid.validate();
  return {facing_of(view, fluid), view.template get_all<fld::MirrorVelocity>(),
          view.template get_all<fld::Acceleration>(), T(2 * fluid.dynamic_viscosity),
          T(0.01) * kernel.h() * kernel.h()};
}
} // namespace

template <kernels::Real T, int Dim>
void fluid_continuity(const kernels::CellList<T, Dim>& cells,
                      const kernels::SmoothingKernel<T, Dim>& kernel,
                      const FluidContinuityView<T, Dim>& view, const FluidParams& fluid,
                      kernels::Backend backend, CellBlock block) {
  kernels::run_gather_pass<Arch>(cells, kernel, view, continuity_of(view, fluid), backend, block);
}

template <kernels::Real T, int Dim>
void fluid_continuity_each_pair_once(const kernels::CellList<T, Dim>& cells,
                                     const kernels::SmoothingKernel<T, Dim>& kernel,
                                     const FluidContinuityView<T, Dim>& view,
                                     const FluidParams& fluid,
                                     const kernels::PairOnceRunner<T>& runner) {
  kernels::run_pair_once_pass<Arch>(cells, kernel, view, continuity_of(view, fluid), runner);
}

template <kernels::Real T, int Dim>
void fluid_velocity_gradient(const kernels::CellList<T, Dim>& cells,
                             const kernels::SmoothingKernel<T, Dim>& kernel,
                             const FluidGradientView<T, Dim>& view, kernels::Backend backend,
                             CellBlock block) {
  FluidVelocityGradient<T, Dim> eval;
  eval.velocity = view.template get_all<fld::MirrorVelocity>(); // v for fluid, v_w for walls
  eval.mass = view.template get<fld::Mass>();
  eval.density = view.template get<fld::Density>();
  eval.gradient = view.template get_all<fld::VelocityGradient>();
  eval.phase = view.template get<fld::PhaseTag>();
  kernels::run_gather_pass<Arch>(cells, kernel, view, eval, backend, block);
}

template <kernels::Real T, int Dim>
void fluid_momentum_stress(const kernels::CellList<T, Dim>& cells,
                           const kernels::SmoothingKernel<T, Dim>& kernel,
                           const StressMomentumView<T, Dim>& view, const FluidParams& fluid,
                           kernels::Backend backend, CellBlock block) {
  fluid.validate();
  FluidMomentumStress<T, Dim> eval;
  eval.facing = facing_of(view, fluid);
  eval.mirror_velocity = view.template get_all<fld::MirrorVelocity>();
  for (int c = 0; c < FluidMomentumStress<T, Dim>::in_plane; ++c)
    eval.stress[c] = view.template get<fld::Stress>(c);
  eval.acceleration = view.template get_all<fld::Acceleration>();
  eval.two_mu = T(2 * fluid.dynamic_viscosity);
  eval.eps = T(0.01) * kernel.h() * kernel.h();
  kernels::run_gather_pass<Arch>(cells, kernel, view, eval, backend, block);
}

template <kernels::Real T, int Dim>
void wall_extrapolation(const kernels::CellList<T, Dim>& cells,
                        const kernels::SmoothingKernel<T, Dim>& kernel,
                        const WallView<T, Dim>& view, const FluidParams& fluid,
                        const std::type_identity_t<std::array<T, Dim>>& g,
                        const PressureReference<Dim>& reference, kernels::Backend backend,
                        CellBlock block) {
  fluid.validate();
  const WallSums<T, Dim> eval{view.template get<fld::Density>(),
                              view.template get_all<fld::Velocity>(),
                              view.template get<fld::PhaseTag>(),
                              view.template get<fld::Pressure>(),
                              view.template get<fld::InterfacePressure>(),
                              view.template get<fld::Flags>(),
                              view.template get_all<fld::MirrorVelocity>(),
                              view.template get_all<fld::Acceleration>(),
                              view.template get_all<fld::InterfaceAcceleration>(),
                              g,
                              fluid,
                              view.template get_all<fld::Position>(),
                              reference};
  kernels::run_gather_pass<Arch>(cells, kernel, view, eval, backend, block);
}

template <kernels::Real T, int Dim>
void fluid_momentum(const kernels::CellList<T, Dim>& cells,
                    const kernels::SmoothingKernel<T, Dim>& kernel,
                    const MomentumView<T, Dim>& view, const FluidParams& fluid,
                    kernels::Backend backend, CellBlock block) {
  kernels::run_gather_pass<Arch>(cells, kernel, view, momentum_of(view, fluid, kernel), backend,
                                 block);
}

template <kernels::Real T, int Dim>
void fluid_momentum_each_pair_once(const kernels::CellList<T, Dim>& cells,
                                   const kernels::SmoothingKernel<T, Dim>& kernel,
                                   const MomentumView<T, Dim>& view, const FluidParams& fluid,
                                   const kernels::PairOnceRunner<T>& runner) {
  kernels::run_pair_once_pass<Arch>(cells, kernel, view, momentum_of(view, fluid, kernel), runner);
}

// Explicit instantiations: float/double x 2D/3D.
template void fluid_velocity_gradient(const kernels::CellList<float, 2>&,
                                      const kernels::SmoothingKernel<float, 2>&,
                                      const FluidGradientView<float, 2>&, kernels::Backend,
                                      CellBlock);
template void fluid_momentum_stress(const kernels::CellList<float, 2>&,
                                    const kernels::SmoothingKernel<float, 2>&,
                                    const StressMomentumView<float, 2>&, const FluidParams&,
                                    kernels::Backend, CellBlock);
template void fluid_velocity_gradient(const kernels::CellList<float, 3>&,
                                      const kernels::SmoothingKernel<float, 3>&,
                                      const FluidGradientView<float, 3>&, kernels::Backend,
                                      CellBlock);
template void fluid_momentum_stress(const kernels::CellList<float, 3>&,
                                    const kernels::SmoothingKernel<float, 3>&,
                                    const StressMomentumView<float, 3>&, const FluidParams&,
                                    kernels::Backend, CellBlock);
template void fluid_velocity_gradient(const kernels::CellList<double, 2>&,
                                      const kernels::SmoothingKernel<double, 2>&,
                                      const FluidGradientView<double, 2>&, kernels::Backend,
                                      CellBlock);
template void fluid_momentum_stress(const kernels::CellList<double, 2>&,
                                    const kernels::SmoothingKernel<double, 2>&,
                                    const StressMomentumView<double, 2>&, const FluidParams&,
                                    kernels::Backend, CellBlock);
template void fluid_velocity_gradient(const kernels::CellList<double, 3>&,
                                      const kernels::SmoothingKernel<double, 3>&,
                                      const FluidGradientView<double, 3>&, kernels::Backend,
                                      CellBlock);
template void fluid_momentum_stress(const kernels::CellList<double, 3>&,
                                    const kernels::SmoothingKernel<double, 3>&,
                                    const StressMomentumView<double, 3>&, const FluidParams&,
                                    kernels::Backend, CellBlock);
template void fluid_continuity(const kernels::CellList<float, 2>&,
                               const kernels::SmoothingKernel<float, 2>&,
                               const FluidContinuityView<float, 2>&, const FluidParams&,
                               kernels::Backend, CellBlock);
template void fluid_continuity(const kernels::CellList<float, 3>&,
                               const kernels::SmoothingKernel<float, 3>&,
                               const FluidContinuityView<float, 3>&, const FluidParams&,
                               kernels::Backend, CellBlock);
template void fluid_continuity(const kernels::CellList<double, 2>&,
                               const kernels::SmoothingKernel<double, 2>&,
                               const FluidContinuityView<double, 2>&, const FluidParams&,
                               kernels::Backend, CellBlock);
template void fluid_continuity(const kernels::CellList<double, 3>&,
                               const kernels::SmoothingKernel<double, 3>&,
                               const FluidContinuityView<double, 3>&, const FluidParams&,
                               kernels::Backend, CellBlock);
template void wall_extrapolation(const kernels::CellList<float, 2>&,
                                 const kernels::SmoothingKernel<float, 2>&,
                                 const WallView<float, 2>&, const FluidParams&,
                                 const std::array<float, 2>&, const PressureReference<2>&,
                                 kernels::Backend, CellBlock);
template void fluid_momentum(const kernels::CellList<float, 2>&,
                             const kernels::SmoothingKernel<float, 2>&,
                             const MomentumView<float, 2>&, const FluidParams&, kernels::Backend,
                             CellBlock);
template void wall_extrapolation(const kernels::CellList<float, 3>&,
                                 const kernels::SmoothingKernel<float, 3>&,
                                 const WallView<float, 3>&, const FluidParams&,
                                 const std::array<float, 3>&, const PressureReference<3>&,
                                 kernels::Backend, CellBlock);
template void fluid_momentum(const kernels::CellList<float, 3>&,
                             const kernels::SmoothingKernel<float, 3>&,
                             const MomentumView<float, 3>&, const FluidParams&, kernels::Backend,
                             CellBlock);
template void wall_extrapolation(const kernels::CellList<double, 2>&,
                                 const kernels::SmoothingKernel<double, 2>&,
                                 const WallView<double, 2>&, const FluidParams&,
                                 const std::array<double, 2>&, const PressureReference<2>&,
                                 kernels::Backend, CellBlock);
template void fluid_momentum(const kernels::CellList<double, 2>&,
                             const kernels::SmoothingKernel<double, 2>&,
                             const MomentumView<double, 2>&, const FluidParams&, kernels::Backend,
                             CellBlock);
template void wall_extrapolation(const kernels::CellList<double, 3>&,
                                 const kernels::SmoothingKernel<double, 3>&,
                                 const WallView<double, 3>&, const FluidParams&,
                                 const std::array<double, 3>&, const PressureReference<3>&,
                                 kernels::Backend, CellBlock);
template void fluid_momentum(const kernels::CellList<double, 3>&,
                             const kernels::SmoothingKernel<double, 3>&,
                             const MomentumView<double, 3>&, const FluidParams&, kernels::Backend,
                             CellBlock);

#define BIOSPH_EACH_PAIR_ONCE(T, D)                                                                \
  template void fluid_continuity_each_pair_once(                                                   \
      const kernels::CellList<T, D>&, const kernels::SmoothingKernel<T, D>&,                       \
      const FluidContinuityView<T, D>&, const FluidParams&, const kernels::PairOnceRunner<T>&);    \
  template void fluid_momentum_each_pair_once(                                                     \
      const kernels::CellList<T, D>&, const kernels::SmoothingKernel<T, D>&,                       \
      const MomentumView<T, D>&, const FluidParams&, const kernels::PairOnceRunner<T>&);
BIOSPH_EACH_PAIR_ONCE(float, 2)
BIOSPH_EACH_PAIR_ONCE(float, 3)
BIOSPH_EACH_PAIR_ONCE(double, 2)
BIOSPH_EACH_PAIR_ONCE(double, 3)
#undef BIOSPH_EACH_PAIR_ONCE

} // namespace biosph::physics
