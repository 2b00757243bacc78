#pragma once
// Uniform cell grid with particles sorted by the Morton key of their cell and a CSR table of
// each cell's contiguous particle range (DESIGN.md "Neighbourhood"). The stencil of a cell is
// a short list of contiguous particle ranges, each with the periodic shift of its image;
// ranges that are adjacent in memory are merged so the SIMD driver sees long runs. The lists
// are built once per commit: every pass of every step between two rebuilds reads them
// (building them in each pass was 14 % of the example 3.1 step's instructions,
// docs/kernels.md).

#include "biosph/kernels/parallel_for.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/kernels/radix_sort.hpp"
#include "biosph/kernels/simd.hpp"

#include <algorithm>
#include <array>
#include <concepts>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace biosph::kernels {

/// The box and periodicity a cell list covers. On a periodic axis, positions are wrapped into
/// [lower, upper) and the axis length must be at least the cutoff. On a non-periodic axis,
/// particles outside the box are counted in the nearest edge cell (still correct, only slower).
template <Real T, int Dim>
struct GridSpec {
  std::array<T, Dim> lower{};
  std::array<T, Dim> upper{};
  std::array<bool, Dim> periodic{};
  /// Search radius [m]: the kernel support 2h, plus twice the skin if the list is to stay valid
  /// while particles move up to a skin distance between rebuilds.
  T cutoff = 0;
};

/// Using a cell list with particle arrays in another order than the one it was built for.
class StaleCellList : public std::logic_error {
  using std::logic_error::logic_error;
};

/// Contiguous particles [begin, end) of one or more stencil cells, seen at x_b + shift.
template <Real T, int Dim>
struct NeighbourRange {
  std::uint32_t begin = 0;
  std::uint32_t end = 0;
  std::array<T, Dim> shift{};
};

/// What a loop driver needs from a neighbourhood (DESIGN.md): a host grid can model it too.
template <class N>
concept NeighbourProvider = requires(const N& n, std::size_t k) {
  { n.cell_count() } -> std::convertible_to<std::size_t>;
  { n.cell_particles(k) } -> std::convertible_to<std::pair<std::uint32_t, std::uint32_t>>;
  {
    n.neighbour_ranges(k)
    } -> std::convertible_to<std::span<const NeighbourRange<typename N::real_type, N::dim>>>;
  { n.cutoff() } -> std::convertible_to<typename N::real_type>;
  n.check(std::uint64_t{});
};

template <Real T, int Dim>
class CellList {
 public:
  using real_type = T;
  static constexpr int dim = Dim;
  static constexpr int max_ranges = Dim == 3 ? 27 : 9;
  using Range = NeighbourRange<T, Dim>;

  explicit CellList(const GridSpec<T, Dim>& spec);

  const GridSpec<T, Dim>& spec() const { return spec_; }
  T cutoff() const { return spec_.cutoff; }
  const std::array<std::uint32_t, Dim>& cells_per_axis() const { return cells_; }
  T cell_edge(int axis) const { return edge_[axis]; }

  /// Step 1 of a rebuild: wraps positions on periodic axes into the box, computes Morton keys
  /// and sorts them. Returns the permutation (new k <- old source(k)) that the caller applies to
  /// every particle array before commit(). The returned reference stays valid until the next sort.
  /// The keys are computed in chunks that `parallel` may run concurrently.
  const Permutation& sort(std::array<std::span<T>, Dim> positions,
                          const ParallelFor& parallel = serial_for);
  /// Step 2: builds the cell table and every cell's stencil for the sorted order, valid for
  /// arrays of `generation`; the stencils are built in chunks of cells that `parallel` may run
  /// concurrently.
  void commit(std::uint64_t generation, const ParallelFor& parallel = serial_for);
  /// sort + apply to every field of the buffer + commit.
  void rebuild(ParticleBuffer<T, Dim>& particles, const ParallelFor& parallel = serial_for);

  /// The sorted Morton keys of the last sort: with the particle order, everything the cell
  /// table is built from (a checkpoint stores them, so a restart uses the same table).
  const std::vector<std::uint64_t>& sorted_keys() const { return sorted_keys_; }
  /// Rebuilds the table from keys saved by sorted_keys() for arrays of `generation`, without
  /// sorting: the particles must be in the order they had when the keys were made.
  void restore(std::vector<std::uint64_t> sorted_keys, std::uint64_t generation) {
    if (!std::is_sorted(sorted_keys.begin(), sorted_keys.end()))
      throw std::invalid_argument("CellList::restore: the keys are not sorted");
    sorted_keys_ = std::move(sorted_keys);
    commit(generation);
  }

  /// Throws StaleCellList unless the table was committed for arrays of this generation.
  void check(std::uint64_t generation) const {
    if (!committed_ || generation != generation_)
      throw StaleCellList(
          committed_ ? "cell list is stale: built for particle generation " +
                           std::to_string(generation_) + ", used with generation " +
                           std::to_string(generation) + " (re-sort after reordering)"
                     : std::string("cell list was sorted but not committed, or never built"));
  }
  std::uint64_t generation() const { return generation_; }
  std::size_t particle_count() const { return sorted_keys_.size(); }

  /// Number of non-empty cells, in Morton order; cells k..m hold contiguous particles.
  std::size_t cell_count() const { return occupied_.size(); }
  /// Particles [first, second) of the k-th non-empty cell.
  std::pair<std::uint32_t, std::uint32_t> cell_particles(std::size_t k) const {
    return {occupied_[k].begin, occupied_[k].end};
  }
  /// Integer coordinates of the k-th non-empty cell.
  const std::array<std::uint32_t, Dim>& cell_coordinates(std::size_t k) const {
    return occupied_[k].coords;
  }
  /// The stencil (3^Dim cells, periodic images included) of the k-th non-empty cell as merged
  /// contiguous ranges (at most max_ranges), ordered by image and then by particle index.
  std::span<const Range> neighbour_ranges(std::size_t k) const {
    return {stencil_ranges_.data() + k * max_ranges, stencil_count_[k]};
  }

  /// Particles inside a cell are ordered by a finer Morton grid of this many sub-cells per
  /// cell edge (2^sub_cell_bits).
  static constexpr int sub_cell_bits = 1;
  static constexpr std::uint32_t sub_cells_per_axis = 1u << sub_cell_bits;

 private:
  struct Occupied {
    std::uint32_t begin, end;
    std::array<std::uint32_t, Dim> coords;
  };
  int build_stencil(std::size_t k, Range* out) const;
  std::size_t linear_index(const std::array<std::uint32_t, Dim>& c) const {
    std::size_t l = 0;
    for (int a = Dim - 1; a >= 0; --a)
      l = l * cells_[a] + c[a];
    return l;
  }

  GridSpec<T, Dim> spec_;
  std::array<std::uint32_t, Dim> cells_{};
  std::array<T, Dim> edge_{}, inv_edge_{}, length_{};
  RadixSorter sorter_;
  Permutation order_;
  std::vector<std::uint64_t> keys_, sorted_keys_;
  std::vector<std::uint32_t> cell_begin_, cell_end_; // by linear cell index, all cells
  std::vector<Occupied> occupied_;
  // Occupied cell k's stencil: stencil_count_[k] ranges from stencil_ranges_[k * max_ranges].
  // A slot of max_ranges per cell (about 30 bytes a particle at h = 1.3-1.5 dx) lets commit
  // fill them in parallel.
  std::vector<Range> stencil_ranges_;
  std::vector<std::uint8_t> stencil_count_;
  std::uint64_t generation_ = 0;
  bool committed_ = false;
};

template <Real T, int Dim>
int CellList<T, Dim>::build_stencil(std::size_t k, Range* out) const {
  const auto& c = occupied_[k].coords;
  std::array<int, max_ranges> image{}; // which periodic image, for merging like with like
  int count = 0;
  for (int s = 0; s < max_ranges; ++s) {
    std::array<std::uint32_t, Dim> nb{};
    Range r;
    int code = 0;
    bool inside = true;
    for (int a = 0, rest = s; a < Dim; ++a, rest /= 3) {
      const int o = rest % 3 - 1;
      long n = long(c[a]) + o;
      int wrap = 0;
      if (n < 0 || n >= long(cells_[a])) {
        if (!spec_.periodic[a]) {
          inside = false;
          break;
        }
        wrap = n < 0 ? -1 : 1;
        n -= wrap * long(cells_[a]);
      }
      nb[a] = std::uint32_t(n);
      r.shift[a] = T(wrap) * length_[a];
      code = code * 3 + wrap + 1;
    }
    if (!inside)
      continue;
    const std::size_t l = linear_index(nb);
    r.begin = cell_begin_[l];
    r.end = cell_end_[l];
    if (r.begin == r.end)
      continue;
    // insertion by (image, begin): the list is at most 27 long
    int pos = count++;
    while (pos > 0 &&
           (image[pos - 1] > code || (image[pos - 1] == code && out[pos - 1].begin > r.begin))) {
      out[pos] = out[pos - 1];
      image[pos] = image[pos - 1];
      --pos;
    }
    out[pos] = r;
    image[pos] = code;
  }
  int merged = 0;
  for (int m = 0; m < count; ++m) {
    if (merged > 0 && image[merged - 1] == image[m] && out[merged - 1].end == out[m].begin) {
      out[merged - 1].end = out[m].end;
    } else {
      out[merged] = out[m];
      image[merged] = image[m];
      ++merged;
    }
  }
  return merged;
}

// Constructor, sort, commit and rebuild are instantiated in src/cell_list.cpp for float/double
// in 2D and 3D.
extern template class CellList<float, 2>;
extern template class CellList<float, 3>;
extern template class CellList<double, 2>;
extern template class CellList<double, 3>;

} // namespace biosph::kernels
