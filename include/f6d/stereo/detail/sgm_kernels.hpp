#pragma once
/// @file
/// @brief The inner kernels of the Semi-Global Matcher, one implementation per instruction set
/// (Isa::Scalar is the reference; Sse2, Avx2 and Avx512 give identical results, tested).
///
/// Data layout (see sgm.hpp): the disparities of one column form a "span" of n entries, n a
/// multiple of kCostChunk (64), starting at an index k that is a multiple of 64. Path-cost
/// buffers keep one slot per column indexed by the global k (0 .. dp - 1); entries of a slot
/// outside its column's span hold the "infinite" path cost (the largest value of the path
/// type) and are never written. Path costs are uint8 when max cost + P2 <= 254 (census), else
/// uint16; sums are uint16.
///
/// Path recurrence (Hirschmueller 2008, Eq. 13), for one direction r:
///   L_r(p, d) = C(p, d) + min(L_r(p-r, d), L_r(p-r, d-1) + P1, L_r(p-r, d+1) + P1,
///                             min_k L_r(p-r, k) + P2') - min_k L_r(p-r, k)
/// with saturating additions; the minimum minus min_k is in [0, P2'], so L <= C + P2. Lanes
/// outside the column's valid range [vb, ve) get the infinite cost. A path start uses an
/// all-infinite previous slot with an infinite minimum, which gives L = C.
/// The previous slot may be the output slot itself (in-place update of a row buffer): every
/// kernel reads chunk c + 1 of the previous costs before it writes chunk c.
/// Threading: pure functions of their arguments.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>

#include "f6d/core/simd.hpp"

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace f6d::stereo::detail {

inline constexpr std::uint16_t kInfCost = 0xFFFF;
template <class PathT>
inline constexpr PathT kPathInf = std::numeric_limits<PathT>::max();

template <class T>
inline T addSat(T a, T b) noexcept {
  const unsigned s = unsigned(a) + unsigned(b);
  return T(s > unsigned(std::numeric_limits<T>::max()) ? std::numeric_limits<T>::max() : s);
}

/// Arguments of one column update of ND path directions.
template <int ND, class CostT, class PathT>
struct ColumnArgs {
  const CostT* cost;      ///< n costs of the span
  int n;                  ///< span length (multiple of 64)
  int vb, ve;             ///< valid lanes [vb, ve) relative to the span start
  bool lo_edge;           ///< the span starts at k = 0 (no neighbour below)
  bool hi_edge;           ///< the span ends at k = dp (no neighbour above)
  const PathT* prev[ND];  ///< previous path costs at the span start
  PathT prev_min[ND];     ///< min over the previous slot
  PathT p2[ND];           ///< P2' of each direction at this pixel (P1 <= P2' )
  PathT p1;
  PathT* cur[ND];             ///< output path costs at the span start (may be prev[i])
  PathT cur_min[ND];          ///< output: min over the new span
  const std::uint16_t* s_in;  ///< nullptr, or n partial sums to add
  std::uint16_t* s_out;       ///< n sums (s_in + sum over the directions)
  std::uint16_t s_min;        ///< output: min over the n sums (SIMD kernels: only when the
                              ///< sums are not streamed, kStream false)
};

// ------------------------------------------------------------------------------------------
// Scalar reference
// ------------------------------------------------------------------------------------------
template <int ND, class CostT, class PathT>
inline void aggregateColumnScalar(ColumnArgs<ND, CostT, PathT>& a) {
  constexpr PathT inf = kPathInf<PathT>;
  PathT e[ND], mins[ND], pl[ND], pc[ND];
  for (int i = 0; i < ND; ++i) {
    e[i] = addSat<PathT>(a.prev_min[i], a.p2[i]);
    mins[i] = inf;
    pl[i] = a.lo_edge ? inf : a.prev[i][-1];
    pc[i] = a.prev[i][0];
  }
  std::uint16_t smin = kInfCost;
  for (int d = 0; d < a.n; ++d) {
    const bool valid = d >= a.vb && d < a.ve;
    const PathT c = PathT(a.cost[d]);
    std::uint16_t sum = a.s_in ? a.s_in[d] : std::uint16_t(0);
    for (int i = 0; i < ND; ++i) {
      const PathT pr = (d + 1 == a.n && a.hi_edge) ? inf : a.prev[i][d + 1];
      const PathT side = addSat<PathT>(std::min(pl[i], pr), a.p1);
      const PathT m = std::min(std::min(pc[i], side), e[i]);
      const PathT L = valid ? PathT(c + PathT(m - a.prev_min[i])) : inf;
      a.cur[i][d] = L;
      mins[i] = std::min(mins[i], L);
      sum = addSat<std::uint16_t>(sum, L);
      pl[i] = pc[i];
      pc[i] = pr;
    }
    a.s_out[d] = sum;
    smin = std::min(smin, sum);
  }
  a.s_min = smin;
  for (int i = 0; i < ND; ++i) a.cur_min[i] = mins[i];
}

// ------------------------------------------------------------------------------------------
// SSE2 (the x86-64 baseline: 128-bit vectors, no SSSE3 / SSE4.1 instructions)
// ------------------------------------------------------------------------------------------
#if F6D_HAVE_SSE2
/// Unsigned 16-bit minimum: a - max(a - b, 0) (SSE4.1's pminuw is not available).
inline __m128i minEpu16Sse2(__m128i a, __m128i b) {
  return _mm_sub_epi16(a, _mm_subs_epu16(a, b));
}
/// Minimum of the 8 uint16 lanes (shuffle-and-min reduction).
inline std::uint16_t hminEpu16Sse2(__m128i v) {
  v = minEpu16Sse2(v, _mm_srli_si128(v, 8));
  v = minEpu16Sse2(v, _mm_srli_si128(v, 4));
  v = minEpu16Sse2(v, _mm_srli_si128(v, 2));
  return std::uint16_t(_mm_cvtsi128_si32(v) & 0xFFFF);
}
/// Minimum of the 16 uint8 lanes.
inline std::uint8_t hminEpu8Sse2(__m128i v) {
  v = _mm_min_epu8(v, _mm_srli_si128(v, 8));
  v = _mm_min_epu8(v, _mm_srli_si128(v, 4));
  v = _mm_min_epu8(v, _mm_srli_si128(v, 2));
  v = _mm_min_epu8(v, _mm_srli_si128(v, 1));
  return std::uint8_t(_mm_cvtsi128_si32(v) & 0xFF);
}
/// Lanes [lo, hi) of 16 bytes set (0 <= lo <= hi <= 16).
inline __m128i laneRangeMask8Sse2(int lo, int hi) {
  const __m128i iota = _mm_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m128i ge = _mm_cmpgt_epi8(iota, _mm_set1_epi8(char(lo - 1)));
  const __m128i lt = _mm_cmpgt_epi8(_mm_set1_epi8(char(hi)), iota);
  return _mm_and_si128(ge, lt);
}
/// Lanes [lo, hi) of 8 words set (0 <= lo <= hi <= 8).
inline __m128i laneRangeMask16Sse2(int lo, int hi) {
  const __m128i iota = _mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7);
  const __m128i ge = _mm_cmpgt_epi16(iota, _mm_set1_epi16(short(lo - 1)));
  const __m128i lt = _mm_cmpgt_epi16(_mm_set1_epi16(short(hi)), iota);
  return _mm_and_si128(ge, lt);
}

/// Per-type SSE2 operations (lanes: 16 uint8 or 8 uint16 per vector).
template <class PathT>
struct Sse2Ops;
template <>
struct Sse2Ops<std::uint8_t> {
  static constexpr int kLanes = 16;
  static __m128i min(__m128i a, __m128i b) { return _mm_min_epu8(a, b); }
  static __m128i adds(__m128i a, __m128i b) { return _mm_adds_epu8(a, b); }
  static __m128i add(__m128i a, __m128i b) { return _mm_add_epi8(a, b); }
  static __m128i sub(__m128i a, __m128i b) { return _mm_sub_epi8(a, b); }
  static __m128i set1(unsigned v) { return _mm_set1_epi8(char(v)); }
  /// [pv[last], v[0 .. last-1]]
  static __m128i shiftUp(__m128i pv, __m128i v) {
    return _mm_or_si128(_mm_slli_si128(v, 1), _mm_srli_si128(pv, 15));
  }
  /// [v[1 .. last], nx[0]]
  static __m128i shiftDown(__m128i v, __m128i nx) {
    return _mm_or_si128(_mm_srli_si128(v, 1), _mm_slli_si128(nx, 15));
  }
  static __m128i validMask(int lo, int hi) { return laneRangeMask8Sse2(lo, hi); }
  static unsigned hmin(__m128i v) { return hminEpu8Sse2(v); }
};
template <>
struct Sse2Ops<std::uint16_t> {
  static constexpr int kLanes = 8;
  static __m128i min(__m128i a, __m128i b) { return minEpu16Sse2(a, b); }
  static __m128i adds(__m128i a, __m128i b) { return _mm_adds_epu16(a, b); }
  static __m128i add(__m128i a, __m128i b) { return _mm_add_epi16(a, b); }
  static __m128i sub(__m128i a, __m128i b) { return _mm_sub_epi16(a, b); }
  static __m128i set1(unsigned v) { return _mm_set1_epi16(short(v)); }
  static __m128i shiftUp(__m128i pv, __m128i v) {
    return _mm_or_si128(_mm_slli_si128(v, 2), _mm_srli_si128(pv, 14));
  }
  static __m128i shiftDown(__m128i v, __m128i nx) {
    return _mm_or_si128(_mm_srli_si128(v, 2), _mm_slli_si128(nx, 14));
  }
  static __m128i validMask(int lo, int hi) { return laneRangeMask16Sse2(lo, hi); }
  static unsigned hmin(__m128i v) { return hminEpu16Sse2(v); }
};

template <int ND, class CostT, class PathT, bool kStream>
inline void aggregateColumnSse2(ColumnArgs<ND, CostT, PathT>& a) {
  using Ops = Sse2Ops<PathT>;
  constexpr int kL = Ops::kLanes;
  constexpr bool kBytes = std::is_same_v<PathT, std::uint8_t>;
  static_assert(!kBytes || std::is_same_v<CostT, std::uint8_t>,
                "uint8 path costs need uint8 matching costs");
  auto ld = [](const void* p) { return _mm_load_si128(static_cast<const __m128i*>(p)); };
  auto ldu = [](const void* p) { return _mm_loadu_si128(static_cast<const __m128i*>(p)); };
  const __m128i inf = _mm_set1_epi8(-1);
  const __m128i zero = _mm_setzero_si128();
  __m128i e[ND], pm[ND], mins[ND], pv[ND], v0[ND];
  // A direction whose previous slot is not its output slot reads the neighbours d - 1, d + 1
  // with unaligned loads (two loads instead of six shifts); an in-place one (the output
  // overwrites chunk c before chunk c + 1 is read) shifts registers like the AVX2 version.
  bool own[ND];
  for (int i = 0; i < ND; ++i) {
    own[i] = a.prev[i] != a.cur[i];
    e[i] = Ops::set1(addSat<PathT>(a.prev_min[i], a.p2[i]));
    pm[i] = Ops::set1(a.prev_min[i]);
    mins[i] = inf;
    pv[i] = a.lo_edge ? inf : ld(a.prev[i] - kL);
    v0[i] = ld(a.prev[i]);
  }
  const __m128i p1 = Ops::set1(a.p1);
  __m128i smin = inf;
  for (int d = 0; d < a.n; d += kL) {
    __m128i c;
    if constexpr (kBytes)
      c = ld(a.cost + d);
    else if constexpr (std::is_same_v<CostT, std::uint8_t>)
      c = _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(a.cost + d)), zero);
    else
      c = ld(a.cost + d);
    const bool edge = d < a.vb || d + kL > a.ve;
    __m128i oor = zero;
    if (edge)
      oor = _mm_xor_si128(Ops::validMask(std::clamp(a.vb - d, 0, kL), std::clamp(a.ve - d, 0, kL)),
                          inf);
    const bool last = d + kL == a.n && a.hi_edge;
    __m128i s0, s1;  // sums of the lanes (uint16): s0 = lanes 0..7, s1 = lanes 8..15 (bytes)
    const std::uint16_t* sin = a.s_in ? a.s_in + d : nullptr;
    s0 = sin ? ld(sin) : zero;
    if constexpr (kBytes)
      s1 = sin ? ld(sin + 8) : zero;
    else
      s1 = s0;
    for (int i = 0; i < ND; ++i) {
      __m128i v, vl, vr;
      if (own[i]) {
        // Inside the slot except below k = 0 and at k = dp (the edges: infinite neighbours).
        const PathT* q = a.prev[i] + d;
        v = ld(q);
        vl = d == 0 && a.lo_edge ? Ops::shiftUp(inf, v) : ldu(q - 1);
        vr = last ? Ops::shiftDown(v, inf) : ldu(q + 1);
      } else {
        const __m128i nx = last ? inf : ld(a.prev[i] + d + kL);
        v = v0[i];
        vl = Ops::shiftUp(pv[i], v);
        vr = Ops::shiftDown(v, nx);
        pv[i] = v;
        v0[i] = nx;
      }
      const __m128i side = Ops::adds(Ops::min(vl, vr), p1);
      const __m128i m = Ops::min(Ops::min(v, side), e[i]);
      __m128i L = Ops::add(c, Ops::sub(m, pm[i]));
      if (edge) L = _mm_or_si128(L, oor);
      _mm_store_si128(reinterpret_cast<__m128i*>(a.cur[i] + d), L);
      mins[i] = Ops::min(mins[i], L);
      if constexpr (kBytes) {
        s0 = _mm_add_epi16(s0, _mm_unpacklo_epi8(L, zero));
        s1 = _mm_add_epi16(s1, _mm_unpackhi_epi8(L, zero));
      } else {
        s0 = _mm_adds_epu16(s0, L);
      }
    }
    __m128i* so = reinterpret_cast<__m128i*>(a.s_out + d);
    if constexpr (kStream) {
      _mm_stream_si128(so, s0);
      if constexpr (kBytes) _mm_stream_si128(so + 1, s1);
    } else {
      _mm_store_si128(so, s0);
      smin = minEpu16Sse2(smin, s0);
      if constexpr (kBytes) {
        _mm_store_si128(so + 1, s1);
        smin = minEpu16Sse2(smin, s1);
      }
    }
  }
  if constexpr (!kStream) a.s_min = hminEpu16Sse2(smin);
  for (int i = 0; i < ND; ++i) a.cur_min[i] = PathT(Ops::hmin(mins[i]));
}
#endif

// ------------------------------------------------------------------------------------------
// AVX2
// ------------------------------------------------------------------------------------------
#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
inline std::uint16_t hminEpu16Avx2(__m256i v) {
  const __m128i m = _mm_min_epu16(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  return std::uint16_t(_mm_cvtsi128_si32(_mm_minpos_epu16(m)) & 0xFFFF);
}
inline std::uint8_t hminEpu8Avx2(__m256i v) {
  __m128i m = _mm_min_epu8(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  m = _mm_min_epu8(m, _mm_srli_epi16(m, 8));  // min of each byte pair in the low byte
  m = _mm_and_si128(m, _mm_set1_epi16(0xFF));
  return std::uint8_t(_mm_cvtsi128_si32(_mm_minpos_epu16(m)) & 0xFF);
}

/// Lanes [lo, hi) of 32 bytes set (0 <= lo <= hi <= 32).
inline __m256i laneRangeMask8Avx2(int lo, int hi) {
  const __m256i iota = _mm256_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16,
                                        17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31);
  const __m256i ge = _mm256_cmpgt_epi8(iota, _mm256_set1_epi8(char(lo - 1)));
  const __m256i lt = _mm256_cmpgt_epi8(_mm256_set1_epi8(char(hi)), iota);
  return _mm256_and_si256(ge, lt);
}
inline __m256i laneRangeMask16Avx2(int lo, int hi) {
  const __m256i iota = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m256i ge = _mm256_cmpgt_epi16(iota, _mm256_set1_epi16(short(lo - 1)));
  const __m256i lt = _mm256_cmpgt_epi16(_mm256_set1_epi16(short(hi)), iota);
  return _mm256_and_si256(ge, lt);
}

/// Per-type AVX2 operations (lanes: 32 uint8 or 16 uint16 per vector).
template <class PathT>
struct Avx2Ops;
template <>
struct Avx2Ops<std::uint8_t> {
  static constexpr int kLanes = 32;
  static __m256i min(__m256i a, __m256i b) { return _mm256_min_epu8(a, b); }
  static __m256i adds(__m256i a, __m256i b) { return _mm256_adds_epu8(a, b); }
  static __m256i add(__m256i a, __m256i b) { return _mm256_add_epi8(a, b); }
  static __m256i sub(__m256i a, __m256i b) { return _mm256_sub_epi8(a, b); }
  static __m256i set1(unsigned v) { return _mm256_set1_epi8(char(v)); }
  /// [pv[last], v[0 .. last-1]]
  static __m256i shiftUp(__m256i pv, __m256i v) {
    return _mm256_alignr_epi8(v, _mm256_permute2x128_si256(pv, v, 0x21), 15);
  }
  /// [v[1 .. last], nx[0]]
  static __m256i shiftDown(__m256i v, __m256i nx) {
    return _mm256_alignr_epi8(_mm256_permute2x128_si256(v, nx, 0x21), v, 1);
  }
  static __m256i validMask(int lo, int hi) { return laneRangeMask8Avx2(lo, hi); }
  static unsigned hmin(__m256i v) { return hminEpu8Avx2(v); }
};
template <>
struct Avx2Ops<std::uint16_t> {
  static constexpr int kLanes = 16;
  static __m256i min(__m256i a, __m256i b) { return _mm256_min_epu16(a, b); }
  static __m256i adds(__m256i a, __m256i b) { return _mm256_adds_epu16(a, b); }
  static __m256i add(__m256i a, __m256i b) { return _mm256_add_epi16(a, b); }
  static __m256i sub(__m256i a, __m256i b) { return _mm256_sub_epi16(a, b); }
  static __m256i set1(unsigned v) { return _mm256_set1_epi16(short(v)); }
  static __m256i shiftUp(__m256i pv, __m256i v) {
    return _mm256_alignr_epi8(v, _mm256_permute2x128_si256(pv, v, 0x21), 14);
  }
  static __m256i shiftDown(__m256i v, __m256i nx) {
    return _mm256_alignr_epi8(_mm256_permute2x128_si256(v, nx, 0x21), v, 2);
  }
  static __m256i validMask(int lo, int hi) { return laneRangeMask16Avx2(lo, hi); }
  static unsigned hmin(__m256i v) { return hminEpu16Avx2(v); }
};

template <int ND, class CostT, class PathT, bool kStream>
inline void aggregateColumnAvx2(ColumnArgs<ND, CostT, PathT>& a) {
  using Ops = Avx2Ops<PathT>;
  constexpr int kL = Ops::kLanes;
  constexpr bool kBytes = std::is_same_v<PathT, std::uint8_t>;
  static_assert(!kBytes || std::is_same_v<CostT, std::uint8_t>,
                "uint8 path costs need uint8 matching costs");
  const __m256i inf = _mm256_set1_epi8(-1);
  __m256i e[ND], pm[ND], mins[ND], pv[ND], v0[ND];
  for (int i = 0; i < ND; ++i) {
    e[i] = Ops::set1(addSat<PathT>(a.prev_min[i], a.p2[i]));
    pm[i] = Ops::set1(a.prev_min[i]);
    mins[i] = inf;
    pv[i] = a.lo_edge ? inf : _mm256_load_si256(reinterpret_cast<const __m256i*>(a.prev[i] - kL));
    v0[i] = _mm256_load_si256(reinterpret_cast<const __m256i*>(a.prev[i]));
  }
  const __m256i p1 = Ops::set1(a.p1);
  __m256i smin = inf;
  for (int d = 0; d < a.n; d += kL) {
    __m256i c;
    if constexpr (kBytes)
      c = _mm256_load_si256(reinterpret_cast<const __m256i*>(a.cost + d));
    else if constexpr (std::is_same_v<CostT, std::uint8_t>)
      c = _mm256_cvtepu8_epi16(_mm_load_si128(reinterpret_cast<const __m128i*>(a.cost + d)));
    else
      c = _mm256_load_si256(reinterpret_cast<const __m256i*>(a.cost + d));
    const bool edge = d < a.vb || d + kL > a.ve;
    __m256i oor = _mm256_setzero_si256();
    if (edge)
      oor = _mm256_xor_si256(
          Ops::validMask(std::clamp(a.vb - d, 0, kL), std::clamp(a.ve - d, 0, kL)), inf);
    const bool last = d + kL == a.n && a.hi_edge;
    __m256i s0, s1;  // sums of the lanes (uint16): s0 = lanes 0..15, s1 = lanes 16..31 (bytes)
    const std::uint16_t* sin = a.s_in ? a.s_in + d : nullptr;
    if constexpr (kBytes) {
      s0 = sin ? _mm256_load_si256(reinterpret_cast<const __m256i*>(sin)) : _mm256_setzero_si256();
      s1 = sin ? _mm256_load_si256(reinterpret_cast<const __m256i*>(sin + 16))
               : _mm256_setzero_si256();
    } else {
      s0 = sin ? _mm256_load_si256(reinterpret_cast<const __m256i*>(sin)) : _mm256_setzero_si256();
      s1 = s0;
    }
    for (int i = 0; i < ND; ++i) {
      const __m256i nx =
          last ? inf : _mm256_load_si256(reinterpret_cast<const __m256i*>(a.prev[i] + d + kL));
      const __m256i vl = Ops::shiftUp(pv[i], v0[i]);
      const __m256i vr = Ops::shiftDown(v0[i], nx);
      const __m256i side = Ops::adds(Ops::min(vl, vr), p1);
      const __m256i m = Ops::min(Ops::min(v0[i], side), e[i]);
      __m256i L = Ops::add(c, Ops::sub(m, pm[i]));
      if (edge) L = _mm256_or_si256(L, oor);
      _mm256_store_si256(reinterpret_cast<__m256i*>(a.cur[i] + d), L);
      mins[i] = Ops::min(mins[i], L);
      if constexpr (kBytes) {
        s0 = _mm256_add_epi16(s0, _mm256_cvtepu8_epi16(_mm256_castsi256_si128(L)));
        s1 = _mm256_add_epi16(s1, _mm256_cvtepu8_epi16(_mm256_extracti128_si256(L, 1)));
      } else {
        s0 = _mm256_adds_epu16(s0, L);
      }
      pv[i] = v0[i];
      v0[i] = nx;
    }
    __m256i* so = reinterpret_cast<__m256i*>(a.s_out + d);
    if constexpr (kStream) {
      _mm256_stream_si256(so, s0);
      if constexpr (kBytes) _mm256_stream_si256(so + 1, s1);
    } else {
      _mm256_store_si256(so, s0);
      smin = _mm256_min_epu16(smin, s0);
      if constexpr (kBytes) {
        _mm256_store_si256(so + 1, s1);
        smin = _mm256_min_epu16(smin, s1);
      }
    }
  }
  if constexpr (!kStream) a.s_min = hminEpu16Avx2(smin);
  for (int i = 0; i < ND; ++i) a.cur_min[i] = PathT(Ops::hmin(mins[i]));
}
F6D_TARGET_END
#endif

// ------------------------------------------------------------------------------------------
// AVX-512 (F + BW + VBMI byte permutes)
// ------------------------------------------------------------------------------------------
#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
typedef long long F6dV8di __attribute__((vector_size(64)));
// Halves of a 512-bit vector. (GCC 12's _mm512_castsi512_si256 trips -Wmaybe-uninitialized.)
inline __m256i lo256(__m512i v) {
  return __m256i(__builtin_shufflevector(F6dV8di(v), F6dV8di(v), 0, 1, 2, 3));
}
inline __m256i hi256(__m512i v) {
  return __m256i(__builtin_shufflevector(F6dV8di(v), F6dV8di(v), 4, 5, 6, 7));
}
inline std::uint16_t hminEpu16Avx512(__m512i v) {
  return hminEpu16Avx2(_mm256_min_epu16(lo256(v), hi256(v)));
}
inline std::uint8_t hminEpu8Avx512(__m512i v) {
  return hminEpu8Avx2(_mm256_min_epu8(lo256(v), hi256(v)));
}
inline std::uint64_t laneRange64(int lo, int hi) {  // bits [lo, hi) of 64, 0 <= lo <= hi <= 64
  const std::uint64_t h = hi >= 64 ? ~std::uint64_t(0) : ((std::uint64_t(1) << hi) - 1);
  const std::uint64_t l = lo >= 64 ? ~std::uint64_t(0) : ((std::uint64_t(1) << lo) - 1);
  return h & ~l;
}

template <class PathT>
struct Avx512Ops;
template <>
struct Avx512Ops<std::uint8_t> {
  static constexpr int kLanes = 64;
  using Mask = __mmask64;
  static __m512i min(__m512i a, __m512i b) { return _mm512_min_epu8(a, b); }
  static __m512i adds(__m512i a, __m512i b) { return _mm512_adds_epu8(a, b); }
  static __m512i add(__m512i a, __m512i b) { return _mm512_add_epi8(a, b); }
  static __m512i sub(__m512i a, __m512i b) { return _mm512_sub_epi8(a, b); }
  static __m512i set1(unsigned v) { return _mm512_set1_epi8(char(v)); }
  static __m512i orMask(__m512i v, Mask m, __m512i inf) { return _mm512_mask_mov_epi8(v, m, inf); }
  static __m512i shiftUp(__m512i pv, __m512i v) {
    const __m512i idx =
        _mm512_set_epi8(126, 125, 124, 123, 122, 121, 120, 119, 118, 117, 116, 115, 114, 113, 112,
                        111, 110, 109, 108, 107, 106, 105, 104, 103, 102, 101, 100, 99, 98, 97, 96,
                        95, 94, 93, 92, 91, 90, 89, 88, 87, 86, 85, 84, 83, 82, 81, 80, 79, 78, 77,
                        76, 75, 74, 73, 72, 71, 70, 69, 68, 67, 66, 65, 64, 63);
    return _mm512_permutex2var_epi8(pv, idx, v);
  }
  static __m512i shiftDown(__m512i v, __m512i nx) {
    const __m512i idx = _mm512_set_epi8(
        64, 63, 62, 61, 60, 59, 58, 57, 56, 55, 54, 53, 52, 51, 50, 49, 48, 47, 46, 45, 44, 43, 42,
        41, 40, 39, 38, 37, 36, 35, 34, 33, 32, 31, 30, 29, 28, 27, 26, 25, 24, 23, 22, 21, 20, 19,
        18, 17, 16, 15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1);
    return _mm512_permutex2var_epi8(v, idx, nx);
  }
  static Mask invalidMask(int lo, int hi) { return Mask(~laneRange64(lo, hi)); }
  static unsigned hmin(__m512i v) { return hminEpu8Avx512(v); }
};
template <>
struct Avx512Ops<std::uint16_t> {
  static constexpr int kLanes = 32;
  using Mask = __mmask32;
  static __m512i min(__m512i a, __m512i b) { return _mm512_min_epu16(a, b); }
  static __m512i adds(__m512i a, __m512i b) { return _mm512_adds_epu16(a, b); }
  static __m512i add(__m512i a, __m512i b) { return _mm512_add_epi16(a, b); }
  static __m512i sub(__m512i a, __m512i b) { return _mm512_sub_epi16(a, b); }
  static __m512i set1(unsigned v) { return _mm512_set1_epi16(short(v)); }
  static __m512i orMask(__m512i v, Mask m, __m512i inf) { return _mm512_mask_mov_epi16(v, m, inf); }
  static __m512i shiftUp(__m512i pv, __m512i v) {
    const __m512i idx =
        _mm512_set_epi16(62, 61, 60, 59, 58, 57, 56, 55, 54, 53, 52, 51, 50, 49, 48, 47, 46, 45, 44,
                         43, 42, 41, 40, 39, 38, 37, 36, 35, 34, 33, 32, 31);
    return _mm512_permutex2var_epi16(pv, idx, v);
  }
  static __m512i shiftDown(__m512i v, __m512i nx) {
    const __m512i idx = _mm512_set_epi16(32, 31, 30, 29, 28, 27, 26, 25, 24, 23, 22, 21, 20, 19, 18,
                                         17, 16, 15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1);
    return _mm512_permutex2var_epi16(v, idx, nx);
  }
  static Mask invalidMask(int lo, int hi) { return Mask(~std::uint32_t(laneRange64(lo, hi))); }
  static unsigned hmin(__m512i v) { return hminEpu16Avx512(v); }
};

template <int ND, class CostT, class PathT, bool kStream>
inline void aggregateColumnAvx512(ColumnArgs<ND, CostT, PathT>& a) {
  using Ops = Avx512Ops<PathT>;
  constexpr int kL = Ops::kLanes;
  constexpr bool kBytes = std::is_same_v<PathT, std::uint8_t>;
  static_assert(!kBytes || std::is_same_v<CostT, std::uint8_t>,
                "uint8 path costs need uint8 matching costs");
  const __m512i inf = _mm512_set1_epi8(-1);
  __m512i e[ND], pm[ND], mins[ND], pv[ND], v0[ND];
  for (int i = 0; i < ND; ++i) {
    e[i] = Ops::set1(addSat<PathT>(a.prev_min[i], a.p2[i]));
    pm[i] = Ops::set1(a.prev_min[i]);
    mins[i] = inf;
    pv[i] = a.lo_edge ? inf : _mm512_load_si512(a.prev[i] - kL);
    v0[i] = _mm512_load_si512(a.prev[i]);
  }
  const __m512i p1 = Ops::set1(a.p1);
  __m512i smin = inf;
  for (int d = 0; d < a.n; d += kL) {
    __m512i c;
    if constexpr (kBytes)
      c = _mm512_load_si512(a.cost + d);
    else if constexpr (std::is_same_v<CostT, std::uint8_t>)
      c = _mm512_cvtepu8_epi16(_mm256_load_si256(reinterpret_cast<const __m256i*>(a.cost + d)));
    else
      c = _mm512_load_si512(a.cost + d);
    const bool edge = d < a.vb || d + kL > a.ve;
    typename Ops::Mask oor = 0;
    if (edge) oor = Ops::invalidMask(std::clamp(a.vb - d, 0, kL), std::clamp(a.ve - d, 0, kL));
    const bool last = d + kL == a.n && a.hi_edge;
    __m512i s0, s1;
    const std::uint16_t* sin = a.s_in ? a.s_in + d : nullptr;
    s0 = sin ? _mm512_load_si512(sin) : _mm512_setzero_si512();
    if constexpr (kBytes) s1 = sin ? _mm512_load_si512(sin + 32) : _mm512_setzero_si512();
    for (int i = 0; i < ND; ++i) {
      const __m512i nx = last ? inf : _mm512_load_si512(a.prev[i] + d + kL);
      const __m512i vl = Ops::shiftUp(pv[i], v0[i]);
      const __m512i vr = Ops::shiftDown(v0[i], nx);
      const __m512i side = Ops::adds(Ops::min(vl, vr), p1);
      const __m512i m = Ops::min(Ops::min(v0[i], side), e[i]);
      __m512i L = Ops::add(c, Ops::sub(m, pm[i]));
      if (edge) L = Ops::orMask(L, oor, inf);
      _mm512_store_si512(a.cur[i] + d, L);
      mins[i] = Ops::min(mins[i], L);
      if constexpr (kBytes) {
        s0 = _mm512_add_epi16(s0, _mm512_cvtepu8_epi16(lo256(L)));
        s1 = _mm512_add_epi16(s1, _mm512_cvtepu8_epi16(hi256(L)));
      } else {
        s0 = _mm512_adds_epu16(s0, L);
      }
      pv[i] = v0[i];
      v0[i] = nx;
    }
    std::uint16_t* so = a.s_out + d;
    if constexpr (kStream) {
      _mm512_stream_si512(reinterpret_cast<__m512i*>(so), s0);
      if constexpr (kBytes) _mm512_stream_si512(reinterpret_cast<__m512i*>(so + 32), s1);
    } else {
      _mm512_store_si512(so, s0);
      smin = _mm512_min_epu16(smin, s0);
      if constexpr (kBytes) {
        _mm512_store_si512(so + 32, s1);
        smin = _mm512_min_epu16(smin, s1);
      }
    }
  }
  if constexpr (!kStream) a.s_min = hminEpu16Avx512(smin);
  for (int i = 0; i < ND; ++i) a.cur_min[i] = PathT(Ops::hmin(mins[i]));
}
F6D_TARGET_END
#endif

/// Dispatch on the instruction set. kStream: s_out may be written with non-temporal stores
/// (the caller issues storeFence() before the sums are read by another thread).
template <Isa I, bool kStream, int ND, class CostT, class PathT>
inline void aggregateColumn(ColumnArgs<ND, CostT, PathT>& a) {
  if constexpr (I == Isa::Scalar) {
    aggregateColumnScalar<ND, CostT, PathT>(a);
  }
#if F6D_HAVE_AVX512
  else if constexpr (I == Isa::Avx512) {
    aggregateColumnAvx512<ND, CostT, PathT, kStream>(a);
  }
#endif
#if F6D_HAVE_AVX2
  else if constexpr (I == Isa::Avx2) {
    aggregateColumnAvx2<ND, CostT, PathT, kStream>(a);
  }
#endif
#if F6D_HAVE_SSE2
  else if constexpr (I == Isa::Sse2) {
    aggregateColumnSse2<ND, CostT, PathT, kStream>(a);
  }
#endif
}

#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
/// p2Run's body for uint8 path costs: 64 pixels per step through the 256-entry table in four
/// registers (VBMI byte permutes). Returns the number of pixels done (a multiple of 64).
inline int p2RunBytesAvx512(const std::uint8_t* a, const std::uint8_t* b, const std::uint8_t* lut,
                            std::uint8_t* out, int n) {
  int x = 0;
  const __m512i t0 = _mm512_loadu_si512(lut), t1 = _mm512_loadu_si512(lut + 64);
  const __m512i t2 = _mm512_loadu_si512(lut + 128), t3 = _mm512_loadu_si512(lut + 192);
  for (; x + 64 <= n; x += 64) {
    const __m512i va = _mm512_loadu_si512(a + x), vb = _mm512_loadu_si512(b + x);
    const __m512i idx = _mm512_or_si512(_mm512_subs_epu8(va, vb), _mm512_subs_epu8(vb, va));
    const __m512i lo = _mm512_permutex2var_epi8(t0, idx, t1);
    const __m512i hi = _mm512_permutex2var_epi8(t2, idx, t3);
    _mm512_storeu_si512(out + x, _mm512_mask_blend_epi8(_mm512_movepi8_mask(idx), lo, hi));
  }
  return x;
}
F6D_TARGET_END
#endif

/// P2' of one direction for a run of pixels: out[x] = lut[|a[x] - b[x]|] for x in [0, n).
/// (b points at the previous pixels along the path, already shifted.)
template <Isa I, class PathT>
inline void p2Run(const std::uint8_t* a, const std::uint8_t* b, const PathT* lut, PathT* out,
                  int n) {
  int x = 0;
#if F6D_HAVE_AVX512
  if constexpr (I == Isa::Avx512 && std::is_same_v<PathT, std::uint8_t>)
    x = p2RunBytesAvx512(a, b, lut, out, n);
#endif
#if F6D_HAVE_SSE2
  if constexpr (I == Isa::Sse2) {
    // SSE2 has no byte shuffle: |a - b| of 16 pixels at once, then 16 table reads. (Half the
    // instructions of the scalar loop, which widens, subtracts and takes |.| per pixel.)
    alignas(16) std::uint8_t idx[16];
    for (; x + 16 <= n; x += 16) {
      const __m128i va = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a + x));
      const __m128i vb = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + x));
      _mm_store_si128(reinterpret_cast<__m128i*>(idx),
                      _mm_or_si128(_mm_subs_epu8(va, vb), _mm_subs_epu8(vb, va)));
      for (int j = 0; j < 16; ++j) out[x + j] = lut[idx[j]];
    }
  }
#endif
  for (; x < n; ++x) {
    const int d = int(a[x]) - int(b[x]);
    out[x] = lut[d < 0 ? -d : d];
  }
}

/// Asks the kernel for transparent huge pages over [p, p + bytes) (Linux, THP in "madvise"
/// mode): fewer TLB misses when the 100+ MB sum volume is streamed, far fewer page faults on
/// first touch. A no-op elsewhere and when the request is refused.
inline void adviseHugePages(void* p, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  const std::uintptr_t page = 4096;
  const std::uintptr_t a = (reinterpret_cast<std::uintptr_t>(p) + page - 1) & ~(page - 1);
  const std::uintptr_t e = (reinterpret_cast<std::uintptr_t>(p) + bytes) & ~(page - 1);
  if (e > a) (void)madvise(reinterpret_cast<void*>(a), e - a, MADV_HUGEPAGE);
#else
  (void)p;
  (void)bytes;
#endif
}

/// Prefetch of one cache line.
inline void prefetch(const void* p) {
#if defined(__GNUC__)
  __builtin_prefetch(p, 0, 3);
#else
  (void)p;
#endif
}

inline void storeFence() {
#if F6D_HAVE_SSE2
  _mm_sfence();
#endif
}

// ------------------------------------------------------------------------------------------
// Winner-takes-all of the left image for one column: best (first minimum over the valid
// lanes), second best outside best +- 1. Lanes outside [vb, ve) hold sums >= the matcher's
// "infinite" sum, valid lanes less, so the SIMD versions scan whole spans; results with a
// value >= that bound mean "none" (the scalar version reports 0xFFFF then).
// ------------------------------------------------------------------------------------------
struct WtaResult {
  int best;  ///< lane of the minimum (-1 when there is no valid lane)
  std::uint16_t s_best;
  std::uint16_t s_second;  ///< min with |lane - best| > 1 (>= the infinite sum: none)
};

inline WtaResult wtaColumnScalar(const std::uint16_t* s, int vb, int ve) {
  WtaResult r{-1, kInfCost, kInfCost};
  for (int d = vb; d < ve; ++d)
    if (r.best < 0 || s[d] < r.s_best) {
      r.best = d;
      r.s_best = s[d];
    }
  if (r.best < 0) return r;
  for (int d = vb; d < ve; ++d)
    if ((d < r.best - 1 || d > r.best + 1) && s[d] < r.s_second) r.s_second = s[d];
  return r;
}

#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
/// Branch-free apart from the loops over the span (the position of the minimum is data
/// dependent and would mispredict).
inline WtaResult wtaColumnAvx512(const std::uint16_t* s, int n, int vb, int ve,
                                 std::uint16_t best) {
  WtaResult r{-1, kInfCost, kInfCost};
  if (ve <= vb) return r;
  __m512i m;
  const __m512i vb16 = _mm512_set1_epi16(short(best));
  // First lane equal to the minimum: scan the equality masks from the end, keeping the
  // lowest vector with a hit (conditional moves only).
  int idx = 0;
  for (int d = n - 32; d >= 0; d -= 32) {
    const unsigned eq = unsigned(_mm512_cmpeq_epi16_mask(_mm512_load_si512(s + d), vb16));
    const int cand = d + int(__builtin_ctz(eq | 0x80000000u));
    idx = eq ? cand : idx;
  }
  r.best = idx;
  r.s_best = best;
  m = _mm512_set1_epi16(-1);
  const __m512i ones = _mm512_set1_epi16(-1);
  for (int d = 0; d < n; d += 32) {
    const int lo = std::clamp(idx - 1 - d, 0, 32), hi = std::clamp(idx + 2 - d, 0, 32);
    m = _mm512_min_epu16(
        m, _mm512_mask_mov_epi16(_mm512_load_si512(s + d), __mmask32(laneRange64(lo, hi)), ones));
  }
  r.s_second = hminEpu16Avx512(m);
  return r;
}
F6D_TARGET_END
#endif

#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
inline WtaResult wtaColumnAvx2(const std::uint16_t* s, int n, int vb, int ve, std::uint16_t best) {
  WtaResult r{-1, kInfCost, kInfCost};
  if (ve <= vb) return r;
  auto ld = [s](int d) { return _mm256_load_si256(reinterpret_cast<const __m256i*>(s + d)); };
  __m256i m;
  const __m256i vb16 = _mm256_set1_epi16(short(best));
  int idx = 0;
  for (int d = n - 16; d >= 0; d -= 16) {
    const unsigned eq = unsigned(_mm256_movemask_epi8(_mm256_cmpeq_epi16(ld(d), vb16)));
    const int cand = d + int(__builtin_ctz(eq | 0x80000000u)) / 2;
    idx = eq ? cand : idx;
  }
  r.best = idx;
  r.s_best = best;
  m = _mm256_set1_epi16(-1);
  for (int d = 0; d < n; d += 16) {
    const int lo = std::clamp(idx - 1 - d, 0, 16), hi = std::clamp(idx + 2 - d, 0, 16);
    m = _mm256_min_epu16(m, _mm256_or_si256(ld(d), laneRangeMask16Avx2(lo, hi)));
  }
  r.s_second = hminEpu16Avx2(m);
  return r;
}
F6D_TARGET_END
#endif

#if F6D_HAVE_SSE2
inline WtaResult wtaColumnSse2(const std::uint16_t* s, int n, int vb, int ve, std::uint16_t best) {
  WtaResult r{-1, kInfCost, kInfCost};
  if (ve <= vb) return r;
  auto ld = [s](int d) { return _mm_load_si128(reinterpret_cast<const __m128i*>(s + d)); };
  const __m128i vb16 = _mm_set1_epi16(short(best));
  // First lane equal to the minimum: the signed minimum of the lane indices where a sum
  // equals it (0x7FFF elsewhere; n <= 32767).
  const __m128i step = _mm_set1_epi16(8), none = _mm_set1_epi16(0x7FFF);
  __m128i lane = _mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7), first = none;
  for (int d = 0; d < n; d += 8) {
    const __m128i eq = _mm_cmpeq_epi16(ld(d), vb16);
    first = _mm_min_epi16(first, _mm_or_si128(_mm_and_si128(eq, lane), _mm_andnot_si128(eq, none)));
    lane = _mm_add_epi16(lane, step);
  }
  first = _mm_min_epi16(first, _mm_srli_si128(first, 8));
  first = _mm_min_epi16(first, _mm_srli_si128(first, 4));
  first = _mm_min_epi16(first, _mm_srli_si128(first, 2));
  const int f = _mm_cvtsi128_si32(first) & 0xFFFF;
  const int idx = f == 0x7FFF ? 0 : f;
  r.best = idx;
  r.s_best = best;
  __m128i m = _mm_set1_epi16(-1);
  for (int d = 0; d < n; d += 8) {
    const int lo = std::clamp(idx - 1 - d, 0, 8), hi = std::clamp(idx + 2 - d, 0, 8);
    m = minEpu16Sse2(m, _mm_or_si128(ld(d), laneRangeMask16Sse2(lo, hi)));
  }
  r.s_second = hminEpu16Sse2(m);
  return r;
}
#endif

/// `s_min` is the minimum over the whole span (aggregateColumn's s_min); the SIMD versions
/// use it instead of a first pass, the scalar reference ignores it.
template <Isa I>
inline WtaResult wtaColumn(const std::uint16_t* s, int n, int vb, int ve, std::uint16_t s_min) {
  if constexpr (I == Isa::Scalar) {
    (void)n;
    (void)s_min;
    return wtaColumnScalar(s, vb, ve);
  }
#if F6D_HAVE_AVX512
  else if constexpr (I == Isa::Avx512) {
    return wtaColumnAvx512(s, n, vb, ve, s_min);
  }
#endif
#if F6D_HAVE_AVX2
  else if constexpr (I == Isa::Avx2) {
    return wtaColumnAvx2(s, n, vb, ve, s_min);
  }
#endif
#if F6D_HAVE_SSE2
  else if constexpr (I == Isa::Sse2) {
    return wtaColumnSse2(s, n, vb, ve, s_min);
  }
#endif
  return WtaResult{-1, kInfCost, kInfCost};
}

// ------------------------------------------------------------------------------------------
// Winner-takes-all of the right image along the diagonals of one row of sums: for every right
// column xr, the disparity d minimising S(xr + d, d) (ties: the smaller d).
// rc[j], rd[j] with j = width - 1 - xr (plus a pad of kCostChunk on each side) are initialised
// by the caller to 0xFFFF and INT16_MIN; afterwards rc >= the infinite sum means "none".
// ------------------------------------------------------------------------------------------
struct RowSpans {
  int width;
  int d_base;
  const std::int32_t* span_begin;
  const std::int32_t* span_end;
  const std::int64_t* offset;
};

/// rc, rd point at j = 0 (the pad lies before).
inline void wtaRightRowScalar(const std::uint16_t* srow, const RowSpans& L, std::uint16_t* rc,
                              std::int16_t* rd) {
  for (int x = 0; x < L.width; ++x) {
    const int sb = L.span_begin[x], se = L.span_end[x];
    const std::uint16_t* s = srow + L.offset[x] - sb;
    for (int k = sb; k < se; ++k) {
      const int d = L.d_base + k;
      const int j = L.width - 1 - x + d;
      const std::uint16_t v = s[k];
      if (v < rc[j] || (v == rc[j] && d < rd[j])) {
        rc[j] = v;
        rd[j] = std::int16_t(d);
      }
    }
  }
}

#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
inline void wtaRightRowAvx512(const std::uint16_t* srow, const RowSpans& L, std::uint16_t* rc,
                              std::int16_t* rd) {
  const __m512i iota = _mm512_set_epi16(31, 30, 29, 28, 27, 26, 25, 24, 23, 22, 21, 20, 19, 18, 17,
                                        16, 15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0);
  // Columns in 32 phases x = r (mod 32): within a phase every window is 32-aligned relative to
  // the others, so a window is either re-read whole or not at all. Within a phase the chunks
  // are the outer loop: the window of (x, chunk c) is re-read only as (x + 32, chunk c + 1),
  // one sweep later, long after its store has retired (no store-forwarding stall).
  int kmax = 0;
  for (int x = 0; x < L.width; ++x) kmax = std::max(kmax, int(L.span_end[x]));
  for (int r = 0; r < 32; ++r)
    for (int k = 0; k < kmax; k += 32)
      for (int x = r; x < L.width; x += 32) {
        if (k < L.span_begin[x] || k >= L.span_end[x]) continue;
        const std::uint16_t* s = srow + L.offset[x] - L.span_begin[x];
        const int d = L.d_base + k;
        const int j = L.width - 1 - x + d;
        const __m512i v = _mm512_load_si512(s + k);
        const __m512i c = _mm512_loadu_si512(rc + j);
        const __m512i dd = _mm512_loadu_si512(rd + j);
        const __m512i dv = _mm512_add_epi16(iota, _mm512_set1_epi16(short(d)));
        const __mmask32 upd = _mm512_cmplt_epu16_mask(v, c) |
                              (_mm512_cmpeq_epi16_mask(v, c) & _mm512_cmplt_epi16_mask(dv, dd));
        _mm512_storeu_si512(rc + j, _mm512_min_epu16(v, c));
        _mm512_storeu_si512(rd + j, _mm512_mask_mov_epi16(dd, upd, dv));
      }
}
F6D_TARGET_END
#endif

#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
inline void wtaRightRowAvx2(const std::uint16_t* srow, const RowSpans& L, std::uint16_t* rc,
                            std::int16_t* rd) {
  const __m256i iota = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  int kmax = 0;
  for (int x = 0; x < L.width; ++x) kmax = std::max(kmax, int(L.span_end[x]));
  // Phases and chunk-major order as in the AVX-512 version (16 lanes: 16 phases suffice, but
  // the spans are multiples of 32; 32 keeps the same order).
  for (int r = 0; r < 32; ++r)
    for (int k = 0; k < kmax; k += 16)
      for (int x = r; x < L.width; x += 32) {
        if (k < L.span_begin[x] || k >= L.span_end[x]) continue;
        const std::uint16_t* s = srow + L.offset[x] - L.span_begin[x];
        const int d = L.d_base + k;
        const int j = L.width - 1 - x + d;
        const __m256i v = _mm256_load_si256(reinterpret_cast<const __m256i*>(s + k));
        const __m256i c = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rc + j));
        const __m256i dd = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rd + j));
        const __m256i dv = _mm256_add_epi16(iota, _mm256_set1_epi16(short(d)));
        const __m256i le = _mm256_cmpeq_epi16(_mm256_min_epu16(v, c), v);
        const __m256i eq = _mm256_cmpeq_epi16(v, c);
        const __m256i lt = _mm256_andnot_si256(eq, le);
        const __m256i dl = _mm256_cmpgt_epi16(dd, dv);
        const __m256i upd = _mm256_or_si256(lt, _mm256_and_si256(eq, dl));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(rc + j), _mm256_min_epu16(v, c));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(rd + j), _mm256_blendv_epi8(dd, dv, upd));
      }
}
F6D_TARGET_END
#endif

#if F6D_HAVE_SSE2
inline void wtaRightRowSse2(const std::uint16_t* srow, const RowSpans& L, std::uint16_t* rc,
                            std::int16_t* rd) {
  const __m128i iota = _mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7);
  const __m128i bias = _mm_set1_epi16(short(0x8000));  // unsigned compare via signed
  int kmax = 0;
  for (int x = 0; x < L.width; ++x) kmax = std::max(kmax, int(L.span_end[x]));
  // Phases and chunk-major order as in the AVX-512 version. (The result is the minimum of
  // (sum, disparity) pairs in lexicographic order: it does not depend on the order.)
  for (int r = 0; r < 32; ++r)
    for (int k = 0; k < kmax; k += 8)
      for (int x = r; x < L.width; x += 32) {
        if (k < L.span_begin[x] || k >= L.span_end[x]) continue;
        const std::uint16_t* s = srow + L.offset[x] - L.span_begin[x];
        const int d = L.d_base + k;
        const int j = L.width - 1 - x + d;
        const __m128i v = _mm_load_si128(reinterpret_cast<const __m128i*>(s + k));
        const __m128i c = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rc + j));
        const __m128i dd = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rd + j));
        const __m128i dv = _mm_add_epi16(iota, _mm_set1_epi16(short(d)));
        const __m128i lt = _mm_cmpgt_epi16(_mm_xor_si128(c, bias), _mm_xor_si128(v, bias));
        const __m128i eq = _mm_cmpeq_epi16(v, c);
        const __m128i dl = _mm_cmpgt_epi16(dd, dv);
        const __m128i upd = _mm_or_si128(lt, _mm_and_si128(eq, dl));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(rc + j), minEpu16Sse2(v, c));
        _mm_storeu_si128(reinterpret_cast<__m128i*>(rd + j),
                         _mm_or_si128(_mm_and_si128(upd, dv), _mm_andnot_si128(upd, dd)));
      }
}
#endif

template <Isa I>
inline void wtaRightRow(const std::uint16_t* srow, const RowSpans& L, std::uint16_t* rc,
                        std::int16_t* rd) {
  if constexpr (I == Isa::Scalar) {
    wtaRightRowScalar(srow, L, rc, rd);
  }
#if F6D_HAVE_AVX512
  else if constexpr (I == Isa::Avx512) {
    wtaRightRowAvx512(srow, L, rc, rd);
  }
#endif
#if F6D_HAVE_AVX2
  else if constexpr (I == Isa::Avx2) {
    wtaRightRowAvx2(srow, L, rc, rd);
  }
#endif
#if F6D_HAVE_SSE2
  else if constexpr (I == Isa::Sse2) {
    wtaRightRowSse2(srow, L, rc, rd);
  }
#endif
}

// ------------------------------------------------------------------------------------------
// Run-time dispatch: the kernels of one instruction set, chosen once per pass.
// ------------------------------------------------------------------------------------------
template <int ND, class CostT, class PathT>
struct SgmKernels {
  void (*aggregate_stream)(ColumnArgs<ND, CostT, PathT>&);  ///< sums streamed (kStream)
  void (*aggregate)(ColumnArgs<ND, CostT, PathT>&);         ///< sums stored, s_min computed
  WtaResult (*wta)(const std::uint16_t*, int, int, int, std::uint16_t);
  void (*p2_run)(const std::uint8_t*, const std::uint8_t*, const PathT*, PathT*, int);
  void (*wta_right)(const std::uint16_t*, const RowSpans&, std::uint16_t*, std::int16_t*);

  template <Isa I>
  static constexpr SgmKernels of() {
    return {&aggregateColumn<I, true, ND, CostT, PathT>,
            &aggregateColumn<I, false, ND, CostT, PathT>, &wtaColumn<I>, &p2Run<I, PathT>,
            &wtaRightRow<I>};
  }
  /// The kernels of `isa` (which must be compiled in: see f6d::checkedIsa).
  static SgmKernels forIsa(Isa isa) {
    switch (isa) {
#if F6D_HAVE_AVX512
      case Isa::Avx512:
        return of<Isa::Avx512>();
#endif
#if F6D_HAVE_AVX2
      case Isa::Avx2:
        return of<Isa::Avx2>();
#endif
#if F6D_HAVE_SSE2
      case Isa::Sse2:
        return of<Isa::Sse2>();
#endif
      default:
        return of<Isa::Scalar>();
    }
  }
};

}  // namespace f6d::stereo::detail
