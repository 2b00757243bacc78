#pragma once
// Multi-rate scheduling (DESIGN.md, MODEL.md sec. 8): a Loop advances its own clock step by
// step until its stopping rule says so. A slow loop's step may run a fast loop to its own rule
// (the quasi-steady nutrient solve inside a growth step, the relaxation after a mass
// increment). Callbacks fire every N steps or at multiples of a simulated-time interval -- the
// loop shortens a step so that it lands on them and on the end time -- outside the step
// itself, so output and monitoring never run on the hot path. A run's phases are loops one
// after another (tools/run_case.cpp): the time callbacks are named, so that their schedule
// carries over from one loop to the next and into a checkpoint.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace biosph::graph {

/// The clock and last residual of a loop.
struct LoopState {
  double time = 0;                                           ///< simulated time of this loop [s]
  std::uint64_t step = 0;                                    ///< steps taken
  double dt = 0;                                             ///< size of the last step [s]
  double residual = std::numeric_limits<double>::infinity(); ///< set by the step, if it has one
  /// The time the coming step must not pass: the end time or the next callback's (the step's
  /// dt_limit is target - time).
  double target = std::numeric_limits<double>::infinity();
};

/// Why a loop stopped.
enum class StopReason { end_time, converged, step_budget, predicate };

inline const char* to_string(StopReason r) {
  switch (r) {
  case StopReason::end_time:
    return "end time reached";
  case StopReason::converged:
    return "residual below tolerance";
  case StopReason::step_budget:
    return "step budget used up";
  case StopReason::predicate:
    return "stopping condition met";
  }
  return "?";
}

/// When a loop stops: the first rule that holds after a step (or before the first one). Times
/// count as reached within a relative 1e-12 (a clock that adds its steps up lands that close).
struct StopRule {
  double end_time = std::numeric_limits<double>::infinity();
  std::uint64_t max_steps = std::numeric_limits<std::uint64_t>::max();
  double residual_tolerance = 0; ///< > 0: stop once LoopState::residual < tolerance
  std::function<bool(const LoopState&)> predicate = {}; ///< e.g. kinetic energy below a tolerance
};

class Loop {
 public:
  /// Advances the state by one step of at most dt_limit (to land on the end time and on
  /// callback times) and returns the dt it took (> 0). It may set state.residual.
  using Step = std::function<double(LoopState& state, double dt_limit)>;
  using Callback = std::function<void(const LoopState&)>;

  Loop(std::string name, Step step, StopRule rule)
      : name_(std::move(name))
      , step_(std::move(step))
      , rule_(std::move(rule)) {}

  /// The time after a step is read from `now` (an integrator's clock) instead of the loop
  /// adding the steps up; a step shortened to land on a time then lands where the integrator's
  /// own sum puts it.
  Loop& clock(std::function<double()> now) {
    clock_ = std::move(now);
    return *this;
  }

  /// Calls f after every n-th step.
  Loop& every_steps(std::uint64_t n, Callback f) {
    if (n == 0)
      throw std::invalid_argument("loop '" + name_ + "': callback interval of 0 steps");
    step_callbacks_.push_back({n, std::move(f)});
    return *this;
  }
  /// Calls f when the clock reaches each multiple of interval (steps are shortened to land on
  /// them). `name` keys the callback in schedule().
  Loop& every_time(double interval, Callback f, std::string name = {}) {
    if (!(interval > 0) || !std::isfinite(interval))
      throw std::invalid_argument("loop '" + name_ + "': callback interval must be > 0");
    time_callbacks_.push_back({interval, interval, std::move(f), std::move(name)});
    return *this;
  }

  /// The next time each named time callback is due: what a loop that continues this one (the
  /// next phase, a run resumed from a checkpoint) passes to run().
  using Schedule = std::map<std::string, double>;
  Schedule schedule() const {
    Schedule s;
    for (const auto& c : time_callbacks_)
      if (!c.name.empty())
        s[c.name] = c.next;
    return s;
  }

  /// Runs from `start` until a stop rule holds; returns why. state() is the final clock. A
  /// callback is next due at the first multiple of its interval after the start, or where
  /// `schedule` says, if that lies in (start, start + interval] (an interval that changed
  /// between a checkpoint and its continuation starts afresh). After it fires it is next due an
  /// interval later (the due times are added up, as a run that lands on them adds its steps).
  StopReason run(LoopState start = {}, const Schedule& schedule = {}) {
    state_ = start;
    started_at_ = start.step;
    const double t0 = state_.time;
    for (auto& c : time_callbacks_) {
      c.next = (std::floor(t0 / c.interval * (1 + 1e-12)) + 1) * c.interval;
      const auto it = c.name.empty() ? schedule.end() : schedule.find(c.name);
      if (it != schedule.end() && it->second > t0 * (1 + 1e-12) &&
          it->second <= t0 + c.interval * (1 + 1e-9))
        c.next = it->second;
    }
    while (true) {
      if (auto reason = stop_reason())
        return *reason;
      double target = rule_.end_time; // the next time the clock must hit
      for (const auto& c : time_callbacks_)
        target = std::min(target, c.next);
      state_.target = target;
      const double limit = target - state_.time;
      const double dt = step_(state_, limit);
      if (!(dt > 0) || dt > limit * (1 + 1e-12))
        throw std::logic_error("loop '" + name_ + "': step returned dt = " + std::to_string(dt) +
                               " (limit " + std::to_string(limit) + ")");
      state_.dt = dt;
      ++state_.step;
      state_.time = clock_ ? clock_() : dt >= limit ? target : state_.time + dt;
      for (auto& c : step_callbacks_)
        if (state_.step % c.every == 0)
          c.f(state_);
      for (auto& c : time_callbacks_) {
        if (state_.time >= reached(c.next)) {
          c.f(state_);
          while (reached(c.next) <= state_.time)
            c.next += c.interval;
        }
      }
    }
  }

  const LoopState& state() const { return state_; }
  const std::string& name() const { return name_; }

 private:
  // A time t counts as reached by a clock at or past t (1 - 1e-12).
  static double reached(double t) { return t * (1 - 1e-12); }

  std::optional<StopReason> stop_reason() const {
    if (rule_.residual_tolerance > 0 && state_.residual < rule_.residual_tolerance)
      return StopReason::converged;
    if (rule_.predicate && state_.step > started_at_ && rule_.predicate(state_))
      return StopReason::predicate;
    if (state_.time >= reached(rule_.end_time))
      return StopReason::end_time;
    if (state_.step >= rule_.max_steps)
      return StopReason::step_budget;
    return std::nullopt;
  }

  struct StepCallback {
    std::uint64_t every;
    Callback f;
  };
  struct TimeCallback {
    double interval;
    double next; // when it is next due [s]
    Callback f;
    std::string name;
  };

  std::string name_;
  Step step_;
  StopRule rule_;
  std::function<double()> clock_;
  LoopState state_;
  std::uint64_t started_at_ = 0;
  std::vector<StepCallback> step_callbacks_;
  std::vector<TimeCallback> time_callbacks_;
};

} // namespace biosph::graph
