#include "biosph/graph/pipeline.hpp"

#include <array>

namespace biosph::graph::detail {

namespace {
template <class... Ts>
constexpr std::array<const char*, sizeof...(Ts)> names_of(kernels::FieldList<Ts...>) {
  return {Ts::name...};
}
} // namespace

const char* field_name(int id) {
  static constexpr auto names = names_of(kernels::AllFields{});
  return id >= 0 && id < int(names.size()) ? names[id] : "?";
}

} // namespace biosph::graph::detail
