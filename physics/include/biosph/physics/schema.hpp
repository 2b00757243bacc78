#pragma once
// Case parameters as tables (DESIGN.md "Modules"): next to each parameter struct, one row per
// case key with its name, member, type (an enum with its allowed names), range, unit and one
// line of doc. The struct's own initialisers are the only defaults. io reads case files through
// the rows (file:line errors, nearest-key hints), and the same rows give `biosph check`'s
// listing, the checkpoint fingerprint and the key tables of docs/case-file.md.
//
// A row is written once, with a builder that takes the member pointer:
//
//   schema::number("viscosity", &FluidParams::dynamic_viscosity, schema::at_least(0), "Pa s",
//                  "dynamic viscosity mu")
//   schema::choice("viscous_form", &FluidParams::viscous_form, viscous_forms, "...")
//
// and a table is the rows of one case section: Table<FluidParams>{"fluid", {...rows...}}.

#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace biosph::physics::schema {

/// What a key holds in the case file.
enum class Type {
  number,    ///< a real number (integers accepted), always finite
  integer,   ///< a whole number
  boolean,   ///< true or false
  text,      ///< a string
  choice,    ///< one of a list of names (an enum in the struct)
  vector,    ///< case.dimension numbers
  flags,     ///< case.dimension booleans
  text_list, ///< a list of strings
  points,    ///< a list of points of case.dimension numbers each
};

/// The allowed values of a number or an integer.
struct Range {
  double lower = -std::numeric_limits<double>::infinity();
  double upper = std::numeric_limits<double>::infinity();
  bool lower_open = false, upper_open = false;

  bool contains(double x) const {
    if (!std::isfinite(x))
      return false;
    const bool above = lower_open ? x > lower : x >= lower;
    const bool below = upper_open ? x < upper : x <= upper;
    return above && below;
  }
  bool bounded() const { return std::isfinite(lower) || std::isfinite(upper); }
  /// "> 0", ">= 0", "in [1, 3]", "in (0, 1]", or "" without bounds.
  std::string text() const;
};
inline Range any() {
  return {};
}
inline Range positive() {
  return {0, std::numeric_limits<double>::infinity(), true, false};
}
inline Range at_least(double a) {
  return {a, std::numeric_limits<double>::infinity(), false, false};
}
inline Range between(double a, double b, bool a_open = false, bool b_open = false) {
  return {a, b, a_open, b_open};
}

/// A value as read from a case file.
using Value =
    std::variant<double, std::int64_t, bool, std::string, std::array<double, 3>,
                 std::array<bool, 3>, std::vector<std::string>, std::vector<std::array<double, 3>>>;

/// Everything about a key but how it reaches its struct.
struct KeyInfo {
  std::string name; ///< within its section: "viscosity"
  Type type = Type::number;
  std::string unit;                 ///< SI unit, "" for pure numbers
  std::string doc;                  ///< one line for docs/case-file.md
  Range range;                      ///< number, integer
  std::vector<std::string> choices; ///< choice: the allowed names, in enum order
  bool required = false;            ///< a case file must give it
  /// Left out of the checkpoint fingerprint: a restart may change it (run.end_time, output.*).
  bool restart_may_change = false;
  /// Printed after the value when it is zero: `fluid.sound_speed = 0 m/s (derived)`.
  std::string zero_means;
  /// Printed as the default in the docs instead of the struct's value ("the resolution's").
  std::string default_doc;
};

/// A key's description from its first fields (the rest at their defaults).
inline KeyInfo key_info(std::string name, Type type, std::string unit, std::string doc,
                        Range range = {}) {
  KeyInfo k;
  k.name = std::move(name);
  k.type = type;
  k.unit = std::move(unit);
  k.doc = std::move(doc);
  k.range = range;
  return k;
}

/// A row: the key and how it reads and writes its member of P.
template <class P>
struct Key {
  KeyInfo info;
  std::function<void(P&, const Value&)> set;
  std::function<Value(const P&)> get;
};

/// The rows of one case section for parameter struct P.
template <class P>
struct Table {
  std::string section; ///< "fluid": the case file's [fluid]
  std::vector<Key<P>> keys;
};

/// A row bound to one instance of its struct, so that io handles every struct alike.
struct BoundKey {
  std::string section;
  const KeyInfo* info;
  std::function<void(const Value&)> set;
  std::function<Value()> get;
  std::string full_name() const { return section + "." + info->name; }
};
template <class P>
std::vector<BoundKey> bind(const Table<P>& table, P& params) {
  std::vector<BoundKey> out;
  for (const auto& k : table.keys)
    out.push_back({table.section, &k.info, [&k, &params](const Value& v) { k.set(params, v); },
                   [&k, &params] { return k.get(params); }});
  return out;
}

/// A value as the listing and the docs print it (numbers to 10 significant digits, vectors
/// with `dim` entries), without its unit.
std::string format(const KeyInfo& key, const Value& value, int dim);
/// "key = value unit (zero_means)": one line of `biosph check` and of the fingerprint.
std::string describe_line(const BoundKey& key, int dim);
/// A number as the messages print it (10 significant digits).
std::string format_number(double x);

/// A problem a module's cross-check found: the key it is about and what is wrong. io adds the
/// file and line.
struct Problem {
  std::string key; ///< "solid.shear_modulus", or "" for the case as a whole
  std::string message;
};

// --- Row builders ----------------------------------------------------------------------------

template <class P>
Key<P> number(std::string name, double P::*member, Range range, std::string unit, std::string doc) {
  return {key_info(std::move(name), Type::number, std::move(unit), std::move(doc), range),
          [member](P& p, const Value& v) { p.*member = std::get<double>(v); },
          [member](const P& p) { return Value(p.*member); }};
}
template <class P, class Int>
Key<P> integer(std::string name, Int P::*member, Range range, std::string unit, std::string doc) {
  return {key_info(std::move(name), Type::integer, std::move(unit), std::move(doc), range),
          [member](P& p, const Value& v) { p.*member = Int(std::get<std::int64_t>(v)); },
          [member](const P& p) { return Value(std::int64_t(p.*member)); }};
}
template <class P>
Key<P> flag(std::string name, bool P::*member, std::string doc) {
  return {key_info(std::move(name), Type::boolean, "", std::move(doc)),
          [member](P& p, const Value& v) { p.*member = std::get<bool>(v); },
          [member](const P& p) { return Value(p.*member); }};
}
template <class P>
Key<P> text(std::string name, std::string P::*member, std::string doc) {
  return {key_info(std::move(name), Type::text, "", std::move(doc)),
          [member](P& p, const Value& v) { p.*member = std::get<std::string>(v); },
          [member](const P& p) { return Value(p.*member); }};
}
/// An enum member, with its names in enum order (names[i] is E(i)).
template <class P, class E>
Key<P> choice(std::string name, E P::*member, std::vector<std::string> names, std::string doc) {
  Key<P> k{key_info(std::move(name), Type::choice, "", std::move(doc)), {}, {}};
  k.info.choices = std::move(names);
  k.set = [member, names = k.info.choices](P& p, const Value& v) {
    const auto& s = std::get<std::string>(v);
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == s)
        p.*member = E(i);
  };
  k.get = [member, names = k.info.choices](const P& p) {
    return Value(names.at(std::size_t(p.*member)));
  };
  return k;
}
template <class P>
Key<P> vector(std::string name, std::array<double, 3> P::*member, std::string unit,
              std::string doc) {
  return {key_info(std::move(name), Type::vector, std::move(unit), std::move(doc)),
          [member](P& p, const Value& v) { p.*member = std::get<std::array<double, 3>>(v); },
          [member](const P& p) { return Value(p.*member); }};
}
template <class P>
Key<P> flags(std::string name, std::array<bool, 3> P::*member, std::string doc) {
  return {key_info(std::move(name), Type::flags, "", std::move(doc)),
          [member](P& p, const Value& v) { p.*member = std::get<std::array<bool, 3>>(v); },
          [member](const P& p) { return Value(p.*member); }};
}
template <class P>
Key<P> text_list(std::string name, std::vector<std::string> P::*member,
                 std::vector<std::string> allowed, std::string doc) {
  Key<P> k{key_info(std::move(name), Type::text_list, "", std::move(doc)),
           [member](P& p, const Value& v) { p.*member = std::get<std::vector<std::string>>(v); },
           [member](const P& p) { return Value(p.*member); }};
  k.info.choices = std::move(allowed);
  return k;
}

template <class P>
Key<P> points(std::string name, std::vector<std::array<double, 3>> P::*member, std::string unit,
              std::string doc) {
  return {key_info(std::move(name), Type::points, std::move(unit), std::move(doc)),
          [member](P& p, const Value& v) {
            p.*member = std::get<std::vector<std::array<double, 3>>>(v);
          },
          [member](const P& p) { return Value(p.*member); }};
}

/// Modifiers on a row, in the builder's result: required(number(...)).
template <class P>
Key<P> required(Key<P> k) {
  k.info.required = true;
  return k;
}
template <class P>
Key<P> restart_may_change(Key<P> k) {
  k.info.restart_may_change = true;
  return k;
}
template <class P>
Key<P> zero_means(Key<P> k, std::string what) {
  k.info.zero_means = std::move(what);
  return k;
}
template <class P>
Key<P> default_doc(Key<P> k, std::string what) {
  k.info.default_doc = std::move(what);
  return k;
}
/// A number that is not a member of its own: `set(P&, double)` stores what it means (E from a
/// shear modulus G), `get(const P&)` gives the value the listing shows.
template <class P, class Set, class Get>
Key<P> derived_number(std::string name, Set set, Get get, Range range, std::string unit,
                      std::string doc) {
  return {key_info(std::move(name), Type::number, std::move(unit), std::move(doc), range),
          [set](P& p, const Value& v) { set(p, std::get<double>(v)); },
          [get](const P& p) { return Value(double(get(p))); }};
}
/// Replaces how the listing reads a member (its resolved value: E given G).
template <class P, class Get>
Key<P> listed_as(Key<P> k, Get get) {
  k.get = [get](const P& p) { return Value(get(p)); };
  return k;
}

} // namespace biosph::physics::schema
