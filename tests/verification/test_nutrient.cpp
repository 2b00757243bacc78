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
#include <random>
#include <string>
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

namespace {

/// exp(-|x|^2 / (2 s^2)) (s0 / s)^d summed over the periodic images, s^2 = s0^2 + 2 D t.
template <int Dim>
double periodic_gaussian(const std::array<double, Dim>& x, double L, double s0, double D,
                         double t) {
  const double s2 = s0 * s0 + 2 * D * t;
  double sum = 0;
  std::array<int, 3> k{};
  for (k[0] = -2; k[0] <= 2; ++k[0])
    for (k[1] = -2; k[1] <= 2; ++k[1])
      for (k[2] = (Dim == 3 ? -2 : 0); k[2] <= (Dim == 3 ? 2 : 0); ++k[2]) {
        double r2 = 0;
        for (int d = 0; d < Dim; ++d) {
          const double y = x[std::size_t(d)] - L / 2 + k[std::size_t(d)] * L;
          r2 += y * y;
        }
        sum += std::exp(-r2 / (2 * s2));
      }
  return sum * std::pow(s0 * s0 / s2, Dim / 2.0);
}

/// -(1/d) sum_b V_b r^2 F r^2 / (r^2 + eps) over a full lattice support: Eq. 4's Laplacian of
/// |x|^2 / 2 over d, i.e. the factor by which the discrete operator on a lattice scales D (1 for
/// the continuum integral; eps and the lattice sum move it off 1).
template <int Dim>
double lattice_moment(double dx) {
  const auto kernel = physics::Discretisation<double, Dim>(Body<Dim>::resolution(dx), 0).kernel();
  const double eps = 0.01 * kernel.h() * kernel.h();
  return -physics::lattice_support_sum(kernel, dx, [eps](double r2, double F) {
    return r2 * F * r2 / (r2 + eps);
  }) / Dim;
}

/// The nutrient module alone on a periodic box of biofilm, from a Gaussian c, run by the
/// integrator to the time its variance has doubled: max |c - exact| (the peak is 1), the exact
/// one with D scaled by `scale`.
template <int Dim>
double gaussian_error(int across, bool scaled) {
  const double L = 100e-6, s0 = Dim == 2 ? 10e-6 : 15e-6, dx = L / across;
  physics::NutrientParams p;
  p.max_uptake_rate = 0; // diffusion only
  p.biomass = 30;
  kernels::GridSpec<double, Dim> box;
  for (int a = 0; a < Dim; ++a) {
    box.lower[a] = 0;
    box.upper[a] = L;
    box.periodic[a] = true;
  }
  graph::Model<double, Dim> model(test::setup(dx, box),
                                  physics::Modules::of(physics::NutrientModule{p}));
  physics::ParticleSet<double, Dim> set;
  std::array<double, Dim> lo{}, hi{};
  hi.fill(L);
  set.add_box(lo, hi, dx, Phase::biofilm, 30);
  kernels::ParticleBuffer<double, Dim> buf;
  set.write(buf);
  model.start(buf);
  auto at = [&](std::size_t i) {
    std::array<double, Dim> x;
    for (int a = 0; a < Dim; ++a)
      x[std::size_t(a)] = buf.template span<fld::Position>(a)[i];
    return x;
  };
  for (std::size_t i = 0; i < buf.size(); ++i)
    buf.template span<fld::NutrientRatio>()[i] =
        periodic_gaussian<Dim>(at(i), L, s0, p.diffusivity, 0);
  kernels::CellList<double, Dim> cells(model.ctx().grid);
  graph::VelocityVerlet<double, Dim> vv(buf, cells, model.integrator_settings());
  model.install(vv);
  vv.initialise();
  std::size_t held = 0;
  for (const auto b : buf.template span<fld::NutrientBoundary>())
    held += b;
  CHECK(held == 0); // a periodic box of biofilm has no surface
  const double t_end = s0 * s0 / (2 * p.diffusivity);
  const double dt_max = physics::stable_time_step(model.time_step_rule(), 0, 0);
  const auto steps = std::uint64_t(std::ceil(t_end / dt_max));
  for (std::uint64_t k = 0; k < steps; ++k)
    vv.step(t_end / double(steps));
  const double D = p.diffusivity * (scaled ? lattice_moment<Dim>(dx) : 1.0);
  double worst = 0;
  for (std::size_t i = 0; i < buf.size(); ++i)
    worst = std::max(worst, std::abs(buf.template span<fld::NutrientRatio>()[i] -
                                     periodic_gaussian<Dim>(at(i), L, s0, D, t_end)));
  return worst;
}

} // namespace

// At a fixed h/dx the discrete operator on a lattice scales D by its lattice moment m (the
// regularisation eps = 0.01 h^2 and the lattice sum: m - 1 = -0.48 % in 2D, +0.10 % in 3D at
// h = 1.5 dx): the error against the exact Gaussian falls to the floor that sets. Against the
// Gaussian with D m it falls as dx^2 (a second-order Laplacian, forward steps at dt ~ h^2),
// observed order > 1.8.
TEST_CASE("nutrient: a Gaussian diffuses as the analytic solution, second order in dx (2D, 3D)") {
  const std::array<int, 3> n2{40, 80, 160}, n3{24, 32, 48};
  std::array<double, 3> e2{}, e3{}, raw2{}, raw3{};
  for (std::size_t k = 0; k < 3; ++k) {
    e2[k] = gaussian_error<2>(n2[k], true);
    raw2[k] = gaussian_error<2>(n2[k], false);
    e3[k] = gaussian_error<3>(n3[k], true);
    raw3[k] = gaussian_error<3>(n3[k], false);
  }
  auto order = [](const std::array<double, 3>& e, const std::array<int, 3>& n, std::size_t k) {
    return std::log(e[k] / e[k + 1]) / std::log(double(n[k + 1]) / double(n[k]));
  };
  MESSAGE("lattice moment m - 1: 2D ", lattice_moment<2>(1.0) - 1, ", 3D ",
          lattice_moment<3>(1.0) - 1);
  MESSAGE("2D at 40/80/160 across, against D: ", raw2[0], " ", raw2[1], " ", raw2[2],
          "; against D m: ", e2[0], " ", e2[1], " ", e2[2], ", order ", order(e2, n2, 0), " ",
          order(e2, n2, 1));
  MESSAGE("3D at 24/32/48 across, against D: ", raw3[0], " ", raw3[1], " ", raw3[2],
          "; against D m: ", e3[0], " ", e3[1], " ", e3[2], ", order ", order(e3, n3, 0), " ",
          order(e3, n3, 1));
  CHECK(raw2[2] < 2e-3);
  CHECK(raw3[2] < 2e-3);
  for (std::size_t k = 0; k < 2; ++k) {
    CHECK(order(e2, n2, k) > 1.8);
    CHECK(order(e3, n3, k) > 1.8);
  }
}

namespace {

/// A body for the surface detectors: its particles, each one's depth below the analytic
/// surface, and whether its lattice site is exposed: one of its 2 Dim face neighbours on the
/// lattice lies outside the body (the truth; a jittered body keeps its unjittered sites').
struct SurfaceCase {
  const char* name;
  Body<3> body;
  std::vector<double> depth;
  std::vector<std::uint8_t> exposed;
};

/// Depth and exposure of every particle of s, by id, from `inside` (signed depth of a point).
template <class Inside>
void grade(SurfaceCase& s, const std::vector<std::array<double, 3>>& sites, Inside&& depth_of) {
  const auto id = s.body.buf.span<fld::Id>();
  for (std::size_t i = 0; i < s.body.buf.size(); ++i) {
    const auto x = sites[id[i]];
    s.depth.push_back(depth_of(x));
    bool open = false;
    for (int a = 0; a < 3; ++a)
      for (const double step : {-s.body.dx, s.body.dx}) {
        auto y = x;
        y[std::size_t(a)] += step;
        open |= depth_of(y) < 0;
      }
    s.exposed.push_back(s.body.biofilm(i) && open);
  }
}

/// A sphere of radius R (lattice, or jittered by up to 0.15 dx on each axis) in an empty box.
SurfaceCase sphere_case(const char* name, double dx, double R, double jitter) {
  physics::ParticleSet<double, 3> set;
  set.add_box({-R, -R, -R}, {R, R, R}, dx, Phase::biofilm, 30);
  physics::Domain d;
  d.lower = {-R - 4 * dx, -R - 4 * dx, -R - 4 * dx};
  d.upper = {R + 4 * dx, R + 4 * dx, R + 4 * dx};
  kernels::ParticleBuffer<double, 3> tmp;
  set.write(tmp);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-jitter * dx, jitter * dx);
  auto depth_of = [R](const std::array<double, 3>& x) { return R - std::hypot(x[0], x[1], x[2]); };
  physics::ParticleSet<double, 3> kept;
  std::vector<std::array<double, 3>> sites;
  for (std::size_t i = 0; i < tmp.size(); ++i) {
    std::array<double, 3> x{};
    for (int a = 0; a < 3; ++a)
      x[std::size_t(a)] = tmp.span<fld::Position>(a)[i];
    if (depth_of(x) < 0)
      continue;
    sites.push_back(x);
    for (auto& v : x)
      v += u(rng);
    kept.add_point(x, Phase::biofilm, 30, dx);
  }
  SurfaceCase s{name, Body<3>(kept, d, dx), {}, {}};
  grade(s, sites, depth_of);
  return s;
}

/// A dome 30 dx high and 20 dx wide on a wall, periodic laterally (example 3.3's colony).
SurfaceCase dome_case(double dx) {
  const double a = 10 * dx, c = 30 * dx, W = 2 * a + 8 * dx;
  physics::ParticleSet<double, 3> set;
  set.add_half_ellipsoid({0, 0, 0}, {a, a, c}, 2, dx, Phase::biofilm, 30);
  physics::Sides<3> below;
  below.lower[2] = true;
  set.add_walls({-W / 2, -W / 2, 0}, {W / 2, W / 2, c + 4 * dx}, dx, 3, below, 30);
  physics::Domain d;
  d.lower = {-W / 2, -W / 2, -4 * dx};
  d.upper = {W / 2, W / 2, c + 4 * dx};
  d.periodic = {true, true, false};
  kernels::ParticleBuffer<double, 3> tmp;
  set.write(tmp);
  std::vector<std::array<double, 3>> sites;
  for (std::size_t i = 0; i < tmp.size(); ++i)
    sites.push_back({tmp.span<fld::Position>(0)[i], tmp.span<fld::Position>(1)[i],
                     tmp.span<fld::Position>(2)[i]});
  // the depth along the normal to first order, (1 - r_e) / |grad r_e|; below the base plane is
  // the wall, not outside
  auto depth_of = [a, c](const std::array<double, 3>& p) {
    if (p[2] < 0)
      return 1.0;
    const double x = p[0] / a, y = p[1] / a, z = p[2] / c;
    const double re = std::sqrt(x * x + y * y + z * z);
    const double g =
        std::sqrt(x * x / (a * a) + y * y / (a * a) + z * z / (c * c)) / std::max(re, 1e-12);
    return (1 - re) / g;
  };
  SurfaceCase s{"dome on a wall", Body<3>(set, d, dx), {}, {}};
  grade(s, sites, depth_of);
  return s;
}

struct Detection {
  std::size_t exposed = 0, found = 0, missed = 0, extra = 0, deep = 0;
};

/// Against the exposed sites: how many found, the exposed ones missed, the found ones that are
/// not exposed, and the found ones deeper than 1.5 dx.
Detection score(const SurfaceCase& s, const std::vector<std::uint8_t>& found) {
  Detection d;
  for (std::size_t i = 0; i < found.size(); ++i) {
    if (!s.body.biofilm(i))
      continue;
    d.exposed += s.exposed[i];
    d.found += found[i];
    d.missed += s.exposed[i] && !found[i];
    d.extra += found[i] && !s.exposed[i];
    d.deep += found[i] && s.depth[i] > 1.5 * s.body.dx;
  }
  return d;
}

} // namespace

// docs/nutrient.md has this test's table (radius and half-width 10 dx, alpha = 1.5 dx).
TEST_CASE("nutrient: the free-surface detectors on a lattice sphere, a dome on a wall and a "
          "jittered sphere") {
  const double dx = 1e-6;
  std::vector<SurfaceCase> cases;
  cases.push_back(sphere_case("lattice sphere", dx, 10 * dx, 0));
  cases.push_back(dome_case(dx));
  cases.push_back(sphere_case("jittered sphere", dx, 10 * dx, 0.15));
  for (auto& s : cases) {
    auto view = physics::make_view<physics::NutrientBoundaryView<double, 3>>(s.body.buf);
    const auto body = physics::body_arrays(view);
    const auto by_neighbours =
        score(s, physics::free_surface_by_neighbours(s.body.cells, s.body.kernel, body));
    const auto by_alpha =
        score(s, physics::free_surface_by_alpha_shape(body, 1.5 * dx, s.body.domain));
    auto line = [](const Detection& d) {
      return std::to_string(d.found) + " found, " + std::to_string(d.missed) + " missed, " +
             std::to_string(d.extra) + " not exposed, " + std::to_string(d.deep) + " deeper";
    };
    MESSAGE(std::string(s.name), ": ", by_neighbours.exposed, " exposed; neighbours ",
            line(by_neighbours), "; alpha shape ", line(by_alpha));
    // the neighbour detector holds every exposed particle and none deeper than 1.5 dx (it
    // holds a few second-layer ones besides, at steps of the lattice surface)
    CHECK(by_neighbours.missed == 0);
    CHECK(by_neighbours.deep == 0);
    CHECK(by_alpha.deep == 0);
    if (std::string(s.name) != "jittered sphere") { // on a lattice: exactly the exposed set
      CHECK(by_alpha.missed == 0);
      CHECK(by_alpha.extra == 0);
    }
  }
}

// First-order uptake (K2 >> C) in a sphere of biofilm in a bath at C_f (VERIFICATION.md's
// reference): C(r) = C_f R sinh(r / lambda) / (r sinh(R / lambda)), lambda = sqrt(D K2 / (K1 X)),
// with R / lambda = 3. R is where the field is held: the mean radius of the particles the
// neighbour detector holds at C_f. The error falls as dx^2 (a smooth field, a second-order
// Laplacian): 9.6 %, 4.3 % and 2.3 % at R = 12, 18 and 24 dx, so the 1 % needs some
// 37 dx (210,000 particles), beyond this suite's budget (docs/nutrient.md).
TEST_CASE("nutrient: a sphere with first-order uptake converges to the closed form (3D)") {
  const double dx = 1e-6;
  const std::array<int, 3> n{12, 18, 24};
  std::array<double, 3> error{};
  for (std::size_t k = 0; k < 3; ++k) {
    const double R0 = n[k] * dx;
    auto s = sphere_case("sphere", dx, R0, 0);
    auto p = paper_constants();
    const double lambda = R0 / 3;
    p.bulk_concentration = 1e-5;
    p.half_saturation = lambda * lambda * p.max_uptake_rate * p.biomass / p.diffusivity;
    const auto report = s.body.solve(p);
    CHECK(report.converged);
    const auto held = s.body.buf.span<fld::NutrientBoundary>();
    const auto c = s.body.buf.span<fld::NutrientRatio>();
    double R = 0;
    std::size_t count = 0;
    for (std::size_t i = 0; i < s.body.buf.size(); ++i)
      if (held[i]) {
        R += R0 - s.depth[i];
        ++count;
      }
    R /= double(count);
    // first-order uptake: K1 X / (K2 + C_f c) is K1 X / K2 to 1 part in K2 / C_f = 1600 and more
    auto exact = [&](double r) { return R * std::sinh(r / lambda) / (r * std::sinh(R / lambda)); };
    for (std::size_t i = 0; i < s.body.buf.size(); ++i)
      if (!held[i])
        error[k] = std::max(error[k], std::abs(c[i] - exact(R0 - s.depth[i])));
    MESSAGE("R = ", n[k], " dx: ", s.body.buf.size(), " particles, ", count,
            " held at mean radius ", R / dx, " dx, max |c - exact| = ", error[k]);
  }
  const double order01 = std::log(error[0] / error[1]) / std::log(18.0 / 12.0);
  const double order12 = std::log(error[1] / error[2]) / std::log(24.0 / 18.0);
  MESSAGE("observed order ", order01, ", ", order12);
  CHECK(order01 > 1.8);
  CHECK(order12 > 1.8);
  CHECK(error[2] < 0.03);
}

// Example 3.3's colony (a dome 30 um high, 20 um wide, dx = 1 um, the paper's constants): both
// solvers reach one field, and the nutrient that enters the free particles (from the held ones
// and the bulk beyond the surface) is what they take up.
TEST_CASE("nutrient: example 3.3's colony: the two solves agree and the uptake balances the "
          "inflow") {
  auto p = paper_constants();
  auto direct = dome_case(1e-6);
  auto steps = dome_case(1e-6);
  p.solver = physics::NutrientSolver::direct;
  const auto rd = direct.body.solve(p);
  p.solver = physics::NutrientSolver::pseudo_time;
  const auto rs = steps.body.solve(p);
  const auto a = direct.body.buf.span<fld::NutrientRatio>();
  const auto b = steps.body.buf.span<fld::NutrientRatio>();
  double worst = 0, lowest = 1;
  for (std::size_t i = 0; i < a.size(); ++i) {
    worst = std::max(worst, std::abs(a[i] - b[i]));
    lowest = std::min(lowest, a[i]);
  }
  MESSAGE(rd.free, " free and ", rd.boundary, " held particles; direct: ", rd.iterations,
          " Newton, ", rd.inner_iterations, " CG iterations; pseudo-time: ", rs.iterations,
          " steps; largest difference ", worst, "; lowest c ", lowest);
  CHECK(worst < 1e-6);

  // the balance, by a loop of its own over the pairs (Eq. 4's weights, nutrient_solve.hpp)
  auto& body = direct.body;
  const auto held = body.buf.span<fld::NutrientBoundary>();
  const auto m = body.buf.span<fld::Mass>();
  const auto rho = body.buf.span<fld::Density>();
  const auto phase = body.buf.span<fld::PhaseTag>();
  const double h = body.kernel.h(), eps = 0.01 * h * h;
  const double full = physics::full_support_weight(body.kernel, body.dx);
  kernels::PositionArrays<double, 3> x;
  for (int d = 0; d < 3; ++d)
    x[d] = body.buf.span<fld::Position>(d).data();
  std::vector<double> filled(body.buf.size()), from_held(body.buf.size());
  std::vector<std::uint8_t> near(body.buf.size());
  physics::for_each_neighbour_pair(
      body.cells, x, body.kernel.support(),
      [&](std::size_t i, std::size_t j, const std::array<double, 3>&, double r2) {
        if (!body.biofilm(i) || held[i])
          return;
        const double w = body.kernel(r2).f * r2 / (r2 + eps) * m[j] / rho[j];
        if (body.biofilm(j) || phase[j] == std::uint8_t(Phase::wall))
          filled[i] += w;
        if (held[j]) {
          near[i] = 1;
          from_held[i] += -2 * m[i] / rho[i] * w * (1 - a[i]);
        }
      });
  double inflow = 0, uptake = 0;
  for (std::size_t i = 0; i < body.buf.size(); ++i) {
    if (!body.biofilm(i) || held[i])
      continue;
    const double bulk = near[i] ? -2 * m[i] / rho[i] * std::min(full - filled[i], 0.0) : 0;
    inflow += p.diffusivity * (from_held[i] + bulk * (1 - a[i]));
    uptake += m[i] / rho[i] * p.uptake(a[i], p.biomass);
  }
  MESSAGE("inflow ", inflow * p.bulk_concentration, " kg/s, uptake ", uptake * p.bulk_concentration,
          " kg/s (", inflow / uptake - 1, ")");
  CHECK(std::abs(inflow / uptake - 1) < 0.005);
}
