#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/morton.hpp"

#include <cmath>
#include <sstream>

namespace biosph::kernels {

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
    const double n = std::max(1.0, std::floor(len / double(spec.cutoff)));
    if (n * sub_cells_per_axis >= double(morton_axis_limit<Dim>))
      throw std::invalid_argument("CellList: too many cells along axis " + std::to_string(a));
    cells_[a] = std::uint32_t(n);
    length_[a] = T(len);
    edge_[a] = T(len / n); // >= cutoff, so the 3^Dim stencil covers the support
    inv_edge_[a] = T(n / len);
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
        // Sub-cell coordinate: sub_cells_per_axis per cell edge. The Morton key of the
        // sub-cell is the cell's key followed by the sub-cell's bits, so sorting by it orders
        // particles by cell and, inside a cell, by sub-cell: consecutive particles (one SIMD
        // batch) are close in space, so a batch outside the support is common and cheap to
        // skip (see skips_empty_batches in gather.hpp).
        const T sub = std::floor((x - spec_.lower[a]) * inv_edge_[a] * T(sub_cells_per_axis));
        const T last = T(cells_[a] * sub_cells_per_axis - 1);
        c[a] = std::uint32_t(std::min(std::max(sub, T(0)), last));
      }
      keys_[i] = morton_encode<Dim>(c);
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
  constexpr int sub_bits = Dim * sub_cell_bits;
  for (std::size_t i = 0; i < n;) {
    const std::uint64_t key = sorted_keys_[i] >> sub_bits; // the cell's own Morton key
    std::size_t j = i + 1;
    while (j < n && (sorted_keys_[j] >> sub_bits) == key)
      ++j;
    Occupied cell{std::uint32_t(i), std::uint32_t(j), morton_decode<Dim>(key)};
    const std::size_t l = linear_index(cell.coords);
    cell_begin_[l] = cell.begin;
    cell_end_[l] = cell.end;
    occupied_.push_back(cell);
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
