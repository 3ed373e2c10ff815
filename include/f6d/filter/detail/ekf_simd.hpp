#pragma once
/// @file
/// @brief A minimal float SIMD wrapper for the 6D Kalman filter kernels (detail, not public API).
///
/// `EkfPack<Isa>` exposes the same types and functions for every instruction set, so the
/// kernels (detail/ekf_kernels_isa.hpp) are written once: `Scalar` has one lane, `Sse2` four,
/// `Avx2` eight, `Avx512` sixteen.
///
/// Reproducibility: every product passes through an empty asm statement that the compiler
/// cannot see into, so it is never contracted with a following add or subtract into a fused
/// multiply-add, whatever -ffp-contract and the target allow. With IEEE add, subtract,
/// multiply and divide in the same order per lane, every instruction set gives the same bits
/// as the scalar code.
///
/// - `F` holds kLanes floats with operators + - * /; `M` is a per-lane mask.
/// - load / store (unaligned), set1, select(m, a, b) = m ? a : b, le / lt / gt (ordered: false
///   for NaN), andm.
///
/// Threading: stateless.

#include "f6d/core/simd.hpp"

#if F6D_X86_64 && (defined(__GNUC__) || defined(__clang__))
#define F6D_EKF_OPAQUE(reg, x) __asm__("" : "+" reg(x))
#else
#define F6D_EKF_OPAQUE(reg, x) (void)0
#endif

namespace f6d::filter::detail {

template <Isa I>
struct EkfPack;

template <>
struct EkfPack<Isa::Scalar> {
  static constexpr int kLanes = 1;
  struct F {
    float v;
    F operator+(F b) const noexcept { return {v + b.v}; }
    F operator-(F b) const noexcept { return {v - b.v}; }
    F operator*(F b) const noexcept {
      float r = v * b.v;
      F6D_EKF_OPAQUE("x", r);
      return {r};
    }
    F operator/(F b) const noexcept { return {v / b.v}; }
  };
  using M = bool;
  static F load(const float* p) noexcept { return {*p}; }
  static void store(float* p, F a) noexcept { *p = a.v; }
  static F set1(float x) noexcept { return {x}; }
  static F select(M m, F a, F b) noexcept { return m ? a : b; }
  static M le(F a, F b) noexcept { return a.v <= b.v; }
  static M lt(F a, F b) noexcept { return a.v < b.v; }
  static M gt(F a, F b) noexcept { return a.v > b.v; }
  static M andm(M a, M b) noexcept { return a && b; }
};

#if F6D_HAVE_SSE2
template <>
struct EkfPack<Isa::Sse2> {
  static constexpr int kLanes = 4;
  struct F {
    __m128 v;
    F operator+(F b) const noexcept { return {_mm_add_ps(v, b.v)}; }
    F operator-(F b) const noexcept { return {_mm_sub_ps(v, b.v)}; }
    F operator*(F b) const noexcept {
      __m128 r = _mm_mul_ps(v, b.v);
      F6D_EKF_OPAQUE("x", r);
      return {r};
    }
    F operator/(F b) const noexcept { return {_mm_div_ps(v, b.v)}; }
  };
  using M = __m128;
  static F load(const float* p) noexcept { return {_mm_loadu_ps(p)}; }
  static void store(float* p, F a) noexcept { _mm_storeu_ps(p, a.v); }
  static F set1(float x) noexcept { return {_mm_set1_ps(x)}; }
  static F select(M m, F a, F b) noexcept {
    return {_mm_or_ps(_mm_and_ps(m, a.v), _mm_andnot_ps(m, b.v))};
  }
  static M le(F a, F b) noexcept { return _mm_cmple_ps(a.v, b.v); }
  static M lt(F a, F b) noexcept { return _mm_cmplt_ps(a.v, b.v); }
  static M gt(F a, F b) noexcept { return _mm_cmpgt_ps(a.v, b.v); }
  static M andm(M a, M b) noexcept { return _mm_and_ps(a, b); }
};
#endif

#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
template <>
struct EkfPack<Isa::Avx2> {
  static constexpr int kLanes = 8;
  struct F {
    __m256 v;
    F operator+(F b) const noexcept { return {_mm256_add_ps(v, b.v)}; }
    F operator-(F b) const noexcept { return {_mm256_sub_ps(v, b.v)}; }
    F operator*(F b) const noexcept {
      __m256 r = _mm256_mul_ps(v, b.v);
      F6D_EKF_OPAQUE("x", r);
      return {r};
    }
    F operator/(F b) const noexcept { return {_mm256_div_ps(v, b.v)}; }
  };
  using M = __m256;
  static F load(const float* p) noexcept { return {_mm256_loadu_ps(p)}; }
  static void store(float* p, F a) noexcept { _mm256_storeu_ps(p, a.v); }
  static F set1(float x) noexcept { return {_mm256_set1_ps(x)}; }
  static F select(M m, F a, F b) noexcept { return {_mm256_blendv_ps(b.v, a.v, m)}; }
  static M le(F a, F b) noexcept { return _mm256_cmp_ps(a.v, b.v, _CMP_LE_OQ); }
  static M lt(F a, F b) noexcept { return _mm256_cmp_ps(a.v, b.v, _CMP_LT_OQ); }
  static M gt(F a, F b) noexcept { return _mm256_cmp_ps(a.v, b.v, _CMP_GT_OQ); }
  static M andm(M a, M b) noexcept { return _mm256_and_ps(a, b); }
};
F6D_TARGET_END
#endif

#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
template <>
struct EkfPack<Isa::Avx512> {
  static constexpr int kLanes = 16;
  struct F {
    __m512 v;
    F operator+(F b) const noexcept { return {_mm512_add_ps(v, b.v)}; }
    F operator-(F b) const noexcept { return {_mm512_sub_ps(v, b.v)}; }
    F operator*(F b) const noexcept {
      __m512 r = _mm512_mul_ps(v, b.v);
      F6D_EKF_OPAQUE("v", r);
      return {r};
    }
    F operator/(F b) const noexcept { return {_mm512_div_ps(v, b.v)}; }
  };
  using M = __mmask16;
  static F load(const float* p) noexcept { return {_mm512_loadu_ps(p)}; }
  static void store(float* p, F a) noexcept { _mm512_storeu_ps(p, a.v); }
  static F set1(float x) noexcept { return {_mm512_set1_ps(x)}; }
  static F select(M m, F a, F b) noexcept { return {_mm512_mask_blend_ps(m, b.v, a.v)}; }
  static M le(F a, F b) noexcept { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_LE_OQ); }
  static M lt(F a, F b) noexcept { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_LT_OQ); }
  static M gt(F a, F b) noexcept { return _mm512_cmp_ps_mask(a.v, b.v, _CMP_GT_OQ); }
  static M andm(M a, M b) noexcept { return static_cast<M>(a & b); }
};
F6D_TARGET_END
#endif

}  // namespace f6d::filter::detail

#undef F6D_EKF_OPAQUE
