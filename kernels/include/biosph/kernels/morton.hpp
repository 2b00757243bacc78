#pragma once
// Morton (Z-order) codes of integer cell coordinates (DESIGN.md "Neighbourhood"): interleaving
// the bits keeps cells that are close in space mostly close in the sorted order, so a cell's
// stencil touches few cache lines. 2D: 2 x 32 bits; 3D: 3 x 21 bits.

#include <array>
#include <cstdint>

namespace biosph::kernels {

/// Largest number of cells along one axis that a Morton key can address.
template <int Dim>
inline constexpr std::uint64_t morton_axis_limit = Dim == 3 ? (std::uint64_t(1) << 21)
                                                            : (std::uint64_t(1) << 32);

namespace detail {
constexpr std::uint64_t spread_bits_3(std::uint64_t x) {
  x &= 0x1fffff;
  x = (x | x << 32) & 0x1f00000000ffffULL;
  x = (x | x << 16) & 0x1f0000ff0000ffULL;
  x = (x | x << 8) & 0x100f00f00f00f00fULL;
  x = (x | x << 4) & 0x10c30c30c30c30c3ULL;
  x = (x | x << 2) & 0x1249249249249249ULL;
  return x;
}
constexpr std::uint64_t compact_bits_3(std::uint64_t x) {
  x &= 0x1249249249249249ULL;
  x = (x ^ (x >> 2)) & 0x10c30c30c30c30c3ULL;
  x = (x ^ (x >> 4)) & 0x100f00f00f00f00fULL;
  x = (x ^ (x >> 8)) & 0x1f0000ff0000ffULL;
  x = (x ^ (x >> 16)) & 0x1f00000000ffffULL;
  x = (x ^ (x >> 32)) & 0x1fffffULL;
  return x;
}
constexpr std::uint64_t spread_bits_2(std::uint64_t x) {
  x &= 0xffffffffULL;
  x = (x | x << 16) & 0x0000ffff0000ffffULL;
  x = (x | x << 8) & 0x00ff00ff00ff00ffULL;
  x = (x | x << 4) & 0x0f0f0f0f0f0f0f0fULL;
  x = (x | x << 2) & 0x3333333333333333ULL;
  x = (x | x << 1) & 0x5555555555555555ULL;
  return x;
}
constexpr std::uint64_t compact_bits_2(std::uint64_t x) {
  x &= 0x5555555555555555ULL;
  x = (x ^ (x >> 1)) & 0x3333333333333333ULL;
  x = (x ^ (x >> 2)) & 0x0f0f0f0f0f0f0f0fULL;
  x = (x ^ (x >> 4)) & 0x00ff00ff00ff00ffULL;
  x = (x ^ (x >> 8)) & 0x0000ffff0000ffffULL;
  x = (x ^ (x >> 16)) & 0x00000000ffffffffULL;
  return x;
}
} // namespace detail

/// Morton key of cell coordinates c (each < morton_axis_limit<Dim>); axis 0 is the lowest bit.
template <int Dim>
constexpr std::uint64_t morton_encode(const std::array<std::uint32_t, Dim>& c) {
  if constexpr (Dim == 3)
    return detail::spread_bits_3(c[0]) | detail::spread_bits_3(c[1]) << 1 |
           detail::spread_bits_3(c[2]) << 2;
  else
    return detail::spread_bits_2(c[0]) | detail::spread_bits_2(c[1]) << 1;
}

/// Inverse of morton_encode.
template <int Dim>
constexpr std::array<std::uint32_t, Dim> morton_decode(std::uint64_t key) {
  if constexpr (Dim == 3)
    return {std::uint32_t(detail::compact_bits_3(key)),
            std::uint32_t(detail::compact_bits_3(key >> 1)),
            std::uint32_t(detail::compact_bits_3(key >> 2))};
  else
    return {std::uint32_t(detail::compact_bits_2(key)),
            std::uint32_t(detail::compact_bits_2(key >> 1))};
}

} // namespace biosph::kernels
