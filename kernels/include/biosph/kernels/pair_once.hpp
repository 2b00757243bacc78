#pragma once
// each_pair_once: the loop driver that evaluates every pair once (DESIGN.md "Kernels:
// evaluators and loop drivers"; docs/kernels.md, "Each pair once").
//
// The gather (gather.hpp) visits a pair from both sides. For a sum whose pair term is
// symmetric or antisymmetric -- a gains m_b g_ab and b gains +-m_a g_ab with the same g_ab
// (Newton's third law for the momentum equation, Eq. 14; the continuity equation, Eq. 12) --
// one visit can serve both: the driver walks, for every particle a, the neighbours b > a of
// its stencil, and adds b's share to b while it sums a's. The b side is a batch of
// consecutive particles, so its update is a contiguous load, add and store.
//
// The particles of a group (docs/kernels.md, "Groups") share one stencil, so the driver walks
// them in blocks of up to `pair_block` (an evaluator's hint, 1 to 4, default 2): each batch of
// b is loaded once for the block, every particle a0 + i of it takes the lanes b > a0 + i, and
// the block's shares go to b in one load, add and store. The pair work is the same; what the
// block saves is the loads of b, the stores of its shares and the loop around them
// (docs/kernels.md, "Blocks of particles a": 1.12-1.17 times the momentum pass, 1.12-1.15
// times continuity).
//
// Threads would write the same b, so the sorted particles are cut into a fixed number of
// chunks by particle count (it depends on the particle count only, never on the threads), and
// each chunk sums into arrays of its own: over its own particles, and over its reach, the
// particles past its end that its stencils reach (a thin layer at the chunk's edges in Morton
// order). Only those two regions are cleared and read. After every chunk has walked, each
// chunk's particles take their own sum, then the shares of the chunks before theirs, in chunk
// order, and the evaluator stores the total. The order of every addition is thus fixed by the
// cell list and the chunk count: the bits are the same for any number of threads (not for
// another chunk count: the gather and this driver agree to round-off, not bit for bit). The
// chunks and their reach depend on the cell table only, so they are found once per table
// (CellList::table_id), not once per pass.
//
// An evaluator E provides what a gather evaluator does (load, store, terms, optionally wants,
// load_own and kernel_terms), optionally pair_block, a Side with a member m (the weight m_b of
// the pair term), and
//   static constexpr PairSymmetry symmetry;
//   std::array<V, terms> pair(const Pair<V, Dim>&, const Side& a, const Side& b) const;  g_ab
// with a gaining m_b g_ab and b gaining m_a g_ab (symmetric) or -m_a g_ab (antisymmetric).
// Every particle is walked as a, whether it wants a sum or not (a wall is a neighbour of the
// fluid after it in the order); only the sums of the particles it wants are stored. An
// evaluator may also provide `bool wants_any(std::size_t k, const Loader&) const`, whether any
// lane at k wants a sum: a particle that wants none then skips the batches of others like it
// (the walls' pairs among themselves).

#include "biosph/kernels/gather.hpp"
#include "biosph/kernels/parallel_for.hpp"

#include <xsimd/xsimd.hpp>

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

namespace biosph::kernels {

/// What b gains of the pair term g_ab of which a gains m_b g_ab.
enum class PairSymmetry {
  symmetric,    ///< +m_a g_ab (the continuity equation: (v_a - v_b) . grad_a W is even)
  antisymmetric ///< -m_a g_ab (the momentum equation: equal and opposite forces)
};

/// The driver's working arrays, kept between passes so that a run allocates nothing once its
/// particle count settles. One per pass (a stage holds its own); not for two passes at once.
template <Real T>
struct PairOnceScratch {
  /// Chunks: n / min_chunk_particles of them, at least 1 and at most max_chunks. More chunks
  /// spread better over threads; each one adds a layer of shares past its end to clear and sum.
  std::size_t max_chunks = 8;
  std::size_t min_chunk_particles = 2048;

  /// Particles [begin, end) past a chunk's end that its pairs reach.
  struct Interval {
    std::uint32_t begin = 0, end = 0;
  };
  struct Chunk {
    std::size_t cell_begin = 0, cell_end = 0; ///< its cells
    std::size_t first = 0, last = 0;          ///< its particles
    std::vector<Interval> reach;              ///< sorted, disjoint
    /// terms x stride sums indexed by particle, of which only [first, last) and `reach` (each
    /// with a batch of padding for the lanes past a range) are cleared and read. Left
    /// uninitialised elsewhere, so its untouched pages cost no memory.
    std::unique_ptr<T[]> sums;
    std::size_t capacity = 0;
    T* term(int t, std::size_t stride) const { return sums.get() + std::size_t(t) * stride; }
  };
  std::vector<Chunk> chunks;
  std::size_t stride = 0;  ///< n + lanes
  std::uint64_t table = 0; ///< the CellList::table_id the chunks were cut for

  std::size_t chunk_count(std::size_t n) const {
    return std::clamp<std::size_t>(n / std::max<std::size_t>(min_chunk_particles, 1), 1,
                                   std::max<std::size_t>(max_chunks, 1));
  }

  /// Cuts the cells of `cells` into chunks of about equal particle counts, each with room for
  /// `terms` sums over n particles and a batch of `lanes` more.
  template <class Cells>
  void split(const Cells& cells, std::size_t n, int terms, std::size_t lanes) {
    const std::size_t count = chunk_count(n);
    if (cells.table_id() != 0 && cells.table_id() == table && count == chunks.size() &&
        n + lanes == stride && std::size_t(terms) * stride <= chunks.front().capacity)
      return; // the table the chunks and their reach were made for (most steps)
    table = cells.table_id();
    chunks.resize(count);
    stride = n + lanes;
    const std::size_t groups = cells.cell_count();
    std::size_t k = 0;
    for (std::size_t c = 0; c < count; ++c) {
      Chunk& ch = chunks[c];
      ch.cell_begin = k;
      if (c + 1 == count) {
        k = groups;
      } else {
        const std::size_t target = (c + 1) * n / count; // the first particle of the next chunk
        while (k < groups && cells.cell_particles(k).first < target)
          ++k;
      }
      ch.cell_end = k;
      ch.first = ch.cell_begin < groups ? cells.cell_particles(ch.cell_begin).first : n;
      ch.last =
          ch.cell_end > ch.cell_begin ? cells.cell_particles(ch.cell_end - 1).second : ch.first;
      if (ch.capacity < std::size_t(terms) * stride) {
        ch.capacity = std::size_t(terms) * stride;
        ch.sums.reset(new T[ch.capacity]);
      }
      find_reach(cells, ch);
    }
  }

  /// Clears chunk `ch`'s sums over its own particles and its reach, each with `lanes` of
  /// padding.
  void prepare(Chunk& ch, int terms, std::size_t lanes) const {
    for (int t = 0; t < terms; ++t) {
      T* s = ch.term(t, stride);
      std::fill(s + ch.first, s + ch.last + lanes, T(0));
      for (const Interval& iv : ch.reach)
        std::fill(s + iv.begin, s + iv.end + lanes, T(0));
    }
  }

  /// The particles past chunk `ch` that its stencils reach, merged and sorted. It depends on
  /// the cell table only; found in every pass, it cost a tenth of a light pass.
  template <class Cells>
  static void find_reach(const Cells& cells, Chunk& ch) {
    ch.reach.clear();
    for (std::size_t k = ch.cell_begin; k < ch.cell_end; ++k)
      for (const auto& r : cells.neighbour_ranges(k))
        if (r.end > ch.last)
          ch.reach.push_back({std::max<std::uint32_t>(r.begin, std::uint32_t(ch.last)), r.end});
    std::sort(ch.reach.begin(), ch.reach.end(),
              [](const Interval& x, const Interval& y) { return x.begin < y.begin; });
    std::size_t merged = 0;
    for (const Interval& iv : ch.reach) {
      if (merged > 0 && iv.begin <= ch.reach[merged - 1].end)
        ch.reach[merged - 1].end = std::max(ch.reach[merged - 1].end, iv.end);
      else
        ch.reach[merged++] = iv;
    }
    ch.reach.resize(merged);
  }
};

/// How a stage runs each_pair_once: where its chunks run (a model passes
/// graph::parallel_chunks(1)) and the scratch it keeps between steps.
template <Real T>
struct PairOnceRunner {
  PairOnceRunner() = default; ///< the chunks one after another in the calling thread
  explicit PairOnceRunner(ParallelFor chunks)
      : parallel(std::move(chunks)) {}
  ParallelFor parallel = serial_for;
  std::shared_ptr<PairOnceScratch<T>> scratch = std::make_shared<PairOnceScratch<T>>();
};

/// How many consecutive particles a of a group walk their stencil together, each batch of b
/// loaded once and its shares stored once for all of them: an evaluator's `static constexpr
/// std::size_t pair_block` (at most 4), else 2.
template <class Eval>
constexpr std::size_t pair_block_of() {
  if constexpr (requires { Eval::pair_block; }) {
    static_assert(Eval::pair_block >= 1 && Eval::pair_block <= 4, "pair_block: 1 to 4");
    return Eval::pair_block;
  } else {
    return 2;
  }
}

namespace detail {

/// Whether the batch at k holds a particle that wants a sum (true without wants_any).
template <class Eval, class Ld>
bool batch_wants_any(const Eval& eval, std::size_t k, const Ld& ld) {
  if constexpr (requires { eval.wants_any(k, ld); })
    return eval.wants_any(k, ld);
  else
    return true;
}

/// Walks the pairs (a, b > a) of chunk `ch`, a's and b's shares into the chunk's own sums.
template <class Arch, class Cells, class Eval, KernelShape Shape, Real T, int Dim>
void walk_chunk(const Cells& cells, const std::type_identity_t<PositionArrays<T, Dim>>& positions,
                const ShapedKernel<Shape, T, Dim>& shaped_kernel, const Eval& evaluator,
                const PairOnceScratch<T>& scratch, typename PairOnceScratch<T>::Chunk& ch,
                std::size_t n) {
  using B = xsimd::batch<T, Arch>;
  constexpr std::size_t L = B::size;
  constexpr int terms = Eval::terms;
  const T reaction = Eval::symmetry == PairSymmetry::symmetric ? T(1) : T(-1);
  const B iota = lane_iota<B>();
  const B cutoff2(cells.cutoff() * cells.cutoff());
  const Broadcast<B> broadcast;
  const Consecutive<B> consecutive;
  // Local copies: the SIMD stores of b's shares may alias anything reached through a
  // reference, which would make the compiler reload every pointer after each store.
  const Eval eval = evaluator;
  const PositionArrays<T, Dim> x = positions;
  const ShapedKernel<Shape, T, Dim> kernel = shaped_kernel;
  scratch.prepare(ch, terms, L);
  std::array<T*, terms> sums;
  for (int t = 0; t < terms; ++t)
    sums[t] = ch.term(t, scratch.stride);
  // Walks the pairs of A consecutive particles a0, a0 + 1, ... of one group with the
  // neighbours b > a0 of their (shared) stencil: each batch of b is loaded once and its shares
  // stored once for all A of them; particle a0 + i takes the lanes b > a0 + i.
  constexpr std::size_t block = pair_block_of<Eval>();
  auto walk = [&]<std::size_t A>(std::integral_constant<std::size_t, A>, std::size_t a0,
                                 const auto& ranges) {
    std::array<bool, A> a_wants;
    bool any_wants = false;
    using SideA = decltype(load_own_side(eval, a0, broadcast));
    std::array<SideA, A> side_a;
    std::array<B, A> m_a;
    std::array<std::array<B, terms>, A> acc;
    for (std::size_t i = 0; i < A; ++i) {
      a_wants[i] = wants_particle(eval, a0 + i);
      any_wants = any_wants || a_wants[i];
      side_a[i] = load_own_side(eval, a0 + i, broadcast);
      m_a[i] = B(reaction) * side_a[i].m;
      acc[i].fill(B(T(0)));
    }
    for (const NeighbourRange<T, Dim> range : ranges) {
      const std::size_t end = range.end;
      if (end <= a0 + 1)
        continue;
      std::array<std::array<B, Dim>, A> xa;
      for (std::size_t i = 0; i < A; ++i)
        for (int d = 0; d < Dim; ++d)
          xa[i][d] = B(x[d][a0 + i] - range.shift[d]);
      std::size_t b = std::max<std::size_t>(range.begin, a0 + 1);
      auto visit = [&](const auto& ld) {
        using Loader = std::decay_t<decltype(ld)>;
        if (!any_wants && !batch_wants_any(eval, b, ld))
          return; // no side takes a share
        std::array<Pair<B, Dim>, A> p;
        for (std::size_t i = 0; i < A; ++i)
          p[i] = pair_geometry<B, Dim, Loader, T>(xa[i], x, b, ld);
        if constexpr (skips_empty_batches<Eval>()) {
          bool none = true;
          for (std::size_t i = 0; i < A; ++i)
            none = none && xsimd::none(p[i].r2 < cutoff2);
          if (none)
            return; // every lane outside the support: nothing for either side
        }
        const auto side_b = eval.load(b, ld);
        // lanes past the range add nothing (select: they may hold inf or NaN), so the
        // store may cover them: the padding cleared by prepare()
        const auto valid = iota < B(T(end - b));
        std::array<B, terms> share;
        share.fill(B(T(0)));
        for (std::size_t i = 0; i < A; ++i) {
          evaluate_kernel<kernel_terms_of<Eval>()>(p[i], kernel);
          auto g = eval.pair(p[i], side_a[i], side_b);
          // a0 + i takes b > a0 + i: only the batch that starts at a0 + 1 holds b <= a0 + i.
          // The offset is taken in integers: in float, indices past 2^24 would round.
          const auto offset = std::ptrdiff_t(a0 + i) - std::ptrdiff_t(b);
          const auto lanes = i == 0 ? valid : valid && (iota > B(T(offset)));
          for (int t = 0; t < terms; ++t) {
            g[t] = select(lanes, g[t], B(T(0)));
            acc[i][t] += side_b.m * g[t];
            share[t] = fma(m_a[i], g[t], share[t]);
          }
        }
        for (int t = 0; t < terms; ++t)
          (B::load_unaligned(sums[t] + b) + share[t]).store_unaligned(sums[t] + b);
      };
      // batches that lie inside the arrays, then (for the last particles) the one that
      // does not: its loads copy what there is. Keeping that loader out of the loop keeps
      // the loop's registers its own (with it inside, the pass ran 1.6 times slower).
      for (; b < end && b + L <= n; b += L)
        visit(consecutive);
      if (b < end)
        visit(ConsecutivePartial<B>{n - b});
    }
    for (std::size_t i = 0; i < A; ++i)
      if (a_wants[i])
        for (int t = 0; t < terms; ++t)
          sums[t][a0 + i] += horizontal_sum(acc[i][t]);
  };
  for (std::size_t k = ch.cell_begin; k < ch.cell_end; ++k) {
    const auto ranges = cells.neighbour_ranges(k);
    const auto [first_a, last_a] = cells.cell_particles(k);
    std::size_t a = first_a;
    for (; a + block <= last_a; a += block)
      walk(std::integral_constant<std::size_t, block>{}, a, ranges);
    // the rest, fewer than `block`
    if constexpr (block >= 4)
      if (last_a - a == 3) {
        walk(std::integral_constant<std::size_t, 3>{}, a, ranges);
        continue;
      }
    if constexpr (block >= 3)
      if (last_a - a == 2) {
        walk(std::integral_constant<std::size_t, 2>{}, a, ranges);
        continue;
      }
    if (last_a - a == 1)
      walk(std::integral_constant<std::size_t, 1>{}, a, ranges);
  }
}

} // namespace detail

/// Runs evaluator `eval` (see the header) over every pair of the cell list once, the chunks of
/// `scratch` through `parallel`, and stores the sums of the particles eval wants. n is the
/// number of particles in the arrays; x their positions.
template <class Arch, class Cells, class Eval, KernelShape Shape, Real T, int Dim>
void each_pair_once(const Cells& cells, const std::type_identity_t<PositionArrays<T, Dim>>& x,
                    const ShapedKernel<Shape, T, Dim>& kernel, const Eval& eval,
                    PairOnceScratch<T>& scratch, const ParallelFor& parallel, std::size_t n) {
  using B = xsimd::batch<T, Arch>;
  constexpr int terms = Eval::terms;
  scratch.split(cells, n, terms, B::size);
  auto& chunks = scratch.chunks;
  parallel(chunks.size(), [&](std::size_t begin, std::size_t end) {
    for (std::size_t c = begin; c < end; ++c)
      detail::walk_chunk<Arch>(cells, x, kernel, eval, scratch, chunks[c], n);
  });
  parallel(chunks.size(), [&](std::size_t begin, std::size_t end) {
    for (std::size_t d = begin; d < end; ++d) {
      const auto& ch = chunks[d];
      for (int t = 0; t < terms; ++t) {
        T* total = ch.term(t, scratch.stride);
        for (std::size_t c = 0; c < d; ++c) { // the shares of the chunks before, in order
          const T* s = chunks[c].term(t, scratch.stride);
          for (const auto& iv : chunks[c].reach) {
            const std::size_t to = std::min<std::size_t>(iv.end, ch.last);
            for (std::size_t i = std::max<std::size_t>(iv.begin, ch.first); i < to; ++i)
              total[i] += s[i];
          }
        }
      }
      for (std::size_t i = ch.first; i < ch.last; ++i) {
        if (!wants_particle(eval, i))
          continue;
        std::array<T, terms> total;
        for (int t = 0; t < terms; ++t)
          total[t] = ch.term(t, scratch.stride)[i];
        eval.store(i, total);
      }
    }
  });
}

/// each_pair_once over a view's particles after check_pass (as run_gather_pass).
template <class Arch, class Cells, class ViewT, class Eval, Real T, int Dim>
void run_pair_once_pass(const Cells& cells, const SmoothingKernel<T, Dim>& kernel,
                        const ViewT& view, const Eval& eval, const PairOnceRunner<T>& runner) {
  check_pass(cells, view);
  const PositionArrays<T, Dim> x = view.template get_all<field::Position>();
  with_shape(kernel, [&](const auto& shaped) {
    each_pair_once<Arch>(cells, x, shaped, eval, *runner.scratch, runner.parallel, view.size());
  });
}

} // namespace biosph::kernels
