// The case runner: particles from the case's geometry, the model of the modules the case runs
// (graph/model.hpp) on the velocity-Verlet integrator, and the run as its phases, each a
// graph::Loop whose callbacks write the monitor, the snapshots and the checkpoints.

#include "run_case.hpp"

#include "biosph/graph/model.hpp"
#include "biosph/graph/scheduler.hpp"
#include "biosph/io/checkpoint.hpp"
#include "biosph/io/particles.hpp"
#include "biosph/io/snapshot.hpp"
#include "biosph/physics/flux_drive.hpp"
#include "biosph/physics/geometry.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

namespace biosph::tools {

namespace {

namespace fld = physics::field;
using Ids = std::map<std::string, std::pair<std::size_t, std::size_t>>; // named geometry -> ids

template <int Dim>
physics::Sides<Dim> sides_of(const io::GeometryItem& g) {
  physics::Sides<Dim> s;
  for (const auto& side : g.sides)
    (side[1] == '-' ? s.lower : s.upper)[side[0] - 'x'] = true;
  return s;
}

/// The particles of the case's geometry, in its order; ids are insertion order.
template <class T, int Dim>
physics::ParticleSet<T, Dim> make_particles(const io::Case& c, Ids& ids) {
  physics::ParticleSet<T, Dim> set;
  const double dx = c.resolution.dx;
  const double rho_f = c.params<physics::FluidModule>().rho0;
  const double rho_s = c.params<physics::SolidModule>().rho0;
  std::vector<const io::GeometryItem*> solids_so_far;
  auto inside = [&](const io::GeometryItem& g, const std::array<T, Dim>& x) {
    std::array<double, 3> p{};
    for (int a = 0; a < Dim; ++a)
      p[a] = double(x[a]);
    return g.contains(p, Dim);
  };
  for (const auto& g : c.geometry) {
    std::array<T, Dim> lo, hi, v, centre, semi;
    for (int a = 0; a < Dim; ++a) {
      lo[a] = T(g.lower[a]);
      hi[a] = T(g.upper[a]);
      v[a] = T(g.velocity[a]);
      centre[a] = T(g.centre[a]);
      semi[a] = T(g.semi_axes[a]);
    }
    const std::size_t first = set.size();
    const bool solid =
        g.type != io::GeometryItem::Type::walls && g.phase == kernels::Phase::biofilm;
    const T rho = T(solid ? rho_s : rho_f);
    const std::uint8_t flags = g.anchored ? kernels::flag::prescribed : 0;
    if (g.type == io::GeometryItem::Type::box)
      set.add_box(lo, hi, T(dx), g.phase, rho, v, flags);
    else if (g.type == io::GeometryItem::Type::half_ellipsoid)
      set.add_half_ellipsoid(centre, semi, g.axis, T(dx), g.phase, rho, v, flags);
    else
      set.add_walls(lo, hi, T(dx), g.layers, sides_of<Dim>(g), T(rho_f), v);
    if (solid) {
      // an earlier fluid or wall entry would put particles inside this body
      if (const std::size_t hits =
              set.count_if([&](const std::array<T, Dim>& x) { return inside(g, x); }, 0, first);
          hits > 0)
        throw io::CaseError("geometry[" + std::to_string(&g - c.geometry.data()) + "] (biofilm" +
                            (g.name.empty() ? "" : " \"" + g.name + "\"") + ") overlaps " +
                            std::to_string(hits) +
                            " particles of an earlier entry: list biofilm bodies before the "
                            "fluid and walls around them (docs/case-file.md)");
      solids_so_far.push_back(&g);
    } else { // fluid and walls fill their region except where an earlier biofilm body lies
      set.remove_if(
          [&](const std::array<T, Dim>& x) {
            return std::any_of(solids_so_far.begin(), solids_so_far.end(),
                               [&](const io::GeometryItem* b) { return inside(*b, x); });
          },
          first);
    }
    if (!g.name.empty())
      ids[g.name] = {first, set.size()};
  }
  return set;
}

/// A case's particles, model and integrator, ready to step (after initialise() or a resume).
template <class T, int Dim>
struct Simulation {
  graph::Model<T, Dim> model;
  kernels::ParticleBuffer<T, Dim> buf;
  kernels::CellList<T, Dim> cells;
  std::unique_ptr<graph::VelocityVerlet<T, Dim>> vv;
  Ids ids;
  physics::TimeStepRule rule, solid_rule;

  explicit Simulation(const io::Case& c)
      : model({c.resolution, c.domain, c.forces, c.run.skin}, c.modules)
      , cells(model.ctx().grid) {
    make_particles<T, Dim>(c, ids).write(buf);
    model.start(buf);
    vv = std::make_unique<graph::VelocityVerlet<T, Dim>>(buf, cells, model.integrator_settings());
    model.install(*vv);
    rule = model.time_step_rule(c.run.time_step_safety);
    solid_rule = model.solid_time_step_rule(c.run.time_step_safety);
  }
  /// One step of dt; a sub-cycled solid takes as many of its own as its rule needs.
  void step(double dt) {
    vv->step(dt, model.sub_cycles() ? model.substeps(dt, vv->suggest_dt(solid_rule)) : 1);
  }
};

std::string seconds_text(double s) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(s < 10 ? 1 : 0) << s << " s";
  return o.str();
}

/// One run of a case: its outputs, its phases as loops, its checkpoint.
template <class T, int Dim>
class Run {
 public:
  Run(const io::Case& c, const RunOptions& opt)
      : c_(c)
      , opt_(opt)
      , sim_(c)
      , vv_(*sim_.vv)
      , monitor_parts_(sim_.model.monitor(sim_.buf))
      , start_(std::chrono::steady_clock::now()) {
    out_every_ = c.output.every > 0 ? c.output.every : c.run.end_time;
    mon_every_ = c.output.monitor_every > 0 ? c.output.monitor_every : out_every_;
    const auto flux_phase = std::find_if(c.phases.begin(), c.phases.end(),
                                         [](const io::RunPhase& p) { return p.has_flux(); });
    if (flux_phase != c.phases.end())
      flux_meter_.emplace(drive_params(*flux_phase));
    header_ = monitor_header();
    print_notes();
  }

  RunSummary execute() {
    if (!opt_.resume.empty())
      resume();
    else
      vv_.initialise();
    open_outputs();
    if (opt_.resume.empty()) {
      if (!c_.phases.empty())
        start_phase();
      snapshot();
      write_monitor();
      sample_probes(true);
    }
    first_step_ = vv_.steps();
    first_time_ = vv_.time();
    const bool phases_done_at_start = !c_.phases.empty() && phase_index_ >= c_.phases.size();
    if (!phases_done_at_start)
      run_phases();
    return finish();
  }

 private:
  // --- setup -----------------------------------------------------------------------------------

  void print_notes() const {
    if (!opt_.progress)
      return;
    for (const auto& n : c_.notes)
      *opt_.progress << "note: " << n << "\n";
    c_.modules.for_each([&](const auto& m, bool on) {
      if constexpr (requires { m.warnings(c_.shape); })
        if (on)
          for (const auto& w : m.warnings(c_.shape))
            *opt_.progress << "warning: " << w << "\n";
    });
  }

  physics::FluxDriveParams drive_params(const io::RunPhase& ph) const {
    physics::FluxDriveParams p;
    p.axis = ph.flux_axis;
    p.flux = ph.flux;
    p.relaxation = ph.flux_relaxation;
    p.length = c_.domain.length(p.axis);
    p.rho0 = c_.params<physics::FluidModule>().rho0;
    p.validate(Dim);
    return p;
  }
  void make_drive(double applied) {
    drive_.reset();
    if (phase_index_ < c_.phases.size() && c_.phases[phase_index_].has_flux())
      drive_.emplace(drive_params(c_.phases[phase_index_]), applied);
  }

  std::vector<std::string> monitor_header() const {
    std::vector<std::string> h{"time [s]", "step", "dt [s]"};
    for (const auto& p : monitor_parts_)
      for (const auto& col : p->columns())
        h.push_back(col);
    if (flux_meter_) {
      const char axis = char('x' + flux_meter_->params().axis);
      h.push_back(std::string("fluid_flux_") + axis + (Dim == 2 ? " [m^2/s]" : " [m^3/s]"));
      h.push_back(std::string("drive_") + axis + " [m/s^2]");
    }
    return h;
  }
  /// The monitor column a stop rule reads: its quantity is a column's name before " [".
  std::size_t column_of(const std::string& quantity) const {
    for (std::size_t k = 0; k < header_.size(); ++k)
      if (header_[k].substr(0, header_[k].find(" [")) == quantity)
        return k;
    throw std::logic_error("stop rule: the monitor has no column '" + quantity + "'");
  }

  void open_outputs() {
    series_.emplace(opt_.output, c_.header.name, c_.describe());
    if (snapshots_before_ > 0)
      series_->adopt(std::size_t(snapshots_before_), fields_now());
    monitor_path_ = opt_.output / (c_.header.name + "_monitor.csv");
    const bool append = !opt_.resume.empty() && std::filesystem::exists(monitor_path_);
    monitor_.open(monitor_path_, append ? std::ios::app : std::ios::trunc);
    if (!monitor_)
      throw io::OutputError(monitor_path_.string() + ": cannot open for writing");
    if (!append) {
      for (std::size_t k = 0; k < header_.size(); ++k)
        monitor_ << (k ? "," : "") << header_[k];
      monitor_ << "\n";
    }
    monitor_.precision(17);
    for (const auto& p : c_.probes) {
      const auto path = opt_.output / (c_.header.name + "_probe_" + p.name + ".csv");
      const bool app = !opt_.resume.empty() && std::filesystem::exists(path);
      probes_.push_back({&p, std::ofstream(path, app ? std::ios::app : std::ios::trunc),
                         p.every > 0 ? p.every : mon_every_, path});
      auto& csv = probes_.back().csv;
      if (!csv)
        throw io::OutputError(path.string() + ": cannot open for writing");
      csv.precision(17);
      if (!app)
        csv << probe_header(p) << "\n";
      if (!probe_next_.count(p.name))
        probe_next_[p.name] = vv_.time();
    }
  }
  static std::string probe_header(const io::Probe& p) {
    std::string h = "time [s],point,x [m],y [m]";
    if (Dim == 3)
      h += ",z [m]";
    for (const auto f : p.fields) {
      if (f == physics::ProbeField::velocity)
        for (int d = 0; d < Dim; ++d)
          h += std::string(",velocity_") + "xyz"[d] + " [m/s]";
      else
        h += f == physics::ProbeField::pressure ? ",pressure [Pa]" : ",density [kg/m^3]";
    }
    return h + ",shepard_sum [1]";
  }

  // --- outputs ---------------------------------------------------------------------------------

  std::vector<io::SnapshotField> fields_now() const {
    return io::snapshot_fields(sim_.buf, c_.output.fields,
                               sim_.model.pressure_reference(vv_.time()));
  }
  void snapshot() {
    series_->write(vv_.time(), vv_.steps(), sim_.buf.size(), fields_now());
    last_snapshot_ = vv_.time();
    snapshots_before_ = series_->count();
  }
  void write_monitor() {
    std::vector<double> row{vv_.time(), double(vv_.steps()), last_dt_};
    for (auto& p : monitor_parts_)
      p->sample(sim_.buf, vv_.time(), row);
    if (flux_meter_) {
      row.push_back(flux_meter_->flux(sim_.buf));
      row.push_back(vv_.drive()[std::size_t(flux_meter_->params().axis)]);
    }
    monitor_ << vv_.time() << "," << vv_.steps();
    for (std::size_t k = 2; k < row.size(); ++k)
      monitor_ << "," << row[k];
    monitor_ << "\n";
    monitor_.flush();
    if (!monitor_)
      throw io::OutputError(monitor_path_.string() + ": write failed (is the disk full?)");
    last_monitor_ = vv_.time();
    check_stop_rule(row);
  }
  // A phase's stop rule, at a monitor sample. A body at rest when the phase starts (the plate
  // has just begun to move) would meet a "< X" rule at once; min_duration holds the rule back.
  // stop_hold: the rule must hold at every sample from holding_since on, for that long (a
  // quantity with noise on it dips below the bound now and then before it stays there).
  void check_stop_rule(const std::vector<double>& row) {
    if (c_.phases.empty() || phase_index_ >= c_.phases.size())
      return;
    const auto& ph = c_.phases[phase_index_];
    if (ph.stop_quantity.empty() || vv_.time() <= phase_start_ + ph.min_duration)
      return;
    if (!(row[column_of(ph.stop_quantity)] < ph.stop_below)) {
      holding_since_ = -1;
      return;
    }
    if (holding_since_ < 0)
      holding_since_ = vv_.time();
    if (vv_.time() >= holding_since_ + ph.stop_hold * (1 - 1e-12))
      stop_rule_held_ = true;
  }
  // force: sample now (the first and the last state), unless already sampled at this time
  void sample_probes(bool force) {
    const auto w = sim_.model.ctx().disc.kernel();
    for (auto& po : probes_) {
      double& next = probe_next_[po.probe->name];
      const auto last = probe_last_.find(po.probe->name);
      if (force && last != probe_last_.end() && last->second >= vv_.time())
        continue;
      if (!force && vv_.time() < next * (1 - 1e-12))
        continue;
      probe_last_[po.probe->name] = vv_.time();
      while (next <= vv_.time() * (1 + 1e-12))
        next += po.every;
      for (std::size_t i = 0; i < po.probe->points.size(); ++i) {
        const auto& x = po.probe->points[i];
        const auto v = physics::probe(sim_.buf, w, c_.domain, x, po.probe->fields,
                                      sim_.model.pressure_reference(vv_.time()));
        po.csv << vv_.time() << "," << i;
        for (int a = 0; a < Dim; ++a)
          po.csv << "," << x[a];
        for (std::size_t k = 1; k < v.size(); ++k)
          po.csv << "," << v[k];
        po.csv << "," << v[0] << "\n";
      }
      po.csv.flush();
      if (!po.csv)
        throw io::OutputError(po.path.string() + ": write failed (is the disk full?)");
    }
  }

  // --- checkpoints -----------------------------------------------------------------------------

  std::string precision() const { return std::is_same_v<T, float> ? "float" : "double"; }
  std::filesystem::path checkpoint_path() const {
    return opt_.output / (c_.header.name + "_checkpoint.h5");
  }
  void save_checkpoint() {
    io::Checkpoint k;
    k.text["case"] = c_.fingerprint();
    k.text["precision"] = precision();
    k.text["biosph_version"] = BIOSPH_VERSION;
    k.counts["dimension"] = Dim;
    k.counts["particles"] = sim_.buf.size();
    const auto st = vv_.state();
    k.reals["time"] = st.time;
    k.reals["moved"] = st.moved;
    k.counts["steps"] = st.steps;
    k.counts["steps_since_rebuild"] = st.steps_since_rebuild;
    k.counts["rebuilds"] = st.rebuilds;
    for (const auto& [name, t] : schedule_)
      k.reals["next_" + name] = t;
    k.reals["last_dt"] = last_dt_;
    k.counts["snapshots"] = snapshots_before_;
    for (const auto& [name, t] : probe_next_)
      k.reals["next_probe." + name] = t;
    k.counts["phase"] = phase_index_;
    k.reals["phase_start"] = phase_start_;
    k.reals["holding_since"] = holding_since_;
    std::map<std::string, double> parts;
    for (const auto& p : monitor_parts_)
      p->save(parts);
    k.reals.insert(parts.begin(), parts.end());
    if (drive_)
      k.reals["flux_drive"] = drive_->applied();
    io::pack_particles(sim_.buf, k);
    const auto& keys = sim_.cells.sorted_keys();
    io::CheckpointArray a{"cell_keys", io::ArrayType::u64, {}};
    a.bytes.resize(keys.size() * sizeof(std::uint64_t));
    std::memcpy(a.bytes.data(), keys.data(), a.bytes.size());
    k.arrays.push_back(std::move(a));
    io::write_checkpoint(checkpoint_path(), k);
  }

  void resume() {
    const auto k = io::read_checkpoint(opt_.resume);
    auto refuse = [&](const std::string& why) {
      throw io::CheckpointError(opt_.resume.string() + ": cannot continue this case: " + why);
    };
    if (k.string("precision") != precision())
      refuse("it was written in " + k.string("precision") + ", the case runs in " + precision());
    if (k.count("dimension") != Dim)
      refuse("it is " + std::to_string(k.count("dimension")) + "D, the case is " +
             std::to_string(Dim) + "D");
    if (k.string("biosph_version") != BIOSPH_VERSION)
      refuse("it was written by biosph " + k.string("biosph_version") + ", this is " +
             BIOSPH_VERSION);
    // names the first differing line, so the user sees which parameter changed
    if (const auto why = c_.fingerprint_mismatch(k.string("case")); !why.empty())
      refuse("the case differs (" + why +
             "); only run.end_time, run.max_steps and output.* may change");
    if (k.count("particles") != sim_.buf.size())
      refuse("it holds " + std::to_string(k.count("particles")) + " particles, the case " +
             std::to_string(sim_.buf.size()));
    // A checkpoint written before the solid could be sub-cycled (2026-12-21) has no
    // interface_acceleration; nothing wrote it in those runs, so it goes on as zeros.
    io::unpack_particles(k, sim_.buf, {fld::InterfaceAcceleration::name});
    restore_cells(k, refuse);
    schedule_.clear();
    for (const auto& [real, value] : k.reals)
      if (real.rfind("next_", 0) == 0 && real.rfind("next_probe.", 0) != 0)
        schedule_[real.substr(5)] = value;
    last_dt_ = k.real("last_dt");
    snapshots_before_ = k.count("snapshots");
    for (const auto& p : c_.probes)
      if (k.reals.count("next_probe." + p.name))
        probe_next_[p.name] = k.real("next_probe." + p.name);
    phase_index_ = std::size_t(k.count("phase"));
    phase_start_ = k.real("phase_start");
    if (k.reals.count("holding_since"))
      holding_since_ = k.real("holding_since");
    for (auto& p : monitor_parts_)
      p->restore(k.reals);
    make_drive(k.reals.count("flux_drive") ? k.real("flux_drive") : 0.0);
    last_snapshot_ = last_monitor_ = vv_.time(); // the run that wrote it wrote both then
  }
  template <class Refuse>
  void restore_cells(const io::Checkpoint& k, Refuse&& refuse) {
    const auto& keys = k.array("cell_keys");
    std::vector<std::uint64_t> sorted(keys.count());
    std::memcpy(sorted.data(), keys.bytes.data(), keys.bytes.size());
    if (sorted.size() != sim_.buf.size())
      refuse("its cell keys do not match its particles");
    typename graph::VelocityVerlet<T, Dim>::State st;
    st.time = k.real("time");
    st.moved = k.real("moved");
    st.steps = k.count("steps");
    st.steps_since_rebuild = k.count("steps_since_rebuild");
    st.rebuilds = k.count("rebuilds");
    if (k.format == io::checkpoint_format) {
      sim_.cells.restore(std::move(sorted), sim_.buf.generation());
    } else {
      // keys of an older layout: sort afresh, as a rebuild between steps would
      sim_.cells.rebuild(sim_.buf, graph::parallel_chunks());
      st.moved = 0;
      st.steps_since_rebuild = 0;
      ++st.rebuilds;
      if (opt_.progress)
        *opt_.progress << "warning: " << opt_.resume.string() << " is of checkpoint format "
                       << k.format << " (this build writes " << io::checkpoint_format
                       << "): its particles are sorted afresh, so the run goes on equal to "
                          "round-off, not bit for bit\n";
    }
    vv_.resume(st);
  }

  // --- phases ----------------------------------------------------------------------------------

  // [[phase]]: each sets its walls' velocity when it starts; it ends after its duration, when
  // its stop rule holds at a monitor sample, or at run.end_time. No phases: one phase.
  void start_phase() {
    const auto& ph = c_.phases[phase_index_];
    phase_start_ = vv_.time();
    holding_since_ = -1;
    // the accelerations of the last step hold the drive it ran with (none, or the last phase's)
    make_drive(ph.has_flux() ? vv_.drive()[std::size_t(ph.flux_axis)] : 0.0);
    if (!ph.walls.empty()) {
      const auto [first, last] = sim_.ids.at(ph.walls);
      const auto id = sim_.buf.template span<fld::Id>();
      for (std::size_t i = 0; i < sim_.buf.size(); ++i)
        if (id[i] >= first && id[i] < last)
          for (int d = 0; d < Dim; ++d) {
            sim_.buf.template span<fld::Velocity>(d)[i] = T(ph.wall_velocity[d]);
            sim_.buf.template span<fld::MirrorVelocity>(d)[i] = T(ph.wall_velocity[d]);
          }
    }
    if (opt_.progress)
      *opt_.progress << (vv_.time() > 0 ? "\n" : "") << "  phase \"" << ph.name
                     << "\" starts at t = " << vv_.time() << " s\n";
  }
  double phase_end_time() const {
    if (c_.phases.empty() || c_.phases[phase_index_].duration <= 0)
      return c_.run.end_time;
    return std::min(c_.run.end_time, phase_start_ + c_.phases[phase_index_].duration);
  }
  // Whether the phase running now is over at this step: its stop rule held, or its time is up
  // before the run's.
  bool phase_over() const {
    if (c_.phases.empty())
      return false;
    const double end = phase_end_time();
    return stop_rule_held_ || (vv_.time() >= end * (1 - 1e-12) && end < c_.run.end_time);
  }

  // One loop per phase; the callbacks' schedule carries over from one to the next. A checkpoint
  // due when a phase ends waits for the next phase to start, so that it holds the new phase.
  void run_phases() {
    while (true) {
      graph::StopRule rule;
      rule.end_time = phase_end_time();
      if (c_.run.max_steps > 0)
        rule.max_steps = c_.run.max_steps;
      rule.predicate = [&](const graph::LoopState&) { return interrupted() || stop_rule_held_; };
      graph::Loop loop(
          c_.phases.empty() ? "run" : c_.phases[phase_index_].name,
          [&](graph::LoopState& st, double) { return step(st.target); }, rule);
      loop.clock([&] { return vv_.time(); });
      loop.every_time(
          mon_every_, [&](const graph::LoopState&) { write_monitor(); }, "monitor");
      loop.every_time(
          out_every_, [&](const graph::LoopState&) { snapshot(); }, "output");
      bool checkpoint_due = false;
      if (c_.output.checkpoint_every > 0)
        loop.every_time(
            c_.output.checkpoint_every,
            [&](const graph::LoopState&) {
              schedule_ = loop.schedule();
              if (phase_over())
                checkpoint_due = true;
              else
                save_checkpoint();
            },
            "checkpoint");
      loop.run({vv_.time(), vv_.steps()}, schedule_);
      schedule_ = loop.schedule();
      const bool next_phase = phase_over() && !interrupted();
      stop_rule_held_ = false;
      if (next_phase && ++phase_index_ < c_.phases.size())
        start_phase();
      if (checkpoint_due)
        save_checkpoint();
      if (!next_phase || phase_index_ >= c_.phases.size())
        return;
    }
  }
  bool interrupted() const { return opt_.interrupt && opt_.interrupt->load(); }

  // A step of the rule's size, or shorter to land on `target`. The monitor reports the rule's
  // step (Eq. 40), not the shortened last step before an output time.
  double step(double target) {
    last_dt_ = vv_.suggest_dt(sim_.rule);
    double dt = last_dt_;
    if (vv_.time() + dt > target)
      dt = target - vv_.time();
    vv_.set_drive(drive_ ? drive_->update(sim_.buf) : std::array<double, 3>{});
    sim_.step(dt);
    sample_probes(false);
    progress();
    return dt;
  }
  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }
  void progress() {
    if (!opt_.progress || elapsed() <= next_progress_)
      return;
    next_progress_ = elapsed() + 1.0;
    const double t = vv_.time();
    const double rate = double(vv_.steps() - first_step_) / elapsed();
    const double speed = (t - first_time_) / elapsed(); // simulated s per wall s
    const double eta = speed > 0 ? (c_.run.end_time - t) / speed : 0;
    *opt_.progress << "\r  t = " << std::setprecision(4) << t << " / " << c_.run.end_time
                   << " s, step " << vv_.steps() << ", " << std::setprecision(3) << rate
                   << " steps/s, ETA " << seconds_text(eta) << "    " << std::flush;
  }

  // The last state is always written (end time, step limit or interrupt), and a checkpoint: a
  // run can always continue.
  RunSummary finish() {
    if (opt_.progress && elapsed() > 1.0)
      *opt_.progress << "\n";
    if (last_snapshot_ < vv_.time())
      snapshot();
    if (last_monitor_ < vv_.time())
      write_monitor();
    if (vv_.time() > first_time_)
      sample_probes(true);
    save_checkpoint();
    RunSummary r;
    r.particles = sim_.buf.size();
    r.interrupted = interrupted();
    r.simulated_time = vv_.time();
    r.steps = vv_.steps() - first_step_;
    r.checkpoint = checkpoint_path();
    r.wall_seconds = elapsed();
    r.snapshots = series_->count();
    r.xdmf = series_->xdmf_path();
    r.monitor = monitor_path_;
    return r;
  }

  struct ProbeOutput {
    const io::Probe* probe;
    std::ofstream csv;
    double every;
    std::filesystem::path path;
  };

  const io::Case& c_;
  RunOptions opt_;
  Simulation<T, Dim> sim_;
  graph::VelocityVerlet<T, Dim>& vv_;
  std::vector<std::unique_ptr<physics::MonitorPart<T, Dim>>> monitor_parts_;
  std::vector<std::string> header_;
  std::chrono::steady_clock::time_point start_;
  double out_every_ = 0, mon_every_ = 0;
  graph::Loop::Schedule schedule_; // next monitor, output and checkpoint times
  double last_dt_ = 0, last_snapshot_ = -1, last_monitor_ = -1;
  double holding_since_ = -1; // since when the phase's stop rule holds (-1: it does not)
  bool stop_rule_held_ = false;
  std::uint64_t snapshots_before_ = 0;
  std::size_t phase_index_ = 0; // the [[phase]] running now
  double phase_start_ = 0;
  std::optional<physics::FluxDrive> drive_, flux_meter_; // the phase's drive; the monitor's
  std::optional<io::SnapshotSeries> series_;
  std::filesystem::path monitor_path_;
  std::ofstream monitor_;
  std::vector<ProbeOutput> probes_;
  std::map<std::string, double> probe_next_, probe_last_; // per probe: next and last sample
  std::uint64_t first_step_ = 0;
  double first_time_ = 0, next_progress_ = 1.0;
};

template <class T, int Dim>
RunSummary run(const io::Case& c, const RunOptions& opt) {
  std::unique_ptr<graph::ThreadLimit> limit;
  if (opt.threads > 0)
    limit = std::make_unique<graph::ThreadLimit>(opt.threads);
  return Run<T, Dim>(c, opt).execute();
}

// The cost of a case, measured: a few steps of the case itself on this machine, after a first
// one that warms the caches and builds the graphs.
template <class T, int Dim>
CaseEstimate estimate(const io::Case& c, int threads) {
  std::unique_ptr<graph::ThreadLimit> limit;
  if (threads > 0)
    limit = std::make_unique<graph::ThreadLimit>(threads);
  Simulation<T, Dim> sim(c);
  CaseEstimate e;
  for (std::size_t i = 0; i < sim.buf.size(); ++i) {
    const auto p = kernels::Phase(sim.buf.template span<fld::PhaseTag>()[i]);
    (p == kernels::Phase::fluid ? e.fluid : p == kernels::Phase::wall ? e.walls : e.biofilm) += 1;
  }
  e.sound_speed = sim.rule.sound_speed;
  sim.vv->initialise();
  e.dt = sim.vv->suggest_dt(sim.rule);
  e.steps = std::ceil(c.run.end_time / e.dt);
  if (sim.model.sub_cycles())
    e.solid_substeps = sim.model.substeps(e.dt, sim.vv->suggest_dt(sim.solid_rule));
  e.memory_bytes = double(sim.buf.size() * sim.buf.bytes_per_particle());
  sim.step(e.dt);
  const auto t0 = std::chrono::steady_clock::now();
  int timed = 0;
  double seconds = 0;
  while (timed < 20 && (timed < 3 || seconds < 0.5)) {
    sim.step(sim.vv->suggest_dt(sim.rule));
    ++timed;
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  e.timed_steps = timed;
  e.seconds_per_step = seconds / timed;
  e.seconds = e.steps * e.seconds_per_step;
  return e;
}

} // namespace

RunSummary run_case(const io::Case& c, const RunOptions& options) {
  const bool single = c.header.precision == io::Precision::single_precision;
  if (c.dimension() == 3)
    return single ? run<float, 3>(c, options) : run<double, 3>(c, options);
  return single ? run<float, 2>(c, options) : run<double, 2>(c, options);
}

CaseEstimate estimate_case(const io::Case& c, int threads) {
  const bool single = c.header.precision == io::Precision::single_precision;
  if (c.dimension() == 3)
    return single ? estimate<float, 3>(c, threads) : estimate<double, 3>(c, threads);
  return single ? estimate<float, 2>(c, threads) : estimate<double, 2>(c, threads);
}

} // namespace biosph::tools
