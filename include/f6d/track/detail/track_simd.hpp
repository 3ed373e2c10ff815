#pragma once
/// @file
/// @brief A minimal SIMD wrapper for the feature detector and the KLT tracker (detail, not
/// public API).
///
/// `TrackSimd<Isa>` has the same static functions for every instruction set: `Scalar` has one
/// lane, `Sse2` four, `Avx2` eight, `Avx512` sixteen. The vector ones extend the shared int32
/// lanes of f6d/core/detail/simd_ops.hpp (`LaneOps<I, std::int32_t>`: zero, set1, loadu /
/// storeu, loadU8, add, sub, cvtf, fset1, fadd, fsub) by what the tracker alone needs. `V` holds
/// kLanes int32 values, `F` kLanes floats. Every integer operation is exact, every float operation
/// is one IEEE operation, and products pass through `opaque` before they are added, so that no
/// compiler may fuse them into a multiply-add: all instantiations give bit-identical results.
///
/// Lane semantics (all ISAs):
/// - loadU8(p): kLanes bytes p[0 .. kLanes) zero-extended; reads nothing beyond p[kLanes - 1].
/// - madd(a, b): lo16(a) * lo16(b) + hi16(a) * hi16(b) per lane, the halves as signed 16-bit
///   numbers (callers keep both sums inside int32).
/// - interpU8(r0, r1, w0, w1): lane i = madd((r0[i], r0[i + 1]), w0) + madd((r1[i], r1[i + 1]),
///   w1): bilinear interpolation with 16-bit weights packed as (lo: left, hi: right); reads
///   r0[0 .. kLanes] and r1[0 .. kLanes]. interpI16: the same for int16 rows.
/// - pairsU8(p): lane i = p[i] | p[i + 1] << 16 (the operand of madd in interpU8).
/// - hsum(v): the sum of the lanes as int64 (no overflow).
/// - opaque(f): f unchanged, but hidden from the optimiser (no contraction across it).
///
/// Threading: stateless.

#include <cmath>
#include <cstdint>
#include <cstring>

#include "f6d/core/detail/simd_ops.hpp"
#include "f6d/core/simd.hpp"

namespace f6d::track::detail {

template <Isa I>
struct TrackSimd;

template <>
struct TrackSimd<Isa::Scalar> {
  static constexpr int kLanes = 1;
  using V = std::int32_t;
  using F = float;
  static V zero() noexcept { return 0; }
  static V set1(std::int32_t x) noexcept { return x; }
  static V loadu(const std::int32_t* p) noexcept { return *p; }
  static void storeu(std::int32_t* p, V v) noexcept { *p = v; }
  static V loadU8(const std::uint8_t* p) noexcept { return *p; }
  static V add(V a, V b) noexcept { return a + b; }
  static V sub(V a, V b) noexcept { return a - b; }
  static V andv(V a, V b) noexcept { return a & b; }
  static V orv(V a, V b) noexcept { return a | b; }
  template <int N>
  static V slli(V a) noexcept {
    return static_cast<V>(static_cast<std::uint32_t>(a) << N);
  }
  template <int N>
  static V srai(V a) noexcept {
    return a >> N;
  }
  static std::int32_t lo16(V a) noexcept { return static_cast<std::int16_t>(a & 0xFFFF); }
  static std::int32_t hi16(V a) noexcept {
    return static_cast<std::int16_t>((static_cast<std::uint32_t>(a) >> 16) & 0xFFFF);
  }
  static V madd(V a, V b) noexcept { return lo16(a) * lo16(b) + hi16(a) * hi16(b); }
  static V abs(V a) noexcept { return a < 0 ? -a : a; }
  static V pairsU8(const std::uint8_t* p) noexcept {
    return static_cast<V>(static_cast<std::uint32_t>(p[0]) |
                          (static_cast<std::uint32_t>(p[1]) << 16));
  }
  static V interpU8(const std::uint8_t* r0, const std::uint8_t* r1, V w0, V w1) noexcept {
    return (lo16(w0) * r0[0] + hi16(w0) * r0[1]) + (lo16(w1) * r1[0] + hi16(w1) * r1[1]);
  }
  static V interpI16(const std::int16_t* r0, const std::int16_t* r1, V w0, V w1) noexcept {
    return (lo16(w0) * r0[0] + hi16(w0) * r0[1]) + (lo16(w1) * r1[0] + hi16(w1) * r1[1]);
  }
  static std::int64_t hsum(V a) noexcept { return a; }

  static F cvtf(V a) noexcept { return static_cast<float>(a); }
  static F fset1(float x) noexcept { return x; }
  static F fadd(F a, F b) noexcept { return a + b; }
  static F fsub(F a, F b) noexcept { return a - b; }
  static F fmul(F a, F b) noexcept { return opaque(a * b); }
  static F fsqrt(F a) noexcept { return std::sqrt(a); }
  static F fmax(F a, F b) noexcept { return a > b ? a : b; }
  static void fstoreu(float* p, F a) noexcept { *p = a; }
  static F floadu(const float* p) noexcept { return *p; }
  static float fhmax(F a) noexcept { return a; }
  static F opaque(F a) noexcept {
#if F6D_X86_64 && (defined(__GNUC__) || defined(__clang__))
    __asm__("" : "+x"(a));
#elif defined(__GNUC__) || defined(__clang__)
    __asm__("" : "+r"(a));
#else
    volatile float v = a;
    a = v;
#endif
    return a;
  }
};

#if F6D_HAVE_SSE2
template <>
struct TrackSimd<Isa::Sse2> : f6d::detail::LaneOps<Isa::Sse2, std::int32_t> {
  static V load4(const void* p) noexcept {
    std::int32_t v;
    std::memcpy(&v, p, 4);
    return _mm_cvtsi32_si128(v);
  }
  static V andv(V a, V b) noexcept { return _mm_and_si128(a, b); }
  static V orv(V a, V b) noexcept { return _mm_or_si128(a, b); }
  template <int N>
  static V slli(V a) noexcept {
    return _mm_slli_epi32(a, N);
  }
  template <int N>
  static V srai(V a) noexcept {
    return _mm_srai_epi32(a, N);
  }
  static V madd(V a, V b) noexcept { return _mm_madd_epi16(a, b); }
  static V abs(V a) noexcept {
    const V s = _mm_srai_epi32(a, 31);
    return _mm_sub_epi32(_mm_xor_si128(a, s), s);
  }
  static V pairsU8(const std::uint8_t* p) noexcept {
    return _mm_unpacklo_epi8(_mm_unpacklo_epi8(load4(p), load4(p + 1)), _mm_setzero_si128());
  }
  static V interpU8(const std::uint8_t* r0, const std::uint8_t* r1, V w0, V w1) noexcept {
    return _mm_add_epi32(_mm_madd_epi16(pairsU8(r0), w0), _mm_madd_epi16(pairsU8(r1), w1));
  }
  static V interpI16(const std::int16_t* r0, const std::int16_t* r1, V w0, V w1) noexcept {
    const auto l = [](const std::int16_t* p) {
      return _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p));
    };
    const V a = _mm_unpacklo_epi16(l(r0), l(r0 + 1));
    const V b = _mm_unpacklo_epi16(l(r1), l(r1 + 1));
    return _mm_add_epi32(_mm_madd_epi16(a, w0), _mm_madd_epi16(b, w1));
  }
  static std::int64_t hsum(V a) noexcept {
    alignas(16) std::int32_t t[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(t), a);
    return (std::int64_t(t[0]) + t[1]) + (std::int64_t(t[2]) + t[3]);
  }

  static F fmul(F a, F b) noexcept { return opaque(_mm_mul_ps(a, b)); }
  static F fsqrt(F a) noexcept { return _mm_sqrt_ps(a); }
  static F fmax(F a, F b) noexcept { return _mm_max_ps(a, b); }
  static void fstoreu(float* p, F a) noexcept { _mm_storeu_ps(p, a); }
  static F floadu(const float* p) noexcept { return _mm_loadu_ps(p); }
  static float fhmax(F a) noexcept {
    alignas(16) float t[4];
    _mm_store_ps(t, a);
    float m = t[0];
    for (int i = 1; i < 4; ++i) m = t[i] > m ? t[i] : m;
    return m;
  }
  static F opaque(F a) noexcept {
    __asm__("" : "+x"(a));
    return a;
  }
};
#endif

#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
template <>
struct TrackSimd<Isa::Avx2> : f6d::detail::LaneOps<Isa::Avx2, std::int32_t> {
  static __m128i load8(const void* p) noexcept {
    return _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p));
  }
  static V andv(V a, V b) noexcept { return _mm256_and_si256(a, b); }
  static V orv(V a, V b) noexcept { return _mm256_or_si256(a, b); }
  template <int N>
  static V slli(V a) noexcept {
    return _mm256_slli_epi32(a, N);
  }
  template <int N>
  static V srai(V a) noexcept {
    return _mm256_srai_epi32(a, N);
  }
  static V madd(V a, V b) noexcept { return _mm256_madd_epi16(a, b); }
  static V abs(V a) noexcept { return _mm256_abs_epi32(a); }
  static V pairsU8(const std::uint8_t* p) noexcept {
    return _mm256_cvtepu8_epi16(_mm_unpacklo_epi8(load8(p), load8(p + 1)));
  }
  static V interpU8(const std::uint8_t* r0, const std::uint8_t* r1, V w0, V w1) noexcept {
    return _mm256_add_epi32(_mm256_madd_epi16(pairsU8(r0), w0), _mm256_madd_epi16(pairsU8(r1), w1));
  }
  static V pairsI16(const std::int16_t* p) noexcept {
    const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
    const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 1));
    return _mm256_set_m128i(_mm_unpackhi_epi16(a, b), _mm_unpacklo_epi16(a, b));
  }
  static V interpI16(const std::int16_t* r0, const std::int16_t* r1, V w0, V w1) noexcept {
    return _mm256_add_epi32(_mm256_madd_epi16(pairsI16(r0), w0),
                            _mm256_madd_epi16(pairsI16(r1), w1));
  }
  static std::int64_t hsum(V a) noexcept {
    const __m256i lo = _mm256_cvtepi32_epi64(_mm256_castsi256_si128(a));
    const __m256i hi = _mm256_cvtepi32_epi64(_mm256_extracti128_si256(a, 1));
    const __m256i s = _mm256_add_epi64(lo, hi);
    const __m128i t = _mm_add_epi64(_mm256_castsi256_si128(s), _mm256_extracti128_si256(s, 1));
    return _mm_cvtsi128_si64(t) + _mm_cvtsi128_si64(_mm_unpackhi_epi64(t, t));
  }

  static F fmul(F a, F b) noexcept { return opaque(_mm256_mul_ps(a, b)); }
  static F fsqrt(F a) noexcept { return _mm256_sqrt_ps(a); }
  static F fmax(F a, F b) noexcept { return _mm256_max_ps(a, b); }
  static void fstoreu(float* p, F a) noexcept { _mm256_storeu_ps(p, a); }
  static F floadu(const float* p) noexcept { return _mm256_loadu_ps(p); }
  static float fhmax(F a) noexcept {
    alignas(32) float t[8];
    _mm256_store_ps(t, a);
    float m = t[0];
    for (int i = 1; i < 8; ++i) m = t[i] > m ? t[i] : m;
    return m;
  }
  static F opaque(F a) noexcept {
    __asm__("" : "+x"(a));
    return a;
  }
};
F6D_TARGET_END
#endif

#if F6D_HAVE_AVX512
// The maskz forms of several intrinsics: the plain ones pass _mm512_undefined_*(), which GCC 12
// reports as maybe-uninitialized once inlined.
F6D_TARGET_AVX512_BEGIN
template <>
struct TrackSimd<Isa::Avx512> : f6d::detail::LaneOps<Isa::Avx512, std::int32_t> {
  static __m128i load16(const void* p) noexcept {
    return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
  }
  static V andv(V a, V b) noexcept { return _mm512_and_si512(a, b); }
  static V orv(V a, V b) noexcept { return _mm512_or_si512(a, b); }
  template <int N>
  static V slli(V a) noexcept {
    return _mm512_maskz_slli_epi32(kAll, a, N);
  }
  template <int N>
  static V srai(V a) noexcept {
    return _mm512_maskz_srai_epi32(kAll, a, N);
  }
  static V madd(V a, V b) noexcept { return _mm512_maskz_madd_epi16(kAll, a, b); }
  static V abs(V a) noexcept { return _mm512_maskz_abs_epi32(kAll, a); }
  static V pairsU8(const std::uint8_t* p) noexcept {
    const __m128i a = load16(p), b = load16(p + 1);
    return _mm512_maskz_cvtepu8_epi16(
        __mmask32(0xFFFFFFFFu), _mm256_set_m128i(_mm_unpackhi_epi8(a, b), _mm_unpacklo_epi8(a, b)));
  }
  static V interpU8(const std::uint8_t* r0, const std::uint8_t* r1, V w0, V w1) noexcept {
    return _mm512_add_epi32(madd(pairsU8(r0), w0), madd(pairsU8(r1), w1));
  }
  static V pairsI16(const std::int16_t* p) noexcept {
    const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
    const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p + 1));
    const __m256i lo = _mm256_unpacklo_epi16(a, b), hi = _mm256_unpackhi_epi16(a, b);
    const __m512i low = _mm512_maskz_inserti64x4(__mmask8(0xFF), _mm512_setzero_si512(),
                                                 _mm256_permute2x128_si256(lo, hi, 0x20), 0);
    return _mm512_maskz_inserti64x4(__mmask8(0xFF), low, _mm256_permute2x128_si256(lo, hi, 0x31),
                                    1);
  }
  static V interpI16(const std::int16_t* r0, const std::int16_t* r1, V w0, V w1) noexcept {
    return _mm512_add_epi32(madd(pairsI16(r0), w0), madd(pairsI16(r1), w1));
  }
  static std::int64_t hsum(V a) noexcept {
    alignas(64) std::int32_t t[16];
    _mm512_store_si512(t, a);
    std::int64_t s = 0;
    for (int i = 0; i < 16; ++i) s += t[i];
    return s;
  }

  static F fmul(F a, F b) noexcept { return opaque(_mm512_mul_ps(a, b)); }
  static F fsqrt(F a) noexcept { return _mm512_maskz_sqrt_ps(kAll, a); }
  static F fmax(F a, F b) noexcept { return _mm512_maskz_max_ps(kAll, a, b); }
  static void fstoreu(float* p, F a) noexcept { _mm512_storeu_ps(p, a); }
  static F floadu(const float* p) noexcept { return _mm512_loadu_ps(p); }
  static float fhmax(F a) noexcept {
    alignas(64) float t[16];
    _mm512_store_ps(t, a);
    float m = t[0];
    for (int i = 1; i < 16; ++i) m = t[i] > m ? t[i] : m;
    return m;
  }
  static F opaque(F a) noexcept {
    __asm__("" : "+v"(a));
    return a;
  }
};
F6D_TARGET_END
#endif

}  // namespace f6d::track::detail
