// Instantiates the interface force of interface.hpp for float/double, 2D/3D (as fluid.cpp).

#include "biosph/physics/interface.hpp"

#include <xsimd/xsimd.hpp>

#include <type_traits>

namespace biosph::physics {

template <kernels::Real T, int Dim, class Target>
void interface_force(const kernels::CellList<T, Dim>& cells,
                     const kernels::SmoothingKernel<T, Dim>& kernel,
                     const InterfaceView<T, Dim, Target>& view, const FluidParams& fluid,
                     bool viscous, kernels::Backend backend, CellBlock block) {
  fluid.validate();
  InterfaceForce<T, Dim> eval;
  eval.facing.mass = view.template get<fld::Mass>();
  eval.facing.density = view.template get<fld::Density>();
  eval.facing.pressure = view.template get<fld::Pressure>();
  eval.facing.phase = view.template get<fld::PhaseTag>();
  eval.facing.interface_density = view.template get<fld::InterfaceDensity>();
  eval.facing.interface_pressure = view.template get<fld::InterfacePressure>();
  eval.facing.rest_density = fluid.rho0;
  eval.facing.solids = true;
  eval.mirror_velocity = view.template get_all<fld::MirrorVelocity>();
  eval.acceleration = view.template get_all<Target>();
  eval.flags = view.template get<fld::Flags>();
  eval.replace = std::is_same_v<Target, fld::InterfaceAcceleration>;
  eval.two_mu = viscous ? T(2 * fluid.dynamic_viscosity) : T(0);
  eval.eps = T(0.01) * kernel.h() * kernel.h();
  kernels::run_gather_pass<xsimd::default_arch>(cells, kernel, view, eval, backend, block);
}

#define BIOSPH_INSTANTIATE(T, D, Target)                                                           \
  template void interface_force(                                                                   \
      const kernels::CellList<T, D>&, const kernels::SmoothingKernel<T, D>&,                       \
      const InterfaceView<T, D, Target>&, const FluidParams&, bool, kernels::Backend, CellBlock);
BIOSPH_INSTANTIATE(float, 2, fld::Acceleration)
BIOSPH_INSTANTIATE(float, 3, fld::Acceleration)
BIOSPH_INSTANTIATE(double, 2, fld::Acceleration)
BIOSPH_INSTANTIATE(double, 3, fld::Acceleration)
BIOSPH_INSTANTIATE(float, 2, fld::InterfaceAcceleration)
BIOSPH_INSTANTIATE(float, 3, fld::InterfaceAcceleration)
BIOSPH_INSTANTIATE(double, 2, fld::InterfaceAcceleration)
BIOSPH_INSTANTIATE(double, 3, fld::InterfaceAcceleration)
#undef BIOSPH_INSTANTIATE

} // namespace biosph::physics
