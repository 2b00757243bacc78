// Whole fluid steps (fluid issue): a tank of fluid at rest under gravity with three layers of
// dummy wall particles on the bottom and the sides (free surface on top), h = 1.5 dx, every
// stage of the fluid model (continuity, EOS, wall extrapolation, body force, momentum, guard,
// kicks and drifts, the largest-speed reduction) and a re-sort every 10 steps (skin 0.05 dx).
//
// Names: fluid_step/<precision>/<dim>d/<nominal N>/threads:<t>. Counters:
// particle_steps_per_second (all particles, walls included), fluid_particle_steps_per_second,
// and share_<stage>: the fraction of the stages' summed wall time spent in each stage.
//
// The momentum pass alone (FluidMomentum, the SIMD driver, 1 thread), with and without the
// driver's test for batches wholly outside the cutoff, on a periodic box of fluid as a lattice
// and as a lattice with every particle moved by up to 0.3 dx along each axis. The jittered box
// stands for a fluid that has flowed: example 3.1 at t = 0.25 s has the same candidates and
// batches per particle (70, 11.1) and the same timings as the jittered box (docs/kernels.md,
// "Tuned on a lattice"). Names: fluid_momentum_pass/double/<dim>d/<lattice|jittered>/
// <skip_empty|every_batch>; counter particles_per_second.

#include "biosph/graph/fluid_model.hpp"
#include "biosph/kernels/operators.hpp"
#include "biosph/physics/geometry.hpp"
#include "time_steps.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <string>

using namespace biosph;
using namespace biosph::kernels;

namespace {

template <class T, int Dim>
void fluid_step(benchmark::State& state, int n, int threads,
                KernelShape shape = KernelShape::cubic_spline) {
  const T dx = T(0.01), H = T(n) * dx;
  graph::FluidModel<T, Dim> m;
  m.fluid.rho0 = 1000;
  m.fluid.sound_speed = physics::sound_speed_for(0, 9.81, double(H));
  m.fluid.dynamic_viscosity = 1e-3;
  m.dx = dx;
  m.kernel_shape = shape;
  m.g[Dim - 1] = T(-9.81);
  m.skin = T(0.05) * dx;
  using Vec = std::array<T, Dim>;
  Vec lo{}, hi{};
  hi.fill(H);
  physics::Sides<Dim> walls;
  walls.lower.fill(true);
  walls.upper.fill(true);
  walls.upper[Dim - 1] = false; // open top
  physics::ParticleSet<T, Dim> set;
  set.add_box(lo, hi, dx, Phase::fluid, T(1000));
  set.add_walls(lo, hi, dx, 3, walls, T(1000));
  GridSpec<T, Dim> grid;
  for (int a = 0; a < Dim; ++a) {
    grid.lower[a] = -4 * dx;
    grid.upper[a] = H + 4 * dx;
  }
  grid.upper[Dim - 1] = T(1.5) * H;
  grid.cutoff = m.cutoff();
  ParticleBuffer<T, Dim> buf;
  set.write(buf);
  CellList<T, Dim> cells(grid);
  graph::ThreadLimit limit(threads);
  auto settings = m.integrator_settings();
  settings.rebuild_every = 10;
  graph::VelocityVerlet<T, Dim> vv(buf, cells, settings);
  m.install(vv, grid);
  vv.initialise();
  bench::time_steps(state, vv, m.time_step_rule(1.0), buf.size());
  state.counters["fluid_particle_steps_per_second"] = benchmark::Counter(
      double(set.count(Phase::fluid)) * double(state.iterations()), benchmark::Counter::kIsRate);
}

/// FluidMomentum with the empty-batch test the other way round from the shipped evaluator.
template <class Eval>
struct OtherSkip : Eval {
  static constexpr bool skip_empty_batches = !kernels::skips_empty_batches<Eval>();
};

template <int Dim, bool skip>
void momentum_pass(benchmark::State& state, int n, bool jittered) {
  using T = double;
  const T dx = 1, skin = T(0.1) * dx; // the example 3.1 case's skin
  const auto kernel = SmoothingKernel<T, Dim>::from_spacing(dx, 1.5, KernelShape::wendland_c2);
  GridSpec<T, Dim> grid;
  grid.upper.fill(T(n) * dx);
  grid.periodic.fill(true);
  grid.cutoff = kernel.support() + 2 * skin;
  std::size_t count = 1;
  for (int a = 0; a < Dim; ++a)
    count *= std::size_t(n);
  ParticleBuffer<T, Dim> buf;
  buf.resize(count);
  std::mt19937 rng(1);
  std::uniform_real_distribution<T> u(-1, 1);
  for (std::size_t k = 0; k < count; ++k) {
    std::size_t rest = k;
    for (int a = 0; a < Dim; ++a, rest /= std::size_t(n)) {
      const T jitter = jittered ? T(0.3) * dx * u(rng) : T(0);
      buf.template span<field::Position>(a)[k] = (T(rest % std::size_t(n)) + T(0.5)) * dx + jitter;
      buf.template span<field::MirrorVelocity>(a)[k] = T(1e-3) * u(rng);
    }
    buf.template span<field::Mass>()[k] = T(1000);
    buf.template span<field::Density>()[k] = T(1000) * (1 + T(1e-3) * u(rng));
    buf.template span<field::Pressure>()[k] = u(rng);
  }
  CellList<T, Dim> cells(grid);
  cells.rebuild(buf);
  const auto view = buf.template view<In<field::Position>, In<field::Mass>, In<field::Density>,
                                      In<field::Pressure>, In<field::InterfaceDensity>,
                                      In<field::InterfacePressure>, In<field::MirrorVelocity>,
                                      In<field::PhaseTag>, Out<field::Acceleration>>();
  using Shipped = physics::FluidMomentum<T, Dim>;
  using Eval = std::conditional_t<kernels::skips_empty_batches<Shipped>() == skip, Shipped,
                                  OtherSkip<Shipped>>;
  Eval eval;
  eval.facing.mass = view.template get<field::Mass>();
  eval.facing.density = view.template get<field::Density>();
  eval.facing.pressure = view.template get<field::Pressure>();
  eval.facing.phase = view.template get<field::PhaseTag>();
  eval.facing.rest_density = 1000;
  eval.mirror_velocity = view.template get_all<field::MirrorVelocity>();
  eval.acceleration = view.template get_all<field::Acceleration>();
  eval.two_mu = T(2e-3);
  eval.eps = T(0.01) * kernel.h() * kernel.h();
  for (auto _ : state)
    kernels::run_gather_pass<xsimd::default_arch>(cells, kernel, view, eval, Backend::simd,
                                                  kernels::all_cells(cells));
  state.counters["particles_per_second"] =
      benchmark::Counter(double(count) * double(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(kernels::simd_arch_name());
}

void register_momentum_passes() {
  for (bool jittered : {false, true}) {
    const std::string state = jittered ? "jittered" : "lattice";
    auto add = [&](const std::string& name, auto pass) {
      benchmark::RegisterBenchmark(name.c_str(), pass)->Unit(benchmark::kMillisecond);
    };
    add("fluid_momentum_pass/double/2d/" + state + "/skip_empty",
        [=](benchmark::State& st) { momentum_pass<2, true>(st, 150, jittered); });
    add("fluid_momentum_pass/double/2d/" + state + "/every_batch",
        [=](benchmark::State& st) { momentum_pass<2, false>(st, 150, jittered); });
    add("fluid_momentum_pass/double/3d/" + state + "/skip_empty",
        [=](benchmark::State& st) { momentum_pass<3, true>(st, 30, jittered); });
    add("fluid_momentum_pass/double/3d/" + state + "/every_batch",
        [=](benchmark::State& st) { momentum_pass<3, false>(st, 30, jittered); });
  }
}

template <class T>
void register_sizes(const char* precision) {
  for (auto [nominal, n] : {std::pair{100000, 44}, std::pair{1000000, 96}})
    for (int threads : {1, 2}) {
      const std::string name = std::string("fluid_step/") + precision + "/3d/" +
                               std::to_string(nominal) + "/threads:" + std::to_string(threads);
      benchmark::RegisterBenchmark(name.c_str(),
                                   [=](benchmark::State& st) { fluid_step<T, 3>(st, n, threads); })
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime()
          ->Iterations(nominal > 100000 ? 10 : 40);
    }
  // the Wendland C2 option beside the cubic spline, same box, same run
  for (auto [nominal, n] : {std::pair{100000, 44}, std::pair{1000000, 96}}) {
    const std::string name = std::string("fluid_step/") + precision + "/3d/" +
                             std::to_string(nominal) + "/wendland_c2/threads:2";
    benchmark::RegisterBenchmark(
        name.c_str(),
        [=](benchmark::State& st) { fluid_step<T, 3>(st, n, 2, KernelShape::wendland_c2); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime()
        ->Iterations(nominal > 100000 ? 10 : 40);
  }
  for (int threads : {1, 2}) {
    const std::string name =
        std::string("fluid_step/") + precision + "/2d/100000/threads:" + std::to_string(threads);
    benchmark::RegisterBenchmark(name.c_str(),
                                 [=](benchmark::State& st) { fluid_step<T, 2>(st, 310, threads); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime()
        ->Iterations(40);
  }
}

} // namespace

int main(int argc, char** argv) {
  register_sizes<double>("double");
  register_sizes<float>("float");
  register_momentum_passes();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv))
    return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
