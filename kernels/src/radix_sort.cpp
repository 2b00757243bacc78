#include "biosph/kernels/radix_sort.hpp"

#include <algorithm>
#include <bit>
#include <stdexcept>

namespace biosph::kernels {

void RadixSorter::sort(std::span<const std::uint64_t> keys, Permutation& order,
                       std::vector<std::uint64_t>& sorted_keys) {
  const std::size_t n = keys.size();
  if (n > std::size_t(UINT32_MAX))
    throw std::length_error("RadixSorter: more than 2^32 - 1 particles");
  auto& index = order.storage();
  index.resize(n);
  sorted_keys.assign(keys.begin(), keys.end());
  for (std::size_t k = 0; k < n; ++k)
    index[k] = std::uint32_t(k);

  // Already ordered (a rebuild where no particle changed cell order): nothing to do.
  if (std::is_sorted(sorted_keys.begin(), sorted_keys.end())) {
    order.finish();
    return;
  }

  std::uint64_t max_key = 0;
  for (auto k : sorted_keys)
    max_key = std::max(max_key, k);
  const int bits = std::max(1, int(std::bit_width(max_key)));
  const int passes = (bits + digit_bits - 1) / digit_bits;
  constexpr std::size_t buckets = std::size_t(1) << digit_bits;
  constexpr std::uint64_t mask = buckets - 1;

  // One read of the keys fills the histograms of every digit.
  histogram_.assign(buckets * passes, 0);
  for (auto key : sorted_keys)
    for (int p = 0; p < passes; ++p)
      ++histogram_[p * buckets + ((key >> (p * digit_bits)) & mask)];

  keys_tmp_.resize(n);
  index_tmp_.resize(n);
  for (int p = 0; p < passes; ++p) {
    std::uint32_t* count = histogram_.data() + p * buckets;
    if (std::find(count, count + buckets, std::uint32_t(n)) != count + buckets)
      continue;               // every key has the same digit here: the pass would not move anything
    std::uint32_t offset = 0; // exclusive prefix sum: first slot of each bucket
    for (std::size_t b = 0; b < buckets; ++b) {
      const std::uint32_t c = count[b];
      count[b] = offset;
      offset += c;
    }
    const int shift = p * digit_bits;
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint64_t key = sorted_keys[k];
      const std::uint32_t dst = count[(key >> shift) & mask]++;
      keys_tmp_[dst] = key;
      index_tmp_[dst] = index[k];
    }
    sorted_keys.swap(keys_tmp_);
    index.swap(index_tmp_);
  }
  order.finish();
}

} // namespace biosph::kernels
