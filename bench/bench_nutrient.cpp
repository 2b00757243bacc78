// The quasi-steady nutrient solve (nutrient issue; physics/nutrient_solve.hpp,
// graph/nutrient_solve.hpp) on a colony like example 3.3's: a dome three times as high as its
// half-width on a wall, periodic laterally, dx = 1 um, the paper's constants (MODEL.md sec. 8:
// K1 = 0.12 1/h, K2 = 4e-3 kg/m^3, C_f = 3e-3 kg/m^3, X = 30 kg/m^3, D = 1e-9 m^2/s), from
// c = 1 everywhere to the tolerance 1e-8.
//
// Names: nutrient/<part>/<dim>d/<particles>/threads:<t>, part one of
//   boundary      the surface detector (neighbours) and the boundary flags
//   direct_cg     Newton with conjugate gradients (Jacobi preconditioner), the default
//   direct_ldlt   Newton with a sparse LDLT factorisation
//   pseudo_time   explicit steps of Eq. 41 to the same tolerance
// Counters: iterations (Newton, or pseudo-time steps) and inner (CG iterations).

#include "biosph/graph/nutrient_solve.hpp"
#include "biosph/graph/parallel.hpp"
#include "biosph/physics/geometry.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <string>

using namespace biosph;
using namespace biosph::kernels;

namespace {

enum class Part { boundary, direct_cg, direct_ldlt, pseudo_time };

template <int Dim>
void nutrient_solve(benchmark::State& state, std::size_t particles, Part part, int threads) {
  const double dx = 1e-6;
  // a dome of half-width a and height 3 a holds about (2/3) pi 3 a^3 (3D) or (pi/2) 3 a^2 (2D)
  const double a = Dim == 3 ? std::cbrt(double(particles) / (2 * M_PI)) * dx
                            : std::sqrt(double(particles) / (1.5 * M_PI)) * dx;
  const double W = 2 * a + 8 * dx, H = 3 * a + 4 * dx;
  std::array<double, Dim> centre{}, semi{}, lo{}, hi{};
  physics::Domain domain;
  for (int d = 0; d < Dim; ++d) {
    const bool up = d == Dim - 1;
    semi[d] = up ? 3 * a : a;
    lo[d] = up ? 0 : -W / 2;
    hi[d] = up ? H : W / 2;
    domain.lower[std::size_t(d)] = up ? -4 * dx : -W / 2;
    domain.upper[std::size_t(d)] = hi[d];
    domain.periodic[std::size_t(d)] = !up;
  }
  physics::ParticleSet<double, Dim> set;
  set.add_half_ellipsoid(centre, semi, Dim - 1, dx, Phase::biofilm, 30);
  physics::Sides<Dim> below;
  below.lower[Dim - 1] = true;
  set.add_walls(lo, hi, dx, 3, below, 30);
  ParticleBuffer<double, Dim> buf;
  set.write(buf);
  physics::Resolution res;
  res.dx = dx;
  const physics::Discretisation<double, Dim> disc(res, 0);
  CellList<double, Dim> cells(disc.grid(domain));
  cells.rebuild(buf);
  const auto kernel = disc.kernel();
  physics::NutrientParams p;
  p.biomass = 30;
  const graph::ThreadLimit limit{std::size_t(threads)};
  auto boundary = physics::make_view<physics::NutrientBoundaryView<double, Dim>>(buf);
  buf.template add<physics::field::Biomass>();
  auto X = buf.template span<physics::field::Biomass>();
  for (auto& x : X)
    x = 30;
  physics::mark_nutrient_boundary(cells, kernel, boundary, p, domain, dx);
  physics::NutrientSolveReport report;
  for (auto _ : state) {
    state.PauseTiming();
    for (auto& c : buf.template span<physics::field::NutrientRatio>())
      c = 1;
    state.ResumeTiming();
    switch (part) {
    case Part::boundary:
      physics::mark_nutrient_boundary(cells, kernel, boundary, p, domain, dx);
      break;
    case Part::direct_cg:
      report = physics::solve_nutrient_direct(cells, kernel, buf, p, dx, physics::LinearSolver::cg);
      break;
    case Part::direct_ldlt:
      report =
          physics::solve_nutrient_direct(cells, kernel, buf, p, dx, physics::LinearSolver::ldlt);
      break;
    case Part::pseudo_time:
      report = graph::solve_nutrient_pseudo_time(cells, kernel, buf, p, dx);
      break;
    }
    benchmark::DoNotOptimize(buf.template span<physics::field::NutrientRatio>()[0]);
  }
  state.counters["particles"] = double(buf.size());
  state.counters["iterations"] = double(report.iterations);
  state.counters["inner"] = double(report.inner_iterations);
}

void register_all() {
  const std::pair<Part, const char*> parts[] = {{Part::boundary, "boundary"},
                                                {Part::direct_cg, "direct_cg"},
                                                {Part::direct_ldlt, "direct_ldlt"},
                                                {Part::pseudo_time, "pseudo_time"}};
  for (const auto& [part, name] : parts)
    for (int threads : {1, 2}) {
      const std::string t = "/threads:" + std::to_string(threads);
      for (std::size_t n : {std::size_t(10000), std::size_t(20000), std::size_t(100000)}) {
        if (part == Part::direct_ldlt && n > 10000)
          continue; // its fill-in: 89 s at 20,000 already
        benchmark::RegisterBenchmark(
            (std::string("nutrient/") + name + "/3d/" + std::to_string(n) + t).c_str(),
            [=](benchmark::State& st) { nutrient_solve<3>(st, n, part, threads); })
            ->Unit(benchmark::kMillisecond)
            ->UseRealTime()
            ->Iterations(n > 50000 || part == Part::direct_ldlt ? 1 : 3);
      }
      benchmark::RegisterBenchmark(
          (std::string("nutrient/") + name + "/2d/10000" + t).c_str(),
          [=](benchmark::State& st) { nutrient_solve<2>(st, 10000, part, threads); })
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime()
          ->Iterations(part == Part::direct_ldlt ? 1 : 3);
    }
}

} // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
