// Case-file reading: TOML through toml++, then one pass that takes every known key, and one
// check per value. Messages are "file:line: key: what".

#include "biosph/io/case_file.hpp"

#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

namespace biosph::io {

namespace {

// The schema: table -> keys. [[geometry]] entries have their own key set.
const std::map<std::string, std::vector<std::string>>& schema() {
  static const std::map<std::string, std::vector<std::string>> s{
      {"case", {"name", "dimension", "precision"}},
      {"domain", {"lower", "upper", "periodic"}},
      {"resolution", {"dx", "h_over_dx", "kernel"}},
      {"fluid",
       {"density", "viscosity", "sound_speed", "max_speed", "depth", "viscous_form",
        "initial_pressure"}},
      {"solid",
       {"density",
        "youngs_modulus",
        "shear_modulus",
        "poisson_ratio",
        "max_poisson_ratio",
        "plane",
        "alpha",
        "beta",
        "artificial_stress",
        "stress_epsilon",
        "stress_exponent",
        "correct_gradient",
        "reference_pressure",
        "interface_divergence",
        "viscous_coupling",
        "interface_acceleration",
        "formulation",
        "hourglass",
        "h_over_dx",
        "sub_cycle"}},
      {"forces", {"gravity", "body_force", "ramp_time", "damping", "hydrostatic_split"}},
      {"run", {"end_time", "time_step_safety", "skin", "max_steps"}},
      {"output", {"directory", "every", "fields", "monitor_every", "checkpoint_every"}},
  };
  return s;
}
const std::vector<std::string>& probe_keys() {
  static const std::vector<std::string> k{"name",  "points", "from", "to",
                                          "count", "fields", "every"};
  return k;
}
const std::vector<std::string>& phase_keys() {
  static const std::vector<std::string> k{
      "name",          "duration", "stop_when", "min_duration",    "walls",
      "wall_velocity", "flux",     "flux_axis", "flux_relaxation", "stop_hold"};
  return k;
}
const std::vector<std::string>& geometry_keys() {
  static const std::vector<std::string> k{"name",     "type",     "phase",     "lower",
                                          "upper",    "velocity", "layers",    "sides",
                                          "anchored", "centre",   "semi_axes", "axis"};
  return k;
}

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j)
    row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string nearest(const std::string& key, const std::vector<std::string>& candidates) {
  std::string best;
  std::size_t best_d = std::string::npos;
  for (const auto& c : candidates) {
    const std::size_t d = edit_distance(key, c);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  return best_d <= std::max<std::size_t>(2, key.size() / 3) ? best : std::string();
}

std::string fmt_double(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

// Every particle of a case sits on one lattice, at (k + 1/2) dx from the origin, so each
// geometry face goes to the nearest multiple of dx: it moves by at most dx/2, the particles
// stay inside the box as written, and two entries that share a face meet without seam or
// overlap at any dx. Filled from its own lower face instead, a 0.03 m clamp at dx = 0.05/24
// gets 14 columns and leaves 1.4 dx to the plate beside it (docs/case-file.md, "The lattice").
void snap_to_lattice(GeometryItem& g, std::size_t index, int dim, double dx,
                     std::vector<std::string>& notes) {
  const std::string what = "geometry[" + std::to_string(index) + "]" +
                           (g.name.empty() ? std::string() : " \"" + g.name + "\"");
  auto snap = [&](double& x, const std::string& which) {
    const double to = dx * std::round(x / dx);
    if (std::abs(to - x) > 1e-9 * dx)
      notes.push_back(what + ": " + which + " " + fmt_double(x) + " m is " + fmt_double(x / dx) +
                      " dx from the origin; it goes to the lattice face " + fmt_double(to) +
                      " m (docs/case-file.md, \"The lattice\")");
    x = to;
  };
  static constexpr const char* axis_name[] = {"x", "y", "z"};
  for (int a = 0; a < dim; ++a) {
    if (g.type == "half_ellipsoid") {
      snap(g.centre[a], std::string("centre's ") + axis_name[a]);
      g.lower[a] = g.centre[a] - (a == g.axis ? 0 : g.semi_axes[a]);
      g.upper[a] = g.centre[a] + g.semi_axes[a];
    } else {
      snap(g.lower[a], std::string("face ") + axis_name[a] + "-");
      snap(g.upper[a], std::string("face ") + axis_name[a] + "+");
    }
  }
}

class Reader {
 public:
  Reader(std::string file)
      : file_(std::move(file)) {}

  [[noreturn]] void fail(const toml::node* n, const std::string& key,
                         const std::string& what) const {
    std::ostringstream m;
    m << file_;
    if (n && n->source().begin.line > 0)
      m << ":" << n->source().begin.line;
    m << ": " << key << ": " << what;
    throw CaseError(m.str());
  }
  [[noreturn]] void fail_missing(const std::string& key, const std::string& what) const {
    throw CaseError(file_ + ": " + key + ": " + what);
  }

  double number(const toml::node& n, const std::string& key) const {
    if (auto v = n.value<double>(); v && (n.is_floating_point() || n.is_integer()))
      return *v;
    fail(&n, key, "expected a number, got " + type_name(n));
  }
  std::string string(const toml::node& n, const std::string& key) const {
    if (auto v = n.value<std::string>(); v && n.is_string())
      return *v;
    fail(&n, key, "expected a string, got " + type_name(n));
  }
  /// Every key of an array-of-tables entry must be one of `keys` (nearest one suggested).
  void known_keys(const toml::table& entry, const std::vector<std::string>& keys,
                  const std::string& at) const {
    for (auto&& [k, v] : entry) {
      const std::string n(k.str());
      if (std::find(keys.begin(), keys.end(), n) == keys.end()) {
        const std::string hint = nearest(n, keys);
        fail(&v, at + "." + n,
             "unknown key" + (hint.empty() ? std::string() : "; did you mean '" + hint + "'?"));
      }
    }
  }
  bool boolean(const toml::node& n, const std::string& key) const {
    if (auto v = n.value<bool>(); v && n.is_boolean())
      return *v;
    fail(&n, key, "expected true or false, got " + type_name(n));
  }
  std::int64_t integer(const toml::node& n, const std::string& key) const {
    if (auto v = n.value<std::int64_t>(); v && n.is_integer())
      return *v;
    fail(&n, key, "expected an integer, got " + type_name(n));
  }
  template <class F>
  void array(const toml::node& n, const std::string& key, std::size_t size, F&& each) const {
    const auto* a = n.as_array();
    if (!a)
      fail(&n, key, "expected an array, got " + type_name(n));
    if (size && a->size() != size)
      fail(&n, key,
           "expected " + std::to_string(size) + " entries, got " + std::to_string(a->size()));
    for (std::size_t i = 0; i < a->size(); ++i)
      each(*a->get(i), i);
  }
  static std::string type_name(const toml::node& n) {
    switch (n.type()) {
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a number";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::table:
      return "a table";
    default:
      return "a date or time";
    }
  }

 private:
  std::string file_;
};

void apply_override(toml::table& root, const std::string& text, const std::string& file) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0)
    throw CaseError("--set " + text + ": expected key=value, e.g. fluid.viscosity=2e-3");
  std::string key = text.substr(0, eq), value = text.substr(eq + 1);
  key.erase(std::remove(key.begin(), key.end(), ' '), key.end());
  const auto dot = key.find('.');
  if (dot == std::string::npos)
    throw CaseError("--set " + text + ": the key needs its table, e.g. fluid.viscosity");
  const std::string table = key.substr(0, dot), name = key.substr(dot + 1);
  const auto it = schema().find(table);
  if (it == schema().end() ||
      std::find(it->second.begin(), it->second.end(), name) == it->second.end()) {
    const std::string hint = nearest(key, schema_keys());
    throw CaseError("--set " + text + ": unknown key '" + key + "'" +
                    (hint.empty() ? "" : "; did you mean '" + hint + "'?"));
  }
  toml::table parsed;
  try {
    const std::string doc = "v = " + value;
    parsed = toml::parse(std::string_view(doc), std::string_view("--set"));
  } catch (const toml::parse_error&) {
    // a bare word is taken as a string: --set case.name=tank
    parsed = toml::table{{"v", value}};
  }
  if (!root.contains(table))
    root.insert(table, toml::table{});
  auto* t = root[table].as_table();
  if (!t)
    throw CaseError(file + ": " + table + ": is not a table");
  t->insert_or_assign(name, *parsed.get("v"));
}

} // namespace

const std::vector<std::string>& schema_keys() {
  static const std::vector<std::string> keys = [] {
    std::vector<std::string> k;
    for (const auto& [table, names] : schema())
      for (const auto& n : names)
        k.push_back(table + "." + n);
    for (const auto& n : geometry_keys())
      k.push_back("geometry." + n);
    for (const auto& n : probe_keys())
      k.push_back("probe." + n);
    for (const auto& n : phase_keys())
      k.push_back("phase." + n);
    return k;
  }();
  return keys;
}

const std::vector<std::string>& probe_field_names() {
  static const std::vector<std::string> f{"velocity", "pressure", "density"};
  return f;
}

const std::vector<std::string>& output_field_names() {
  static const std::vector<std::string> f{"position", "velocity", "acceleration",
                                          "mass",     "density",  "pressure",
                                          "phase",    "id",       "deviatoric_stress"};
  return f;
}

Case parse_case(const std::string& text, const std::string& file,
                const std::vector<std::string>& overrides) {
  toml::table root;
  try {
    root = toml::parse(std::string_view(text), std::string_view(file));
  } catch (const toml::parse_error& e) {
    std::ostringstream m;
    m << file << ":" << e.source().begin.line << ": not valid TOML: " << e.description();
    throw CaseError(m.str());
  }
  for (const auto& o : overrides)
    apply_override(root, o, file);

  const Reader r(file);
  Case c;
  c.source = file;

  // unknown tables and keys first: a typo must not fall back to a default silently
  std::vector<std::string> tables;
  for (const auto& [t, _] : schema())
    tables.push_back(t);
  tables.push_back("geometry");
  tables.push_back("probe");
  tables.push_back("phase");
  for (auto&& [k, v] : root) {
    const std::string table(k.str());
    if (table == "geometry" || table == "probe" || table == "phase") {
      if (!v.is_array_of_tables())
        r.fail(&v, table, "expected [[" + table + "]] entries");
      continue;
    }
    const auto it = schema().find(table);
    if (it == schema().end()) {
      const std::string hint = nearest(table, tables);
      r.fail(&v, table,
             "unknown table" + (hint.empty() ? std::string() : "; did you mean [" + hint + "]?"));
    }
    if (!v.is_table())
      r.fail(&v, table, "expected a table [" + table + "]");
    for (auto&& [name, value] : *v.as_table()) {
      const std::string n(name.str());
      if (std::find(it->second.begin(), it->second.end(), n) == it->second.end()) {
        const std::string hint = nearest(n, it->second);
        r.fail(&value, table + "." + n,
               "unknown key" +
                   (hint.empty() ? std::string() : "; did you mean '" + table + "." + hint + "'?"));
      }
    }
  }

  auto get = [&](const std::string& table, const std::string& key) -> const toml::node* {
    const auto* t = root[table].as_table();
    return t ? t->get(key) : nullptr;
  };
  auto num = [&](const std::string& table, const std::string& key, double& out) {
    if (const auto* n = get(table, key))
      out = r.number(*n, table + "." + key);
  };
  auto str = [&](const std::string& table, const std::string& key, std::string& out) {
    if (const auto* n = get(table, key))
      out = r.string(*n, table + "." + key);
  };
  auto where = [&](const std::string& table, const std::string& key) { return get(table, key); };
  auto one_of = [&](const std::string& table, const std::string& key, const std::string& value,
                    const std::vector<std::string>& allowed) {
    if (std::find(allowed.begin(), allowed.end(), value) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed)
        list += (list.empty() ? "" : ", ") + ("\"" + a + "\"");
      r.fail(where(table, key), table + "." + key, "\"" + value + "\" is not one of " + list);
    }
  };

  // [case]
  str("case", "name", c.name);
  if (const auto* n = get("case", "dimension")) {
    const auto d = r.integer(*n, "case.dimension");
    if (d != 2 && d != 3)
      r.fail(n, "case.dimension", "must be 2 or 3, got " + std::to_string(d));
    c.dimension = int(d);
  }
  str("case", "precision", c.precision);
  one_of("case", "precision", c.precision, {"double", "float"});
  const int dim = c.dimension;
  auto vec = [&](const std::string& table, const std::string& key, std::array<double, 3>& out,
                 bool required) {
    const auto* n = get(table, key);
    if (!n) {
      if (required)
        r.fail_missing(table + "." + key, "required (" + std::to_string(dim) + " numbers)");
      return;
    }
    r.array(*n, table + "." + key, std::size_t(dim),
            [&](const toml::node& e, std::size_t i) { out[i] = r.number(e, table + "." + key); });
  };

  // [domain]
  vec("domain", "lower", c.domain_lower, true);
  vec("domain", "upper", c.domain_upper, true);
  for (int a = 0; a < dim; ++a)
    if (!(c.domain_upper[a] > c.domain_lower[a]))
      r.fail(get("domain", "upper"), "domain.upper",
             "must exceed domain.lower on every axis (axis " + std::to_string(a) + ")");
  if (const auto* n = get("domain", "periodic"))
    r.array(*n, "domain.periodic", std::size_t(dim), [&](const toml::node& e, std::size_t i) {
      c.periodic[i] = r.boolean(e, "domain.periodic");
    });

  // [resolution]
  if (!get("resolution", "dx"))
    r.fail_missing("resolution.dx", "required (particle spacing in m)");
  num("resolution", "dx", c.dx);
  if (!(c.dx > 0) || !std::isfinite(c.dx))
    r.fail(get("resolution", "dx"), "resolution.dx", "must be > 0, got " + fmt_double(c.dx));
  // a periodic axis maps the lattice onto itself only if its length is whole spacings
  // (docs/case-file.md, "The lattice"); else the particles meet across it off one spacing
  for (int a = 0; a < dim; ++a) {
    const double spacings = (c.domain_upper[a] - c.domain_lower[a]) / c.dx;
    if (c.periodic[a] && std::abs(spacings - std::round(spacings)) > 1e-6)
      r.fail(get("resolution", "dx"), "resolution.dx",
             "the periodic domain is " + fmt_double(spacings) + " spacings long on axis " +
                 std::to_string(a) +
                 ": a periodic axis needs a whole number, or the particles meet across it " +
                 "at other than dx");
  }
  num("resolution", "h_over_dx", c.h_over_dx);
  if (!(c.h_over_dx >= 1 && c.h_over_dx <= 3))
    r.fail(get("resolution", "h_over_dx"), "resolution.h_over_dx",
           "must lie in [1, 3] (MODEL.md sec. 2), got " + fmt_double(c.h_over_dx));
  str("resolution", "kernel", c.kernel);
  one_of("resolution", "kernel", c.kernel, {"cubic_spline", "wendland_c2"});

  // [fluid]
  num("fluid", "density", c.fluid_density);
  if (!(c.fluid_density > 0))
    r.fail(get("fluid", "density"), "fluid.density",
           "must be > 0 kg/m^3, got " + fmt_double(c.fluid_density));
  num("fluid", "viscosity", c.fluid_viscosity);
  if (!(c.fluid_viscosity >= 0) || !std::isfinite(c.fluid_viscosity))
    r.fail(get("fluid", "viscosity"), "fluid.viscosity",
           "must be >= 0 Pa s (dynamic viscosity), got " + fmt_double(c.fluid_viscosity));
  num("fluid", "sound_speed", c.sound_speed);
  num("fluid", "max_speed", c.max_speed);
  num("fluid", "depth", c.depth);
  if (c.sound_speed < 0)
    r.fail(get("fluid", "sound_speed"), "fluid.sound_speed",
           "must be > 0 m/s, or 0 to derive it from fluid.max_speed and fluid.depth");
  if (c.max_speed < 0 || c.depth < 0)
    r.fail(get("fluid", c.max_speed < 0 ? "max_speed" : "depth"), "fluid",
           "max_speed and depth must be >= 0");
  str("fluid", "viscous_form", c.viscous_form);
  one_of("fluid", "viscous_form", c.viscous_form, {"morris", "stress"});
  str("fluid", "initial_pressure", c.initial_pressure);
  one_of("fluid", "initial_pressure", c.initial_pressure, {"zero", "hydrostatic"});

  // [forces]
  vec("forces", "gravity", c.gravity, false);
  vec("forces", "body_force", c.body_force, false);
  num("forces", "ramp_time", c.ramp_time);
  if (c.ramp_time < 0)
    r.fail(get("forces", "ramp_time"), "forces.ramp_time", "must be >= 0 s");
  num("forces", "damping", c.damping);
  if (!(c.damping >= 0))
    r.fail(get("forces", "damping"), "forces.damping", "must be >= 0 [1/s]");
  if (const auto* n = get("forces", "hydrostatic_split"))
    c.hydrostatic_split = r.boolean(*n, "forces.hydrostatic_split");
  // [[geometry]]
  if (const auto* g = root["geometry"].as_array()) {
    for (std::size_t i = 0; i < g->size(); ++i) {
      const auto& entry = *g->get(i)->as_table();
      const std::string at = "geometry[" + std::to_string(i) + "]";
      GeometryItem item;
      item.line = int(entry.source().begin.line);
      r.known_keys(entry, geometry_keys(), at);
      auto field = [&](const char* key) { return entry.get(key); };
      if (field("name")) {
        item.name = r.string(*field("name"), at + ".name");
        for (const auto& other : c.geometry)
          if (other.name == item.name)
            r.fail(field("name"), at + ".name", "\"" + item.name + "\" is used twice");
      }
      if (!field("type"))
        r.fail(&entry, at + ".type", "required (\"box\", \"half_ellipsoid\" or \"walls\")");
      item.type = r.string(*field("type"), at + ".type");
      if (item.type != "box" && item.type != "walls" && item.type != "half_ellipsoid")
        r.fail(field("type"), at + ".type",
               "\"" + item.type + "\" is not \"box\", \"half_ellipsoid\" or \"walls\"");
      auto gvec = [&](const char* key, std::array<double, 3>& out, bool required) {
        const auto* n = field(key);
        if (!n) {
          if (required)
            r.fail(&entry, at + "." + key, "required");
          return;
        }
        r.array(*n, at + "." + key, std::size_t(dim),
                [&](const toml::node& e, std::size_t j) { out[j] = r.number(e, at + "." + key); });
      };
      auto refuse_keys = [&](std::initializer_list<const char*> keys, const std::string& why) {
        for (const char* k : keys)
          if (field(k))
            r.fail(field(k), at + "." + k, why);
      };
      gvec("velocity", item.velocity, false);
      if (item.type == "half_ellipsoid") {
        refuse_keys({"lower", "upper", "layers", "sides"},
                    "a half_ellipsoid is given by centre, semi_axes and axis");
        gvec("centre", item.centre, true);
        gvec("semi_axes", item.semi_axes, true);
        std::string axis = "y";
        if (field("axis"))
          axis = r.string(*field("axis"), at + ".axis");
        if (axis.size() != 1 || axis[0] < 'x' || axis[0] >= char('x' + dim))
          r.fail(field("axis"), at + ".axis", "\"" + axis + "\" is not an axis of this case");
        item.axis = axis[0] - 'x';
        for (int a = 0; a < dim; ++a) {
          if (!(item.semi_axes[a] > 0))
            r.fail(field("semi_axes"), at + ".semi_axes", "must be > 0 on every axis");
          item.lower[a] = item.centre[a] - (a == item.axis ? 0 : item.semi_axes[a]);
          item.upper[a] = item.centre[a] + item.semi_axes[a];
        }
      } else {
        refuse_keys({"centre", "semi_axes", "axis"}, "belongs to a half_ellipsoid");
        gvec("lower", item.lower, true);
        gvec("upper", item.upper, true);
      }
      for (int a = 0; a < dim; ++a) {
        if (!(item.upper[a] > item.lower[a]))
          r.fail(field("upper"), at + ".upper", "must exceed lower on every axis");
        const double margin = item.type == "walls" ? 0 : 1e-12;
        if (item.lower[a] < c.domain_lower[a] - margin ||
            item.upper[a] > c.domain_upper[a] + margin)
          r.fail(field(item.type == "half_ellipsoid" ? "semi_axes" : "upper"), at,
                 "lies outside the domain on axis " + std::to_string(a) + " ([" +
                     fmt_double(item.lower[a]) + ", " + fmt_double(item.upper[a]) + "] against [" +
                     fmt_double(c.domain_lower[a]) + ", " + fmt_double(c.domain_upper[a]) + "])");
      }
      if (item.type != "walls") {
        item.phase = "fluid";
        if (field("phase"))
          item.phase = r.string(*field("phase"), at + ".phase");
        if (item.phase != "fluid" && item.phase != "biofilm")
          r.fail(field("phase"), at + ".phase",
                 "\"" + item.phase + "\" is not \"fluid\" or \"biofilm\"");
        if (field("anchored")) {
          item.anchored = r.boolean(*field("anchored"), at + ".anchored");
          if (item.anchored && item.phase != "biofilm")
            r.fail(field("anchored"), at + ".anchored", "only biofilm particles can be anchored");
        }
        refuse_keys({"layers", "sides"}, "layers and sides belong to walls");
        (item.phase == "fluid" ? c.has_fluid : c.has_solid) = true;
      } else {
        refuse_keys({"phase", "anchored"}, "walls have no phase and are always fixed in place");
        if (field("layers")) {
          const auto l = r.integer(*field("layers"), at + ".layers");
          if (l < 1 || l > 10)
            r.fail(field("layers"), at + ".layers",
                   "must lie in [1, 10], got " + std::to_string(l));
          item.layers = int(l);
        }
        if (!field("sides"))
          r.fail(&entry, at + ".sides", "required, e.g. [\"x-\", \"x+\", \"y-\"]");
        r.array(*field("sides"), at + ".sides", 0, [&](const toml::node& e, std::size_t) {
          const std::string side = r.string(e, at + ".sides");
          const bool ok = side.size() == 2 && (side[1] == '-' || side[1] == '+') &&
                          (side[0] == 'x' || side[0] == 'y' || (side[0] == 'z' && dim == 3));
          if (!ok)
            r.fail(&e, at + ".sides",
                   "\"" + side + "\" is not a side (x-, x+, y-, y+" + (dim == 3 ? ", z-, z+" : "") +
                       ")");
          item.sides.push_back(side);
        });
        for (const auto& side : item.sides) { // the layers must fit in the domain
          const int axis = side[0] - 'x';
          const double reach = item.layers * c.dx;
          const double edge = side[1] == '-' ? item.lower[axis] - reach : item.upper[axis] + reach;
          if (edge < c.domain_lower[axis] - 1e-12 * reach ||
              edge > c.domain_upper[axis] + 1e-12 * reach)
            r.fail(field("sides"), at + ".sides",
                   "the " + std::to_string(item.layers) + " wall layers on " + side + " reach " +
                       fmt_double(edge) + ", outside the domain [" +
                       fmt_double(c.domain_lower[axis]) + ", " + fmt_double(c.domain_upper[axis]) +
                       "]: widen the domain or use fewer layers");
        }
      }
      const GeometryItem as_written = item;
      snap_to_lattice(item, i, dim, c.dx, c.notes);
      for (int a = 0; a < dim; ++a) // both faces went to one lattice face
        if (item.type != "half_ellipsoid" && !(item.upper[a] > item.lower[a]))
          r.fail(field("upper"), at,
                 "holds no lattice point (k + 1/2) dx on axis " + std::to_string(a) + " ([" +
                     fmt_double(as_written.lower[a]) + ", " + fmt_double(as_written.upper[a]) +
                     "] with dx = " + fmt_double(c.dx) + "): it would make no particles");
      c.geometry.push_back(item);
    }
  }
  if (!c.has_fluid && !c.has_solid)
    r.fail_missing("geometry", "no [[geometry]] box or half_ellipsoid of particles: nothing to "
                               "simulate");
  if (c.has_fluid && c.sound_speed == 0) {
    double g = 0;
    for (int a = 0; a < dim; ++a)
      g += c.gravity[a] * c.gravity[a];
    if (c.max_speed == 0 && (c.depth == 0 || g == 0))
      r.fail_missing("fluid.sound_speed",
                     "not given, and fluid.max_speed or fluid.depth with gravity is needed to "
                     "derive it (c0 = max(10 U, 10 sqrt(g H)), MODEL.md sec. 6)");
  }
  if (c.hydrostatic_split) {
    double g = 0;
    for (int a = 0; a < dim; ++a)
      g += c.gravity[a] * c.gravity[a];
    if (g == 0 || !c.has_fluid)
      r.fail(get("forces", "hydrostatic_split"), "forces.hydrostatic_split",
             std::string("splits off the fluid's hydrostatic pressure, but the case has no ") +
                 (g == 0 ? "gravity (forces.gravity)" : "fluid"));
  }

  // [solid]
  num("solid", "density", c.solid_density);
  if (!(c.solid_density > 0))
    r.fail(get("solid", "density"), "solid.density", "must be > 0 kg/m^3");
  num("solid", "youngs_modulus", c.youngs_modulus);
  num("solid", "shear_modulus", c.shear_modulus);
  num("solid", "poisson_ratio", c.poisson_ratio);
  num("solid", "max_poisson_ratio", c.max_poisson_ratio);
  if (!(c.poisson_ratio > -1 && c.poisson_ratio <= 0.5))
    r.fail(get("solid", "poisson_ratio"), "solid.poisson_ratio", "must lie in (-1, 0.5]");
  if (!(c.max_poisson_ratio > 0 && c.max_poisson_ratio < 0.5))
    r.fail(get("solid", "max_poisson_ratio"), "solid.max_poisson_ratio", "must lie in (0, 0.5)");
  if (get("solid", "youngs_modulus") && get("solid", "shear_modulus"))
    r.fail(get("solid", "shear_modulus"), "solid.shear_modulus",
           "give the Young modulus or the shear modulus, not both");
  if (c.youngs_modulus < 0 || c.shear_modulus < 0)
    r.fail(get("solid", c.youngs_modulus < 0 ? "youngs_modulus" : "shear_modulus"), "solid",
           "moduli must be > 0 Pa");
  if (c.shear_modulus > 0)
    c.youngs_modulus = 2 * c.shear_modulus * (1 + c.poisson_ratio);
  else
    c.shear_modulus = c.youngs_modulus / (2 * (1 + c.poisson_ratio));
  if (c.has_solid && !(c.youngs_modulus > 0))
    r.fail_missing("solid.youngs_modulus",
                   "the case has biofilm particles: give solid.youngs_modulus or "
                   "solid.shear_modulus [Pa]");
  str("solid", "plane", c.plane);
  one_of("solid", "plane", c.plane, {"plane_strain", "plane_stress"});
  num("solid", "alpha", c.av_alpha);
  num("solid", "beta", c.av_beta);
  if (c.av_alpha < 0 || c.av_beta < 0)
    r.fail(get("solid", c.av_alpha < 0 ? "alpha" : "beta"), "solid", "alpha and beta must be >= 0");
  if (const auto* n = get("solid", "artificial_stress"))
    c.artificial_stress = r.boolean(*n, "solid.artificial_stress");
  if (const auto* n = get("solid", "correct_gradient"))
    c.correct_gradient = r.boolean(*n, "solid.correct_gradient");
  str("solid", "reference_pressure", c.reference_pressure);
  one_of("solid", "reference_pressure", c.reference_pressure, {"hydrostatic", "none"});
  str("solid", "interface_divergence", c.interface_divergence);
  one_of("solid", "interface_divergence", c.interface_divergence, {"plain", "corrected"});
  if (c.interface_divergence == "corrected" && c.reference_pressure != "none")
    r.fail(get("solid", "interface_divergence"), "solid.interface_divergence",
           "\"corrected\" needs solid.reference_pressure = \"none\": a reference pressure "
           "already carries the fluid's pressure in the solid's stress, and the corrected "
           "divergence would count that traction a second time (docs/fsi.md)");
  if (const auto* n = get("solid", "viscous_coupling"))
    c.viscous_coupling = r.boolean(*n, "solid.viscous_coupling");
  if (const auto* n = get("solid", "interface_acceleration"))
    c.interface_acceleration = r.boolean(*n, "solid.interface_acceleration");
  if (const auto* n = get("solid", "sub_cycle")) {
    c.sub_cycle_solid = r.boolean(*n, "solid.sub_cycle");
    if (c.sub_cycle_solid && !(c.has_fluid && c.has_solid))
      r.fail(n, "solid.sub_cycle",
             "sub-cycles the solid within the fluid's step, so it needs both a fluid and a "
             "biofilm in the geometry; this case has " +
                 std::string(c.has_fluid ? "no biofilm" : "no fluid"));
  }
  num("solid", "stress_epsilon", c.stress_epsilon);
  if (c.stress_epsilon < 0)
    r.fail(get("solid", "stress_epsilon"), "solid.stress_epsilon", "must be >= 0");
  str("solid", "formulation", c.formulation);
  one_of("solid", "formulation", c.formulation, {"updated_lagrangian", "total_lagrangian"});
  num("solid", "hourglass", c.hourglass);
  if (!(c.hourglass >= 0))
    r.fail(get("solid", "hourglass"), "solid.hourglass", "must be >= 0");
  if (const auto* n = get("solid", "h_over_dx")) {
    c.solid_h_over_dx = r.number(*n, "solid.h_over_dx");
    if (!(c.solid_h_over_dx >= 1 && c.solid_h_over_dx <= 3))
      r.fail(n, "solid.h_over_dx",
             "must lie in [1, 3] (MODEL.md sec. 2), got " + fmt_double(c.solid_h_over_dx));
    else if (c.formulation != "total_lagrangian")
      r.fail(n, "solid.h_over_dx",
             "only the total-Lagrangian solid takes its own smoothing length (set "
             "solid.formulation = \"total_lagrangian\"): the updated-Lagrangian one sums over "
             "the cell list at resolution.h_over_dx");
  }
  if (const auto* n = get("solid", "stress_exponent")) {
    const auto e = r.integer(*n, "solid.stress_exponent");
    if (e < 1 || e > 12)
      r.fail(n, "solid.stress_exponent", "must lie in [1, 12]");
    c.stress_exponent = int(e);
  }

  // [[probe]]
  if (const auto* ps = root["probe"].as_array()) {
    std::set<std::string> names;
    for (std::size_t i = 0; i < ps->size(); ++i) {
      const auto& entry = *ps->get(i)->as_table();
      const std::string at = "probe[" + std::to_string(i) + "]";
      r.known_keys(entry, probe_keys(), at);
      Probe p;
      p.line = int(entry.source().begin.line);
      p.name = "probe" + std::to_string(i);
      if (const auto* n = entry.get("name"))
        p.name = r.string(*n, at + ".name");
      if (p.name.empty() || p.name.find_first_of("/\\ ") != std::string::npos)
        r.fail(entry.get("name"), at + ".name", "must be a non-empty word (it names a file)");
      if (!names.insert(p.name).second)
        r.fail(entry.get("name"), at + ".name", "\"" + p.name + "\" is used twice");
      auto point = [&](const toml::node& n, const std::string& key) {
        std::array<double, 3> x{};
        r.array(n, key, std::size_t(dim),
                [&](const toml::node& e, std::size_t j) { x[j] = r.number(e, key); });
        for (int a = 0; a < dim; ++a)
          if (x[a] < c.domain_lower[a] || x[a] > c.domain_upper[a])
            r.fail(&n, key, "lies outside the domain on axis " + std::to_string(a));
        return x;
      };
      const auto* pts = entry.get("points");
      const auto* from = entry.get("from");
      if (bool(pts) == bool(from))
        r.fail(&entry, at, "give either points = [[x, y], ...] or from, to and count");
      if (pts) {
        r.array(*pts, at + ".points", 0, [&](const toml::node& e, std::size_t) {
          p.points.push_back(point(e, at + ".points"));
        });
        if (p.points.empty())
          r.fail(pts, at + ".points", "is empty");
      } else {
        const auto* to = entry.get("to");
        const auto* count = entry.get("count");
        if (!to || !count)
          r.fail(&entry, at, "a line probe needs from, to and count");
        const auto a0 = point(*from, at + ".from"), a1 = point(*to, at + ".to");
        const auto m = r.integer(*count, at + ".count");
        if (m < 2 || m > 100000)
          r.fail(count, at + ".count", "must lie in [2, 100000], got " + std::to_string(m));
        for (std::int64_t k = 0; k < m; ++k) {
          std::array<double, 3> x{};
          for (int a = 0; a < 3; ++a)
            x[a] = a0[a] + (a1[a] - a0[a]) * double(k) / double(m - 1);
          p.points.push_back(x);
        }
      }
      if (const auto* f = entry.get("fields")) {
        p.fields.clear();
        r.array(*f, at + ".fields", 0, [&](const toml::node& e, std::size_t) {
          const std::string name = r.string(e, at + ".fields");
          if (std::find(probe_field_names().begin(), probe_field_names().end(), name) ==
              probe_field_names().end()) {
            const std::string hint = nearest(name, probe_field_names());
            r.fail(&e, at + ".fields",
                   "unknown probe field \"" + name + "\"" +
                       (hint.empty() ? std::string() : "; did you mean \"" + hint + "\"?"));
          }
          p.fields.push_back(name);
        });
      }
      if (const auto* e = entry.get("every")) {
        p.every = r.number(*e, at + ".every");
        if (p.every < 0)
          r.fail(e, at + ".every", "must be >= 0 s");
      }
      c.probes.push_back(p);
    }
  }

  // [[phase]]
  if (const auto* ps = root["phase"].as_array()) {
    for (std::size_t i = 0; i < ps->size(); ++i) {
      const auto& entry = *ps->get(i)->as_table();
      const std::string at = "phase[" + std::to_string(i) + "]";
      r.known_keys(entry, phase_keys(), at);
      RunPhase ph;
      ph.line = int(entry.source().begin.line);
      ph.name = "phase" + std::to_string(i);
      if (const auto* n = entry.get("name"))
        ph.name = r.string(*n, at + ".name");
      if (const auto* d = entry.get("duration")) {
        ph.duration = r.number(*d, at + ".duration");
        if (!(ph.duration > 0))
          r.fail(d, at + ".duration", "must be > 0 s");
      }
      if (const auto* w = entry.get("stop_when")) {
        ph.stop_when = r.string(*w, at + ".stop_when");
        std::istringstream in(ph.stop_when);
        std::string quantity, op;
        double value = 0;
        if (!(in >> quantity >> op >> value) || op != "<" ||
            (quantity != "kinetic_energy" && quantity != "max_speed" &&
             quantity != "biofilm_max_speed" && quantity != "tip_speed") ||
            !(value > 0))
          r.fail(w, at + ".stop_when",
                 "\"" + ph.stop_when +
                     "\" is not a stop rule; write \"kinetic_energy < 1e-6\", "
                     "\"max_speed < 1e-4\", \"biofilm_max_speed < 1e-6\" or \"tip_speed < "
                     "1e-6\" (a positive value, in the monitor's units)");
        if ((quantity == "biofilm_max_speed" || quantity == "tip_speed") && !c.has_solid)
          r.fail(w, at + ".stop_when", quantity + " is the biofilm's, but the case has none");
        ph.stop_quantity = quantity;
        ph.stop_below = value;
      }
      if (const auto* m = entry.get("min_duration")) {
        ph.min_duration = r.number(*m, at + ".min_duration");
        if (ph.stop_when.empty())
          r.fail(m, at + ".min_duration",
                 "holds back the stop rule, but this phase has no stop_when");
        if (!(ph.min_duration >= 0))
          r.fail(m, at + ".min_duration", "must be >= 0 s");
        if (ph.duration > 0 && ph.min_duration >= ph.duration)
          r.fail(m, at + ".min_duration",
                 "must be shorter than the phase's duration, or the stop rule is never checked");
      }
      if (const auto* hold = entry.get("stop_hold")) {
        ph.stop_hold = r.number(*hold, at + ".stop_hold");
        if (ph.stop_when.empty())
          r.fail(hold, at + ".stop_hold",
                 "is how long the stop rule must hold, but this phase has "
                 "no stop_when");
        if (!(ph.stop_hold >= 0) || !std::isfinite(ph.stop_hold))
          r.fail(hold, at + ".stop_hold", "must be >= 0 s");
      }
      if (i + 1 < ps->size() && ph.duration == 0 && ph.stop_when.empty())
        r.fail(&entry, at, "needs a duration or a stop_when, or the phases after it never start");
      const auto* walls = entry.get("walls");
      const auto* wv = entry.get("wall_velocity");
      if (bool(walls) != bool(wv))
        r.fail(walls ? walls : wv, at, "walls and wall_velocity go together");
      if (walls) {
        ph.walls = r.string(*walls, at + ".walls");
        const auto it = std::find_if(c.geometry.begin(), c.geometry.end(),
                                     [&](const GeometryItem& g) { return g.name == ph.walls; });
        if (it == c.geometry.end() || it->type != "walls")
          r.fail(walls, at + ".walls",
                 "no [[geometry]] walls named \"" + ph.walls + "\" (give one a name = ...)");
        r.array(*wv, at + ".wall_velocity", std::size_t(dim),
                [&](const toml::node& e, std::size_t j) {
                  ph.wall_velocity[j] = r.number(e, at + ".wall_velocity");
                });
      }
      const auto* flux = entry.get("flux");
      const auto* relax = entry.get("flux_relaxation");
      if (bool(flux) != bool(relax))
        r.fail(flux ? flux : relax, at, "flux and flux_relaxation go together");
      if (const auto* axis = entry.get("flux_axis"); axis && !flux)
        r.fail(axis, at + ".flux_axis", "names the axis of a flux, but this phase has no flux");
      if (flux) {
        ph.flux = r.number(*flux, at + ".flux");
        if (!std::isfinite(ph.flux))
          r.fail(flux, at + ".flux", "must be finite");
        ph.flux_relaxation = r.number(*relax, at + ".flux_relaxation");
        if (!(ph.flux_relaxation > 0) || !std::isfinite(ph.flux_relaxation))
          r.fail(relax, at + ".flux_relaxation", "must be > 0 s");
        std::string axis = "x";
        if (const auto* a = entry.get("flux_axis"))
          axis = r.string(*a, at + ".flux_axis");
        const std::string axes = std::string("xyz").substr(0, std::size_t(dim));
        const auto k = axes.find(axis);
        if (axis.size() != 1 || k == std::string::npos)
          r.fail(entry.get("flux_axis"), at + ".flux_axis",
                 "\"" + axis + "\" is not an axis of this " + std::to_string(dim) + "D case");
        ph.flux_axis = int(k);
        if (!c.periodic[k])
          r.fail(entry.get("flux_axis") ? entry.get("flux_axis") : flux, at + ".flux",
                 "a flux drive needs a periodic axis: domain.periodic is false along " + axis);
        if (!c.has_fluid)
          r.fail(flux, at + ".flux", "drives the fluid, but the case has none");
      }
      c.phases.push_back(ph);
    }
  }

  // [run]
  if (!get("run", "end_time"))
    r.fail_missing("run.end_time", "required (simulated time in s)");
  num("run", "end_time", c.end_time);
  if (!(c.end_time > 0))
    r.fail(get("run", "end_time"), "run.end_time", "must be > 0 s");
  num("run", "time_step_safety", c.time_step_safety);
  if (!(c.time_step_safety > 0 && c.time_step_safety <= 1))
    r.fail(get("run", "time_step_safety"), "run.time_step_safety", "must lie in (0, 1]");
  num("run", "skin", c.skin);
  if (!(c.skin >= 0 && c.skin <= 1))
    r.fail(get("run", "skin"), "run.skin", "must lie in [0, 1] (a fraction of dx)");
  if (const auto* n = get("run", "max_steps")) {
    const auto m = r.integer(*n, "run.max_steps");
    if (m < 0)
      r.fail(n, "run.max_steps", "must be >= 0");
    c.max_steps = std::uint64_t(m);
  }

  // [output]
  str("output", "directory", c.output_directory);
  num("output", "every", c.output_every);
  if (c.output_every < 0)
    r.fail(get("output", "every"), "output.every", "must be >= 0 s");
  num("output", "monitor_every", c.monitor_every);
  if (c.monitor_every < 0)
    r.fail(get("output", "monitor_every"), "output.monitor_every", "must be >= 0 s");
  num("output", "checkpoint_every", c.checkpoint_every);
  if (c.checkpoint_every < 0)
    r.fail(get("output", "checkpoint_every"), "output.checkpoint_every", "must be >= 0 s");
  if (const auto* n = get("output", "fields")) {
    c.output_fields.clear();
    r.array(*n, "output.fields", 0, [&](const toml::node& e, std::size_t) {
      const std::string f = r.string(e, "output.fields");
      if (std::find(output_field_names().begin(), output_field_names().end(), f) ==
          output_field_names().end()) {
        const std::string hint = nearest(f, output_field_names());
        r.fail(&e, "output.fields",
               "unknown field \"" + f + "\"" +
                   (hint.empty() ? std::string() : "; did you mean \"" + hint + "\"?"));
      }
      c.output_fields.push_back(f);
    });
  }

  // memory: the particles the geometry makes (boxes, domes, wall layers; an estimate from
  // their volumes), times the bytes a particle holds (every field, plus the sort's copies),
  // against the machine's memory
  double particles = 0;
  const double cell = std::pow(c.dx, dim);
  for (const auto& g : c.geometry) {
    double vol = 1, surface = 0;
    for (int a = 0; a < dim; ++a)
      vol *= g.upper[a] - g.lower[a];
    if (g.type == "half_ellipsoid")
      vol *= dim == 2 ? std::acos(-1.0) / 4 : std::acos(-1.0) / 6; // of its bounding box
    if (g.type == "walls") {
      for (int a = 0; a < dim; ++a)
        surface += 2 * vol / (g.upper[a] - g.lower[a]);
      vol = surface * g.layers * c.dx;
    }
    particles += vol / cell;
  }
  const double bytes_per_particle =
      (dim == 3 ? 80.0 : 50.0) * (c.precision == "float" ? 4 : 8) * 1.5;
  const double need = particles * bytes_per_particle;
  const double have = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGE_SIZE));
  if (have > 0 && need > 0.8 * have) {
    std::ostringstream m;
    m.precision(3);
    m << fmt_double(c.dx) << " m makes about " << particles << " particles, about "
      << need / double(1ull << 30) << " GiB: more memory than the machine has ("
      << have / double(1ull << 30) << " GiB; the run would need less than 80 % of it)";
    r.fail(get("resolution", "dx"), "resolution.dx", m.str());
  }
  return c;
}

Case load_case(const std::filesystem::path& file, const std::vector<std::string>& overrides) {
  std::ifstream in(file);
  if (!in)
    throw CaseError(file.string() + ": cannot open the case file");
  std::stringstream text;
  text << in.rdbuf();
  return parse_case(text.str(), file.string(), overrides);
}

std::string Case::fingerprint() const {
  std::istringstream in(describe());
  std::string line, out;
  while (std::getline(in, line))
    if (line.rfind("run.end_time", 0) != 0 && line.rfind("run.max_steps", 0) != 0 &&
        line.rfind("output.", 0) != 0)
      out += line + "\n";
  return out;
}

std::string Case::fingerprint_mismatch(const std::string& saved) const {
  auto lines = [](const std::string& text) {
    std::vector<std::string> out;
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);)
      out.push_back(line);
    return out;
  };
  auto key = [](const std::string& line) { return line.substr(0, line.find(" = ")); };
  const auto old_lines = lines(saved);
  std::set<std::string> old_keys;
  for (const auto& l : old_lines)
    old_keys.insert(key(l));
  std::set<std::string> defaults;
  for (const auto& l : lines(Case{}.fingerprint()))
    defaults.insert(l);
  std::vector<std::string> mine;
  for (const auto& l : lines(fingerprint()))
    if (old_keys.count(key(l)) || !defaults.count(l))
      mine.push_back(l);
  for (std::size_t i = 0; i < std::max(old_lines.size(), mine.size()); ++i) {
    const std::string a = i < old_lines.size() ? old_lines[i] : "",
                      b = i < mine.size() ? mine[i] : "";
    if (a != b && !b.empty() && !old_keys.count(key(b)))
      return "case: '" + b + "'; the checkpoint is older than this key, and ran with its default";
    if (a != b)
      return "checkpoint: '" + a + "', case: '" + b + "'";
  }
  return "";
}

std::string Case::describe() const {
  std::ostringstream s;
  auto v = [&](const std::array<double, 3>& a) {
    std::ostringstream o;
    o << "[";
    for (int i = 0; i < dimension; ++i)
      o << (i ? ", " : "") << fmt_double(a[i]);
    o << "]";
    return o.str();
  };
  s << "case.name = \"" << name << "\"\n"
    << "case.dimension = " << dimension << "\n"
    << "case.precision = \"" << precision << "\"\n"
    << "domain.lower = " << v(domain_lower) << " m\n"
    << "domain.upper = " << v(domain_upper) << " m\n"
    << "domain.periodic = [";
  for (int i = 0; i < dimension; ++i)
    s << (i ? ", " : "") << (periodic[i] ? "true" : "false");
  s << "]\n"
    << "resolution.dx = " << fmt_double(dx) << " m\n"
    << "resolution.h_over_dx = " << fmt_double(h_over_dx) << "\n"
    << "resolution.kernel = \"" << kernel << "\"\n"
    << "fluid.density = " << fmt_double(fluid_density) << " kg/m^3\n"
    << "fluid.viscosity = " << fmt_double(fluid_viscosity) << " Pa s\n"
    << "fluid.sound_speed = " << fmt_double(sound_speed) << " m/s"
    << (sound_speed == 0 ? " (derived)" : "") << "\n"
    << "fluid.max_speed = " << fmt_double(max_speed) << " m/s\n"
    << "fluid.depth = " << fmt_double(depth) << " m\n"
    << "fluid.viscous_form = \"" << viscous_form << "\"\n"
    << "fluid.initial_pressure = \"" << initial_pressure << "\"\n"
    << "solid.density = " << fmt_double(solid_density) << " kg/m^3\n"
    << "solid.youngs_modulus = " << fmt_double(youngs_modulus) << " Pa\n"
    << "solid.shear_modulus = " << fmt_double(shear_modulus) << " Pa\n"
    << "solid.poisson_ratio = " << fmt_double(poisson_ratio) << "\n"
    << "solid.max_poisson_ratio = " << fmt_double(max_poisson_ratio) << "\n"
    << "solid.plane = \"" << plane << "\"\n"
    << "solid.alpha = " << fmt_double(av_alpha) << "\n"
    << "solid.beta = " << fmt_double(av_beta) << "\n"
    << "solid.artificial_stress = " << (artificial_stress ? "true" : "false") << "\n"
    << "solid.stress_epsilon = " << fmt_double(stress_epsilon) << "\n"
    << "solid.stress_exponent = " << stress_exponent << "\n"
    << "solid.correct_gradient = " << (correct_gradient ? "true" : "false") << "\n"
    << "solid.formulation = \"" << formulation << "\"\n"
    << "solid.hourglass = " << fmt_double(hourglass) << "\n"
    << "solid.h_over_dx = " << fmt_double(solid_h_over_dx)
    << (solid_h_over_dx == 0 ? " (the resolution's)" : "") << "\n"
    << "solid.reference_pressure = \"" << reference_pressure << "\"\n"
    << "solid.interface_divergence = \"" << interface_divergence << "\"\n"
    << "solid.viscous_coupling = " << (viscous_coupling ? "true" : "false") << "\n"
    << "solid.interface_acceleration = " << (interface_acceleration ? "true" : "false") << "\n"
    << "solid.sub_cycle = " << (sub_cycle_solid ? "true" : "false") << "\n"
    << "forces.gravity = " << v(gravity) << " m/s^2\n"
    << "forces.body_force = " << v(body_force) << " m/s^2\n"
    << "forces.ramp_time = " << fmt_double(ramp_time) << " s\n"
    << "forces.damping = " << fmt_double(damping) << " 1/s\n"
    << "forces.hydrostatic_split = " << (hydrostatic_split ? "true" : "false") << "\n"
    << "run.end_time = " << fmt_double(end_time) << " s\n"
    << "run.time_step_safety = " << fmt_double(time_step_safety) << "\n"
    << "run.skin = " << fmt_double(skin) << " dx\n"
    << "run.max_steps = " << max_steps << "\n"
    << "output.directory = \"" << output_directory << "\"\n"
    << "output.every = " << fmt_double(output_every) << " s\n"
    << "output.monitor_every = " << fmt_double(monitor_every) << " s\n"
    << "output.checkpoint_every = " << fmt_double(checkpoint_every) << " s\n"
    << "output.fields = [";
  for (std::size_t i = 0; i < output_fields.size(); ++i)
    s << (i ? ", " : "") << "\"" << output_fields[i] << "\"";
  s << "]\n";
  for (std::size_t i = 0; i < geometry.size(); ++i) {
    const auto& g = geometry[i];
    s << "geometry[" << i << "] = " << (g.name.empty() ? "" : "\"" + g.name + "\" ") << g.type
      << (g.type != "walls" ? " of " + g.phase : "") << (g.anchored ? " (anchored)" : "")
      << " from " << v(g.lower) << " to " << v(g.upper) << " m";
    if (g.type == "walls") {
      s << ", " << g.layers << " layers on";
      for (const auto& side : g.sides)
        s << " " << side;
    }
    s << ", velocity " << v(g.velocity) << " m/s\n";
  }
  for (std::size_t i = 0; i < phases.size(); ++i) {
    const auto& p = phases[i];
    s << "phase[" << i << "] = \"" << p.name << "\", duration " << fmt_double(p.duration) << " s"
      << (p.stop_when.empty() ? "" : ", stop when " + p.stop_when)
      << (p.stop_hold > 0 ? " for " + fmt_double(p.stop_hold) + " s" : "")
      << (p.min_duration > 0 ? " after " + fmt_double(p.min_duration) + " s" : "");
    if (!p.walls.empty())
      s << ", walls \"" << p.walls << "\" at " << v(p.wall_velocity) << " m/s";
    if (p.has_flux())
      s << ", flux " << fmt_double(p.flux) << (dimension == 2 ? " m^2/s" : " m^3/s") << " along "
        << char('x' + p.flux_axis) << " relaxed over " << fmt_double(p.flux_relaxation) << " s";
    s << "\n";
  }
  for (std::size_t i = 0; i < probes.size(); ++i) {
    const auto& p = probes[i];
    s << "probe[" << i << "] = \"" << p.name << "\", " << p.points.size() << " point(s) from "
      << v(p.points.front()) << " to " << v(p.points.back()) << " m, fields";
    for (const auto& f : p.fields)
      s << " " << f;
    s << ", every " << fmt_double(p.every) << " s\n";
  }
  return s.str();
}

} // namespace biosph::io
