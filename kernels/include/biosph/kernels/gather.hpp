#pragma once
// Loop drivers (DESIGN.md "Kernels: evaluators and loop drivers").
//
// gather: each particle a sums an evaluator's pair contributions over the particles b of its
// stencil and writes only itself: no atomics, and the summation order of every particle depends
// only on the cell list, so results are bit-identical for any split into cell blocks and hence
// for any thread count.
//
// An evaluator E (see operators.hpp for the real ones) provides
//   static constexpr int terms;                          number of accumulated sums
//   auto load(std::size_t k, const Loader& ld) const;    the per-particle data it needs, read
//                                                        through ld (scalar, broadcast or batch)
//   std::array<V, terms> operator()(const Pair<V, Dim>&, const Side& a, const Side& b) const;
//   void store(std::size_t a, const std::array<Real, terms>& sums) const;
// It has no loop, no cutoff test and no branch; the kernel is exactly zero beyond its support,
// and the driver masks the lanes of a partial batch.

#include "biosph/kernels/cell_list.hpp"
#include "biosph/kernels/simd.hpp"
#include "biosph/kernels/smoothing_kernel.hpp"

#include <xsimd/xsimd.hpp>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace biosph::kernels {

/// Geometry of a pair (a, b) shared by every evaluator of a pass.
template <class V, int Dim>
struct Pair {
  std::array<V, Dim> r; ///< r_ab = x_a - x_b (with b's periodic image shift) [m]
  V r2;                 ///< |r_ab|^2 [m^2]
  V w;                  ///< W_ab [1/m^d]
  V f;                  ///< W'(r)/r, so that grad_a W_ab = f r_ab [1/m^(d+2)]
  V grad(int axis) const { return f * r[axis]; }
};

/// Which kernel quantities an evaluator reads, stated as `static constexpr KernelTerms
/// kernel_terms` (default both). `value` takes the W-only path (one sqrt); `gradient` and
/// `both` evaluate the full kernel, and the compiler drops whatever the evaluator never reads.
enum class KernelTerms { value, gradient, both };

template <class Eval>
constexpr KernelTerms kernel_terms_of() {
  if constexpr (requires { Eval::kernel_terms; })
    return Eval::kernel_terms;
  else
    return KernelTerms::both;
}

/// Whether the SIMD driver tests each batch for a lane inside the cutoff and skips it when
/// there is none (`static constexpr bool skip_empty_batches` in the evaluator; default no).
/// About two thirds of the batches of a 3^d stencil are empty, but the test is a branch the
/// CPU mispredicts often: it pays only for evaluators whose pair work is heavy (bench/).
template <class Eval>
constexpr bool skips_empty_batches() {
  if constexpr (requires { Eval::skip_empty_batches; })
    return Eval::skip_empty_batches;
  else
    return false;
}

/// Whether any lane of the neighbours at k can add to a sum: an evaluator may provide
/// `bool contributes_any(std::size_t k, const Loader&) const` (the wall sums: a fluid lane),
/// and the SIMD gather then skips the batches where none can (they would add zeros, so the
/// sums are the same). Without it, every batch is evaluated.
template <class Eval, class Ld>
bool batch_contributes(const Eval& eval, std::size_t k, const Ld& ld) {
  if constexpr (requires { eval.contributes_any(k, ld); })
    return eval.contributes_any(k, ld);
  else
    return true;
}

/// Whether particle a takes part as the particle being updated: an evaluator may provide
/// `bool wants(std::size_t a) const` (e.g. wall extrapolation updates wall particles only);
/// without it, every particle does. Neighbours b are never filtered here (the evaluator
/// weighs them).
template <class Eval>
bool wants_particle(const Eval& eval, std::size_t a) {
  if constexpr (requires { eval.wants(a); })
    return eval.wants(a);
  else
    return true;
}

/// The side of particle a, the one a driver holds while it walks a's neighbours: the
/// evaluator's `load_own(a, ld)` where it has one (a load that adds terms of a alone, which
/// the pair term then need not compute for every batch: a division in the loop costs as much
/// as the batch's other arithmetic, and the compiler may not hoist it out of a loop that
/// might not run), else its `load(a, ld)`.
template <class Eval, class Ld>
auto load_own_side(const Eval& eval, std::size_t a, const Ld& ld) {
  if constexpr (requires { eval.load_own(a, ld); })
    return eval.load_own(a, ld);
  else
    return eval.load(a, ld);
}

/// Positions of the particles a driver runs over (component pointers).
template <Real T, int Dim>
using PositionArrays = std::array<const T*, Dim>;

/// A contiguous block of non-empty cells [begin, end) in the cell list's Morton order.
struct CellBlock {
  std::size_t begin = 0;
  std::size_t end = 0;
};

// --- Loaders: how an evaluator reads one value of a field ---------------------------------------

/// V(p[k]): a scalar value, or one particle's value in every lane.
template <class V>
struct Broadcast {
  using value_type = V;
  template <class T>
  V operator()(const T* p, std::size_t k) const {
    return V(p[k]);
  }
};

/// Lanes hold p[k], p[k+1], ...: a full batch of consecutive particles.
template <class V>
struct Consecutive {
  using value_type = V;
  template <class T>
  V operator()(const T* p, std::size_t k) const {
    if constexpr (std::same_as<T, std::uint8_t> && std::same_as<scalar_t<V>, double>)
      return widen_bytes<V>(p + k); // phase tags: xsimd's own conversion is slow (simd.hpp)
    else
      return V::load_unaligned(p + k);
  }
};

/// Like Consecutive, for the last `count` (< lanes) particles of an array: copies them, so that
/// host arrays without padding are never read past their end. Missing lanes read zero (masked).
template <class V>
struct ConsecutivePartial {
  using value_type = V;
  std::size_t count;
  template <class T>
  V operator()(const T* p, std::size_t k) const {
    alignas(64) std::array<T, V::size> tmp{};
    std::memcpy(tmp.data(), p + k, count * sizeof(T));
    return V::load_aligned(tmp.data());
  }
};

namespace detail {
// r_ab and r^2 of a pair; the kernel is evaluated separately so the driver can skip batches
// that lie wholly outside the support.
template <class V, int Dim, class Loader, class T>
inline Pair<V, Dim> pair_geometry(const std::array<V, Dim>& xa,
                                  const std::type_identity_t<PositionArrays<T, Dim>>& x,
                                  std::size_t b, const Loader& ld) {
  Pair<V, Dim> p;
  p.r[0] = xa[0] - ld(x[0], b);
  p.r2 = p.r[0] * p.r[0];
  for (int d = 1; d < Dim; ++d) {
    p.r[d] = xa[d] - ld(x[d], b);
    p.r2 = p.r2 + p.r[d] * p.r[d];
  }
  return p;
}
template <KernelTerms terms, class V, int Dim, class Kernel>
inline void evaluate_kernel(Pair<V, Dim>& p, const Kernel& kernel) {
  if constexpr (terms == KernelTerms::value) {
    p.w = kernel.value_squared(p.r2);
    p.f = V(scalar_t<V>(0));
  } else {
    const auto kv = kernel(p.r2);
    p.w = kv.w;
    p.f = kv.f;
  }
}
} // namespace detail

/// Scalar reference gather over the cells of `block`. Pairs beyond the cutoff are skipped by a
/// branch; they would add exact zeros, so this equals a branch-free scalar sum.
template <class Cells, class Eval, KernelShape Shape, Real T, int Dim>
void gather_scalar(const Cells& cells, const std::type_identity_t<PositionArrays<T, Dim>>& x,
                   const ShapedKernel<Shape, T, Dim>& kernel, const Eval& eval, CellBlock block) {
  constexpr int terms = Eval::terms;
  const T cutoff2 = cells.cutoff() * cells.cutoff();
  const Broadcast<T> ld;
  for (std::size_t k = block.begin; k < block.end; ++k) {
    const auto ranges = cells.neighbour_ranges(k);
    const auto [first, last] = cells.cell_particles(k);
    for (std::size_t a = first; a < last; ++a) {
      if (!wants_particle(eval, a))
        continue;
      const auto side_a = load_own_side(eval, a, ld);
      std::array<T, terms> sum{};
      for (const auto& range : ranges) {
        std::array<T, Dim> xa;
        for (int d = 0; d < Dim; ++d)
          xa[d] = x[d][a] - range.shift[d];
        for (std::size_t b = range.begin; b < range.end; ++b) {
          auto p = detail::pair_geometry<T, Dim, Broadcast<T>, T>(xa, x, b, ld);
          if (p.r2 >= cutoff2)
            continue;
          detail::evaluate_kernel<kernel_terms_of<Eval>()>(p, kernel);
          const auto c = eval(p, side_a, eval.load(b, ld));
          for (int t = 0; t < terms; ++t)
            sum[t] += c[t];
        }
      }
      eval.store(a, sum);
    }
  }
}

/// SIMD gather over the cells of `block`, vectorised over the neighbours b of one particle:
/// each merged stencil range is walked in full batches of consecutive particles, then one
/// masked partial batch (batches wholly outside the cutoff are skipped for evaluators that ask,
/// see skips_empty_batches). Arch is the xsimd architecture, chosen by the instantiating source. n
/// is the number of particles in the arrays (partial batches never read past it).
template <class Arch, class Cells, class Eval, KernelShape Shape, Real T, int Dim>
void gather_simd(const Cells& cells, const std::type_identity_t<PositionArrays<T, Dim>>& x,
                 const ShapedKernel<Shape, T, Dim>& kernel, const Eval& eval, CellBlock block,
                 std::size_t n) {
  using B = xsimd::batch<T, Arch>;
  constexpr std::size_t L = B::size;
  constexpr int terms = Eval::terms;
  const B iota = lane_iota<B>();
  const B cutoff2(cells.cutoff() * cells.cutoff());
  const Broadcast<B> broadcast;
  const Consecutive<B> consecutive;
  for (std::size_t k = block.begin; k < block.end; ++k) {
    const auto ranges = cells.neighbour_ranges(k);
    const auto [first, last] = cells.cell_particles(k);
    for (std::size_t a = first; a < last; ++a) {
      if (!wants_particle(eval, a))
        continue;
      const auto side_a = load_own_side(eval, a, broadcast);
      std::array<B, terms> acc;
      acc.fill(B(T(0)));
      for (const auto& range : ranges) {
        std::array<B, Dim> xa;
        for (int d = 0; d < Dim; ++d)
          xa[d] = B(x[d][a] - range.shift[d]);
        std::size_t b = range.begin;
        for (; b + L <= range.end; b += L) {
          if (!batch_contributes(eval, b, consecutive))
            continue;
          auto p = detail::pair_geometry<B, Dim, Consecutive<B>, T>(xa, x, b, consecutive);
          if constexpr (skips_empty_batches<Eval>())
            if (xsimd::none(p.r2 < cutoff2))
              continue;
          detail::evaluate_kernel<kernel_terms_of<Eval>()>(p, kernel);
          const auto c = eval(p, side_a, eval.load(b, consecutive));
          for (int t = 0; t < terms; ++t)
            acc[t] += c[t];
        }
        if (b < range.end) {
          const std::size_t rest = range.end - b;
          const auto lane_valid = iota < B(T(rest));
          auto partial = [&](const auto& ld) {
            using Loader = std::decay_t<decltype(ld)>;
            if (!batch_contributes(eval, b, ld))
              return;
            auto p = detail::pair_geometry<B, Dim, Loader, T>(xa, x, b, ld);
            if constexpr (skips_empty_batches<Eval>())
              if (xsimd::none(lane_valid && (p.r2 < cutoff2)))
                return;
            detail::evaluate_kernel<kernel_terms_of<Eval>()>(p, kernel);
            const auto c = eval(p, side_a, eval.load(b, ld));
            for (int t = 0; t < terms; ++t)
              acc[t] += select(lane_valid, c[t], B(T(0)));
          };
          if (b + L <= n)
            partial(consecutive); // lanes past the range are real particles, masked out
          else
            partial(ConsecutivePartial<B>{rest});
        }
      }
      std::array<T, terms> sum;
      for (int t = 0; t < terms; ++t)
        sum[t] = horizontal_sum(acc[t]);
      eval.store(a, sum);
    }
  }
}

/// Which loop driver a pass runs: the scalar reference or the SIMD driver.
enum class Backend { scalar, simd };

/// The checks every compiled pass makes before it runs: the cell list matches the view's
/// generation (StaleCellList), every field of the view is bound and the view holds the
/// particles the list was built for.
template <class Cells, class ViewT>
void check_pass(const Cells& cells, const ViewT& view) {
  cells.check(view.generation());
  view.validate();
  if (view.size() != cells.particle_count())
    throw StaleCellList("view holds " + std::to_string(view.size()) +
                        " particles, the cell list was built for " +
                        std::to_string(cells.particle_count()));
}

/// Runs evaluator `eval` over the cells of `block` with the chosen driver, after check_pass
/// and a check that the block lies inside the cell list. Arch is the SIMD architecture of the
/// calling source.
template <class Arch, class Cells, class ViewT, class Eval, Real T, int Dim>
void run_gather_pass(const Cells& cells, const SmoothingKernel<T, Dim>& kernel, const ViewT& view,
                     const Eval& eval, Backend backend, CellBlock block) {
  check_pass(cells, view);
  if (block.end > cells.cell_count() || block.begin > block.end)
    throw std::out_of_range("cell block [" + std::to_string(block.begin) + ", " +
                            std::to_string(block.end) + ") outside the " +
                            std::to_string(cells.cell_count()) + " non-empty cells");
  const PositionArrays<T, Dim> x = view.template get_all<field::Position>();
  with_shape(kernel, [&](const auto& shaped) {
    if (backend == Backend::scalar)
      gather_scalar(cells, x, shaped, eval, block);
    else
      gather_simd<Arch>(cells, x, shaped, eval, block, view.size());
  });
}

// --- reduce: max over particles (time-step rules) ------------------------------------------------

// A reduction evaluator R provides `auto load(k, loader)` and `V operator()(const Side&)`, the
// per-particle value. max is exact in any order, so the result never depends on the split.

/// Largest R-value over particles [begin, end), scalar reference (lowest() if empty).
template <class Red, Real T>
T reduce_max_scalar(const Red& red, std::size_t begin, std::size_t end) {
  T m = std::numeric_limits<T>::lowest();
  const Broadcast<T> ld;
  for (std::size_t k = begin; k < end; ++k)
    m = max(m, red(red.load(k, ld)));
  return m;
}

/// Largest R-value over particles [begin, end) with batches of Arch; n as in gather_simd.
template <class Arch, class Red, Real T>
T reduce_max_simd(const Red& red, std::size_t begin, std::size_t end, std::size_t n) {
  using B = xsimd::batch<T, Arch>;
  constexpr std::size_t L = B::size;
  const B lowest(std::numeric_limits<T>::lowest());
  B m = lowest;
  std::size_t k = begin;
  const Consecutive<B> consecutive;
  for (; k + L <= end; k += L)
    m = max(m, red(red.load(k, consecutive)));
  if (k < end) {
    const std::size_t rest = end - k;
    const auto valid = lane_iota<B>() < B(T(rest));
    const B v =
        k + L <= n ? red(red.load(k, consecutive)) : red(red.load(k, ConsecutivePartial<B>{rest}));
    m = max(m, select(valid, v, lowest));
  }
  return horizontal_max(m);
}

} // namespace biosph::kernels
