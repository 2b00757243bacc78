#include "biosph/graph/integrator.hpp"
#include "biosph/physics/flux_drive.hpp"
#include "biosph/physics/sph_stages.hpp"
#include "biosph/physics/time_step.hpp"
#include "support/point_sets.hpp"

#include <doctest/doctest.h>

#include <cmath>

using namespace biosph;
using namespace biosph::kernels;
namespace bt = biosph::test;
using physics::StepInfo;

namespace {

// a += -omega^2 (x - centre): a harmonic oscillator per particle, as a force stage.
template <class T, int Dim>
struct Spring {
  using view_type = View<T, Dim, In<field::Position>, Out<field::Acceleration>>;
  static constexpr const char* name = "spring";
  T omega2;
  std::array<T, Dim> centre;
  template <class Cells>
  void operator()(const view_type& v, const Cells& cells, CellBlock block, const StepInfo&) const {
    const auto [first, last] = physics::particle_range(cells, block);
    for (int d = 0; d < Dim; ++d)
      for (std::size_t i = first; i < last; ++i)
        v.template get<field::Acceleration>(d)[i] -=
            omega2 * (v.template get<field::Position>(d)[i] - centre[d]);
  }
};

struct Particles {
  ParticleBuffer<double, 2> buf;
  CellList<double, 2> cells;
  explicit Particles(double box = 100.0)
      : cells(grid(box)) {
    const double x0[4][2] = {{50, 50}, {52, 49}, {47, 53}, {51, 51.5}};
    const double v0[4][2] = {{0.3, -0.1}, {0, 0.2}, {-0.4, 0.1}, {0.05, 0.05}};
    buf.resize(4);
    for (std::size_t i = 0; i < 4; ++i)
      for (int d = 0; d < 2; ++d) {
        buf.span<field::Position>(d)[i] = x0[i][d];
        buf.span<field::Velocity>(d)[i] = v0[i][d];
        buf.span<field::Id>()[i] = i;
      }
  }
  static GridSpec<double, 2> grid(double box) {
    GridSpec<double, 2> g;
    g.upper = {box, box};
    g.cutoff = 10;
    return g;
  }
  double x(std::size_t id, int d) { return buf.span<field::Position>(d)[index(id)]; }
  double v(std::size_t id, int d) { return buf.span<field::Velocity>(d)[index(id)]; }
  std::size_t index(std::size_t id) {
    for (std::size_t i = 0; i < buf.size(); ++i)
      if (buf.span<field::Id>()[i] == id)
        return i;
    return 0;
  }
};

using Integrator = graph::VelocityVerlet<double, 2>;
} // namespace

TEST_CASE("integrator: constant acceleration lands on the exact parabola") {
  Particles p;
  Integrator::Settings s;
  s.body_force.g = {0.25, -1.5};
  s.update_density = false;
  Integrator vv(p.buf, p.cells, s);
  vv.initialise();
  const double dt = 0.01;
  const int n = 300;
  for (int k = 0; k < n; ++k)
    vv.step(dt);
  const double t = n * dt;
  CHECK(vv.time() == doctest::Approx(t).epsilon(n * 2.3e-16)); // n additions of dt
  const double x0[2] = {50, 50}, v0[2] = {0.3, -0.1};
  for (int d = 0; d < 2; ++d) {
    // velocity Verlet is exact for constant a; what is left is round-off of n additions
    CHECK(std::abs(p.x(0, d) - (x0[d] + v0[d] * t + 0.5 * s.body_force.g[d] * t * t)) < 1e-11);
    CHECK(std::abs(p.v(0, d) - (v0[d] + s.body_force.g[d] * t)) < 1e-12);
  }
}

TEST_CASE("integrator: a flux drive's acceleration joins g, scaled for solids, not for walls") {
  Particles p;
  // particle ids 0..3: fluid, biofilm, wall, detached
  const Phase phases[4] = {Phase::fluid, Phase::biofilm, Phase::wall, Phase::detached};
  for (std::size_t i = 0; i < 4; ++i)
    p.buf.span<field::PhaseTag>()[p.index(i)] = std::uint8_t(phases[i]);
  Integrator::Settings s;
  s.body_force.g = {0.25, -1.5};
  s.body_force.solid_drive_scale = 0.8; // rho_f / rho_s
  s.update_density = false;
  Integrator vv(p.buf, p.cells, s);
  vv.initialise();
  const double drive = 0.5, dt = 0.01;
  vv.set_drive({drive, 0, 0});
  const int n = 100;
  for (int k = 0; k < n; ++k)
    vv.step(dt);
  const double t = n * dt, v0[4] = {0.3, 0, -0.4, 0.05};
  // a^0 = g (initialise ran before the drive was set), every later a^k = g + drive; velocity
  // Verlet then gives v = v0 + a t - (a - g) dt / 2, exact up to round-off
  const double a_x[4] = {0.25 + drive, 0.25 + 0.8 * drive, 0, 0.25 + drive};
  for (std::size_t i = 0; i < 4; ++i) {
    const double expected =
        phases[i] == Phase::wall ? v0[i] : v0[i] + a_x[i] * t - (a_x[i] - 0.25) * dt / 2;
    CHECK(std::abs(p.v(i, 0) - expected) < 1e-12);
  }
  // Eq. 28's g: the fluid's, or the solid's share
  const auto g_fluid = s.body_force.at(StepInfo{0, dt, 0, {drive, 0, 0}});
  const auto g_solid = s.body_force.at(StepInfo{0, dt, 0, {drive, 0, 0}}, Phase::biofilm);
  CHECK(g_fluid[0] == doctest::Approx(0.25 + drive));
  CHECK(g_solid[0] == doctest::Approx(0.25 + 0.8 * drive));
  CHECK(g_fluid[1] == -1.5);
}

TEST_CASE("flux drive: its sums take fluid and detached particles only, in any count") {
  // 8-lane partial sums: counts below, at and past a multiple of the lanes, against a
  // long-double oracle over the same particles
  for (const std::size_t n : {std::size_t(5), std::size_t(64), std::size_t(1003)}) {
    ParticleBuffer<double, 2> buf;
    buf.resize(n);
    long double momentum = 0, force = 0, mass = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Phase phase = Phase(i % 4); // fluid, biofilm, wall, detached in turn
      const double m = 1 + 0.001 * double(i % 17), u = std::sin(0.1 * double(i)),
                   a = std::cos(0.37 * double(i));
      buf.span<field::PhaseTag>()[i] = std::uint8_t(phase);
      buf.span<field::Mass>()[i] = m;
      buf.span<field::Velocity>(0)[i] = u;
      buf.span<field::Velocity>(1)[i] = 7; // another axis: not summed
      buf.span<field::Acceleration>(0)[i] = a;
      if (phase == Phase::fluid || phase == Phase::detached) {
        momentum += (long double)m * u;
        force += (long double)m * a;
        mass += m;
      }
    }
    const physics::FluxDriveParams params{0, 2.0, 0.5, 3.0, 4.0}; // axis, Q*, tau, L, rho0
    const double rho0_L = 4.0 * 3.0;
    physics::FluxDrive drive(params, 0.25);
    CHECK(drive.flux(buf) == doctest::Approx(double(momentum) / rho0_L).epsilon(1e-14));
    // a = e / tau - (<a> - a_p), e = (Q* rho0 L - sum m u) / M
    const double e = (2.0 * rho0_L - double(momentum)) / double(mass);
    const double expected = e / 0.5 - (double(force) / double(mass) - 0.25);
    const auto a = drive.update(buf);
    CHECK(a[0] == doctest::Approx(expected).epsilon(1e-13));
    CHECK(a[1] == 0);
    CHECK(drive.applied() == a[0]);
  }
}

namespace {
double oscillator_energy(Particles& p, double omega2) {
  double e = 0;
  for (std::size_t i = 0; i < 4; ++i)
    for (int d = 0; d < 2; ++d)
      e += 0.5 * std::pow(p.v(i, d), 2) + 0.5 * omega2 * std::pow(p.x(i, d) - 50, 2);
  return e;
}
// Position error at t = T against the exact solution x(t) = c + A cos(wt) + (v0/w) sin(wt).
double oscillator_error(double dt, double T) {
  Particles p;
  Integrator::Settings s;
  s.update_density = false;
  s.skin = 1.0;
  Integrator vv(p.buf, p.cells, s);
  const double w = 2.0;
  vv.add_force_stage(Spring<double, 2>{w * w, {50, 50}});
  vv.initialise();
  const int n = int(std::lround(T / dt));
  for (int k = 0; k < n; ++k)
    vv.step(dt);
  const double exact = 50 + (50 - 50) * std::cos(w * T) + 0.3 / w * std::sin(w * T);
  return std::abs(p.x(0, 0) - exact);
}
} // namespace

TEST_CASE("integrator: harmonic oscillator energy stays bounded over 1e5 steps") {
  Particles p;
  Integrator::Settings s;
  s.update_density = false;
  s.skin = 0.5;
  Integrator vv(p.buf, p.cells, s);
  const double omega2 = 4.0, dt = 0.02; // omega dt = 0.04
  vv.add_force_stage(Spring<double, 2>{omega2, {50, 50}});
  vv.initialise();
  const double e0 = oscillator_energy(p, omega2);
  double worst = 0, worst_late = 0;
  const int n = 100000;
  for (int k = 0; k < n; ++k) {
    vv.step(dt);
    if (k % 100 == 0) {
      const double err = std::abs(oscillator_energy(p, omega2) / e0 - 1);
      worst = std::max(worst, err);
      if (k > 9 * n / 10)
        worst_late = std::max(worst_late, err);
    }
  }
  MESSAGE("max relative energy error over 1e5 steps: " << worst << " (last 10 %: " << worst_late
                                                       << "), rebuilds " << vv.rebuilds());
  // Velocity Verlet conserves E' = v^2/2 + omega^2 x^2/2 (1 - (omega dt)^2/4) exactly (up to
  // round-off), so E / E0 - 1 stays within q / (1 - q), q = (omega dt)^2 / 4 = 4e-4, for ever;
  // the last tenth of the run is no worse than the whole (no drift).
  const double q = omega2 * dt * dt / 4;
  CHECK(worst <= q / (1 - q) * (1 + 1e-6));
  CHECK(worst_late <= worst);
  CHECK(worst_late > 0.5 * worst); // bounded oscillation, not decay towards zero either
}

TEST_CASE("integrator: second-order convergence in dt") {
  const double T = 3.0;
  const double e1 = oscillator_error(0.02, T), e2 = oscillator_error(0.01, T),
               e4 = oscillator_error(0.005, T);
  const double order1 = std::log2(e1 / e2), order2 = std::log2(e2 / e4);
  MESSAGE("errors " << e1 << " " << e2 << " " << e4 << ", observed orders " << order1 << " "
                    << order2);
  CHECK(order1 == doctest::Approx(2.0).epsilon(0.05));
  CHECK(order2 == doctest::Approx(2.0).epsilon(0.05));
}

TEST_CASE("integrator: running forward, flipping velocities and running back returns home") {
  Particles p;
  Integrator::Settings s;
  s.update_density = false;
  s.skin = 0.5;
  Integrator vv(p.buf, p.cells, s);
  vv.add_force_stage(Spring<double, 2>{3.0, {50, 50}});
  vv.initialise();
  double x0[4][2];
  for (std::size_t i = 0; i < 4; ++i)
    for (int d = 0; d < 2; ++d)
      x0[i][d] = p.x(i, d);
  const int n = 2000;
  for (int k = 0; k < n; ++k)
    vv.step(0.01);
  for (std::size_t i = 0; i < p.buf.size(); ++i)
    for (int d = 0; d < 2; ++d)
      p.buf.span<field::Velocity>(d)[i] *= -1;
  for (int k = 0; k < n; ++k)
    vv.step(0.01);
  double worst = 0;
  for (std::size_t i = 0; i < 4; ++i)
    for (int d = 0; d < 2; ++d)
      worst = std::max(worst, std::abs(p.x(i, d) - x0[i][d]));
  MESSAGE("largest return error after 2 x 2000 steps: " << worst);
  CHECK(worst < 1e-10); // round-off of 4000 steps on coordinates ~50: ~1e-13 .. 1e-11
}

TEST_CASE("integrator: the skin rule keeps the neighbour search complete") {
  // A jittered block drifts at uniform speed; densities from the pipeline's stale-but-within-
  // skin cell list must equal densities from a fresh sort of the same positions.
  const double dx = 0.1;
  auto set = bt::lattice<double, 2>(20, dx, 3 * dx + 2 * 0.05, 0.4, true, 3);
  ParticleBuffer<double, 2> buf;
  bt::fill(buf, set, dx, 1000.0, [](const std::array<double, 2>& x) {
    return std::array<double, 2>{0.7, 0.2 * std::sin(3 * x[0])};
  });
  CellList<double, 2> cells(set.grid);
  Integrator::Settings s;
  s.skin = 0.05;
  s.update_density = false;
  Integrator vv(buf, cells, s);
  const auto w = SmoothingKernel<double, 2>::from_spacing(dx);
  vv.add_rate_stage(physics::SummationDensityStage<double, 2>{w});
  vv.initialise();
  for (int k = 0; k < 60; ++k)
    vv.step(0.01);
  CHECK(vv.rebuilds() > 3);
  CHECK(vv.rebuilds() < 60); // not every step: the skin is used
  // Reference: sort a copy now and recompute at the positions the last rate pass saw
  // (r^{n+1/2} = r^{n+1} - dt/2 v^{n+1/2}; no forces, so v is constant).
  ParticleBuffer<double, 2> ref = buf;
  for (std::size_t i = 0; i < ref.size(); ++i)
    for (int d = 0; d < 2; ++d)
      ref.span<field::Position>(d)[i] -= 0.005 * ref.span<field::Velocity>(d)[i];
  CellList<double, 2> fresh(set.grid);
  fresh.rebuild(ref);
  summation_density(fresh, w, ref.view<In<field::Position>, In<field::Mass>, Out<field::Density>>(),
                    Backend::scalar, all_cells(fresh));
  std::vector<double> by_id(buf.size());
  for (std::size_t i = 0; i < ref.size(); ++i)
    by_id[ref.span<field::Id>()[i]] = ref.span<field::Density>()[i];
  for (std::size_t i = 0; i < buf.size(); ++i)
    REQUIRE(buf.span<field::Density>()[i] ==
            doctest::Approx(by_id[buf.span<field::Id>()[i]]).epsilon(1e-12));
}

TEST_CASE("time step: Eq. 40/41 terms, safety factor, fixed dt, bad input") {
  physics::TimeStepRule r;
  r.h = 1.5e-6;
  r.sound_speed = 0.1;
  CHECK(physics::stable_time_step(r, 0.0, 0.0) == doctest::Approx(0.25 * 1.5e-6 / 0.1));
  CHECK(physics::stable_time_step(r, 0.1, 0.0) == doctest::Approx(0.25 * 1.5e-6 / 0.2));
  r.kinematic_viscosity = 1e-6; // 0.125 h^2 / nu = 2.8e-7 s < 3.75e-6 s
  CHECK(physics::stable_time_step(r, 0.0, 0.0) == doctest::Approx(0.125 * 2.25e-12 / 1e-6));
  r.kinematic_viscosity = 0;
  CHECK(physics::stable_time_step(r, 0.0, 1e6) == doctest::Approx(0.25 * std::sqrt(1.5e-6 / 1e6)));
  r.diffusivity = 1e-9; // Eq. 41: 0.125 h^2 / D = 2.8e-4 s
  r.sound_speed = 0;
  CHECK(physics::stable_time_step(r, 0.0, 0.0) == doctest::Approx(0.125 * 2.25e-12 / 1e-9));
  r.safety = 0.5;
  CHECK(physics::stable_time_step(r, 0.0, 0.0) == doctest::Approx(0.5 * 0.125 * 2.25e-12 / 1e-9));
  r.fixed_dt = 1e-7;
  CHECK(physics::stable_time_step(r, 5.0, 5.0) == 1e-7);
  r.fixed_dt = 0;
  r.safety = 1.5;
  CHECK_THROWS_WITH_AS(physics::stable_time_step(r, 0, 0), doctest::Contains("safety"),
                       std::invalid_argument);
  physics::TimeStepRule nothing;
  nothing.h = 1;
  CHECK_THROWS_WITH_AS(physics::stable_time_step(nothing, 0, 0), doctest::Contains("fixed_dt"),
                       std::invalid_argument);
}

TEST_CASE("integrator: suggest_dt uses the live largest speed and acceleration") {
  Particles p;
  Integrator::Settings s;
  s.body_force.g = {0, -4.0};
  s.update_density = false;
  Integrator vv(p.buf, p.cells, s);
  vv.initialise();
  physics::TimeStepRule r;
  r.h = 1.0;
  r.sound_speed = 1.0;
  const double vmax = std::sqrt(0.4 * 0.4 + 0.1 * 0.1); // particle 2
  CHECK(vv.suggest_dt(r) ==
        doctest::Approx(std::min(0.25 / (1 + vmax), 0.25 * std::sqrt(1 / 4.0))));
  CHECK_THROWS_AS(vv.step(-1.0), std::invalid_argument);
  CHECK_THROWS_AS(vv.add_force_stage(Spring<double, 2>{1, {0, 0}}), std::logic_error);
}
