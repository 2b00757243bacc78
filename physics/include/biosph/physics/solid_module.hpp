#pragma once
// The solid module: the hypo-elastic biofilm (MODEL.md secs. 5, 6, 10) on the velocity-Verlet
// integrator (physics/module.hpp says what a module is):
//   rates (n+1/2):  L and drho/dt over solid neighbours (one pair pass), Jaumann dS/dt
//   state (n+1):    p_ref at the current position (when the fluid's hydrostatic field is set),
//                   P = p_ref + K (rho/rho0 - 1), then the artificial stress R (Eqs. 33, 34)
//   forces (n+1):   stress + artificial viscosity + artificial stress momentum (solid-solid)
//                   and the mirrored-solid wall pressure, then a = 0 for prescribed particles
// Density and stress are advanced by the integrator. The total-Lagrangian solid
// (physics/total_lagrangian.hpp) takes the same law on other sums:
//   rates:  L and drho/dt over reference neighbours, Jaumann dS/dt
//   state:  p_ref, P, then F and C0 over reference neighbours, then A = J sigma F^-T C0^T / rho0^2
//   forces: reference momentum (stress, viscosity, hourglass), prescribed
// With the solid sub-cycled (the interface module) its stages run in substeps of their own.

#include "biosph/physics/hydrostatic.hpp"
#include "biosph/physics/module.hpp"
#include "biosph/physics/solid.hpp"
#include "biosph/physics/total_lagrangian.hpp"

#include <cmath>
#include <limits>
#include <memory>

namespace biosph::physics {

/// The biofilm's tip: of the biofilm particles that start highest (along -g, or +y without
/// gravity), the one nearest their mean position across. The paper's example 3.1 follows it.
template <int Dim>
struct Tip {
  std::uint64_t id = 0;
  std::array<double, Dim> start{};
};
template <kernels::Real T, int Dim>
std::optional<Tip<Dim>> find_tip(const kernels::ParticleBuffer<T, Dim>& buf,
                                 const std::array<double, 3>& gravity, double dx) {
  namespace f = kernels::field;
  std::array<double, Dim> up{};
  double g2 = 0;
  for (int a = 0; a < Dim; ++a)
    g2 += gravity[std::size_t(a)] * gravity[std::size_t(a)];
  for (int a = 0; a < Dim; ++a)
    up[a] = g2 > 0 ? -gravity[std::size_t(a)] / std::sqrt(g2) : (a == 1 ? 1.0 : 0.0);
  const auto phase = buf.template span<f::PhaseTag>();
  auto x = [&](std::size_t i, int a) { return double(buf.template span<f::Position>(a)[i]); };
  auto height = [&](std::size_t i) {
    double h = 0;
    for (int a = 0; a < Dim; ++a)
      h += up[a] * x(i, a);
    return h;
  };
  const auto biofilm = std::uint8_t(kernels::Phase::biofilm);
  double top = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < buf.size(); ++i)
    if (phase[i] == biofilm)
      top = std::max(top, height(i));
  if (!std::isfinite(top))
    return std::nullopt;
  auto in_top_row = [&](std::size_t i) {
    return phase[i] == biofilm && height(i) > top - 0.25 * dx;
  };
  std::array<double, Dim> mean{};
  double count = 0;
  for (std::size_t i = 0; i < buf.size(); ++i)
    if (in_top_row(i)) {
      for (int a = 0; a < Dim; ++a)
        mean[a] += x(i, a);
      count += 1;
    }
  double best = std::numeric_limits<double>::infinity();
  Tip<Dim> tip;
  for (std::size_t i = 0; i < buf.size(); ++i) {
    if (!in_top_row(i))
      continue;
    double d2 = 0;
    for (int a = 0; a < Dim; ++a)
      d2 += std::pow(x(i, a) - mean[a] / count, 2);
    if (d2 < best) {
      best = d2;
      tip.id = buf.template span<f::Id>()[i];
      for (int a = 0; a < Dim; ++a)
        tip.start[a] = x(i, a);
    }
  }
  return tip;
}

/// d, a difference of coordinates along axis a, folded to its nearest periodic image
/// (unchanged on an axis that is not periodic).
inline double nearest_image(const Domain& domain, int a, double d) {
  if (!domain.periodic[std::size_t(a)])
    return d;
  const double len = domain.length(a);
  return d - len * std::round(d / len);
}

struct SolidModule {
  static constexpr const char* name = "solid";
  using params_type = SolidParams;
  SolidParams params;

  static bool enabled(const CaseShape& s) { return s.has_solid; }

  std::vector<schema::Problem> check(const CaseShape& s) const {
    std::vector<schema::Problem> out;
    if (s.gave("solid.youngs_modulus") && s.gave("solid.shear_modulus"))
      out.push_back(
          {"solid.shear_modulus", "give the Young modulus or the shear modulus, not both"});
    if (s.has_solid && !(params.youngs_modulus > 0))
      out.push_back({"solid.youngs_modulus",
                     "the case has biofilm particles: give solid.youngs_modulus or "
                     "solid.shear_modulus [Pa]"});
    if (params.correct_at_interface && params.reference_pressure != ReferencePressure::none)
      out.push_back({"solid.interface_divergence",
                     "\"corrected\" needs solid.reference_pressure = \"none\": a reference "
                     "pressure already carries the fluid's pressure in the solid's stress, and "
                     "the corrected divergence would count that traction a second time "
                     "(docs/fsi.md)"});
    if (s.gave("solid.h_over_dx")) {
      if (!(params.h_over_dx >= 1 && params.h_over_dx <= 3))
        out.push_back({"solid.h_over_dx", "must lie in [1, 3] (MODEL.md sec. 2), got " +
                                              schema::format_number(params.h_over_dx)});
      else if (params.formulation != SolidFormulation::total_lagrangian)
        out.push_back({"solid.h_over_dx",
                       "only the total-Lagrangian solid takes its own smoothing length (set "
                       "solid.formulation = \"total_lagrangian\"): the updated-Lagrangian one "
                       "sums over the cell list at resolution.h_over_dx"});
    }
    return out;
  }

  std::vector<std::string> warnings(const CaseShape& s) const {
    auto w = params.warnings(s.dimension);
    // The total-Lagrangian sums take solid neighbours only: a solid that no anchored
    // particles hold falls through the walls.
    if (params.formulation == SolidFormulation::total_lagrangian && s.has_walls &&
        !s.has_anchored_solid)
      w.push_back("solid.formulation = \"total_lagrangian\": walls do not act on the solid and "
                  "no biofilm [[geometry]] is anchored (anchored = true), so nothing holds it "
                  "against the walls (docs/solid.md)");
    return w;
  }

  static std::vector<std::string> snapshot_fields() { return {"deviatoric_stress"}; }
  static std::vector<std::string> monitor_quantities() {
    return {"biofilm_mass", "detached_mass", "biofilm_max_speed", "tip_speed"};
  }

  /// The kernel of the solid's own sums: the resolution's, or the total-Lagrangian solid's own
  /// smoothing length (SolidParams::h_over_dx).
  template <kernels::Real T, int Dim>
  kernels::SmoothingKernel<T, Dim> kernel(const ModelContext<T, Dim>& ctx) const {
    if (!(params.h_over_dx > 0))
      return ctx.disc.kernel();
    return kernels::SmoothingKernel<T, Dim>::from_spacing(ctx.disc.dx, T(params.h_over_dx),
                                                          ctx.disc.kernel_shape);
  }
  /// The density wall masses were made with: the fluid's in a case with fluid.
  template <kernels::Real T, int Dim>
  double wall_density(const ModelContext<T, Dim>& ctx) const {
    return ctx.wall_rest_density > 0 ? ctx.wall_rest_density : params.rho0;
  }

  template <kernels::Real T, int Dim>
  void prepare(ModelContext<T, Dim>& ctx) const {
    ctx.advance_density = true;
  }

  /// p_ref of every solid particle: the fluid's hydrostatic pressure where it starts.
  template <kernels::Real T, int Dim>
  void start(kernels::ParticleBuffer<T, Dim>& buf, ModelContext<T, Dim>& ctx) const {
    if (ambient(ctx))
      set_reference_pressure(buf, *ctx.hydrostatic);
  }

  template <class Integrator, kernels::Real T, int Dim>
  void install(Integrator& vv, const ModelContext<T, Dim>& ctx) const {
    const auto& solid = params;
    solid.validate();
    namespace f = physics::field;
    const auto w = ctx.disc.kernel();
    const auto& body_force = ctx.body_force;
    const bool reference = solid.formulation == SolidFormulation::total_lagrangian;
    ReferenceSetting<T, Dim> ref{kernel(ctx), solid};
    for (int d = 0; d < Dim; ++d)
      ref.period[d] = ctx.grid.periodic[d] ? ctx.grid.upper[d] - ctx.grid.lower[d] : T(0);
    // the reference passes split the solid's rows over threads, 64 rows a chunk at least
    const kernels::ParallelFor rows = ctx.chunks(64);
    vv.template add_solid_update<f::Stress, f::StressRate>();
    if (reference)
      vv.add_solid_rate_stage(ReferenceRatesStage<T, Dim>{ref, rows});
    else
      vv.add_solid_rate_stage(
          SolidRatesStage<T, Dim>{w, wall_density(ctx), solid.correct_gradient});
    vv.add_solid_rate_stage(JaumannStressRate<T, Dim>{solid.shear_modulus(), solid.plane});
    if (ambient(ctx))
      vv.add_solid_state_stage(SolidAmbientPressure<T, Dim>{*ctx.hydrostatic});
    vv.add_solid_state_stage(
        SolidEquationOfState<T, Dim>{solid.bulk_modulus(Dim), solid.rho0, body_force});
    if (reference) {
      vv.add_solid_state_stage(ReferenceDeformationStage<T, Dim>{ref, rows});
      vv.add_solid_state_stage(ReferenceStressTerm<T, Dim>{solid.rho0, solid.correct_gradient,
                                                           solid.correct_at_interface});
      vv.add_solid_force_stage(ReferenceMomentumStage<T, Dim>{ref, rows});
    } else {
      vv.add_solid_state_stage(SolidWallStressStage<T, Dim>{w, solid.rho0, body_force});
      vv.add_solid_state_stage(
          SolidStressTerm<T, Dim>{solid.correct_gradient, solid.correct_at_interface});
      if (solid.artificial_stress)
        vv.add_solid_state_stage(ArtificialStressStage<T, Dim>{solid.stress_epsilon});
      vv.add_solid_force_stage(
          SolidMomentumStage<T, Dim>{w, solid, ctx.disc.dx, wall_density(ctx)});
    }
    vv.add_solid_force_stage(PrescribedMotion<T, Dim>{});
  }

  /// Eq. 40 with the solid's compressional wave speed (sec. 6) and its own smoothing length, on
  /// the substeps' clock when the solid is sub-cycled.
  template <kernels::Real T, int Dim>
  TimeStepPart time_step(const ModelContext<T, Dim>& ctx) const {
    TimeStepPart p;
    p.h = double(kernel(ctx).h());
    p.sound_speed = params.p_wave_speed(Dim);
    p.substeps = ctx.sub_cycle_solid;
    return p;
  }

  /// biofilm_mass, detached_mass, biofilm_max_speed, and the tip: its displacement and its mean
  /// speed since the last sample (which averages out the surface particles' rattle in a flow).
  template <kernels::Real T, int Dim>
  class Monitor final : public MonitorPart<T, Dim> {
   public:
    Monitor(std::optional<Tip<Dim>> tip, Domain domain)
        : tip_(tip)
        , domain_(domain) {
      last_tip_.fill(std::numeric_limits<double>::quiet_NaN());
    }
    std::vector<std::string> columns() const override {
      const std::string per = Dim == 2 ? "/m]" : "]";
      std::vector<std::string> c{"biofilm_mass [kg" + per, "detached_mass [kg" + per,
                                 "biofilm_max_speed [m/s]"};
      for (int a = 0; a < Dim; ++a)
        c.push_back(std::string("tip_displacement_") + char('x' + a) + " [m]");
      c.push_back("tip_speed [m/s]");
      return c;
    }
    void sample(const kernels::ParticleBuffer<T, Dim>& buf, double t,
                std::vector<double>& row) override {
      namespace f = kernels::field;
      const auto phase = buf.template span<f::PhaseTag>();
      const auto m = buf.template span<f::Mass>();
      const auto id = buf.template span<f::Id>();
      double biofilm = 0, detached = 0, vmax = 0;
      std::array<double, Dim> tip;
      tip.fill(std::numeric_limits<double>::quiet_NaN());
      for (std::size_t i = 0; i < buf.size(); ++i) {
        if (phase[i] == std::uint8_t(kernels::Phase::detached))
          detached += double(m[i]);
        if (phase[i] != std::uint8_t(kernels::Phase::biofilm))
          continue;
        biofilm += double(m[i]);
        double v2 = 0;
        for (int d = 0; d < Dim; ++d)
          v2 += double(buf.template span<f::Velocity>(d)[i]) *
                double(buf.template span<f::Velocity>(d)[i]);
        vmax = std::max(vmax, std::sqrt(v2));
        if (tip_ && id[i] == tip_->id)
          for (int a = 0; a < Dim; ++a) {
            // The image nearest the previous sample's displacement (the start's at the
            // first): a tip that crosses a periodic face, however often, has not moved by the
            // period. Right while it moves less than half the period between two samples.
            const double d = double(buf.template span<f::Position>(a)[i]) - tip_->start[a];
            const double ref = std::isnan(last_tip_[a]) ? 0.0 : last_tip_[a];
            tip[a] = ref + nearest_image(domain_, a, d - ref);
          }
      }
      double speed = std::numeric_limits<double>::quiet_NaN(), moved2 = 0;
      if (t > last_time_) {
        for (int a = 0; a < Dim; ++a)
          moved2 += std::pow(tip[a] - last_tip_[a], 2);
        speed = std::sqrt(moved2) / (t - last_time_);
      }
      last_tip_ = tip;
      last_time_ = t;
      row.insert(row.end(), {biofilm, detached, vmax});
      row.insert(row.end(), tip.begin(), tip.end());
      row.push_back(speed);
    }
    void save(std::map<std::string, double>& state) const override {
      state["last_tip_time"] = last_time_;
      for (int a = 0; a < Dim; ++a)
        state["last_tip." + std::to_string(a)] = last_tip_[a];
    }
    void restore(const std::map<std::string, double>& state) override {
      if (!state.count("last_tip_time"))
        return;
      last_time_ = state.at("last_tip_time");
      for (int a = 0; a < Dim; ++a)
        last_tip_[a] = state.at("last_tip." + std::to_string(a));
    }

   private:
    std::optional<Tip<Dim>> tip_;
    Domain domain_;
    std::array<double, Dim> last_tip_;
    double last_time_ = -1;
  };
  /// Takes the tip from the particles as they are when the run starts.
  template <kernels::Real T, int Dim>
  std::unique_ptr<MonitorPart<T, Dim>> monitor(const ModelContext<T, Dim>& ctx,
                                               const kernels::ParticleBuffer<T, Dim>& buf) const {
    return std::make_unique<Monitor<T, Dim>>(find_tip(buf, ctx.forces.gravity, double(ctx.disc.dx)),
                                             ctx.domain);
  }

 private:
  template <kernels::Real T, int Dim>
  bool ambient(const ModelContext<T, Dim>& ctx) const {
    return params.reference_pressure == ReferencePressure::hydrostatic && ctx.hydrostatic;
  }
};

} // namespace biosph::physics
