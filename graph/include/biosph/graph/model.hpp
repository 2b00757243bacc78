#pragma once
// A model: the physics modules a case runs (physics/modules.hpp, physics/module.hpp), put on
// the velocity-Verlet integrator. It calls each module's hooks in module order and adds what
// belongs to no module: the body force's settings, and one guard that checks every particle.
//
//   physics::Modules modules = ...;             // parameters, and which modules run
//   graph::Model<double, 2> model(setup, modules);
//   model.start(buf);                           // the initial state (after the particles)
//   graph::VelocityVerlet<double, 2> vv(buf, cells, model.integrator_settings());
//   model.install(vv);
//   vv.initialise();
//   ... vv.step(vv.suggest_dt(model.time_step_rule(safety))) ...

#include "biosph/graph/integrator.hpp"
#include "biosph/graph/parallel.hpp"
#include "biosph/physics/guard.hpp"
#include "biosph/physics/modules.hpp"
#include "biosph/physics/monitor.hpp"
#include "biosph/physics/time_step.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace biosph::graph {

/// What every module of a model shares, as a case gives it.
struct ModelSetup {
  physics::Resolution resolution;
  physics::Domain domain;
  physics::Forces forces;
  double skin = 0.1; ///< re-sort distance, in dx
};

template <kernels::Real T, int Dim>
class Model {
 public:
  using Buffer = kernels::ParticleBuffer<T, Dim>;
  using Context = physics::ModelContext<T, Dim>;
  using Integrator = VelocityVerlet<T, Dim>;

  // The context points at the modules' parameters: a model stays where it was made.
  Model(const Model&) = delete;
  Model& operator=(const Model&) = delete;

  Model(const ModelSetup& setup, const physics::Modules& modules)
      : modules_(modules) {
    if (!(setup.resolution.dx > 0))
      throw std::invalid_argument("model: resolution.dx must be > 0");
    ctx_.disc = physics::Discretisation<T, Dim>(setup.resolution, setup.skin);
    ctx_.grid = ctx_.disc.grid(setup.domain);
    ctx_.domain = setup.domain;
    ctx_.forces = setup.forces;
    auto& bf = ctx_.body_force;
    for (int a = 0; a < Dim; ++a)
      bf.g[a] = T(setup.forces.gravity[std::size_t(a)] + setup.forces.body_force[std::size_t(a)]);
    bf.ramp_time = setup.forces.ramp_time;
    bf.damping = T(setup.forces.damping);
    ctx_.chunks = [](std::size_t grain) { return parallel_chunks(grain); };
    modules_.for_each([&](const auto& m, bool on) {
      if (on)
        ctx_.publish(m);
    });
    modules_.for_each([&](const auto& m, bool on) {
      if constexpr (requires { m.template prepare<T, Dim>(ctx_); })
        if (on)
          m.template prepare<T, Dim>(ctx_);
    });
  }

  /// The initial state the modules ask for (the hydrostatic start), on particles just made; a
  /// run continued from a checkpoint calls it too, before the checkpoint's fields replace the
  /// particles', since the hydrostatic field comes from the particles as they were made.
  void start(Buffer& buf) {
    modules_.for_each([&](const auto& m, bool on) {
      if constexpr (requires { m.start(buf, ctx_); })
        if (on)
          m.start(buf, ctx_);
    });
    if (ctx_.forces.hydrostatic_split)
      ctx_.body_force.split = ctx_.hydrostatic;
  }

  typename Integrator::Settings integrator_settings() const {
    typename Integrator::Settings s;
    s.skin = ctx_.disc.skin;
    s.body_force = ctx_.body_force;
    s.update_density = ctx_.advance_density;
    s.sub_cycle_solid = ctx_.sub_cycle_solid;
    return s;
  }

  /// Adds every module's stages to vv (before vv.initialise()), then the guard.
  void install(Integrator& vv) const {
    modules_.for_each([&](const auto& m, bool on) {
      if constexpr (requires { m.install(vv, ctx_); })
        if (on)
          m.install(vv, ctx_);
    });
    vv.add_force_stage(physics::Guard<T, Dim>{ctx_.grid, T(0)});
  }

  /// Eq. 40/41 from the modules' parts on the step's clock (safety applied).
  physics::TimeStepRule time_step_rule(double safety = 1.0) const { return rule(false, safety); }
  /// The sub-cycled solid's own rule (ctx().sub_cycle_solid).
  physics::TimeStepRule solid_time_step_rule(double safety = 1.0) const {
    return rule(true, safety);
  }
  /// The number of solid steps of at most solid_dt in a step of dt.
  static unsigned substeps(double dt, double solid_dt) {
    return unsigned(std::max(1.0, std::ceil(dt / solid_dt * (1 - 1e-12))));
  }
  bool sub_cycles() const { return ctx_.sub_cycle_solid; }

  /// The monitor's parts for a run on buf: the motion part, then each module's.
  std::vector<std::unique_ptr<physics::MonitorPart<T, Dim>>> monitor(const Buffer& buf) const {
    std::vector<std::unique_ptr<physics::MonitorPart<T, Dim>>> parts;
    parts.push_back(std::make_unique<physics::MotionMonitor<T, Dim>>());
    modules_.for_each([&](const auto& m, bool on) {
      if (!on)
        return;
      if constexpr (requires { m.monitor(ctx_, buf); })
        parts.push_back(m.monitor(ctx_, buf));
      else if constexpr (requires { m.monitor(ctx_); })
        parts.push_back(m.monitor(ctx_));
    });
    return parts;
  }

  /// What the hydrostatic split takes off the stored pressures at time t.
  physics::PressureReference<Dim> pressure_reference(double t) const {
    return ctx_.body_force.reference(t);
  }
  const Context& ctx() const { return ctx_; }
  const physics::Modules& modules() const { return modules_; }

 private:
  physics::TimeStepRule rule(bool substeps, double safety) const {
    physics::TimeStepRule r;
    r.h = std::numeric_limits<double>::infinity();
    r.safety = safety;
    modules_.for_each([&](const auto& m, bool on) {
      if constexpr (requires { m.time_step(ctx_); }) {
        if (!on)
          return;
        const physics::TimeStepPart p = m.time_step(ctx_);
        if (p.substeps != substeps)
          return;
        r.h = std::min(r.h, p.h);
        r.sound_speed = std::max(r.sound_speed, p.sound_speed);
        r.kinematic_viscosity = std::max(r.kinematic_viscosity, p.kinematic_viscosity);
        r.diffusivity = std::max(r.diffusivity, p.diffusivity);
      }
    });
    if (!std::isfinite(r.h))
      r.h = double(ctx_.disc.kernel().h());
    return r;
  }

  physics::Modules modules_;
  Context ctx_;
};

} // namespace biosph::graph
