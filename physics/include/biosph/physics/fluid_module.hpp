#pragma once
// The fluid module: the weakly compressible fluid with Adami walls (MODEL.md secs. 4-7, 10) on
// the velocity-Verlet integrator (physics/module.hpp says what a module is):
//   rates (n+1/2):  continuity (Eq. 12), walls included with their own velocity v_s
//   state (n+1):    Tait equation of state (Eq. 23), then wall p, v_w (Eqs. 25-28), then rho_w
//                   (each less p_h(x) under the hydrostatic split, physics/hydrostatic_field.hpp)
//   forces (n+1):   pressure + Morris viscous momentum (sec. 5/6)
// Viscosity: the Morris, Fox & Zhu (1997) term for all pairs (default), or the stress form of
// Eqs. 19-20 with Morris at walls (ViscousForm::stress), one more pair pass. With the interface
// module the fluid sees solid particles as moving walls.

#include "biosph/physics/fluid.hpp"
#include "biosph/physics/hydrostatic.hpp"
#include "biosph/physics/module.hpp"

#include <cmath>
#include <memory>

namespace biosph::physics {

struct FluidModule {
  static constexpr const char* name = "fluid";
  using params_type = FluidParams;
  FluidParams params;

  static bool enabled(const CaseShape& s) { return s.has_fluid; }

  std::vector<schema::Problem> check(const CaseShape& s) const {
    std::vector<schema::Problem> out;
    if (s.has_fluid && params.sound_speed == 0 && params.max_speed == 0 &&
        (params.depth == 0 || s.forces.gravity_magnitude(s.dimension) == 0))
      out.push_back({"fluid.sound_speed",
                     "not given, and fluid.max_speed or fluid.depth with gravity is needed to "
                     "derive it (c0 = max(10 U, 10 sqrt(g H)), MODEL.md sec. 6)"});
    return out;
  }

  static std::vector<std::string> snapshot_fields() { return {}; }
  static std::vector<std::string> monitor_quantities() { return {"fluid_mass"}; }

  /// The parameters the stages take: c0 resolved, and what the interface module stated.
  template <kernels::Real T, int Dim>
  FluidParams resolved(const ModelContext<T, Dim>& ctx) const {
    FluidParams f = params;
    f.sound_speed = params.sound_speed_under(ctx.forces.gravity_magnitude(Dim));
    f.interface_solids = ctx.solids_are_walls;
    f.interface_acceleration = ctx.solid_wall_acceleration;
    return f;
  }

  template <kernels::Real T, int Dim>
  void prepare(ModelContext<T, Dim>& ctx) const {
    ctx.advance_density = true;
    ctx.wall_rest_density = params.rho0; // walls are made with the fluid's density
  }

  /// The fluid's pressure at rest from the particles made (with gravity), and the fluid's
  /// density of that pressure if the case starts hydrostatic.
  template <kernels::Real T, int Dim>
  void start(kernels::ParticleBuffer<T, Dim>& buf, ModelContext<T, Dim>& ctx) const {
    HydrostaticStart<Dim> start;
    for (int a = 0; a < Dim; ++a)
      start.gravity[a] = ctx.forces.gravity[std::size_t(a)];
    start.dx = double(ctx.disc.dx);
    start.fluid_density = params.initial_pressure == InitialPressure::hydrostatic;
    ctx.hydrostatic = hydrostatic_start(buf, resolved(ctx), start);
  }

  template <class Integrator, kernels::Real T, int Dim>
  void install(Integrator& vv, const ModelContext<T, Dim>& ctx) const {
    const auto fluid = resolved(ctx);
    fluid.validate();
    const auto w = ctx.disc.kernel();
    // the two pair passes that evaluate each pair once run their chunks on the model's threads
    const kernels::ParallelFor chunks = ctx.chunks(1);
    vv.add_rate_stage(FluidContinuityStage<T, Dim>{w, fluid, kernels::Backend::simd,
                                                   kernels::PairOnceRunner<T>(chunks)});
    vv.add_state_stage(TaitEquationOfState<T, Dim>{fluid, ctx.body_force});
    vv.add_state_stage(MirrorFluidVelocity<T, Dim>{});
    vv.add_state_stage(WallExtrapolationStage<T, Dim>{w, fluid, ctx.body_force});
    vv.add_state_stage(WallDensity<T, Dim>{fluid, ctx.body_force});
    if (fluid.viscous_form == ViscousForm::stress) {
      vv.add_state_stage(FluidVelocityGradientStage<T, Dim>{w}); // needs v_w of walls
      vv.add_state_stage(NewtonianStress<T, Dim>{fluid});
      vv.add_force_stage(FluidMomentumStressStage<T, Dim>{w, fluid});
    } else {
      vv.add_force_stage(FluidMomentumStage<T, Dim>{w, fluid, kernels::Backend::simd,
                                                    kernels::PairOnceRunner<T>(chunks)});
    }
  }

  /// Eq. 40 with the fluid's sound speed and viscosity.
  template <kernels::Real T, int Dim>
  TimeStepPart time_step(const ModelContext<T, Dim>& ctx) const {
    const auto fluid = resolved(ctx);
    return {double(ctx.disc.kernel().h()), fluid.sound_speed, fluid.kinematic_viscosity()};
  }

  template <kernels::Real T, int Dim>
  class Monitor final : public MonitorPart<T, Dim> {
   public:
    std::vector<std::string> columns() const override {
      return {std::string("fluid_mass [kg") + (Dim == 2 ? "/m]" : "]")};
    }
    void sample(const kernels::ParticleBuffer<T, Dim>& buf, double,
                std::vector<double>& row) override {
      const auto phase = buf.template span<kernels::field::PhaseTag>();
      const auto m = buf.template span<kernels::field::Mass>();
      double mass = 0;
      for (std::size_t i = 0; i < buf.size(); ++i)
        if (phase[i] == std::uint8_t(kernels::Phase::fluid))
          mass += double(m[i]);
      row.push_back(mass);
    }
  };
  template <kernels::Real T, int Dim>
  std::unique_ptr<MonitorPart<T, Dim>> monitor(const ModelContext<T, Dim>&) const {
    return std::make_unique<Monitor<T, Dim>>();
  }
};

} // namespace biosph::physics
