// The example 3.1 step (FSI issue): the paper's block in a Couette channel at its resolution
// (dx = 3 um; channel 600 x 300 um, periodic in x, block 51 x 150 um of G = 1 Pa anchored in
// the bottom wall), the top plate at 1 mm/s, gravity, the hydrostatic start and split, Wendland
// C2 as in tools/cases/example_3_1_block_in_couette.toml. Every stage of the coupled model
// (fluid, interface force, solid) and the re-sort at its normal (skin) frequency.
//
// Names: fsi_step/double/2d/example_3_1/threads:<t> (the updated-Lagrangian solid) and
// fsi_step/double/2d/example_3_1_total_lagrangian/threads:<t> (solid.formulation =
// "total_lagrangian", whose solid stages are reference_rates, reference_deformation,
// reference_stress_term and reference_momentum). Counters: particle_steps_per_second and
// share_<task> for each task of the graph: a pair pass (continuity, wall_extrapolation,
// fluid_momentum, interface_force, solid_rates, solid_momentum, ...) or per-particle stages
// that run as one task, named joined by '+' (equation_of_state+mirror_fluid_velocity,
// half_kick+half_drift, ...; docs/graph.md).
//
// The particles start on their lattice, where the drivers' branches repeat from group to
// group; a fluid that has flowed runs its pair passes slower (docs/kernels.md, "Tuned on a
// lattice"). Time a flowed state with a run resumed from a checkpoint of the shear phase.

#include "biosph/graph/model.hpp"
#include "biosph/physics/geometry.hpp"
#include "biosph/physics/hydrostatic.hpp"
#include "time_steps.hpp"

#include <benchmark/benchmark.h>

#include <string>
#include <utility>

using namespace biosph;
using namespace biosph::kernels;

namespace {

void fsi_step(benchmark::State& state, int threads, physics::SolidFormulation formulation) {
  const double dx = 3e-6, L = 6e-4, H = 3e-4, lo = 2.76e-4, hi = 3.27e-4, top = 1.5e-4;
  physics::FluidParams fluid;
  fluid.rho0 = 1000;
  fluid.dynamic_viscosity = 1.002e-3;
  fluid.sound_speed = physics::sound_speed_for(1e-3, 9.81, H);
  fluid.initial_pressure = physics::InitialPressure::hydrostatic;
  auto solid = physics::SolidParams::from_shear_modulus(1.0, 0.5, 1000);
  solid.stress_epsilon = 0.6; // the updated-Lagrangian variant, as the case had it before
  solid.formulation = formulation;
  graph::ModelSetup setup;
  setup.resolution.dx = dx;
  setup.resolution.kernel = KernelShape::wendland_c2;
  setup.forces.gravity = {0, -9.81, 0};
  setup.forces.hydrostatic_split = true; // as the case
  setup.domain.lower = {0, -5 * dx, 0};
  setup.domain.upper = {L, H + 5 * dx, 0};
  setup.domain.periodic = {true, false, false};
  graph::Model<double, 2> m(setup, physics::Modules::of(physics::FluidModule{fluid},
                                                        physics::InterfaceModule{},
                                                        physics::SolidModule{solid}));
  physics::ParticleSet<double, 2> set;
  set.add_box({lo, 0}, {hi, top}, dx, Phase::biofilm, 1000);
  set.add_box({lo, -3 * dx}, {hi, 0}, dx, Phase::biofilm, 1000, {}, flag::prescribed);
  const std::size_t solids = set.size();
  set.add_box({0, 0}, {L, H}, dx, Phase::fluid, 1000);
  set.add_walls({0, 0}, {L, H}, dx, 3, {{false, true}, {false, false}}, 1000);
  set.add_walls({0, 0}, {L, H}, dx, 3, {{false, false}, {false, true}}, 1000, {1e-3, 0});
  set.remove_if([&](const auto& x) { return x[0] > lo && x[0] < hi && x[1] < top; }, solids);
  ParticleBuffer<double, 2> buf;
  set.write(buf);
  m.start(buf); // the hydrostatic start: fluid density, p_ref, the split
  CellList<double, 2> cells(m.ctx().grid);
  graph::ThreadLimit limit(threads);
  graph::VelocityVerlet<double, 2> vv(buf, cells, m.integrator_settings());
  m.install(vv);
  vv.initialise();
  bench::time_steps(state, vv, m.time_step_rule(1.0), buf.size());
}

} // namespace

int main(int argc, char** argv) {
  using F = physics::SolidFormulation;
  for (const auto& [formulation, suffix] :
       {std::pair{F::updated_lagrangian, ""}, std::pair{F::total_lagrangian, "_total_lagrangian"}})
    for (int threads : {1, 2})
      benchmark::RegisterBenchmark(
          ("fsi_step/double/2d/example_3_1" + std::string(suffix) +
           "/threads:" + std::to_string(threads))
              .c_str(),
          [=](benchmark::State& st) { fsi_step(st, threads, formulation); })
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime()
          ->Iterations(200);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv))
    return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
