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
// A prototype that evaluates each pair once (below) against the shipped gather, for the
// momentum and continuity passes on the jittered 2D box: pair_pass/<momentum|continuity>/
// double/2d/jittered/<gather|each_pair_once>/threads:<1|2>, checked against the gather first
// (counter difference_to_gather: the largest difference over the largest value).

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
// itself. Newton's third law lets one visit serve both: for b after a in the sorted order, a
// gains m_b g and b gains -m_a g (momentum, g = fluid_pair_acceleration over m_b) or +m_a g
// (continuity, g = F (v_a - v_b) . r_ab). The b side is a batch of consecutive particles, so
// its update is a contiguous load, add and store. Two threads would write the same b, so the
// threaded version splits the sorted particles into fixed chunks, each accumulating into its
// own arrays, summed in chunk order after the pass (docs/kernels.md, "Each pair once"). 2D,
// fluid only (no walls or solids), on the shipped evaluators' loads.

/// Walks the pairs (a, b > a) of the cells of `block`: prepare(side_a) makes what a's pairs
/// share once per a (its divisions), visit(p, prepared, side_b, b) returns a's share of the
/// batch of b and adds b's to the output itself, store_a(a, share along x, along y) adds a's.
template <KernelShape Shape, class Eval, class Prepare, class Visit, class StoreA>
void walk_each_pair_once(const CellList<double, 2>& cells, const PositionArrays<double, 2>& x,
                         const ShapedKernel<Shape, double, 2>& kernel, const Eval& eval,
                         CellBlock block, Prepare&& prepare, Visit&& visit, StoreA&& store_a) {
  using T = double;
  using B = xsimd::batch<T, xsimd::default_arch>;
  constexpr std::size_t L = B::size;
  const B iota = lane_iota<B>();
  const Broadcast<B> broadcast;
  const Consecutive<B> consecutive;
  for (std::size_t k = block.begin; k < block.end; ++k) {
    const auto [first, last] = cells.cell_particles(k);
    for (std::size_t a = first; a < last; ++a) {
      const auto sa = prepare(eval.load(a, broadcast));
      std::array<B, 2> acc{B(T(0)), B(T(0))};
      for (const auto& range : cells.neighbour_ranges(k)) {
        if (range.end <= a + 1)
          continue;
        const std::array<B, 2> xa{B(x[0][a] - range.shift[0]), B(x[1][a] - range.shift[1])};
        for (std::size_t b = std::max<std::size_t>(range.begin, a + 1); b < range.end; b += L) {
          auto p = detail::pair_geometry<B, 2, Consecutive<B>, T>(xa, x, b, consecutive);
          detail::evaluate_kernel<KernelTerms::gradient>(p, kernel);
          p.f = select(iota < B(T(range.end - b)), p.f, B(T(0))); // lanes past the range
          const auto to_a = visit(p, sa, eval.load(b, consecutive), b);
          for (std::size_t t = 0; t < to_a.size(); ++t)
            acc[t] += to_a[t];
        }
      }
      store_a(a, horizontal_sum(acc[0]), horizontal_sum(acc[1]));
    }
  }
}

/// The momentum pass each pair once over `block`, adding into out (x, y; L values of padding).
template <KernelShape Shape>
void momentum_each_pair_once(const CellList<double, 2>& cells, const PositionArrays<double, 2>& x,
                             const ShapedKernel<Shape, double, 2>& kernel,
                             const physics::FluidMomentum<double, 2>& eval, CellBlock block,
                             const std::array<double*, 2>& out) {
  using B = xsimd::batch<double, xsimd::default_arch>;
  using Side = physics::FluidPairSide<B, 2>;
  struct A {
    Side s;
    B p_over_rho2, two_mu_over_rho;
  };
  const B two_mu(eval.two_mu), eps(eval.eps);
  double* const ox = out[0];
  double* const oy = out[1];
  auto prepare = [&](const Side& sa) { return A{sa, sa.p / (sa.rho * sa.rho), two_mu / sa.rho}; };
  auto visit = [&](const Pair<B, 2>& p, const A& a, const Side& sb, std::size_t b) {
    const B r2e = p.r2 + eps;
    const B inv = B(1.0) / (sb.rho * sb.rho * r2e);
    const B pressure = B(0.0) - p.f * (a.p_over_rho2 + sb.p * r2e * inv);
    const B viscous = a.two_mu_over_rho * p.f * p.r2 * sb.rho * inv;
    const B gx = pressure * p.r[0] + viscous * (a.s.v[0] - sb.v[0]);
    const B gy = pressure * p.r[1] + viscous * (a.s.v[1] - sb.v[1]);
    (B::load_unaligned(ox + b) - a.s.m * gx).store_unaligned(ox + b);
    (B::load_unaligned(oy + b) - a.s.m * gy).store_unaligned(oy + b);
    return std::array<B, 2>{sb.m * gx, sb.m * gy};
  };
  walk_each_pair_once(cells, x, kernel, eval, block, prepare, visit,
                      [&](std::size_t a, double ax, double ay) {
                        ox[a] += ax;
                        oy[a] += ay;
                      });
}

/// The continuity pass each pair once over `block`, adding into out[0] (L values of padding).
template <KernelShape Shape>
void continuity_each_pair_once(const CellList<double, 2>& cells, const PositionArrays<double, 2>& x,
                               const ShapedKernel<Shape, double, 2>& kernel,
                               const physics::FluidContinuityRate<double, 2>& eval, CellBlock block,
                               const std::array<double*, 1>& out) {
  using B = xsimd::batch<double, xsimd::default_arch>;
  double* const rate = out[0];
  auto visit = [&](const Pair<B, 2>& p, const auto& sa, const auto& sb, std::size_t b) {
    const B g = p.f * ((sa.v[0] - sb.v[0]) * p.r[0] + (sa.v[1] - sb.v[1]) * p.r[1]);
    (B::load_unaligned(rate + b) + sa.m * g).store_unaligned(rate + b);
    return std::array<B, 1>{sb.m * g};
  };
  walk_each_pair_once(
      cells, x, kernel, eval, block, [](const auto& sa) { return sa; }, visit,
      [&](std::size_t a, double r, double) { rate[a] += r; });
}

/// Runs once(block, arrays) over `chunks` fixed chunks of the cells (cut by particle count), in
/// parallel, each into its own zeroed arrays, then sums those in chunk order into `sum`: a
/// split fixed in advance, so the result does not depend on how the chunks are scheduled (nor,
/// with a fixed chunk count, on the thread count; here one chunk per thread). One chunk writes
/// `sum` itself. Every array holds n + L values (the last batches store past n).
template <std::size_t terms, class Once>
void each_pair_once_in_chunks(const CellList<double, 2>& cells, std::size_t n, std::size_t chunks,
                              std::vector<double>& scratch, const std::array<double*, terms>& sum,
                              Once&& once) {
  constexpr std::size_t L = xsimd::batch<double, xsimd::default_arch>::size;
  if (chunks == 1) {
    for (double* s : sum)
      std::fill(s, s + n + L, 0.0);
    once(kernels::all_cells(cells), sum);
    return;
  }
  std::vector<std::size_t> cut(chunks + 1, cells.cell_count()), first(chunks, n);
  cut[0] = 0;
  for (std::size_t c = 1, k = 0; c < chunks; ++c) {
    while (k < cells.cell_count() && cells.cell_particles(k).first < c * n / chunks)
      ++k;
    cut[c] = k;
  }
  scratch.resize(chunks * terms * (n + L));
  auto array = [&](std::size_t c, std::size_t t) {
    return scratch.data() + (c * terms + t) * (n + L);
  };
  tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t c) {
    if (cut[c] < cells.cell_count())
      first[c] = cells.cell_particles(cut[c]).first; // a chunk writes only b > a >= first
    std::array<double*, terms> mine;
    for (std::size_t t = 0; t < terms; ++t) {
      mine[t] = array(c, t);
      std::fill(mine[t] + first[c], mine[t] + n + L, 0.0);
    }
    once(CellBlock{cut[c], cut[c + 1]}, mine);
  });
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& r) {
    for (std::size_t t = 0; t < terms; ++t)
      for (std::size_t i = r.begin(); i < r.end(); ++i) {
        double s = 0;
        for (std::size_t c = 0; c < chunks && first[c] <= i; ++c)
          s += array(c, t)[i];
        sum[t][i] = s;
      }
  });
}

enum class PairPass { momentum, continuity };

/// One pair pass on the jittered 2D box on `threads` threads: the shipped gather over parallel
/// cell blocks, or each pair once in one chunk per thread, checked against the gather first.
void pair_pass(benchmark::State& state, PairPass which, bool each_pair_once, int threads) {
  graph::ThreadLimit limit{std::size_t(threads)};
  FluidBox<2> box(150, true);
  const std::size_t n = box.buf.size();
  const auto momentum = box.evaluator<physics::FluidMomentum<double, 2>>();
  const auto continuity = box.continuity();
  const auto view = box.view();
  const auto continuity_view = box.continuity_view();
  const auto x = view.template get_all<field::Position>();
  auto gather = [&] {
    graph::for_each_cell_block(box.cells.cell_count(), [&](CellBlock block) {
      if (which == PairPass::momentum)
        kernels::run_gather_pass<xsimd::default_arch>(box.cells, box.kernel, view, momentum,
                                                      Backend::simd, block);
      else
        kernels::run_gather_pass<xsimd::default_arch>(box.cells, box.kernel, continuity_view,
                                                      continuity, Backend::simd, block);
    });
  };
  std::vector<double> scratch, out0(n + 8), out1(n + 8);
  auto once = [&] {
    with_shape(box.kernel, [&](const auto& shaped) {
      if (which == PairPass::momentum)
        each_pair_once_in_chunks<2>(box.cells, n, std::size_t(threads), scratch,
                                    {out0.data(), out1.data()}, [&](CellBlock b, const auto& o) {
                                      momentum_each_pair_once(box.cells, x, shaped, momentum, b, o);
                                    });
      else
        each_pair_once_in_chunks<1>(box.cells, n, std::size_t(threads), scratch, {out0.data()},
                                    [&](CellBlock b, const auto& o) {
                                      continuity_each_pair_once(box.cells, x, shaped, continuity, b,
                                                                o);
                                    });
    });
  };
  if (each_pair_once) {
    for (int d = 0; d < 2; ++d) // the momentum pass adds to the acceleration
      std::fill(momentum.acceleration[d], momentum.acceleration[d] + n, 0.0);
    gather();
    once();
    double worst = 0, largest = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double gx =
          which == PairPass::momentum ? momentum.acceleration[0][i] : continuity.density_rate[i];
      const double gy = which == PairPass::momentum ? momentum.acceleration[1][i] : 0.0;
      const double oy = which == PairPass::momentum ? out1[i] : 0.0;
      largest = std::max(largest, std::hypot(gx, gy));
      worst = std::max(worst, std::hypot(gx - out0[i], gy - oy));
    }
    if (!(worst <= 1e-12 * largest)) {
      state.SkipWithError("each pair once differs from the gather pass");
      return;
    }
    state.counters["difference_to_gather"] = worst / largest;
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
