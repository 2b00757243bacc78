#include "biosph/graph/scheduler.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <vector>

using namespace biosph::graph;

TEST_CASE("scheduler: a nested fast loop stops on its residual inside each slow step") {
  // The fast loop halves its residual every step; it must stop at the first step with
  // residual < 1e-3, i.e. after 10 steps (2^-10 < 1e-3 <= 2^-9), in every slow step.
  std::vector<std::uint64_t> fast_steps;
  std::vector<StopReason> reasons;
  Loop fast(
      "fast",
      [](LoopState& s, double limit) {
        s.residual = std::pow(0.5, double(s.step + 1));
        return std::min(1e-3, limit);
      },
      StopRule{.residual_tolerance = 1e-3});
  Loop slow(
      "slow",
      [&](LoopState&, double limit) {
        reasons.push_back(fast.run());
        fast_steps.push_back(fast.state().step);
        return std::min(0.25, limit);
      },
      StopRule{.end_time = 1.0});
  CHECK(slow.run() == StopReason::end_time);
  CHECK(slow.state().step == 4);
  CHECK(slow.state().time == 1.0);
  REQUIRE(fast_steps.size() == 4);
  for (std::size_t k = 0; k < 4; ++k) {
    CHECK(fast_steps[k] == 10);
    CHECK(reasons[k] == StopReason::converged);
  }
}

TEST_CASE("scheduler: callbacks fire at the requested times and steps") {
  std::vector<double> at_times;
  std::vector<std::uint64_t> at_steps;
  // dt = 0.03 does not divide 0.1: the loop must shorten steps to land on 0.1, 0.2, ...
  Loop loop(
      "main", [](LoopState&, double limit) { return std::min(0.03, limit); },
      StopRule{.end_time = 0.5});
  loop.every_time(0.1, [&](const LoopState& s) { at_times.push_back(s.time); });
  loop.every_steps(3, [&](const LoopState& s) { at_steps.push_back(s.step); });
  CHECK(loop.run() == StopReason::end_time);
  REQUIRE(at_times.size() == 5);
  for (std::size_t k = 0; k < at_times.size(); ++k)
    CHECK(at_times[k] == doctest::Approx(0.1 * double(k + 1)).epsilon(1e-14));
  CHECK(loop.state().time == 0.5);
  for (std::size_t k = 0; k < at_steps.size(); ++k)
    CHECK(at_steps[k] == 3 * (k + 1));
  CHECK(at_steps.size() == loop.state().step / 3);
}

TEST_CASE("scheduler: step budget, predicate and bad steps") {
  Loop budget(
      "b", [](LoopState&, double) { return 1.0; }, StopRule{.max_steps = 7});
  CHECK(budget.run() == StopReason::step_budget);
  CHECK(budget.state().step == 7);
  double energy = 1.0;
  Loop decay(
      "k",
      [&](LoopState&, double) {
        energy *= 0.5;
        return 0.1;
      },
      StopRule{.predicate = [&](const LoopState&) { return energy < 0.01; }});
  CHECK(decay.run() == StopReason::predicate);
  CHECK(decay.state().step == 7); // 0.5^7 < 0.01 <= 0.5^6
  Loop bad(
      "bad", [](LoopState&, double) { return 0.0; }, StopRule{.end_time = 1});
  CHECK_THROWS_WITH_AS(bad.run(), doctest::Contains("loop 'bad'"), std::logic_error);
  CHECK_THROWS_AS(bad.every_time(0.0, [](const LoopState&) {}), std::invalid_argument);
}
