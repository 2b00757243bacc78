#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/morton.hpp"

#include <atomic>
#include <cmath>
#include <sstream>

namespace biosph::kernels {

std::uint64_t next_cell_table_id() {
  // An id source, not state the physics reads: caches compare ids for equality only.
  static std::atomic<std::uint64_t> last{0};
  return last.fetch_add(1, std::memory_order_relaxed) + 1;
}

namespace {
// Cell tables hold two 32-bit entries per cell of the box; refuse boxes that would need more
// than 8 GiB for them rather than failing later in an allocation.
constexpr double max_cells = double(std::uint64_t(1) << 30);
} // namespace

template <Real T, int Dim>
CellList<T, Dim>::CellList(const GridSpec<T, Dim>& spec)
    : spec_(spec) {
  if (!(spec.cutoff > T(0)) || !std::isfinite(double(spec.cutoff)))
    throw std::invalid_argument("CellList: cutoff must be positive and finite");
  double total = 1;
  for (int a = 0; a < Dim; ++a) {
    const double len = double(spec.upper[a]) - double(spec.lower[a]);
    if (!(len > 0) || !std::isfinite(len)) {
      std::ostringstream msg;
      msg << "CellList: box axis " << a << " is empty or not finite (lower " << spec.lower[a]
          << ", upper " << spec.upper[a] << ")";
      throw std::invalid_argument(msg.str());
    }
    if (spec.periodic[a] && len < double(spec.cutoff)) {
      std::ostringstream msg;
      msg << "CellList: periodic axis " << a << " is " << len << " long, shorter than the cutoff "
          << spec.cutoff;
      throw std::invalid_argument(msg.str());
    }
    // Along x the edge is a little more than the cutoff (see slab_tolerance).
    const double least_edge = double(spec.cutoff) * (a == 0 ? 1 + slab_tolerance : 1.0);
    const double n = std::max(1.0, std::floor(len / least_edge));
    // a key is the cell's Morton key and slab_bits more: half the axis limit leaves room
    if (n * 2 >= double(morton_axis_limit<Dim>))
      throw std::invalid_argument("CellList: too many cells along axis " + std::to_string(a));
    cells_[a] = std::uint32_t(n);
    length_[a] = T(len);
    bins_per_length_[a] = n * (a == 0 ? slabs_per_cell : 1) / len;
    edge_[a] = T(len / n); // >= cutoff, so the 3^Dim stencil covers the support
    total *= n;
  }
  if (total > max_cells)
    throw std::invalid_argument("CellList: the box needs " + std::to_string(total) +
                                " cells (more than 2^30); use a smaller box or a larger cutoff");
  cell_begin_.assign(std::size_t(total), 0);
  cell_end_.assign(std::size_t(total), 0);
}

template <Real T, int Dim>
const Permutation& CellList<T, Dim>::sort(std::array<std::span<T>, Dim> positions,
                                          const ParallelFor& parallel) {
  const std::size_t n = positions[0].size();
  for (int a = 1; a < Dim; ++a)
    if (positions[a].size() != n)
      throw std::invalid_argument("CellList::sort: position components differ in length");
  committed_ = false;
  keys_.resize(n);
  parallel(n, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      std::array<std::uint32_t, Dim> c{};
      std::uint32_t slab = 0;
      for (int a = 0; a < Dim; ++a) {
        T& x = positions[a][i];
        if (!std::isfinite(x)) {
          std::ostringstream msg;
          msg << "CellList::sort: particle " << i << " has a non-finite position (axis " << a
              << " = " << x << ")";
          throw std::domain_error(msg.str());
        }
        if (spec_.periodic[a] && (x < spec_.lower[a] || x >= spec_.upper[a])) {
          x = spec_.lower[a] + std::fmod(x - spec_.lower[a], length_[a]);
          if (x < spec_.lower[a])
            x += length_[a];
          if (x >= spec_.upper[a])
            x = spec_.lower[a]; // fmod rounding at exactly one period
        }
        // Along x the slab (slabs_per_cell per edge) and the cell come from one floor, so
        // they agree; a particle outside a non-periodic box counts in the edge cell's edge
        // slab. In double: float positions would put a particle up to ~1e-4 slab widths off.
        const std::uint32_t parts = a == 0 ? slabs_per_cell : 1;
        const double sub = std::floor((double(x) - double(spec_.lower[a])) * bins_per_length_[a]);
        const auto u = std::uint32_t(std::clamp(sub, 0.0, double(cells_[a] * parts - 1)));
        c[a] = u / parts;
        if (a == 0)
          slab = u % parts;
      }
      // The cell's Morton key, then the slab: sorting orders particles by cell and, inside a
      // cell, by slab along x, so a group's stencil can cut its side cells to whole slabs.
      keys_[i] = (morton_encode<Dim>(c) << slab_bits) | slab;
    }
  });
  sorter_.sort(keys_, order_, sorted_keys_);
  return order_;
}

template <Real T, int Dim>
void CellList<T, Dim>::commit(std::uint64_t generation, const ParallelFor& parallel) {
  for (const auto& cell : occupied_) { // reset only what the last build touched
    const std::size_t l = linear_index(cell.coords);
    cell_begin_[l] = cell_end_[l] = 0;
  }
  occupied_.clear();
  const std::size_t n = sorted_keys_.size();
  for (std::size_t i = 0; i < n;) {
    const std::uint64_t key = sorted_keys_[i] >> slab_bits; // the cell's own Morton key
    std::size_t j = i + 1;
    while (j < n && (sorted_keys_[j] >> slab_bits) == key)
      ++j;
    const auto coords = morton_decode<Dim>(key);
    const std::size_t l = linear_index(coords);
    cell_begin_[l] = std::uint32_t(i);
    cell_end_[l] = std::uint32_t(j);
    for (std::size_t g = i; g < j;) { // the cell's groups, one per non-empty slab
      std::size_t h = g + 1;
      while (h < j && sorted_keys_[h] == sorted_keys_[g])
        ++h;
      occupied_.push_back({std::uint32_t(g), std::uint32_t(h), coords,
                           std::uint32_t(sorted_keys_[g] & (slabs_per_cell - 1))});
      g = h;
    }
    i = j;
  }
  stencil_ranges_.resize(occupied_.size() * max_ranges);
  stencil_count_.resize(occupied_.size());
  parallel(occupied_.size(), [this](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k)
      stencil_count_[k] = std::uint8_t(build_stencil(k, stencil_ranges_.data() + k * max_ranges));
  });
  generation_ = generation;
  committed_ = true;
  table_id_ = next_cell_table_id();
}

template <Real T, int Dim>
void CellList<T, Dim>::rebuild(ParticleBuffer<T, Dim>& particles, const ParallelFor& parallel) {
  std::array<std::span<T>, Dim> x;
  for (int a = 0; a < Dim; ++a)
    x[a] = particles.template span<field::Position>(a);
  particles.apply(sort(x, parallel), parallel);
  commit(particles.generation(), parallel);
}

template class CellList<float, 2>;
template class CellList<float, 3>;
template class CellList<double, 2>;
template class CellList<double, 3>;

} // namespace biosph::kernels
