// Kernel-core benchmarks (foundation issue): the neighbour rebuild and each first kernel on a
// jittered 3D lattice (spacing dx, h = 1.5 dx, ~113 neighbours within 2h), for 1e4/1e5/1e6
// particles, float/double, scalar/simd, 1 and 2 threads.
//
// Names: <kernel>/<precision>/<scalar|simd>/<dim>d/<nominal N>/threads:<t>; the label is the
// instruction set. Counters: particles_per_second (particle updates) and pairs_per_second
// (pairs within 2h, each ordered pair once).

#include "biosph/graph/parallel.hpp"
#include "biosph/kernels/operators.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <string>

using namespace biosph::kernels;
namespace bg = biosph::graph;

namespace {

// the Laplacian's input: any scalar field (the kernels hold any field a caller declares)
struct Diffused : field::Field<field::Shape::scalar> {
  static constexpr const char* name = "diffused";
  static constexpr const char* units = "1";
};

template <class T>
struct Lattice3 {
  ParticleBuffer<T, 3> buf;
  CellList<T, 3> cells;
  SmoothingKernel<T, 3> kernel;
  double pairs = 0; // ordered pairs (a, b != a) with r < 2h
  std::vector<T> f, lap;

  static GridSpec<T, 3> grid(int n) {
    GridSpec<T, 3> g;
    g.upper = {T(n), T(n), T(n)};
    g.cutoff = T(3);
    return g;
  }

  explicit Lattice3(int n)
      : cells(grid(n))
      , kernel(SmoothingKernel<T, 3>::from_spacing(T(1))) {
    const std::size_t count = std::size_t(n) * n * n;
    buf.resize(count);
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> u(-0.5, 0.5);
    for (std::size_t k = 0; k < count; ++k) {
      const std::size_t idx[3] = {k % n, (k / n) % n, k / (std::size_t(n) * n)};
      for (int d = 0; d < 3; ++d) {
        buf.template span<field::Position>(d)[k] = T(double(idx[d]) + 0.5 + 0.2 * u(rng));
        buf.template span<field::Velocity>(d)[k] = T(u(rng));
      }
      buf.template span<field::Mass>()[k] = T(1000);
      buf.template span<field::Density>()[k] = T(1000 * (1 + 0.01 * u(rng)));
      buf.template span<Diffused>()[k] = T(u(rng));
    }
    cells.rebuild(buf);
    f.assign(count, T(0));
    lap.assign(count, T(0));
    auto nut = buf.template span<Diffused>();
    std::copy(nut.begin(), nut.end(), f.begin());
    count_pairs();
  }

  void count_pairs() {
    const double c2 = double(cells.cutoff()) * double(cells.cutoff());
    for (std::size_t k = 0; k < cells.cell_count(); ++k) {
      const auto [first, last] = cells.cell_particles(k);
      for (auto a = first; a < last; ++a)
        for (const auto& range : cells.neighbour_ranges(k))
          for (auto b = range.begin; b < range.end; ++b) {
            double r2 = 0;
            for (int d = 0; d < 3; ++d) {
              const double dx = double(buf.template span<field::Position>(d)[a]) -
                                double(buf.template span<field::Position>(d)[b]);
              r2 += dx * dx;
            }
            pairs += (a != b && r2 < c2) ? 1.0 : 0.0;
          }
    }
  }
};

// One lattice per (precision, size), kept while its benchmarks run (1e6 doubles: ~0.3 GB).
template <class T>
Lattice3<T>& lattice(int n) {
  static std::map<int, std::unique_ptr<Lattice3<T>>> cache;
  if (!cache.count(n)) {
    cache.clear(); // benchmarks are registered size by size: free the previous size first
    cache[n] = std::make_unique<Lattice3<T>>(n);
  }
  return *cache[n];
}

void set_counters(benchmark::State& state, double particles, double pairs) {
  state.counters["particles_per_second"] =
      benchmark::Counter(particles * double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["pairs_per_second"] =
      benchmark::Counter(pairs * double(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(simd_arch_name());
}

template <class T, class Pass>
void run_pass(benchmark::State& state, int n, int threads, Pass pass) {
  auto& s = lattice<T>(n);
  bg::ThreadLimit limit(threads);
  for (auto _ : state) {
    bg::for_each_cell_block(s.cells.cell_count(), [&](CellBlock block) { pass(s, block); });
    benchmark::ClobberMemory();
  }
  set_counters(state, double(s.buf.size()), s.pairs);
}

template <class T>
void rebuild(benchmark::State& state, int n, int threads) {
  // Steady state: every rebuild follows a drift of +-0.3 dx (alternating, so the lattice stays
  // put on average) that moves ~20 % of the particles to another cell: key + sort + permute of
  // every field + CSR, as after a real step.
  auto& s = lattice<T>(n);
  bg::ThreadLimit limit(threads);
  const auto parallel = bg::parallel_chunks();
  double sign = 1;
  for (auto _ : state) {
    state.PauseTiming();
    for (std::size_t k = 0; k < s.buf.size(); ++k)
      s.buf.template span<field::Position>(0)[k] += T(0.3 * sign);
    sign = -sign;
    state.ResumeTiming();
    s.cells.rebuild(s.buf, parallel);
  }
  set_counters(state, double(s.buf.size()), s.pairs);
}

std::string name(const char* kernel, const char* precision, Backend b, int n_nominal, int threads) {
  return std::string(kernel) + "/" + precision + "/" + (b == Backend::simd ? "simd" : "scalar") +
         "/3d/" + std::to_string(n_nominal) + "/threads:" + std::to_string(threads);
}

template <class T>
void register_all(const char* precision) {
  const std::pair<int, int> sizes[] = {{10000, 22}, {100000, 46}, {1000000, 100}};
  for (auto [nominal, n] : sizes) {
    for (int threads : {1, 2})
      benchmark::RegisterBenchmark(
          (std::string("rebuild/") + precision + "/3d/" + std::to_string(nominal) +
           "/threads:" + std::to_string(threads))
              .c_str(),
          [n = n, threads](benchmark::State& st) { rebuild<T>(st, n, threads); })
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime();
    for (int threads : {1, 2})
      for (Backend b : {Backend::scalar, Backend::simd}) {
        auto reg = [&](const char* kernel, auto pass) {
          benchmark::RegisterBenchmark(
              name(kernel, precision, b, nominal, threads).c_str(),
              [=](benchmark::State& st) { run_pass<T>(st, n, threads, pass); })
              ->Unit(benchmark::kMillisecond)
              ->UseRealTime();
        };
        reg("density", [b](Lattice3<T>& s, CellBlock blk) {
          summation_density(
              s.cells, s.kernel,
              s.buf.template view<In<field::Position>, In<field::Mass>, Out<field::Density>>(), b,
              blk);
        });
        reg("continuity", [b](Lattice3<T>& s, CellBlock blk) {
          continuity_rate(s.cells, s.kernel,
                          s.buf.template view<In<field::Position>, In<field::Velocity>,
                                              In<field::Mass>, Out<field::DensityRate>>(),
                          b, blk);
        });
        reg("velocity_gradient", [b](Lattice3<T>& s, CellBlock blk) {
          velocity_gradient(
              s.cells, s.kernel,
              s.buf.template view<In<field::Position>, In<field::Velocity>, In<field::Mass>,
                                  In<field::Density>, Out<field::VelocityGradient>>(),
              b, blk);
        });
        reg("laplacian", [b](Lattice3<T>& s, CellBlock blk) {
          scalar_laplacian(
              s.cells, s.kernel,
              s.buf.template view<In<field::Position>, In<field::Mass>, In<field::Density>>(),
              std::span<const T>(s.f), std::span<T>(s.lap), b, blk);
        });
      }
  }
}

} // namespace

int main(int argc, char** argv) {
  register_all<double>("double");
  register_all<float>("float");
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv))
    return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
