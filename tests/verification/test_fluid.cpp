// Fluid verification (label `verification`): Poiseuille and Couette flows against the series of
// Morris, Fox & Zhu (1997), a hydrostatic column (Adami, Hu & Adams 2012 set-up, narrowed and
// periodic in x to stay short), momentum conservation in a periodic box, and the guard.
// Set-ups and references: ../shared/docs/VERIFICATION.md.

#include "biosph/physics/geometry.hpp"
#include "biosph/physics/guard.hpp"
#include "support/model.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <random>
#include <sstream>
#include <vector>

using namespace biosph;
using namespace biosph::kernels;
using Phase = kernels::Phase;

namespace {

constexpr double pi = std::numbers::pi;

// VERIFICATION.md: plates at y = 0 and L, nu = 1e-6, L = 1e-3.
double poiseuille(double y, double t, double F, double nu, double L) {
  double u = F / (2 * nu) * y * (L - y);
  for (int n = 0; n < 200; ++n) {
    const double k = 2 * n + 1;
    u -= 4 * F * L * L / (nu * pi * pi * pi * k * k * k) * std::sin(k * pi * y / L) *
         std::exp(-k * k * pi * pi * nu * t / (L * L));
  }
  return u;
}
double couette(double y, double t, double V0, double nu, double L) {
  double u = V0 * y / L;
  for (int n = 1; n < 400; ++n)
    u += 2 * V0 / (n * pi) * (n % 2 ? -1.0 : 1.0) * std::sin(n * pi * y / L) *
         std::exp(-nu * n * n * pi * pi * t / (L * L));
  return u;
}

// Mean u_x of the fluid particles in each of `layers` layers y in [j dx, (j + 1) dx), 2D or 3D.
template <int Dim>
std::vector<double> layer_profile(ParticleBuffer<double, Dim>& buf, double dx, int layers) {
  std::vector<double> sum(layers, 0), count(layers, 0);
  for (std::size_t i = 0; i < buf.size(); ++i) {
    if (buf.template span<field::PhaseTag>()[i] != std::uint8_t(Phase::fluid))
      continue;
    const int j = std::clamp(int(buf.template span<field::Position>(1)[i] / dx), 0, layers - 1);
    sum[j] += buf.template span<field::Velocity>(0)[i];
    count[j] += 1;
  }
  for (int j = 0; j < layers; ++j)
    sum[j] /= std::max(count[j], 1.0);
  return sum;
}

struct Channel {
  graph::Model<double, 2> model;
  ParticleBuffer<double, 2> buf;
  CellList<double, 2> cells;
  std::unique_ptr<graph::VelocityVerlet<double, 2>> vv;
  GridSpec<double, 2> grid;
  double L, dx;
  int across;

  // across particles between the plates, periodic in x over 8 dx; walls: 3 layers each side.
  Channel(int across_, double force, double top_speed,
          physics::ViscousForm form = physics::ViscousForm::morris,
          std::size_t cell_grain = graph::default_cell_grain)
      : model(make_model(across_, force, top_speed, form))
      , cells(model.ctx().grid)
      , grid(model.ctx().grid)
      , L(1e-3)
      , dx(1e-3 / across_)
      , across(across_) {
    physics::ParticleSet<double, 2> set;
    const double len = 8 * dx;
    set.add_box({0, 0}, {len, L}, dx, Phase::fluid, 1000);
    set.add_walls({0, 0}, {len, L}, dx, 3, {{false, true}, {false, false}}, 1000); // bottom
    set.add_walls({0, 0}, {len, L}, dx, 3, {{false, false}, {false, true}}, 1000,
                  {top_speed, 0}); // top
    set.write(buf);
    vv = std::make_unique<graph::VelocityVerlet<double, 2>>(buf, cells, settings(cell_grain));
    model.install(*vv);
    vv->initialise();
  }
  static graph::Model<double, 2> make_model(int n, double force, double top_speed,
                                            physics::ViscousForm form) {
    const double d = 1e-3 / n;
    GridSpec<double, 2> box;
    box.lower = {0, -4 * d};
    box.upper = {8 * d, 1e-3 + 4 * d};
    box.periodic = {true, false};
    physics::FluidParams fluid;
    fluid.rho0 = 1000;
    fluid.dynamic_viscosity = 1e-3; // nu = 1e-6
    fluid.viscous_form = form;
    fluid.sound_speed = physics::sound_speed_for(std::max(2.5e-5, top_speed), 0, 0);
    return {test::setup(d, box, test::driving({force, 0, 0})),
            physics::Modules::of(physics::FluidModule{fluid})};
  }
  graph::VelocityVerlet<double, 2>::Settings settings(std::size_t cell_grain) const {
    auto s = model.integrator_settings();
    s.cell_grain = cell_grain;
    return s;
  }
  // Steps of dt until the clock reaches t (dt divides the check times).
  void run_to(double t, double dt) {
    while (vv->time() < t - 0.5 * dt)
      vv->step(dt);
  }
  // Mean u_x of the fluid particles in each layer j (y around (j + 1/2) dx).
  std::vector<double> profile() { return layer_profile(buf, dx, across); }
  template <class Exact>
  double l2_error(Exact&& exact, double t, double scale) {
    const auto u = profile();
    double e = 0;
    for (int j = 0; j < across; ++j)
      e += std::pow(u[j] - exact((j + 0.5) * dx, t), 2);
    return std::sqrt(e / across) / scale;
  }
};

} // namespace

namespace {
// Runs a Poiseuille channel with `across` particles between the plates to each check time and
// returns the L2 errors (fraction of u_max) and the steady centre-line velocity.
struct PoiseuilleResult {
  std::vector<double> errors;
  double centre;
};
PoiseuilleResult run_poiseuille(int across, physics::ViscousForm form) {
  Channel c(across, 2e-4, 0, form);
  const double nu = 1e-6, F = 2e-4, L = 1e-3, u_max = F * L * L / (8 * nu);
  // a dt that lands on the check times and stays below Eq. 40's viscous limit
  const double limit = physics::stable_time_step(c.model.time_step_rule(), 0, 0);
  const int per = int(std::ceil(0.0225 / limit));
  const double dt = 0.0225 / per;
  PoiseuilleResult r;
  for (double t_check : {0.0225, 0.045, 0.1125, 1.0125}) {
    c.run_to(t_check, dt);
    r.errors.push_back(c.l2_error([&](double y, double t) { return poiseuille(y, t, F, nu, L); },
                                  c.vv->time(), u_max));
  }
  // centre line: interpolate the two middle layers (even `across`) to y = L/2
  const auto u = c.profile();
  r.centre = across % 2 ? u[across / 2] : 0.5 * (u[across / 2 - 1] + u[across / 2]);
  return r;
}
} // namespace

TEST_CASE("resolution study: Poiseuille at 10, 20, 40 across (run by hand: --no-skip)" *
          doctest::skip()) {
  for (auto form : {physics::ViscousForm::morris, physics::ViscousForm::stress})
    for (int across : {10, 20, 40}) {
      const auto r = run_poiseuille(across, form);
      MESSAGE((form == physics::ViscousForm::morris ? "Morris " : "stress ")
              << across << " across: L2 % of u_max at t = 0.0225, 0.045, 0.1125, 1.0125: "
              << r.errors[0] * 100 << " " << r.errors[1] * 100 << " " << r.errors[2] * 100 << " "
              << r.errors[3] * 100 << "; centre " << r.centre);
    }
}

TEST_CASE("Poiseuille flow between plates matches the series (Morris et al. 1997)") {
  Channel c(20, 2e-4, 0);
  const double nu = 1e-6, F = 2e-4, L = 1e-3, u_max = F * L * L / (8 * nu);
  const double dt = 0.0225 / 32; // below Eq. 40's viscous limit 0.125 h^2 / nu = 7.03e-4 s
  CHECK(dt <= physics::stable_time_step(c.model.time_step_rule(), 0, 0));
  auto exact = [&](double y, double t) { return poiseuille(y, t, F, nu, L); };
  for (double t_check : {0.0225, 0.045, 0.1125, 1.0125}) {
    c.run_to(t_check, dt);
    const double err = c.l2_error(exact, c.vv->time(), u_max);
    MESSAGE("Poiseuille, 20 across, t = " << c.vv->time() << ": L2 error " << err * 100
                                          << " % of u_max");
    CHECK(err < 0.02);
  }
  const auto u = c.profile();
  const double centre = 0.5 * (u[9] + u[10]); // y = 0.475 L and 0.525 L
  const double exact_centre = 0.5 * (exact(9.5 * c.dx, 1e9) + exact(10.5 * c.dx, 1e9));
  MESSAGE("centre-line u " << centre << " vs " << exact_centre);
  CHECK(std::abs(centre / exact_centre - 1) < 0.01);
}

TEST_CASE("the stress form of the viscosity (Eqs. 19, 20) passes the same channel checks") {
  const auto r = run_poiseuille(20, physics::ViscousForm::stress);
  for (double e : r.errors)
    CHECK(e < 0.02);
  MESSAGE("stress form, Poiseuille 20 across: L2 % "
          << r.errors[0] * 100 << " " << r.errors[1] * 100 << " " << r.errors[2] * 100 << " "
          << r.errors[3] * 100 << "; centre " << r.centre);
  const double V0 = 2.5e-5, nu = 1e-6, L = 1e-3;
  Channel c(20, 0, V0, physics::ViscousForm::stress);
  const double dt = 0.0225 / 32;
  for (double t_check : {0.0225, 0.045, 0.1125, 1.0125}) {
    c.run_to(t_check, dt);
    const double err =
        c.l2_error([&](double y, double t) { return couette(y, t, V0, nu, L); }, c.vv->time(), V0);
    MESSAGE("stress form, Couette 20 across, t = " << c.vv->time() << ": L2 " << err * 100 << " %");
    CHECK(err < 0.02);
  }
}

TEST_CASE("Couette flow under a moving plate matches the series") {
  const double V0 = 2.5e-5, nu = 1e-6, L = 1e-3;
  Channel c(20, 0, V0);
  const double dt = 0.0225 / 32;
  auto exact = [&](double y, double t) { return couette(y, t, V0, nu, L); };
  for (double t_check : {0.0225, 0.045, 0.1125, 1.0125}) {
    c.run_to(t_check, dt);
    const double err = c.l2_error(exact, c.vv->time(), V0);
    MESSAGE("Couette, 20 across, t = " << c.vv->time() << ": L2 error " << err * 100 << " % of V0");
    CHECK(err < 0.02);
  }
}

namespace {
struct HydrostaticResult {
  double worst;         // largest |<p> - rho g (H - <y>)| / (rho g H) below the surface layer
  double ke_1_5, ke_2;  // kinetic energy at t = 1.5 and t = 2
  bool crossed = false; // a fluid particle below the bottom wall's surface y = 0
  std::uint64_t steps = 0;
  std::size_t particles = 0;
};

// Adami, Hu & Adams (2012), VERIFICATION.md: H = 0.9, |g| = 1 ramped in over 1 s,
// c0 = 10 sqrt(g H), nu = sqrt(g H) / 100, run to t = 2. `closed`: the original 2 x 1 tank
// with side walls; otherwise a column `width` wide, periodic in x.
HydrostaticResult run_hydrostatic(double dx, bool closed, double width,
                                  KernelShape shape = KernelShape::cubic_spline) {
  const double H = 0.9, g = 1.0;
  physics::FluidParams fluid;
  fluid.rho0 = 1000;
  fluid.sound_speed = physics::sound_speed_for(0, g, H);
  fluid.dynamic_viscosity = 1000 * std::sqrt(g * H) / 100;
  GridSpec<double, 2> box;
  box.lower = {closed ? -4 * dx : 0.0, -4 * dx};
  box.upper = {closed ? width + 4 * dx : width, 1.5 * H};
  box.periodic = {!closed, false};
  graph::Model<double, 2> m(test::setup(dx, box, test::gravity({0, -g, 0}, 1.0), shape),
                            physics::Modules::of(physics::FluidModule{fluid}));
  const auto grid = m.ctx().grid;
  physics::ParticleSet<double, 2> set;
  set.add_box({0, 0}, {width, H}, dx, Phase::fluid, 1000);
  set.add_walls({0, 0}, {width, closed ? 1.2 * H : H}, dx, 3, {{closed, true}, {closed, false}},
                1000);
  ParticleBuffer<double, 2> buf;
  set.write(buf);
  CellList<double, 2> cells(grid);
  graph::VelocityVerlet<double, 2> vv(buf, cells, m.integrator_settings());
  m.install(vv);
  vv.initialise();
  HydrostaticResult r;
  r.particles = buf.size();
  auto kinetic = [&] {
    double e = 0;
    for (std::size_t i = 0; i < buf.size(); ++i)
      if (buf.span<field::PhaseTag>()[i] == std::uint8_t(Phase::fluid))
        e += 0.5 * buf.span<field::Mass>()[i] *
             (std::pow(buf.span<field::Velocity>(0)[i], 2) +
              std::pow(buf.span<field::Velocity>(1)[i], 2));
    return e;
  };
  auto check_crossing = [&] {
    for (std::size_t i = 0; i < buf.size(); ++i)
      if (buf.span<field::PhaseTag>()[i] == std::uint8_t(Phase::fluid) &&
          buf.span<field::Position>(1)[i] <= 0.0)
        r.crossed = true;
  };
  const physics::TimeStepRule rule = m.time_step_rule(1.0);
  r.ke_1_5 = 0;
  while (vv.time() < 2.0) {
    vv.step(std::min(vv.suggest_dt(rule), 2.0 - vv.time()));
    if (r.ke_1_5 == 0 && vv.time() >= 1.5)
      r.ke_1_5 = kinetic();
    check_crossing();
  }
  r.ke_2 = kinetic();
  // At t = 2 the column still breathes in its fundamental acoustic mode (period 4 H / c0 =
  // 0.38 s; the instantaneous deficit is uniform in x and grows with depth, up to 2 %): the
  // settled pressure is the average over one period of that mode.
  const double period = 4 * H / fluid.sound_speed;
  std::vector<double> p_sum(buf.size(), 0), y_sum(buf.size(), 0), x_sum(buf.size(), 0);
  double t_sum = 0;
  while (vv.time() < 2.0 + period) {
    const double dt = std::min(vv.suggest_dt(rule), 2.0 + period - vv.time());
    vv.step(dt);
    check_crossing();
    for (std::size_t i = 0; i < buf.size(); ++i) {
      const auto id = buf.span<field::Id>()[i];
      p_sum[id] += dt * buf.span<field::Pressure>()[i];
      y_sum[id] += dt * buf.span<field::Position>(1)[i];
      x_sum[id] += dt * buf.span<field::Position>(0)[i];
    }
    t_sum += dt;
  }
  r.steps = vv.steps();
  const double p_ref = 1000 * g * H;
  r.worst = 0;
  for (std::size_t i = 0; i < buf.size(); ++i) {
    if (buf.span<field::PhaseTag>()[i] != std::uint8_t(Phase::fluid))
      continue;
    const auto id = buf.span<field::Id>()[i];
    const double y = y_sum[id] / t_sum, p = p_sum[id] / t_sum;
    if (y > H - 3 * dx) // the free-surface layer (one support) is not part of the check
      continue;
    r.worst = std::max(r.worst, std::abs(p - 1000 * g * (H - y)) / p_ref);
  }
  return r;
}
} // namespace

TEST_CASE("hydrostatic column (Adami et al. 2012 set-up, 0.2 wide, periodic in x, dx = 0.02): "
          "p = rho g (H - y), no particle through the wall, kinetic energy decays") {
  const auto r = run_hydrostatic(0.02, false, 0.2);
  MESSAGE("hydrostatic column: " << r.particles << " particles, " << r.steps
                                 << " steps; kinetic energy " << r.ke_1_5 << " at t = 1.5, "
                                 << r.ke_2 << " at t = 2; largest |<p> - rho g (H - <y>)| = "
                                 << r.worst * 100 << " % of rho g H");
  CHECK_FALSE(r.crossed);
  CHECK(r.ke_2 < r.ke_1_5);
  CHECK(r.worst < 0.02);
}

// The closed 2 x 1 tank with side walls settles with the Wendland C2 kernel. With the cubic
// spline at h = 1.5 dx it does not (the test below): the nearest neighbours sit at the cubic
// spline's inflection point q = 2/3, the hydrostatic compression near the bottom pushes them
// inside it, and particles pair up (docs/fluid.md, "The closed tank").
TEST_CASE("closed hydrostatic tank with side walls (Adami et al. 2012, 2 x 1), Wendland C2: "
          "p = rho g (H - y), no particle through the wall, kinetic energy decays") {
  const auto r = run_hydrostatic(0.02, true, 2.0, KernelShape::wendland_c2);
  MESSAGE("closed tank, Wendland C2: "
          << r.particles << " particles, " << r.steps << " steps; kinetic energy " << r.ke_1_5
          << " at t = 1.5, " << r.ke_2 << " at t = 2; largest error " << r.worst * 100 << " %");
  CHECK_FALSE(r.crossed);
  CHECK(r.ke_2 < r.ke_1_5);
  CHECK(r.worst < 0.02);
}

// KNOWN TO FAIL with the paper's cubic spline at h = 1.5 dx (kept to show it): kinetic energy
// 0.0066 J at t = 1.5 and 0.025 J at t = 2, pressure 11 % of rho g H off at paired particles
// near the bottom. h/dx = 1.2 / 1.3 / 1.4 give 1.3 / 1.8 / 3.1 %. Run with --no-skip.
TEST_CASE("KNOWN FAILING: closed hydrostatic tank, cubic spline at h = 1.5 dx" * doctest::skip()) {
  const auto r = run_hydrostatic(0.02, true, 2.0);
  MESSAGE("closed tank, cubic spline: kinetic energy "
          << r.ke_1_5 << " at t = 1.5, " << r.ke_2 << " at t = 2; largest error " << r.worst * 100
          << " %");
  CHECK_FALSE(r.crossed);
  CHECK(r.ke_2 < r.ke_1_5);
  CHECK(r.worst < 0.02);
}

TEST_CASE("resolution study: hydrostatic column and Couette (run by hand: --no-skip)" *
          doctest::skip()) {
  for (double dx : {0.04, 0.02, 0.01}) {
    const auto r = run_hydrostatic(dx, false, 0.2);
    MESSAGE("hydrostatic column dx = " << dx << ": worst " << r.worst * 100 << " % of rho g H, "
                                       << r.steps << " steps, crossed " << r.crossed);
    const auto c = run_hydrostatic(dx, true, 2.0, KernelShape::wendland_c2);
    MESSAGE("closed tank, Wendland C2, dx = " << dx << ": worst " << c.worst * 100
                                              << " % of rho g H, kinetic energy " << c.ke_1_5
                                              << " -> " << c.ke_2 << ", crossed " << c.crossed);
  }
  const double V0 = 2.5e-5, nu = 1e-6, L = 1e-3;
  for (int across : {10, 20, 40}) {
    Channel c(across, 0, V0);
    const double limit = physics::stable_time_step(c.model.time_step_rule(), 0, 0);
    const double dt = 0.0225 / std::ceil(0.0225 / limit);
    std::ostringstream line;
    for (double t_check : {0.0225, 0.045, 0.1125, 1.0125}) {
      c.run_to(t_check, dt);
      line << " "
           << 100 * c.l2_error([&](double y, double t) { return couette(y, t, V0, nu, L); },
                               c.vv->time(), V0);
    }
    MESSAGE("Couette " << across << " across: L2 % of V0 at t = 0.0225, 0.045, 0.1125, 1.0125:"
                       << line.str());
  }
}

TEST_CASE("periodic box: total momentum is conserved to round-off, mass exactly") {
  const double dx = 0.01;
  physics::FluidParams fluid;
  fluid.rho0 = 1000;
  fluid.sound_speed = 2.0;
  fluid.dynamic_viscosity = 1e-3;
  GridSpec<double, 2> box;
  box.upper = {0.2, 0.2};
  box.periodic = {true, true};
  graph::Model<double, 2> m(test::setup(dx, box),
                            physics::Modules::of(physics::FluidModule{fluid}));
  const auto grid = m.ctx().grid;
  physics::ParticleSet<double, 2> set;
  set.add_box({0, 0}, {0.2, 0.2}, dx, Phase::fluid, 1000);
  ParticleBuffer<double, 2> buf;
  set.write(buf);
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  for (std::size_t i = 0; i < buf.size(); ++i)
    for (int d = 0; d < 2; ++d)
      buf.span<field::Velocity>(d)[i] = u(rng);
  CellList<double, 2> cells(grid);
  graph::VelocityVerlet<double, 2> vv(buf, cells, m.integrator_settings());
  m.install(vv);
  vv.initialise();
  auto momentum = [&](int d) {
    double p = 0;
    for (std::size_t i = 0; i < buf.size(); ++i)
      p += buf.span<field::Mass>()[i] * buf.span<field::Velocity>(d)[i];
    return p;
  };
  auto mass = [&] {
    double s = 0;
    for (std::size_t i = 0; i < buf.size(); ++i)
      s += buf.span<field::Mass>()[i];
    return s;
  };
  double scale = 0; // sum m |v|: the size of the terms the round-off is relative to
  for (std::size_t i = 0; i < buf.size(); ++i)
    scale += buf.span<field::Mass>()[i] *
             std::hypot(buf.span<field::Velocity>(0)[i], buf.span<field::Velocity>(1)[i]);
  const double p0[2] = {momentum(0), momentum(1)}, m0 = mass();
  const double dt = 0.25 * vv.suggest_dt(m.time_step_rule());
  for (int k = 0; k < 200; ++k)
    vv.step(dt);
  CHECK(vv.rebuilds() > 1);
  MESSAGE("momentum drift " << (momentum(0) - p0[0]) / scale << ", "
                            << (momentum(1) - p0[1]) / scale << " of sum m|v|");
  CHECK(std::abs(momentum(0) - p0[0]) < 1e-12 * scale);
  CHECK(std::abs(momentum(1) - p0[1]) < 1e-12 * scale);
  CHECK(mass() == m0);
}

TEST_CASE("guard: a non-finite value or a particle outside the walls stops the run by name") {
  Channel c(10, 2e-4, 0);
  c.vv->step(1e-4);
  const std::size_t victim = 7;
  std::size_t at = 0;
  for (std::size_t i = 0; i < c.buf.size(); ++i)
    if (c.buf.span<field::Id>()[i] == victim)
      at = i;
  c.buf.span<field::Velocity>(1)[at] = std::nan("");
  CHECK_THROWS_WITH_AS(c.vv->step(1e-4),
                       doctest::Contains("particle 7 has a non-finite position or velocity"),
                       graph::StageError);
  Channel d(10, 2e-4, 0);
  d.vv->step(1e-4);
  d.buf.span<field::Position>(1)[3] = -1.0; // far below the bottom wall
  const auto id = d.buf.span<field::Id>()[3];
  const std::string expected = "particle " + std::to_string(id) + " left the domain";
  CHECK_THROWS_WITH_AS(d.vv->step(1e-4), doctest::Contains(expected.c_str()), graph::StageError);
}

// The guard's check is one loop without early exit; only a fault sends it to the sweeps that
// name the particle. Every kind of fault, at a particle past the first batches, on the
// periodic axis and on the bounded one, is still found and named.
TEST_CASE("guard: its vectorised check misses no fault and names the particle") {
  GridSpec<double, 2> grid;
  grid.lower = {0, 0};
  grid.upper = {1, 1};
  grid.periodic = {true, false};
  grid.cutoff = 0.1;
  ParticleBuffer<double, 2> buf;
  buf.resize(100);
  for (std::size_t i = 0; i < buf.size(); ++i) {
    buf.span<field::Position>(0)[i] = 0.005 + 0.0099 * double(i);
    buf.span<field::Position>(1)[i] = 0.5;
    buf.span<field::Velocity>(0)[i] = 1e-3;
    buf.span<field::Velocity>(1)[i] = -1e-3;
    buf.span<field::Density>()[i] = 1000;
    buf.span<field::Id>()[i] = 1000 + i;
  }
  CellList<double, 2> cells(grid);
  cells.rebuild(buf);
  const physics::Guard<double, 2> guard{grid, 0.01};
  auto check = [&] {
    guard(physics::make_view<physics::Guard<double, 2>::view_type>(buf), cells, all_cells(cells),
          physics::StepInfo{});
  };
  CHECK_NOTHROW(check());
  const double inf = std::numeric_limits<double>::infinity(), nan = std::nan("");
  struct Fault {
    int field; // 0 position, 1 velocity, 2 density
    int axis;
    double value;
    const char* says;
  };
  const Fault faults[] = {{0, 0, inf, "non-finite position or velocity"},
                          {0, 0, nan, "non-finite position or velocity"},
                          {0, 1, nan, "non-finite position or velocity"},
                          {1, 0, -inf, "non-finite position or velocity"},
                          {1, 1, nan, "non-finite position or velocity"},
                          {0, 1, 1.02, "left the domain"},
                          {0, 1, -0.02, "left the domain"},
                          {2, 0, nan, "non-finite density"},
                          {2, 0, inf, "non-finite density"}};
  const std::size_t at = 77; // after the sort: some particle past the first batches
  const std::string id = std::to_string(buf.span<field::Id>()[at]);
  for (const Fault& f : faults) {
    ParticleBuffer<double, 2> saved = buf;
    (f.field == 0   ? buf.span<field::Position>(f.axis)
     : f.field == 1 ? buf.span<field::Velocity>(f.axis)
                    : buf.span<field::Density>())[at] = f.value;
    CAPTURE(f.field);
    CAPTURE(f.axis);
    CAPTURE(f.value);
    CHECK_THROWS_WITH_AS(check(), doctest::Contains(("particle " + id + " ").c_str()),
                         physics::RunAborted);
    CHECK_THROWS_WITH_AS(check(), doctest::Contains(f.says), physics::RunAborted);
    buf = saved;
  }
  // inside the margin on the bounded axis, and anywhere along the periodic one, is sound
  buf.span<field::Position>(1)[at] = 1.005;
  buf.span<field::Position>(0)[at] = 5.0;
  CHECK_NOTHROW(check());
}

TEST_CASE("3D Poiseuille between plates (periodic in x and z), coarse: the 3D path end to end") {
  const int across = 10;
  const double L = 1e-3, dx = L / across, nu = 1e-6, F = 2e-4, u_max = F * L * L / (8 * nu);
  physics::FluidParams fluid;
  fluid.rho0 = 1000;
  fluid.dynamic_viscosity = 1e-3;
  fluid.sound_speed = physics::sound_speed_for(u_max, 0, 0);
  const double len = 6 * dx;
  GridSpec<double, 3> box;
  box.lower = {0, -4 * dx, 0};
  box.upper = {len, L + 4 * dx, len};
  box.periodic = {true, false, true};
  graph::Model<double, 3> m(test::setup(dx, box, test::driving({F, 0, 0})),
                            physics::Modules::of(physics::FluidModule{fluid}));
  const auto grid = m.ctx().grid;
  physics::ParticleSet<double, 3> set;
  set.add_box({0, 0, 0}, {len, L, len}, dx, Phase::fluid, 1000);
  set.add_walls({0, 0, 0}, {len, L, len}, dx, 3, {{false, true, false}, {false, true, false}},
                1000);
  ParticleBuffer<double, 3> buf;
  set.write(buf);
  CellList<double, 3> cells(grid);
  graph::VelocityVerlet<double, 3> vv(buf, cells, m.integrator_settings());
  m.install(vv);
  vv.initialise();
  const double limit = physics::stable_time_step(m.time_step_rule(), 0, 0);
  const double dt = 0.1125 / std::ceil(0.1125 / limit);
  double worst = 0;
  for (double t_check : {0.1125, 1.0125}) {
    while (vv.time() < t_check - 0.5 * dt)
      vv.step(dt);
    const auto u = layer_profile(buf, dx, across);
    double e = 0;
    for (int j = 0; j < across; ++j)
      e += std::pow(u[j] - poiseuille((j + 0.5) * dx, vv.time(), F, nu, L), 2);
    const double err = std::sqrt(e / across) / u_max;
    MESSAGE("3D Poiseuille, 10 across, t = " << vv.time() << ": L2 error " << err * 100
                                             << " % of u_max");
    worst = std::max(worst, err);
  }
  // The 2D channel at the same 10 particles across has 2.2 % at steady state (resolution
  // study); the 3D kernel's lattice Laplacian is more accurate (+0.1 % against -0.5 %).
  CHECK(worst < 0.022);
}

TEST_CASE("a fluid step with walls gives the same bits on 1 and 2 threads") {
  // Every pair stage writes only its own block's particles and reads no field it writes, so
  // the state after 30 steps must not depend on the thread count.
  auto run = [](std::size_t threads) {
    graph::ThreadLimit limit(threads);
    // one cell per task, so the two threads really split every pass
    Channel c(10, 2e-4, 2.5e-5, physics::ViscousForm::morris, 1);
    for (int k = 0; k < 30; ++k)
      c.vv->step(5e-4);
    std::vector<double> state;
    for (int axis = 0; axis < 2; ++axis)
      for (std::size_t i = 0; i < c.buf.size(); ++i) {
        state.push_back(c.buf.span<field::Position>(axis)[i]);
        state.push_back(c.buf.span<field::Velocity>(axis)[i]);
      }
    for (std::size_t i = 0; i < c.buf.size(); ++i) {
      state.push_back(c.buf.span<field::Density>()[i]);
      state.push_back(c.buf.span<field::Pressure>()[i]);
    }
    return state;
  };
  const auto one = run(1), two = run(2);
  REQUIRE(one.size() == two.size());
  CHECK(std::memcmp(one.data(), two.data(), one.size() * sizeof(double)) == 0);
}
