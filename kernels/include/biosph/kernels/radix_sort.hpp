#pragma once
// Stable least-significant-digit radix sort of 64-bit keys that produces the sorting
// permutation. Its work buffers are members, reused across calls: a neighbour rebuild does not
// allocate once the particle count has been seen.

#include "biosph/kernels/particle_buffer.hpp"

#include <cstdint>
#include <span>
#include <vector>

namespace biosph::kernels {

class RadixSorter {
 public:
  /// Sorts keys (stably) and writes the permutation into order (order.source(k) is the old index
  /// of the k-th smallest key) and the sorted keys into sorted_keys.
  void sort(std::span<const std::uint64_t> keys, Permutation& order,
            std::vector<std::uint64_t>& sorted_keys);

 private:
  static constexpr int digit_bits = 11; // 2048 buckets: one histogram fits in L1
  std::vector<std::uint64_t> keys_tmp_;
  std::vector<std::uint32_t> index_tmp_;
  std::vector<std::uint32_t> histogram_;
};

} // namespace biosph::kernels
