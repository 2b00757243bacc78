// Case-file reading: TOML through toml++, then every key through its row of a parameter table
// (physics/schema.hpp), then the checks that look at several keys. Messages are
// "file:line: key: what".

#include "biosph/io/case_file.hpp"

#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

namespace biosph::io {

namespace schema = physics::schema;
using schema::BoundKey;
using schema::Type;

// --- The run's own tables --------------------------------------------------------------------

const schema::Table<CaseHeader>& CaseHeader::table() {
  using namespace schema;
  static const Table<CaseHeader> t{
      "case",
      {text("name", &CaseHeader::name,
            "names the output files (`<name>.xdmf`, `<name>_monitor.csv`): a word of letters, "
            "digits, `_`, `-` and `.`"),
       integer("dimension", &CaseHeader::dimension, between(2, 3), "", "2 or 3"),
       choice("precision", &CaseHeader::precision, {"double", "float"},
              "the arithmetic of the whole run")}};
  return t;
}

const schema::Table<RunParams>& RunParams::table() {
  using namespace schema;
  static const Table<RunParams> t{
      "run",
      {restart_may_change(
           required(number("end_time", &RunParams::end_time, positive(), "s", "simulated time"))),
       number("time_step_safety", &RunParams::time_step_safety, between(0, 1, true, false), "",
              "factor on the Eq. 40 step"),
       number("skin", &RunParams::skin, between(0, 1), "dx", "re-sort distance, in dx"),
       restart_may_change(integer("max_steps", &RunParams::max_steps, at_least(0), "",
                                  "stop after this many steps (0: no limit)"))}};
  return t;
}

const schema::Table<OutputParams>& OutputParams::table() {
  using namespace schema;
  using O = OutputParams;
  static const Table<O> t{
      "output",
      {restart_may_change(
           text("directory", &O::directory, "where the run writes (`--out` overrides it)")),
       restart_may_change(number("every", &O::every, at_least(0), "s",
                                 "snapshot interval (0: the first and the last state only)")),
       restart_may_change(text_list("fields", &O::fields, {},
                                    "the snapshot's fields (the position is always written): "
                                    "those of the modules the case runs, see below")),
       restart_may_change(number("monitor_every", &O::monitor_every, at_least(0), "s",
                                 "monitor CSV interval (0: at every snapshot)")),
       restart_may_change(
           number("checkpoint_every", &O::checkpoint_every, at_least(0), "s",
                  "checkpoint interval (0: only at the end of the run and on SIGINT)"))}};
  return t;
}

namespace {

// [[geometry]], [[probe]] and [[phase]] entries: their keys through tables too; what depends on
// several keys is checked after.
const schema::Table<GeometryItem>& geometry_table() {
  using namespace schema;
  using G = GeometryItem;
  static const Table<G> t{
      "geometry",
      {default_doc(text("name", &G::name, "optional; a `[[phase]]` refers to walls by it"), "none"),
       required(choice("type", &G::type, {"box", "half_ellipsoid", "walls"},
                       "a lattice block of particles, a dome of particles on a base plane (a "
                       "colony), or dummy wall layers")),
       default_doc(vector("lower", &G::lower, "m",
                          "box, walls (required): the box; for walls, the region they surround"),
                   "required (box, walls)"),
       default_doc(vector("upper", &G::upper, "m", "its upper corner"), "required (box, walls)"),
       default_doc(vector("centre", &G::centre, "m", "half_ellipsoid (required): the base centre"),
                   "required (half_ellipsoid)"),
       default_doc(
           vector("semi_axes", &G::semi_axes, "m", "half_ellipsoid (required): the semi-axes"),
           "required (half_ellipsoid)"),
       choice("axis", &G::axis, {"x", "y", "z"}, "half_ellipsoid: the axis it rises along"),
       choice("phase", &G::phase, {"fluid", "biofilm"}, "box and half_ellipsoid"),
       flag("anchored", &G::anchored,
            "biofilm only: the particles are held fixed (a clamp, a root on the substratum)"),
       default_doc(
           vector("velocity", &G::velocity, "m/s",
                  "initial velocity of a box; the velocity of a moving wall (a Couette plate)"),
           "0"),
       integer("layers", &G::layers, between(1, 10), "",
               "walls only: at least 2h thick (MODEL.md sec. 7)"),
       default_doc(
           text_list("sides", &G::sides, {},
                     "walls only (required): which sides of the region get walls, of \"x-\", "
                     "\"x+\", \"y-\", \"y+\", \"z-\", \"z+\""),
           "required (walls)")}};
  return t;
}

// A probe's line (from, to, count) before it becomes points.
struct ProbeEntry {
  Probe probe;
  std::array<double, 3> from{}, to{};
  std::int64_t count = 0;
};
const schema::Table<ProbeEntry>& probe_table() {
  using namespace schema;
  using P = ProbeEntry;
  static const std::vector<std::string> names{"velocity", "pressure", "density"};
  Key<P> fields{key_info("fields", Type::text_list, "", "what to interpolate"),
                [](P& p, const Value& v) {
                  p.probe.fields.clear();
                  for (const auto& s : std::get<std::vector<std::string>>(v))
                    p.probe.fields.push_back(physics::ProbeField(
                        std::find(names.begin(), names.end(), s) - names.begin()));
                },
                [](const P& p) {
                  std::vector<std::string> out;
                  for (const auto f : p.probe.fields)
                    out.push_back(names[std::size_t(f)]);
                  return Value(out);
                }};
  fields.info.choices = names;
  static const Table<P> t{
      "probe",
      {Key<P>{key_info("name", Type::text, "", "names the CSV: `<case>_probe_<name>.csv`"),
              [](P& p, const Value& v) { p.probe.name = std::get<std::string>(v); },
              [](const P& p) { return Value(p.probe.name); }},
       default_doc(Key<P>{key_info("points", Type::points, "m", "a point probe: these points"),
                          [](P& p, const Value& v) {
                            p.probe.points = std::get<std::vector<std::array<double, 3>>>(v);
                          },
                          [](const P& p) { return Value(p.probe.points); }},
                   "none"),
       default_doc(vector("from", &P::from, "m", "a line probe: its first point"), "none"),
       default_doc(vector("to", &P::to, "m", "a line probe: its last point"), "none"),
       default_doc(integer("count", &P::count, between(2, 100000), "",
                           "a line probe: this many points evenly from `from` to `to`"),
                   "none"),
       fields,
       Key<P>{
           key_info("every", Type::number, "s",
                    "sampling interval (0: the monitor's); a sample is taken at the first step at "
                    "or after each time",
                    at_least(0)),
           [](P& p, const Value& v) { p.probe.every = std::get<double>(v); },
           [](const P& p) { return Value(p.probe.every); }}}};
  return t;
}

const schema::Table<RunPhase>& phase_table() {
  using namespace schema;
  using R = RunPhase;
  static const Table<R> t{
      "phase",
      {text("name", &R::name, "printed when the phase starts"),
       default_doc(number("duration", &R::duration, positive(), "s",
                          "the phase ends this long after it started"),
                   "none"),
       default_doc(
           text(
               "stop_when", &R::stop_when,
               "`\"<quantity> < X\"`: the phase ends at the first monitor sample where this holds; "
               "the quantity is a monitor column of the modules the case runs (kinetic_energy, "
               "max_speed; biofilm_max_speed, tip_speed with a biofilm), X > 0 in its units"),
           "none"),
       number("min_duration", &R::min_duration, at_least(0), "s",
              "the stop rule is not checked before the phase is this old (needs `stop_when`)"),
       number("stop_hold", &R::stop_hold, at_least(0), "s",
              "the stop rule must hold at every monitor sample for this long before the phase "
              "ends (needs `stop_when`)"),
       default_doc(text("walls", &R::walls,
                        "a walls geometry's `name`: when the phase starts, its particles take "
                        "`wall_velocity`"),
                   "none"),
       default_doc(vector("wall_velocity", &R::wall_velocity, "m/s", "goes with `walls`"), "none"),
       default_doc(
           number("flux", &R::flux, any(), "m^2/s (2D), m^3/s (3D)",
                  "a flux drive: while the phase runs, a uniform driving acceleration holds the "
                  "fluid's volume flux along `flux_axis` at this"),
           "none"),
       choice("flux_axis", &R::flux_axis, {"x", "y", "z"}, "the axis of `flux`, a periodic one"),
       default_doc(number("flux_relaxation", &R::flux_relaxation, positive(), "s",
                          "goes with `flux`: errors relax over this time"),
                   "none")}};
  return t;
}

// --- Reading -----------------------------------------------------------------------------------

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
    if (d < best_d && c != key) {
      best_d = d;
      best = c;
    }
  }
  return best_d <= std::max<std::size_t>(2, key.size() / 3) ? best : std::string();
}

std::string quoted_list(const std::vector<std::string>& names) {
  std::string list;
  for (const auto& a : names)
    list += (list.empty() ? "" : ", ") + ("\"" + a + "\"");
  return list;
}

std::string fmt_double(double v) {
  return schema::format_number(v);
}

class Reader {
 public:
  explicit Reader(std::string file)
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

  double number(const toml::node& n, const std::string& key) const {
    if (auto v = n.value<double>(); v && (n.is_floating_point() || n.is_integer())) {
      if (!std::isfinite(*v))
        fail(&n, key, "must be a finite number, got " + fmt_double(*v));
      return *v;
    }
    fail(&n, key, "expected a number, got " + type_name(n));
  }
  std::string string(const toml::node& n, const std::string& key) const {
    if (auto v = n.value<std::string>(); v && n.is_string())
      return *v;
    fail(&n, key, "expected a string, got " + type_name(n));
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
  std::array<double, 3> point(const toml::node& n, const std::string& key, int dim) const {
    std::array<double, 3> x{};
    array(n, key, std::size_t(dim),
          [&](const toml::node& e, std::size_t i) { x[i] = number(e, key); });
    return x;
  }

  /// The value of node n for its row, checked against the row's type, range and choices.
  schema::Value value(const toml::node& n, const schema::KeyInfo& k, const std::string& key,
                      int dim) const {
    auto in_range = [&](double x, const std::string& shown) {
      if (!k.range.contains(x))
        fail(&n, key,
             "must " +
                 std::string(std::isfinite(k.range.lower) && std::isfinite(k.range.upper) ? "lie "
                                                                                          : "be ") +
                 k.range.text() + (k.unit.empty() ? "" : " " + k.unit) + ", got " + shown);
    };
    switch (k.type) {
    case Type::number: {
      const double x = number(n, key);
      in_range(x, fmt_double(x));
      return x;
    }
    case Type::integer: {
      const auto x = integer(n, key);
      in_range(double(x), std::to_string(x));
      return x;
    }
    case Type::boolean:
      return boolean(n, key);
    case Type::text:
      return string(n, key);
    case Type::choice: {
      const std::string s = string(n, key);
      if (std::find(k.choices.begin(), k.choices.end(), s) == k.choices.end())
        fail(&n, key, "\"" + s + "\" is not one of " + quoted_list(k.choices));
      return s;
    }
    case Type::vector:
      return point(n, key, dim);
    case Type::flags: {
      std::array<bool, 3> b{};
      array(n, key, std::size_t(dim),
            [&](const toml::node& e, std::size_t i) { b[i] = boolean(e, key); });
      return b;
    }
    case Type::text_list: {
      std::vector<std::string> list;
      array(n, key, 0, [&](const toml::node& e, std::size_t) {
        const std::string s = string(e, key);
        if (!k.choices.empty() &&
            std::find(k.choices.begin(), k.choices.end(), s) == k.choices.end()) {
          const std::string hint = nearest(s, k.choices);
          fail(&e, key,
               "\"" + s + "\" is not one of " + quoted_list(k.choices) +
                   (hint.empty() ? std::string() : "; did you mean \"" + hint + "\"?"));
        }
        list.push_back(s);
      });
      return list;
    }
    case Type::points: {
      std::vector<std::array<double, 3>> list;
      array(n, key, 0,
            [&](const toml::node& e, std::size_t) { list.push_back(point(e, key, dim)); });
      if (list.empty())
        fail(&n, key, "is empty");
      return list;
    }
    }
    fail(&n, key, "unknown type");
  }

  /// Every key of `table` (a section, or an array entry) must be one of `keys`; each one there
  /// is read into its member. `at` prefixes the names in messages ("fluid", "geometry[2]");
  /// `given` collects "at.key" of the keys read.
  void read(const toml::table& table, const std::vector<BoundKey>& keys, const std::string& at,
            int dim, std::vector<std::string>& given) const {
    std::vector<std::string> names;
    for (const auto& k : keys)
      names.push_back(k.info->name);
    for (auto&& [name, node] : table) {
      const std::string n(name.str());
      if (std::find(names.begin(), names.end(), n) == names.end()) {
        const std::string hint = nearest(n, names);
        fail(&node, at + "." + n,
             "unknown key" +
                 (hint.empty() ? std::string() : "; did you mean '" + at + "." + hint + "'?"));
      }
    }
    for (const auto& k : keys) {
      const std::string key = at + "." + k.info->name;
      if (const auto* node = table.get(k.info->name)) {
        k.set(value(*node, *k.info, key, dim));
        given.push_back(key);
      } else if (k.info->required && entry) {
        missing(&table, key, *k.info);
      }
    }
  }
  /// An array entry's required keys are checked as it is read (`entry`); a plain table's once
  /// everything else is, with missing().
  bool entry = false;
  [[noreturn]] void missing(const toml::node* n, const std::string& key,
                            const schema::KeyInfo& k) const {
    fail(n, key, "required (" + k.doc + (k.unit.empty() ? "" : " in " + k.unit) + ")");
  }

  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

// The plain tables of a case, bound to its members, in listing order: the run's own and every
// module's (a module's table may share a section with another's: the interface keys in
// [solid]).
std::vector<BoundKey> plain_keys(Case& c) {
  std::vector<BoundKey> keys;
  auto add = [&](auto&& bound) { keys.insert(keys.end(), bound.begin(), bound.end()); };
  add(schema::bind(CaseHeader::table(), c.header));
  add(schema::bind(physics::Domain::table(), c.domain));
  add(schema::bind(physics::Resolution::table(), c.resolution));
  // a module's own section first, then a coupling's keys in another's section ([solid]'s
  // interface keys after the solid's)
  for (const bool own : {true, false})
    c.modules.for_each([&](auto& m, bool) {
      const auto& table = std::remove_reference_t<decltype(m)>::params_type::table();
      if ((table.section == m.name) == own)
        add(schema::bind(table, m.params));
    });
  add(schema::bind(physics::Forces::table(), c.forces));
  add(schema::bind(RunParams::table(), c.run));
  add(schema::bind(OutputParams::table(), c.output));
  // the sections in the order they first appear
  std::vector<std::string> order;
  for (const auto& k : keys)
    if (std::find(order.begin(), order.end(), k.section) == order.end())
      order.push_back(k.section);
  std::stable_sort(keys.begin(), keys.end(), [&](const BoundKey& a, const BoundKey& b) {
    return std::find(order.begin(), order.end(), a.section) <
           std::find(order.begin(), order.end(), b.section);
  });
  return keys;
}

std::vector<BoundKey> section_keys(const std::vector<BoundKey>& all, const std::string& section) {
  std::vector<BoundKey> out;
  for (const auto& k : all)
    if (k.section == section)
      out.push_back(k);
  return out;
}

std::vector<std::string> sections_of(const std::vector<BoundKey>& keys) {
  std::vector<std::string> out;
  for (const auto& k : keys)
    if (std::find(out.begin(), out.end(), k.section) == out.end())
      out.push_back(k.section);
  return out;
}

const std::vector<std::string> entry_tables{"geometry", "probe", "phase"};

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
  Case scratch;
  bool known = false;
  for (const auto& k : plain_keys(scratch))
    known = known || k.full_name() == key;
  if (!known) {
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

// Unknown tables first, then every plain key through its row; [case] first, since the other
// tables' vectors have case.dimension entries.
void read_plain_tables(const toml::table& root, const Reader& r, Case& c,
                       std::vector<std::string>& given) {
  const auto keys = plain_keys(c);
  const auto sections = sections_of(keys);
  std::vector<std::string> tables = sections;
  tables.insert(tables.end(), entry_tables.begin(), entry_tables.end());
  for (auto&& [k, v] : root) {
    const std::string table(k.str());
    if (std::find(entry_tables.begin(), entry_tables.end(), table) != entry_tables.end()) {
      if (!v.is_array_of_tables())
        r.fail(&v, table, "expected [[" + table + "]] entries");
      continue;
    }
    if (std::find(sections.begin(), sections.end(), table) == sections.end()) {
      const std::string hint = nearest(table, tables);
      r.fail(&v, table,
             "unknown table" + (hint.empty() ? std::string() : "; did you mean [" + hint + "]?"));
    }
    if (!v.is_table())
      r.fail(&v, table, "expected a table [" + table + "]");
  }
  const toml::table empty;
  auto table_of = [&](const std::string& s) {
    const auto* t = root[s].as_table();
    return t ? t : &empty;
  };
  r.read(*table_of("case"), section_keys(keys, "case"), "case", 2, given);
  for (const auto& s : sections)
    if (s != "case")
      r.read(*table_of(s), section_keys(keys, s), s, c.header.dimension, given);
}

// The case name names files in the output directory: a plain word, never a path.
void check_name(const toml::table& root, const Reader& r, const std::string& name) {
  const bool ok = !name.empty() && name.size() <= 200 && name != "." && name != ".." &&
                  std::all_of(name.begin(), name.end(), [](unsigned char ch) {
                    return std::isalnum(ch) || ch == '_' || ch == '-' || ch == '.';
                  });
  if (!ok)
    r.fail(root["case"]["name"].node(), "case.name",
           "\"" + name +
               "\" is not a name for output files: use letters, digits, '_', '-' and "
               "'.' (no path, not empty)");
}

void check_domain_and_resolution(const toml::table& root, const Reader& r, const Case& c) {
  const int dim = c.header.dimension;
  for (int a = 0; a < dim; ++a)
    if (!(c.domain.upper[a] > c.domain.lower[a]))
      r.fail(root["domain"]["upper"].node(), "domain.upper",
             "must exceed domain.lower on every axis (axis " + std::to_string(a) + ")");
  // a periodic axis maps the lattice onto itself only if its length is whole spacings
  // (docs/case-file.md, "The lattice"); else the particles meet across it off one spacing
  for (int a = 0; a < dim; ++a) {
    const double spacings = c.domain.length(a) / c.resolution.dx;
    if (c.domain.periodic[a] && std::abs(spacings - std::round(spacings)) > 1e-6)
      r.fail(root["resolution"]["dx"].node(), "resolution.dx",
             "the periodic domain is " + fmt_double(spacings) + " spacings long on axis " +
                 std::to_string(a) +
                 ": a periodic axis needs a whole number, or the particles meet across it " +
                 "at other than dx");
  }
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
    if (g.type == GeometryItem::Type::half_ellipsoid) {
      snap(g.centre[a], std::string("centre's ") + axis_name[a]);
      g.lower[a] = g.centre[a] - (a == g.axis ? 0 : g.semi_axes[a]);
      g.upper[a] = g.centre[a] + g.semi_axes[a];
    } else {
      snap(g.lower[a], std::string("face ") + axis_name[a] + "-");
      snap(g.upper[a], std::string("face ") + axis_name[a] + "+");
    }
  }
}

// The keys that go with a type, and those that must be there.
void check_geometry_keys(const toml::table& entry, const Reader& r, const std::string& at,
                         const GeometryItem& item) {
  auto refuse = [&](std::initializer_list<const char*> keys, const std::string& why) {
    for (const char* k : keys)
      if (entry.get(k))
        r.fail(entry.get(k), at + "." + k, why);
  };
  auto need = [&](std::initializer_list<const char*> keys) {
    for (const char* k : keys)
      if (!entry.get(k))
        r.fail(&entry, at + "." + k, "required");
  };
  if (item.type == GeometryItem::Type::half_ellipsoid) {
    refuse({"lower", "upper", "layers", "sides"},
           "a half_ellipsoid is given by centre, semi_axes and axis");
    need({"centre", "semi_axes"});
  } else {
    refuse({"centre", "semi_axes", "axis"}, "belongs to a half_ellipsoid");
    need({"lower", "upper"});
  }
  if (item.type == GeometryItem::Type::walls) {
    refuse({"phase", "anchored"}, "walls have no phase and are always fixed in place");
    if (!entry.get("sides"))
      r.fail(&entry, at + ".sides", "required, e.g. [\"x-\", \"x+\", \"y-\"]");
  } else {
    refuse({"layers", "sides"}, "layers and sides belong to walls");
    if (item.anchored && item.phase != kernels::Phase::biofilm)
      r.fail(entry.get("anchored"), at + ".anchored", "only biofilm particles can be anchored");
  }
}

// Its region, inside the domain; for walls, the sides and the layers that must fit.
void check_geometry_region(const toml::table& entry, const Reader& r, const std::string& at,
                           GeometryItem& item, const Case& c) {
  const int dim = c.header.dimension;
  if (item.type == GeometryItem::Type::half_ellipsoid) {
    if (item.axis >= dim)
      r.fail(entry.get("axis"), at + ".axis",
             "\"" + std::string(1, char('x' + item.axis)) + "\" is not an axis of this case");
    for (int a = 0; a < dim; ++a) {
      if (!(item.semi_axes[a] > 0))
        r.fail(entry.get("semi_axes"), at + ".semi_axes", "must be > 0 on every axis");
      item.lower[a] = item.centre[a] - (a == item.axis ? 0 : item.semi_axes[a]);
      item.upper[a] = item.centre[a] + item.semi_axes[a];
    }
  }
  const bool walls = item.type == GeometryItem::Type::walls;
  for (int a = 0; a < dim; ++a) {
    if (!(item.upper[a] > item.lower[a]))
      r.fail(entry.get("upper"), at + ".upper", "must exceed lower on every axis");
    const double margin = walls ? 0 : 1e-12;
    if (item.lower[a] < c.domain.lower[a] - margin || item.upper[a] > c.domain.upper[a] + margin)
      r.fail(entry.get(item.type == GeometryItem::Type::half_ellipsoid ? "semi_axes" : "upper"), at,
             "lies outside the domain on axis " + std::to_string(a) + " ([" +
                 fmt_double(item.lower[a]) + ", " + fmt_double(item.upper[a]) + "] against [" +
                 fmt_double(c.domain.lower[a]) + ", " + fmt_double(c.domain.upper[a]) + "])");
  }
  if (!walls)
    return;
  if (item.sides.empty())
    r.fail(entry.get("sides"), at + ".sides", "is empty: give the sides that get walls");
  const auto* sides = entry.get("sides")->as_array();
  for (std::size_t k = 0; k < item.sides.size(); ++k) {
    const auto& side = item.sides[k];
    const bool ok = side.size() == 2 && (side[1] == '-' || side[1] == '+') &&
                    (side[0] == 'x' || side[0] == 'y' || (side[0] == 'z' && dim == 3));
    if (!ok)
      r.fail(sides->get(k), at + ".sides",
             "\"" + side + "\" is not a side (x-, x+, y-, y+" + (dim == 3 ? ", z-, z+" : "") + ")");
  }
  for (const auto& side : item.sides) { // the layers must fit in the domain
    const int axis = side[0] - 'x';
    const double reach = item.layers * c.resolution.dx;
    const double edge = side[1] == '-' ? item.lower[axis] - reach : item.upper[axis] + reach;
    if (edge < c.domain.lower[axis] - 1e-12 * reach || edge > c.domain.upper[axis] + 1e-12 * reach)
      r.fail(entry.get("sides"), at + ".sides",
             "the " + std::to_string(item.layers) + " wall layers on " + side + " reach " +
                 fmt_double(edge) + ", outside the domain [" + fmt_double(c.domain.lower[axis]) +
                 ", " + fmt_double(c.domain.upper[axis]) +
                 "]: widen the domain or use fewer layers");
  }
}

void read_geometry(const toml::table& root, Reader r, Case& c) {
  r.entry = true;
  const auto* g = root["geometry"].as_array();
  const int dim = c.header.dimension;
  for (std::size_t i = 0; g && i < g->size(); ++i) {
    const auto& entry = *g->get(i)->as_table();
    const std::string at = "geometry[" + std::to_string(i) + "]";
    GeometryItem item;
    item.line = int(entry.source().begin.line);
    std::vector<std::string> given;
    r.read(entry, schema::bind(geometry_table(), item), at, dim, given);
    if (!item.name.empty())
      for (const auto& other : c.geometry)
        if (other.name == item.name)
          r.fail(entry.get("name"), at + ".name", "\"" + item.name + "\" is used twice");
    check_geometry_keys(entry, r, at, item);
    check_geometry_region(entry, r, at, item, c);
    auto& shape = c.shape;
    if (item.type == GeometryItem::Type::walls)
      shape.has_walls = true;
    else
      (item.phase == kernels::Phase::fluid ? shape.has_fluid : shape.has_solid) = true;
    shape.has_anchored_solid = shape.has_anchored_solid || item.anchored;
    const GeometryItem as_written = item;
    snap_to_lattice(item, i, dim, c.resolution.dx, c.notes);
    for (int a = 0; a < dim; ++a) // both faces went to one lattice face
      if (item.type != GeometryItem::Type::half_ellipsoid && !(item.upper[a] > item.lower[a]))
        r.fail(entry.get("upper"), at,
               "holds no lattice point (k + 1/2) dx on axis " + std::to_string(a) + " ([" +
                   fmt_double(as_written.lower[a]) + ", " + fmt_double(as_written.upper[a]) +
                   "] with dx = " + fmt_double(c.resolution.dx) + "): it would make no particles");
    c.geometry.push_back(item);
  }
  if (!c.shape.has_fluid && !c.shape.has_solid)
    throw CaseError(r.file() + ": geometry: no [[geometry]] box or half_ellipsoid of particles: "
                               "nothing to simulate");
}

void read_probes(const toml::table& root, Reader r, Case& c) {
  r.entry = true;
  const auto* ps = root["probe"].as_array();
  const int dim = c.header.dimension;
  std::set<std::string> names;
  for (std::size_t i = 0; ps && i < ps->size(); ++i) {
    const auto& entry = *ps->get(i)->as_table();
    const std::string at = "probe[" + std::to_string(i) + "]";
    ProbeEntry p;
    p.probe.name = "probe" + std::to_string(i);
    p.probe.line = int(entry.source().begin.line);
    std::vector<std::string> given;
    r.read(entry, schema::bind(probe_table(), p), at, dim, given);
    auto& probe = p.probe;
    if (probe.name.empty() || probe.name.find_first_of("/\\ ") != std::string::npos ||
        probe.name == "." || probe.name == "..")
      r.fail(entry.get("name"), at + ".name", "must be a non-empty word (it names a file)");
    if (!names.insert(probe.name).second)
      r.fail(entry.get("name"), at + ".name", "\"" + probe.name + "\" is used twice");
    const bool line = entry.get("from") || entry.get("to") || entry.get("count");
    if (bool(entry.get("points")) == line)
      r.fail(&entry, at, "give either points = [[x, y], ...] or from, to and count");
    if (line) {
      if (!entry.get("from") || !entry.get("to") || !entry.get("count"))
        r.fail(&entry, at, "a line probe needs from, to and count");
      for (std::int64_t k = 0; k < p.count; ++k) {
        std::array<double, 3> x{};
        for (int a = 0; a < 3; ++a)
          x[a] = p.from[a] + (p.to[a] - p.from[a]) * double(k) / double(p.count - 1);
        probe.points.push_back(x);
      }
    }
    for (const auto& x : probe.points)
      for (int a = 0; a < dim; ++a)
        if (x[a] < c.domain.lower[a] || x[a] > c.domain.upper[a])
          r.fail(entry.get(line ? "from" : "points"), at + (line ? ".from" : ".points"),
                 "lies outside the domain on axis " + std::to_string(a));
    c.probes.push_back(probe);
  }
}

// "<quantity> < X" with a quantity this case's monitor has.
void read_stop_rule(const toml::table& entry, const Reader& r, const std::string& at, RunPhase& ph,
                    const Case& c) {
  const auto quantities = monitor_quantity_names(c.modules);
  std::istringstream in(ph.stop_when);
  std::string quantity, op, rest;
  double value = 0;
  const bool parsed = bool(in >> quantity >> op >> value) && op == "<" && !(in >> rest);
  std::vector<std::string> examples;
  for (const auto& q : quantities)
    examples.push_back("\"" + q + " < X\"");
  if (!parsed || !(value > 0) || !std::isfinite(value)) {
    std::string list;
    for (std::size_t k = 0; k < examples.size(); ++k)
      list += (k ? (k + 1 == examples.size() ? " or " : ", ") : "") + examples[k];
    r.fail(entry.get("stop_when"), at + ".stop_when",
           "\"" + ph.stop_when + "\" is not a stop rule; write " + list +
               " (X > 0, in the monitor's units)");
  }
  if (std::find(quantities.begin(), quantities.end(), quantity) == quantities.end()) {
    std::string owner; // a module the case does not run may have it
    c.modules.for_each([&](const auto& m, bool) {
      const auto q = std::remove_cvref_t<decltype(m)>::monitor_quantities();
      if (owner.empty() && std::find(q.begin(), q.end(), quantity) != q.end())
        owner = m.name;
    });
    r.fail(entry.get("stop_when"), at + ".stop_when",
           owner.empty() ? "\"" + quantity + "\" is not a monitor quantity of this case (" +
                               quoted_list(quantities) + ")"
                         : quantity + " is a quantity of the " + owner +
                               " module, which this case does not run");
  }
  ph.stop_quantity = quantity;
  ph.stop_below = value;
}

void check_phase(const toml::table& entry, const Reader& r, const std::string& at, RunPhase& ph,
                 const Case& c, bool last) {
  if (!ph.stop_when.empty())
    read_stop_rule(entry, r, at, ph, c);
  if (entry.get("min_duration")) {
    if (ph.stop_when.empty())
      r.fail(entry.get("min_duration"), at + ".min_duration",
             "holds back the stop rule, but this phase has no stop_when");
    if (ph.duration > 0 && ph.min_duration >= ph.duration)
      r.fail(entry.get("min_duration"), at + ".min_duration",
             "must be shorter than the phase's duration, or the stop rule is never checked");
  }
  if (entry.get("stop_hold") && ph.stop_when.empty())
    r.fail(entry.get("stop_hold"), at + ".stop_hold",
           "is how long the stop rule must hold, but this phase has no stop_when");
  if (!last && ph.duration == 0 && ph.stop_when.empty())
    r.fail(&entry, at, "needs a duration or a stop_when, or the phases after it never start");
  const auto* walls = entry.get("walls");
  const auto* wv = entry.get("wall_velocity");
  if (bool(walls) != bool(wv))
    r.fail(walls ? walls : wv, at, "walls and wall_velocity go together");
  if (walls) {
    const auto it = std::find_if(c.geometry.begin(), c.geometry.end(),
                                 [&](const GeometryItem& g) { return g.name == ph.walls; });
    if (it == c.geometry.end() || it->type != GeometryItem::Type::walls)
      r.fail(walls, at + ".walls",
             "no [[geometry]] walls named \"" + ph.walls + "\" (give one a name = ...)");
  }
  const auto* flux = entry.get("flux");
  const auto* relax = entry.get("flux_relaxation");
  if (bool(flux) != bool(relax))
    r.fail(flux ? flux : relax, at, "flux and flux_relaxation go together");
  if (const auto* axis = entry.get("flux_axis"); axis && !flux)
    r.fail(axis, at + ".flux_axis", "names the axis of a flux, but this phase has no flux");
  if (!flux)
    return;
  const int dim = c.header.dimension;
  const char axis = char('x' + ph.flux_axis);
  if (ph.flux_axis >= dim)
    r.fail(entry.get("flux_axis"), at + ".flux_axis",
           "\"" + std::string(1, axis) + "\" is not an axis of this " + std::to_string(dim) +
               "D case");
  if (!c.domain.periodic[std::size_t(ph.flux_axis)])
    r.fail(entry.get("flux_axis") ? entry.get("flux_axis") : flux, at + ".flux",
           "a flux drive needs a periodic axis: domain.periodic is false along " +
               std::string(1, axis));
  if (!c.shape.has_fluid)
    r.fail(flux, at + ".flux", "drives the fluid, but the case has none");
}

void read_phases(const toml::table& root, Reader r, Case& c) {
  r.entry = true;
  const auto* ps = root["phase"].as_array();
  for (std::size_t i = 0; ps && i < ps->size(); ++i) {
    const auto& entry = *ps->get(i)->as_table();
    const std::string at = "phase[" + std::to_string(i) + "]";
    RunPhase ph;
    ph.line = int(entry.source().begin.line);
    ph.name = "phase" + std::to_string(i);
    std::vector<std::string> given;
    r.read(entry, schema::bind(phase_table(), ph), at, c.header.dimension, given);
    check_phase(entry, r, at, ph, c, i + 1 == ps->size());
    c.phases.push_back(ph);
  }
}

// The checks that look at several sections or at the geometry: the modules', then the run's.
void check_case(const toml::table& root, const Reader& r, const Case& c) {
  auto node_of = [&](const std::string& key) -> const toml::node* {
    const auto dot = key.find('.');
    if (dot == std::string::npos)
      return nullptr;
    return root[key.substr(0, dot)][key.substr(dot + 1)].node();
  };
  auto report = [&](const schema::Problem& p) {
    if (const auto* n = node_of(p.key))
      r.fail(n, p.key, p.message);
    throw CaseError(r.file() + ": " + p.key + ": " + p.message);
  };
  if (c.forces.hydrostatic_split &&
      (c.forces.gravity_magnitude(c.header.dimension) == 0 || !c.shape.has_fluid))
    report({"forces.hydrostatic_split",
            std::string("splits off the fluid's hydrostatic pressure, but the case has no ") +
                (c.forces.gravity_magnitude(c.header.dimension) == 0 ? "gravity (forces.gravity)"
                                                                     : "fluid")});
  c.modules.for_each([&](const auto& m, bool) {
    if constexpr (requires { m.check(c.shape); })
      for (const auto& p : m.check(c.shape))
        report(p);
  });
  const auto names = output_field_names(c.modules);
  const auto* fields = root["output"]["fields"].as_array();
  for (std::size_t k = 0; k < c.output.fields.size(); ++k)
    if (std::find(names.begin(), names.end(), c.output.fields[k]) == names.end()) {
      const std::string hint = nearest(c.output.fields[k], names);
      r.fail(fields ? fields->get(k) : nullptr, "output.fields",
             "unknown field \"" + c.output.fields[k] + "\"" +
                 (hint.empty() ? std::string() : "; did you mean \"" + hint + "\"?") +
                 " (this case has " + quoted_list(names) + ")");
    }
}

// The particles the geometry makes (boxes, domes, wall layers; an estimate from their volumes),
// times the bytes a particle holds (every field, plus the sort's copies), against the memory.
void check_memory(const toml::table& root, const Reader& r, const Case& c) {
  const int dim = c.header.dimension;
  const double dx = c.resolution.dx;
  double particles = 0;
  for (const auto& g : c.geometry) {
    double vol = 1, surface = 0;
    for (int a = 0; a < dim; ++a)
      vol *= g.upper[a] - g.lower[a];
    if (g.type == GeometryItem::Type::half_ellipsoid)
      vol *= dim == 2 ? std::acos(-1.0) / 4 : std::acos(-1.0) / 6; // of its bounding box
    if (g.type == GeometryItem::Type::walls) {
      for (int a = 0; a < dim; ++a)
        surface += 2 * vol / (g.upper[a] - g.lower[a]);
      vol = surface * g.layers * dx;
    }
    particles += vol / std::pow(dx, dim);
  }
  const bool single = c.header.precision == Precision::single_precision;
  const double bytes_per_particle = (dim == 3 ? 80.0 : 50.0) * (single ? 4 : 8) * 1.5;
  const double need = particles * bytes_per_particle;
  const double have = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGE_SIZE));
  if (have > 0 && need > 0.8 * have) {
    std::ostringstream m;
    m.precision(3);
    m << fmt_double(dx) << " m makes about " << particles << " particles, about "
      << need / double(1ull << 30) << " GiB: more memory than the machine has ("
      << have / double(1ull << 30) << " GiB; the run would need less than 80 % of it)";
    r.fail(root["resolution"]["dx"].node(), "resolution.dx", m.str());
  }
}

std::string vector_text(const std::array<double, 3>& a, int dim) {
  std::ostringstream o;
  o << "[";
  for (int i = 0; i < dim; ++i)
    o << (i ? ", " : "") << fmt_double(a[i]);
  o << "]";
  return o.str();
}

std::string entry_lines(const Case& c) {
  std::ostringstream s;
  const int dim = c.header.dimension;
  auto v = [&](const std::array<double, 3>& a) { return vector_text(a, dim); };
  static const char* type_names[] = {"box", "half_ellipsoid", "walls"};
  for (std::size_t i = 0; i < c.geometry.size(); ++i) {
    const auto& g = c.geometry[i];
    const bool walls = g.type == GeometryItem::Type::walls;
    s << "geometry[" << i << "] = " << (g.name.empty() ? "" : "\"" + g.name + "\" ")
      << type_names[int(g.type)]
      << (walls                              ? ""
          : g.phase == kernels::Phase::fluid ? " of fluid"
                                             : " of biofilm")
      << (g.anchored ? " (anchored)" : "") << " from " << v(g.lower) << " to " << v(g.upper)
      << " m";
    if (walls) {
      s << ", " << g.layers << " layers on";
      for (const auto& side : g.sides)
        s << " " << side;
    }
    s << ", velocity " << v(g.velocity) << " m/s\n";
  }
  for (std::size_t i = 0; i < c.phases.size(); ++i) {
    const auto& p = c.phases[i];
    s << "phase[" << i << "] = \"" << p.name << "\", duration " << fmt_double(p.duration) << " s"
      << (p.stop_when.empty() ? "" : ", stop when " + p.stop_when)
      << (p.stop_hold > 0 ? " for " + fmt_double(p.stop_hold) + " s" : "")
      << (p.min_duration > 0 ? " after " + fmt_double(p.min_duration) + " s" : "");
    if (!p.walls.empty())
      s << ", walls \"" << p.walls << "\" at " << v(p.wall_velocity) << " m/s";
    if (p.has_flux())
      s << ", flux " << fmt_double(p.flux) << (dim == 2 ? " m^2/s" : " m^3/s") << " along "
        << char('x' + p.flux_axis) << " relaxed over " << fmt_double(p.flux_relaxation) << " s";
    s << "\n";
  }
  static const char* probe_names[] = {"velocity", "pressure", "density"};
  for (std::size_t i = 0; i < c.probes.size(); ++i) {
    const auto& p = c.probes[i];
    s << "probe[" << i << "] = \"" << p.name << "\", " << p.points.size() << " point(s) from "
      << v(p.points.front()) << " to " << v(p.points.back()) << " m, fields";
    for (const auto f : p.fields)
      s << " " << probe_names[int(f)];
    s << ", every " << fmt_double(p.every) << " s\n";
  }
  return s.str();
}

std::string markdown_rows(const std::vector<BoundKey>& keys, int dim) {
  std::ostringstream s;
  s << "| key | type | default | meaning |\n|---|---|---|---|\n";
  for (const auto& k : keys) {
    const auto& info = *k.info;
    std::string type;
    switch (info.type) {
    case Type::number:
      type = "number";
      break;
    case Type::integer:
      type = "integer";
      break;
    case Type::boolean:
      type = "bool";
      break;
    case Type::text:
      type = "string";
      break;
    case Type::choice:
      type = "one of " + quoted_list(info.choices);
      break;
    case Type::vector:
      type = "vector";
      break;
    case Type::flags:
      type = "vector of bool";
      break;
    case Type::text_list:
      type = info.choices.empty() ? "list of strings" : "list of " + quoted_list(info.choices);
      break;
    case Type::points:
      type = "list of vectors";
      break;
    }
    if ((info.type == Type::number || info.type == Type::integer) && info.range.bounded())
      type += " " + info.range.text();
    if (!info.unit.empty())
      type += " [" + info.unit + "]";
    std::string doc; // a '|' in a cell is escaped for Markdown
    for (const char ch : info.doc)
      doc += ch == '|' ? std::string("\\|") : std::string(1, ch);
    s << "| `" << info.name << "` | " << type << " | ";
    if (info.required)
      s << "required";
    else if (!info.default_doc.empty())
      s << info.default_doc;
    else
      s << '`' << schema::format(info, k.get(), dim) << '`';
    s << " | " << doc << " |\n";
  }
  return s.str();
}

} // namespace

bool GeometryItem::contains(const std::array<double, 3>& x, int dim) const {
  if (type == Type::box) {
    for (int a = 0; a < dim; ++a)
      if (x[a] < lower[a] || x[a] > upper[a])
        return false;
    return true;
  }
  if (type != Type::half_ellipsoid || x[std::size_t(axis)] < centre[std::size_t(axis)])
    return false;
  double r = 0;
  for (int a = 0; a < dim; ++a) {
    const double q = (x[a] - centre[a]) / semi_axes[a];
    r += q * q;
  }
  return r <= 1.0;
}

std::vector<std::string> schema_keys() {
  Case scratch;
  std::vector<std::string> keys;
  for (const auto& k : plain_keys(scratch))
    keys.push_back(k.full_name());
  GeometryItem g;
  for (const auto& k : schema::bind(geometry_table(), g))
    keys.push_back(k.full_name());
  ProbeEntry p;
  for (const auto& k : schema::bind(probe_table(), p))
    keys.push_back(k.full_name());
  RunPhase ph;
  for (const auto& k : schema::bind(phase_table(), ph))
    keys.push_back(k.full_name());
  return keys;
}

std::map<std::string, std::string> key_tables() {
  Case scratch;
  const auto keys = plain_keys(scratch);
  std::map<std::string, std::string> out;
  for (const auto& s : sections_of(keys))
    out[s] = markdown_rows(section_keys(keys, s), 3);
  GeometryItem g;
  out["geometry"] = markdown_rows(schema::bind(geometry_table(), g), 3);
  ProbeEntry p;
  p.probe.name = "probe<i>";
  out["probe"] = markdown_rows(schema::bind(probe_table(), p), 3);
  RunPhase ph;
  ph.name = "phase<i>";
  out["phase"] = markdown_rows(schema::bind(phase_table(), ph), 3);
  return out;
}

std::string with_key_tables(const std::string& doc) {
  const auto tables = key_tables();
  std::set<std::string> seen;
  const std::string open = "<!-- keys: ", close = "<!-- /keys -->";
  std::string out;
  std::size_t at = 0;
  for (std::size_t start; (start = doc.find(open, at)) != std::string::npos;) {
    const std::size_t name_end = doc.find(" -->\n", start);
    if (name_end == std::string::npos)
      throw std::invalid_argument("a keys marker without ' -->' at its line's end");
    const std::string section = doc.substr(start + open.size(), name_end - start - open.size());
    const auto table = tables.find(section);
    if (table == tables.end())
      throw std::invalid_argument("keys marker for an unknown section '" + section + "'");
    const std::size_t end = doc.find(close, name_end);
    if (end == std::string::npos)
      throw std::invalid_argument("keys marker for '" + section + "' is never closed");
    seen.insert(section);
    out += doc.substr(at, name_end + 5 - at) + table->second;
    at = end;
  }
  out += doc.substr(at);
  for (const auto& [section, table] : tables)
    if (!seen.count(section))
      throw std::invalid_argument("no keys marker for the section '" + section + "'");
  return out;
}

const std::vector<std::string>& probe_field_names() {
  static const std::vector<std::string> f{"velocity", "pressure", "density"};
  return f;
}

std::vector<std::string> output_field_names(const physics::Modules& modules) {
  std::vector<std::string> f{"position", "velocity", "acceleration", "mass",
                             "density",  "pressure", "phase",        "id"};
  modules.for_each([&](const auto& m, bool on) {
    if (on)
      for (const auto& name : std::remove_cvref_t<decltype(m)>::snapshot_fields())
        f.push_back(name);
  });
  return f;
}

std::vector<std::string> monitor_quantity_names(const physics::Modules& modules) {
  std::vector<std::string> q{"kinetic_energy", "max_speed"};
  modules.for_each([&](const auto& m, bool on) {
    if (on)
      for (const auto& name : std::remove_cvref_t<decltype(m)>::monitor_quantities())
        q.push_back(name);
  });
  return q;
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
  auto& shape = c.shape;
  read_plain_tables(root, r, c, shape.given);
  // missing values last, so that what is given is checked first; but the domain and dx now,
  // since the geometry needs them
  auto check_required = [&](bool geometry) {
    for (const auto& k : plain_keys(c))
      if (k.info->required && !shape.gave(k.full_name()) &&
          geometry == (k.section == "domain" || k.section == "resolution"))
        r.missing(nullptr, k.full_name(), *k.info);
  };
  check_required(true);
  check_name(root, r, c.header.name);
  check_domain_and_resolution(root, r, c);
  read_geometry(root, r, c);
  shape.dimension = c.header.dimension;
  shape.domain = c.domain;
  shape.resolution = c.resolution;
  shape.forces = c.forces;
  for (auto&& [k, v] : root)
    if (v.is_table())
      shape.sections.emplace_back(k.str());
  c.modules.enable_for(shape);
  check_case(root, r, c);
  read_probes(root, r, c);
  read_phases(root, r, c);
  check_required(false);
  check_memory(root, r, c);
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

std::string Case::describe() const {
  Case copy = *this; // plain_keys binds to the members it lists
  std::string s;
  for (const auto& k : plain_keys(copy))
    s += schema::describe_line(k, header.dimension) + "\n";
  return s + entry_lines(*this);
}

std::string Case::fingerprint() const {
  Case copy = *this;
  std::string s;
  for (const auto& k : plain_keys(copy))
    if (!k.info->restart_may_change)
      s += schema::describe_line(k, header.dimension) + "\n";
  return s + entry_lines(*this);
}

std::string Case::fingerprint_mismatch(const std::string& saved) const {
  // key -> line; the entries ("geometry[0] = ...") are keys of their own
  auto lines = [](const std::string& text) {
    std::map<std::string, std::string> out;
    std::vector<std::string> order;
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);)
      out[line.substr(0, line.find(" = "))] = line;
    return out;
  };
  const auto old_lines = lines(saved), mine = lines(fingerprint());
  Case defaults;
  defaults.header.dimension = header.dimension;
  const auto default_lines = lines(defaults.fingerprint());
  for (const auto& [key, line] : mine) {
    const auto old = old_lines.find(key);
    if (old == old_lines.end()) {
      const auto d = default_lines.find(key);
      if (d != default_lines.end() && d->second == line)
        continue; // a newer key at its default: what the older build did
      return "case: '" + line + "'; the checkpoint is older than this key, and ran with its " +
             "default";
    }
    if (old->second != line)
      return "checkpoint: '" + old->second + "', case: '" + line + "'";
  }
  for (const auto& [key, line] : old_lines)
    if (!mine.count(key))
      return "checkpoint: '" + line + "', case: no such key or entry";
  return "";
}

} // namespace biosph::io
