#pragma once
// Parallel execution of kernel passes over blocks of Morton-contiguous cells (DESIGN.md
// "Stages and the graph"). A pass writes only the particles of the cells it is given, so any
// split gives the same bits; TBB decides how blocks map onto threads.

#include "biosph/kernels/gather.hpp"

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/parallel_for.h>
#include <oneapi/tbb/parallel_reduce.h>

#include <algorithm>
#include <cstddef>
#include <limits>
#include <memory>

namespace biosph::graph {

/// Default least number of cells (the cell list's groups, a slab of a cell each) per task:
/// 256 groups are ~640 particles in the 2D example 3.1 and ~1,700 at 27 particles a 3D cell.
/// Against 16 and 64, 256 made the example 3.1 step 1.10 and 1.06 times faster on 1 thread
/// (the fastest of three runs, bench_fsi, 2026-12-18) and left 2 threads as they were: its
/// ~30 stages a step each split into tasks, and small tasks cost more than their work.
inline constexpr std::size_t default_cell_grain = 256;

/// Runs pass(kernels::CellBlock) over the cells [0, n_cells) in parallel blocks.
template <class Pass>
void for_each_cell_block(std::size_t n_cells, Pass&& pass, std::size_t grain = default_cell_grain) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_cells, std::max<std::size_t>(grain, 1)),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      pass(kernels::CellBlock{r.begin(), r.end()});
                    });
}

/// max over [0, n) of block_max(begin, end), computed in parallel blocks (exact in any order).
template <class T, class BlockMax>
T parallel_max(std::size_t n, BlockMax&& block_max, std::size_t grain = 4096) {
  return tbb::parallel_reduce(
      tbb::blocked_range<std::size_t>(0, n, std::max<std::size_t>(grain, 1)),
      std::numeric_limits<T>::lowest(),
      [&](const tbb::blocked_range<std::size_t>& r, T m) {
        return std::max(m, block_max(r.begin(), r.end()));
      },
      [](T a, T b) { return std::max(a, b); });
}

/// A kernels::ParallelFor that runs chunks of about `grain` particles on oneTBB (for the
/// rebuild: CellList::rebuild(buffer, parallel_chunks())).
inline kernels::ParallelFor parallel_chunks(std::size_t grain = 16384) {
  return [grain](std::size_t n, const kernels::ChunkBody& body) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, std::max<std::size_t>(grain, 1)),
                      [&](const tbb::blocked_range<std::size_t>& r) { body(r.begin(), r.end()); });
  };
}

/// Limits the number of TBB worker threads for its lifetime (0 = leave the default).
class ThreadLimit {
 public:
  explicit ThreadLimit(std::size_t threads);
  ~ThreadLimit();
  ThreadLimit(const ThreadLimit&) = delete;
  ThreadLimit& operator=(const ThreadLimit&) = delete;
  /// Threads TBB will use now.
  static std::size_t active();

 private:
  std::unique_ptr<tbb::global_control> control_;
};

} // namespace biosph::graph
