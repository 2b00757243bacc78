#pragma once
// The nutrient module: diffusion-reaction with Monod uptake in the biofilm (MODEL.md sec. 8,
// physics/nutrient.hpp), on the velocity-Verlet integrator (physics/module.hpp says what a
// module is; docs/adding-a-module.md walks through this one):
//   rates (n+1/2):  dc/dt = D lap c - q(c) over biofilm neighbours (one pair pass)
//   update:         c += dt dc/dt (Eq. 37)
//   state (n+1):    the boundary marked again after a re-sort (fluid interface or free
//                   surface), then c >= 0, c = 1 there, and mu(c)
// A case runs it when it has biofilm particles and a [nutrient] table. The quasi-steady field
// that growth needs is solved apart (graph/nutrient_solve.hpp), not by these stages.

#include "biosph/physics/module.hpp"
#include "biosph/physics/nutrient.hpp"
#include "biosph/physics/nutrient_solve.hpp"
#include "biosph/physics/solid_module.hpp"

#include <algorithm>
#include <limits>
#include <memory>

namespace biosph::physics {

struct NutrientModule {
  static constexpr const char* name = "nutrient";
  using params_type = NutrientParams;
  NutrientParams params;

  static bool enabled(const CaseShape& s) { return s.has_solid && s.has_section("nutrient"); }

  std::vector<schema::Problem> check(const CaseShape& s) const {
    std::vector<schema::Problem> out;
    if (s.has_section("nutrient") && !s.has_solid)
      out.push_back({"nutrient.diffusivity",
                     "[nutrient] needs biofilm particles to diffuse in (a geometry entry with "
                     "phase = \"biofilm\")"});
    return out;
  }

  static std::vector<std::string> snapshot_fields() {
    return {field::NutrientRatio::name, field::GrowthRate::name, field::Biomass::name,
            field::NutrientBoundary::name};
  }
  static std::vector<std::string> monitor_quantities() {
    return {"nutrient_mean", "nutrient_min", "uptake_rate", "nutrient_residual"};
  }

  /// X of the biofilm: nutrient.biomass, or the solid's density when it is 0.
  template <kernels::Real T, int Dim>
  double biomass(const ModelContext<T, Dim>& ctx) const {
    if (params.biomass > 0)
      return params.biomass;
    if (const auto* solid = ctx.template find<SolidModule>())
      return solid->rho0;
    throw std::invalid_argument("nutrient: biomass is 0 and no solid gives a density for it");
  }

  /// c = 1 (the bulk value) and X on every biofilm particle.
  template <kernels::Real T, int Dim>
  void start(kernels::ParticleBuffer<T, Dim>& buf, ModelContext<T, Dim>& ctx) const {
    buf.template add<field::NutrientRatio>();
    buf.template add<field::Biomass>();
    buf.template add<field::NutrientBoundary>();
    buf.template add<field::GrowthRate>();
    const auto phase = buf.template span<field::PhaseTag>();
    auto c = buf.template span<field::NutrientRatio>();
    auto X = buf.template span<field::Biomass>();
    auto mu = buf.template span<field::GrowthRate>();
    const T x = T(biomass(ctx));
    for (std::size_t i = 0; i < buf.size(); ++i)
      if (phase[i] == std::uint8_t(kernels::Phase::biofilm)) {
        c[i] = T(1);
        X[i] = x;
        mu[i] = T(params.growth_rate(1.0));
      }
  }

  template <class Integrator, kernels::Real T, int Dim>
  void install(Integrator& vv, const ModelContext<T, Dim>& ctx) const {
    const auto w = ctx.disc.kernel();
    vv.add_rate_stage(
        NutrientRateStage<T, Dim>{w, params, full_support_weight(w, double(ctx.disc.dx))});
    vv.template add_update<field::NutrientRatio, field::NutrientRate>();
    vv.add_state_stage(NutrientBoundaryStage<T, Dim>{w, params, ctx.domain, double(ctx.disc.dx)});
    vv.add_state_stage(NutrientState<T, Dim>{params});
  }

  /// Eq. 41: 0.125 h^2 / D.
  template <kernels::Real T, int Dim>
  TimeStepPart time_step(const ModelContext<T, Dim>& ctx) const {
    TimeStepPart p;
    p.h = double(ctx.disc.kernel().h());
    p.diffusivity = params.diffusivity;
    return p;
  }

  template <kernels::Real T, int Dim>
  class Monitor final : public MonitorPart<T, Dim> {
   public:
    explicit Monitor(NutrientParams p)
        : p_(p) {}
    std::vector<std::string> columns() const override {
      return {"nutrient_mean [C/C_f]", "nutrient_min [C/C_f]",
              std::string("uptake_rate [kg/s") + (Dim == 2 ? "/m]" : "]"), "nutrient_residual [1]"};
    }
    /// Means over biofilm particles weighted by volume; the residual is nutrient_residual's
    /// measure of the rate the last step computed (0 at the quasi-steady state).
    void sample(const kernels::ParticleBuffer<T, Dim>& buf, double,
                std::vector<double>& row) override {
      const auto phase = buf.template span<field::PhaseTag>();
      const auto m = buf.template span<field::Mass>();
      const auto rho = buf.template span<field::Density>();
      const auto c = buf.template span<field::NutrientRatio>();
      const auto X = buf.template span<field::Biomass>();
      double volume = 0, sum = 0, low = std::numeric_limits<double>::infinity(), uptake = 0;
      for (std::size_t i = 0; i < buf.size(); ++i) {
        if (phase[i] != std::uint8_t(kernels::Phase::biofilm))
          continue;
        const double V = double(m[i]) / double(rho[i]);
        volume += V;
        sum += V * double(c[i]);
        low = std::min(low, double(c[i]));
        uptake += V * p_.bulk_concentration * p_.uptake(double(c[i]), double(X[i]));
      }
      row.push_back(volume > 0 ? sum / volume : 0);
      row.push_back(volume > 0 ? low : 0);
      row.push_back(uptake);
      row.push_back(buf.template has<field::NutrientRate>()
                        ? nutrient_imbalance<T>(phase, buf.template span<field::NutrientBoundary>(),
                                                buf.template span<field::NutrientRate>(), X, p_)
                        : 0.0);
    }

   private:
    NutrientParams p_;
  };
  template <kernels::Real T, int Dim>
  std::unique_ptr<MonitorPart<T, Dim>> monitor(const ModelContext<T, Dim>&) const {
    return std::make_unique<Monitor<T, Dim>>(params);
  }
};

} // namespace biosph::physics
