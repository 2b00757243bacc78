#include "biosph/kernels/morton.hpp"
#include "biosph/kernels/radix_sort.hpp"

#include <doctest/doctest.h>

#include <algorithm>
#include <numeric>
#include <random>

using namespace biosph::kernels;

TEST_CASE_TEMPLATE("morton: encode/decode round trip over the whole coordinate range", D,
                   std::integral_constant<int, 2>, std::integral_constant<int, 3>) {
  constexpr int Dim = D::value;
  std::mt19937_64 rng(3);
  const std::uint64_t limit = morton_axis_limit<Dim>;
  for (int k = 0; k < 20000; ++k) {
    std::array<std::uint32_t, Dim> c;
    for (auto& x : c)
      x = std::uint32_t(rng() % limit);
    if (k == 0)
      c.fill(std::uint32_t(limit - 1)); // all bits set
    CHECK(morton_decode<Dim>(morton_encode<Dim>(c)) == c);
  }
}

TEST_CASE("morton: interleaving order and monotonicity along each axis") {
  // 3D: bit 0 is x, bit 1 is y, bit 2 is z: the 2x2x2 block is visited x fastest.
  CHECK(morton_encode<3>({1, 0, 0}) == 1);
  CHECK(morton_encode<3>({0, 1, 0}) == 2);
  CHECK(morton_encode<3>({0, 0, 1}) == 4);
  CHECK(morton_encode<3>({1, 1, 1}) == 7);
  CHECK(morton_encode<3>({2, 0, 0}) == 8);
  CHECK(morton_encode<2>({1, 1}) == 3);
  CHECK(morton_encode<2>({0, 2}) == 8);
  // Parent cell of the octree: dropping the last Dim bits halves every coordinate.
  std::mt19937 rng(5);
  for (int k = 0; k < 1000; ++k) {
    const std::array<std::uint32_t, 3> c{std::uint32_t(rng() % 100000),
                                         std::uint32_t(rng() % 100000),
                                         std::uint32_t(rng() % 100000)};
    CHECK((morton_encode<3>(c) >> 3) == morton_encode<3>({c[0] / 2, c[1] / 2, c[2] / 2}));
    // strictly increasing along each axis with the others fixed
    for (int a = 0; a < 3; ++a) {
      auto up = c;
      ++up[a];
      CHECK(morton_encode<3>(up) > morton_encode<3>(c));
    }
  }
}

TEST_CASE("radix sort: sorted keys are monotone and the permutation is the stable order") {
  std::mt19937_64 rng(9);
  RadixSorter sorter;
  Permutation order;
  std::vector<std::uint64_t> sorted;
  for (int bits : {3, 11, 22, 40, 63}) {
    for (std::size_t n : {std::size_t(0), std::size_t(1), std::size_t(1000), std::size_t(50000)}) {
      std::vector<std::uint64_t> keys(n);
      for (auto& k : keys)
        k = rng() >> (64 - bits); // many duplicates for few bits
      sorter.sort(keys, order, sorted);
      REQUIRE(order.size() == n);
      CHECK(std::is_sorted(sorted.begin(), sorted.end()));
      std::vector<std::uint32_t> expected(n);
      std::iota(expected.begin(), expected.end(), 0u);
      std::stable_sort(expected.begin(), expected.end(),
                       [&](auto a, auto b) { return keys[a] < keys[b]; });
      CHECK(std::equal(expected.begin(), expected.end(), order.sources().begin()));
      for (std::size_t k = 0; k < n; ++k)
        REQUIRE(sorted[k] == keys[order.source(k)]);
    }
  }
}

TEST_CASE("radix sort: already sorted input gives the identity") {
  RadixSorter sorter;
  Permutation order;
  std::vector<std::uint64_t> sorted, keys(100);
  std::iota(keys.begin(), keys.end(), 5u);
  sorter.sort(keys, order, sorted);
  CHECK(order.is_identity());
  keys[10] = 0;
  sorter.sort(keys, order, sorted);
  CHECK_FALSE(order.is_identity());
  CHECK(order.source(0) == 10);
}
