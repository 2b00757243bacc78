#pragma once
// Fluid and solid in one graph with one time step (MODEL.md sec. 7, fluid-solid interface):
// the fluid model with interface_solids on (solids are moving dummy walls to every fluid sum,
// with m_w = rho_f0 V_s, p_w, rho_w, v_w from the wall extrapolation), the interface force on
// the solids (the opposite of their pair forces on the fluid), and the solid model. Stage
// order inside the forces pipeline: body force, fluid momentum, interface force, solid
// momentum, prescribed motion (a clamped particle stays put whatever the fluid does), guard.
// Stages that write the same field run one after the other; each runs its blocks in parallel.
// With sub_cycle_solid the solid's stages run in substeps of their own (graph/integrator.hpp),
// and the interface force goes to InterfaceAcceleration instead of adding to the solid's.

#include "biosph/graph/fluid_model.hpp"
#include "biosph/graph/solid_model.hpp"
#include "biosph/physics/interface.hpp"

#include <algorithm>
#include <cmath>

namespace biosph::graph {

template <kernels::Real T, int Dim>
struct CoupledModel : Discretisation<T, Dim> {
  physics::FluidParams fluid;
  physics::SolidParams solid;
  bool viscous_coupling = true; ///< MODEL.md sec. 7: the fluid's shear acts on the solid
  /// The solid takes steps of its own rule, several to each of the fluid's (graph/integrator.hpp);
  /// step with fluid_time_step_rule() and substeps(). Off: one step for both.
  bool sub_cycle_solid = false;
  std::optional<physics::HydrostaticField<Dim>> ambient_pressure; ///< as SolidModel's

  // One guard checks every particle: the solid's, at the fluid's step when it is sub-cycled.
  FluidModel<T, Dim> fluid_model() const {
    FluidModel<T, Dim> m;
    static_cast<Discretisation<T, Dim>&>(m) = *this;
    m.fluid = fluid;
    m.fluid.interface_solids = true;
    m.with_guard = sub_cycle_solid;
    return m;
  }
  SolidModel<T, Dim> solid_model() const {
    SolidModel<T, Dim> m;
    static_cast<Discretisation<T, Dim>&>(m) = *this;
    m.solid = solid;
    m.ambient_pressure = ambient_pressure;
    m.wall_rest_density = fluid.rho0; // walls are made with the fluid's density
    m.with_guard = !sub_cycle_solid;
    return m;
  }

  /// Density and stress advanced, as for the solid alone (the fluid needs only the density).
  typename VelocityVerlet<T, Dim>::Settings integrator_settings() const {
    auto s = solid_model().integrator_settings();
    s.sub_cycle_solid = sub_cycle_solid;
    return s;
  }

  /// With sub_cycle_solid: the fluid's step (Eq. 40 with the fluid's own wave speed, h and
  /// viscosity) and the number of solid steps of at most solid_dt in a step of dt.
  physics::TimeStepRule fluid_time_step_rule(double safety = 1.0) const {
    return fluid_model().time_step_rule(safety);
  }
  physics::TimeStepRule solid_time_step_rule(double safety = 1.0) const {
    return solid_model().time_step_rule(safety);
  }
  static unsigned substeps(double dt, double solid_dt) {
    return unsigned(std::max(1.0, std::ceil(dt / solid_dt * (1 - 1e-12))));
  }

  /// Eq. 40 with the faster of the two wave speeds, the shorter of the two smoothing lengths
  /// (a total-Lagrangian solid may have its own) and the fluid's viscosity: no larger than the
  /// fluid's or the solid's step.
  physics::TimeStepRule time_step_rule(double safety = 1.0) const {
    auto r = fluid_model().time_step_rule(safety);
    const auto s = solid_model().time_step_rule(safety);
    r.sound_speed = std::max(r.sound_speed, s.sound_speed);
    r.h = std::min(r.h, s.h);
    return r;
  }

  /// Adds the fluid, interface and solid stages to vv (before vv.initialise()).
  void install(VelocityVerlet<T, Dim>& vv, const kernels::GridSpec<T, Dim>& domain) const {
    fluid_model().install(vv, domain);
    if (sub_cycle_solid) {
      namespace fld = kernels::field;
      vv.add_force_stage(physics::InterfaceForceStage<T, Dim, fld::InterfaceAcceleration>{
          this->kernel(), fluid, viscous_coupling});
      vv.add_force_stage(physics::PrescribedMotion<T, Dim, fld::InterfaceAcceleration>{});
    } else {
      vv.add_force_stage(
          physics::InterfaceForceStage<T, Dim>{this->kernel(), fluid, viscous_coupling});
    }
    solid_model().install(vv, domain);
  }
};

} // namespace biosph::graph
