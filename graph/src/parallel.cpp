#include "biosph/graph/parallel.hpp"

namespace biosph::graph {

ThreadLimit::ThreadLimit(std::size_t threads) {
  if (threads > 0)
    control_ = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                     threads);
}
ThreadLimit::~ThreadLimit() = default;

std::size_t ThreadLimit::active() {
  return tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
}

} // namespace biosph::graph
