// Verification of the hypo-elastic solid (solid issue; VERIFICATION.md): the oscillating
// cantilever plate of Gray, Monaghan & Swift (2001), objectivity of the Jaumann rate, the
// Young modulus of a block in tension, and conservation for a free body.

#include "biosph/physics/geometry.hpp"
#include "support/apart_scene.hpp"
#include "support/model.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <random>
#include <vector>

using namespace biosph;
using namespace biosph::kernels;
using Phase = kernels::Phase;

namespace {

// --- Cantilever
// ------------------------------------------------------------------------------------

struct CantileverResult {
  double period = 0;       ///< measured from the tip's zero crossings [s]
  double analytic = 0;     ///< thin-plate period [s]
  double amplitude = 0;    ///< largest |tip y displacement| [m]
  double closest_pair = 0; ///< smallest solid-solid distance at the end / dx
  std::size_t particles = 0;
  std::uint64_t steps = 0;
};

struct Cantilever {
  int across = 8;    ///< particles across H
  double v_f = 0.01; ///< tip speed over c0 of the initial mode
  bool artificial_stress = true;
  double periods = 2.3; ///< analytic periods to run
  bool correct_gradient = true;
  double h_over_dx = kernels::default_h_over_dx;
  double stress_epsilon = 0.3;
  physics::SolidFormulation formulation = physics::SolidFormulation::updated_lagrangian;
  double solid_h_over_dx = 0; ///< SolidParams::h_over_dx (total-Lagrangian only)
};

// Gray, Monaghan & Swift (2001): L = 0.2, H = 0.02, rho = 1000, E = 2e6, nu = 0.3975, clamped
// at x = 0 by three prescribed columns (x in [-3 dx, 0)), first bending mode kL = 1.875, plane
// strain, alpha = beta = 1 as in the original.
CantileverResult run_cantilever(const Cantilever& c) {
  const double L = 0.2, H = 0.02, rho = 1000, E = 2e6, nu = 0.3975, kL = 1.875;
  const double dx = H / c.across, v_f = c.v_f;
  physics::SolidParams solid;
  solid.rho0 = rho;
  solid.youngs_modulus = E;
  solid.poisson_ratio = nu;
  solid.alpha = 1;
  solid.beta = 1;
  solid.artificial_stress = c.artificial_stress;
  solid.stress_epsilon = c.stress_epsilon;
  solid.correct_gradient = c.correct_gradient;
  solid.formulation = c.formulation;
  solid.h_over_dx = c.solid_h_over_dx;
  const double c0 = solid.sound_speed(2);
  const double k = kL / L;
  const double omega = std::sqrt(E * H * H * std::pow(k, 4) / (12 * rho * (1 - nu * nu)));
  GridSpec<double, 2> box;
  box.lower = {-5 * dx, -L};
  box.upper = {L + 5 * dx, L};
  auto setup = test::setup(dx, box);
  setup.resolution.h_over_dx = c.h_over_dx;
  graph::Model<double, 2> m(setup, physics::Modules::of(physics::SolidModule{solid}));
  const auto grid = m.ctx().grid;
  physics::ParticleSet<double, 2> set;
  set.add_box({0, -H / 2}, {L, H / 2}, dx, Phase::biofilm, rho);
  set.add_box({-3 * dx, -H / 2}, {0, H / 2}, dx, Phase::biofilm, rho, {}, flag::prescribed);
  ParticleBuffer<double, 2> buf;
  set.write(buf);
  const double M = std::sin(kL) + std::sinh(kL), N = std::cos(kL) + std::cosh(kL);
  const double Q = 2 * (std::cos(kL) * std::sinh(kL) - std::sin(kL) * std::cosh(kL));
  std::size_t tip_id = 0;
  double best = std::numeric_limits<double>::max();
  for (std::size_t i = 0; i < buf.size(); ++i) {
    const double x = buf.span<field::Position>(0)[i], y = buf.span<field::Position>(1)[i];
    if (x > 0)
      buf.span<field::Velocity>(1)[i] =
          v_f * c0 *
          (M * (std::cos(k * x) - std::cosh(k * x)) - N * (std::sin(k * x) - std::sinh(k * x))) / Q;
    const double d = std::hypot(x - L, y);
    if (d < best) {
      best = d;
      tip_id = i;
    }
  }
  CellList<double, 2> cells(grid);
  graph::VelocityVerlet<double, 2> vv(buf, cells, m.integrator_settings());
  m.install(vv);
  vv.initialise();
  const auto rule = m.time_step_rule(1.0);
  CantileverResult r;
  r.analytic = 2 * std::acos(-1.0) / omega;
  r.particles = buf.size();
  auto tip_y = [&] {
    for (std::size_t i = 0; i < buf.size(); ++i)
      if (buf.span<field::Id>()[i] == tip_id)
        return buf.span<field::Position>(1)[i];
    return 0.0;
  };
  const double y0 = tip_y();
  double prev = 0, t_prev = 0;
  std::vector<double> crossings; // times the tip crosses y0 downwards
  const double dt = physics::stable_time_step(rule, v_f * c0, 0);
  while (vv.time() < c.periods * r.analytic) {
    vv.step(dt);
    const double y = tip_y() - y0;
    r.amplitude = std::max(r.amplitude, std::abs(y));
    if (prev > 0 && y <= 0)
      crossings.push_back(t_prev + (vv.time() - t_prev) * prev / (prev - y));
    prev = y;
    t_prev = vv.time();
  }
  r.steps = vv.steps();
  if (crossings.size() >= 2)
    r.period = (crossings.back() - crossings.front()) / double(crossings.size() - 1);
  // closest pair (brute force over the solid)
  double closest = std::numeric_limits<double>::max();
  const auto px = buf.span<field::Position>(0), py = buf.span<field::Position>(1);
  for (std::size_t i = 0; i < buf.size(); ++i)
    for (std::size_t j = i + 1; j < buf.size(); ++j)
      closest = std::min(closest, std::hypot(px[i] - px[j], py[i] - py[j]));
  r.closest_pair = closest / dx;
  return r;
}

} // namespace

// The plate oscillates about the clamp without fracturing or clumping. At 8 across its period
// is 13 % long; the 5 % check runs at 24 across (below; docs/solid.md has the convergence).
TEST_CASE("oscillating cantilever plate (Gray et al. 2001), 8 across: oscillates over five "
          "periods without fracture or clumping") {
  const auto r = run_cantilever({.periods = 5.0});
  MESSAGE("cantilever, 8 across: " << r.particles << " particles, " << r.steps << " steps; period "
                                   << r.period << " s against " << r.analytic << " s ("
                                   << 100 * (r.period / r.analytic - 1) << " %), tip amplitude "
                                   << r.amplitude << " m, closest pair " << r.closest_pair
                                   << " dx");
  CHECK(r.period > 0);         // at least two downward crossings of the rest position
  CHECK(r.closest_pair > 0.5); // no two particles closer than half a spacing
  CHECK(r.amplitude < 0.046);  // bounded: twice the linear amplitude V_f c0 / omega = 0.023 m
}

// The tensile instability (Gray et al. 2001, sec. 5): at V_f = 0.05 the outer fibres go into
// strong tension; without the artificial stress particles there clump (measured: closest pair
// 0.058 dx after 2.3 periods at 8 across), with it they stay apart (0.67 dx). The
// total-Lagrangian solid keeps its reference neighbours and needs no artificial stress
// (measured: 0.95 dx).
TEST_CASE("cantilever at V_f = 0.05: without artificial stress particles clump (the tensile "
          "instability), with it or with the total-Lagrangian sums they do not") {
  const auto off = run_cantilever({.v_f = 0.05, .artificial_stress = false});
  const auto on = run_cantilever({.v_f = 0.05});
  const auto reference =
      run_cantilever({.v_f = 0.05,
                      .artificial_stress = false,
                      .formulation = physics::SolidFormulation::total_lagrangian});
  MESSAGE("V_f = 0.05, 8 across: closest pair "
          << off.closest_pair << " dx without, " << on.closest_pair
          << " dx with artificial stress, " << reference.closest_pair
          << " dx total-Lagrangian without; tip amplitude " << reference.amplitude << " m");
  CHECK(off.closest_pair < 0.2);
  CHECK(on.closest_pair > 0.5);
  CHECK(reference.closest_pair > 0.8);
  CHECK(reference.amplitude < 2 * 0.117); // bounded: twice the updated-Lagrangian amplitude
}

// The 5 % check (the solid issue) at 24 particles across with h = 1.2 dx: measured +4.6 %
// (+4.1 % at 32 across). At the default h = 1.5 dx the period levels off near +6 %
// (docs/solid.md has the convergence and why).
TEST_CASE("cantilever period within 5 % of the thin-plate value: 24 across, h = 1.2 dx") {
  const auto r = run_cantilever({.across = 24, .h_over_dx = 1.2});
  MESSAGE("cantilever, 24 across, h = 1.2 dx: "
          << r.particles << " particles, " << r.steps << " steps; period " << r.period
          << " s against " << r.analytic << " s (" << 100 * (r.period / r.analytic - 1)
          << " %), closest pair " << r.closest_pair << " dx");
  CHECK(r.period == doctest::Approx(r.analytic).epsilon(0.05));
  CHECK(r.closest_pair > 0.5);
}

// The same 5 % check with the total-Lagrangian sums at the default h = 1.5 dx: measured +4.0 %
// at 16 across (+6.1 % at 12; docs/solid.md, "Total-Lagrangian solid"), closest pair 0.97 dx.
TEST_CASE("total-Lagrangian cantilever period within 5 % of the thin-plate value: 16 across") {
  const auto r = run_cantilever({.across = 16,
                                 .artificial_stress = false,
                                 .formulation = physics::SolidFormulation::total_lagrangian});
  MESSAGE("total-Lagrangian cantilever, 16 across: "
          << r.particles << " particles, " << r.steps << " steps; period " << r.period
          << " s against " << r.analytic << " s (" << 100 * (r.period / r.analytic - 1)
          << " %), closest pair " << r.closest_pair << " dx");
  CHECK(r.period == doctest::Approx(r.analytic).epsilon(0.05));
  CHECK(r.closest_pair > 0.8);
}

// The total-Lagrangian solid's own smoothing length (solid.h_over_dx): its sums run over a
// list of their own, so the solid with h = 1.2 dx under a resolution of h = 1.5 dx is the solid
// at h = 1.2 dx to the bit (the sums run in id order, whatever the cell list's cutoff). A
// shorter h bends a thin plate closer to the continuum (docs/solid.md, "Smoothing length and
// bending"): measured period +12.0 % at h = 1.5 dx, +8.0 % at 1.2 dx, 8 across.
TEST_CASE("total-Lagrangian solid with its own smoothing length: the same solid as at that "
          "resolution h, and a cantilever period closer to the thin-plate value") {
  const Cantilever base{.artificial_stress = false,
                        .periods = 1.7, // two downward crossings of the rest position
                        .formulation = physics::SolidFormulation::total_lagrangian};
  auto with = [&](double h_over_dx, double solid_h_over_dx) {
    Cantilever c = base;
    c.h_over_dx = h_over_dx;
    c.solid_h_over_dx = solid_h_over_dx;
    return run_cantilever(c);
  };
  const auto shared = with(1.5, 0), own = with(1.5, 1.2), short_h = with(1.2, 0);
  auto error = [](const CantileverResult& r) { return r.period / r.analytic - 1; };
  MESSAGE("total-Lagrangian cantilever, 8 across: period "
          << 100 * error(shared) << " % at h = 1.5 dx, " << 100 * error(own)
          << " % with the solid's own 1.2 dx");
  CHECK(own.steps == short_h.steps);
  CHECK(own.period == short_h.period);
  CHECK(own.amplitude == short_h.amplitude);
  CHECK(own.closest_pair == short_h.closest_pair);
  CHECK(own.steps > shared.steps); // the solid's step follows its own h
  CHECK(std::abs(error(own)) < std::abs(error(shared)));
}

// Knobs: ACROSS (particles across H, default 8), VF (V_f, default 0.01), NOAS=1 (artificial
// stress off), PLAIN=1 (the paper's uncorrected gradients), HDX (h/dx, default
// 1.5), EPS (e of Eq. 33, default 0.3), TL=1 (the total-Lagrangian sums).
TEST_CASE("resolution study: cantilever (run by hand: --no-skip)" * doctest::skip()) {
  const int across = std::getenv("ACROSS") ? std::atoi(std::getenv("ACROSS")) : 8;
  const double v_f = std::getenv("VF") ? std::atof(std::getenv("VF")) : 0.01;
  const double h_over_dx =
      std::getenv("HDX") ? std::atof(std::getenv("HDX")) : kernels::default_h_over_dx;
  const double eps = std::getenv("EPS") ? std::atof(std::getenv("EPS")) : 0.3;
  const auto formulation = std::getenv("TL") ? physics::SolidFormulation::total_lagrangian
                                             : physics::SolidFormulation::updated_lagrangian;
  const auto r = run_cantilever({.across = across,
                                 .v_f = v_f,
                                 .artificial_stress = !std::getenv("NOAS"),
                                 .correct_gradient = !std::getenv("PLAIN"),
                                 .h_over_dx = h_over_dx,
                                 .stress_epsilon = eps,
                                 .formulation = formulation});
  MESSAGE("cantilever, " << across << " across: period " << r.period << " s against " << r.analytic
                         << " s (" << 100 * (r.period / r.analytic - 1) << " %), amplitude "
                         << r.amplitude << ", closest pair " << r.closest_pair << " dx");
}

namespace {
// a = -omega^2 (x - c): keeps a rigid rotation about c going (a test-only force stage).
struct Centripetal {
  using view_type = View<double, 2, In<field::Position>, Out<field::Acceleration>>;
  static constexpr const char* name = "centripetal";
  double omega = 0;
  std::array<double, 2> centre{};
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, physics::CellBlock block,
                  const physics::StepInfo&) const {
    const auto [first, last] = physics::particle_range(cells, block);
    for (int d = 0; d < 2; ++d)
      for (std::size_t i = first; i < last; ++i)
        v.get<field::Acceleration>(d)[i] -=
            omega * omega * (v.get<field::Position>(d)[i] - centre[d]);
  }
};
} // namespace

TEST_CASE("objectivity: a pre-stressed block in rigid rotation carries its stress round with it "
          "(Jaumann rate)") {
  // 2D plane strain block, uniform deviatoric pre-stress S0 = [[s, t], [t, -s]], rigid rotation
  // at omega. After an eighth of a turn S must be R S0 R^T: S_xx = -t, S_xy = s. A flipped spin
  // (a transposed L) would give S_xx = +t, S_xy = -s; a missing spin term leaves S0.
  const double dx = 0.01, omega = 2.0, s = 1000, t = 600;
  physics::SolidParams solid;
  solid.youngs_modulus = 1e5;
  solid.poisson_ratio = 0.3;
  physics::ParticleSet<double, 2> set;
  set.add_box({-0.1, -0.1}, {0.1, 0.1}, dx, Phase::biofilm, 1000);
  ParticleBuffer<double, 2> buf;
  set.write(buf);
  for (std::size_t i = 0; i < buf.size(); ++i) {
    const double x = buf.span<field::Position>(0)[i], y = buf.span<field::Position>(1)[i];
    buf.span<field::Velocity>(0)[i] = -omega * y;
    buf.span<field::Velocity>(1)[i] = omega * x;
    buf.span<physics::field::Stress>(0)[i] = s;
    buf.span<physics::field::Stress>(1)[i] = -s;
    buf.span<physics::field::Stress>(2)[i] = t;
  }
  const auto kernel = SmoothingKernel<double, 2>::from_spacing(dx);
  GridSpec<double, 2> grid;
  grid.lower = {-0.3, -0.3};
  grid.upper = {0.3, 0.3};
  grid.cutoff = kernel.support() + 0.2 * dx;
  CellList<double, 2> cells(grid);
  graph::VelocityVerlet<double, 2>::Settings settings;
  settings.skin = 0.1 * dx;
  graph::VelocityVerlet<double, 2> vv(buf, cells, settings);
  vv.add_update<physics::field::Stress, physics::field::StressRate>();
  vv.add_rate_stage(physics::SolidRatesStage<double, 2>{kernel, 1000, true});
  vv.add_rate_stage(physics::JaumannStressRate<double, 2>{solid.shear_modulus()});
  vv.add_force_stage(Centripetal{omega, {0, 0}});
  vv.initialise();
  const double t_end = std::acos(-1.0) / 4 / omega, dt = t_end / 2000;
  while (vv.time() < t_end - dt / 2)
    vv.step(dt);
  double worst = 0, worst_invariant = 0;
  for (std::size_t i = 0; i < buf.size(); ++i) {
    const double sxx = buf.span<physics::field::Stress>(0)[i],
                 syy = buf.span<physics::field::Stress>(1)[i],
                 sxy = buf.span<physics::field::Stress>(2)[i];
    worst = std::max({worst, std::abs(sxx + t), std::abs(syy - t), std::abs(sxy - s)});
    worst_invariant = std::max(
        worst_invariant, std::abs(sxx * sxx + syy * syy + 2 * sxy * sxy - 2 * (s * s + t * t)));
  }
  const double scale = std::hypot(s, t), s0s0 = 2 * (s * s + t * t);
  MESSAGE("rigid rotation by pi/4: largest |S - R S0 R^T| = "
          << worst / scale << " of |(s, t)|; largest |S:S - S0:S0| = " << worst_invariant / s0s0
          << " of S0:S0");
  // The corrected gradient is exact for the linear field omega x r; what is left is the drift
  // of the discrete rotation, O(dt^2). 1e-3 of |(s, t)| per component is 1.2 Pa, against 1.2 kPa
  // for a flipped spin. The invariant follows: |d(S:S)| <= 2 |S| |dS| <= 3e-3 S0:S0 then.
  CHECK(worst < 1e-3 * scale);
  CHECK(worst_invariant < 3e-3 * s0s0);
}

namespace {
// Uniaxial stress in a block pulled at strain rate `rate`: every particle starts on the
// homogeneous solution v = rate (x, -nu y[, -nu z]) about the centre, the end caps (three
// layers each) are prescribed on it, the lateral faces are free. Returns the slope of
// <sigma_xx> over the central particles against the strain rate * t, fitted through the origin
// over the run (final strain 1e-3).
template <int Dim>
double tension_slope(double E, double nu, double* strain_out = nullptr) {
  const double dx = 0.01, rho = 1000, rate = 2e-3, t_end = 0.5;
  const int nx = 40, nt = 8;
  physics::SolidParams solid;
  solid.rho0 = rho;
  solid.youngs_modulus = E;
  solid.poisson_ratio = nu;
  solid.plane = physics::PlaneModel::plane_stress; // 2D: uniaxial stress, slope E
  using Vec = std::array<double, Dim>;
  Vec lo, hi, cap_lo, cap_hi;
  lo.fill(-nt * dx / 2);
  hi.fill(nt * dx / 2);
  lo[0] = -nx * dx / 2;
  hi[0] = nx * dx / 2;
  physics::ParticleSet<double, Dim> set;
  set.add_box(lo, hi, dx, Phase::biofilm, rho);
  cap_lo = lo;
  cap_hi = hi;
  cap_hi[0] = lo[0];
  cap_lo[0] = lo[0] - 3 * dx;
  set.add_box(cap_lo, cap_hi, dx, Phase::biofilm, rho, {}, flag::prescribed);
  cap_lo[0] = hi[0];
  cap_hi[0] = hi[0] + 3 * dx;
  set.add_box(cap_lo, cap_hi, dx, Phase::biofilm, rho, {}, flag::prescribed);
  ParticleBuffer<double, Dim> buf;
  set.write(buf);
  for (std::size_t i = 0; i < buf.size(); ++i)
    for (int d = 0; d < Dim; ++d)
      buf.template span<field::Velocity>(d)[i] =
          rate * (d == 0 ? 1.0 : -nu) * buf.template span<field::Position>(d)[i];
  GridSpec<double, Dim> box;
  box.lower.fill(-0.5);
  box.upper.fill(0.5);
  graph::Model<double, Dim> m(test::setup(dx, box),
                              physics::Modules::of(physics::SolidModule{solid}));
  CellList<double, Dim> cells(m.ctx().grid);
  graph::VelocityVerlet<double, Dim> vv(buf, cells, m.integrator_settings());
  m.install(vv);
  vv.initialise();
  const double dt = physics::stable_time_step(m.time_step_rule(), rate, 0);
  double sxy = 0, sxx = 0; // least squares through the origin: slope = sum(e s) / sum(e e)
  while (vv.time() < t_end) {
    vv.step(dt);
    const double strain = rate * vv.time();
    double sum = 0;
    int n = 0;
    for (std::size_t i = 0; i < buf.size(); ++i) {
      bool central = buf.template span<field::Flags>()[i] == 0 &&
                     std::abs(buf.template span<field::Position>(0)[i]) < nx * dx / 4;
      for (int d = 1; d < Dim; ++d) // two spacings away from the free faces
        central =
            central && std::abs(buf.template span<field::Position>(d)[i]) < nt * dx / 2 - 2 * dx;
      if (!central)
        continue;
      sum +=
          buf.template span<physics::field::Stress>(0)[i] - buf.template span<field::Pressure>()[i];
      ++n;
    }
    const double sigma = sum / n;
    sxy += strain * sigma;
    sxx += strain * strain;
    if (strain_out)
      *strain_out = strain;
  }
  return sxy / sxx;
}
} // namespace

TEST_CASE("uniaxial tension of a block: the stress-strain slope is the Young modulus within 2 %") {
  const double E = 1e6, nu = 0.3;
  double strain = 0;
  const double slope2 = tension_slope<2>(E, nu, &strain);
  const double slope3 = tension_slope<3>(E, nu);
  MESSAGE("uniaxial tension to strain " << strain << ": slope / E = " << slope2 / E
                                        << " (2D plane stress), " << slope3 / E << " (3D)");
  CHECK(slope2 == doctest::Approx(E).epsilon(0.02));
  CHECK(slope3 == doctest::Approx(E).epsilon(0.02));
}

TEST_CASE("free body: total momentum is conserved to round-off, angular momentum to a stated "
          "tolerance, in both formulations") {
  // A 2D block with random velocities (1 % of c0) and a random deviatoric pre-stress, no
  // gravity, no walls: every pair force is antisymmetric, so sum m v stays put to round-off.
  // The stress form of SPH does not conserve angular momentum exactly (the pair force
  // m_a m_b (A_a + A_b) . grad W is not along r_ab); it is measured against sum m |r| |v|.
  // The total-Lagrangian pair forces (stress, viscosity, hourglass penalty) are antisymmetric
  // too, and there angular momentum is conserved to round-off as well: F is made by the same
  // corrected sums as the stress divergence, so the torque is sum_a V0_a (P_a F_a^T)'s
  // antisymmetric part, and P F^T = J sigma is symmetric (Bonet & Lok 1999).
  for (const auto formulation : {physics::SolidFormulation::updated_lagrangian,
                                 physics::SolidFormulation::total_lagrangian}) {
    CAPTURE(int(formulation));
    physics::SolidParams solid;
    solid.formulation = formulation;
    solid.rho0 = 1000;
    solid.youngs_modulus = 1e6;
    solid.poisson_ratio = 0.3;
    GridSpec<double, 2> box;
    box.lower = {-0.5, -0.5};
    box.upper = {0.5, 0.5};
    graph::Model<double, 2> m(test::setup(0.01, box),
                              physics::Modules::of(physics::SolidModule{solid}));
    const auto grid = m.ctx().grid;
    physics::ParticleSet<double, 2> set;
    set.add_box({-0.1, -0.05}, {0.1, 0.05}, 0.01, Phase::biofilm, 1000);
    ParticleBuffer<double, 2> buf;
    set.write(buf);
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-1, 1);
    const double c0 = solid.sound_speed(2);
    for (std::size_t i = 0; i < buf.size(); ++i) {
      for (int d = 0; d < 2; ++d)
        buf.span<field::Velocity>(d)[i] = 0.01 * c0 * u(rng);
      for (int c = 0; c < 4; ++c)
        buf.span<physics::field::Stress>(c)[i] = 1e3 * u(rng);
    }
    CellList<double, 2> cells(grid);
    graph::VelocityVerlet<double, 2> vv(buf, cells, m.integrator_settings());
    m.install(vv);
    vv.initialise();
    auto totals = [&] {
      std::array<double, 5> t{}; // px, py, Lz, sum m |r| |v|, kinetic energy
      for (std::size_t i = 0; i < buf.size(); ++i) {
        const double mi = buf.span<field::Mass>()[i];
        const double x = buf.span<field::Position>(0)[i], y = buf.span<field::Position>(1)[i];
        const double vx = buf.span<field::Velocity>(0)[i], vy = buf.span<field::Velocity>(1)[i];
        t[0] += mi * vx;
        t[1] += mi * vy;
        t[2] += mi * (x * vy - y * vx);
        t[3] += mi * std::hypot(x, y) * std::hypot(vx, vy);
        t[4] += 0.5 * mi * (vx * vx + vy * vy);
      }
      return t;
    };
    const auto before = totals();
    const double dt = vv.suggest_dt(m.time_step_rule());
    for (int k = 0; k < 300; ++k)
      vv.step(dt);
    const auto after = totals();
    double p_scale = 0;
    for (std::size_t i = 0; i < buf.size(); ++i)
      p_scale += buf.span<field::Mass>()[i] * 0.01 * c0;
    const double dp = std::hypot(after[0] - before[0], after[1] - before[1]) / p_scale;
    const double dl = std::abs(after[2] - before[2]) / before[3];
    MESSAGE("free body, 300 steps: |d(sum m v)| = " << dp << " of sum m |v|, |d L_z| = " << dl
                                                    << " of sum m |r| |v|, kinetic energy "
                                                    << before[4] << " -> " << after[4] << " J/m");
    CHECK(std::abs(after[4] / before[4] - 1) > 0.01); // the forces did act
    CHECK(dp < 1e-13);
    CHECK(dl < (formulation == physics::SolidFormulation::total_lagrangian ? 1e-12 : 1e-3));
  }
}

// KNOWN TO FAIL (solid issue, open): the block stays out of the wall and comes to rest
// (largest speed 1.6e-4 m/s at t = 1), but its stress is noisy row to row: sigma_yy is off by
// up to 23 % of rho g H, and the bottom row carries sigma_xx = -1.3 rho g H against the wall.
// The pair-by-pair mirrored wall pushes by pressure only. Run with --no-skip.
// The walls carry the solid's extrapolated stress (SolidWallStress). Measured: sigma_yy within
// 3.8 % of rho g H, largest speed 3.7e-5 m/s at t = 1 (docs/solid.md).
TEST_CASE("a solid block resting on a wall of dummy particles carries its weight") {
  // 2D plane strain block 0.2 x 0.1 (dx = 0.01) bonded to three wall layers, gravity 9.81
  // ramped in over 0.2 s, run to t = 1. Expected: sigma_yy = -rho g (H - y) inside (a column
  // under its own weight), no particle below the wall's surface, the block at rest.
  const double dx = 0.01, H = 0.1, W = 0.2, rho = 1000, g = 9.81;
  physics::SolidParams solid;
  solid.rho0 = rho;
  solid.youngs_modulus = 1e6;
  solid.poisson_ratio = 0.3;
  GridSpec<double, 2> box;
  box.lower = {-0.1, -0.1};
  box.upper = {0.3, 0.3};
  graph::Model<double, 2> m(test::setup(dx, box, test::gravity({0, -g, 0}, 0.2)),
                            physics::Modules::of(physics::SolidModule{solid}));
  const auto grid = m.ctx().grid;
  physics::ParticleSet<double, 2> set;
  set.add_box({0, 0}, {W, H}, dx, Phase::biofilm, rho);
  set.add_walls({-4 * dx, 0}, {W + 4 * dx, H}, dx, 3, {{false, true}, {false, false}}, rho);
  ParticleBuffer<double, 2> buf;
  set.write(buf);
  CellList<double, 2> cells(grid);
  graph::VelocityVerlet<double, 2> vv(buf, cells, m.integrator_settings());
  m.install(vv);
  vv.initialise();
  const auto rule = m.time_step_rule();
  bool crossed = false;
  while (vv.time() < 1.0) {
    vv.step(vv.suggest_dt(rule));
    for (std::size_t i = 0; i < buf.size(); ++i)
      if (buf.span<field::PhaseTag>()[i] == std::uint8_t(Phase::biofilm) &&
          buf.span<field::Position>(1)[i] < 0)
        crossed = true;
  }
  double worst = 0, vmax = 0;
  for (std::size_t i = 0; i < buf.size(); ++i) {
    if (buf.span<field::PhaseTag>()[i] != std::uint8_t(Phase::biofilm))
      continue;
    const double x = buf.span<field::Position>(0)[i], y = buf.span<field::Position>(1)[i];
    vmax = std::max(vmax,
                    std::hypot(buf.span<field::Velocity>(0)[i], buf.span<field::Velocity>(1)[i]));
    if (x < 0.3 * W || x > 0.7 * W || y > H - 3 * dx) // away from the free corners and top
      continue;
    const double syy = buf.span<physics::field::Stress>(1)[i] - buf.span<field::Pressure>()[i];
    worst = std::max(worst, std::abs(syy + rho * g * (H - y)) / (rho * g * H));
  }
  MESSAGE("block on a wall at t = 1: largest |sigma_yy + rho g (H - y)| = "
          << worst * 100 << " % of rho g H; largest speed " << vmax << " m/s");
  CHECK_FALSE(crossed);
  CHECK(worst < 0.05);
  CHECK(vmax < 1e-3); // at rest: the free fall over one spacing would reach 0.44 m/s
}

TEST_CASE("fluid and solid stages in one graph: apart, each evolves as it does alone") {
  // A fluid box on a wall under gravity and, far from it, a free pre-stressed solid block.
  // With no pair between them, one graph holding both models must give what each gives on
  // its own (re-sorting before every pass, so the order depends on positions only).
  const double dx = 0.01;
  physics::FluidParams fluid;
  fluid.rho0 = 1000;
  fluid.dynamic_viscosity = 1e-2;
  fluid.sound_speed = physics::sound_speed_for(0, 9.81, 0.1);
  physics::SolidParams solid;
  solid.rho0 = 1000;
  solid.youngs_modulus = 1e5;
  GridSpec<double, 2> box;
  box.lower = {-0.1, -0.1};
  box.upper = {1.0, 1.0};
  const auto setup = test::setup(dx, box, test::gravity({0, -9.81, 0}));
  auto run = [&](bool fluid_on, bool solid_on, ParticleBuffer<double, 2>& buf) {
    test::build_apart_scene(fluid_on, solid_on, dx, buf);
    physics::Modules modules;
    modules.get<physics::FluidModule>().params = fluid;
    modules.get<physics::SolidModule>().params = solid;
    modules.set_enabled<physics::FluidModule>(fluid_on);
    modules.set_enabled<physics::SolidModule>(solid_on); // no interface: they never meet
    graph::Model<double, 2> m(setup, modules);
    CellList<double, 2> cells(m.ctx().grid);
    graph::VelocityVerlet<double, 2> vv(buf, cells, m.integrator_settings());
    m.install(vv);
    vv.initialise();
    for (int k = 0; k < 40; ++k)
      vv.step(2e-5);
    return vv.rate_pipeline().describe();
  };
  ParticleBuffer<double, 2> both, fluid_only, solid_only;
  const auto waves = run(true, true, both);
  run(true, false, fluid_only);
  run(false, true, solid_only);
  CHECK(waves.find("continuity") != std::string::npos);
  CHECK(waves.find("solid_rates") != std::string::npos);
  const auto diff = test::compare_apart(both, fluid_only, solid_only);
  MESSAGE("one graph against two: largest difference, fluid " << diff.fluid << ", solid "
                                                              << diff.solid);
  CHECK(diff.matched);
  CHECK(diff.solid_speed > 1e-3); // the solid fell (g t = 7.8e-3 m/s): something to compare
  CHECK(diff.fluid == 0.0);
  CHECK(diff.solid == 0.0);
}

// The corrected velocity gradient L M^-1 on a plate 8 particles thick: exact for a linear field
// at every particle, the free surfaces and corners included. For the bending field
// v_x = -y (x - x0) it is exact only where the support is whole; a surface row sees the strain
// rate at the centroid of its neighbours, which is why the cantilever is soft (docs/solid.md).
TEST_CASE("corrected velocity gradient on a plate: exact for linear fields up to the surface, "
          "in bending the outer rows lag") {
  const int across = 8;
  const double H = 0.02, dx = H / across, L = 0.1, x0 = L / 2;
  physics::ParticleSet<double, 2> set;
  set.add_box({0, -H / 2}, {L, H / 2}, dx, Phase::biofilm, 1000);
  ParticleBuffer<double, 2> buf;
  set.write(buf);
  const auto kernel = SmoothingKernel<double, 2>::from_spacing(dx);
  GridSpec<double, 2> grid;
  grid.lower = {-0.05, -0.05};
  grid.upper = {0.15, 0.05};
  grid.cutoff = kernel.support();
  CellList<double, 2> cells(grid);
  cells.rebuild(buf);
  auto rates = [&](auto velocity) {
    for (std::size_t i = 0; i < buf.size(); ++i) {
      const auto v = velocity(buf.span<field::Position>(0)[i], buf.span<field::Position>(1)[i]);
      buf.span<field::Velocity>(0)[i] = v[0];
      buf.span<field::Velocity>(1)[i] = v[1];
    }
    auto view = buf.view<In<field::Position>, In<field::Velocity>, In<field::Mass>,
                         In<field::Density>, In<field::PhaseTag>, Out<field::VelocityGradient>,
                         Out<physics::field::GradientCorrection>, Out<field::DensityRate>>();
    physics::solid_rates(cells, kernel, view, 1000.0, true, Backend::simd,
                         physics::CellBlock{0, cells.cell_count()});
  };
  const double G[2][2] = {{0.3, -1.1}, {0.7, 0.2}};
  rates([&](double x, double y) {
    return std::array<double, 2>{G[0][0] * x + G[0][1] * y, G[1][0] * x + G[1][1] * y};
  });
  double worst = 0;
  for (std::size_t i = 0; i < buf.size(); ++i)
    for (int c = 0; c < 4; ++c)
      worst = std::max(worst, std::abs(buf.span<field::VelocityGradient>(c)[i] - G[c / 2][c % 2]));
  MESSAGE("linear field: largest error of L " << worst << " (|G| ~ 1)");
  CHECK(worst < 1e-12);

  rates([&](double x, double y) {
    return std::array<double, 2>{-y * (x - x0), 0.5 * (x - x0) * (x - x0)};
  });
  double interior = 0, outer = 0, second = 0;
  for (std::size_t i = 0; i < buf.size(); ++i) {
    const double x = buf.span<field::Position>(0)[i], y = buf.span<field::Position>(1)[i];
    if (x < kernel.support() || x > L - kernel.support())
      continue;                                                        // away from the plate's ends
    const double ratio = buf.span<field::VelocityGradient>(0)[i] / -y; // L_xx / exact
    const double depth = H / 2 - std::abs(y);                          // to the nearest surface
    if (depth > kernel.support())
      interior = std::max(interior, std::abs(ratio - 1));
    else if (depth < dx)
      outer = ratio;
    else if (depth < 2 * dx)
      second = ratio;
  }
  MESSAGE("bending at 8 across: L_xx / exact = " << outer << " on the outer rows, " << second
                                                 << " on the next, interior error " << interior);
  CHECK(interior < 1e-10);
  CHECK(outer < 1);
}
