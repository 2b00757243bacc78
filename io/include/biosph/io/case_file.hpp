#pragma once
// Case files (TOML): the schema of docs/case-file.md read into a Case, every value checked
// before any work starts. The plain tables are read through the parameter tables of the
// physics modules and of the run (physics/schema.hpp): one row per key, the struct's
// initialiser its only default. A bad file gives a CaseError whose message names the file, the
// line and the key (and, for an unknown key, the nearest valid one).

#include "biosph/physics/modules.hpp"
#include "biosph/physics/monitor.hpp"
#include "biosph/physics/schema.hpp"

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace biosph::io {

/// A problem in a case file or an override, with "file:line: key: what" as its message.
class CaseError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class Precision { double_precision, single_precision };

/// [case]
struct CaseHeader {
  std::string name = "case"; ///< names the output files
  int dimension = 2;
  Precision precision = Precision::double_precision;
  static const physics::schema::Table<CaseHeader>& table();
};

/// [run]
struct RunParams {
  double end_time = 0;         ///< [s]
  double time_step_safety = 1; ///< factor on Eq. 40
  double skin = 0.1;           ///< re-sort distance, in dx
  std::uint64_t max_steps = 0; ///< 0: no limit
  static const physics::schema::Table<RunParams>& table();
};

/// [output]
struct OutputParams {
  std::string directory = "output";
  double every = 0; ///< snapshot interval [s]; 0: first and last only
  std::vector<std::string> fields{"velocity", "pressure", "density", "phase"};
  double monitor_every = 0;    ///< CSV monitor interval [s]; 0: every output
  double checkpoint_every = 0; ///< checkpoint interval [s]; 0: at the end and on SIGINT only
  static const physics::schema::Table<OutputParams>& table();
};

/// One geometry primitive (docs/case-file.md, [[geometry]]).
struct GeometryItem {
  enum class Type { box, half_ellipsoid, walls };
  std::string name; ///< optional: a phase refers to walls by it
  Type type = Type::box;
  kernels::Phase phase = kernels::Phase::fluid; ///< box, half_ellipsoid: fluid or biofilm
  bool anchored = false; ///< biofilm: the particles are held fixed (flag::prescribed)
  std::array<double, 3> centre{}, semi_axes{}; ///< half_ellipsoid: base centre, semi-axes
  int axis = 1;                                ///< half_ellipsoid: the axis it rises along
  std::array<double, 3> lower{}, upper{};
  std::array<double, 3> velocity{}; ///< initial (box) or wall (walls) velocity [m/s]
  int layers = 3;                   ///< walls: number of layers
  std::vector<std::string> sides;   ///< walls: "x-", "x+", "y-", "y+", "z-", "z+"
  int line = 0;                     ///< where it was defined
  /// Whether x lies inside this item's region (a biofilm body that a fluid box leaves out).
  bool contains(const std::array<double, 3>& x, int dim) const;
};

/// A probe (docs/case-file.md, [[probe]]): SPH-interpolated fields at fixed points, sampled
/// at an interval into <case>_probe_<name>.csv.
struct Probe {
  std::string name;
  std::vector<std::array<double, 3>> points; ///< a point list, or a line's sample points
  std::vector<physics::ProbeField> fields{physics::ProbeField::velocity,
                                          physics::ProbeField::pressure};
  double every = 0; ///< [s]; 0: at every monitor sample
  int line = 0;
};

/// One phase of a run (docs/case-file.md, [[phase]]): it starts when the previous one ends and
/// ends after `duration`, or when its stop rule holds, or at run.end_time.
struct RunPhase {
  std::string name;
  double duration = 0;       ///< [s]; 0: no time limit
  std::string stop_when;     ///< "" or "<quantity> < value", as written
  std::string stop_quantity; ///< a monitor quantity (its column's name), "" for none
  double stop_below = 0;
  double min_duration = 0; ///< [s]; the stop rule is not checked before the phase is this old
  double stop_hold = 0;    ///< [s]; the rule must hold at every monitor sample this long
  std::string walls;       ///< "" or the name of a walls geometry whose velocity is set
  std::array<double, 3> wall_velocity{};
  /// A flux drive (docs/case-file.md): while this phase runs, a uniform driving acceleration
  /// holds the fluid's volume flux along the periodic axis `flux_axis` at `flux`, relaxing
  /// errors over `flux_relaxation`. flux_relaxation 0: no drive.
  double flux = 0;            ///< [m^2/s in 2D, m^3/s in 3D]
  int flux_axis = 0;          ///< 0, 1, 2 for "x", "y", "z"
  double flux_relaxation = 0; ///< [s]
  bool has_flux() const { return flux_relaxation > 0; }
  int line = 0;
};

/// A run read from a case file, SI units throughout.
struct Case {
  std::string source; ///< the file it came from
  CaseHeader header;
  physics::Domain domain;
  physics::Resolution resolution;
  physics::Forces forces;
  RunParams run;
  OutputParams output;
  /// Every module's parameters, and which modules this case runs (physics/modules.hpp).
  physics::Modules modules;
  /// What the geometry makes and which keys the file gave (the modules' checks read it).
  physics::CaseShape shape;

  /// Geometry faces (box and wall faces, dome centres) on multiples of dx: loading moves each
  /// to the nearest one (docs/case-file.md, "The lattice"), and `notes` says which moved.
  std::vector<GeometryItem> geometry;
  std::vector<std::string> notes; ///< what loading changed in the file's values, for the user
  std::vector<Probe> probes;
  std::vector<RunPhase> phases;

  template <class M>
  const typename M::params_type& params() const {
    return modules.get<M>().params;
  }
  template <class M>
  bool runs() const {
    return modules.enabled<M>();
  }
  int dimension() const { return header.dimension; }

  /// Every resolved value as "key = value" lines, the defaults included (biosph check).
  std::string describe() const;
  /// describe() without what a restart may change (run.end_time, run.max_steps, output.*):
  /// a checkpoint continues only a case with the same fingerprint.
  std::string fingerprint() const;
  /// Whether a checkpoint whose fingerprint is `saved` may continue this case: "" if so, else
  /// the first differing key, as "checkpoint: '...', case: '...'". A key this build knows and
  /// `saved` lacks (a parameter added since the checkpoint was written) is passed over when
  /// this case leaves it at its default, the behaviour the older build had.
  std::string fingerprint_mismatch(const std::string& saved) const;
};

/// Reads and validates a case file. `overrides` are "key=value" strings (the command line's
/// --set), applied before validation; the value is TOML (`fluid.viscosity=2e-3`,
/// `case.name="x"`, `domain.periodic=[true,false]`).
Case load_case(const std::filesystem::path& file, const std::vector<std::string>& overrides = {});

/// The same from TOML text (tests); `name` stands in for the file name in messages.
Case parse_case(const std::string& text, const std::string& name,
                const std::vector<std::string>& overrides = {});

/// Every key the schema knows, "table.key" (docs/case-file.md lists them with units).
std::vector<std::string> schema_keys();

/// The key tables of docs/case-file.md, generated from the parameter tables: one Markdown table
/// per case section, between the doc's "<!-- keys: section -->" markers.
std::map<std::string, std::string> key_tables();

/// `doc` with the text between each "<!-- keys: section -->" line and the next "<!-- /keys -->"
/// line replaced by that section's key table. Throws std::invalid_argument on an unknown or
/// unclosed section and on a section of key_tables() that has no marker. docs/case-file.md is
/// a fixed point of it (tests/io), and `biosph keys --doc FILE` rewrites a file with it.
std::string with_key_tables(const std::string& doc);

/// Fields a snapshot can hold in a case that runs these modules.
std::vector<std::string> output_field_names(const physics::Modules& modules);
/// The monitor quantities a stop rule may name in such a case.
std::vector<std::string> monitor_quantity_names(const physics::Modules& modules);
/// Fields a probe can interpolate.
const std::vector<std::string>& probe_field_names();

} // namespace biosph::io
