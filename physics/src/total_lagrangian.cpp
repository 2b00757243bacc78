// The total-Lagrangian solid's reference neighbour list and its passes (total_lagrangian.hpp),
// instantiated for float/double, 2D/3D (as solid.cpp does).

#include "biosph/physics/total_lagrangian.hpp"

#include <algorithm>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>

#include <xsimd/xsimd.hpp>

namespace biosph::physics {

namespace {
using Arch = xsimd::default_arch;
} // namespace

// --- The reference neighbour list ----------------------------------------------------------------

template <kernels::Real T, int Dim>
typename ReferenceNeighbours<T, Dim>::Bound
ReferenceNeighbours<T, Dim>::bind(const kernels::SmoothingKernel<T, Dim>& kernel,
                                  const std::array<T, Dim>& period, const Particles& p) {
  std::lock_guard lock(mutex_);
  const bool current =
      bound_ && p.generation == bound_generation_ && p.id == bound_ids_ && p.size == bound_size_;
  if (!current) {
    if (!translate(p)) {
      build(kernel, period, p);
      if (!translate(p))
        throw std::logic_error("ReferenceNeighbours: a list just built does not translate");
    }
    bound_ = true;
    bound_generation_ = p.generation;
    bound_ids_ = p.id;
    bound_size_ = p.size;
  }
  Bound b;
  b.rows_begin = rows_.data();
  b.rows_end = rows_.data() + rows_.size();
  b.neighbour = neighbour_.data();
  for (int d = 0; d < Dim; ++d)
    b.X[d] = X_[d].data();
  b.w0 = w0_.data();
  b.f0 = f0_.data();
  return b;
}

template <kernels::Real T, int Dim>
bool ReferenceNeighbours<T, Dim>::translate(const Particles& p) {
  constexpr std::uint32_t none = std::numeric_limits<std::uint32_t>::max();
  if (p.size >= none)
    throw std::length_error("ReferenceNeighbours: more particles than 32-bit indices hold");
  // Where each listed id sits now. A solid particle that is not listed, or a listed one that
  // is gone from the buffer, means the list no longer fits. Listed particles that became
  // detached (erosion) keep their slot: the pairs that name them weigh them out by phase.
  std::fill(row_index_.begin(), row_index_.end(), none);
  for (std::size_t i = 0; i < p.size; ++i) {
    const bool solid = p.phase[i] == std::uint8_t(kernels::Phase::biofilm);
    if (!solid && p.phase[i] != std::uint8_t(kernels::Phase::detached))
      continue;
    const auto row = std::lower_bound(row_id_.begin(), row_id_.end(), p.id[i]);
    if (row == row_id_.end() || *row != p.id[i]) {
      if (solid)
        return false;
      continue;
    }
    std::uint32_t& slot = row_index_[std::size_t(row - row_id_.begin())];
    if (slot != none)
      throw std::invalid_argument("ReferenceNeighbours: particle id " + std::to_string(p.id[i]) +
                                  " appears twice");
    slot = std::uint32_t(i);
  }
  if (std::find(row_index_.begin(), row_index_.end(), none) != row_index_.end())
    return false;
  rows_.clear();
  for (std::size_t r = 0; r < row_id_.size(); ++r)
    rows_.push_back({row_index_[r], row_offset_[r], row_offset_[r + 1]});
  std::sort(rows_.begin(), rows_.end(),
            [](const Row& a, const Row& b) { return a.index < b.index; });
  neighbour_.assign(neighbour_row_.size() + padding, 0); // padding: particle 0, masked out
  for (std::size_t e = 0; e < neighbour_row_.size(); ++e)
    neighbour_[e] = row_index_[neighbour_row_[e]];
  return true;
}

template <kernels::Real T, int Dim>
void ReferenceNeighbours<T, Dim>::build(const kernels::SmoothingKernel<T, Dim>& kernel,
                                        const std::array<T, Dim>& period, const Particles& p) {
  // The solid particles by id, binned on X in cells no smaller than the support (along a
  // periodic axis a whole number of cells spans the period, so the bins wrap).
  struct Solid {
    std::uint64_t id;
    std::size_t index;
  };
  std::vector<Solid> solids;
  for (std::size_t i = 0; i < p.size; ++i)
    if (p.phase[i] == std::uint8_t(kernels::Phase::biofilm))
      solids.push_back({p.id[i], i});
  std::sort(solids.begin(), solids.end(),
            [](const Solid& a, const Solid& b) { return a.id < b.id; });
  for (std::size_t k = 1; k < solids.size(); ++k)
    if (solids[k].id == solids[k - 1].id)
      throw std::invalid_argument("ReferenceNeighbours: particle id " +
                                  std::to_string(solids[k].id) + " appears twice");
  const T support = kernel.support();
  std::array<T, Dim> lower{}, edge{};
  std::array<std::int64_t, Dim> count{};
  for (int d = 0; d < Dim; ++d) {
    if (period[d] > T(0)) {
      count[d] = std::max<std::int64_t>(1, std::int64_t(std::floor(period[d] / support)));
      edge[d] = period[d] / T(count[d]);
    } else {
      lower[d] = std::numeric_limits<T>::max();
      for (const auto& s : solids)
        lower[d] = std::min(lower[d], p.reference[d][s.index]);
      edge[d] = support;
      count[d] = 0; // unbounded
    }
  }
  auto cell_of = [&](std::size_t i) {
    std::array<std::int64_t, Dim> c;
    for (int d = 0; d < Dim; ++d) {
      T x = p.reference[d][i];
      if (period[d] > T(0))
        x -= period[d] * std::floor(x / period[d]);
      else
        x -= lower[d];
      c[d] = std::int64_t(std::floor(x / edge[d]));
      if (count[d] > 0)
        c[d] = std::clamp<std::int64_t>(c[d], 0, count[d] - 1);
    }
    return c;
  };
  std::map<std::array<std::int64_t, Dim>, std::vector<std::uint32_t>> bins; // solid slots
  for (std::size_t k = 0; k < solids.size(); ++k)
    bins[cell_of(solids[k].index)].push_back(std::uint32_t(k));

  row_id_.clear();
  neighbour_row_.clear();
  row_offset_.assign(1, 0);
  for (auto& x : X_)
    x.clear();
  w0_.clear();
  f0_.clear();
  const T support2 = support * support;
  std::vector<std::uint32_t> found;
  std::vector<std::array<std::int64_t, Dim>> around;
  for (std::size_t k = 0; k < solids.size(); ++k) {
    const std::size_t a = solids[k].index;
    const auto home = cell_of(a);
    // the 3^Dim cells around home, each counted once where a short period wraps them together
    around.clear();
    std::array<int, Dim> off;
    off.fill(-1);
    for (bool more = true; more;) {
      std::array<std::int64_t, Dim> c = home;
      for (int d = 0; d < Dim; ++d) {
        c[d] += off[d];
        if (count[d] > 0)
          c[d] = (c[d] % count[d] + count[d]) % count[d];
      }
      around.push_back(c);
      int d = 0;
      while (d < Dim && off[d] == 1)
        off[d++] = -1;
      more = d < Dim;
      if (more)
        ++off[d];
    }
    std::sort(around.begin(), around.end());
    around.erase(std::unique(around.begin(), around.end()), around.end());
    found.clear();
    for (const auto& c : around)
      if (const auto it = bins.find(c); it != bins.end())
        found.insert(found.end(), it->second.begin(), it->second.end());
    std::sort(found.begin(), found.end()); // by id: the list's order
    std::array<T, Dim> xa, xb;
    for (int d = 0; d < Dim; ++d)
      xa[d] = p.reference[d][a];
    row_id_.push_back(solids[k].id);
    for (const std::uint32_t j : found) {
      if (j == k)
        continue;
      for (int d = 0; d < Dim; ++d)
        xb[d] = p.reference[d][solids[j].index];
      const auto X = tl_detail::reference_separation<T, Dim, T>(xa, xb, period);
      T r2 = 0;
      for (int d = 0; d < Dim; ++d)
        r2 += X[d] * X[d];
      if (!(r2 < support2))
        continue;
      const auto w = kernel(r2);
      neighbour_row_.push_back(j); // row j is solids[j]
      for (int d = 0; d < Dim; ++d)
        X_[d].push_back(X[d]);
      w0_.push_back(w.w);
      f0_.push_back(w.f);
    }
    if (neighbour_row_.size() >= std::numeric_limits<std::uint32_t>::max())
      throw std::length_error("ReferenceNeighbours: more pairs than 32-bit offsets hold");
    row_offset_.push_back(std::uint32_t(neighbour_row_.size()));
  }
  for (auto& x : X_) // a batch over a row's last entries reads (and masks) up to `padding` more
    x.resize(x.size() + padding, T(0));
  w0_.resize(w0_.size() + padding, T(0));
  f0_.resize(f0_.size() + padding, T(0));
  row_index_.assign(row_id_.size(), 0);
  ++builds_;
}

namespace {

/// The gather over the reference list: each listed solid particle a of rows [row, row_end)
/// sums the evaluator's contributions over its listed pairs in list order (so the sums are
/// bit-identical for any split of the rows and any particle order) and stores them, as
/// kernels::gather_scalar does over the cell list.
template <kernels::Real T, int Dim, class Eval>
void gather_reference(const typename ReferenceNeighbours<T, Dim>::Bound& list,
                      const std::array<const T*, Dim>& x, const std::array<T, Dim>& period,
                      const Eval& eval, const typename ReferenceNeighbours<T, Dim>::Row* row,
                      const typename ReferenceNeighbours<T, Dim>::Row* row_end) {
  const kernels::Broadcast<T> ld;
  for (; row != row_end; ++row) {
    const std::size_t a = row->index;
    if (!eval.wants(a)) // no longer a solid particle
      continue;
    const auto side_a = eval.load(a, ld);
    std::array<T, Dim> xa;
    for (int d = 0; d < Dim; ++d)
      xa[d] = x[d][a];
    std::array<T, Eval::terms> sum{};
    for (std::uint32_t e = row->begin; e < row->end; ++e) {
      const std::size_t b = list.neighbour[e];
      std::array<T, Dim> xb;
      for (int d = 0; d < Dim; ++d)
        xb[d] = x[d][b];
      ReferencePair<T, Dim> pair;
      pair.r = tl_detail::reference_separation<T, Dim, T>(xa, xb, period);
      pair.r2 = 0;
      for (int d = 0; d < Dim; ++d) {
        pair.r2 += pair.r[d] * pair.r[d];
        pair.X[d] = list.X[d][e];
      }
      pair.w0 = list.w0[e];
      pair.f0 = list.f0[e];
      const auto c = eval(pair, side_a, eval.load(b, ld));
      for (int t = 0; t < Eval::terms; ++t)
        sum[t] += c[t];
    }
    eval.store(a, sum);
  }
}

/// Lane i reads p[entries[i]]: b's values for a batch of the reference list's entries (the
/// neighbours of one row, which the solid's cell order keeps close in memory). The lanes are
/// read one by one into a buffer: on this CPU (AMD Zen 5) that is 1.28 times as fast over the
/// three passes as the AVX-512 gather instruction (bench_solid reference_passes, 176 against
/// 225 us), which xsimd 8.1's batch::gather does not reach for float and double anyway.
template <class B>
struct Indexed {
  using value_type = B;
  using T = kernels::scalar_t<B>;
  const std::uint32_t* entries;
  template <class U>
  B operator()(const U* p, std::size_t) const { // the indices are the loader's own
    alignas(64) std::array<T, B::size> lanes;
    for (std::size_t i = 0; i < B::size; ++i)
      lanes[i] = T(p[entries[i]]);
    return B::load_aligned(lanes.data());
  }
};

/// gather_reference with batches of Arch over each row's entries: the entries' X, W0 and F0 are
/// consecutive, b's fields read lane by lane (Indexed), the lanes past the row's end masked
/// (the list is padded, so they read valid entries). Each row still sums in one fixed order,
/// so the bits do not depend on the split either; they differ from the scalar loop's by
/// round-off.
template <class Arch, kernels::Real T, int Dim, class Eval>
void gather_reference_simd(const typename ReferenceNeighbours<T, Dim>::Bound& list,
                           const std::array<const T*, Dim>& x, const std::array<T, Dim>& period,
                           const Eval& eval, const typename ReferenceNeighbours<T, Dim>::Row* row,
                           const typename ReferenceNeighbours<T, Dim>::Row* row_end) {
  using B = xsimd::batch<T, Arch>;
  constexpr std::size_t L = B::size;
  static_assert(L <= ReferenceNeighbours<T, Dim>::padding);
  const B iota = kernels::lane_iota<B>();
  const kernels::Broadcast<B> broadcast;
  const kernels::Consecutive<B> consecutive;
  for (; row != row_end; ++row) {
    const std::size_t a = row->index;
    if (!eval.wants(a))
      continue;
    const auto side_a = eval.load(a, broadcast);
    std::array<B, Dim> xa;
    for (int d = 0; d < Dim; ++d)
      xa[d] = B(x[d][a]);
    std::array<B, Eval::terms> acc;
    acc.fill(B(T(0)));
    for (std::uint32_t e = row->begin; e < row->end; e += L) {
      const Indexed<B> at_b{list.neighbour + e};
      std::array<B, Dim> xb;
      for (int d = 0; d < Dim; ++d)
        xb[d] = at_b(x[d], e);
      ReferencePair<B, Dim> pair;
      pair.r = tl_detail::reference_separation<B, Dim, T>(xa, xb, period);
      pair.r2 = pair.r[0] * pair.r[0];
      for (int d = 1; d < Dim; ++d)
        pair.r2 = pair.r2 + pair.r[d] * pair.r[d];
      for (int d = 0; d < Dim; ++d)
        pair.X[d] = consecutive(list.X[d], e);
      pair.w0 = consecutive(list.w0, e);
      pair.f0 = consecutive(list.f0, e);
      const auto c = eval(pair, side_a, eval.load(e, at_b));
      if (e + L <= row->end) {
        for (int t = 0; t < Eval::terms; ++t)
          acc[t] += c[t];
      } else {
        const auto valid = iota < B(T(row->end - e));
        for (int t = 0; t < Eval::terms; ++t)
          acc[t] += kernels::select(valid, c[t], B(T(0)));
      }
    }
    std::array<T, Eval::terms> sum;
    for (int t = 0; t < Eval::terms; ++t)
      sum[t] = kernels::horizontal_sum(acc[t]);
    eval.store(a, sum);
  }
}

/// Binds the setting's list to the view and runs eval over the solid particles of `block`, their
/// rows split into chunks by `parallel` (a block of every cell holds every solid row: the split
/// then balances threads however the solid lies in the cells).
template <kernels::Real T, int Dim, class Eval, class ViewT>
void run_reference_pass(const kernels::CellList<T, Dim>& cells, const ReferenceSetting<T, Dim>& s,
                        const ViewT& view, Eval& eval, CellBlock block,
                        const kernels::ParallelFor& parallel) {
  s.solid.validate();
  cells.check(view.generation());
  view.validate();
  if (!s.neighbours)
    throw std::invalid_argument("total-Lagrangian solid: the setting has no neighbour list");
  eval.inv_rho0 = T(1 / s.solid.rho0);
  eval.mass = view.template get<fld::Mass>();
  eval.phase = view.template get<fld::PhaseTag>();
  typename ReferenceNeighbours<T, Dim>::Particles particles;
  particles.size = view.size();
  particles.generation = view.generation();
  particles.id = view.template get<fld::Id>();
  particles.phase = eval.phase;
  particles.reference = view.template get_all<fld::ReferencePosition>();
  const auto list = s.neighbours->bind(s.kernel, s.period, particles);
  const auto [first, last] = particle_range(cells, block);
  using Row = typename ReferenceNeighbours<T, Dim>::Row;
  const auto by_index = [](const Row& r, std::size_t i) { return r.index < i; };
  const Row* begin = std::lower_bound(list.rows_begin, list.rows_end, first, by_index);
  const Row* end = std::lower_bound(begin, list.rows_end, last, by_index);
  const auto x = view.template get_all<fld::Position>();
  parallel(std::size_t(end - begin), [&](std::size_t r0, std::size_t r1) {
    if (s.backend == kernels::Backend::scalar)
      gather_reference<T, Dim>(list, x, s.period, eval, begin + r0, begin + r1);
    else
      gather_reference_simd<Arch, T, Dim>(list, x, s.period, eval, begin + r0, begin + r1);
  });
}

} // namespace

template <kernels::Real T, int Dim>
void reference_rates(const kernels::CellList<T, Dim>& cells, const ReferenceSetting<T, Dim>& s,
                     const ReferenceRatesView<T, Dim>& view, CellBlock block,
                     const kernels::ParallelFor& parallel) {
  ReferenceKinematics<T, Dim, true> eval;
  eval.velocity = view.template get_all<fld::Velocity>();
  eval.density = view.template get<fld::Density>();
  eval.first = view.template get_all<fld::VelocityGradient>();
  eval.density_rate = view.template get<fld::DensityRate>();
  run_reference_pass(cells, s, view, eval, block, parallel);
}

template <kernels::Real T, int Dim>
void reference_deformation(const kernels::CellList<T, Dim>& cells,
                           const ReferenceSetting<T, Dim>& s,
                           const ReferenceDeformationView<T, Dim>& view, CellBlock block,
                           const kernels::ParallelFor& parallel) {
  ReferenceKinematics<T, Dim, false> eval;
  eval.first = view.template get_all<fld::DeformationGradient>();
  eval.second = view.template get_all<fld::GradientCorrection>();
  run_reference_pass(cells, s, view, eval, block, parallel);
}

template <kernels::Real T, int Dim>
void reference_momentum(const kernels::CellList<T, Dim>& cells, const ReferenceSetting<T, Dim>& s,
                        const ReferenceMomentumView<T, Dim>& view, CellBlock block,
                        const kernels::ParallelFor& parallel) {
  ReferenceMomentum<T, Dim> eval;
  eval.velocity = view.template get_all<fld::Velocity>();
  eval.stress_term = view.template get_all<fld::StressTerm>();
  eval.deformation = view.template get_all<fld::DeformationGradient>();
  eval.acceleration = view.template get_all<fld::Acceleration>();
  const T h = s.kernel.h();
  eval.h = h;
  eval.eps = T(0.01) * h * h;
  eval.alpha_c = T(s.solid.alpha * s.solid.sound_speed(Dim));
  eval.beta = T(s.solid.beta);
  eval.rho0 = T(s.solid.rho0);
  eval.hourglass =
      T(s.solid.hourglass * s.solid.youngs_modulus / (2 * s.solid.rho0 * s.solid.rho0));
  eval.tiny = T(1e-12) * h * h;
  run_reference_pass(cells, s, view, eval, block, parallel);
}

#define BIOSPH_REFERENCE_PASSES(T, D)                                                              \
  template void reference_rates(const kernels::CellList<T, D>&, const ReferenceSetting<T, D>&,     \
                                const ReferenceRatesView<T, D>&, CellBlock,                        \
                                const kernels::ParallelFor&);                                      \
  template void reference_deformation(                                                             \
      const kernels::CellList<T, D>&, const ReferenceSetting<T, D>&,                               \
      const ReferenceDeformationView<T, D>&, CellBlock, const kernels::ParallelFor&);              \
  template void reference_momentum(const kernels::CellList<T, D>&, const ReferenceSetting<T, D>&,  \
                                   const ReferenceMomentumView<T, D>&, CellBlock,                  \
                                   const kernels::ParallelFor&);
BIOSPH_REFERENCE_PASSES(float, 2)
BIOSPH_REFERENCE_PASSES(float, 3)
BIOSPH_REFERENCE_PASSES(double, 2)
BIOSPH_REFERENCE_PASSES(double, 3)
#undef BIOSPH_REFERENCE_PASSES
template class ReferenceNeighbours<float, 2>;
template class ReferenceNeighbours<float, 3>;
template class ReferenceNeighbours<double, 2>;
template class ReferenceNeighbours<double, 3>;

} // namespace biosph::physics
