#include "biosph/graph/pipeline.hpp"
#include "biosph/physics/integrator_stages.hpp"
#include "biosph/physics/sph_stages.hpp"
#include "support/point_sets.hpp"

#include <doctest/doctest.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <thread>

using namespace biosph;
using namespace biosph::kernels;
namespace bt = biosph::test;
using physics::StepInfo;

namespace {

// Small stages with chosen read/write sets; they record how many stages run at once.
struct Probe {
  std::atomic<int> active{0};
  std::atomic<int> max_active{0};
  std::atomic<int> started{0};
  std::atomic<bool> fail{false};
};

// On entry, waits (bounded, 2 s) until `expect` stages have started or the probe is done; a
// serial schedule cannot make that happen, so `overlap` is observed, not assumed. No sleep, no
// barrier that could hang.
template <class ViewT, const char* Name, physics::Granularity G = physics::Granularity::whole>
struct ProbeStage {
  using view_type = ViewT;
  static constexpr const char* name = Name;
  static constexpr physics::Granularity granularity = G;
  Probe* probe;
  int expect;
  template <class Cells>
  void operator()(const view_type&, const Cells&, CellBlock, const StepInfo&) const {
    const int now = ++probe->active;
    int seen = probe->max_active.load();
    while (now > seen && !probe->max_active.compare_exchange_weak(seen, now)) {
    }
    ++probe->started;
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    while (probe->started.load() < expect && std::chrono::steady_clock::now() < until) {
    }
    if (probe->fail)
      throw std::runtime_error("probe asked to fail");
    --probe->active;
  }
};

constexpr char a_name[] = "a", b_name[] = "b", c_name[] = "c", d_name[] = "d";
using V3 = View<double, 3, In<field::Position>, Out<field::Density>>;    // writes rho
using VB = View<double, 3, In<field::Density>, Out<field::DensityRate>>; // reads rho
using VC = View<double, 3, In<field::Velocity>, Out<field::Pressure>>;   // independent
using VD = View<double, 3, Out<field::Density>>;                         // writes rho again

struct Setup {
  ParticleBuffer<double, 3> buf;
  CellList<double, 3> cells;
  Setup()
      : cells(bt::lattice<double, 3>(6, 0.1, 0.3).grid) {
    bt::fill(buf, bt::lattice<double, 3>(6, 0.1, 0.3), 0.1);
    cells.rebuild(buf);
  }
};

} // namespace

TEST_CASE("pipeline: edges follow read-after-write, write-after-read, write-after-write") {
  Setup s;
  Probe probe;
  graph::Pipeline<double, 3> p(s.buf, s.cells);
  p.add(ProbeStage<V3, a_name>{&probe, 0}); // 0: writes density
  p.add(ProbeStage<VB, b_name>{&probe, 0}); // 1: reads density          -> RAW on 0
  p.add(ProbeStage<VC, c_name>{&probe, 0}); // 2: velocity -> pressure   -> independent
  p.add(ProbeStage<VD, d_name>{&probe, 0}); // 3: writes density         -> WAR on 1, WAW on 0
  const std::vector<graph::StageEdge> expected{{0, 1}, {1, 3}}; // 0 -> 3 is implied by 0 -> 1 -> 3
  CHECK(p.edges() == expected);
  CHECK(p.ordered(0, 3));
  CHECK(p.ordered(0, 1));
  CHECK_FALSE(p.ordered(0, 2));
  CHECK_FALSE(p.ordered(2, 3));
  CHECK(p.describe() == "wave 0: a c\nwave 1: b\nwave 2: d\n");
  const std::string dot = p.dot();
  CHECK(dot.find("s0 -> s1;") != std::string::npos);
  CHECK(dot.find("s1 -> s3;") != std::string::npos);
  CHECK(dot.find("writes: density") != std::string::npos);
  CHECK(dot.find("s0 -> s3") == std::string::npos);
}

TEST_CASE("pipeline: independent stages run concurrently, dependent ones never") {
  Setup s;
  graph::ThreadLimit two(2);
  {
    Probe probe;
    graph::Pipeline<double, 3> p(s.buf, s.cells);
    p.add(ProbeStage<V3, a_name>{&probe, 2});
    p.add(ProbeStage<VC, c_name>{&probe, 2});
    p.run({});
    CHECK(probe.max_active == 2); // both were inside their bodies at the same time
  }
  {
    Probe probe;
    graph::Pipeline<double, 3> p(s.buf, s.cells);
    p.add(ProbeStage<V3, a_name>{&probe, 1});
    p.add(ProbeStage<VB, b_name>{&probe, 1});
    p.add(ProbeStage<VD, d_name>{&probe, 1});
    for (int k = 0; k < 20; ++k) {
      probe.started = 0;
      p.run({});
    }
    CHECK(probe.max_active == 1);
  }
}

TEST_CASE("pipeline: an exception names its stage, and the next run works") {
  Setup s;
  Probe probe;
  graph::Pipeline<double, 3> p(s.buf, s.cells);
  p.add(ProbeStage<V3, a_name>{&probe, 0});
  p.add(ProbeStage<VB, b_name>{&probe, 0});
  probe.fail = true;
  CHECK_THROWS_WITH_AS(p.run({}), "stage 'a': probe asked to fail", graph::StageError);
  probe.fail = false;
  probe.active = 0;
  probe.started = 0;
  CHECK_NOTHROW(p.run({}));
  CHECK(probe.started == 2);
  CHECK_THROWS_AS(p.add(ProbeStage<VC, c_name>{&probe, 0}), std::logic_error); // built once
}

TEST_CASE("pipeline: a stale cell list inside a stage is reported with the stage name") {
  Setup s;
  graph::Pipeline<double, 3> p(s.buf, s.cells);
  p.add(physics::SummationDensityStage<double, 3>{SmoothingKernel<double, 3>::from_spacing(0.1)});
  std::vector<std::uint32_t> rev(s.buf.size());
  std::iota(rev.rbegin(), rev.rend(), 0u);
  s.buf.apply(Permutation(rev));
  CHECK_THROWS_WITH_AS(p.run({}), doctest::Contains("stage 'summation_density'"),
                       graph::StageError);
  s.cells.rebuild(s.buf);
  CHECK_NOTHROW(p.run({}));
}

namespace {
// Every component of the fields Tags, copied out of the buffer.
template <class... Tags, class T>
std::vector<std::vector<T>> copy_fields(ParticleBuffer<T, 3>& b) {
  std::vector<std::vector<T>> out;
  auto keep = [&](auto tag) {
    for (int c = 0; c < decltype(tag)::components(3); ++c) {
      auto x = b.template span<decltype(tag)>(c);
      out.emplace_back(x.begin(), x.end());
    }
  };
  (keep(Tags{}), ...);
  return out;
}

template <class T>
std::vector<std::vector<T>> run_three_passes(bool through_graph, std::size_t threads) {
  const T dx = T(0.01);
  auto set = bt::lattice<T, 3>(14, dx, T(3) * dx, T(0.5), false, 31);
  ParticleBuffer<T, 3> buf;
  bt::fill(buf, set, dx, T(1000), [](const std::array<T, 3>& x) {
    return std::array<T, 3>{std::sin(T(50) * x[1]), x[0] * x[2], T(0.1)};
  });
  CellList<T, 3> cells(set.grid);
  cells.rebuild(buf);
  const auto w = SmoothingKernel<T, 3>::from_spacing(dx);
  graph::ThreadLimit limit(threads);
  if (through_graph) {
    graph::Pipeline<T, 3> p(buf, cells, 3);
    p.add(physics::SummationDensityStage<T, 3>{w});
    p.add(physics::ContinuityStage<T, 3>{w});
    p.add(physics::VelocityGradientStage<T, 3>{w}); // reads density: after the first stage
    p.run({});
  } else {
    const auto all = all_cells(cells);
    summation_density(
        cells, w, buf.template view<In<field::Position>, In<field::Mass>, Out<field::Density>>(),
        Backend::simd, all);
    continuity_rate(cells, w,
                    buf.template view<In<field::Position>, In<field::Velocity>, In<field::Mass>,
                                      Out<field::DensityRate>>(),
                    Backend::simd, all);
    velocity_gradient(cells, w,
                      buf.template view<In<field::Position>, In<field::Velocity>, In<field::Mass>,
                                        In<field::Density>, Out<field::VelocityGradient>>(),
                      Backend::simd, all);
  }
  return copy_fields<field::Density, field::DensityRate, field::VelocityGradient>(buf);
}
} // namespace

TEST_CASE_TEMPLATE("pipeline == the stages called by hand, bit for bit, 1 and 2 threads", T, float,
                   double) {
  const auto by_hand = run_three_passes<T>(false, 1);
  for (std::size_t threads : {1, 2}) {
    const auto graphed = run_three_passes<T>(true, threads);
    REQUIRE(graphed.size() == by_hand.size());
    for (std::size_t f = 0; f < by_hand.size(); ++f)
      CHECK(std::memcmp(graphed[f].data(), by_hand[f].data(), by_hand[f].size() * sizeof(T)) == 0);
  }
}

TEST_CASE("pipeline: runs inside a caller's task arena") {
  Setup s;
  tbb::task_arena one(1);
  Probe probe;
  graph::Pipeline<double, 3> p(s.buf, s.cells, graph::default_cell_grain, &one);
  p.add(ProbeStage<V3, a_name>{&probe, 1});
  p.add(ProbeStage<VC, c_name>{&probe, 1}); // independent, but the arena has one thread
  p.run({});
  CHECK(probe.started == 2);
  CHECK(probe.max_active == 1);
}

namespace {
// kick, drift, continuity, density update, drift: through a pipeline (which fuses the
// per-particle stages on either side of the pair pass) or called one by one over all cells.
template <class T>
std::vector<std::vector<T>> run_kick_drift(bool through_graph, std::size_t threads,
                                           std::vector<std::vector<std::size_t>>* tasks = nullptr) {
  const T dx = T(0.01);
  auto set = bt::lattice<T, 3>(14, dx, T(3) * dx, T(0.3), false, 7);
  ParticleBuffer<T, 3> buf;
  bt::fill(buf, set, dx, T(1000), [](const std::array<T, 3>& x) {
    return std::array<T, 3>{std::sin(T(50) * x[1]), x[0] * x[2], T(0.1)};
  });
  for (int d = 0; d < 3; ++d) {
    auto a = buf.template span<field::Acceleration>(d);
    for (std::size_t i = 0; i < a.size(); ++i)
      a[i] = T(d + 1) * std::cos(T(i));
  }
  CellList<T, 3> cells(set.grid);
  cells.rebuild(buf);
  const auto w = SmoothingKernel<T, 3>::from_spacing(dx);
  const StepInfo info{0, 1e-3, 0, {}};
  graph::ThreadLimit limit(threads);
  if (through_graph) {
    graph::Pipeline<T, 3> p(buf, cells, 3);
    p.add(physics::HalfKick<T, 3>{});
    p.add(physics::HalfDrift<T, 3>{});
    p.add(physics::ContinuityStage<T, 3>{w}); // reads velocity: after the kick
    p.add(physics::DensityUpdate<T, 3>{});
    p.add(physics::HalfDrift<T, 3>{});
    p.run(info);
    if (tasks)
      *tasks = p.tasks();
  } else {
    const auto all = all_cells(cells);
    auto by_hand = [&](const auto& stage) {
      using S = std::decay_t<decltype(stage)>;
      stage(physics::make_view<typename S::view_type>(buf), cells, all, info);
    };
    by_hand(physics::HalfKick<T, 3>{});
    by_hand(physics::HalfDrift<T, 3>{});
    by_hand(physics::ContinuityStage<T, 3>{w});
    by_hand(physics::DensityUpdate<T, 3>{});
    by_hand(physics::HalfDrift<T, 3>{});
  }
  return copy_fields<field::Velocity, field::Position, field::DensityRate, field::Density>(buf);
}
} // namespace

TEST_CASE_TEMPLATE("pipeline: per-particle stages that follow one another run as one task, "
                   "bit for bit as one by one",
                   T, float, double) {
  const auto by_hand = run_kick_drift<T>(false, 1);
  for (std::size_t threads : {1, 2}) {
    std::vector<std::vector<std::size_t>> tasks;
    const auto graphed = run_kick_drift<T>(true, threads, &tasks);
    const std::vector<std::vector<std::size_t>> expected{{0, 1}, {2}, {3, 4}};
    CHECK(tasks == expected);
    REQUIRE(graphed.size() == by_hand.size());
    for (std::size_t f = 0; f < by_hand.size(); ++f)
      CHECK(std::memcmp(graphed[f].data(), by_hand[f].data(), by_hand[f].size() * sizeof(T)) == 0);
  }
}

TEST_CASE("pipeline: a fused task times itself under its stages' names and names the one that "
          "fails") {
  Setup s;
  Probe probe, other;
  graph::Pipeline<double, 3> p(s.buf, s.cells);
  constexpr auto per_particle = physics::Granularity::particles;
  p.add(ProbeStage<V3, a_name, per_particle>{&probe, 0});
  p.add(ProbeStage<VB, b_name, per_particle>{&probe, 0});
  p.add(ProbeStage<VC, c_name>{&other, 0}); // whole: a task of its own
  p.add(ProbeStage<VD, d_name, per_particle>{&probe, 0});
  const std::vector<std::vector<std::size_t>> expected{{0, 1}, {2}, {3}};
  CHECK(p.tasks() == expected);
  CHECK(p.size() == 4); // the stage graph is unchanged: edges and order are per stage
  CHECK(p.ordered(0, 1));
  p.run({});
  const auto times = p.stage_times();
  REQUIRE(times.size() == 3);
  CHECK(times[0].first == "a+b");
  CHECK(times[1].first == "c");
  CHECK(times[2].first == "d");
  probe.fail = true;
  CHECK_THROWS_WITH_AS(p.run({}), "stage 'a': probe asked to fail", graph::StageError);
}
