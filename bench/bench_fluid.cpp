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
// <skip_empty|every_batch>; counter particles_per_second. The shipped evaluator skips empty
// batches in 3D, not in 2D.
//
// The each-pair-once driver (kernels/pair_once.hpp, what the fluid model runs) against the
// gather, for the momentum and continuity passes on the jittered 2D box:
// pair_pass/<momentum|continuity>/double/2d/jittered/<gather|each_pair_once>/threads:<1|2>,
// checked against the gather first (counter difference_to_gather: the largest difference over
// the largest value).

#include "biosph/graph/model.hpp"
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
  physics::Modules modules;
  modules.set_enabled<physics::FluidModule>(true);
  auto& fluid = modules.get<physics::FluidModule>().params;
  fluid.rho0 = 1000;
  fluid.sound_speed = physics::sound_speed_for(0, 9.81, double(H));
  fluid.dynamic_viscosity = 1e-3;
  graph::ModelSetup setup;
  setup.resolution.dx = double(dx);
  setup.resolution.kernel = shape;
  setup.forces.gravity[Dim - 1] = -9.81;
  setup.skin = 0.05;
  for (int a = 0; a < Dim; ++a) {
    setup.domain.lower[a] = -4 * double(dx);
    setup.domain.upper[a] = double(H + 4 * dx);
  }
  setup.domain.upper[Dim - 1] = 1.5 * double(H);
  graph::Model<T, Dim> m(setup, modules);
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
  ParticleBuffer<T, Dim> buf;
  set.write(buf);
  CellList<T, Dim> cells(m.ctx().grid);
  graph::ThreadLimit limit(threads);
  auto settings = m.integrator_settings();
  settings.rebuild_every = 10;
  graph::VelocityVerlet<T, Dim> vv(buf, cells, settings);
  m.install(vv);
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

/// A periodic box of n^Dim fluid particles, h = 1.5 dx (Wendland C2), skin 0.1 dx as in the
/// example 3.1 case, random densities, pressures, masses and velocities, sorted into its cells.
template <int Dim>
struct FluidBox {
  using T = double;
  SmoothingKernel<T, Dim> kernel =
      SmoothingKernel<T, Dim>::from_spacing(1, 1.5, KernelShape::wendland_c2);
  ParticleBuffer<T, Dim> buf;
  CellList<T, Dim> cells;
  FluidBox(int n, bool jittered)
      : cells(grid(n, kernel)) {
    std::size_t count = 1;
    for (int a = 0; a < Dim; ++a)
      count *= std::size_t(n);
    buf.resize(count);
    std::mt19937 rng(1);
    std::uniform_real_distribution<T> u(-1, 1);
    for (std::size_t k = 0; k < count; ++k) {
      std::size_t rest = k;
      for (int a = 0; a < Dim; ++a, rest /= std::size_t(n)) {
        const T jitter = jittered ? T(0.3) * u(rng) : T(0);
        buf.template span<field::Position>(a)[k] = T(rest % std::size_t(n)) + T(0.5) + jitter;
        buf.template span<physics::field::MirrorVelocity>(a)[k] = T(1e-3) * u(rng);
        buf.template span<field::Velocity>(a)[k] =
            buf.template span<physics::field::MirrorVelocity>(a)[k];
      }
      buf.template span<field::Mass>()[k] = T(1000) * (1 + T(0.1) * u(rng));
      buf.template span<field::Density>()[k] = T(1000) * (1 + T(1e-3) * u(rng));
      buf.template span<field::Pressure>()[k] = u(rng);
    }
    cells.rebuild(buf);
  }
  static GridSpec<T, Dim> grid(int n, const SmoothingKernel<T, Dim>& kernel) {
    GridSpec<T, Dim> g;
    g.upper.fill(T(n));
    g.periodic.fill(true);
    g.cutoff = kernel.support() + 2 * T(0.1);
    return g;
  }
  auto view() {
    return buf.template view<
        In<field::Position>, In<field::Mass>, In<field::Density>, In<field::Pressure>,
        In<physics::field::InterfaceDensity>, In<physics::field::InterfacePressure>,
        In<physics::field::MirrorVelocity>, In<field::PhaseTag>, Out<field::Acceleration>>();
  }
  template <class Eval>
  Eval evaluator() {
    const auto v = view();
    Eval eval;
    eval.facing.mass = v.template get<field::Mass>();
    eval.facing.density = v.template get<field::Density>();
    eval.facing.pressure = v.template get<field::Pressure>();
    eval.facing.phase = v.template get<field::PhaseTag>();
    eval.facing.rest_density = 1000;
    eval.mirror_velocity = v.template get_all<physics::field::MirrorVelocity>();
    eval.acceleration = v.template get_all<field::Acceleration>();
    eval.two_mu = T(2e-3);
    eval.eps = T(0.01) * kernel.h() * kernel.h();
    return eval;
  }
};

template <int Dim, bool skip>
void momentum_pass(benchmark::State& state, int n, bool jittered) {
  FluidBox<Dim> box(n, jittered);
  using Shipped = physics::FluidMomentum<double, Dim>;
  using Eval = std::conditional_t<kernels::skips_empty_batches<Shipped>() == skip, Shipped,
                                  OtherSkip<Shipped>>;
  const auto view = box.view();
  const auto eval = box.template evaluator<Eval>();
  for (auto _ : state)
    kernels::run_gather_pass<xsimd::default_arch>(box.cells, box.kernel, view, eval, Backend::simd,
                                                  kernels::all_cells(box.cells));
  state.counters["particles_per_second"] = benchmark::Counter(
      double(box.buf.size()) * double(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(kernels::simd_arch_name());
}

// --- Each pair once (kernels/pair_once.hpp) against the gather ------------------------------

enum class PairPass { momentum, continuity };

/// One pair pass on the jittered 2D box on `threads` threads: the gather over parallel cell
/// blocks, or the each-pair-once driver in its fixed chunks, checked against the gather first.
void pair_pass(benchmark::State& state, PairPass which, bool each_pair_once, int threads) {
  graph::ThreadLimit limit{std::size_t(threads)};
  FluidBox<2> box(150, true);
  const std::size_t n = box.buf.size();
  physics::FluidParams fluid;
  fluid.sound_speed = 1;
  fluid.dynamic_viscosity = 1e-3; // two_mu of FluidBox::evaluator
  const auto view = physics::make_view<physics::MomentumView<double, 2>>(box.buf);
  const auto continuity_view = physics::make_view<physics::FluidContinuityView<double, 2>>(box.buf);
  const PairOnceRunner<double> runner(graph::parallel_chunks(1));
  auto gather = [&] {
    graph::for_each_cell_block(box.cells.cell_count(), [&](CellBlock block) {
      if (which == PairPass::momentum)
        physics::fluid_momentum(box.cells, box.kernel, view, fluid, Backend::simd, block);
      else
        physics::fluid_continuity(box.cells, box.kernel, continuity_view, fluid, Backend::simd,
                                  block);
    });
  };
  auto once = [&] {
    if (which == PairPass::momentum)
      physics::fluid_momentum_each_pair_once(box.cells, box.kernel, view, fluid, runner);
    else
      physics::fluid_continuity_each_pair_once(box.cells, box.kernel, continuity_view, fluid,
                                               runner);
  };
  // the output of a pass from zero (the momentum pass adds to the acceleration)
  auto result = [&](auto&& pass) {
    std::vector<double> out;
    for (int d = 0; d < (which == PairPass::momentum ? 2 : 1); ++d) {
      auto field = which == PairPass::momentum ? box.buf.template span<field::Acceleration>(d)
                                               : box.buf.template span<field::DensityRate>();
      std::fill(field.begin(), field.end(), 0.0);
      pass();
      out.insert(out.end(), field.begin(), field.end());
    }
    return out;
  };
  if (each_pair_once) {
    const auto reference = result(gather), mine = result(once);
    double worst = 0, largest = 0;
    for (std::size_t i = 0; i < reference.size(); ++i) {
      largest = std::max(largest, std::abs(reference[i]));
      worst = std::max(worst, std::abs(reference[i] - mine[i]));
    }
    if (!(worst <= 1e-12 * largest)) {
      state.SkipWithError("each pair once differs from the gather pass");
      return;
    }
    state.counters["difference_to_gather"] = worst / largest;
    state.counters["chunks"] = double(runner.scratch->chunks.size());
  }
  for (auto _ : state)
    each_pair_once ? once() : gather();
  state.counters["particles_per_second"] =
      benchmark::Counter(double(n) * double(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(kernels::simd_arch_name());
}

void register_pair_passes() {
  for (const auto& [name, which] :
       {std::pair{"momentum", PairPass::momentum}, std::pair{"continuity", PairPass::continuity}})
    for (bool once : {false, true})
      for (int threads : {1, 2}) {
        const std::string full = std::string("pair_pass/") + name + "/double/2d/jittered/" +
                                 (once ? "each_pair_once" : "gather") +
                                 "/threads:" + std::to_string(threads);
        benchmark::RegisterBenchmark(
            full.c_str(), [=](benchmark::State& st) { pair_pass(st, which, once, threads); })
            ->Unit(benchmark::kMillisecond)
            ->UseRealTime();
      }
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
  register_pair_passes();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv))
    return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
