// Verification of the fluid-solid interface (FSI issue; MODEL.md sec. 7): momentum across the
// interface, the force balance between fluid and solid, and a pre-stressed block at rest in a
// tank under gravity.

#include "biosph/physics/geometry.hpp"
#include "biosph/physics/hydrostatic.hpp"
#include "support/apart_scene.hpp"
#include "support/model.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

using namespace biosph;
using namespace biosph::kernels;
using Phase = kernels::Phase;

namespace {

double sum_over(const ParticleBuffer<double, 2>& buf, Phase phase, auto&& f) {
  double s = 0;
  for (std::size_t i = 0; i < buf.size(); ++i)
    if (buf.span<field::PhaseTag>()[i] == std::uint8_t(phase))
      s += f(i);
  return s;
}

// A 0.2 x 0.2 box, periodic on both axes: fluid (rho 1000) around a 0.08 x 0.06 solid block
// of density 500 (so m_w = rho_f0 V_s differs from m_s), random velocities, no gravity.
struct Box {
  ParticleBuffer<double, 2> buf;
  test::ModelSpec<double, 2> spec;
  explicit Box(bool viscous_coupling) {
    const double dx = 0.01;
    spec.fluid().rho0 = 1000;
    spec.fluid().sound_speed = 2.0;
    spec.fluid().dynamic_viscosity = 1e-1;
    spec.solid().rho0 = 500;
    spec.solid().youngs_modulus = 2e3;
    spec.solid().poisson_ratio = 0.3;
    spec.interface().viscous_coupling = viscous_coupling;
    spec.running(true, true);
    GridSpec<double, 2> box;
    box.upper = {0.2, 0.2};
    box.periodic = {true, true};
    spec.setup = test::setup(dx, box);
    const std::array<double, 2> lo{0.06, 0.07}, hi{0.14, 0.13};
    physics::ParticleSet<double, 2> set;
    set.add_box({0, 0}, {0.2, 0.2}, dx, Phase::fluid, 1000);
    set.remove_if([&](const auto& x) {
      return x[0] > lo[0] && x[0] < hi[0] && x[1] > lo[1] && x[1] < hi[1];
    });
    set.add_box(lo, hi, dx, Phase::biofilm, 500);
    set.write(buf);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-0.05, 0.05);
    for (std::size_t i = 0; i < buf.size(); ++i)
      for (int d = 0; d < 2; ++d)
        buf.span<field::Velocity>(d)[i] = u(rng);
  }
  double momentum(int d) const {
    double p = 0;
    for (std::size_t i = 0; i < buf.size(); ++i)
      p += buf.span<field::Mass>()[i] * buf.span<field::Velocity>(d)[i];
    return p;
  }
  double momentum_scale() const { // sum m |v|: the size of the terms round-off is relative to
    double s = 0;
    for (std::size_t i = 0; i < buf.size(); ++i)
      s += buf.span<field::Mass>()[i] *
           std::hypot(buf.span<field::Velocity>(0)[i], buf.span<field::Velocity>(1)[i]);
    return s;
  }
  /// The total force along d on one phase, sum m a_d, with a from Acceleration or from another
  /// per-particle acceleration field (Tag).
  template <class Tag = field::Acceleration>
  double force(Phase p, int d) const {
    return sum_over(
        buf, p, [&](std::size_t i) { return buf.span<field::Mass>()[i] * buf.span<Tag>(d)[i]; });
  }
  /// sum m |a_d| over one phase: the size of the terms round-off is relative to.
  double force_magnitude(Phase p, int d) const {
    return sum_over(buf, p, [&](std::size_t i) {
      return buf.span<field::Mass>()[i] * std::abs(buf.span<field::Acceleration>(d)[i]);
    });
  }
  /// Takes `steps` steps of dt (with `substeps` for a sub-cycled solid) and checks that the
  /// total momentum moved by less than 1e-12 of sum m|v| on both axes.
  void check_momentum_conserved(graph::VelocityVerlet<double, 2>& vv, int steps, double dt,
                                unsigned substeps = 1) {
    const double p0[2] = {momentum(0), momentum(1)}, scale = momentum_scale();
    for (int k = 0; k < steps; ++k)
      vv.step(dt, substeps);
    CHECK(vv.rebuilds() > 1);
    for (int d = 0; d < 2; ++d) {
      MESSAGE("momentum drift, axis " << d << ": " << (momentum(d) - p0[d]) / scale
                                      << " of sum m|v|");
      CHECK(std::abs(momentum(d) - p0[d]) < 1e-12 * scale);
    }
  }
};

} // namespace

// Also with a total-Lagrangian solid on its own, shorter smoothing length (solid.h_over_dx):
// its sums are its own, the interface keeps the fluid's kernel, and the shared step follows
// the shorter h.
TEST_CASE("fluid-solid box: the force on the solid is minus the force on the fluid, and total "
          "momentum is conserved to round-off") {
  for (const double own_h : {0.0, 1.2}) {
    CAPTURE(own_h);
    Box box(true);
    if (own_h > 0) {
      box.spec.solid().formulation = physics::SolidFormulation::total_lagrangian;
      box.spec.solid().h_over_dx = own_h;
    }
    const auto model = box.spec.build();
    const double h = model->time_step_rule().h;
    CHECK(h == doctest::Approx((own_h > 0 ? own_h : box.spec.setup.resolution.h_over_dx) *
                               box.spec.setup.resolution.dx));
    auto& buf = box.buf;
    CellList<double, 2> cells(model->ctx().grid);
    graph::VelocityVerlet<double, 2> vv(buf, cells, model->integrator_settings());
    model->install(vv);
    vv.initialise();

    // a^0 without gravity: fluid-fluid and solid-solid pair forces cancel within each phase,
    // so what is left of each phase's total force is the interface force.
    for (int d = 0; d < 2; ++d) {
      const double on_fluid = box.force(Phase::fluid, d), on_solid = box.force(Phase::biofilm, d);
      const double solid_scale = box.force_magnitude(Phase::biofilm, d);
      const double scale = box.force_magnitude(Phase::fluid, d) + solid_scale;
      MESSAGE("axis " << d << ": force on solid " << on_solid << " N/m, on fluid " << on_fluid
                      << ", sum m|a| " << scale);
      CHECK(std::abs(on_solid) > 1e-3 * solid_scale); // a force to balance
      CHECK(std::abs(on_solid + on_fluid) < 1e-12 * scale);
    }
    box.check_momentum_conserved(vv, 200, 0.5 * vv.suggest_dt(model->time_step_rule()));
  }
}

TEST_CASE("fluid-solid box: without the viscous part of the interface force (the paper's "
          "Eq. 29) momentum is not conserved") {
  Box box(false);
  const auto model = box.spec.build();
  CellList<double, 2> cells(model->ctx().grid);
  graph::VelocityVerlet<double, 2> vv(box.buf, cells, model->integrator_settings());
  model->install(vv);
  vv.initialise();
  const double p0[2] = {box.momentum(0), box.momentum(1)}, scale = box.momentum_scale();
  const double dt = 0.5 * vv.suggest_dt(model->time_step_rule());
  for (int k = 0; k < 200; ++k)
    vv.step(dt);
  const double drift = std::hypot(box.momentum(0) - p0[0], box.momentum(1) - p0[1]) / scale;
  MESSAGE("momentum drift " << drift << " of sum m|v|");
  CHECK(drift > 1e-6); // the fluid feels the solid's shear, the solid not the fluid's
}

// The solid sub-cycled (graph/integrator.hpp): the fluid's force on the solid waits in
// interface_acceleration and is given as half kicks at the fluid's step, when the fluid takes
// its own, so total momentum stays conserved to round-off however many substeps the solid
// takes; and the solid's own forces stay within the solid.
TEST_CASE("fluid-solid box, the solid sub-cycled: the interface force is kept apart, and total "
          "momentum is conserved to round-off") {
  Box box(true);
  box.spec.interface().sub_cycle = true;
  const auto model = box.spec.build();
  auto& buf = box.buf;
  CellList<double, 2> cells(model->ctx().grid);
  graph::VelocityVerlet<double, 2> vv(buf, cells, model->integrator_settings());
  model->install(vv);
  vv.initialise();
  for (int d = 0; d < 2; ++d) {
    const double solid_scale = box.force_magnitude(Phase::biofilm, d);
    const double scale = box.force_magnitude(Phase::fluid, d) + solid_scale;
    const double on_solid = box.force<physics::field::InterfaceAcceleration>(Phase::biofilm, d);
    const double on_fluid = box.force(Phase::fluid, d);
    const double solid_own = box.force(Phase::biofilm, d);
    MESSAGE("axis " << d << ": interface force on solid " << on_solid << " N/m, on fluid "
                    << on_fluid << ", the solid's own forces " << solid_own);
    CHECK(std::abs(on_solid) > 1e-3 * solid_scale);
    CHECK(std::abs(on_solid + on_fluid) < 1e-12 * scale);
    CHECK(std::abs(solid_own) < 1e-12 * scale); // solid-solid pairs cancel
  }
  const double dt = 0.5 * vv.suggest_dt(model->time_step_rule());
  box.check_momentum_conserved(vv, 200, dt, 3);
  CHECK_THROWS_AS(vv.step(dt, 0), std::invalid_argument);

  // a continuation from the integrator's state (as from a checkpoint) takes the same steps:
  // 10 more steps, against a second integrator resumed on a copy of the buffer and cells
  ParticleBuffer<double, 2> copy = buf;
  CellList<double, 2> copy_cells = cells;
  graph::VelocityVerlet<double, 2> resumed(copy, copy_cells, model->integrator_settings());
  model->install(resumed);
  resumed.resume(vv.state());
  for (int k = 0; k < 10; ++k) {
    vv.step(dt, 3);
    resumed.step(dt, 3);
  }
  double worst = 0;
  for (std::size_t i = 0; i < buf.size(); ++i)
    for (int d = 0; d < 2; ++d)
      worst = std::max(
          worst, std::abs(buf.span<field::Position>(d)[i] - copy.span<field::Position>(d)[i]));
  CHECK(buf.span<field::Id>()[0] == copy.span<field::Id>()[0]);
  CHECK(worst == 0.0);
}

TEST_CASE("a sub-cycled solid apart from the fluid: m substeps in a fluid step are m steps of "
          "the solid alone, and the fluid's step is its own") {
  // A fluid box on a wall under gravity and, far from it, a free pre-stressed solid block (the
  // scene of support/apart_scene.hpp). Re-sorting before every pass makes the order depend on the
  // positions only, so each phase must come out bit for bit as it does alone: the fluid after
  // 40 steps of dt, the solid after 160 of dt / 4.
  const double dx = 0.01, dt = 2e-5;
  const unsigned m = 4;
  test::ModelSpec<double, 2> spec;
  spec.fluid().rho0 = 1000;
  spec.fluid().dynamic_viscosity = 1e-2;
  spec.fluid().sound_speed = physics::sound_speed_for(0, 9.81, 0.1);
  spec.solid().rho0 = 1000;
  spec.solid().youngs_modulus = 1e5;
  spec.interface().sub_cycle = true;
  GridSpec<double, 2> box;
  box.lower = {-0.1, -0.1};
  box.upper = {1.0, 1.0};
  spec.setup = test::setup(dx, box, test::gravity({0, -9.81, 0}));
  auto run = [&](ParticleBuffer<double, 2>& buf, bool fluid, bool solid, int steps, double step_dt,
                 unsigned substeps) {
    spec.running(fluid, solid);
    const auto model = spec.build();
    CellList<double, 2> cells(model->ctx().grid);
    graph::VelocityVerlet<double, 2> vv(buf, cells, model->integrator_settings());
    model->install(vv);
    vv.initialise();
    for (int k = 0; k < steps; ++k)
      vv.step(step_dt, substeps);
  };
  ParticleBuffer<double, 2> both, fluid_only, solid_only;
  test::build_apart_scene(true, true, dx, both);
  test::build_apart_scene(true, false, dx, fluid_only);
  test::build_apart_scene(false, true, dx, solid_only);
  run(both, true, true, 40, dt, m);
  run(fluid_only, true, false, 40, dt, 1);
  run(solid_only, false, true, 40 * int(m), dt / m, 1);
  const auto diff = test::compare_apart(both, fluid_only, solid_only);
  MESSAGE("sub-cycled against alone: largest difference, fluid " << diff.fluid << ", solid "
                                                                 << diff.solid);
  CHECK(diff.matched);
  CHECK(diff.solid_speed > 1e-3); // the solid fell (g t = 7.8e-3 m/s): something to compare
  CHECK(diff.fluid == 0.0);
  CHECK(diff.solid == 0.0);
}

namespace {

// How the block's reference pressure p_ref is set (MODEL.md sec. 6, physics/hydrostatic.hpp).
enum class Prestress {
  none,             // p_ref = 0
  at_current_depth, // the fluid's hydrostatic pressure where the particle is now (biosph's)
  tied_to_particles // the same, evaluated once at the start and carried by the particles
};

// Example 3.1's settle phase, coarse: a channel 300 um high and 300 um long (periodic in x)
// between fixed walls, with a 48 x 150 um block of G = 1 Pa, rho_s = rho_f, anchored by three
// prescribed layers in the bottom wall's place; gravity 9.81 on from the start, the fluid
// started hydrostatic and the block pre-stressed with the same pressure (MODEL.md sec. 6).
// With `anchored` false the block spans block_bottom..block_top and floats free.
struct SettledBlock {
  ParticleBuffer<double, 2> buf;
  test::ModelSpec<double, 2> spec;
  std::vector<std::array<double, 2>> start; // by id
  std::optional<physics::HydrostaticField<2>> field;
  double dx, H = 3e-4, block_lo = 1.26e-4, block_hi = 1.74e-4, block_bottom = 0, block_top = 1.5e-4;
  SettledBlock(double spacing, Prestress prestress, bool anchored = true)
      : dx(spacing) {
    if (!anchored) { // a square block, centred in the channel
      block_bottom = 0.5 * H - 0.5 * (block_hi - block_lo);
      block_top = 0.5 * H + 0.5 * (block_hi - block_lo);
    }
    auto& fluid = spec.fluid();
    fluid.rho0 = 1000;
    fluid.dynamic_viscosity = 1.002e-3;
    fluid.sound_speed = physics::sound_speed_for(1e-3, 9.81, H);
    fluid.initial_pressure = physics::InitialPressure::hydrostatic;
    spec.solid() = physics::SolidParams::from_shear_modulus(1.0, 0.5, 1000);
    // p_ref at the current depth is the model's hydrostatic reference pressure; tied to the
    // particles it is set once, below, and the model leaves it
    spec.solid().reference_pressure = prestress == Prestress::at_current_depth
                                          ? physics::ReferencePressure::hydrostatic
                                          : physics::ReferencePressure::none;
    spec.running(true, true);
    GridSpec<double, 2> box;
    box.lower = {0, -4 * dx};
    box.upper = {3e-4, H + 4 * dx};
    box.periodic = {true, false};
    spec.setup = test::setup(dx, box, test::gravity({0, -9.81, 0}), KernelShape::wendland_c2);
    physics::ParticleSet<double, 2> set;
    set.add_box({block_lo, block_bottom}, {block_hi, block_top}, dx, Phase::biofilm, 1000);
    if (anchored)
      set.add_box({block_lo, -3 * dx}, {block_hi, 0}, dx, Phase::biofilm, 1000, {},
                  flag::prescribed);
    auto in_block = [&](const std::array<double, 2>& x) {
      // an anchored block's root takes the bottom wall's place
      return x[0] > block_lo && x[0] < block_hi && x[1] < block_top &&
             (anchored || x[1] > block_bottom);
    };
    const std::size_t solids = set.size();
    set.add_box({0, 0}, {3e-4, H}, dx, Phase::fluid, 1000);
    set.add_walls({0, 0}, {3e-4, H}, dx, 3, {{false, true}, {false, true}}, 1000);
    set.remove_if(in_block, solids);
    set.write(buf);
    physics::HydrostaticStart<2> hs;
    hs.gravity = {0, -9.81};
    hs.dx = dx;
    hs.fluid_density = true;
    hs.reference_pressure = prestress != Prestress::none;
    field = physics::hydrostatic_start(buf, fluid, hs);
    REQUIRE(field);
    start.resize(buf.size());
    for (std::size_t i = 0; i < buf.size(); ++i)
      start[buf.span<field::Id>()[i]] = {buf.span<field::Position>(0)[i],
                                         buf.span<field::Position>(1)[i]};
  }
  /// Largest |a| of the fluid and the free block particles at t = 0 (the forces of the start).
  /// The model, started on the particles as they are now (the hydrostatic start again).
  std::unique_ptr<graph::Model<double, 2>> model() {
    auto m = spec.build();
    m->start(buf);
    return m;
  }
  double largest_initial_acceleration() {
    const auto m = model();
    CellList<double, 2> cells(m->ctx().grid);
    graph::VelocityVerlet<double, 2> vv(buf, cells, m->integrator_settings());
    m->install(vv);
    vv.initialise();
    double largest = 0;
    for (std::size_t i = 0; i < buf.size(); ++i)
      if (buf.span<field::PhaseTag>()[i] != std::uint8_t(Phase::wall) &&
          !(buf.span<field::Flags>()[i] & flag::prescribed))
        largest = std::max(largest, std::hypot(buf.span<field::Acceleration>(0)[i],
                                               buf.span<field::Acceleration>(1)[i]));
    return largest;
  }
  /// Runs the coupled model at its own step from t = 0 to t_end (the fluid at rest).
  void run_for(double t_end) {
    const auto m = model();
    CellList<double, 2> cells(m->ctx().grid);
    graph::VelocityVerlet<double, 2> vv(buf, cells, m->integrator_settings());
    m->install(vv);
    vv.initialise();
    const double dt = vv.suggest_dt(m->time_step_rule());
    while (vv.time() < t_end)
      vv.step(dt);
  }
  /// Largest displacement of a block particle from its start, and of a prescribed one.
  std::pair<double, double> block_displacement() const {
    double free = 0, anchored = 0;
    for (std::size_t i = 0; i < buf.size(); ++i) {
      if (buf.span<field::PhaseTag>()[i] != std::uint8_t(Phase::biofilm))
        continue;
      const auto& x0 = start[buf.span<field::Id>()[i]];
      const double d = std::hypot(buf.span<field::Position>(0)[i] - x0[0],
                                  buf.span<field::Position>(1)[i] - x0[1]);
      (buf.span<field::Flags>()[i] & flag::prescribed ? anchored : free) =
          std::max(buf.span<field::Flags>()[i] & flag::prescribed ? anchored : free, d);
    }
    return {free, anchored};
  }
};

} // namespace

TEST_CASE("a pre-stressed block as dense as the fluid settles in a channel at rest (example 3.1's "
          "settle phase, 6 um): it keeps its shape, no fluid enters it, the pressure is "
          "hydrostatic") {
  SettledBlock s(6e-6, Prestress::at_current_depth);
  s.run_for(5e-3);
  const auto& buf = s.buf;
  const auto [moved, anchored_moved] = s.block_displacement();
  const double rho_g_H = 1000 * 9.81 * s.H;
  // pressure against rho g (H - y): the fluid's on a vertical line at x = 30 um (far from the
  // block), the block's own P on its centre line, both below the top and bottom support
  double fluid_error = 0, block_error = 0;
  std::size_t fluid_inside = 0;
  const double h2 = 2 * 1.5 * s.dx; // the support 2h
  for (std::size_t i = 0; i < buf.size(); ++i) {
    const double x = buf.span<field::Position>(0)[i], y = buf.span<field::Position>(1)[i];
    const auto phase = Phase(buf.span<field::PhaseTag>()[i]);
    const double p = buf.span<field::Pressure>()[i], exact = 1000 * 9.81 * (s.H - y);
    const bool interior = y > h2 && y < s.H - h2;
    if (phase == Phase::fluid) {
      if (x > s.block_lo + 0.25 * s.dx && x < s.block_hi - 0.25 * s.dx && y < s.block_top)
        ++fluid_inside;
      if (interior && std::abs(x - 3e-5) < s.dx)
        fluid_error = std::max(fluid_error, std::abs(p - exact) / rho_g_H);
    }
    if (phase == Phase::biofilm && interior && y < s.block_top - h2 &&
        std::abs(x - 0.5 * (s.block_lo + s.block_hi)) < s.dx)
      block_error = std::max(block_error, std::abs(p - exact) / rho_g_H);
  }
  MESSAGE("after 5 ms: block particles moved up to "
          << moved / s.dx << " dx, the anchored ones " << anchored_moved / s.dx
          << " dx; pressure error, % of rho g H: fluid " << 100 * fluid_error << ", block "
          << 100 * block_error);
  CHECK(fluid_inside == 0);
  CHECK(anchored_moved == 0);
  CHECK(moved < 0.1 * s.dx);
  CHECK(fluid_error < 0.02);
  CHECK(block_error < 0.02);
}

TEST_CASE("with the hydrostatic split the settled pressure is hydrostatic everywhere, the "
          "root's corners included") {
  // The test above looks at a line away from the block. Here every fluid and block particle
  // counts, the corners where root, wall and fluid meet included: measured 0.26 % of rho g H
  // with the split; 1.8 % without, measured once (at the case's 6 um, whose root is only
  // 1.5 dx deep, the full pressure is off by 34 % there, the split's by 0.9 %: docs/fsi.md).
  SettledBlock s(6e-6, Prestress::at_current_depth);
  s.spec.setup.forces.hydrostatic_split = true;
  s.run_for(5e-3);
  const physics::PressureReference<2> reference{s.field, 1};
  double largest = 0;
  const auto& buf = s.buf;
  for (std::size_t i = 0; i < buf.size(); ++i) {
    if (buf.span<field::PhaseTag>()[i] == std::uint8_t(Phase::wall))
      continue;
    const std::array<double, 2> x{buf.span<field::Position>(0)[i], buf.span<field::Position>(1)[i]};
    const double p = buf.span<field::Pressure>()[i] + reference.at(x);
    largest = std::max(largest, std::abs(p - 1000 * 9.81 * (s.H - x[1])));
  }
  const double with_split = largest / (1000 * 9.81 * s.H);
  MESSAGE("largest pressure error after 5 ms with the split: " << 100 * with_split
                                                               << " % of rho g H");
  CHECK(with_split < 0.02); // the FSI issue: within 2 % of rho g H
}

TEST_CASE("without the pre-stress the same block is crushed by the water above it") {
  SettledBlock s(6e-6, Prestress::none);
  s.run_for(5e-3);
  const double moved = s.block_displacement().first;
  MESSAGE("after 5 ms: block particles moved up to " << moved / s.dx << " dx");
  CHECK(moved > 0.5 * s.dx);
}

namespace {

/// Turns a free square block a quarter over about its centre after the hydrostatic start (the
/// square block's lattice maps onto itself), runs 5 ms at rest and returns the block's largest
/// displacement from its turned position, in dx.
double turned_block_moves(Prestress prestress) {
  SettledBlock s(6e-6, prestress, false);
  const double cx = 0.5 * (s.block_lo + s.block_hi), cy = 0.5 * (s.block_bottom + s.block_top);
  auto x = s.buf.span<field::Position>(0), y = s.buf.span<field::Position>(1);
  for (std::size_t i = 0; i < s.buf.size(); ++i)
    if (s.buf.span<field::PhaseTag>()[i] == std::uint8_t(Phase::biofilm)) {
      const double u = x[i] - cx, w = y[i] - cy;
      x[i] = cx - w;
      y[i] = cy + u;
      s.start[s.buf.span<field::Id>()[i]] = {x[i], y[i]};
    }
  s.run_for(5e-3);
  return s.block_displacement().first / s.dx;
}

} // namespace

TEST_CASE("a free block as dense as the fluid, turned a quarter over after the hydrostatic "
          "start, stays in balance: p_ref is the hydrostatic pressure at the current depth") {
  // Turned over, each particle sits where another started: p_ref taken at the current depth is
  // unchanged, so the block stays at rest. Carried by the particles, p_ref now grows across
  // the block (by rho g W = 0.47 Pa against G = 1 Pa), its gradient is sideways, and nothing
  // balances it until the block has squeezed itself to take it up with K (rho/rho0 - 1):
  // measured 0.007 dx against 0.11 dx, so the bounds lie between the two with room each side.
  const double following = turned_block_moves(Prestress::at_current_depth);
  const double tied = turned_block_moves(Prestress::tied_to_particles);
  MESSAGE("after 5 ms the turned block moved up to "
          << following << " dx with p_ref at the current depth, " << tied
          << " dx with p_ref tied to it");
  CHECK(following < 0.025);
  CHECK(tied > 0.075);
}

TEST_CASE("the hydrostatic split: a jumbled fluid and block in the hydrostatic state feel no "
          "force, and without the split they do") {
  // Every fluid and free block particle is moved by up to 0.25 dx at random, then takes the
  // hydrostatic density of where it now is (the block keeps rho_s = rho_f, p_ref at its depth).
  // That state is in balance in the continuum. Under the split every stage carries
  // p - p_h(x), which is zero at every particle, and what is left is the small body force
  // g (1 - rho_f/rho) of the fluid's compression (rho/rho_f - 1 up to p_h/(c0^2 rho_f) = 1 %)
  // and the matching p_w of the walls: |a| of order 0.01 g. A stage that forgot the split
  // (the wall extrapolation, the wall density, either equation of state, the solid's wall
  // stress, the body force) would leave p_h ~ 3 Pa unbalanced: |a| ~ p_h / (rho h) ~ 400 m/s^2.
  // Without the split the SPH gradient of p_h itself errs on the jumbled lattice.
  auto jumbled = [](bool split) {
    SettledBlock s(6e-6, Prestress::at_current_depth);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-0.25 * s.dx, 0.25 * s.dx);
    for (std::size_t i = 0; i < s.buf.size(); ++i)
      if (s.buf.span<field::PhaseTag>()[i] != std::uint8_t(Phase::wall) &&
          !(s.buf.span<field::Flags>()[i] & flag::prescribed))
        for (int a = 0; a < 2; ++a)
          s.buf.span<field::Position>(a)[i] += u(rng);
    // the model's start takes the hydrostatic density and p_ref of where each particle is now
    s.spec.setup.forces.hydrostatic_split = split;
    return s.largest_initial_acceleration() / 9.81;
  };
  const double with_split = jumbled(true), without = jumbled(false);
  MESSAGE("largest |a| / g of the jumbled hydrostatic state: " << with_split << " with the split, "
                                                               << without << " without");
  CHECK(with_split < 0.05);
  CHECK(without > 1.0);
}

TEST_CASE("solid.interface_acceleration = false drops the solid's own acceleration from its p_w "
          "(Eq. 28), and only that") {
  Box box(true);
  box.spec.setup.forces.gravity = {0, -2, 0};
  const auto model = box.spec.build();
  auto& buf = box.buf;
  CellList<double, 2> cells(model->ctx().grid);
  graph::VelocityVerlet<double, 2> vv(buf, cells, model->integrator_settings());
  model->install(vv);
  vv.initialise();
  const double dt = 0.5 * vv.suggest_dt(model->time_step_rule());
  for (int k = 0; k < 5; ++k) // the solids pick up accelerations of their own
    vv.step(dt);
  // p_w of the same state with and without a_s, from the stage itself
  auto wall_pressures = [&](bool with_a) {
    auto fluid = box.spec.fluid();
    fluid.interface_solids = true;
    fluid.interface_acceleration = with_a;
    const physics::WallExtrapolationStage<double, 2> stage{
        model->ctx().disc.kernel(), fluid, {{0, -2}, 0, std::nullopt}, kernels::Backend::simd};
    stage(physics::make_view<physics::WallView<double, 2>>(buf), cells,
          physics::CellBlock{0, cells.cell_count()}, physics::StepInfo{vv.time(), dt, 0});
    const auto p = buf.span<physics::field::InterfacePressure>();
    return std::vector<double>(p.begin(), p.end());
  };
  const auto with_a = wall_pressures(true), without_a = wall_pressures(false);
  // the brute-force term: -a_s . sum_f rho_f r_sf W / sum_f W (minimum image, periodic box)
  const auto kernel = model->ctx().disc.kernel();
  double worst = 0, largest = 0, scale = 0;
  for (std::size_t s = 0; s < buf.size(); ++s) {
    if (buf.span<field::PhaseTag>()[s] != std::uint8_t(Phase::biofilm))
      continue;
    double sum_w = 0, sum_r[2] = {0, 0};
    for (std::size_t f = 0; f < buf.size(); ++f) {
      if (buf.span<field::PhaseTag>()[f] != std::uint8_t(Phase::fluid))
        continue;
      double r[2];
      for (int d = 0; d < 2; ++d) {
        r[d] = buf.span<field::Position>(d)[s] - buf.span<field::Position>(d)[f];
        r[d] -= 0.2 * std::round(r[d] / 0.2);
      }
      const double w = kernel.value(std::hypot(r[0], r[1]));
      sum_w += w;
      for (int d = 0; d < 2; ++d)
        sum_r[d] += buf.span<field::Density>()[f] * r[d] * w;
    }
    if (sum_w == 0)
      continue;
    double expected = 0;
    for (int d = 0; d < 2; ++d)
      expected -= buf.span<field::Acceleration>(d)[s] * sum_r[d] / sum_w;
    worst = std::max(worst, std::abs(with_a[s] - without_a[s] - expected));
    largest = std::max(largest, std::abs(expected));
    scale = std::max(scale, std::abs(with_a[s]));
  }
  MESSAGE("largest a_s term " << largest << " Pa (p_w up to " << scale << " Pa); largest mismatch "
                              << worst << " Pa");
  CHECK(largest > 1e-4 * scale); // the switch changes something
  CHECK(worst < 1e-9 * scale);   // and exactly the a_s term
}

namespace {

// The elastic plate under a water column (O'Connor & Rogers 2021), coarse, against the same
// plate under the same load as a body force: span L = 1 m, thickness 0.05 m, 5 particles
// across, clamped by three anchored columns at each end, E = 1e9 Pa, nu = 0.3, plane strain,
// rho_s = 2700 kg/m^3, gravity ramped in over 0.15 s. `water` puts 0.1 m of water on it, held
// by side walls above the clamps; without water the plate's own gravity is raised to carry
// the same load. tools/cases/plate_under_water_column.toml is the full case (2 m of water):
// there the coupled plate-and-column mode swings slowly and is hardly damped; 0.1 m keeps it
// short (about 0.04 s) so that a ramp of four periods settles it.
struct PlateUnderLoad {
  static constexpr double L = 1, t = 0.05, dx = 0.01, rho_s = 2700, rho_f = 1000, depth = 0.1,
                          g = 9.81, ramp = 0.15;
  /// q = g (rho_f H_w + rho_s t): the load per area on the plate [Pa].
  static constexpr double load = g * (rho_f * depth + rho_s * t);
  ParticleBuffer<double, 2> buf;
  test::ModelSpec<double, 2> spec;

  /// `correct_at_interface`: the corrected stress divergence also in the wet rows; `damping`:
  /// zeta [1/s] of the damping acceleration -zeta v (BodyForce).
  explicit PlateUnderLoad(bool water, bool correct_at_interface = false, double damping = 0,
                          bool sub_cycle = false) {
    spec.interface().sub_cycle = sub_cycle;
    spec.solid().correct_at_interface = correct_at_interface;
    spec.solid().reference_pressure = physics::ReferencePressure::none;
    spec.fluid().rho0 = rho_f;
    spec.fluid().dynamic_viscosity = 1e-3;
    spec.fluid().sound_speed = 50; // > 10 sqrt(g H_w); the solid's c (555 m/s) sets the step
    spec.solid().rho0 = rho_s;
    spec.solid().youngs_modulus = 1e9;
    spec.solid().poisson_ratio = 0.3;
    spec.running(water, true);
    GridSpec<double, 2> box;
    box.lower = {-0.1, -0.2};
    box.upper = {1.1, 0.3};
    auto forces = test::gravity({0, water ? -g : -load / (rho_s * t), 0}, ramp);
    forces.damping = damping;
    spec.setup = test::setup(dx, box, forces, KernelShape::wendland_c2);
    physics::ParticleSet<double, 2> set;
    set.add_box({0, -t}, {L, 0}, dx, Phase::biofilm, rho_s);
    for (double x0 : {-3 * dx, L})
      set.add_box({x0, -t}, {x0 + 3 * dx, 0}, dx, Phase::biofilm, rho_s, {}, flag::prescribed);
    if (water) {
      set.add_box({0, 0}, {L, depth}, dx, Phase::fluid, rho_f);
      set.add_walls({0, 0}, {L, depth + 0.1}, dx, 3, {{true, false}, {true, false}}, rho_f);
    }
    set.write(buf);
  }
  /// Mid-span deflection: the mean y of the plate's top-row particles within dx of x = L/2
  /// (they start at y = -dx/2).
  double deflection() const {
    double sum = 0;
    int n = 0;
    for (std::size_t i = 0; i < buf.size(); ++i) {
      const double x = buf.span<field::Position>(0)[i], y = buf.span<field::Position>(1)[i];
      if (buf.span<field::PhaseTag>()[i] == std::uint8_t(Phase::biofilm) &&
          std::abs(x - 0.5 * L) < dx && y > -1.5 * dx) {
        sum += y + 0.5 * dx;
        ++n;
      }
    }
    REQUIRE(n > 0);
    return sum / n;
  }
  /// Runs to t_end; returns the mean deflection over t >= ramp, and counts fluid particles
  /// found inside the plate (more than dx below its top, which sags about 0.1 dx).
  std::pair<double, std::size_t> settle(double t_end) {
    const auto model = spec.build();
    CellList<double, 2> cells(model->ctx().grid);
    graph::VelocityVerlet<double, 2> vv(buf, cells, model->integrator_settings());
    model->install(vv);
    vv.initialise();
    double sum = 0;
    int samples = 0;
    std::size_t crossed = 0;
    const double sample_every = 3.4e-4; // s: 50 of the solid's steps
    double next_sample = ramp;
    while (vv.time() < t_end) {
      const double dt = vv.suggest_dt(model->time_step_rule());
      vv.step(dt, model->sub_cycles()
                      ? model->substeps(dt, vv.suggest_dt(model->solid_time_step_rule()))
                      : 1);
      if (vv.time() >= next_sample) {
        sum += deflection();
        ++samples;
        next_sample += sample_every;
      }
    }
    for (std::size_t i = 0; i < buf.size(); ++i)
      if (buf.span<field::PhaseTag>()[i] == std::uint8_t(Phase::fluid) &&
          buf.span<field::Position>(1)[i] < -dx)
        ++crossed;
    return {sum / samples, crossed};
  }
};

} // namespace

TEST_CASE("a plate under a water column bends as the same plate under the same load as a body "
          "force (O'Connor & Rogers 2021, coarse)") {
  // The coupling's check: the water's weight reaches the plate through the interface, spread
  // along the span as a uniform load, and no water gets into the plate. Both plates share the
  // solid's discretisation error, which at 5 across is large: the dry plate sags 1.76 times
  // the clamped-clamped Euler-Bernoulli value q L^4 / (384 D) (docs/fsi.md; Timoshenko's shear
  // adds 3 % to that value). Measured: wet / dry = 1.037 with the shipped plain divergence in
  // the wet rows, 1.007 with the corrected one there (solid.interface_divergence). The plain
  // sum's cut support softens the top rows in bending (the corrected one is exact for a linear
  // stress field up to the surface, docs/solid.md), so the plain plate gets the 5 %.
  // With the correction what is left is the side walls holding some of the water next to them
  // and the load following the bent surface, a fraction of a per cent: 2 %, and closer than
  // the plain plate. At rest the total load is the water's weight whatever the details of
  // Eq. 28 (dropping its g term at the interface changes the deflection by 4e-5 of it): what
  // this test can catch is a missing or misplaced interface force (without the interface
  // force stage the wet plate carries only its own weight: ratio 0.60, measured), water
  // leaking through, and the correction not reaching the wet rows.
  PlateUnderLoad wet(true), wet_corrected(true, true), dry(false);
  const auto [w_wet, crossed] = wet.settle(0.25);
  const auto [w_corrected, crossed_corrected] = wet_corrected.settle(0.25);
  const double w_dry = dry.settle(0.25).first;
  MESSAGE("corrected divergence in the wet rows: wet " << -w_corrected * 1e3 << " mm (ratio "
                                                       << w_corrected / w_dry << ")");
  const double D = 1e9 * std::pow(PlateUnderLoad::t, 3) / (12 * (1 - 0.3 * 0.3));
  const double analytic = PlateUnderLoad::load * std::pow(PlateUnderLoad::L, 4) / (384 * D);
  MESSAGE("mid-span deflection over t = 0.15..0.25 s: wet "
          << -w_wet * 1e3 << " mm, dry " << -w_dry * 1e3 << " mm (ratio " << w_wet / w_dry
          << "); analytic " << analytic * 1e3 << " mm, dry / analytic " << -w_dry / analytic);
  CHECK(crossed == 0);
  CHECK(crossed_corrected == 0);
  // the dry plate sags as the solid's known error at 5 across says: not stiffer than the
  // analytic value (within the 5 %), and not twice as soft
  CHECK(-w_dry > 0.95 * analytic);
  CHECK(-w_dry < 2 * analytic);
  CHECK(w_wet / w_dry == doctest::Approx(1.0).epsilon(0.05));
  CHECK(w_corrected / w_dry == doctest::Approx(1.0).epsilon(0.02));
  CHECK(std::abs(w_corrected / w_dry - 1) < std::abs(w_wet / w_dry - 1));
}

TEST_CASE("the wet plate with its solid sub-cycled settles where it does with one step for "
          "both") {
  // The static state is the same set of equations whatever the time stepping: at rest the
  // solid's own forces and the fluid's force on it cancel in either scheme. Damped (zeta =
  // 200/s, as the test below) both runs settle onto it, so the two deflections must agree to
  // the settling left over at t = 0.25 s: the one-step plate still creeps 0.23 % from its
  // mean over the window to its last value. Measured: sub-cycled / one step = 1.0011 (mean)
  // and 1.0012 (at 0.25 s). It was 1.010 while the substeps left out the walls next to the
  // solid, whose mirrored stress (SolidWallStress) then went stale: this test caught that.
  PlateUnderLoad one_step(true, true, 200.0), sub_cycled(true, true, 200.0, true);
  const double w_one = one_step.settle(0.25).first;
  const auto [w_sub, crossed] = sub_cycled.settle(0.25);
  const double now_one = one_step.deflection(), now_sub = sub_cycled.deflection();
  MESSAGE("damped wet plate over t = 0.15..0.25 s: one step "
          << -w_one * 1e3 << " mm, sub-cycled " << -w_sub * 1e3 << " mm; at 0.25 s "
          << -now_one * 1e3 << " and " << -now_sub * 1e3 << " mm");
  CHECK(crossed == 0);
  CHECK(w_sub / w_one == doctest::Approx(1.0).epsilon(2e-3));
  CHECK(now_sub / now_one == doctest::Approx(1.0).epsilon(2e-3));
}

TEST_CASE("a damped plate settles where the undamped one swings about (forces.damping)") {
  // The damping a = -zeta v leaves the static state alone (v = 0 there): the dry plate of the
  // test above, damped with zeta = 200/s (the plate's first mode is about 31 Hz, so about a
  // sixth of critical), settles at the undamped plate's mean, and its swing about it shrinks.
  // The mean over t = 0.15..0.25 s of the undamped swing is itself a time average, so they
  // agree to a fraction of a per cent, not to round-off.
  PlateUnderLoad undamped(false), damped(false, false, 200.0);
  const double w_undamped = undamped.settle(0.25).first;
  const double w_damped = damped.settle(0.25).first;
  const double w_now = damped.deflection(), w_free = undamped.deflection();
  MESSAGE("dry plate over t = 0.15..0.25 s: undamped "
          << -w_undamped * 1e3 << " mm, damped " << -w_damped * 1e3 << " mm; at 0.25 s "
          << -w_free * 1e3 << " and " << -w_now * 1e3 << " mm");
  CHECK(w_damped / w_undamped == doctest::Approx(1.0).epsilon(0.005));
  // at the end the damped plate sits on its mean; the undamped one is somewhere in its swing
  CHECK(std::abs(w_now / w_damped - 1) < 1e-3);
  CHECK(std::abs(w_now / w_damped - 1) < std::abs(w_free / w_undamped - 1));
}
