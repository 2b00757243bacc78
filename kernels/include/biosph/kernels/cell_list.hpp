#pragma once
// Uniform cell grid with particles sorted by the Morton key of their cell and a CSR table of
// each cell's contiguous particle range (DESIGN.md "Neighbourhood"). Inside a cell the
// particles are grouped into slabs along x (slabs_per_cell of them, in x order), and what the
// loop drivers walk as a "cell" is one such group: the particles of one slab of one cell. Its
// stencil is a short list of contiguous particle ranges, each with the periodic shift of its
// image: the 3^Dim cells around it, those beside it along x cut to the slabs that come within
// the cutoff of the group's slab (contiguous, since slabs are in x order), and ranges adjacent
// in memory merged so the SIMD driver sees long runs. Cutting the side cells drops a quarter of
// the candidates (docs/kernels.md). The lists are built once per commit: every pass of every
// step between two rebuilds reads them (building them in each pass was 14 % of the example 3.1
// step's instructions, docs/kernels.md).

#include "biosph/kernels/morton.hpp"
#include "biosph/kernels/parallel_for.hpp"
#include "biosph/kernels/particle_buffer.hpp"
#include "biosph/kernels/radix_sort.hpp"
#include "biosph/kernels/simd.hpp"

#include <algorithm>
#include <array>
#include <cmath>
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

  /// Step 1 of a rebuild: wraps positions on periodic axes into the box, computes the keys
  /// (the cell's Morton key, then the slab) and sorts them. Returns the permutation (new k <- old
  /// source(k)) that the caller applies to every particle array before commit(). The returned
  /// reference stays valid until the next sort. The keys are computed in chunks that `parallel` may
  /// run concurrently.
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
  /// A number no other commit in this process has had (0: none yet). A cache of something
  /// derived from the table (each_pair_once's reach, pair_once.hpp) keys on it: the generation
  /// alone repeats between cell lists, and a cell list rebuilt in place keeps its address.
  std::uint64_t table_id() const { return table_id_; }
  std::size_t particle_count() const { return sorted_keys_.size(); }

  /// Number of non-empty groups (a slab of a cell), in key order: by the cell's Morton key,
  /// then by slab; groups k..m hold contiguous particles. The loop drivers call them cells.
  std::size_t cell_count() const { return occupied_.size(); }
  /// Particles [first, second) of the k-th non-empty group.
  std::pair<std::uint32_t, std::uint32_t> cell_particles(std::size_t k) const {
    return {occupied_[k].begin, occupied_[k].end};
  }
  /// Integer coordinates of the cell of the k-th non-empty group.
  const std::array<std::uint32_t, Dim>& cell_coordinates(std::size_t k) const {
    return occupied_[k].coords;
  }
  /// The slab (0 .. slabs_per_cell - 1, along x) of the k-th non-empty group.
  std::uint32_t cell_slab(std::size_t k) const { return occupied_[k].slab; }
  /// The stencil of the k-th non-empty group (the 3^Dim cells around its cell, periodic images
  /// included, the cells beside it along x cut to the slabs within the cutoff of its slab) as
  /// merged contiguous ranges (at most max_ranges), ordered by image and then by particle index.
  std::span<const Range> neighbour_ranges(std::size_t k) const {
    return {stencil_ranges_.data() + k * max_ranges, stencil_count_[k]};
  }

  /// Particles inside a cell are grouped into this many slabs along x (2^slab_bits), each a
  /// quarter of the cell's edge: enough to cut the side cells to what is within reach, few
  /// enough that a group still fills SIMD batches (docs/kernels.md). A key is the cell's
  /// Morton key followed by the slab's bits.
  static constexpr int slab_bits = 2;
  static constexpr std::uint32_t slabs_per_cell = 1u << slab_bits;
  /// Margin (in slab widths) for a particle put into the next slab by a rounding (the slab
  /// index is computed in double, good to ~1e-12 of a slab): a slab that close to the cutoff
  /// is kept. The edge along x is at least cutoff (1 + slab_tolerance): with an edge of
  /// exactly the cutoff, the margin would keep one more slab of each side cell in every
  /// stencil.
  static constexpr double slab_tolerance = 1e-3;

 private:
  struct Occupied {
    std::uint32_t begin, end;
    std::array<std::uint32_t, Dim> coords;
    std::uint32_t slab;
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
  std::array<T, Dim> edge_{}, length_{};
  std::array<double, Dim> bins_per_length_{}; // slabs (x) or cells (other axes) per metre
  RadixSorter sorter_;
  Permutation order_;
  std::vector<std::uint64_t> keys_, sorted_keys_;
  std::vector<std::uint32_t> cell_begin_, cell_end_; // by linear cell index, all cells, whole
  std::vector<Occupied> occupied_;
  // Group k's stencil: stencil_count_[k] ranges from stencil_ranges_[k * max_ranges]. A slot
  // of max_ranges per group (about 100 bytes a particle in 2D at h = 1.5 dx) lets commit fill
  // them in parallel.
  std::vector<Range> stencil_ranges_;
  std::vector<std::uint8_t> stencil_count_;
  std::uint64_t generation_ = 0;
  std::uint64_t table_id_ = 0;
  bool committed_ = false;
};

/// The next CellList::table_id, counted over the process from 1 (thread-safe).
std::uint64_t next_cell_table_id();

template <Real T, int Dim>
int CellList<T, Dim>::build_stencil(std::size_t k, Range* out) const {
  const auto& c = occupied_[k].coords;
  // The slabs of the cells left and right of the group's that come within the cutoff of its
  // slab s. With E the edge and w = E / slabs the slab width, slab t of the left cell is
  // E + (s - t - 1) w away: it is kept when t > s - 1 + (E - cutoff) / w. Slab t of the right
  // cell, E + (t - s - 1) w away, is kept when t < s + 1 - (E - cutoff) / w. The slack of
  // slab_tolerance keeps a slab that a rounding of the positions might have put a particle
  // into (the constructor makes E - cutoff larger than it).
  const double slack =
      (double(edge_[0]) - double(spec_.cutoff)) * slabs_per_cell / double(edge_[0]) -
      slab_tolerance;
  const double slab = occupied_[k].slab;
  const long left_first = std::max(0L, long(std::floor(slab - 1 + slack)) + 1);
  const long right_end = std::min(long(slabs_per_cell), long(std::ceil(slab + 1 - slack)));
  const auto slab_start = [this](std::uint32_t begin, std::uint32_t end, std::uint64_t cell_key,
                                 long first_slab) {
    // + and not |: first_slab may be slabs_per_cell, the end of the cell
    const std::uint64_t key = (cell_key << slab_bits) + std::uint64_t(first_slab);
    return std::uint32_t(
        std::lower_bound(sorted_keys_.begin() + begin, sorted_keys_.begin() + end, key) -
        sorted_keys_.begin());
  };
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
    if (const int side = s % 3 - 1; side != 0 && r.begin != r.end) { // x offset of the cell
      const std::uint64_t key = morton_encode<Dim>(nb);
      if (side < 0)
        r.begin = slab_start(r.begin, r.end, key, left_first);
      else
        r.end = slab_start(r.begin, r.end, key, right_end);
    }
    if (r.begin >= r.end)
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
