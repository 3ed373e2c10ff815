#pragma once
/// @file
/// @brief Compile-time selection of the SIMD instruction set used by the stereo kernels.
///
/// Every kernel of f6d/stereo is a template on `Isa`. `Isa::Scalar` is the portable reference
/// (plain C++ that the compiler may auto-vectorise); the others are written with intrinsics:
/// - `Isa::Sse2`: 128-bit SSE2 only (no SSSE3/SSE4.1 instructions), the x86-64 baseline, so it
///   exists in every x86-64 build, including the compiler's default target without -march
///   (`__SSE2__`, or `_M_X64` / `_M_IX86_FP >= 2` with MSVC);
/// - `Isa::Avx2` and `Isa::Avx512` exist only when the translation unit is compiled for them
///   (`__AVX2__`, `__AVX512BW__` + `__AVX512VL__`, e.g. with -march=native / -DF6D_NATIVE=ON).
/// `kBestIsa` is the widest available one: Avx512, else Avx2, else Sse2 (a default x86-64
/// build), else Scalar (other architectures). All ISAs give bit-identical results (tested), so
/// the choice only changes speed. Nothing is dispatched at run time.
///
/// Configuration macro: define F6D_STEREO_FORCE_SCALAR to make kBestIsa = Isa::Scalar (the
/// SIMD kernels stay available as explicit template arguments).
/// Threading: constants only.

#if defined(__SSE2__) || defined(_M_X64) || (defined(_M_IX86_FP) && _M_IX86_FP >= 2)
#include <emmintrin.h>
#endif
#if defined(__AVX2__) || defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace f6d::stereo {

/// Instruction sets of the stereo kernels.
enum class Isa { Scalar, Sse2, Avx2, Avx512 };

#if defined(__SSE2__) || defined(_M_X64) || (defined(_M_IX86_FP) && _M_IX86_FP >= 2)
#define F6D_STEREO_HAVE_SSE2 1
#else
#define F6D_STEREO_HAVE_SSE2 0
#endif
#if defined(__AVX2__)
#define F6D_STEREO_HAVE_AVX2 1
#else
#define F6D_STEREO_HAVE_AVX2 0
#endif
#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512VL__)
#define F6D_STEREO_HAVE_AVX512 1
#else
#define F6D_STEREO_HAVE_AVX512 0
#endif
#if defined(__AVX512VPOPCNTDQ__) && F6D_STEREO_HAVE_AVX512
#define F6D_STEREO_HAVE_AVX512_POPCNT 1
#else
#define F6D_STEREO_HAVE_AVX512_POPCNT 0
#endif

/// True when kernels for `isa` are compiled into this translation unit.
constexpr bool isaAvailable(Isa isa) {
  switch (isa) {
    case Isa::Scalar:
      return true;
    case Isa::Sse2:
      return F6D_STEREO_HAVE_SSE2 != 0;
    case Isa::Avx2:
      return F6D_STEREO_HAVE_AVX2 != 0;
    case Isa::Avx512:
      return F6D_STEREO_HAVE_AVX512 != 0;
  }
  return false;
}

/// The widest instruction set compiled in (see the file comment).
#if defined(F6D_STEREO_FORCE_SCALAR)
inline constexpr Isa kBestIsa = Isa::Scalar;
#elif F6D_STEREO_HAVE_AVX512
inline constexpr Isa kBestIsa = Isa::Avx512;
#elif F6D_STEREO_HAVE_AVX2
inline constexpr Isa kBestIsa = Isa::Avx2;
#elif F6D_STEREO_HAVE_SSE2
inline constexpr Isa kBestIsa = Isa::Sse2;
#else
inline constexpr Isa kBestIsa = Isa::Scalar;
#endif

/// Name of an instruction set ("scalar", "sse2", "avx2", "avx512").
constexpr const char* isaName(Isa isa) {
  switch (isa) {
    case Isa::Scalar:
      return "scalar";
    case Isa::Sse2:
      return "sse2";
    case Isa::Avx2:
      return "avx2";
    case Isa::Avx512:
      return "avx512";
  }
  return "?";
}

}  // namespace f6d::stereo
