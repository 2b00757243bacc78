#pragma once
// Case files (TOML): the schema of docs/case-file.md read into a Case, every value checked
// before any work starts. A bad file gives a CaseError whose message names the file, the line
// and the key (and, for an unknown key, the nearest valid one).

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

/// One geometry primitive (docs/case-file.md, [[geometry]]).
struct GeometryItem {
  std::string name;      ///< optional: a phase refers to walls by it
  std::string type;      ///< "box", "half_ellipsoid" (particles) or "walls" (dummy layers)
  std::string phase;     ///< box, half_ellipsoid: "fluid" or "biofilm"
  bool anchored = false; ///< biofilm: the particles are held fixed (flag::prescribed)
  std::array<double, 3> centre{}, semi_axes{}; ///< half_ellipsoid: base centre, semi-axes
  int axis = 1;                                ///< half_ellipsoid: the axis it rises along
  std::array<double, 3> lower{}, upper{};
  std::array<double, 3> velocity{}; ///< initial (box) or wall (walls) velocity [m/s]
  int layers = 3;                   ///< walls: number of layers
  std::vector<std::string> sides;   ///< walls: "x-", "x+", "y-", "y+", "z-", "z+"
  int line = 0;                     ///< where it was defined
};

/// A probe (docs/case-file.md, [[probe]]): SPH-interpolated fields at fixed points, sampled
/// at an interval into <case>_probe_<name>.csv.
struct Probe {
  std::string name;
  std::vector<std::array<double, 3>> points; ///< a point list, or a line's sample points
  std::vector<std::string> fields{"velocity", "pressure"};
  double every = 0; ///< [s]; 0: at every monitor sample
  int line = 0;
};

/// One phase of a run (docs/case-file.md, [[phase]]): it starts when the previous one ends and
/// ends after `duration`, or when its stop rule holds, or at run.end_time.
struct RunPhase {
  std::string name;
  double duration = 0;   ///< [s]; 0: no time limit
  std::string stop_when; ///< "" or "<kinetic_energy|max_speed> < value"
  std::string stop_quantity;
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
  std::string name = "case";
  int dimension = 2;
  std::string precision = "double"; ///< "double" or "float"

  std::array<double, 3> domain_lower{}, domain_upper{};
  std::array<bool, 3> periodic{};

  double dx = 0;
  double h_over_dx = 1.5;
  std::string kernel = "cubic_spline"; ///< or "wendland_c2"

  double fluid_density = 1000;         ///< rho0 [kg/m^3]
  double fluid_viscosity = 1.0e-3;     ///< dynamic mu [Pa s]
  double sound_speed = 0;              ///< c0 [m/s]; 0 = from max_speed and depth (MODEL.md sec. 6)
  double max_speed = 0;                ///< expected largest flow speed [m/s], for c0
  double depth = 0;                    ///< fluid depth [m], for c0
  std::string viscous_form = "morris"; ///< or "stress"
  /// "zero": the fluid starts at rho0 (p = 0); "hydrostatic": at the density of
  /// p = rho_f |g| (top - height), so a closed channel holds the mass of a column whose
  /// pressure is zero at its top (else its mean pressure stays zero: p = 0 at mid-depth).
  std::string initial_pressure = "zero";

  // [solid] (biofilm particles; MODEL.md sec. 6)
  double solid_density = 30; ///< mechanical rho_s [kg/m^3] (MODEL.md: the paper's 30)
  double youngs_modulus = 0; ///< E [Pa] (or from shear_modulus)
  double shear_modulus = 0;  ///< G [Pa] (or from youngs_modulus)
  double poisson_ratio = 0.3;
  double max_poisson_ratio = 0.45;
  std::string plane = "plane_strain"; ///< 2D: or "plane_stress"
  double av_alpha = 1, av_beta = 0;
  bool artificial_stress = true;
  double stress_epsilon = 0.3;
  int stress_exponent = 4;
  bool correct_gradient = true;
  /// "updated_lagrangian" (the paper's sums, in the current configuration) or
  /// "total_lagrangian" (the sums in the configuration the particles were made in, with an
  /// hourglass penalty of coefficient `hourglass`; docs/solid.md)
  std::string formulation = "updated_lagrangian";
  double hourglass = 0.1;
  /// the total-Lagrangian solid's own h / dx; 0: resolution.h_over_dx (docs/solid.md)
  double solid_h_over_dx = 0;
  /// "hydrostatic": each solid particle starts pre-stressed with the fluid's hydrostatic
  /// pressure at its position (MODEL.md sec. 6); "none": p_ref = 0.
  std::string reference_pressure = "hydrostatic";
  /// "plain": the stress divergence at particles with a fluid neighbour is the plain SPH sum;
  /// "corrected": corrected there too (only with reference_pressure = "none"; docs/fsi.md)
  std::string interface_divergence = "plain";
  bool viscous_coupling = true;       ///< the fluid's shear acts on the solid (MODEL.md sec. 7)
  bool interface_acceleration = true; ///< a_s in an interface solid's Eq. 28 (MODEL.md sec. 6)
  /// the solid takes steps of its own rule, several to each of the fluid's (docs/fsi.md,
  /// "Sub-cycling the solid"); needs a fluid and a solid
  bool sub_cycle_solid = false;
  bool has_fluid = false, has_solid = false; ///< which particle phases the geometry makes

  std::array<double, 3> gravity{};    ///< [m/s^2]
  std::array<double, 3> body_force{}; ///< driving acceleration [m/s^2]
  double ramp_time = 0;               ///< body force ramp [s]
  double damping = 0; ///< zeta [1/s]: -zeta v on fluid and biofilm (docs/case-file.md)
  /// The sums carry p - rho_f |g| (top - height) and the body force loses the weight that
  /// pressure carries (docs/fsi.md, "The hydrostatic split"); needs gravity and a fluid.
  bool hydrostatic_split = false;

  /// Geometry faces (box and wall faces, dome centres) on multiples of dx: loading moves each
  /// to the nearest one (docs/case-file.md, "The lattice"), and `notes` says which moved.
  std::vector<GeometryItem> geometry;
  std::vector<std::string> notes; ///< what loading changed in the file's values, for the user
  std::vector<Probe> probes;
  std::vector<RunPhase> phases;

  double end_time = 0;         ///< [s]
  double time_step_safety = 1; ///< factor on Eq. 40
  double skin = 0.1;           ///< re-sort distance, in dx
  std::uint64_t max_steps = 0; ///< 0: no limit

  std::string output_directory = "output";
  double output_every = 0; ///< snapshot interval [s]; 0: first and last only
  std::vector<std::string> output_fields{"velocity", "pressure", "density", "phase"};
  double monitor_every = 0;    ///< CSV monitor interval [s]; 0: every output
  double checkpoint_every = 0; ///< checkpoint interval [s]; 0: at the end and on SIGINT only

  /// Every resolved value as "key = value" lines, the defaults included (biosph check).
  std::string describe() const;
  /// describe() without what a restart may change (run.end_time, run.max_steps, output.*):
  /// a checkpoint continues only a case with the same fingerprint.
  std::string fingerprint() const;
  /// Whether a checkpoint whose fingerprint is `saved` may continue this case: "" if so, else
  /// the first differing lines, as "checkpoint: '...', case: '...'". A key this build knows
  /// and `saved` lacks (a parameter added since the checkpoint was written) is passed over
  /// when this case leaves it at its default, the behaviour the older build had.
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
const std::vector<std::string>& schema_keys();

/// Fields a snapshot can hold (names as in kernels::field).
const std::vector<std::string>& output_field_names();
/// Fields a probe can interpolate.
const std::vector<std::string>& probe_field_names();

} // namespace biosph::io
