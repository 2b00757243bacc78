#pragma once
// Multi-rate scheduling (DESIGN.md, MODEL.md sec. 8): a Loop advances its own clock step by
// step until its stopping rule says so. A slow loop's step may run a fast loop to its own rule
// (the quasi-steady nutrient solve inside a growth step, the relaxation after a mass
// increment). Callbacks fire every N steps or at multiples of a simulated-time interval -- the
// loop shortens a step so that it lands on them and on the end time exactly -- outside the
// step itself, so output and monitoring never run on the hot path.

#include <algorithm>
#include <cstdint>
#include <functional>
#include <limits>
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

/// When a loop stops: the first rule that holds after a step (or before the first one).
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

  /// Calls f after every n-th step.
  Loop& every_steps(std::uint64_t n, Callback f) {
    if (n == 0)
      throw std::invalid_argument("loop '" + name_ + "': callback interval of 0 steps");
    step_callbacks_.push_back({n, std::move(f)});
    return *this;
  }
  /// Calls f when the clock reaches each multiple of interval (steps are shortened to land on
  /// them).
  Loop& every_time(double interval, Callback f) {
    if (!(interval > 0))
      throw std::invalid_argument("loop '" + name_ + "': callback interval must be > 0");
    time_callbacks_.push_back({interval, 1, std::move(f)});
    return *this;
  }

  /// Runs from `start` until a stop rule holds; returns why. state() is the final clock.
  StopReason run(LoopState start = {}) {
    state_ = start;
    for (auto& c : time_callbacks_) // first multiple strictly after the start time
      c.next = std::uint64_t(state_.time / c.interval) + 1;
    while (true) {
      if (auto reason = stop_reason())
        return *reason;
      double target = rule_.end_time; // the next time the clock must hit exactly
      for (const auto& c : time_callbacks_)
        target = std::min(target, double(c.next) * c.interval);
      const double limit = target - state_.time;
      const double dt = step_(state_, limit);
      if (!(dt > 0) || dt > limit * (1 + 1e-12))
        throw std::logic_error("loop '" + name_ + "': step returned dt = " + std::to_string(dt) +
                               " (limit " + std::to_string(limit) + ")");
      state_.dt = dt;
      ++state_.step;
      state_.time = dt >= limit ? target : state_.time + dt;
      for (auto& c : step_callbacks_)
        if (state_.step % c.every == 0)
          c.f(state_);
      for (auto& c : time_callbacks_) {
        const double due = double(c.next) * c.interval;
        if (state_.time >= due) {
          c.f(state_);
          while (double(c.next) * c.interval <= state_.time)
            ++c.next;
        }
      }
    }
  }

  const LoopState& state() const { return state_; }
  const std::string& name() const { return name_; }

 private:
  std::optional<StopReason> stop_reason() const {
    if (rule_.residual_tolerance > 0 && state_.residual < rule_.residual_tolerance)
      return StopReason::converged;
    if (rule_.predicate && state_.step > 0 && rule_.predicate(state_))
      return StopReason::predicate;
    if (state_.time >= rule_.end_time)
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
    std::uint64_t next;
    Callback f;
  };

  std::string name_;
  Step step_;
  StopRule rule_;
  LoopState state_;
  std::vector<StepCallback> step_callbacks_;
  std::vector<TimeCallback> time_callbacks_;
};

} // namespace biosph::graph
