#pragma once
// Physics modules (DESIGN.md "Modules"; docs/adding-a-module.md walks through one). A module is
// one law of MODEL.md as one unit: its parameter struct with its case keys (schema.hpp), the
// fields it adds, the stages it installs and in which integrator slot, its part of the time
// step, its monitor quantities and snapshot fields, and its checks. A model is the list of
// modules a case enables (modules.hpp lists them all); a coupling is a module that requires
// others and finds their parameters through the ModelContext.
//
// A module M is a struct with
//   static constexpr const char* name;                       "fluid"
//   using params_type = P;  P params;                          P has static table()
//   static bool enabled(const CaseShape&);                     does this case run it?
// and any of these hooks (each optional; graph::Model calls the ones a module has):
//   std::vector<schema::Problem> check(const CaseShape&) const;   cross-key checks, before work
//   std::vector<std::string> warnings(const CaseShape&) const;    printed, the run goes on
//   void prepare(ModelContext<T, Dim>&) const;                    facts for the other modules
//   void start(Buffer&, ModelContext<T, Dim>&) const;             the initial state
//   void install(Integrator&, const ModelContext<T, Dim>&) const; the stages
//   TimeStepPart time_step(const ModelContext<T, Dim>&) const;   its part of Eq. 40/41
//   std::unique_ptr<MonitorPart<T, Dim>> monitor(const ModelContext<T, Dim>&) const;
//   static std::vector<std::string> monitor_quantities();         names, for stop rules
//   static std::vector<std::string> snapshot_fields();             names for output.fields
// prepare, start, install, time_step and monitor are member templates on <T, Dim> (and the
// buffer or integrator type), so physics needs no graph type: graph::Model instantiates them.

#include "biosph/kernels/parallel_for.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/physics/discretisation.hpp"
#include "biosph/physics/hydrostatic_field.hpp"
#include "biosph/physics/integrator_stages.hpp"
#include "biosph/physics/schema.hpp"

#include <algorithm>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <tuple>
#include <typeindex>
#include <utility>
#include <vector>

namespace biosph::physics {

/// What decides which modules a case runs, and what their checks may look at.
struct CaseShape {
  int dimension = 2;
  bool has_fluid = false, has_solid = false, has_walls = false;
  bool has_anchored_solid = false; ///< a biofilm geometry entry is anchored
  Domain domain;
  Resolution resolution;
  Forces forces;
  std::vector<std::string> sections; ///< the case file's plain tables ([nutrient], ...)
  std::vector<std::string> given;    ///< "section.key" of every key the file (or --set) gave

  bool has_section(const std::string& s) const {
    return std::find(sections.begin(), sections.end(), s) != sections.end();
  }
  bool gave(const std::string& key) const {
    return std::find(given.begin(), given.end(), key) != given.end();
  }
};

/// A module's part of the time-step rule (Eq. 40/41, physics/time_step.hpp): the model takes
/// the largest speeds, viscosity and diffusivity and the shortest h of the parts on one clock.
struct TimeStepPart {
  double h = 0;
  double sound_speed = 0;
  double kinematic_viscosity = 0;
  double diffusivity = 0;
  /// On the sub-cycled solid's clock (its substeps) rather than the step's.
  bool substeps = false;
};

/// A module's columns of the monitor CSV. Columns are "name [unit]"; a stop rule names a
/// quantity by its name. State that must survive a restart goes through save and restore.
template <kernels::Real T, int Dim>
class MonitorPart {
 public:
  virtual ~MonitorPart() = default;
  virtual std::vector<std::string> columns() const = 0;
  /// Appends this part's values for the state in buf at simulated time t.
  virtual void sample(const kernels::ParticleBuffer<T, Dim>& buf, double t,
                      std::vector<double>& row) = 0;
  virtual void save(std::map<std::string, double>&) const {}
  virtual void restore(const std::map<std::string, double>&) {}
};

/// The model as every module sees it while it is assembled. prepare() hooks run first, in
/// module order, and may state facts for the others (the interface module makes the fluid see
/// solids as walls); start() may add what the initial state gives (the hydrostatic field).
template <kernels::Real T, int Dim>
struct ModelContext {
  Discretisation<T, Dim> disc;
  kernels::GridSpec<T, Dim> grid;
  Domain domain;
  Forces forces;
  /// Gravity plus the driving force, its ramp, damping, the hydrostatic split and the share of
  /// a flux drive a solid takes: what BodyForce and the stages that need g use.
  BodyForce<T, Dim> body_force;
  /// The fluid's pressure at rest, from the particles at the start (with gravity and a fluid).
  std::optional<HydrostaticField<Dim>> hydrostatic;
  /// How a stage splits its work over threads (graph gives oneTBB chunks; serial by default).
  std::function<kernels::ParallelFor(std::size_t grain)> chunks = [](std::size_t) {
    return kernels::serial_for;
  };

  // Facts one module states for the others in prepare():
  bool advance_density = false;        ///< some module's particles carry a continuity density
  bool solids_are_walls = false;       ///< the fluid sees biofilm particles as moving walls
  bool solid_wall_acceleration = true; ///< Eq. 28 at an interface solid uses its a_s
  bool sub_cycle_solid = false;        ///< the solid takes its own, shorter steps
  double wall_rest_density = 0;        ///< wall particles were made with this density (0: none)

  /// The parameters of another module of the model (nullptr if the case does not run it).
  template <class M>
  const typename M::params_type* find() const {
    const auto it = params_.find(std::type_index(typeid(M)));
    return it == params_.end() ? nullptr : static_cast<const typename M::params_type*>(it->second);
  }
  template <class M>
  void publish(const M& module) {
    params_[std::type_index(typeid(M))] = &module.params;
  }

 private:
  std::map<std::type_index, const void*> params_;
};

/// Every module the build knows, each with whether the case runs it.
template <class... M>
class ModuleSet {
 public:
  /// A set that runs exactly the modules given, with their parameters (a library user's model:
  /// `physics::Modules::of(physics::FluidModule{fluid})`).
  template <class... X>
  static ModuleSet of(X... modules) {
    ModuleSet s;
    ((s.template get<X>() = std::move(modules), s.template set_enabled<X>(true)), ...);
    return s;
  }
  template <class X>
  X& get() {
    return std::get<X>(modules_);
  }
  template <class X>
  const X& get() const {
    return std::get<X>(modules_);
  }
  template <class X>
  bool enabled() const {
    return enabled_[index<X>()];
  }
  /// Decides which modules run from the case's shape (io does this once it has read the file).
  void enable_for(const CaseShape& shape) { enabled_ = {M::enabled(shape)...}; }
  template <class X>
  void set_enabled(bool on) {
    enabled_[index<X>()] = on;
  }
  /// f(module, enabled) for every module, in list order.
  template <class F>
  void for_each(F&& f) {
    std::size_t k = 0;
    std::apply([&](auto&... m) { ((f(m, enabled_[k++])), ...); }, modules_);
  }
  template <class F>
  void for_each(F&& f) const {
    std::size_t k = 0;
    std::apply([&](const auto&... m) { ((f(m, enabled_[k++])), ...); }, modules_);
  }

 private:
  template <class X>
  static constexpr std::size_t index() {
    constexpr bool match[] = {std::is_same_v<X, M>...};
    for (std::size_t k = 0; k < sizeof...(M); ++k)
      if (match[k])
        return k;
    return sizeof...(M);
  }
  std::tuple<M...> modules_;
  std::array<bool, sizeof...(M)> enabled_{};
};

} // namespace biosph::physics
