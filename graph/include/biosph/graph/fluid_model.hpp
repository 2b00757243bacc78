#pragma once
// The weakly compressible fluid with Adami walls (MODEL.md secs. 4-7, 10) assembled on the
// velocity-Verlet integrator:
//   rates (n+1/2):  continuity (Eq. 12), walls included with their own velocity v_s
//   state (n+1):    Tait equation of state (Eq. 23), then wall p, v_w (Eqs. 25-28), then rho_w
//                   (each less p_h(x) under the hydrostatic split, physics/hydrostatic_field.hpp)
//   forces (n+1):   body force (gravity, driving force, optional ramp), then pressure +
//                   Morris viscous momentum (sec. 5/6), then the guard
// Viscosity: the Morris, Fox & Zhu (1997) term for all pairs (default), or the stress form of
// Eqs. 19-20 with Morris at walls (physics::ViscousForm::stress), one more pair pass.

#include "biosph/graph/discretisation.hpp"
#include "biosph/graph/integrator.hpp"
#include "biosph/physics/fluid.hpp"
#include "biosph/physics/guard.hpp"
#include "biosph/physics/sph_stages.hpp"
#include "biosph/physics/time_step.hpp"

namespace biosph::graph {

template <kernels::Real T, int Dim>
struct FluidModel : Discretisation<T, Dim> {
  physics::FluidParams fluid;
  bool with_guard = true; ///< add the guard (off when another model adds it)

  typename VelocityVerlet<T, Dim>::Settings integrator_settings() const {
    auto s = this->base_settings();
    s.update_density = true;
    return s;
  }

  /// Eq. 40 with the fluid's sound speed and viscosity.
  physics::TimeStepRule time_step_rule(double safety = 1.0) const {
    physics::TimeStepRule r;
    r.h = double(this->kernel().h());
    r.sound_speed = fluid.sound_speed;
    r.kinematic_viscosity = fluid.kinematic_viscosity();
    r.safety = safety;
    return r;
  }

  /// Adds the fluid's stages to vv (before vv.initialise()).
  void install(VelocityVerlet<T, Dim>& vv, const kernels::GridSpec<T, Dim>& domain) const {
    fluid.validate();
    if (!(this->dx > T(0)))
      throw std::invalid_argument("fluid model: dx must be > 0");
    const auto w = this->kernel();
    // the two pair passes that evaluate each pair once run their chunks on oneTBB
    const kernels::ParallelFor chunks = parallel_chunks(1);
    vv.add_rate_stage(physics::FluidContinuityStage<T, Dim>{w, fluid, kernels::Backend::simd,
                                                            kernels::PairOnceRunner<T>(chunks)});
    const auto body_force = this->body_force();
    vv.add_state_stage(physics::TaitEquationOfState<T, Dim>{fluid, body_force});
    vv.add_state_stage(physics::MirrorFluidVelocity<T, Dim>{});
    vv.add_state_stage(physics::WallExtrapolationStage<T, Dim>{w, fluid, body_force});
    vv.add_state_stage(physics::WallDensity<T, Dim>{fluid, body_force});
    if (fluid.viscous_form == physics::ViscousForm::stress) {
      vv.add_state_stage(physics::FluidVelocityGradientStage<T, Dim>{w}); // needs v_w of walls
      vv.add_state_stage(physics::NewtonianStress<T, Dim>{fluid});
      vv.add_force_stage(physics::FluidMomentumStressStage<T, Dim>{w, fluid});
    } else {
      vv.add_force_stage(physics::FluidMomentumStage<T, Dim>{w, fluid, kernels::Backend::simd,
                                                             kernels::PairOnceRunner<T>(chunks)});
    }
    if (with_guard)
      vv.add_force_stage(physics::Guard<T, Dim>{domain, T(0)});
  }
};

} // namespace biosph::graph
