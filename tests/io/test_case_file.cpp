// Case files and snapshots (label io): the schema read back key by key, every broken case file
// under tests/io/broken refused with its expected message, overrides, and HDF5 snapshots read
// back through the HDF5 C API with their XDMF index.

#include "biosph/io/case_file.hpp"
#include "biosph/io/snapshot.hpp"

#include <doctest/doctest.h>
#include <hdf5.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

using namespace biosph;

namespace {

const char* full_case = R"(
[case]
name = "every_key"
dimension = 3
precision = "float"

[domain]
lower = [-1.0, -2.0, -3.0]
upper = [1.0, 2.0, 3.0]
periodic = [true, false, true]

[resolution]
dx = 0.125
h_over_dx = 1.3
kernel = "wendland_c2"

[fluid]
density = 998.0
viscosity = 2.5e-3
sound_speed = 12.5
max_speed = 0.25
depth = 0.5
tait_exponent = 1.4
viscous_form = "stress"
initial_pressure = "hydrostatic"

[solid]
density = 1100.0
youngs_modulus = 5.0e4
poisson_ratio = 0.45
max_poisson_ratio = 0.4
plane = "plane_stress"
alpha = 0.5
beta = 0.25
artificial_stress = false
stress_epsilon = 0.2
stress_exponent = 3
correct_gradient = false
formulation = "total_lagrangian"
hourglass = 0.05
h_over_dx = 1.2
reference_pressure = "none"
interface_divergence = "corrected"
viscous_coupling = false
interface_acceleration = false
sub_cycle = false

[forces]
gravity = [0.0, -9.81, 0.5]
body_force = [2e-4, 0.0, 0.0]
ramp_time = 0.75
damping = 40.0
hydrostatic_split = true

[[geometry]]
type = "box"
phase = "fluid"
lower = [-0.5, -0.5, -0.5]
upper = [0.5, 0.5, 0.5]
velocity = [0.1, 0.2, 0.3]

[[geometry]]
name = "plates"
type = "walls"
lower = [-0.5, -0.5, -0.5]
upper = [0.5, 0.5, 0.5]
layers = 4
sides = ["y-", "y+"]
velocity = [0.01, 0.0, 0.0]

[[probe]]
name = "centre"
points = [[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]
fields = ["pressure"]
every = 0.02

[[probe]]
name = "line"
from = [0.0, -0.5, 0.0]
to = [0.0, 0.5, 0.0]
count = 5

[[phase]]
name = "settle"
duration = 1.0
stop_when = "kinetic_energy < 1e-6"
stop_hold = 0.125
min_duration = 0.25

[[phase]]
name = "shear"
walls = "plates"
wall_velocity = [0.5, 0.0, 0.0]
flux = 2.5e-4
flux_axis = "z"
flux_relaxation = 0.05

[run]
end_time = 3.5
time_step_safety = 0.5
skin = 0.2
max_steps = 1234

[output]
directory = "somewhere"
every = 0.05
fields = ["velocity", "id"]
monitor_every = 0.01
checkpoint_every = 0.5
)";

// A biofilm case: the solid keys full_case cannot hold (a shear modulus instead of E) and the
// half-ellipsoid primitive.
const char* solid_case = R"(
[case]
dimension = 2

[domain]
lower = [-1.0, 0.0]
upper = [1.0, 1.0]

[resolution]
dx = 0.05

[solid]
shear_modulus = 1.0
poisson_ratio = 0.5

[nutrient]
diffusivity = 2e-9
max_uptake_rate = 5e-5
half_saturation = 1e-3
bulk_concentration = 2e-3
yield = 0.5
biomass = 25.0
solver = "pseudo_time"
tolerance = 1e-7
max_iterations = 5000
surface = "alpha_shape"
alpha = 2.0

[[geometry]]
type = "half_ellipsoid"
phase = "biofilm"
anchored = true
centre = [0.0, 0.0]
semi_axes = [0.5, 0.25]
axis = "y"

[run]
end_time = 1.0
)";

std::filesystem::path temp_dir(const std::string& name) {
  const auto d = std::filesystem::temp_directory_path() / ("biosph-test-" + name);
  std::filesystem::remove_all(d);
  return d;
}

} // namespace

TEST_CASE("case file: every documented key is read into its value") {
  const auto c = io::parse_case(full_case, "full.toml");
  const auto& fluid = c.params<physics::FluidModule>();
  const auto& solid = c.params<physics::SolidModule>();
  const auto& iface = c.params<physics::InterfaceModule>();
  CHECK(c.header.name == "every_key");
  CHECK(c.dimension() == 3);
  CHECK(c.header.precision == io::Precision::single_precision);
  CHECK(c.domain.lower == std::array<double, 3>{-1, -2, -3});
  CHECK(c.domain.upper == std::array<double, 3>{1, 2, 3});
  CHECK(c.domain.periodic == std::array<bool, 3>{true, false, true});
  CHECK(c.resolution.dx == 0.125);
  CHECK(c.resolution.h_over_dx == 1.3);
  CHECK(c.resolution.kernel == kernels::KernelShape::wendland_c2);
  CHECK(fluid.rho0 == 998);
  CHECK(fluid.dynamic_viscosity == 2.5e-3);
  CHECK(fluid.sound_speed == 12.5);
  CHECK(fluid.max_speed == 0.25);
  CHECK(fluid.depth == 0.5);
  CHECK(fluid.gamma == 1.4);
  CHECK(fluid.viscous_form == physics::ViscousForm::stress);
  CHECK(c.forces.gravity == std::array<double, 3>{0, -9.81, 0.5});
  CHECK(c.forces.body_force == std::array<double, 3>{2e-4, 0, 0});
  CHECK(c.forces.ramp_time == 0.75);
  CHECK(c.forces.hydrostatic_split);
  REQUIRE(c.geometry.size() == 2);
  CHECK(c.geometry[0].type == io::GeometryItem::Type::box);
  CHECK(c.geometry[0].phase == kernels::Phase::fluid);
  CHECK(c.geometry[0].velocity == std::array<double, 3>{0.1, 0.2, 0.3});
  CHECK(c.geometry[1].type == io::GeometryItem::Type::walls);
  CHECK(c.geometry[1].layers == 4);
  CHECK(c.geometry[1].sides == std::vector<std::string>{"y-", "y+"});
  CHECK(c.geometry[1].velocity == std::array<double, 3>{0.01, 0, 0});
  CHECK(c.geometry[1].name == "plates");
  REQUIRE(c.probes.size() == 2);
  CHECK(c.probes[0].name == "centre");
  CHECK(c.probes[0].points.size() == 2);
  CHECK(c.probes[0].points[1] == std::array<double, 3>{0.1, 0, 0});
  CHECK(c.probes[0].fields == std::vector<physics::ProbeField>{physics::ProbeField::pressure});
  CHECK(c.probes[0].every == 0.02);
  CHECK(c.probes[1].points.size() == 5);
  CHECK(c.probes[1].points[2] == std::array<double, 3>{0, 0, 0});
  CHECK(c.probes[1].points[4] == std::array<double, 3>{0, 0.5, 0});
  REQUIRE(c.phases.size() == 2);
  CHECK(c.phases[0].name == "settle");
  CHECK(c.phases[0].duration == 1.0);
  CHECK(c.phases[0].stop_quantity == "kinetic_energy");
  CHECK(c.phases[0].stop_below == 1e-6);
  CHECK(c.phases[0].min_duration == 0.25);
  CHECK(c.phases[0].stop_hold == 0.125);
  CHECK(c.phases[1].stop_hold == 0);
  CHECK(c.phases[1].min_duration == 0);
  CHECK(c.phases[1].walls == "plates");
  CHECK(c.phases[1].wall_velocity == std::array<double, 3>{0.5, 0, 0});
  CHECK(!c.phases[0].has_flux());
  CHECK(c.phases[1].has_flux());
  CHECK(c.phases[1].flux == 2.5e-4);
  CHECK(c.phases[1].flux_axis == 2);
  CHECK(c.phases[1].flux_relaxation == 0.05);
  CHECK(c.run.end_time == 3.5);
  CHECK(c.run.time_step_safety == 0.5);
  CHECK(c.run.skin == 0.2);
  CHECK(c.run.max_steps == 1234);
  CHECK(c.output.directory == "somewhere");
  CHECK(c.output.every == 0.05);
  CHECK(c.output.fields == std::vector<std::string>{"velocity", "id"});
  CHECK(c.output.monitor_every == 0.01);
  CHECK(c.output.checkpoint_every == 0.5);
  CHECK(solid.rho0 == 1100);
  CHECK(solid.youngs_modulus == 5e4);
  CHECK(solid.shear_modulus() == doctest::Approx(5e4 / 2.9));
  CHECK(solid.poisson_ratio == 0.45);
  CHECK(solid.max_poisson_ratio == 0.4);
  CHECK(solid.plane == physics::PlaneModel::plane_stress);
  CHECK(solid.alpha == 0.5);
  CHECK(solid.beta == 0.25);
  CHECK_FALSE(solid.artificial_stress);
  CHECK(solid.stress_epsilon == 0.2);
  CHECK(solid.stress_exponent == 3);
  CHECK_FALSE(solid.correct_gradient);
  CHECK(solid.formulation == physics::SolidFormulation::total_lagrangian);
  CHECK(solid.hourglass == 0.05);
  CHECK(solid.h_over_dx == 1.2);
  CHECK(fluid.initial_pressure == physics::InitialPressure::hydrostatic);
  CHECK(solid.reference_pressure == physics::ReferencePressure::none);
  CHECK(solid.correct_at_interface);
  CHECK(c.forces.damping == 40);
  CHECK_FALSE(iface.viscous_coupling);
  CHECK_FALSE(iface.interface_acceleration);
  CHECK_FALSE(iface.sub_cycle);
  CHECK(c.shape.has_fluid);
  CHECK(c.runs<physics::FluidModule>());
  CHECK_FALSE(c.runs<physics::SolidModule>());
  CHECK_FALSE(c.shape.has_solid);

  const auto b = io::parse_case(solid_case, "solid.toml");
  CHECK(b.shape.has_solid);
  CHECK(b.runs<physics::SolidModule>());
  CHECK_FALSE(b.runs<physics::InterfaceModule>());
  CHECK(b.params<physics::SolidModule>().youngs_modulus ==
        doctest::Approx(3.0)); // E = 2 G (1 + nu), G = 1 Pa (Table 1)
  CHECK_FALSE(b.params<physics::SolidModule>().correct_at_interface); // the default
  CHECK(b.forces.damping == 0);
  REQUIRE(b.geometry.size() == 1);
  const auto& n = b.params<physics::NutrientModule>();
  CHECK(b.runs<physics::NutrientModule>());
  CHECK(n.diffusivity == 2e-9);
  CHECK(n.max_uptake_rate == 5e-5);
  CHECK(n.half_saturation == 1e-3);
  CHECK(n.bulk_concentration == 2e-3);
  CHECK(n.yield == 0.5);
  CHECK(n.biomass == 25);
  CHECK(n.solver == physics::NutrientSolver::pseudo_time);
  CHECK(n.tolerance == 1e-7);
  CHECK(n.max_iterations == 5000);
  CHECK(n.surface == physics::SurfaceMethod::alpha_shape);
  CHECK(n.alpha == 2);
  CHECK(b.geometry[0].type == io::GeometryItem::Type::half_ellipsoid);
  CHECK(b.geometry[0].anchored);
  CHECK(b.geometry[0].axis == 1);
  CHECK(b.geometry[0].semi_axes == std::array<double, 3>{0.5, 0.25, 0});
  CHECK(b.geometry[0].lower == std::array<double, 3>{-0.5, 0, 0}); // the dome's bounding box
  CHECK(b.geometry[0].upper == std::array<double, 3>{0.5, 0.25, 0});

  // every schema key appears in one of the two files above (so a new key needs a line here)
  std::set<std::string> seen;
  std::istringstream lines(std::string(full_case) + solid_case);
  std::string line, table;
  while (std::getline(lines, line)) {
    if (line.rfind("[[", 0) == 0)
      table = line.substr(2, line.find("]]") - 2);
    else if (line.rfind("[", 0) == 0)
      table = line.substr(1, line.find(']') - 1);
    else if (const auto eq = line.find(" ="); eq != std::string::npos)
      seen.insert(table + "." + line.substr(0, eq));
  }
  for (const auto& key : io::schema_keys()) {
    CAPTURE(key);
    CHECK(seen.count(key) == 1);
  }
  // describe() names every value it resolved
  const auto text = c.describe();
  CHECK(text.find("fluid.viscosity = 0.0025 Pa s") != std::string::npos);
  CHECK(text.find("geometry[1] = \"plates\" walls") != std::string::npos);
  CHECK(text.find("phase[1] = \"shear\"") != std::string::npos);
  CHECK(text.find("flux 0.00025 m^3/s along z relaxed over 0.05 s") != std::string::npos);
  CHECK(text.find("probe[1] = \"line\", 5 point(s)") != std::string::npos);
}

TEST_CASE("case file: each broken file under tests/io/broken is refused with its message") {
  const std::filesystem::path dir = BIOSPH_TEST_DATA "/io/broken";
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".toml")
      continue;
    ++files;
    std::ifstream in(entry.path());
    std::string first;
    std::getline(in, first);
    REQUIRE(first.rfind("# expect: ", 0) == 0);
    const std::string expected = first.substr(10);
    CAPTURE(entry.path().string());
    CAPTURE(expected);
    bool thrown = false;
    try {
      io::load_case(entry.path());
    } catch (const io::CaseError& e) {
      thrown = true;
      const std::string msg = e.what();
      CAPTURE(msg);
      CHECK(msg.find(expected) != std::string::npos);
      CHECK(msg.rfind(entry.path().string(), 0) == 0); // starts with the file's path
    }
    CHECK(thrown);
  }
  CHECK(files >= 15);
}

TEST_CASE("case file: a checkpoint's fingerprint without a newer key continues a case that "
          "leaves that key at its default") {
  // A checkpoint written before forces.damping existed lacks its line.
  const auto c = io::parse_case(full_case, "full.toml", {"forces.damping=0"});
  auto without = [](const std::string& text, const std::string& key) {
    std::istringstream in(text);
    std::string out;
    for (std::string line; std::getline(in, line);)
      if (line.rfind(key + " = ", 0) != 0)
        out += line + "\n";
    return out;
  };
  const std::string old = without(c.fingerprint(), "forces.damping");
  REQUIRE(old != c.fingerprint());
  CHECK(c.fingerprint_mismatch(c.fingerprint()).empty());
  CHECK(c.fingerprint_mismatch(old).empty());
  // the key set away from its default: the older build could not have run this case
  const auto damped = io::parse_case(full_case, "full.toml", {"forces.damping=5"});
  CHECK(damped.fingerprint_mismatch(old).find("case: 'forces.damping = 5 1/s'") !=
        std::string::npos);
  // a changed value, and a key the checkpoint has that the case lacks, are named
  const auto thicker = io::parse_case(full_case, "full.toml", {"fluid.viscosity=4e-3"});
  CHECK(thicker.fingerprint_mismatch(c.fingerprint()).find("case: 'fluid.viscosity = 0.004") !=
        std::string::npos);
  CHECK(c.fingerprint_mismatch(c.fingerprint() + "solid.glue = true\n").find("solid.glue") !=
        std::string::npos);
}

TEST_CASE("case file: geometry faces go to the nearest lattice face, and the moves are noted") {
  // the plate case's left clamp, 0.03 m wide, at dx = 0.05 / 24: 14.4 spacings
  const std::string text = R"(
[case]
dimension = 2
[domain]
lower = [-0.1, -0.3]
upper = [1.1, 0.1]
[resolution]
dx = 0.01
[solid]
density = 2700.0
youngs_modulus = 1.0e9
poisson_ratio = 0.3
[[geometry]]
name = "plate"
type = "box"
phase = "biofilm"
lower = [0.0, -0.05]
upper = [1.0, 0.0]
[[geometry]]
name = "clamp_left"
type = "box"
phase = "biofilm"
anchored = true
lower = [-0.03, -0.05]
upper = [0.0, 0.0]
[[geometry]]
type = "half_ellipsoid"
phase = "biofilm"
centre = [0.5011, 0.0]
semi_axes = [0.02, 0.02]
[run]
end_time = 0.1
)";
  const auto c = io::parse_case(text, "plate.toml", {"resolution.dx=0.0020833333333333333"});
  CHECK(c.resolution.dx == doctest::Approx(0.05 / 24).epsilon(1e-15));
  const auto& clamp = c.geometry[1];
  CHECK(clamp.lower[0] == doctest::Approx(-14 * c.resolution.dx).epsilon(1e-14)); // 14.4 dx -> 14
  CHECK(clamp.upper[0] == 0.0); // shared with the plate
  CHECK(c.geometry[0].lower[0] == 0.0);
  CHECK(c.geometry[0].lower[1] == doctest::Approx(-0.05).epsilon(1e-14)); // -24 dx: unmoved
  CHECK(c.geometry[0].upper[0] == doctest::Approx(1.0).epsilon(1e-14));   // 480 dx: unmoved
  const auto& dome = c.geometry[2];
  CHECK(dome.centre[0] ==
        doctest::Approx(241 * c.resolution.dx).epsilon(1e-14)); // 240.53 dx -> 241
  CHECK(dome.lower[0] == doctest::Approx(241 * c.resolution.dx - 0.02).epsilon(1e-14));
  // the moved faces, and only those, are noted: the clamp's x- face and the dome's centre
  REQUIRE(c.notes.size() == 2);
  CHECK(c.notes[0].find("geometry[1] \"clamp_left\": face x- -0.03 m is -14.4 dx") !=
        std::string::npos);
  CHECK(c.notes[1].find("geometry[2]: centre's x 0.5011 m") != std::string::npos);
  // at dx = 0.01 the plate and clamp are on the lattice already: only the dome moves
  const auto coarse = io::parse_case(text, "plate.toml");
  REQUIRE(coarse.notes.size() == 1);
  CHECK(coarse.notes[0].find("geometry[2]: centre's x 0.5011 m is 50.11 dx") != std::string::npos);
  CHECK(coarse.geometry[1].lower[0] == -0.03);
}

TEST_CASE("case file: --set overrides are applied before validation, and checked") {
  const auto c = io::parse_case(full_case, "full.toml",
                                {"fluid.viscosity=4e-3", "case.name=tank", "run.max_steps=7",
                                 "domain.periodic=[false, false, true]"});
  CHECK(c.params<physics::FluidModule>().dynamic_viscosity == 4e-3);
  CHECK(c.header.name == "tank");
  CHECK(c.run.max_steps == 7);
  CHECK(c.domain.periodic == std::array<bool, 3>{false, false, true});
  CHECK_THROWS_WITH_AS(io::parse_case(full_case, "full.toml", {"fluid.viscosty=1"}),
                       doctest::Contains("did you mean 'fluid.viscosity'"), io::CaseError);
  CHECK_THROWS_WITH_AS(io::parse_case(full_case, "full.toml", {"fluid.viscosity=-1"}),
                       doctest::Contains("fluid.viscosity: must be >= 0"), io::CaseError);
  CHECK_THROWS_WITH_AS(io::parse_case(full_case, "full.toml", {"viscosity"}),
                       doctest::Contains("expected key=value"), io::CaseError);
  CHECK_THROWS_WITH_AS(io::load_case("/nonexistent/case.toml"),
                       doctest::Contains("/nonexistent/case.toml: cannot open"), io::CaseError);
}

TEST_CASE("snapshots: HDF5 datasets, attributes and the XDMF index read back, and no temporary "
          "file is left") {
  const auto dir = temp_dir("snapshots");
  io::SnapshotSeries series(dir, "demo", "case text");
  const std::size_t n = 3;
  std::vector<io::SnapshotField> fields;
  fields.push_back({"position", "m", 3, {0, 0, 0, 1, 0, 0, 0, 1, 0}, {}, {}, "Vector"});
  fields.push_back({"pressure", "Pa", 1, {10, 20, 30}, {}, {}, "Scalar"});
  io::SnapshotField phase{"phase", "", 1, {}, {0, 2, 0}, {}, "Scalar"};
  fields.push_back(phase);
  series.write(0.0, 0, n, fields);
  fields[1].data = {11, 21, 31};
  const auto second = series.write(0.5, 12, n, fields);
  CHECK(second.filename() == "demo_000001.h5");
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    CHECK(e.path().extension() != ".tmp");

  const hid_t f = H5Fopen(second.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  REQUIRE(f >= 0);
  const hid_t d = H5Dopen2(f, "/snapshot/pressure", H5P_DEFAULT);
  REQUIRE(d >= 0);
  double p[3];
  REQUIRE(H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, p) >= 0);
  CHECK(p[0] == 11);
  CHECK(p[2] == 31);
  const hid_t g = H5Gopen2(f, "/snapshot", H5P_DEFAULT);
  const hid_t a = H5Aopen(g, "time", H5P_DEFAULT);
  double t = -1;
  H5Aread(a, H5T_NATIVE_DOUBLE, &t);
  CHECK(t == 0.5);
  H5Aclose(a);
  H5Gclose(g);
  H5Dclose(d);
  H5Fclose(f);

  std::ifstream x(series.xdmf_path());
  std::stringstream text;
  text << x.rdbuf();
  const auto s = text.str();
  CHECK(s.find("CollectionType=\"Temporal\"") != std::string::npos);
  CHECK(s.find("<Time Value=\"0.5\"/>") != std::string::npos);
  CHECK(s.find("snapshots/demo_000001.h5:/snapshot/pressure") != std::string::npos);
  CHECK(s.find("NumberType=\"UChar\" Precision=\"1\"") != std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST_CASE("snapshots: an output directory that cannot be created is an error naming the path") {
  const auto dir = temp_dir("not-a-dir");
  std::ofstream(dir.string()) << "a file where the directory should be";
  const std::string path = (dir / "out").string();
  CHECK_THROWS_WITH_AS(io::SnapshotSeries(dir / "out", "x", ""), doctest::Contains(path.c_str()),
                       io::OutputError);
  std::filesystem::remove(dir);
}

TEST_CASE("solid.sub_cycle: on for a case with fluid and biofilm, refused without the fluid") {
  const std::string text = R"(
[case]
dimension = 2
[domain]
lower = [0.0, 0.0]
upper = [1.0, 1.0]
[resolution]
dx = 0.05
[fluid]
density = 1000.0
viscosity = 1e-3
sound_speed = 10.0
[solid]
youngs_modulus = 1e4
sub_cycle = true
[[geometry]]
type = "box"
phase = "biofilm"
lower = [0.2, 0.0]
upper = [0.4, 0.2]
[[geometry]]
type = "box"
phase = "fluid"
lower = [0.0, 0.0]
upper = [1.0, 0.5]
[run]
end_time = 0.1
)";
  CHECK(io::parse_case(text, "coupled.toml").params<physics::InterfaceModule>().sub_cycle);
  CHECK_FALSE(io::parse_case(text, "coupled.toml", {"solid.sub_cycle=false"})
                  .params<physics::InterfaceModule>()
                  .sub_cycle);
  std::string solid_only = text;
  solid_only.replace(solid_only.find("phase = \"fluid\""), 15, "phase = \"biofilm\"");
  CHECK_THROWS_WITH_AS(io::parse_case(solid_only, "solid.toml"),
                       doctest::Contains("solid.sub_cycle: sub-cycles the solid within the "
                                         "fluid's step, so it needs both a fluid and a biofilm"),
                       io::CaseError);
}

TEST_CASE("case file: the key tables of docs/case-file.md are the ones the parameter tables make") {
  // BIOSPH_TEST_DATA is tests/; the doc sits beside it.
  const std::filesystem::path file = BIOSPH_TEST_DATA "/../docs/case-file.md";
  std::ifstream in(file);
  REQUIRE(in.good());
  const std::string doc{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const std::string generated = io::with_key_tables(doc);
  // On failure: build/tools/biosph keys --doc docs/case-file.md rewrites the tables.
  CHECK(generated == doc);
  for (const auto& [section, table] : io::key_tables())
    CHECK(doc.find(table) != std::string::npos);

  // the rewrite itself: a stale table is replaced, an unknown or unclosed section is refused
  const std::string stale = "<!-- keys: run -->\n| old |\n<!-- /keys -->\n";
  std::string all;
  for (const auto& [section, table] : io::key_tables())
    if (section != "run")
      all += "<!-- keys: " + section + " -->\n<!-- /keys -->\n";
  CHECK(io::with_key_tables(stale + all).find("| old |") == std::string::npos);
  CHECK(io::with_key_tables(stale + all).find("`end_time`") != std::string::npos);
  CHECK_THROWS_AS(io::with_key_tables(all), std::invalid_argument); // run has no marker
  CHECK_THROWS_AS(io::with_key_tables(stale + all + "<!-- keys: nope -->\n<!-- /keys -->\n"),
                  std::invalid_argument);
  CHECK_THROWS_AS(io::with_key_tables(all + "<!-- keys: run -->\n| open"), std::invalid_argument);
}
