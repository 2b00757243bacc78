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
// batches in 3D, not in 2D. fluid_momentum_pass/double/2d/jittered/each_pair_once times a
// prototype that visits each pair once (below), checked against the shipped pass first
// (counter difference_to_gather: the largest difference over the largest |a|), and
// continuity_pass/double/2d/jittered/<gather|each_pair_once> the same for the continuity pass.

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
        buf.template span<field::MirrorVelocity>(a)[k] = T(1e-3) * u(rng);
        buf.template span<field::Velocity>(a)[k] = buf.template span<field::MirrorVelocity>(a)[k];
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
    return buf.template view<In<field::Position>, In<field::Mass>, In<field::Density>,
                             In<field::Pressure>, In<field::InterfaceDensity>,
                             In<field::InterfacePressure>, In<field::MirrorVelocity>,
                             In<field::PhaseTag>, Out<field::Acceleration>>();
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
    eval.mirror_velocity = v.template get_all<field::MirrorVelocity>();
    eval.acceleration = v.template get_all<field::Acceleration>();
    eval.two_mu = T(2e-3);
    eval.eps = T(0.01) * kernel.h() * kernel.h();
    return eval;
  }
  auto continuity_view() {
    return buf.template view<In<field::Position>, In<field::Velocity>, In<field::Mass>,
                             In<field::Density>, In<field::PhaseTag>, Out<field::DensityRate>>();
  }
  physics::FluidContinuityRate<T, Dim> continuity() {
    const auto v = continuity_view();
    physics::FluidContinuityRate<T, Dim> eval;
    eval.velocity = v.template get_all<field::Velocity>();
    eval.mass = v.template get<field::Mass>();
    eval.density_rate = v.template get<field::DensityRate>();
    eval.facing.mass = eval.mass;
    eval.facing.density = v.template get<field::Density>();
    eval.facing.phase = v.template get<field::PhaseTag>();
    eval.facing.rest_density = 1000;
    return eval;
  }
  void gather(const physics::FluidMomentum<T, Dim>& eval) {
    kernels::run_gather_pass<xsimd::default_arch>(cells, kernel, view(), eval, Backend::simd,
                                                  kernels::all_cells(cells));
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

// --- A prototype: each pair once (2026-12-21; not a driver of the library yet) ---------------
// The gather driver visits every pair twice, once from each side, and each particle writes only
// itself. Newton's third law lets one visit serve both: for b after a in the sorted order, with
// g = -(p_a/rho_a^2 + p_b/rho_b^2) F r_ab + 2 mu F r^2 (v_a - v_b) / (rho_a rho_b (r^2 + eps))
// (fluid_pair_acceleration over m_b), a gains m_b g and b loses m_a g. The b side is a batch of
// consecutive particles, so its update is a contiguous load, subtract and store. One thread only:
// two threads would write the same b (docs/kernels.md, "Each pair once" says what a library
// driver needs for that). 2D, fluid only (no walls or solids), the shipped evaluator's loads.
template <KernelShape Shape>
void momentum_each_pair_once(const CellList<double, 2>& cells, const PositionArrays<double, 2>& x,
                             const ShapedKernel<Shape, double, 2>& kernel,
                             const physics::FluidMomentum<double, 2>& eval, double* ax, double* ay,
                             std::size_t n) {
  using T = double;
  using B = xsimd::batch<T, xsimd::default_arch>;
  constexpr std::size_t L = B::size;
  const B iota = lane_iota<B>(), two_mu(eval.two_mu), eps(eval.eps);
  const Broadcast<B> broadcast;
  const Consecutive<B> consecutive;
  std::fill(ax, ax + n + L, T(0)); // L lanes of padding: the last batches store past n
  std::fill(ay, ay + n + L, T(0));
  for (std::size_t k = 0; k < cells.cell_count(); ++k) {
    const auto [first, last] = cells.cell_particles(k);
    for (std::size_t a = first; a < last; ++a) {
      const auto sa = eval.load(a, broadcast);
      const B pa = sa.p / (sa.rho * sa.rho);
      B acc_x(T(0)), acc_y(T(0));
      for (const auto& range : cells.neighbour_ranges(k)) {
        if (range.end <= a + 1)
          continue;
        const std::array<B, 2> xa{B(x[0][a] - range.shift[0]), B(x[1][a] - range.shift[1])};
        for (std::size_t b = std::max<std::size_t>(range.begin, a + 1); b < range.end; b += L) {
          auto p = detail::pair_geometry<B, 2, Consecutive<B>, T>(xa, x, b, consecutive);
          detail::evaluate_kernel<KernelTerms::gradient>(p, kernel);
          const auto sb = eval.load(b, consecutive);
          const B f = select(iota < B(T(range.end - b)), p.f, B(T(0))); // lanes past the range
          const B r2e = p.r2 + eps;
          const B inv = B(T(1)) / (sb.rho * sb.rho * r2e);
          const B pressure = B(T(0)) - f * (pa + sb.p * r2e * inv);
          const B viscous = two_mu * f * p.r2 * sb.rho * inv / sa.rho;
          const B gx = pressure * p.r[0] + viscous * (sa.v[0] - sb.v[0]);
          const B gy = pressure * p.r[1] + viscous * (sa.v[1] - sb.v[1]);
          acc_x += sb.m * gx;
          acc_y += sb.m * gy;
          (B::load_unaligned(ax + b) - sa.m * gx).store_unaligned(ax + b);
          (B::load_unaligned(ay + b) - sa.m * gy).store_unaligned(ay + b);
        }
      }
      ax[a] += horizontal_sum(acc_x);
      ay[a] += horizontal_sum(acc_y);
    }
  }
}

/// The prototype on the jittered 2D box, checked against the shipped gather pass first.
void momentum_pass_each_pair_once(benchmark::State& state, int n) {
  FluidBox<2> box(n, true);
  const auto eval = box.evaluator<physics::FluidMomentum<double, 2>>();
  const std::size_t count = box.buf.size();
  std::vector<double> ax(count + 8), ay(count + 8);
  const auto x = box.view().template get_all<field::Position>();
  auto once = [&] {
    with_shape(box.kernel, [&](const auto& shaped) {
      momentum_each_pair_once(box.cells, x, shaped, eval, ax.data(), ay.data(), count);
    });
  };
  box.gather(eval);
  once();
  double worst = 0, largest = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const double gx = eval.acceleration[0][i], gy = eval.acceleration[1][i];
    largest = std::max(largest, std::hypot(gx, gy));
    worst = std::max(worst, std::hypot(gx - ax[i], gy - ay[i]));
  }
  if (!(worst <= 1e-12 * largest)) {
    state.SkipWithError("each pair once differs from the gather pass");
    return;
  }
  for (auto _ : state)
    once();
  state.counters["particles_per_second"] =
      benchmark::Counter(double(count) * double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["difference_to_gather"] = worst / largest;
  state.SetLabel(kernels::simd_arch_name());
}

/// Continuity (Eq. 12) each pair once: with g = F (v_a - v_b) . r_ab, a gains m_b g and b gains
/// m_a g (grad_b W_ba = -grad_a W_ab and v_ba = -v_ab: the same sign). As the momentum prototype.
template <KernelShape Shape>
void continuity_each_pair_once(const CellList<double, 2>& cells, const PositionArrays<double, 2>& x,
                               const ShapedKernel<Shape, double, 2>& kernel,
                               const physics::FluidContinuityRate<double, 2>& eval, double* rate,
                               std::size_t n) {
  using T = double;
  using B = xsimd::batch<T, xsimd::default_arch>;
  constexpr std::size_t L = B::size;
  const B iota = lane_iota<B>();
  const Broadcast<B> broadcast;
  const Consecutive<B> consecutive;
  std::fill(rate, rate + n + L, T(0));
  for (std::size_t k = 0; k < cells.cell_count(); ++k) {
    const auto [first, last] = cells.cell_particles(k);
    for (std::size_t a = first; a < last; ++a) {
      const auto sa = eval.load(a, broadcast);
      B acc(T(0));
      for (const auto& range : cells.neighbour_ranges(k)) {
        if (range.end <= a + 1)
          continue;
        const std::array<B, 2> xa{B(x[0][a] - range.shift[0]), B(x[1][a] - range.shift[1])};
        for (std::size_t b = std::max<std::size_t>(range.begin, a + 1); b < range.end; b += L) {
          auto p = detail::pair_geometry<B, 2, Consecutive<B>, T>(xa, x, b, consecutive);
          detail::evaluate_kernel<KernelTerms::gradient>(p, kernel);
          const auto sb = eval.load(b, consecutive);
          const B f = select(iota < B(T(range.end - b)), p.f, B(T(0)));
          const B g = f * ((sa.v[0] - sb.v[0]) * p.r[0] + (sa.v[1] - sb.v[1]) * p.r[1]);
          acc += sb.m * g;
          (B::load_unaligned(rate + b) + sa.m * g).store_unaligned(rate + b);
        }
      }
      rate[a] += horizontal_sum(acc);
    }
  }
}

/// The continuity pass on the jittered 2D box: the shipped gather (`gather`) or the prototype
/// (`each_pair_once`, checked against the gather first).
void continuity_pass(benchmark::State& state, int n, bool once) {
  FluidBox<2> box(n, true);
  const auto view = box.continuity_view();
  const auto eval = box.continuity();
  const auto x = view.template get_all<field::Position>();
  const std::size_t count = box.buf.size();
  std::vector<double> rate(count + 8);
  auto gather = [&] {
    kernels::run_gather_pass<xsimd::default_arch>(box.cells, box.kernel, view, eval, Backend::simd,
                                                  kernels::all_cells(box.cells));
  };
  auto each_pair_once = [&] {
    with_shape(box.kernel, [&](const auto& shaped) {
      continuity_each_pair_once(box.cells, x, shaped, eval, rate.data(), count);
    });
  };
  if (once) {
    gather();
    each_pair_once();
    double worst = 0, largest = 0;
    for (std::size_t i = 0; i < count; ++i) {
      largest = std::max(largest, std::abs(eval.density_rate[i]));
      worst = std::max(worst, std::abs(eval.density_rate[i] - rate[i]));
    }
    if (!(worst <= 1e-12 * largest)) {
      state.SkipWithError("each pair once differs from the gather pass");
      return;
    }
    state.counters["difference_to_gather"] = worst / largest;
  }
  for (auto _ : state)
    once ? each_pair_once() : gather();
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
    if (jittered) { // the prototype that evaluates each pair once, beside the shipped passes
      add("fluid_momentum_pass/double/2d/jittered/each_pair_once",
          [=](benchmark::State& st) { momentum_pass_each_pair_once(st, 150); });
      add("continuity_pass/double/2d/jittered/gather",
          [](benchmark::State& st) { continuity_pass(st, 150, false); });
      add("continuity_pass/double/2d/jittered/each_pair_once",
          [](benchmark::State& st) { continuity_pass(st, 150, true); });
    }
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
