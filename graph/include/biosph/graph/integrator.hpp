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
//
// With Settings::sub_cycle_solid the solid's particles take `substeps` steps of dt/substeps in
// each step of the fluid (r-RESPA, Tuckerman, Berne & Martyna 1992, with the fluid's force on
// the solid the slow force): the fluid's force on the solid goes to InterfaceAcceleration and
// acts as half kicks at the fluid's step, when the fluid takes its own, so the two take equal and
// opposite impulses; in between the solid runs the scheme above on its own stages, over the cells
// that hold it. Half its substeps come before the fluid's rates at n+1/2, half after:
//   start:  HalfKick (not solid), InterfaceKick, HalfDrift (not solid)
//   solid substeps 1 .. m/2:  the four pipelines of the solid's stages, solid particles only
//   mid:    fluid rates, updates (not solid), HalfDrift (not solid)
//   solid substeps m/2+1 .. m
//   forces: fluid state, BodyForce (not solid), fluid forces, interface force -> a_fs
//   kick:   HalfKick (not solid), InterfaceKick
// A solid as stiff as a plate under water needs a step ~20 times shorter than the fluid's
// (docs/fsi.md, "Sub-cycling the solid"); this spends it on the solid's particles only.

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
    bool update_density = true;   ///< rho += dt drho/dt (other fields: add_update)
    bool sub_cycle_solid = false; ///< the solid takes its own, shorter steps (header comment)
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
      , kick_(particles, cells, settings.cell_grain, arena)
      , solid_start_(particles, cells, settings.cell_grain, arena)
      , solid_mid_(particles, cells, settings.cell_grain, arena)
      , solid_forces_(particles, cells, settings.cell_grain, arena)
      , solid_kick_(particles, cells, settings.cell_grain, arena) {
    if (!(settings.skin >= T(0)))
      throw std::invalid_argument("VelocityVerlet: skin must be >= 0");
    if (settings.sub_cycle_solid) {
      start_.add(physics::HalfKick<T, Dim>{not_solid});
      start_.add(physics::InterfaceKick<T, Dim>{});
      start_.add(physics::HalfDrift<T, Dim>{not_solid});
      solid_start_.add(physics::HalfKick<T, Dim>{solid});
      solid_start_.add(physics::HalfDrift<T, Dim>{solid});
      for (auto* p : solid_pipelines())
        p->restrict_to(&solid_blocks_);
    } else {
      start_.add(physics::HalfKick<T, Dim>{});
      start_.add(physics::HalfDrift<T, Dim>{});
    }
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

  /// Advances field Value by its rate at every step, f += dt df/dt (Eq. 37), after the rate
  /// stages and the density; add_solid_update does so in the solid's substeps when it is
  /// sub-cycled (the deviatoric stress).
  template <class Value, class Rate>
  void add_update() {
    require_setup("add_update");
    updates_.push_back(&add_rate_update<Value, Rate>);
  }
  template <class Value, class Rate>
  void add_solid_update() {
    require_setup("add_solid_update");
    (settings_.sub_cycle_solid ? solid_updates_ : updates_)
        .push_back(&add_rate_update<Value, Rate>);
  }

  /// The solid's stages: with sub_cycle_solid they run in the solid's substeps, otherwise
  /// they are the same as add_rate_stage, add_state_stage and add_force_stage.
  template <class S>
  void add_solid_rate_stage(S stage) {
    require_setup("add_solid_rate_stage");
    (settings_.sub_cycle_solid ? solid_mid_ : mid_).add(std::move(stage));
  }
  template <class S>
  void add_solid_state_stage(S stage) {
    require_setup("add_solid_state_stage");
    (settings_.sub_cycle_solid ? solid_state_stages_ : state_stages_)
        .push_back([stage](Pipeline<T, Dim>& p) { p.add(stage); });
  }
  template <class S>
  void add_solid_force_stage(S stage) {
    require_setup("add_solid_force_stage");
    (settings_.sub_cycle_solid ? solid_force_stages_ : force_stages_)
        .push_back([stage](Pipeline<T, Dim>& p) { p.add(stage); });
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
    if (settings_.sub_cycle_solid)
      find_solid_blocks(); // from the restored cell list, as the last sort found them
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
    if (settings_.sub_cycle_solid)
      solid_forces_.run({time_, 0, steps_, drive_});
  }

 private:
  static constexpr auto solid = physics::Movers::solid;
  static constexpr auto not_solid = physics::Movers::not_solid;

  using StageAdder = std::function<void(Pipeline<T, Dim>&)>;
  using UpdateAdder = void (*)(Pipeline<T, Dim>&, physics::Movers);
  template <class Value, class Rate>
  static void add_rate_update(Pipeline<T, Dim>& p, physics::Movers movers) {
    p.add(physics::RateUpdate<T, Dim, Value, Rate>{movers});
  }

  // The updates, drift, state and force stages of one level: every particle when the solid is
  // not sub-cycled; otherwise the fluid's level (not solid) or the solid's substeps (solid).
  void assemble_level(Pipeline<T, Dim>& mid, Pipeline<T, Dim>& forces, Pipeline<T, Dim>& kick,
                      physics::Movers movers, const std::vector<UpdateAdder>& updates,
                      const std::vector<StageAdder>& state, const std::vector<StageAdder>& force) {
    if (settings_.update_density)
      mid.add(physics::DensityUpdate<T, Dim>{movers});
    for (const auto add : updates)
      add(mid, movers);
    mid.add(physics::HalfDrift<T, Dim>{movers});
    for (const auto& add : state)
      add(forces);
    auto body_force = settings_.body_force;
    body_force.movers = movers;
    forces.add(body_force);
    for (const auto& add : force)
      add(forces);
    kick.add(physics::HalfKick<T, Dim>{movers});
    if (movers == not_solid)
      kick.add(physics::InterfaceKick<T, Dim>{});
  }
  void assemble() {
    if (!initialised_) {
      if (settings_.sub_cycle_solid) {
        assemble_level(mid_, forces_, kick_, not_solid, updates_, state_stages_, force_stages_);
        assemble_level(solid_mid_, solid_forces_, solid_kick_, solid, solid_updates_,
                       solid_state_stages_, solid_force_stages_);
      } else {
        assemble_level(mid_, forces_, kick_, physics::Movers::all, updates_, state_stages_,
                       force_stages_);
      }
      initialised_ = true;
    }
  }
  std::array<Pipeline<T, Dim>*, 4> solid_pipelines() {
    return {&solid_start_, &solid_mid_, &solid_forces_, &solid_kick_};
  }

 public:
  /// Advances by dt (> 0); a sub-cycled solid takes `substeps` steps of dt / substeps in it.
  void step(double dt, unsigned substeps = 1) {
    if (!initialised_)
      throw std::logic_error("VelocityVerlet::step before initialise()");
    if (!(dt > 0) || !std::isfinite(dt))
      throw std::invalid_argument("VelocityVerlet::step: dt = " + std::to_string(dt));
    if (substeps < 1 || (substeps > 1 && !settings_.sub_cycle_solid))
      throw std::invalid_argument("VelocityVerlet::step: " + std::to_string(substeps) +
                                  " substeps, but the solid is " +
                                  (settings_.sub_cycle_solid ? "sub-cycled" : "not sub-cycled"));
    const physics::StepInfo info{time_, dt, steps_, drive_};
    start_.run(info);
    const double half_move = timed_max_speed(nullptr) * dt / 2; // both drifts use v^{n+1/2}
    moved_ += half_move;
    const double dt_solid = dt / substeps;
    unsigned done = 0;
    auto solid_substeps = [&](unsigned until) {
      for (; settings_.sub_cycle_solid && done < until; ++done)
        solid_substep({time_ + done * dt_solid, dt_solid, steps_, drive_});
    };
    solid_substeps(substeps / 2);
    if (needs_rebuild())
      rebuild();
    mid_.run(info);
    moved_ += half_move;
    solid_substeps(substeps);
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
    for (const auto* p : {&start_, &mid_, &forces_, &kick_, &solid_start_, &solid_mid_,
                          &solid_forces_, &solid_kick_})
      merge(*p);
    all.emplace_back("rebuild", rebuild_seconds_);
    all.emplace_back("max_speed", reduce_seconds_);
    return all;
  }
  void reset_times() {
    for (auto* p : {&start_, &mid_, &forces_, &kick_, &solid_start_, &solid_mid_, &solid_forces_,
                    &solid_kick_})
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
  // The largest speed of all particles, or (blocks given) of the particles of those blocks.
  double timed_max_speed(const std::vector<kernels::CellBlock>* blocks) {
    const auto t0 = std::chrono::steady_clock::now();
    double m = 0;
    if (!blocks) {
      m = double(max_speed());
    } else {
      auto v = particles_.template view<kernels::In<kernels::field::Velocity>>();
      m = double(in_arena([&] {
        return parallel_max<T>(
            blocks->size(),
            [&](std::size_t b, std::size_t e) {
              T block_max = 0;
              for (std::size_t k = b; k < e; ++k) {
                const auto [first, last] = physics::particle_range(cells_, (*blocks)[k]);
                block_max =
                    std::max(block_max, kernels::max_speed(v, kernels::Backend::simd, first, last));
              }
              return block_max;
            },
            1);
      }));
    }
    reduce_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return std::max(m, 0.0);
  }
  // One velocity-Verlet step of the sub-cycled solid's particles.
  void solid_substep(const physics::StepInfo& info) {
    solid_start_.run(info);
    const double half_move = timed_max_speed(&solid_blocks_) * info.dt / 2;
    moved_ += half_move;
    if (needs_rebuild())
      rebuild();
    solid_mid_.run(info);
    moved_ += half_move;
    if (needs_rebuild())
      rebuild();
    solid_forces_.run(info);
    solid_kick_.run(info);
  }
  // The cells the solid's substeps run over, in runs of consecutive cells of at most a quarter
  // of the grain (the solid is a small part of the domain and its substeps are many): those
  // that hold solid particles, and those whose walls have a solid neighbour (the solid's wall
  // stress, physics/solid.hpp, is a pass over such walls).
  void find_solid_blocks() {
    solid_blocks_.clear();
    const auto phase = particles_.template span<kernels::field::PhaseTag>();
    auto holds = [&](std::size_t first, std::size_t last, kernels::Phase p) {
      for (std::size_t i = first; i < last; ++i)
        if (phase[i] == std::uint8_t(p))
          return true;
      return false;
    };
    auto solid_cell = [&](std::size_t c) {
      const auto [first, last] = cells_.cell_particles(c);
      if (holds(first, last, kernels::Phase::biofilm))
        return true;
      if (!holds(first, last, kernels::Phase::wall))
        return false;
      for (const auto& range : cells_.neighbour_ranges(c))
        if (holds(range.begin, range.end, kernels::Phase::biofilm))
          return true;
      return false;
    };
    const std::size_t most = std::max<std::size_t>(settings_.cell_grain / 4, 1);
    for (std::size_t c = 0; c < cells_.cell_count(); ++c) {
      if (!solid_cell(c))
        continue;
      if (!solid_blocks_.empty() && solid_blocks_.back().end == c &&
          solid_blocks_.back().end - solid_blocks_.back().begin < most)
        ++solid_blocks_.back().end;
      else
        solid_blocks_.push_back({c, c + 1});
    }
  }
  bool needs_rebuild() const {
    return moved_ > double(settings_.skin) ||
           (settings_.rebuild_every > 0 && steps_since_rebuild_ >= settings_.rebuild_every);
  }
  void rebuild() {
    const auto t0 = std::chrono::steady_clock::now();
    in_arena([&] { cells_.rebuild(particles_, parallel_chunks()); });
    if (settings_.sub_cycle_solid)
      find_solid_blocks();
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
  Pipeline<T, Dim> solid_start_, solid_mid_, solid_forces_, solid_kick_; // sub_cycle_solid
  std::vector<StageAdder> state_stages_, force_stages_;
  std::vector<StageAdder> solid_state_stages_, solid_force_stages_;
  std::vector<UpdateAdder> updates_, solid_updates_;
  std::vector<kernels::CellBlock> solid_blocks_; // the cells the solid's substeps run over
  bool initialised_ = false;
  double time_ = 0;
  std::array<double, 3> drive_{};
  double moved_ = 0; // bound on any particle's displacement since the last sort [m]
  double rebuild_seconds_ = 0, reduce_seconds_ = 0;
  std::uint64_t steps_ = 0, steps_since_rebuild_ = 0, rebuilds_ = 0;
};

} // namespace biosph::graph
