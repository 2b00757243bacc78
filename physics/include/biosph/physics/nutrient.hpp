#pragma once
// Nutrient in the biofilm (MODEL.md sec. 8; the paper's Eqs. 11, 16, 17): diffusion-reaction
// with Monod uptake over biofilm particles.
//
//   mu(C)   = Y K1 C / (K2 + C)                      specific growth rate [1/s] (Eq. 11, erratum)
//   dC/dt   = D (lap C) - mu(C) X / Y                uptake removes nutrient (Eq. 17, erratum)
//   (lap C)_a = sum_b 2 V_b (C_a - C_b) (r_ab . grad_a W_ab) / (r^2 + eps)    (Eq. 4), b biofilm
//
// The field stored is c = C / C_f (the paper's figures show it): dc/dt = D lap c - q(c), with
// q(c) = K1 X c / (K2 + C_f c) [1/s]. Only biofilm neighbours take part, so no nutrient flows
// through a wall (the substratum is no-flux); boundary particles (NutrientBoundary: a biofilm
// particle with fluid in its support, or on the free surface of a body without a resolved
// fluid) hold c = 1, the well-mixed bulk. c >= 0 is kept by a clamp.

#include "biosph/physics/schema.hpp"
#include "biosph/physics/stage.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <span>

namespace biosph::physics {

namespace field {
// clang-format off
struct NutrientRatio    : Field<Shape::scalar>           { static constexpr const char* name = "nutrient"; static constexpr const char* units = "C/C_f"; };
struct NutrientRate     : Field<Shape::scalar>           { static constexpr const char* name = "nutrient_rate"; static constexpr const char* units = "1/s (of C/C_f)"; };
// X, the biomass per volume; the nutrient module starts it at nutrient.biomass (MODEL.md sec. 6)
struct Biomass          : Field<Shape::scalar>           { static constexpr const char* name = "biomass"; static constexpr const char* units = "kg/m^3"; };
struct GrowthRate       : Field<Shape::scalar>           { static constexpr const char* name = "growth_rate"; static constexpr const char* units = "1/s"; };
// 1 where c is held at the bulk value (free surface or fluid interface), else 0
struct NutrientBoundary : Field<Shape::scalar, FieldKind::u8> { static constexpr const char* name = "nutrient_boundary"; static constexpr const char* units = "1 held at C_f"; };
// clang-format on
} // namespace field

/// How the quasi-steady field is reached (docs/nutrient.md compares them).
enum class NutrientSolver { direct, pseudo_time };
/// How the free surface of a body without a resolved fluid is found (physics/surface.hpp).
enum class SurfaceMethod { neighbours, alpha_shape };

/// The case file's [nutrient] (MODEL.md sec. 8). The Monod constants default to the paper's
/// example 3.3 (Table 3) in SI units; D is assumed (the paper does not give it).
struct NutrientParams {
  double diffusivity = 1e-9;            ///< D [m^2/s] (assumed, MODEL.md sec. 8)
  double max_uptake_rate = 0.12 / 3600; ///< K1 [1/s] (the paper's 0.12 1/h)
  double half_saturation = 4e-3;        ///< K2 [kg/m^3] (4e-18 g/um^3)
  double bulk_concentration = 3e-3;     ///< C_f [kg/m^3] (3e-18 g/um^3)
  double yield = 1;                     ///< Y [1]
  double biomass = 0;                   ///< X [kg/m^3]; 0: the biofilm's density
  NutrientSolver solver = NutrientSolver::direct;
  double tolerance = 1e-8;              ///< on the field's error, in C/C_f
  std::int64_t max_iterations = 200000; ///< of either solver
  SurfaceMethod surface = SurfaceMethod::neighbours;
  double alpha = 1.5; ///< the alpha shape's radius, in dx

  /// q(c) = K1 X c / (K2 + C_f c) [1/s]: the uptake of c = C / C_f per unit time (mu X / Y / C_f).
  template <class V>
  V uptake(const V& c, const V& X) const {
    using S = kernels::scalar_t<V>;
    return V(S(max_uptake_rate)) * X * c / (V(S(half_saturation)) + V(S(bulk_concentration)) * c);
  }
  /// dq/dc, for the Newton iterations of the direct solve.
  double uptake_slope(double c, double X) const {
    const double d = half_saturation + bulk_concentration * c;
    return max_uptake_rate * X * half_saturation / (d * d);
  }
  /// mu(C) = Y K1 C / (K2 + C) at c = C / C_f [1/s] (Eq. 11 with MODEL.md's units).
  double growth_rate(double c) const {
    const double C = bulk_concentration * std::max(c, 0.0);
    return yield * max_uptake_rate * C / (half_saturation + C);
  }

  static const schema::Table<NutrientParams>& table() {
    using namespace schema;
    using N = NutrientParams;
    static const Table<N> t{
        "nutrient",
        {number("diffusivity", &N::diffusivity, positive(), "m^2/s",
                "D in the biofilm (assumed: the paper does not give it; MODEL.md sec. 8)"),
         number("max_uptake_rate", &N::max_uptake_rate, at_least(0), "1/s",
                "K1 of the Monod law (Eq. 11; the paper's 0.12 1/h)"),
         number("half_saturation", &N::half_saturation, at_least(0), "kg/m^3",
                "K2 of the Monod law (the paper's 4e-18 g/um^3)"),
         number("bulk_concentration", &N::bulk_concentration, positive(), "kg/m^3",
                "C_f, the well-mixed fluid's concentration, held at the biofilm's surface"),
         number("yield", &N::yield, positive(), "", "Y, biomass made per nutrient taken up"),
         zero_means(number("biomass", &N::biomass, at_least(0), "kg/m^3",
                           "X, the biomass per volume of biofilm; 0 takes solid.density"),
                    "solid.density"),
         choice("solver", &N::solver, {"direct", "pseudo_time"},
                "how the quasi-steady field is reached: a sparse solve with Newton iterations "
                "on the Monod term, or explicit pseudo-time steps of Eq. 41 (docs/nutrient.md)"),
         number("tolerance", &N::tolerance, between(0, 1e-2, true), "C/C_f",
                "the quasi-steady solve stops when the field's estimated error is below this"),
         integer("max_iterations", &N::max_iterations, between(1, 1e9), "",
                 "of either solver; not converged by then is an error"),
         choice("surface", &N::surface, {"neighbours", "alpha_shape"},
                "how the free surface (held at C_f) of a body without fluid around it is "
                "found: the renormalisation matrix and an umbrella scan (Marrone et al. 2010), "
                "or the alpha shape of the particles (CGAL; the paper's way)"),
         number("alpha", &N::alpha, between(0.5, 10), "dx",
                "the alpha shape's radius (surface = \"alpha_shape\")")}};
    return t;
  }
};

/// sum over the lattice points b != a of spacing dx within the kernel's support of
/// dx^Dim term(r^2, F(r)): a sum over a full support inside a body made on that lattice.
template <kernels::Real T, int Dim, class Term>
double lattice_support_sum(const kernels::SmoothingKernel<T, Dim>& kernel, double dx, Term&& term) {
  const int reach = int(std::ceil(double(kernel.support()) / dx));
  double sum = 0;
  std::array<int, 3> k{};
  for (k[0] = -reach; k[0] <= reach; ++k[0])
    for (k[1] = -reach; k[1] <= reach; ++k[1])
      for (k[2] = (Dim == 3 ? -reach : 0); k[2] <= (Dim == 3 ? reach : 0); ++k[2]) {
        double r2 = 0;
        for (int d = 0; d < Dim; ++d)
          r2 += double(k[std::size_t(d)]) * double(k[std::size_t(d)]) * dx * dx;
        if (r2 > 0)
          sum += std::pow(dx, Dim) * term(r2, double(kernel(T(r2)).f));
      }
  return sum;
}

/// sum_b V_b F_ab r^2 / (r^2 + eps) over a full lattice support (F = W'(r)/r): what Eq. 4's
/// weights add up to inside a body made on that lattice.
template <kernels::Real T, int Dim>
double full_support_weight(const kernels::SmoothingKernel<T, Dim>& kernel, double dx) {
  const double eps = 0.01 * double(kernel.h()) * double(kernel.h());
  return lattice_support_sum(kernel, dx,
                             [eps](double r2, double F) { return F * r2 / (r2 + eps); });
}

/// The pair evaluator of dc/dt (Eq. 17): the Laplacian over biofilm neighbours (V_b = 0 for any
/// other neighbour), then at a's store the uptake; boundary and non-biofilm particles get 0.
///
/// The bulk beyond the surface: a free particle near the boundary (a boundary particle in its
/// support) misses the part of its support that lies outside the body, where the fluid is
/// well mixed at c = 1 (MODEL.md sec. 8). Its Laplacian takes that part at c = 1:
/// 2 (c_a - 1) (S_full - S_a), with S_a = sum_b V_b F_ab r^2 / (r^2 + eps) over the biofilm and
/// wall neighbours it has (walls fill their space but pass no nutrient) and S_full the same over
/// a full support (full_support_weight). Without it the truncated sum makes the field's error
/// first order in dx next to the boundary (docs/nutrient.md, "The bulk beyond the surface").
template <kernels::Real T, int Dim>
struct NutrientRateEval {
  static constexpr int terms = 3;
  static constexpr kernels::KernelTerms kernel_terms = kernels::KernelTerms::gradient;
  const T* mass;
  const T* density;
  const std::uint8_t* phase;
  const T* c;
  const T* biomass;
  const std::uint8_t* boundary;
  T* rate;
  NutrientParams params;
  T eps;      ///< 0.01 h^2
  T full = 0; ///< S_full (full_support_weight); 0 leaves the bulk term out

  template <class V>
  struct Side {
    V exchange, filled, c, held; ///< V_b of a biofilm / a biofilm or wall particle, else 0
  };
  template <class Ld>
  Side<typename Ld::value_type> load(std::size_t k, const Ld& ld) const {
    using V = typename Ld::value_type;
    const V ph = ld(phase, k);
    const V volume = ld(mass, k) / ld(density, k);
    const V biofilm = phase_weight(ph, kernels::Phase::biofilm);
    const V wall = phase_weight(ph, kernels::Phase::wall);
    return {biofilm * volume, (biofilm + wall) * volume, ld(c, k), ld(boundary, k)};
  }
  template <class V>
  std::array<V, terms> operator()(const kernels::Pair<V, Dim>& p, const Side<V>& a,
                                  const Side<V>& b) const {
    const V weight = p.f * p.r2 / (p.r2 + V(eps));
    return {V(T(2)) * b.exchange * (a.c - b.c) * weight, b.filled * weight, b.held};
  }
  void store(std::size_t a, const std::array<T, terms>& s) const {
    const bool free = phase[a] == std::uint8_t(kernels::Phase::biofilm) && !boundary[a];
    if (!free) {
      rate[a] = T(0);
      return;
    }
    T lap = s[0];
    if (s[2] > T(0))
      lap += T(2) * (c[a] - T(1)) * std::min(full - s[1], T(0));
    rate[a] = T(params.diffusivity) * lap - params.uptake(c[a], biomass[a]);
  }
};

/// The largest |dc/dt| at a free biofilm particle over the largest q(1) there (the uptake at
/// the bulk value): 0 at the quasi-steady state; the largest |dc/dt| itself where nothing is
/// taken up. What nutrient_residual returns and the monitor's nutrient_residual column shows,
/// from the rates of the last pass.
template <kernels::Real T>
double nutrient_imbalance(std::span<const std::uint8_t> phase,
                          std::span<const std::uint8_t> boundary, std::span<const T> rate,
                          std::span<const T> biomass, const NutrientParams& params) {
  double worst = 0, scale = 0;
  for (std::size_t i = 0; i < phase.size(); ++i)
    if (phase[i] == std::uint8_t(kernels::Phase::biofilm) && !boundary[i]) {
      worst = std::max(worst, std::abs(double(rate[i])));
      scale = std::max(scale, params.uptake(1.0, double(biomass[i])));
    }
  return scale > 0 ? worst / scale : worst;
}

template <kernels::Real T, int Dim>
using NutrientRateView =
    kernels::View<T, Dim, kernels::In<field::Position>, kernels::In<field::Mass>,
                  kernels::In<field::Density>, kernels::In<field::PhaseTag>,
                  kernels::In<field::NutrientRatio>, kernels::In<field::Biomass>,
                  kernels::In<field::NutrientBoundary>, kernels::Out<field::NutrientRate>>;

/// dc/dt (Eq. 17) for the particles of `block` (src/nutrient.cpp compiles it).
template <kernels::Real T, int Dim>
void nutrient_rate(const kernels::CellList<T, Dim>& cells,
                   const kernels::SmoothingKernel<T, Dim>& kernel,
                   const NutrientRateView<T, Dim>& view, const NutrientParams& params, double full,
                   kernels::Backend backend, CellBlock block);

/// The rate stage: dc/dt at the half step, which the integrator adds to c (Eq. 37).
template <kernels::Real T, int Dim>
struct NutrientRateStage {
  using view_type = NutrientRateView<T, Dim>;
  static constexpr const char* name = "nutrient_rate";
  kernels::SmoothingKernel<T, Dim> kernel;
  NutrientParams params;
  double full = 0; ///< full_support_weight(kernel, dx)
  kernels::Backend backend = kernels::Backend::simd;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    nutrient_rate(cells, kernel, v, params, full, backend, block);
  }
};

/// After an update of c: c >= 0, c = 1 at boundary particles, and mu(c) for the output.
template <kernels::Real T, int Dim>
struct NutrientState {
  using view_type =
      kernels::View<T, Dim, kernels::In<field::PhaseTag>, kernels::In<field::NutrientBoundary>,
                    kernels::Out<field::NutrientRatio>, kernels::Out<field::GrowthRate>>;
  static constexpr const char* name = "nutrient_state";
  static constexpr Granularity granularity = Granularity::particles;
  NutrientParams params;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    const auto [first, last] = particle_range(cells, block);
    apply(v, first, last);
  }
  void apply(const view_type& v, std::size_t first, std::size_t last) const {
    const std::uint8_t* phase = v.template get<field::PhaseTag>();
    const std::uint8_t* boundary = v.template get<field::NutrientBoundary>();
    T* c = v.template get<field::NutrientRatio>();
    T* mu = v.template get<field::GrowthRate>();
    for (std::size_t i = first; i < last; ++i) {
      if (phase[i] != std::uint8_t(kernels::Phase::biofilm)) {
        mu[i] = T(0);
        continue;
      }
      c[i] = boundary[i] ? T(1) : std::max(c[i], T(0));
      mu[i] = T(params.growth_rate(double(c[i])));
    }
  }
};

} // namespace biosph::physics
