#pragma once
/// @file
/// @brief A minimal int32 SIMD wrapper used by the ZSSD kernels (detail, not public API).
///
/// `ZssdSimd<Isa>` exposes the same static functions for every instruction set, so the ZSSD
/// kernels are written once: `Scalar` has one lane (plain int32 code that the compiler may
/// auto-vectorise), `Sse2` four, `Avx2` eight, `Avx512` sixteen. All operations are exact
/// integer operations, so every instantiation gives bit-identical results. The AVX2 and
/// AVX-512 wrappers are compiled for their target (f6d/core/simd.hpp regions) in every build;
/// their functions can only be inlined into code of the same region, so the kernels that use
/// them are compiled once per instruction set (detail/zssd_kernels.hpp).
///
/// Lane semantics (all ISAs):
/// - `V` holds kLanes int32 values, `M` a per-lane boolean mask.
/// - loadU8(p): kLanes bytes p[0..kLanes) zero-extended to int32.
/// - sqDiff(a, b): (a - b)^2 for |a - b| < 2^15 (the kernels only pass 8-bit values);
///   sqDiffRow<NV>(a, b, out): sqDiff of NV vectors of consecutive bytes.
/// - mullo(a, b): the low 32 bits of a * b (callers guarantee no overflow); sra(a, n):
///   arithmetic shift right by n (the same n for every lane).
/// - select(m, a, b): m ? a : b per lane; inRange(v, lo1, hi1): lo1 < v < hi1;
///   ltMasked(m, a, b): m && a < b; gather(src, m, base, idx): m ? base[idx] : src.
/// - shiftConcat<K>(lo, hi): lanes K .. K + kLanes - 1 of the 2 kLanes lanes (lo, hi).
/// - F holds kLanes floats: cvtf (int32 -> float, round to nearest), fadd/fsub/fmul/fdiv
///   (IEEE, no fused multiply-add), fmin/fmax (a < b ? a : b semantics), fgt/flt (ordered),
///   fselect, ftrunc (float -> int32 towards zero). With the same sequence of operations every
///   ISA gives the same bits as the scalar code.
///
/// Threading: stateless.

#include <cstdint>

#include "f6d/core/simd.hpp"

namespace f6d::stereo {
using f6d::Isa;
}  // namespace f6d::stereo

namespace f6d::stereo::detail {

template <Isa I>
struct ZssdSimd;

template <>
struct ZssdSimd<Isa::Scalar> {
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
  // float lanes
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

#if F6D_HAVE_SSE2
// SSE2 only (the x86-64 baseline): 32-bit multiply, abs, min / max and blends are emulated.
template <>
struct ZssdSimd<Isa::Sse2> {
  static constexpr int kLanes = 4;
  using V = __m128i;
  using M = __m128i;
  static V load(const std::int32_t* p) noexcept {
    return _mm_load_si128(reinterpret_cast<const __m128i*>(p));
  }
  static V loadu(const std::int32_t* p) noexcept {
    return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  }
  static void store(std::int32_t* p, V v) noexcept {
    _mm_store_si128(reinterpret_cast<__m128i*>(p), v);
  }
  static void storeu(std::int32_t* p, V v) noexcept {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(p), v);
  }
  static V loadU8(const std::uint8_t* p) noexcept {
    std::int32_t w;
    __builtin_memcpy(&w, p, 4);
    const __m128i z = _mm_setzero_si128();
    return _mm_unpacklo_epi16(_mm_unpacklo_epi8(_mm_cvtsi32_si128(w), z), z);
  }
  static V set1(std::int32_t x) noexcept { return _mm_set1_epi32(x); }
  static V zero() noexcept { return _mm_setzero_si128(); }
  static V add(V a, V b) noexcept { return _mm_add_epi32(a, b); }
  static V sub(V a, V b) noexcept { return _mm_sub_epi32(a, b); }
  static V mullo(V a, V b) noexcept {
    const __m128i even = _mm_mul_epu32(a, b);
    const __m128i odd = _mm_mul_epu32(_mm_srli_si128(a, 4), _mm_srli_si128(b, 4));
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
    const __m128i z = _mm_setzero_si128();
    for (int g = 0; g < (NV + 3) / 4; ++g) {
      const __m128i la = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a + 16 * g));
      const __m128i lb = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + 16 * g));
      const __m128i ad = _mm_or_si128(_mm_subs_epu8(la, lb), _mm_subs_epu8(lb, la));
      const __m128i lo = _mm_unpacklo_epi8(ad, z), hi = _mm_unpackhi_epi8(ad, z);
      const __m128i w[4] = {_mm_unpacklo_epi16(lo, z), _mm_unpackhi_epi16(lo, z),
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
    _mm_store_si128(reinterpret_cast<__m128i*>(i), idx);
    _mm_store_si128(reinterpret_cast<__m128i*>(s), src);
    _mm_store_si128(reinterpret_cast<__m128i*>(k), m);
    for (int j = 0; j < 4; ++j)
      if (k[j]) s[j] = base[i[j]];
    return _mm_load_si128(reinterpret_cast<const __m128i*>(s));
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

#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
template <>
struct ZssdSimd<Isa::Avx2> {
  static constexpr int kLanes = 8;
  using V = __m256i;
  using M = __m256i;
  static V load(const std::int32_t* p) noexcept {
    return _mm256_load_si256(reinterpret_cast<const __m256i*>(p));
  }
  static V loadu(const std::int32_t* p) noexcept {
    return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
  }
  static void store(std::int32_t* p, V v) noexcept {
    _mm256_store_si256(reinterpret_cast<__m256i*>(p), v);
  }
  static void storeu(std::int32_t* p, V v) noexcept {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), v);
  }
  static V loadU8(const std::uint8_t* p) noexcept {
    return _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)));
  }
  static V set1(std::int32_t x) noexcept { return _mm256_set1_epi32(x); }
  static V zero() noexcept { return _mm256_setzero_si256(); }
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

#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
template <>
struct ZssdSimd<Isa::Avx512> {
  static constexpr int kLanes = 16;
  using V = __m512i;
  using M = __mmask16;
  static constexpr __mmask16 kAll = 0xFFFF;
  static V load(const std::int32_t* p) noexcept { return _mm512_load_si512(p); }
  static V loadu(const std::int32_t* p) noexcept { return _mm512_loadu_si512(p); }
  static void store(std::int32_t* p, V v) noexcept { _mm512_store_si512(p, v); }
  static void storeu(std::int32_t* p, V v) noexcept { _mm512_storeu_si512(p, v); }
  static V loadU8(const std::uint8_t* p) noexcept {
    // maskz forms throughout: the plain ones pass _mm512_undefined_*(), which GCC 12 reports
    // as maybe-uninitialized when inlined.
    return _mm512_maskz_cvtepu8_epi32(kAll, _mm_loadu_si128(reinterpret_cast<const __m128i*>(p)));
  }
  static V set1(std::int32_t x) noexcept { return _mm512_set1_epi32(x); }
  static V zero() noexcept { return _mm512_setzero_si512(); }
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

}  // namespace f6d::stereo::detail
