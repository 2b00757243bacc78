#pragma once
// The timed part of a whole-step benchmark (bench_fluid, bench_solid): two warm-up steps, the
// stage clocks reset, then fixed-dt steps; counters particle_steps_per_second,
// share_<stage> (each stage's fraction of the summed stage time) and step_over_task_time (the
// steps' wall time over the summed task time), the SIMD set as label.

#include "biosph/graph/integrator.hpp"
#include "biosph/kernels/operators.hpp"

#include <benchmark/benchmark.h>

#include <chrono>
#include <string>

namespace biosph::bench {

template <kernels::Real T, int Dim>
void time_steps(benchmark::State& state, graph::VelocityVerlet<T, Dim>& vv,
                const physics::TimeStepRule& rule, std::size_t particles) {
  for (int k = 0; k < 2; ++k) // warm up (first touches, graph construction)
    vv.step(vv.suggest_dt(rule));
  vv.reset_times();
  const double dt = vv.suggest_dt(rule);
  const auto start = std::chrono::steady_clock::now();
  for (auto _ : state)
    vv.step(dt);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  state.counters["particle_steps_per_second"] = benchmark::Counter(
      double(particles) * double(state.iterations()), benchmark::Counter::kIsRate);
  double total = 0;
  const auto times = vv.stage_times();
  for (const auto& [name, sec] : times)
    total += sec;
  for (const auto& [name, sec] : times)
    state.counters["share_" + name] = sec / total;
  // the summed task times a step against its wall time: below 1, the graph overlaps tasks;
  // above, time between tasks (scheduling, waiting) that no task counts
  state.counters["step_over_task_time"] = wall / total;
  state.SetLabel(std::string(kernels::simd_arch_name()) + ", " + std::to_string(particles) +
                 " particles");
}

} // namespace biosph::bench
