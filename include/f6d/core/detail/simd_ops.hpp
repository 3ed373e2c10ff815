#pragma once
/// @file
/// @brief The SIMD helper layer of the kernels (detail, not public API): one set of names per
/// instruction set, so that a kernel is written once and compiled for every Isa.
///
/// Two families, each specialised for Isa::Sse2, Isa::Avx2 and Isa::Avx512 (inside their
/// target regions of f6d/core/simd.hpp, so every build has them):
/// - `VecOps<I>`: whole registers. `V` (the integer vector), kBytes; load / store (aligned to
///   kBytes), loadu / storeu, stream (non-temporal), zero, ones; loadHalfU8AsU16 (kBytes / 2
///   bytes, aligned to that, zero-extended to uint16 lanes in order); lowU8AsU16 / highU8AsU16
///   (the first / second half of the byte lanes widened, in lane order); unpackLoU8 /
///   unpackHiU8 (bytes 0..7 / 8..15 of every 128-bit block widened to uint16) with their
///   inverse packU16 (unsigned saturation; packU16(unpackLoU8(v), unpackHiU8(v)) == v).
/// - `LaneOps<I, T>` (derives from VecOps<I>): lanes of T = std::uint8_t, std::uint16_t or
///   std::int32_t. kLanes; `M`, a per-lane mask (a vector of all-ones / zero lanes, or an
///   AVX-512 mask register); set1, add, sub (wrapping), min, max (T's order), and where the
///   kernels need them: adds / subs (saturating), absDiff, mullo (low half of the product),
///   srli<N> (logical shift right), mins (int16 order on uint16 lanes); eq, lt, gt, ltu
///   (unsigned), andm, orm, notm; select(m, a, b) = m ? a : b; laneRange(lo, hi), the lanes
///   [lo, hi) (0 <= lo <= hi <= kLanes); iota (lane i holds i); setOnes(v, m), the lanes of m set
///   to all ones; shiftUp(pv, v) = [pv[last], v[0 .. last - 1]] and shiftDown(v, nx) = [v[1 ..
///   last], nx[0]]; hmin (horizontal minimum); eqBits(a, b) (a bit mask of equal lanes,
///   kEqBitsPerLane bits per lane); popcount (of each byte; Sse2 and Avx2). The int32 lanes add the
///   ZSSD kernels' operations (sqDiff, gather, shiftConcat, inRange, float lanes `F`; see
///   f6d/stereo/detail/zssd_simd.hpp) and exist for Isa::Scalar too (one lane: plain scalar code).
///
/// All operations are exact integer operations or single IEEE float operations, so a kernel
/// that applies the same sequence gives the same bits with every Isa. The functions can only
/// be inlined into code of the same target region: a kernel that uses them is compiled once
/// per instruction set, by including its body with f6d/core/detail/simd_each_isa.hpp.
///
/// Threading: stateless.

#include <cstdint>

#include "f6d/core/simd.hpp"

namespace f6d::detail {

template <Isa I>
struct VecOps;
template <Isa I, class T>
struct LaneOps;

/// Bits [lo, hi) of 64 (0 <= lo <= hi <= 64).
inline std::uint64_t laneRange64(int lo, int hi) {
  const std::uint64_t h = hi >= 64 ? ~std::uint64_t(0) : ((std::uint64_t(1) << hi) - 1);
  const std::uint64_t l = lo >= 64 ? ~std::uint64_t(0) : ((std::uint64_t(1) << lo) - 1);
  return h & ~l;
}

// ------------------------------------------------------------------------------------------
// Scalar: one int32 lane (the ZSSD kernels' reference instantiation)
// ------------------------------------------------------------------------------------------
template <>
struct LaneOps<Isa::Scalar, std::int32_t> {
  static constexpr int kLanes = 1;
  using V = std::int32_t;
  using M = bool;
  static V load(const std::int32_t* p) noexcept { return *p; }
  static V loadu(const std::int32_t* p) noexcept { return *p; }
  static void store(std::int32_t* p, V v) noexcept { *p = v; }
  static void storeu(std::int32_t* p, V v) noexcept { *p = v; }
  static V loadU8(const std::uint8_t* p) noexcept { return *p; }
  static V set1(std::int32_t x) noexcept { return x; }
  static V zero() noexcept { return 0; }
  static V add(V a, V b) noexcept { return a + b; }
  static V sub(V a, V b) noexcept { return a - b; }
  static V mullo(V a, V b) noexcept {
    return static_cast<V>(static_cast<std::uint32_t>(a) * static_cast<std::uint32_t>(b));
  }
  static V sra(V a, int n) noexcept { return a >> n; }
  static V sqDiff(V a, V b) noexcept { return (a - b) * (a - b); }
  template <int NV>
  static void sqDiffRow(const std::uint8_t* a, const std::uint8_t* b, V* out) noexcept {
    for (int v = 0; v < NV; ++v) out[v] = sqDiff(loadU8(a + v * kLanes), loadU8(b + v * kLanes));
  }
  static V min(V a, V b) noexcept { return a < b ? a : b; }
  static V max(V a, V b) noexcept { return a > b ? a : b; }
  static M eq(V a, V b) noexcept { return a == b; }
  static M gt(V a, V b) noexcept { return a > b; }
  static M lt(V a, V b) noexcept { return a < b; }
  static M andm(M a, M b) noexcept { return a && b; }
  static M orm(M a, M b) noexcept { return a || b; }
  static V select(M m, V a, V b) noexcept { return m ? a : b; }
  /// lo1 < v < hi1
  static M inRange(V v, V lo1, V hi1) noexcept { return v > lo1 && v < hi1; }
  /// m && a < b
  static M ltMasked(M m, V a, V b) noexcept { return m && a < b; }
  /// m ? base[idx] : src
  static V gather(V src, M m, const std::int32_t* base, V idx) noexcept {
    return m ? base[idx] : src;
  }
  /// Lanes [K, K + kLanes) of the concatenation (lo, hi); only K = 0 exists for one lane.
  template <int K>
  static V shiftConcat(V lo, V) noexcept {
    static_assert(K == 0, "one lane");
    return lo;
  }
  using F = float;
  static F cvtf(V a) noexcept { return static_cast<float>(a); }
  static F fset1(float x) noexcept { return x; }
  static F fadd(F a, F b) noexcept { return a + b; }
  static F fsub(F a, F b) noexcept { return a - b; }
  static F fmul(F a, F b) noexcept { return a * b; }
  static F fdiv(F a, F b) noexcept { return a / b; }
  static F fmin(F a, F b) noexcept { return a < b ? a : b; }
  static F fmax(F a, F b) noexcept { return a > b ? a : b; }
  static M fgt(F a, F b) noexcept { return a > b; }
  static M flt(F a, F b) noexcept { return a < b; }
  static F fselect(M m, F a, F b) noexcept { return m ? a : b; }
  static V ftrunc(F a) noexcept { return static_cast<V>(a); }
};

// ------------------------------------------------------------------------------------------
// SSE2 (the x86-64 baseline: no SSSE3 / SSE4.1 instructions; those are emulated)
// ------------------------------------------------------------------------------------------
#if F6D_HAVE_SSE2
template <>
struct VecOps<Isa::Sse2> {
  using V = __m128i;
  static constexpr int kBytes = 16;
  static V load(const void* p) noexcept { return _mm_load_si128(static_cast<const V*>(p)); }
  static V loadu(const void* p) noexcept { return _mm_loadu_si128(static_cast<const V*>(p)); }
  static void store(void* p, V v) noexcept { _mm_store_si128(static_cast<V*>(p), v); }
  static void storeu(void* p, V v) noexcept { _mm_storeu_si128(static_cast<V*>(p), v); }
  static void stream(void* p, V v) noexcept { _mm_stream_si128(static_cast<V*>(p), v); }
  static V zero() noexcept { return _mm_setzero_si128(); }
  static V ones() noexcept { return _mm_set1_epi8(-1); }
  static V loadHalfU8AsU16(const void* p) noexcept {
    return _mm_unpacklo_epi8(_mm_loadl_epi64(static_cast<const V*>(p)), zero());
  }
  static V lowU8AsU16(V v) noexcept { return _mm_unpacklo_epi8(v, zero()); }
  static V highU8AsU16(V v) noexcept { return _mm_unpackhi_epi8(v, zero()); }
  static V unpackLoU8(V v) noexcept { return _mm_unpacklo_epi8(v, zero()); }
  static V unpackHiU8(V v) noexcept { return _mm_unpackhi_epi8(v, zero()); }
  static V packU16(V lo, V hi) noexcept { return _mm_packus_epi16(lo, hi); }
};

template <>
struct LaneOps<Isa::Sse2, std::uint8_t> : VecOps<Isa::Sse2> {
  static constexpr int kLanes = 16;
  using M = V;
  static V set1(unsigned v) noexcept { return _mm_set1_epi8(char(v)); }
  static V add(V a, V b) noexcept { return _mm_add_epi8(a, b); }
  static V sub(V a, V b) noexcept { return _mm_sub_epi8(a, b); }
  static V adds(V a, V b) noexcept { return _mm_adds_epu8(a, b); }
  static V subs(V a, V b) noexcept { return _mm_subs_epu8(a, b); }
  static V min(V a, V b) noexcept { return _mm_min_epu8(a, b); }
  static V max(V a, V b) noexcept { return _mm_max_epu8(a, b); }
  static V absDiff(V a, V b) noexcept { return _mm_or_si128(subs(a, b), subs(b, a)); }
  static V shiftUp(V pv, V v) noexcept {
    return _mm_or_si128(_mm_slli_si128(v, 1), _mm_srli_si128(pv, 15));
  }
  static V shiftDown(V v, V nx) noexcept {
    return _mm_or_si128(_mm_srli_si128(v, 1), _mm_slli_si128(nx, 15));
  }
  static V iota() noexcept {
    return _mm_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  }
  static M laneRange(int lo, int hi) noexcept {
    const V i = iota();
    const V ge = _mm_cmpgt_epi8(i, _mm_set1_epi8(char(lo - 1)));
    const V below = _mm_cmpgt_epi8(_mm_set1_epi8(char(hi)), i);
    return _mm_and_si128(ge, below);
  }
  static M notm(M m) noexcept { return _mm_xor_si128(m, ones()); }
  static V setOnes(V v, M m) noexcept { return _mm_or_si128(v, m); }
  static unsigned hmin(V v) noexcept {
    v = _mm_min_epu8(v, _mm_srli_si128(v, 8));
    v = _mm_min_epu8(v, _mm_srli_si128(v, 4));
    v = _mm_min_epu8(v, _mm_srli_si128(v, 2));
    v = _mm_min_epu8(v, _mm_srli_si128(v, 1));
    return unsigned(_mm_cvtsi128_si32(v) & 0xFF);
  }
  /// Bit counts of every byte (SWAR: pairs, nibbles, bytes).
  static V popcount(V v) noexcept {
    const V m1 = _mm_set1_epi8(0x55), m2 = _mm_set1_epi8(0x33), m4 = _mm_set1_epi8(0x0f);
    v = _mm_sub_epi8(v, _mm_and_si128(_mm_srli_epi16(v, 1), m1));
    v = _mm_add_epi8(_mm_and_si128(v, m2), _mm_and_si128(_mm_srli_epi16(v, 2), m2));
    return _mm_and_si128(_mm_add_epi8(v, _mm_srli_epi16(v, 4)), m4);
  }
};

template <>
struct LaneOps<Isa::Sse2, std::uint16_t> : VecOps<Isa::Sse2> {
  static constexpr int kLanes = 8;
  static constexpr int kEqBitsPerLane = 2;
  using M = V;
  static V set1(unsigned v) noexcept { return _mm_set1_epi16(short(v)); }
  static V add(V a, V b) noexcept { return _mm_add_epi16(a, b); }
  static V sub(V a, V b) noexcept { return _mm_sub_epi16(a, b); }
  static V adds(V a, V b) noexcept { return _mm_adds_epu16(a, b); }
  /// a - max(a - b, 0) (SSE4.1's pminuw is not available).
  static V min(V a, V b) noexcept { return _mm_sub_epi16(a, _mm_subs_epu16(a, b)); }
  static V mins(V a, V b) noexcept { return _mm_min_epi16(a, b); }
  static V mullo(V a, V b) noexcept { return _mm_mullo_epi16(a, b); }
  template <int N>
  static V srli(V a) noexcept {
    return _mm_srli_epi16(a, N);
  }
  static M eq(V a, V b) noexcept { return _mm_cmpeq_epi16(a, b); }
  static M lt(V a, V b) noexcept { return _mm_cmpgt_epi16(b, a); }
  static M ltu(V a, V b) noexcept {
    const V bias = _mm_set1_epi16(short(0x8000));  // unsigned order through the signed one
    return _mm_cmpgt_epi16(_mm_xor_si128(b, bias), _mm_xor_si128(a, bias));
  }
  static M andm(M a, M b) noexcept { return _mm_and_si128(a, b); }
  static M orm(M a, M b) noexcept { return _mm_or_si128(a, b); }
  static M notm(M m) noexcept { return _mm_xor_si128(m, ones()); }
  static V select(M m, V a, V b) noexcept {
    return _mm_or_si128(_mm_and_si128(m, a), _mm_andnot_si128(m, b));
  }
  static unsigned eqBits(V a, V b) noexcept { return unsigned(_mm_movemask_epi8(eq(a, b))); }
  static V shiftUp(V pv, V v) noexcept {
    return _mm_or_si128(_mm_slli_si128(v, 2), _mm_srli_si128(pv, 14));
  }
  static V shiftDown(V v, V nx) noexcept {
    return _mm_or_si128(_mm_srli_si128(v, 2), _mm_slli_si128(nx, 14));
  }
  static V iota() noexcept { return _mm_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7); }
  static M laneRange(int lo, int hi) noexcept {
    const V i = iota();
    const V ge = _mm_cmpgt_epi16(i, _mm_set1_epi16(short(lo - 1)));
    const V below = _mm_cmpgt_epi16(_mm_set1_epi16(short(hi)), i);
    return _mm_and_si128(ge, below);
  }
  static V setOnes(V v, M m) noexcept { return _mm_or_si128(v, m); }
  static unsigned hmin(V v) noexcept {
    v = min(v, _mm_srli_si128(v, 8));
    v = min(v, _mm_srli_si128(v, 4));
    v = min(v, _mm_srli_si128(v, 2));
    return unsigned(_mm_cvtsi128_si32(v) & 0xFFFF);
  }
};

// 32-bit multiply, abs, min / max and blends are emulated.
template <>
struct LaneOps<Isa::Sse2, std::int32_t> : VecOps<Isa::Sse2> {
  static constexpr int kLanes = 4;
  using M = V;
  static V loadU8(const std::uint8_t* p) noexcept {
    std::int32_t w;
    __builtin_memcpy(&w, p, 4);
    const V z = _mm_setzero_si128();
    return _mm_unpacklo_epi16(_mm_unpacklo_epi8(_mm_cvtsi32_si128(w), z), z);
  }
  static V set1(std::int32_t x) noexcept { return _mm_set1_epi32(x); }
  static V add(V a, V b) noexcept { return _mm_add_epi32(a, b); }
  static V sub(V a, V b) noexcept { return _mm_sub_epi32(a, b); }
  static V mullo(V a, V b) noexcept {
    const V even = _mm_mul_epu32(a, b);
    const V odd = _mm_mul_epu32(_mm_srli_si128(a, 4), _mm_srli_si128(b, 4));
    return _mm_unpacklo_epi32(_mm_shuffle_epi32(even, _MM_SHUFFLE(0, 0, 2, 0)),
                              _mm_shuffle_epi32(odd, _MM_SHUFFLE(0, 0, 2, 0)));
  }
  static V sra(V a, int n) noexcept { return _mm_sra_epi32(a, _mm_cvtsi32_si128(n)); }
  static V sqDiff(V a, V b) noexcept {
    const V d = _mm_sub_epi32(a, b);
    const V s = _mm_srai_epi32(d, 31);
    const V ad = _mm_sub_epi32(_mm_xor_si128(d, s), s);  // |d| < 2^15: upper half zero
    return _mm_madd_epi16(ad, ad);
  }
  // |a - b| on 16 bytes at once (saturating subtractions), then widened and squared: reads
  // 16 bytes per 4 vectors (the callers' rows are padded).
  template <int NV>
  static void sqDiffRow(const std::uint8_t* a, const std::uint8_t* b, V* out) noexcept {
    const V z = _mm_setzero_si128();
    for (int g = 0; g < (NV + 3) / 4; ++g) {
      const V ad = LaneOps<Isa::Sse2, std::uint8_t>::absDiff(loadu(a + 16 * g), loadu(b + 16 * g));
      const V lo = _mm_unpacklo_epi8(ad, z), hi = _mm_unpackhi_epi8(ad, z);
      const V w[4] = {_mm_unpacklo_epi16(lo, z), _mm_unpackhi_epi16(lo, z),
                      _mm_unpacklo_epi16(hi, z), _mm_unpackhi_epi16(hi, z)};
      for (int k = 0; k < 4 && 4 * g + k < NV; ++k) out[4 * g + k] = _mm_madd_epi16(w[k], w[k]);
    }
  }
  static V select(M m, V a, V b) noexcept {
    return _mm_or_si128(_mm_and_si128(m, a), _mm_andnot_si128(m, b));
  }
  static V min(V a, V b) noexcept { return select(_mm_cmplt_epi32(a, b), a, b); }
  static V max(V a, V b) noexcept { return select(_mm_cmpgt_epi32(a, b), a, b); }
  static M eq(V a, V b) noexcept { return _mm_cmpeq_epi32(a, b); }
  static M gt(V a, V b) noexcept { return _mm_cmpgt_epi32(a, b); }
  static M lt(V a, V b) noexcept { return _mm_cmplt_epi32(a, b); }
  static M andm(M a, M b) noexcept { return _mm_and_si128(a, b); }
  static M orm(M a, M b) noexcept { return _mm_or_si128(a, b); }
  static M inRange(V v, V lo1, V hi1) noexcept {
    return _mm_and_si128(_mm_cmpgt_epi32(v, lo1), _mm_cmplt_epi32(v, hi1));
  }
  static M ltMasked(M m, V a, V b) noexcept { return _mm_and_si128(m, _mm_cmplt_epi32(a, b)); }
  static V gather(V src, M m, const std::int32_t* base, V idx) noexcept {
    alignas(16) std::int32_t i[4], s[4], k[4];
    store(i, idx);
    store(s, src);
    store(k, m);
    for (int j = 0; j < 4; ++j)
      if (k[j]) s[j] = base[i[j]];
    return load(s);
  }
  template <int K>
  static V shiftConcat(V lo, V hi) noexcept {
    static_assert(K >= 1 && K < kLanes, "shift of 1..3 lanes");
    // t = lo[2..3], hi[0..1] (one shufpd; shared between K = 1, 2, 3 of the same pair).
    const __m128 t = _mm_castpd_ps(_mm_shuffle_pd(_mm_castsi128_pd(lo), _mm_castsi128_pd(hi), 1));
    if constexpr (K == 2) {
      return _mm_castps_si128(t);
    } else if constexpr (K == 1) {  // lo[1], lo[2] | t[1], t[2] = lo[3], hi[0]
      return _mm_castps_si128(_mm_shuffle_ps(_mm_castsi128_ps(lo), t, _MM_SHUFFLE(2, 1, 2, 1)));
    } else {  // t[1], t[2] = lo[3], hi[0] | hi[1], hi[2]
      return _mm_castps_si128(_mm_shuffle_ps(t, _mm_castsi128_ps(hi), _MM_SHUFFLE(2, 1, 2, 1)));
    }
  }
  using F = __m128;
  static F cvtf(V a) noexcept { return _mm_cvtepi32_ps(a); }
  static F fset1(float x) noexcept { return _mm_set1_ps(x); }
  static F fadd(F a, F b) noexcept { return _mm_add_ps(a, b); }
  static F fsub(F a, F b) noexcept { return _mm_sub_ps(a, b); }
  static F fmul(F a, F b) noexcept { return _mm_mul_ps(a, b); }
  static F fdiv(F a, F b) noexcept { return _mm_div_ps(a, b); }
  static M fgt(F a, F b) noexcept { return _mm_castps_si128(_mm_cmpgt_ps(a, b)); }
  static M flt(F a, F b) noexcept { return _mm_castps_si128(_mm_cmplt_ps(a, b)); }
  static F fselect(M m, F a, F b) noexcept {
    const F mf = _mm_castsi128_ps(m);
    return _mm_or_ps(_mm_and_ps(mf, a), _mm_andnot_ps(mf, b));
  }
  static F fmin(F a, F b) noexcept { return fselect(flt(a, b), a, b); }
  static F fmax(F a, F b) noexcept { return fselect(fgt(a, b), a, b); }
  static V ftrunc(F a) noexcept { return _mm_cvttps_epi32(a); }
};
#endif

// ------------------------------------------------------------------------------------------
// AVX2
// ------------------------------------------------------------------------------------------
#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
template <>
struct VecOps<Isa::Avx2> {
  using V = __m256i;
  static constexpr int kBytes = 32;
  static V load(const void* p) noexcept { return _mm256_load_si256(static_cast<const V*>(p)); }
  static V loadu(const void* p) noexcept { return _mm256_loadu_si256(static_cast<const V*>(p)); }
  static void store(void* p, V v) noexcept { _mm256_store_si256(static_cast<V*>(p), v); }
  static void storeu(void* p, V v) noexcept { _mm256_storeu_si256(static_cast<V*>(p), v); }
  static void stream(void* p, V v) noexcept { _mm256_stream_si256(static_cast<V*>(p), v); }
  static V zero() noexcept { return _mm256_setzero_si256(); }
  static V ones() noexcept { return _mm256_set1_epi8(-1); }
  static V loadHalfU8AsU16(const void* p) noexcept {
    return _mm256_cvtepu8_epi16(_mm_load_si128(static_cast<const __m128i*>(p)));
  }
  static V lowU8AsU16(V v) noexcept { return _mm256_cvtepu8_epi16(_mm256_castsi256_si128(v)); }
  static V highU8AsU16(V v) noexcept {
    return _mm256_cvtepu8_epi16(_mm256_extracti128_si256(v, 1));
  }
  static V unpackLoU8(V v) noexcept { return _mm256_unpacklo_epi8(v, zero()); }
  static V unpackHiU8(V v) noexcept { return _mm256_unpackhi_epi8(v, zero()); }
  static V packU16(V lo, V hi) noexcept { return _mm256_packus_epi16(lo, hi); }
};

template <>
struct LaneOps<Isa::Avx2, std::uint8_t> : VecOps<Isa::Avx2> {
  static constexpr int kLanes = 32;
  using M = V;
  static V set1(unsigned v) noexcept { return _mm256_set1_epi8(char(v)); }
  static V add(V a, V b) noexcept { return _mm256_add_epi8(a, b); }
  static V sub(V a, V b) noexcept { return _mm256_sub_epi8(a, b); }
  static V adds(V a, V b) noexcept { return _mm256_adds_epu8(a, b); }
  static V subs(V a, V b) noexcept { return _mm256_subs_epu8(a, b); }
  static V min(V a, V b) noexcept { return _mm256_min_epu8(a, b); }
  static V max(V a, V b) noexcept { return _mm256_max_epu8(a, b); }
  static V absDiff(V a, V b) noexcept { return _mm256_or_si256(subs(a, b), subs(b, a)); }
  static V shiftUp(V pv, V v) noexcept {
    return _mm256_alignr_epi8(v, _mm256_permute2x128_si256(pv, v, 0x21), 15);
  }
  static V shiftDown(V v, V nx) noexcept {
    return _mm256_alignr_epi8(_mm256_permute2x128_si256(v, nx, 0x21), v, 1);
  }
  static V iota() noexcept {
    return _mm256_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19,
                            20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31);
  }
  static M laneRange(int lo, int hi) noexcept {
    const V i = iota();
    const V ge = _mm256_cmpgt_epi8(i, _mm256_set1_epi8(char(lo - 1)));
    const V below = _mm256_cmpgt_epi8(_mm256_set1_epi8(char(hi)), i);
    return _mm256_and_si256(ge, below);
  }
  static M notm(M m) noexcept { return _mm256_xor_si256(m, ones()); }
  static V setOnes(V v, M m) noexcept { return _mm256_or_si256(v, m); }
  static unsigned hmin(V v) noexcept {
    __m128i m = _mm_min_epu8(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
    m = _mm_min_epu8(m, _mm_srli_epi16(m, 8));  // min of each byte pair in the low byte
    m = _mm_and_si128(m, _mm_set1_epi16(0xFF));
    return unsigned(_mm_cvtsi128_si32(_mm_minpos_epu16(m)) & 0xFF);
  }
  /// Bit counts of every byte (nibble look-up table, Mula's method).
  static V popcount(V v) noexcept {
    const V lut = _mm256_setr_epi8(0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2,
                                   2, 3, 1, 2, 2, 3, 2, 3, 3, 4);
    const V low = _mm256_set1_epi8(0x0f);
    return _mm256_add_epi8(
        _mm256_shuffle_epi8(lut, _mm256_and_si256(v, low)),
        _mm256_shuffle_epi8(lut, _mm256_and_si256(_mm256_srli_epi16(v, 4), low)));
  }
};

template <>
struct LaneOps<Isa::Avx2, std::uint16_t> : VecOps<Isa::Avx2> {
  static constexpr int kLanes = 16;
  static constexpr int kEqBitsPerLane = 2;
  using M = V;
  static V set1(unsigned v) noexcept { return _mm256_set1_epi16(short(v)); }
  static V add(V a, V b) noexcept { return _mm256_add_epi16(a, b); }
  static V sub(V a, V b) noexcept { return _mm256_sub_epi16(a, b); }
  static V adds(V a, V b) noexcept { return _mm256_adds_epu16(a, b); }
  static V min(V a, V b) noexcept { return _mm256_min_epu16(a, b); }
  static V mins(V a, V b) noexcept { return _mm256_min_epi16(a, b); }
  static V mullo(V a, V b) noexcept { return _mm256_mullo_epi16(a, b); }
  template <int N>
  static V srli(V a) noexcept {
    return _mm256_srli_epi16(a, N);
  }
  static M eq(V a, V b) noexcept { return _mm256_cmpeq_epi16(a, b); }
  static M lt(V a, V b) noexcept { return _mm256_cmpgt_epi16(b, a); }
  static M ltu(V a, V b) noexcept { return _mm256_andnot_si256(eq(a, b), eq(min(a, b), a)); }
  static M andm(M a, M b) noexcept { return _mm256_and_si256(a, b); }
  static M orm(M a, M b) noexcept { return _mm256_or_si256(a, b); }
  static M notm(M m) noexcept { return _mm256_xor_si256(m, ones()); }
  static V select(M m, V a, V b) noexcept { return _mm256_blendv_epi8(b, a, m); }
  static unsigned eqBits(V a, V b) noexcept { return unsigned(_mm256_movemask_epi8(eq(a, b))); }
  static V shiftUp(V pv, V v) noexcept {
    return _mm256_alignr_epi8(v, _mm256_permute2x128_si256(pv, v, 0x21), 14);
  }
  static V shiftDown(V v, V nx) noexcept {
    return _mm256_alignr_epi8(_mm256_permute2x128_si256(v, nx, 0x21), v, 2);
  }
  static V iota() noexcept {
    return _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  }
  static M laneRange(int lo, int hi) noexcept {
    const V i = iota();
    const V ge = _mm256_cmpgt_epi16(i, _mm256_set1_epi16(short(lo - 1)));
    const V below = _mm256_cmpgt_epi16(_mm256_set1_epi16(short(hi)), i);
    return _mm256_and_si256(ge, below);
  }
  static V setOnes(V v, M m) noexcept { return _mm256_or_si256(v, m); }
  static unsigned hmin(V v) noexcept {
    const __m128i m = _mm_min_epu16(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
    return unsigned(_mm_cvtsi128_si32(_mm_minpos_epu16(m)) & 0xFFFF);
  }
};

template <>
struct LaneOps<Isa::Avx2, std::int32_t> : VecOps<Isa::Avx2> {
  static constexpr int kLanes = 8;
  using M = V;
  static V loadU8(const std::uint8_t* p) noexcept {
    return _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)));
  }
  static V set1(std::int32_t x) noexcept { return _mm256_set1_epi32(x); }
  static V add(V a, V b) noexcept { return _mm256_add_epi32(a, b); }
  static V sub(V a, V b) noexcept { return _mm256_sub_epi32(a, b); }
  static V mullo(V a, V b) noexcept { return _mm256_mullo_epi32(a, b); }
  static V sra(V a, int n) noexcept { return _mm256_sra_epi32(a, _mm_cvtsi32_si128(n)); }
  static V sqDiff(V a, V b) noexcept {
    // |a - b| < 2^15 has a zero upper half per lane, so madd gives lo*lo + 0*0.
    const V d = _mm256_abs_epi32(_mm256_sub_epi32(a, b));
    return _mm256_madd_epi16(d, d);
  }
  template <int NV>
  static void sqDiffRow(const std::uint8_t* a, const std::uint8_t* b, V* out) noexcept {
    for (int v = 0; v < NV; ++v) out[v] = sqDiff(loadU8(a + v * kLanes), loadU8(b + v * kLanes));
  }
  static V min(V a, V b) noexcept { return _mm256_min_epi32(a, b); }
  static V max(V a, V b) noexcept { return _mm256_max_epi32(a, b); }
  static M eq(V a, V b) noexcept { return _mm256_cmpeq_epi32(a, b); }
  static M gt(V a, V b) noexcept { return _mm256_cmpgt_epi32(a, b); }
  static M lt(V a, V b) noexcept { return _mm256_cmpgt_epi32(b, a); }
  static M andm(M a, M b) noexcept { return _mm256_and_si256(a, b); }
  static M orm(M a, M b) noexcept { return _mm256_or_si256(a, b); }
  static V select(M m, V a, V b) noexcept { return _mm256_blendv_epi8(b, a, m); }
  static M inRange(V v, V lo1, V hi1) noexcept {
    return _mm256_and_si256(_mm256_cmpgt_epi32(v, lo1), _mm256_cmpgt_epi32(hi1, v));
  }
  static M ltMasked(M m, V a, V b) noexcept {
    return _mm256_and_si256(m, _mm256_cmpgt_epi32(b, a));
  }
  static V gather(V src, M m, const std::int32_t* base, V idx) noexcept {
    return _mm256_mask_i32gather_epi32(src, reinterpret_cast<const int*>(base), idx, m, 4);
  }
  template <int K>
  static V shiftConcat(V lo, V hi) noexcept {
    static_assert(K >= 1 && K < kLanes, "shift of 1..7 lanes");
    const V t = _mm256_permute2x128_si256(lo, hi, 0x21);  // lo[4..7], hi[0..3]
    if constexpr (K < 4)
      return _mm256_alignr_epi8(t, lo, 4 * K);
    else if constexpr (K == 4)
      return t;
    else
      return _mm256_alignr_epi8(hi, t, 4 * (K - 4));
  }
  using F = __m256;
  static F cvtf(V a) noexcept { return _mm256_cvtepi32_ps(a); }
  static F fset1(float x) noexcept { return _mm256_set1_ps(x); }
  static F fadd(F a, F b) noexcept { return _mm256_add_ps(a, b); }
  static F fsub(F a, F b) noexcept { return _mm256_sub_ps(a, b); }
  static F fmul(F a, F b) noexcept { return _mm256_mul_ps(a, b); }
  static F fdiv(F a, F b) noexcept { return _mm256_div_ps(a, b); }
  // min / max as compare + select: the same result as the scalar a < b ? a : b.
  static F fmin(F a, F b) noexcept { return fselect(flt(a, b), a, b); }
  static F fmax(F a, F b) noexcept { return fselect(fgt(a, b), a, b); }
  static M fgt(F a, F b) noexcept { return _mm256_castps_si256(_mm256_cmp_ps(a, b, _CMP_GT_OQ)); }
  static M flt(F a, F b) noexcept { return _mm256_castps_si256(_mm256_cmp_ps(a, b, _CMP_LT_OQ)); }
  static F fselect(M m, F a, F b) noexcept {
    return _mm256_blendv_ps(b, a, _mm256_castsi256_ps(m));
  }
  static V ftrunc(F a) noexcept { return _mm256_cvttps_epi32(a); }
};
F6D_TARGET_END
#endif

// ------------------------------------------------------------------------------------------
// AVX-512 (F + BW + VBMI byte permutes + VPOPCNTDQ / BITALG). The maskz forms of some
// intrinsics: the plain ones pass _mm512_undefined_*(), which GCC 12 reports as
// maybe-uninitialized when inlined.
// ------------------------------------------------------------------------------------------
#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
typedef long long F6dV8di __attribute__((vector_size(64)));

template <>
struct VecOps<Isa::Avx512> {
  using V = __m512i;
  static constexpr int kBytes = 64;
  static V load(const void* p) noexcept { return _mm512_load_si512(p); }
  static V loadu(const void* p) noexcept { return _mm512_loadu_si512(p); }
  static void store(void* p, V v) noexcept { _mm512_store_si512(p, v); }
  static void storeu(void* p, V v) noexcept { _mm512_storeu_si512(p, v); }
  static void stream(void* p, V v) noexcept { _mm512_stream_si512(static_cast<V*>(p), v); }
  static V zero() noexcept { return _mm512_setzero_si512(); }
  static V ones() noexcept { return _mm512_set1_epi8(-1); }
  // Halves of a 512-bit vector (GCC 12's _mm512_castsi512_si256 trips -Wmaybe-uninitialized).
  static __m256i lo256(V v) noexcept {
    return __m256i(__builtin_shufflevector(F6dV8di(v), F6dV8di(v), 0, 1, 2, 3));
  }
  static __m256i hi256(V v) noexcept {
    return __m256i(__builtin_shufflevector(F6dV8di(v), F6dV8di(v), 4, 5, 6, 7));
  }
  static V loadHalfU8AsU16(const void* p) noexcept {
    return _mm512_cvtepu8_epi16(_mm256_load_si256(static_cast<const __m256i*>(p)));
  }
  static V lowU8AsU16(V v) noexcept { return _mm512_cvtepu8_epi16(lo256(v)); }
  static V highU8AsU16(V v) noexcept { return _mm512_cvtepu8_epi16(hi256(v)); }
  static V unpackLoU8(V v) noexcept { return _mm512_unpacklo_epi8(v, zero()); }
  static V unpackHiU8(V v) noexcept { return _mm512_unpackhi_epi8(v, zero()); }
  static V packU16(V lo, V hi) noexcept { return _mm512_packus_epi16(lo, hi); }
};

template <>
struct LaneOps<Isa::Avx512, std::uint8_t> : VecOps<Isa::Avx512> {
  static constexpr int kLanes = 64;
  using M = __mmask64;
  static V set1(unsigned v) noexcept { return _mm512_set1_epi8(char(v)); }
  static V add(V a, V b) noexcept { return _mm512_add_epi8(a, b); }
  static V sub(V a, V b) noexcept { return _mm512_sub_epi8(a, b); }
  static V adds(V a, V b) noexcept { return _mm512_adds_epu8(a, b); }
  static V subs(V a, V b) noexcept { return _mm512_subs_epu8(a, b); }
  static V min(V a, V b) noexcept { return _mm512_min_epu8(a, b); }
  static V max(V a, V b) noexcept { return _mm512_max_epu8(a, b); }
  static V absDiff(V a, V b) noexcept { return _mm512_or_si512(subs(a, b), subs(b, a)); }
  static V shiftUp(V pv, V v) noexcept {
    const V idx =
        _mm512_set_epi8(126, 125, 124, 123, 122, 121, 120, 119, 118, 117, 116, 115, 114, 113, 112,
                        111, 110, 109, 108, 107, 106, 105, 104, 103, 102, 101, 100, 99, 98, 97, 96,
                        95, 94, 93, 92, 91, 90, 89, 88, 87, 86, 85, 84, 83, 82, 81, 80, 79, 78, 77,
                        76, 75, 74, 73, 72, 71, 70, 69, 68, 67, 66, 65, 64, 63);
    return _mm512_permutex2var_epi8(pv, idx, v);
  }
  static V shiftDown(V v, V nx) noexcept {
    const V idx = _mm512_set_epi8(64, 63, 62, 61, 60, 59, 58, 57, 56, 55, 54, 53, 52, 51, 50, 49,
                                  48, 47, 46, 45, 44, 43, 42, 41, 40, 39, 38, 37, 36, 35, 34, 33,
                                  32, 31, 30, 29, 28, 27, 26, 25, 24, 23, 22, 21, 20, 19, 18, 17,
                                  16, 15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1);
    return _mm512_permutex2var_epi8(v, idx, nx);
  }
  static M laneRange(int lo, int hi) noexcept { return M(laneRange64(lo, hi)); }
  static M notm(M m) noexcept { return M(~m); }
  static V setOnes(V v, M m) noexcept { return _mm512_mask_mov_epi8(v, m, ones()); }
  static unsigned hmin(V v) noexcept {
    return LaneOps<Isa::Avx2, std::uint8_t>::hmin(_mm256_min_epu8(lo256(v), hi256(v)));
  }
};

template <>
struct LaneOps<Isa::Avx512, std::uint16_t> : VecOps<Isa::Avx512> {
  static constexpr int kLanes = 32;
  static constexpr int kEqBitsPerLane = 1;
  using M = __mmask32;
  static V set1(unsigned v) noexcept { return _mm512_set1_epi16(short(v)); }
  static V add(V a, V b) noexcept { return _mm512_add_epi16(a, b); }
  static V sub(V a, V b) noexcept { return _mm512_sub_epi16(a, b); }
  static V adds(V a, V b) noexcept { return _mm512_adds_epu16(a, b); }
  static V min(V a, V b) noexcept { return _mm512_min_epu16(a, b); }
  static V mins(V a, V b) noexcept { return _mm512_min_epi16(a, b); }
  static V mullo(V a, V b) noexcept { return _mm512_mullo_epi16(a, b); }
  template <int N>
  static V srli(V a) noexcept {
    return _mm512_srli_epi16(a, N);
  }
  static M eq(V a, V b) noexcept { return _mm512_cmpeq_epi16_mask(a, b); }
  static M lt(V a, V b) noexcept { return _mm512_cmplt_epi16_mask(a, b); }
  static M ltu(V a, V b) noexcept { return _mm512_cmplt_epu16_mask(a, b); }
  static M andm(M a, M b) noexcept { return M(a & b); }
  static M orm(M a, M b) noexcept { return M(a | b); }
  static M notm(M m) noexcept { return M(~std::uint32_t(m)); }
  static V select(M m, V a, V b) noexcept { return _mm512_mask_mov_epi16(b, m, a); }
  static unsigned eqBits(V a, V b) noexcept { return unsigned(eq(a, b)); }
  static V shiftUp(V pv, V v) noexcept {
    const V idx = _mm512_set_epi16(62, 61, 60, 59, 58, 57, 56, 55, 54, 53, 52, 51, 50, 49, 48, 47,
                                   46, 45, 44, 43, 42, 41, 40, 39, 38, 37, 36, 35, 34, 33, 32, 31);
    return _mm512_permutex2var_epi16(pv, idx, v);
  }
  static V shiftDown(V v, V nx) noexcept {
    const V idx = _mm512_set_epi16(32, 31, 30, 29, 28, 27, 26, 25, 24, 23, 22, 21, 20, 19, 18, 17,
                                   16, 15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1);
    return _mm512_permutex2var_epi16(v, idx, nx);
  }
  static V iota() noexcept {
    return _mm512_set_epi16(31, 30, 29, 28, 27, 26, 25, 24, 23, 22, 21, 20, 19, 18, 17, 16, 15, 14,
                            13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0);
  }
  static M laneRange(int lo, int hi) noexcept { return M(laneRange64(lo, hi)); }
  static V setOnes(V v, M m) noexcept { return _mm512_mask_mov_epi16(v, m, ones()); }
  static unsigned hmin(V v) noexcept {
    return LaneOps<Isa::Avx2, std::uint16_t>::hmin(_mm256_min_epu16(lo256(v), hi256(v)));
  }
};

template <>
struct LaneOps<Isa::Avx512, std::int32_t> : VecOps<Isa::Avx512> {
  static constexpr int kLanes = 16;
  using M = __mmask16;
  static constexpr __mmask16 kAll = 0xFFFF;
  static V loadU8(const std::uint8_t* p) noexcept {
    return _mm512_maskz_cvtepu8_epi32(kAll, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
  }
  static V set1(std::int32_t x) noexcept { return _mm512_set1_epi32(x); }
  static V add(V a, V b) noexcept { return _mm512_add_epi32(a, b); }
  static V sub(V a, V b) noexcept { return _mm512_sub_epi32(a, b); }
  static V mullo(V a, V b) noexcept { return _mm512_mullo_epi32(a, b); }
  static V sra(V a, int n) noexcept {
    return _mm512_maskz_sra_epi32(kAll, a, _mm_cvtsi32_si128(n));
  }
  static V sqDiff(V a, V b) noexcept {
    const V d = _mm512_maskz_abs_epi32(kAll, _mm512_sub_epi32(a, b));
    return _mm512_madd_epi16(d, d);
  }
  template <int NV>
  static void sqDiffRow(const std::uint8_t* a, const std::uint8_t* b, V* out) noexcept {
    for (int v = 0; v < NV; ++v) out[v] = sqDiff(loadU8(a + v * kLanes), loadU8(b + v * kLanes));
  }
  static V min(V a, V b) noexcept { return _mm512_maskz_min_epi32(kAll, a, b); }
  static V max(V a, V b) noexcept { return _mm512_maskz_max_epi32(kAll, a, b); }
  static M eq(V a, V b) noexcept { return _mm512_cmpeq_epi32_mask(a, b); }
  static M gt(V a, V b) noexcept { return _mm512_cmpgt_epi32_mask(a, b); }
  static M lt(V a, V b) noexcept { return _mm512_cmplt_epi32_mask(a, b); }
  static M andm(M a, M b) noexcept { return static_cast<M>(a & b); }
  static M orm(M a, M b) noexcept { return static_cast<M>(a | b); }
  static V select(M m, V a, V b) noexcept { return _mm512_mask_blend_epi32(m, b, a); }
  static M inRange(V v, V lo1, V hi1) noexcept {
    return _mm512_mask_cmpgt_epi32_mask(_mm512_cmpgt_epi32_mask(v, lo1), hi1, v);
  }
  static M ltMasked(M m, V a, V b) noexcept { return _mm512_mask_cmplt_epi32_mask(m, a, b); }
  static V gather(V src, M m, const std::int32_t* base, V idx) noexcept {
    return _mm512_mask_i32gather_epi32(src, m, idx, base, 4);
  }
  template <int K>
  static V shiftConcat(V lo, V hi) noexcept {
    static_assert(K >= 1 && K < kLanes, "shift of 1..15 lanes");
    return _mm512_maskz_alignr_epi32(kAll, hi, lo, K);
  }
  using F = __m512;
  static F cvtf(V a) noexcept { return _mm512_maskz_cvtepi32_ps(kAll, a); }
  static F fset1(float x) noexcept { return _mm512_set1_ps(x); }
  static F fadd(F a, F b) noexcept { return _mm512_maskz_add_ps(kAll, a, b); }
  static F fsub(F a, F b) noexcept { return _mm512_maskz_sub_ps(kAll, a, b); }
  static F fmul(F a, F b) noexcept { return _mm512_maskz_mul_ps(kAll, a, b); }
  static F fdiv(F a, F b) noexcept { return _mm512_maskz_div_ps(kAll, a, b); }
  static F fmin(F a, F b) noexcept { return fselect(flt(a, b), a, b); }
  static F fmax(F a, F b) noexcept { return fselect(fgt(a, b), a, b); }
  static M fgt(F a, F b) noexcept { return _mm512_cmp_ps_mask(a, b, _CMP_GT_OQ); }
  static M flt(F a, F b) noexcept { return _mm512_cmp_ps_mask(a, b, _CMP_LT_OQ); }
  static F fselect(M m, F a, F b) noexcept { return _mm512_mask_blend_ps(m, b, a); }
  static V ftrunc(F a) noexcept { return _mm512_maskz_cvttps_epi32(kAll, a); }
};
F6D_TARGET_END
#endif

}  // namespace f6d::detail
