// Whole solid steps (solid issue): a free block of hypo-elastic solid (E = 1e6 Pa, nu = 0.3,
// plane strain in 2D) with random velocities (1 % of c0) and a random deviatoric pre-stress, so
// that the artificial stress has tension to act on; h = 1.5 dx, every stage of the solid model
// (rate pass with the gradient correction, Jaumann rate, EOS, stress term, artificial stress,
// momentum with artificial viscosity and stress, prescribed motion, guard, kicks and drifts)
// and a re-sort every 10 steps (skin 0.05 dx).
//
// Names: solid_step/<precision>/<dim>d/100000/threads:<t>. Counters:
// particle_steps_per_second and share_<stage>; share_artificial_stress is the per-particle
// eigen-decomposition (Eigen's closed form) and its rotation back.
//
// reference_passes/<scalar|simd>/double/2d/example_3_1_block: the total-Lagrangian solid's three
// passes (rates, deformation, momentum: physics/total_lagrangian.hpp) once each, on one thread,
// over a block the size of example 3.1's (17 x 53 particles at 3 um, Wendland C2, h = 1.5 dx),
// sheared by 10 % and jittered by 0.05 dx. Counter: particles_per_second (of the three).

#include "biosph/graph/model.hpp"
#include "biosph/physics/geometry.hpp"
#include "biosph/physics/total_lagrangian.hpp"
#include "time_steps.hpp"

#include <benchmark/benchmark.h>

#include <random>
#include <string>

using namespace biosph;
using namespace biosph::kernels;

namespace {

template <class T, int Dim>
void solid_step(benchmark::State& state, int n, int threads) {
  const T dx = T(0.01), side = T(n) * dx;
  physics::SolidParams solid;
  solid.rho0 = 1000;
  solid.youngs_modulus = 1e6;
  solid.poisson_ratio = 0.3;
  graph::ModelSetup setup;
  setup.resolution.dx = double(dx);
  setup.skin = 0.05;
  for (int a = 0; a < Dim; ++a) {
    setup.domain.lower[a] = -double(side);
    setup.domain.upper[a] = 2 * double(side);
  }
  graph::Model<T, Dim> m(setup, physics::Modules::of(physics::SolidModule{solid}));
  using Vec = std::array<T, Dim>;
  Vec lo{}, hi{};
  hi.fill(side);
  physics::ParticleSet<T, Dim> set;
  set.add_box(lo, hi, dx, Phase::biofilm, T(1000));
  ParticleBuffer<T, Dim> buf;
  set.write(buf);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  const double c0 = solid.sound_speed(Dim);
  for (std::size_t i = 0; i < buf.size(); ++i) {
    for (int d = 0; d < Dim; ++d)
      buf.template span<field::Velocity>(d)[i] = T(0.01 * c0 * u(rng));
    for (int c = 0; c < physics::field::Stress::components(Dim); ++c)
      buf.template span<physics::field::Stress>(c)[i] = T(1e3 * u(rng));
  }
  CellList<T, Dim> cells(m.ctx().grid);
  graph::ThreadLimit limit(threads);
  auto settings = m.integrator_settings();
  settings.rebuild_every = 10;
  graph::VelocityVerlet<T, Dim> vv(buf, cells, settings);
  m.install(vv);
  vv.initialise();
  bench::time_steps(state, vv, m.time_step_rule(1.0), buf.size());
}

void reference_passes(benchmark::State& state, Backend backend) {
  const double dx = 3e-6;
  physics::ParticleSet<double, 2> set;
  set.add_box({0, -3 * dx}, {17 * dx, 50 * dx}, dx, Phase::biofilm, 1000);
  ParticleBuffer<double, 2> buf;
  set.write(buf);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  for (std::size_t i = 0; i < buf.size(); ++i) {
    auto x = buf.span<field::Position>(0), y = buf.span<field::Position>(1);
    x[i] += 0.1 * y[i] + 0.05 * dx * u(rng);
    y[i] += 0.05 * dx * u(rng);
    for (int d = 0; d < 2; ++d)
      buf.span<field::Velocity>(d)[i] = 1e-4 * u(rng);
    for (int c = 0; c < 4; ++c)
      buf.span<physics::field::StressTerm>(c)[i] = 1e-6 * u(rng);
  }
  physics::ReferenceSetting<double, 2> setting{
      SmoothingKernel<double, 2>::from_spacing(dx, default_h_over_dx, KernelShape::wendland_c2),
      physics::SolidParams::from_shear_modulus(1.0, 0.45, 1000)};
  setting.backend = backend;
  GridSpec<double, 2> grid;
  grid.lower = {-20 * dx, -20 * dx};
  grid.upper = {40 * dx, 70 * dx};
  grid.cutoff = setting.kernel.support();
  CellList<double, 2> cells(grid);
  cells.rebuild(buf);
  const physics::CellBlock all{0, cells.cell_count()};
  const auto rates = physics::make_view<physics::ReferenceRatesView<double, 2>>(buf);
  const auto deformation = physics::make_view<physics::ReferenceDeformationView<double, 2>>(buf);
  const auto momentum = physics::make_view<physics::ReferenceMomentumView<double, 2>>(buf);
  for (auto _ : state) {
    physics::reference_rates(cells, setting, rates, all);
    physics::reference_deformation(cells, setting, deformation, all);
    physics::reference_momentum(cells, setting, momentum, all);
    benchmark::DoNotOptimize(buf.span<field::Acceleration>(0)[0]);
  }
  state.counters["particles_per_second"] = benchmark::Counter(
      double(buf.size()) * double(state.iterations()), benchmark::Counter::kIsRate);
}

template <class T>
void register_all(const char* precision) {
  for (int threads : {1, 2}) {
    const std::string t = "/threads:" + std::to_string(threads);
    benchmark::RegisterBenchmark(
        (std::string("solid_step/") + precision + "/3d/100000" + t).c_str(),
        [=](benchmark::State& st) { solid_step<T, 3>(st, 46, threads); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime()
        ->Iterations(20);
    benchmark::RegisterBenchmark(
        (std::string("solid_step/") + precision + "/2d/100000" + t).c_str(),
        [=](benchmark::State& st) { solid_step<T, 2>(st, 316, threads); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime()
        ->Iterations(40);
  }
}

} // namespace

int main(int argc, char** argv) {
  register_all<double>("double");
  register_all<float>("float");
  for (Backend b : {Backend::scalar, Backend::simd})
    benchmark::RegisterBenchmark((std::string("reference_passes/") +
                                  (b == Backend::simd ? "simd" : "scalar") +
                                  "/double/2d/example_3_1_block")
                                     .c_str(),
                                 [=](benchmark::State& st) { reference_passes(st, b); })
        ->Unit(benchmark::kMicrosecond);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv))
    return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
