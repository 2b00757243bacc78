#pragma once
// Stages (DESIGN.md "Stages and the graph"): a stage is a small value type that declares the
// view it works on -- so the fields it reads (In<Tag>) and writes (Out<Tag>) -- and is callable
// on that view, a neighbour provider and a block of cells. It knows no threads: graph/ runs
// it over cell blocks in parallel, a host code may call it from its own loop.

#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/fields.hpp"
#include "biosph/kernels/gather.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/physics/fields.hpp"

#include <array>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <utility>

namespace biosph::physics {

using kernels::CellBlock;

/// The clock of the step a stage runs in.
struct StepInfo {
  double time = 0; ///< simulated time at the start of the step [s]
  double dt = 0;   ///< step size [s]
  std::uint64_t step = 0;
  /// A uniform driving acceleration over this step [m/s^2], set between steps by a flux drive
  /// (physics/flux_drive.hpp); BodyForce adds it to g. Zero without one.
  std::array<double, 3> drive{};
};

/// How a stage may be split:
/// - cell_blocks: over blocks of cells; a call writes only the particles of its block, and may
///   read its neighbours' fields (a pair pass);
/// - particles: over blocks of cells, and a call reads and writes only the particles of its
///   block (a per-particle update: an equation of state, a kick). A pipeline runs such stages
///   that follow one another as one task, each block through all of them in turn;
/// - whole: called once for all particles.
enum class Granularity { cell_blocks, particles, whole };

namespace detail {
template <class V>
struct is_view : std::false_type {};
template <class T, int D, class... A>
struct is_view<kernels::View<T, D, A...>> : std::true_type {};
} // namespace detail

/// The requirements on a stage S, checked where a stage is added (see check_stage for the
/// messages): S::view_type is a kernels::View, S::name a string, and S is callable as
/// s(view, cells, block, step_info).
template <class S>
concept Stage = requires {
  typename S::view_type;
}
&&detail::is_view<typename S::view_type>::value&& requires {
  { S::name } -> std::convertible_to<const char*>;
}
&&requires(const S& s, const typename S::view_type& v,
           const kernels::CellList<typename S::view_type::real_type, S::view_type::dim>& cells,
           CellBlock block, const StepInfo& info) {
  s(v, cells, block, info);
};

/// Compile-time check with one readable message per missing piece; use as check_stage<S>().
template <class S>
constexpr bool check_stage() {
  static_assert(
      requires { typename S::view_type; },
      "a stage must declare `using view_type = kernels::View<Real, Dim, In<...>, "
      "Out<...>>;` (the fields it reads and writes)");
  if constexpr (requires { typename S::view_type; }) {
    static_assert(detail::is_view<typename S::view_type>::value,
                  "a stage's view_type must be a biosph::kernels::View<...>");
    static_assert(
        requires { S::name; }, "a stage must have `static constexpr const char* name = \"...\";`");
    static_assert(Stage<S>, "a stage must be callable as stage(const view_type&, const "
                            "CellList<Real, Dim>&, CellBlock, const StepInfo&) const");
  }
  return true;
}

/// How a stage is split (Granularity::cell_blocks unless it says otherwise).
template <class S>
constexpr Granularity granularity_of() {
  if constexpr (requires { S::granularity; })
    return S::granularity;
  else
    return Granularity::cell_blocks;
}

/// The particles of a block of cells: cells are contiguous in the sorted order.
template <class Cells>
std::pair<std::size_t, std::size_t> particle_range(const Cells& cells, CellBlock block) {
  if (block.begin >= block.end)
    return {0, 0};
  return {cells.cell_particles(block.begin).first, cells.cell_particles(block.end - 1).second};
}

/// Builds a stage's view over a buffer.
template <class ViewT, class Buffer>
struct ViewFactory;
template <class T, int D, class... A, class Buffer>
struct ViewFactory<kernels::View<T, D, A...>, Buffer> {
  static kernels::View<T, D, A...> make(Buffer& b) { return b.template view<A...>(); }
};
template <class ViewT, class Buffer>
ViewT make_view(Buffer& buffer) {
  return ViewFactory<ViewT, Buffer>::make(buffer);
}

/// 1 where a loaded PhaseTag value (a scalar or a batch) is `p`, else 0: the branch-free
/// mask with which a pair evaluator keeps the neighbours of one phase.
template <class V>
V phase_weight(const V& phase, kernels::Phase p) {
  using S = kernels::scalar_t<V>;
  return kernels::select(phase == V(S(p)), V(S(1)), V(S(0)));
}

} // namespace biosph::physics
