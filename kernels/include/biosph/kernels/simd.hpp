#pragma once
// Value-type helpers so that every evaluator and the smoothing kernel are written once, for a
// scalar (float/double) and for an xsimd batch. Nothing here picks an instruction set: the
// batch types come in as template arguments, chosen by the translation unit that instantiates
// the SIMD driver (see gather.hpp). Installed headers therefore never name a default-arch batch.

#include <xsimd/xsimd.hpp>

#include <array>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

#if defined(__AVX2__) || defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace biosph::kernels {

/// Scalar floating-point types the library is built for.
template <class T>
concept Real = std::same_as<T, float> || std::same_as<T, double>;

namespace detail {
template <class V>
struct value_traits {
  using scalar = V;
  static constexpr std::size_t lanes = 1;
};
template <class T, class A>
struct value_traits<xsimd::batch<T, A>> {
  using scalar = T;
  static constexpr std::size_t lanes = xsimd::batch<T, A>::size;
};
} // namespace detail

/// Scalar type of a value type (itself for scalars, the element type for batches).
template <class V>
using scalar_t = typename detail::value_traits<V>::scalar;

/// Number of lanes of a value type (1 for scalars).
template <class V>
inline constexpr std::size_t lanes_v = detail::value_traits<V>::lanes;

// --- select / min / max / fma written once for both kinds -------------------------------------

template <Real T>
inline T select(bool condition, T if_true, T if_false) {
  return condition ? if_true : if_false;
}
using xsimd::select;

template <Real T>
inline T max(T a, T b) {
  return a < b ? b : a;
}
template <Real T>
inline T min(T a, T b) {
  return b < a ? b : a;
}
using xsimd::max;
using xsimd::min;

/// Whether any lane of a comparison result holds (a scalar's bool is its one lane).
inline bool any_lane(bool condition) {
  return condition;
}
template <class T, class A>
inline bool any_lane(const xsimd::batch_bool<T, A>& condition) {
  return xsimd::any(condition);
}

template <Real T>
inline T sqrt(T x) {
  return std::sqrt(x);
}
using xsimd::sqrt;

template <Real T>
inline T pow(T x, T y) {
  return std::pow(x, y);
}
using xsimd::pow;

// --- reciprocal square root --------------------------------------------------------------------
// The smoothing kernel needs both q and 1/q; one reciprocal square root gives both (q = q2 * r,
// 1/q = r). A hardware estimate refined by Newton steps is several times cheaper than a sqrt plus
// a division on AVX-512. xsimd 8.1's own rsqrt cannot be used: on avx512f it calls
// _mm512_rsqrt28_pd, an AVX-512ER (Xeon Phi) instruction that Zen and Xeon cores do not have.

/// Exact 1/sqrt(x) for scalars (the reference path).
template <Real T>
inline T inverse_sqrt(T x) {
  return T(1) / std::sqrt(x);
}

namespace detail {
// One Newton step for y ~ 1/sqrt(x): y (1.5 - 0.5 x y^2); doubles the number of correct bits.
template <class B>
inline B newton_rsqrt(const B& x, const B& y) {
  using T = typename B::value_type;
  return y * xsimd::fnma(B(T(0.5)) * x, y * y, B(T(1.5)));
}
} // namespace detail

/// 1/sqrt(x) for positive, finite x, to within a few ulp of the exact value.
template <class T, class A>
inline xsimd::batch<T, A> inverse_sqrt(const xsimd::batch<T, A>& x) {
  using B = xsimd::batch<T, A>;
#if defined(__AVX512F__)
  if constexpr (std::is_base_of_v<xsimd::avx512f, A>) {
    if constexpr (std::is_same_v<T, double>) {
      // rsqrt14: relative error < 2^-14; two steps give ~2^-52.
      B y = B(_mm512_rsqrt14_pd(x));
      return detail::newton_rsqrt(x, detail::newton_rsqrt(x, y));
    } else {
      B y = B(_mm512_rsqrt14_ps(x));
      return detail::newton_rsqrt(x, y); // 2^-28 < float epsilon
    }
  }
#endif
  return B(T(1)) / xsimd::sqrt(x);
}

// --- horizontal sum ------------------------------------------------------------------------------

template <Real T>
inline T horizontal_sum(T x) {
  return x;
}
template <class T, class A>
inline T horizontal_sum(const xsimd::batch<T, A>& x) {
  return xsimd::hadd(x); // xsimd 8: hadd (reduce_add arrived in 9.0)
}
template <class T, class A>
inline T horizontal_max(const xsimd::batch<T, A>& x) {
  alignas(64) std::array<T, xsimd::batch<T, A>::size> lanes{};
  x.store_aligned(lanes.data());
  T m = lanes[0];
  for (std::size_t k = 1; k < lanes.size(); ++k)
    m = lanes[k] > m ? lanes[k] : m;
  return m;
}

/// Lane k holds T(k): used to build the tail mask of a partial batch.
template <class B>
inline B lane_iota() {
  using T = typename B::value_type;
  alignas(64) std::array<T, B::size> v{};
  for (std::size_t k = 0; k < B::size; ++k)
    v[k] = T(k);
  return B::load_aligned(v.data());
}

/// Lanes hold double(p[0]), ..., double(p[size - 1]): bytes (the phase tags) as a batch of
/// doubles. xsimd 8.1 converts a byte load lane by lane through a buffer (std::copy, then a
/// vector load), which the FSI passes, reading every neighbour's phase, pay in every batch: 11 %
/// of the instructions of the example 3.1 step. On AVX2 and AVX-512 the bytes are widened to
/// int32 lanes and converted in two instructions; elsewhere xsimd's path stays.
template <class B>
requires std::same_as<typename B::value_type, double>
inline B widen_bytes(const std::uint8_t* p) {
#if defined(__AVX512F__)
  if constexpr (std::is_base_of_v<xsimd::avx512f, typename B::arch_type>) {
    std::int64_t word;
    std::memcpy(&word, p, sizeof word); // 8 lanes, 8 bytes
    return B(_mm512_cvtepi32_pd(_mm256_cvtepu8_epi32(_mm_cvtsi64_si128(word))));
  }
#endif
#if defined(__AVX2__)
  if constexpr (std::is_base_of_v<xsimd::avx2, typename B::arch_type>) {
    std::int32_t word;
    std::memcpy(&word, p, sizeof word); // 4 lanes, 4 bytes
    return B(_mm256_cvtepi32_pd(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(word))));
  }
#endif
  return B::load_unaligned(p);
}

/// Name of the instruction set that batch type A targets (for benchmark labels and `info`).
template <class A>
inline const char* arch_name() {
  return A::name();
}

} // namespace biosph::kernels
