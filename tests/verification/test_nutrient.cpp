// Nutrient diffusion-reaction with Monod uptake (MODEL.md sec. 8; VERIFICATION.md "Diffusion of
// a Gaussian", "Nutrient in a flat biofilm"): the transient field against the analytic Gaussian,
// the quasi-steady field against a 1D finite-difference oracle and the sphere's closed form,
// and the direct and pseudo-time solves against each other.

#include "biosph/graph/model.hpp"
#include "biosph/graph/nutrient_solve.hpp"
#include "biosph/physics/geometry.hpp"
#include "biosph/physics/surface.hpp"
#include "support/model.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <numeric>
#include <vector>

using namespace biosph;
using kernels::Phase;
namespace fld = physics::field;

namespace {

/// Particles on a lattice with a cell list sorted for them: what a quasi-steady solve takes.
template <int Dim>
struct Body {
  physics::Domain domain;
  double dx;
  kernels::SmoothingKernel<double, Dim> kernel;
  kernels::ParticleBuffer<double, Dim> buf;
  kernels::CellList<double, Dim> cells;

  Body(const physics::ParticleSet<double, Dim>& set, const physics::Domain& d, double spacing)
      : domain(d)
      , dx(spacing)
      , kernel(physics::Discretisation<double, Dim>(resolution(spacing), 0).kernel())
      , cells(physics::Discretisation<double, Dim>(resolution(spacing), 0).grid(d)) {
    set.write(buf);
    cells.rebuild(buf);
  }
  static physics::Resolution resolution(double spacing) {
    physics::Resolution r;
    r.dx = spacing;
    return r;
  }
  physics::NutrientSolveReport solve(physics::NutrientParams p) {
    buf.template add<fld::Biomass>();
    auto X = buf.template span<fld::Biomass>();
    auto c = buf.template span<fld::NutrientRatio>();
    for (std::size_t i = 0; i < buf.size(); ++i) {
      X[i] = p.biomass;
      c[i] = 1;
    }
    return graph::solve_quasi_steady_nutrient(cells, kernel, buf, p, domain, dx);
  }
  double x(std::size_t i, int a) const { return buf.template span<fld::Position>(a)[i]; }
  bool biofilm(std::size_t i) const {
    return buf.template span<fld::PhaseTag>()[i] == std::uint8_t(Phase::biofilm);
  }
};

/// The paper's example 3.3 constants (MODEL.md sec. 8) with D = 1e-9 m^2/s.
physics::NutrientParams paper_constants() {
  physics::NutrientParams p;
  p.biomass = 30;
  return p;
}

/// D C'' = q(C) on [0, L], C'(0) = 0, C(L) = C_f, by finite differences on n nodes with Newton
/// iterations (VERIFICATION.md's oracle): C/C_f at the nodes z_k = k L / (n - 1).
std::vector<double> flat_film_oracle(const physics::NutrientParams& p, double L, std::size_t n) {
  const double dz = L / double(n - 1), k2 = p.diffusivity / (dz * dz);
  const std::size_t m = n - 1; // unknowns 0 .. m-1; c[m] = 1
  std::vector<double> c(n, 1.0), lower(m), diag(m), upper(m), rhs(m);
  for (int it = 0; it < 50; ++it) {
    // Newton on F_k = D (c_k-1 - 2 c_k + c_k+1) / dz^2 - q(c_k), mirrored at z = 0 (C' = 0)
    for (std::size_t k = 0; k < m; ++k) {
      const double left = k == 0 ? c[1] : c[k - 1];
      rhs[k] = -(k2 * (left - 2 * c[k] + c[k + 1]) - p.uptake(c[k], p.biomass));
      diag[k] = -2 * k2 - p.uptake_slope(c[k], p.biomass);
      lower[k] = k == 0 ? 0 : k2;
      upper[k] = k + 1 < m ? (k == 0 ? 2 * k2 : k2) : 0;
    }
    for (std::size_t k = 1; k < m; ++k) { // Thomas algorithm
      const double f = lower[k] / diag[k - 1];
      diag[k] -= f * upper[k - 1];
      rhs[k] -= f * rhs[k - 1];
    }
    double change = 0, next = 0;
    for (std::size_t k = m; k-- > 0;) {
      const double delta = (rhs[k] - (k + 1 < m ? upper[k] * next : 0)) / diag[k];
      next = delta;
      c[k] += delta;
      change = std::max(change, std::abs(delta));
    }
    if (change < 1e-13)
      break;
  }
  return c;
}

double interpolate(const std::vector<double>& c, double L, double z) {
  const double s = std::clamp(z / L, 0.0, 1.0) * double(c.size() - 1);
  const std::size_t k = std::min(std::size_t(s), c.size() - 2);
  return c[k] + (s - double(k)) * (c[k + 1] - c[k]);
}

/// A film of `across` particles on a wall, periodic along x, 2D.
Body<2> flat_film(double thickness, int across) {
  const double dx = thickness / across;
  const double width = 12 * dx;
  physics::ParticleSet<double, 2> set;
  set.add_box({0, 0}, {width, thickness}, dx, Phase::biofilm, 30);
  physics::Sides<2> below;
  below.lower[1] = true;
  set.add_walls({0, 0}, {width, thickness}, dx, 3, below, 30);
  physics::Domain d;
  d.lower = {0, -4 * dx, 0};
  d.upper = {width, thickness + 4 * dx, 0};
  d.periodic = {true, false, false};
  return Body<2>(set, d, dx);
}

struct FilmResult {
  double worst = 0;       // max |c - oracle| over the film's particles
  double worst_at = 0;    // where, in dx
  double flux = 0;        // nutrient taken up below the held layer, per width [kg/m^2/s]
  double oracle_flux = 0; // D dC/dz at the oracle's surface
  double top = 0;         // the held layer's height
  physics::NutrientSolveReport report;
};

FilmResult film_against_oracle(double thickness, int across, physics::NutrientParams p) {
  auto body = flat_film(thickness, across);
  FilmResult r;
  r.report = body.solve(p);
  const auto boundary = body.buf.span<fld::NutrientBoundary>();
  r.top = -1;
  for (std::size_t i = 0; i < body.buf.size(); ++i)
    if (boundary[i])
      r.top = std::max(r.top, body.x(i, 1));
  // the held layer is the top one and nothing else
  for (std::size_t i = 0; i < body.buf.size(); ++i)
    if (body.biofilm(i))
      CHECK(bool(boundary[i]) == (body.x(i, 1) > thickness - body.dx));
  // c = C_f at the held layer's centres, no flux at the wall's face (z = 0)
  const auto oracle = flat_film_oracle(p, r.top, 10001);
  const auto c = body.buf.span<fld::NutrientRatio>();
  // the uptake below the held layer's centres: the free particles', and the lower half of the
  // held layer's (each particle stands for a cell dx wide around it)
  double uptake = 0;
  for (std::size_t i = 0; i < body.buf.size(); ++i)
    if (body.biofilm(i)) {
      {
        const double e = std::abs(c[i] - interpolate(oracle, r.top, body.x(i, 1)));
        if (e > r.worst)
          r.worst_at = body.x(i, 1) / body.dx;
        r.worst = std::max(r.worst, e);
      }
      uptake += (boundary[i] ? 0.5 : 1.0) * body.dx * body.dx * p.bulk_concentration *
                p.uptake(c[i], p.biomass);
    }
  r.flux = uptake / body.domain.length(0);
  // the oracle's flux through z = top, D dC/dz there
  const double dz = r.top / double(oracle.size() - 1);
  r.oracle_flux =
      p.diffusivity * p.bulk_concentration * (oracle.back() - oracle[oracle.size() - 2]) / dz;
  return r;
}

} // namespace

// The oracle's surface is the held layer's centres (z = top), its no-flux wall the wall's face
// (z = 0): each particle stands for a cell dx wide around it. The error is first order in dx,
// largest one spacing below the held layer (the kink of the field at the surface, smoothed by
// the kernel): the deep film is 1.08 % off at 20 across, 0.55 % at 40 and 0.28 % at 80
// (docs/nutrient.md), so the 1 % holds for it from 40 across.
TEST_CASE("nutrient: a flat film on a no-flux wall matches the 1D oracle within 1 % "
          "(VERIFICATION.md)") {
  const auto p = paper_constants();
  struct Film {
    double L;
    int across;
  };
  for (const auto f : {Film{30e-6, 20}, Film{150e-6, 40}}) {
    CAPTURE(f.L);
    const auto r = film_against_oracle(f.L, f.across, p);
    MESSAGE("film ", f.L * 1e6, " um at ", f.across, " across: max |c - oracle| = ", r.worst,
            " at z = ", r.worst_at, " dx, ", r.report.iterations, " Newton iterations, residual ",
            r.report.residual, ", flux ", r.flux, " against the oracle's ", r.oracle_flux,
            " kg/m^2/s");
    CHECK(r.report.converged);
    CHECK(r.worst < 0.01);
    CHECK(std::abs(r.flux / r.oracle_flux - 1) < 0.01);
  }
  // a deep film (300 um, 5.5 penetration depths of 55 um) takes up J_deep (VERIFICATION.md)
  const auto r = film_against_oracle(300e-6, 40, p);
  const double Cf = p.bulk_concentration, K2 = p.half_saturation;
  const double J = std::sqrt(2 * p.diffusivity * p.max_uptake_rate * p.biomass *
                             (Cf - K2 * std::log(1 + Cf / K2)));
  MESSAGE("deep film: J = ", r.flux, " against J_deep = ", J, " (", r.flux / J - 1,
          "), the oracle's ", r.oracle_flux);
  CHECK(std::abs(r.flux / J - 1) < 0.02);
}

TEST_CASE("nutrient: the direct and the pseudo-time solves reach the same field (1e-6)") {
  auto p = paper_constants();
  auto direct = flat_film(30e-6, 20);
  auto steps = flat_film(30e-6, 20);
  p.solver = physics::NutrientSolver::direct;
  const auto rd = direct.solve(p);
  p.solver = physics::NutrientSolver::pseudo_time;
  const auto rs = steps.solve(p);
  MESSAGE("direct: ", rd.iterations, " Newton iterations, ", rd.inner_iterations,
          " CG iterations; pseudo-time: ", rs.iterations, " steps, error estimate ", rs.error);
  const auto a = direct.buf.span<fld::NutrientRatio>(), b = steps.buf.span<fld::NutrientRatio>();
  double worst = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    worst = std::max(worst, std::abs(a[i] - b[i]));
  CHECK(worst < 1e-6);
  CHECK(rd.residual < 1e-6);
  CHECK(rs.residual < 1e-4);
}
