#include "biosph/physics/schema.hpp"

namespace biosph::physics::schema {

std::string format_number(double x) {
  std::ostringstream s;
  s.precision(10);
  s << x;
  return s.str();
}

std::string Range::text() const {
  const bool lo = std::isfinite(lower), hi = std::isfinite(upper);
  if (lo && hi)
    return "in " + std::string(lower_open ? "(" : "[") + format_number(lower) + ", " +
           format_number(upper) + (upper_open ? ")" : "]");
  if (lo)
    return (lower_open ? "> " : ">= ") + format_number(lower);
  if (hi)
    return (upper_open ? "< " : "<= ") + format_number(upper);
  return "";
}

std::string format(const KeyInfo& key, const Value& value, int dim) {
  std::ostringstream s;
  switch (key.type) {
  case Type::number:
    return format_number(std::get<double>(value));
  case Type::integer:
    return std::to_string(std::get<std::int64_t>(value));
  case Type::boolean:
    return std::get<bool>(value) ? "true" : "false";
  case Type::text:
  case Type::choice:
    return "\"" + std::get<std::string>(value) + "\"";
  case Type::vector: {
    const auto& v = std::get<std::array<double, 3>>(value);
    s << "[";
    for (int i = 0; i < dim; ++i)
      s << (i ? ", " : "") << format_number(v[std::size_t(i)]);
    s << "]";
    return s.str();
  }
  case Type::flags: {
    const auto& v = std::get<std::array<bool, 3>>(value);
    s << "[";
    for (int i = 0; i < dim; ++i)
      s << (i ? ", " : "") << (v[std::size_t(i)] ? "true" : "false");
    s << "]";
    return s.str();
  }
  case Type::points: {
    const auto& v = std::get<std::vector<std::array<double, 3>>>(value);
    s << "[";
    for (std::size_t i = 0; i < v.size(); ++i) {
      s << (i ? ", " : "") << "[";
      for (int a = 0; a < dim; ++a)
        s << (a ? ", " : "") << format_number(v[i][std::size_t(a)]);
      s << "]";
    }
    s << "]";
    return s.str();
  }
  case Type::text_list: {
    const auto& v = std::get<std::vector<std::string>>(value);
    s << "[";
    for (std::size_t i = 0; i < v.size(); ++i)
      s << (i ? ", " : "") << "\"" << v[i] << "\"";
    s << "]";
    return s.str();
  }
  }
  return "";
}

std::string describe_line(const BoundKey& key, int dim) {
  const Value v = key.get();
  std::string line = key.full_name() + " = " + format(*key.info, v, dim);
  if (!key.info->unit.empty())
    line += " " + key.info->unit;
  const bool zero = (key.info->type == Type::number && std::get<double>(v) == 0) ||
                    (key.info->type == Type::integer && std::get<std::int64_t>(v) == 0);
  if (zero && !key.info->zero_means.empty())
    line += " (" + key.info->zero_means + ")";
  return line;
}

} // namespace biosph::physics::schema
