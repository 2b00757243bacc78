#pragma once
// The paper's velocity-Verlet scheme (MODEL.md sec. 10, Eqs. 35-39) as four pipelines of
// stages:
//   start:  HalfKick, HalfDrift                       v^{n+1/2}, r^{n+1/2}
//   mid:    rate stages..., updates, HalfDrift        rates at n+1/2; rho, S, C at n+1; r^{n+1}
//   forces: state stages..., BodyForce, force stages... a^{n+1} (force stages add to a)
//   kick:   HalfKick                                  v^{n+1}
// Before each pair pass (mid, forces) the neighbour structure is re-sorted if particles may
// have moved more than the skin since the last sort (a bound: sum of max|v| dt/2 over the
// drifts), or every N steps. The cell list's cutoff must be at least the support plus twice
// the skin.

#include "biosph/graph/parallel.hpp"
#include "biosph/graph/pipeline.hpp"
#include "biosph/kernels/operators.hpp"
#include "biosph/physics/integrator_stages.hpp"
#include "biosph/physics/time_step.hpp"

#include <oneapi/tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace biosph::graph {

template <kernels::Real T, int Dim>
class VelocityVerlet {
 public:
  using Buffer = kernels::ParticleBuffer<T, Dim>;
  using Cells = kernels::CellList<T, Dim>;

  struct Settings {
    T skin = 0; ///< re-sort once particles may have moved this far [m]; 0: before every pass
    std::uint64_t rebuild_every = 0; ///< also re-sort every N steps (0: by the skin only)
    /// Gravity plus a uniform driving force, its ramp, and the hydrostatic split's p_h
    /// (physics/hydrostatic_field.hpp), under which a = g - (rho_f / rho) g_gravity.
    physics::BodyForce<T, Dim> body_force;
    bool update_density = true;   ///< rho += dt drho/dt
    bool update_stress = false;   ///< S += dt dS/dt
    bool update_nutrient = false; ///< C += dt dC/dt
    std::size_t cell_grain = default_cell_grain;
  };

  VelocityVerlet(Buffer& particles, Cells& cells, Settings settings,
                 tbb::task_arena* arena = nullptr)
      : particles_(particles)
      , cells_(cells)
      , settings_(settings)
      , arena_(arena)
      , start_(particles, cells, settings.cell_grain, arena)
      , mid_(particles, cells, settings.cell_grain, arena)
      , forces_(particles, cells, settings.cell_grain, arena)
      , kick_(particles, cells, settings.cell_grain, arena) {
    if (!(settings.skin >= T(0)))
      throw std::invalid_argument("VelocityVerlet: skin must be >= 0");
    start_.add(physics::HalfKick<T, Dim>{});
    start_.add(physics::HalfDrift<T, Dim>{});
  }

  /// A stage evaluated at the half step (continuity, velocity gradient, stress rate, ...).
  template <class S>
  void add_rate_stage(S stage) {
    require_setup("add_rate_stage");
    mid_.add(std::move(stage));
  }
  /// A stage that derives state at the full step before the forces (equation of state, wall
  /// extrapolation); runs before the body force.
  template <class S>
  void add_state_stage(S stage) {
    require_setup("add_state_stage");
    state_stages_.push_back([stage](Pipeline<T, Dim>& p) { p.add(stage); });
  }
  /// A stage that adds its contribution to the acceleration at the full step.
  template <class S>
  void add_force_stage(S stage) {
    require_setup("add_force_stage");
    force_stages_.push_back([stage](Pipeline<T, Dim>& p) { p.add(stage); });
  }

  /// The integrator's own state between steps: with the particle fields and the cell list
  /// (CellList::sorted_keys), all a checkpoint needs for a bit-identical continuation.
  struct State {
    double time = 0;
    double moved = 0; ///< displacement bound since the last sort [m]
    std::uint64_t steps = 0, steps_since_rebuild = 0, rebuilds = 0;
  };
  State state() const { return {time_, moved_, steps_, steps_since_rebuild_, rebuilds_}; }

  /// Continues from a saved state instead of initialise(): the particle fields (a^n included)
  /// and the cell list must already be restored; nothing is re-sorted or recomputed.
  void resume(const State& s) {
    assemble();
    time_ = s.time;
    moved_ = s.moved;
    steps_ = s.steps;
    steps_since_rebuild_ = s.steps_since_rebuild;
    rebuilds_ = s.rebuilds;
  }

  /// Sorts the particles and computes a^0. Call once before the first step.
  void initialise(double time = 0) {
    assemble();
    time_ = time;
    rebuild();
    forces_.run({time_, 0, steps_, drive_});
  }

 private:
  void assemble() {
    if (!initialised_) {
      if (settings_.update_density)
        mid_.add(physics::DensityUpdate<T, Dim>{});
      if (settings_.update_stress)
        mid_.add(physics::StressUpdate<T, Dim>{});
      if (settings_.update_nutrient)
        mid_.add(physics::NutrientUpdate<T, Dim>{});
      mid_.add(physics::HalfDrift<T, Dim>{});
      for (auto& add : state_stages_)
        add(forces_);
      forces_.add(settings_.body_force);
      for (auto& add : force_stages_)
        add(forces_);
      kick_.add(physics::HalfKick<T, Dim>{});
      initialised_ = true;
    }
  }

 public:
  /// Advances by dt (> 0).
  void step(double dt) {
    if (!initialised_)
      throw std::logic_error("VelocityVerlet::step before initialise()");
    if (!(dt > 0) || !std::isfinite(dt))
      throw std::invalid_argument("VelocityVerlet::step: dt = " + std::to_string(dt));
    const physics::StepInfo info{time_, dt, steps_, drive_};
    start_.run(info);
    const auto t0 = std::chrono::steady_clock::now();
    const double half_move = double(max_speed()) * dt / 2; // both drifts use v^{n+1/2}
    reduce_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    moved_ += half_move;
    if (needs_rebuild())
      rebuild();
    mid_.run(info);
    moved_ += half_move;
    if (needs_rebuild())
      rebuild();
    forces_.run(info);
    kick_.run(info);
    time_ += dt;
    ++steps_;
    ++steps_since_rebuild_;
  }

  /// Eq. 40/41 step size for the current state.
  double suggest_dt(const physics::TimeStepRule& rule) const {
    auto accel = particles_.template view<kernels::In<kernels::field::Acceleration>>();
    const double a_max = in_arena([&] {
      return parallel_max<T>(particles_.size(), [&](std::size_t b, std::size_t e) {
        return kernels::max_acceleration(accel, kernels::Backend::simd, b, e);
      });
    });
    return physics::stable_time_step(rule, double(max_speed()), std::max(a_max, 0.0));
  }

  /// The uniform driving acceleration of the next steps (StepInfo::drive), set between steps
  /// by a flux drive (physics/flux_drive.hpp).
  void set_drive(const std::array<double, 3>& drive) { drive_ = drive; }
  const std::array<double, 3>& drive() const { return drive_; }

  double time() const { return time_; }
  std::uint64_t steps() const { return steps_; }
  std::uint64_t rebuilds() const { return rebuilds_; }
  /// Wall time per stage over all four pipelines (a stage that appears twice, like the half
  /// kick, is summed), plus the re-sorts ("rebuild") and the largest-speed reductions.
  std::vector<std::pair<std::string, double>> stage_times() const {
    std::vector<std::pair<std::string, double>> all;
    auto merge = [&](const Pipeline<T, Dim>& p) {
      for (const auto& [name, sec] : p.stage_times()) {
        auto it =
            std::find_if(all.begin(), all.end(), [&](const auto& e) { return e.first == name; });
        if (it == all.end())
          all.emplace_back(name, sec);
        else
          it->second += sec;
      }
    };
    for (const auto* p : {&start_, &mid_, &forces_, &kick_})
      merge(*p);
    all.emplace_back("rebuild", rebuild_seconds_);
    all.emplace_back("max_speed", reduce_seconds_);
    return all;
  }
  void reset_times() {
    for (auto* p : {&start_, &mid_, &forces_, &kick_})
      p->reset_times();
    rebuild_seconds_ = reduce_seconds_ = 0;
  }

  const Pipeline<T, Dim>& rate_pipeline() const { return mid_; }
  const Pipeline<T, Dim>& force_pipeline() const { return forces_; }

 private:
  void require_setup(const char* what) const {
    if (initialised_)
      throw std::logic_error(std::string("VelocityVerlet::") + what + " after initialise()");
  }
  template <class F>
  auto in_arena(F&& f) const {
    return arena_ ? arena_->execute(f) : f();
  }
  T max_speed() const {
    auto v = particles_.template view<kernels::In<kernels::field::Velocity>>();
    const T m = in_arena([&] {
      return parallel_max<T>(particles_.size(), [&](std::size_t b, std::size_t e) {
        return kernels::max_speed(v, kernels::Backend::simd, b, e);
      });
    });
    return std::max(m, T(0));
  }
  bool needs_rebuild() const {
    return moved_ > double(settings_.skin) ||
           (settings_.rebuild_every > 0 && steps_since_rebuild_ >= settings_.rebuild_every);
  }
  void rebuild() {
    const auto t0 = std::chrono::steady_clock::now();
    in_arena([&] { cells_.rebuild(particles_, parallel_chunks()); });
    rebuild_seconds_ +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    moved_ = 0;
    steps_since_rebuild_ = 0;
    ++rebuilds_;
  }

  Buffer& particles_;
  Cells& cells_;
  Settings settings_;
  tbb::task_arena* arena_;
  Pipeline<T, Dim> start_, mid_, forces_, kick_;
  std::vector<std::function<void(Pipeline<T, Dim>&)>> state_stages_, force_stages_;
  bool initialised_ = false;
  double time_ = 0;
  std::array<double, 3> drive_{};
  double moved_ = 0; // bound on any particle's displacement since the last sort [m]
  double rebuild_seconds_ = 0, reduce_seconds_ = 0;
  std::uint64_t steps_ = 0, steps_since_rebuild_ = 0, rebuilds_ = 0;
};

} // namespace biosph::graph
