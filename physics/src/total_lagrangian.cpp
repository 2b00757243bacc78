// Instantiates the total-Lagrangian solid passes of total_lagrangian.hpp for float/double,
// 2D/3D (as solid.cpp does).

#include "biosph/physics/total_lagrangian.hpp"

#include <stdexcept>
#include <xsimd/xsimd.hpp>

namespace biosph::physics {

namespace {
using Arch = xsimd::default_arch;

template <kernels::Real T, int Dim, class Eval, class ViewT>
void bind_reference(Eval& eval, const kernels::CellList<T, Dim>& cells,
                    const ReferenceSetting<T, Dim>& s, const ViewT& view) {
  s.solid.validate();
  eval.kernel = s.kernel;
  eval.period = s.period;
  eval.cutoff2 = cells.cutoff() * cells.cutoff();
  eval.inv_rho0 = T(1 / s.solid.rho0);
  eval.mass = view.template get<fld::Mass>();
  eval.phase = view.template get<fld::PhaseTag>();
  eval.reference = view.template get_all<fld::ReferencePosition>();
}
} // namespace

template <kernels::Real T, int Dim>
void reference_rates(const kernels::CellList<T, Dim>& cells, const ReferenceSetting<T, Dim>& s,
                     const ReferenceRatesView<T, Dim>& view, CellBlock block) {
  ReferenceKinematics<T, Dim, true> eval;
  bind_reference(eval, cells, s, view);
  eval.velocity = view.template get_all<fld::Velocity>();
  eval.density = view.template get<fld::Density>();
  eval.first = view.template get_all<fld::VelocityGradient>();
  eval.density_rate = view.template get<fld::DensityRate>();
  kernels::run_gather_pass<Arch>(cells, s.kernel, view, eval, s.backend, block);
}

template <kernels::Real T, int Dim>
void reference_deformation(const kernels::CellList<T, Dim>& cells,
                           const ReferenceSetting<T, Dim>& s,
                           const ReferenceDeformationView<T, Dim>& view, CellBlock block) {
  ReferenceKinematics<T, Dim, false> eval;
  bind_reference(eval, cells, s, view);
  eval.first = view.template get_all<fld::DeformationGradient>();
  eval.second = view.template get_all<fld::GradientCorrection>();
  kernels::run_gather_pass<Arch>(cells, s.kernel, view, eval, s.backend, block);
}

template <kernels::Real T, int Dim>
void reference_momentum(const kernels::CellList<T, Dim>& cells, const ReferenceSetting<T, Dim>& s,
                        const ReferenceMomentumView<T, Dim>& view, CellBlock block) {
  ReferenceMomentum<T, Dim> eval;
  bind_reference(eval, cells, s, view);
  eval.velocity = view.template get_all<fld::Velocity>();
  eval.stress_term = view.template get_all<fld::StressTerm>();
  eval.deformation = view.template get_all<fld::DeformationGradient>();
  eval.acceleration = view.template get_all<fld::Acceleration>();
  const T h = s.kernel.h();
  eval.h = h;
  eval.eps = T(0.01) * h * h;
  eval.alpha_c = T(s.solid.alpha * s.solid.sound_speed(Dim));
  eval.beta = T(s.solid.beta);
  eval.rho0 = T(s.solid.rho0);
  eval.hourglass =
      T(s.solid.hourglass * s.solid.youngs_modulus / (2 * s.solid.rho0 * s.solid.rho0));
  eval.tiny = T(1e-12) * h * h;
  kernels::run_gather_pass<Arch>(cells, s.kernel, view, eval, s.backend, block);
}

#define BIOSPH_REFERENCE_PASSES(T, D)                                                              \
  template void reference_rates(const kernels::CellList<T, D>&, const ReferenceSetting<T, D>&,     \
                                const ReferenceRatesView<T, D>&, CellBlock);                       \
  template void reference_deformation(const kernels::CellList<T, D>&,                              \
                                      const ReferenceSetting<T, D>&,                               \
                                      const ReferenceDeformationView<T, D>&, CellBlock);           \
  template void reference_momentum(const kernels::CellList<T, D>&, const ReferenceSetting<T, D>&,  \
                                   const ReferenceMomentumView<T, D>&, CellBlock);
BIOSPH_REFERENCE_PASSES(float, 2)
BIOSPH_REFERENCE_PASSES(float, 3)
BIOSPH_REFERENCE_PASSES(double, 2)
BIOSPH_REFERENCE_PASSES(double, 3)
#undef BIOSPH_REFERENCE_PASSES

} // namespace biosph::physics
