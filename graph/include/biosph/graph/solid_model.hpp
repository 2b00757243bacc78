#pragma once
// The hypo-elastic solid (MODEL.md secs. 5, 6, 10) assembled on the velocity-Verlet integrator:
//   rates (n+1/2):  L and drho/dt over solid neighbours (one pair pass), Jaumann dS/dt
//   state (n+1):    p_ref at the current position (when the fluid's hydrostatic field is set),
//                   P = p_ref + K (rho/rho0 - 1), then the artificial stress R (Eqs. 33, 34)
//   forces (n+1):   body force, then stress + artificial viscosity + artificial stress
//                   momentum (solid-solid) and the mirrored-solid wall pressure, then a = 0 for
//                   prescribed particles, then the guard
// Density and stress are advanced by the integrator (update_density, update_stress).
// The total-Lagrangian solid (physics/total_lagrangian.hpp) takes the same law on other sums:
//   rates:  L and drho/dt over reference neighbours, Jaumann dS/dt
//   state:  p_ref, P, then F and C0 over reference neighbours, then A = J sigma F^-T C0^T / rho0^2
//   forces: body force, reference momentum (stress, viscosity, hourglass), prescribed, guard

#include "biosph/graph/discretisation.hpp"
#include "biosph/graph/integrator.hpp"
#include "biosph/physics/guard.hpp"
#include "biosph/physics/hydrostatic.hpp"
#include "biosph/physics/solid.hpp"
#include "biosph/physics/time_step.hpp"
#include "biosph/physics/total_lagrangian.hpp"

namespace biosph::graph {

template <kernels::Real T, int Dim>
struct SolidModel : Discretisation<T, Dim> {
  physics::SolidParams solid;
  double wall_rest_density = 0; ///< density the wall masses were made with (0: solid rho0)
  bool with_guard = true;       ///< add the guard (off when another model adds it)
  /// The fluid at rest's pressure, p_ref of every solid particle at its current position
  /// (physics/hydrostatic.hpp); without it p_ref stays as the buffer holds it.
  std::optional<physics::HydrostaticField<Dim>> ambient_pressure;

  double wall_density() const { return wall_rest_density > 0 ? wall_rest_density : solid.rho0; }

  typename VelocityVerlet<T, Dim>::Settings integrator_settings() const {
    auto s = this->base_settings();
    s.update_density = true;
    s.update_stress = true;
    return s;
  }

  /// The kernel of the solid's own sums: the resolution's, or the total-Lagrangian solid's own
  /// smoothing length (SolidParams::h_over_dx).
  kernels::SmoothingKernel<T, Dim> solid_kernel() const {
    if (!(solid.h_over_dx > 0))
      return this->kernel();
    return kernels::SmoothingKernel<T, Dim>::from_spacing(this->dx, T(solid.h_over_dx),
                                                          this->kernel_shape);
  }

  /// Eq. 40 with the solid's compressional wave speed (sec. 6) and its own smoothing length.
  physics::TimeStepRule time_step_rule(double safety = 1.0) const {
    physics::TimeStepRule r;
    r.h = double(solid_kernel().h());
    r.sound_speed = solid.p_wave_speed(Dim);
    r.safety = safety;
    return r;
  }

  /// Adds the solid's stages to vv (before vv.initialise()): to its substeps when vv
  /// sub-cycles the solid.
  void install(VelocityVerlet<T, Dim>& vv, const kernels::GridSpec<T, Dim>& domain) const {
    solid.validate();
    if (!(this->dx > T(0)))
      throw std::invalid_argument("solid model: dx must be > 0");
    const auto w = this->kernel();
    const auto body_force = this->body_force();
    const bool reference = solid.formulation == physics::SolidFormulation::total_lagrangian;
    physics::ReferenceSetting<T, Dim> ref{solid_kernel(), solid};
    for (int d = 0; d < Dim; ++d)
      ref.period[d] = domain.periodic[d] ? domain.upper[d] - domain.lower[d] : T(0);
    // the reference passes split the solid's rows on oneTBB, 64 rows a chunk at least
    const kernels::ParallelFor rows = parallel_chunks(64);
    if (reference)
      vv.add_solid_rate_stage(physics::ReferenceRatesStage<T, Dim>{ref, rows});
    else
      vv.add_solid_rate_stage(
          physics::SolidRatesStage<T, Dim>{w, wall_density(), solid.correct_gradient});
    vv.add_solid_rate_stage(physics::JaumannStressRate<T, Dim>{solid.shear_modulus(), solid.plane});
    if (ambient_pressure)
      vv.add_solid_state_stage(physics::SolidAmbientPressure<T, Dim>{*ambient_pressure});
    vv.add_solid_state_stage(
        physics::SolidEquationOfState<T, Dim>{solid.bulk_modulus(Dim), solid.rho0, body_force});
    if (reference) {
      vv.add_solid_state_stage(physics::ReferenceDeformationStage<T, Dim>{ref, rows});
      vv.add_solid_state_stage(physics::ReferenceStressTerm<T, Dim>{
          solid.rho0, solid.correct_gradient, solid.correct_at_interface});
      vv.add_solid_force_stage(physics::ReferenceMomentumStage<T, Dim>{ref, rows});
    } else {
      vv.add_solid_state_stage(physics::SolidWallStressStage<T, Dim>{w, solid.rho0, body_force});
      vv.add_solid_state_stage(
          physics::SolidStressTerm<T, Dim>{solid.correct_gradient, solid.correct_at_interface});
      if (solid.artificial_stress)
        vv.add_solid_state_stage(physics::ArtificialStressStage<T, Dim>{solid.stress_epsilon});
      vv.add_solid_force_stage(
          physics::SolidMomentumStage<T, Dim>{w, solid, this->dx, wall_density()});
    }
    vv.add_solid_force_stage(physics::PrescribedMotion<T, Dim>{});
    if (with_guard)
      vv.add_solid_force_stage(physics::Guard<T, Dim>{domain, T(0)});
  }
};

} // namespace biosph::graph
