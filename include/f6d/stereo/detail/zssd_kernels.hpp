#pragma once
/// @file
/// @brief ZSSD kernels (detail, not public API): window sums, the block cost kernel, the
/// per-pixel argmin over a search range, the second-best and right-image passes of a full
/// search, and the sub-pixel finalisation. Shared by f6d::stereo::ZssdCost and
/// f6d::stereo::HierarchicalZssd.
///
/// Cost (see cost/zssd.hpp for the definition): for window radius H (size W = 2H + 1, N = W^2
/// pixels), left pixel (x, y) and disparity d,
///     C(x, y, d) = N * SSD - (SL - SR)^2 = N * sum_window ((L - mean_L) - (R - mean_R))^2,
/// with SSD = sum (L(x+i, y+j) - R(x+i-d, y+j))^2, SL = sum L, SR = sum R(x-d). Exact in int32
/// for H <= 6 (C <= N^2 255^2 < 2^31).
///
/// Block kernel: a block is kZssdBlockW consecutive columns x0 .. x0+15 and `rows` rows of one
/// image level; for every d of [dlo, dhi] it computes the costs of all block pixels with
/// running vertical window sums (one row added, one removed per step) and a horizontal box sum
/// per output vector. Lanes are columns. Every lane is computed, whether its pixel needs that
/// d or not, so the callers pad images and window-sum rows such that every read is inside
/// allocated, initialised memory (see the `Args` comments).
///
/// All integer arithmetic is exact; float arithmetic (sub-pixel) is the same sequence of IEEE
/// operations for every ISA. Hence all ISAs give bit-identical results.
///
/// Instruction sets: ZssdKernels<I> holds the kernels of Isa I (detail/zssd_kernels_isa.hpp,
/// compiled once per instruction set inside its target region, so every build has all of
/// them; see f6d/core/simd.hpp). Code that runs many kernel calls (the levels of
/// HierarchicalZssd) is itself compiled per instruction set and calls them inlined; other
/// callers pick the Isa at run time with zssdWithIsa.
///
/// Threading: stateless functions; callers pass disjoint output buffers per thread.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>

#include "f6d/core/simd.hpp"
#include "f6d/stereo/detail/zssd_simd.hpp"

namespace f6d::stereo::detail {

/// Output columns of one block (one AVX-512 vector, two AVX2 vectors).
inline constexpr int kZssdBlockW = 16;
/// Largest window radius (13 x 13 window): keeps every cost exact in int32.
inline constexpr int kZssdMaxRadius = 6;
/// Largest number of rows of one block.
inline constexpr int kZssdMaxRows = 8;
/// Cost value marking "not evaluated / outside the range" (larger than any real cost).
inline constexpr std::int32_t kZssdNoCost = std::numeric_limits<std::int32_t>::max();
/// Columns of zero padding the kernels may read to the right of a row (vector over-read).
inline constexpr int kZssdPadRight = 64;

/// Number of trailing zero bits of a non-zero value.
inline int zssdCountTrailingZeros(std::uint64_t v) noexcept {
#if defined(__GNUC__) || defined(__clang__)
  return __builtin_ctzll(v);
#else
  int n = 0;
  while ((v & 1u) == 0) {
    v >>= 1;
    ++n;
  }
  return n;
#endif
}

inline int zssdFloorDiv(int a, int b) noexcept {
  const int q = a / b;
  return (a % b != 0 && ((a < 0) != (b < 0))) ? q - 1 : q;
}
inline int zssdCeilDiv(int a, int b) noexcept {
  return -zssdFloorDiv(-a, b);
}

/// Texture measure of a window: N * sum(L^2) - sum(L)^2 = N^2 * variance (exact, >= 0).
inline std::int32_t zssdTexture(int n, std::int32_t sum, std::int32_t sumsq) noexcept {
  return static_cast<std::int32_t>(std::int64_t(n) * sumsq - std::int64_t(sum) * sum);
}

/// Arguments of ZssdKernels<I>::blockCosts.
struct ZssdBlockArgs {
  /// Left image at the block's first pixel (x0, y0). Read: rows y0 - H .. y0 + rows - 1 + H,
  /// columns x0 - H .. x0 + kZssdBlockW + H + kZssdPadRight.
  const std::uint8_t* left = nullptr;
  /// Right image at (x0, y0) (same coordinates as `left`). Read: the same rows, columns
  /// x0 - H - dhi .. x0 + kZssdBlockW + H - dlo + kZssdPadRight.
  const std::uint8_t* right = nullptr;
  std::ptrdiff_t left_stride = 0, right_stride = 0;
  /// Window sums of the left image at (x0, y0): sl[yb * sum_stride + xb], xb < 16.
  const std::int32_t* sl = nullptr;
  /// Window sums of the right image at (x0, y0): sr[yb * sum_stride + xb - d] is read for
  /// xb < 16 and d in [dlo, dhi].
  const std::int32_t* sr = nullptr;
  std::ptrdiff_t sum_stride = 0;
  int rows = 0;           ///< 1 .. kZssdMaxRows
  int dlo = 0, dhi = -1;  ///< inclusive disparity interval
  /// Costs: out[yb * out_row + (d - dlo) * out_d + xb].
  std::int32_t* out = nullptr;
  std::ptrdiff_t out_row = 0, out_d = 0;
};

/// A run [lo, hi] of consecutive disparities evaluated for a block.
struct ZssdRun {
  int lo, hi;
};

/// Per-pixel ranges of a block ([yb * 16 + xb]): the search range S = [slo, shi] in which the
/// minimum is taken, and the evaluated range E = [elo, ehi] (S widened by one where allowed,
/// for the parabola). Empty ranges have lo > hi.
struct alignas(64) ZssdBlockRanges {
  std::int32_t slo[kZssdMaxRows * kZssdBlockW];
  std::int32_t shi[kZssdMaxRows * kZssdBlockW];
  std::int32_t elo[kZssdMaxRows * kZssdBlockW];
  std::int32_t ehi[kZssdMaxRows * kZssdBlockW];
};

/// Per-pixel results of the argmin: best cost and its disparity (smallest d on ties), and the
/// costs at bestd - 1 and bestd + 1 (kZssdNoCost when outside E). best == kZssdNoCost when
/// S is empty.
struct alignas(64) ZssdBlockBest {
  std::int32_t best[kZssdMaxRows * kZssdBlockW];
  std::int32_t bestd[kZssdMaxRows * kZssdBlockW];
  std::int32_t cm[kZssdMaxRows * kZssdBlockW];
  std::int32_t cp[kZssdMaxRows * kZssdBlockW];
};

// ---------------------------------------------------------------------------------------------
// Sub-pixel refinement
// ---------------------------------------------------------------------------------------------

/// @brief Parabola vertex through (d-1, cm), (d, c), (d+1, cp) as an offset in 1/16 pixel,
/// rounded to nearest (ties to even): 8 (cm - cp) / ((cm - c) + (cp - c)). The same float
/// operations for every caller (no multiply-add, so no contraction), hence reproducible.
/// Precondition: cm >= c, cp >= c, cm + cp > 2c.
inline int zssdSubpixel16(std::int32_t c, std::int32_t cm, std::int32_t cp) noexcept {
  const float fc = static_cast<float>(c);
  const float fm = static_cast<float>(cm);
  const float fp = static_cast<float>(cp);
  const float num = (fm - fp) * 8.0f;
  const float den = (fm - fc) + (fp - fc);
  const float q = num / den;  // in [-4, 4] when c is the smallest of the three
  return static_cast<int>(std::nearbyint(q));
}

/// Denominator of zssdSubpixel16 (the curvature cm - 2c + cp, computed in float the same way).
inline float zssdCurvatureF(std::int32_t c, std::int32_t cm, std::int32_t cp) noexcept {
  const float fc = static_cast<float>(c);
  return (static_cast<float>(cm) - fc) + (static_cast<float>(cp) - fc);
}

/// Largest cost of the ZssdCost policy: 16 * 255 (RMS difference of 255 grey levels).
inline constexpr int kZssdMaxCostValue = 16 * 255;

/// An exact cost C = N * ZSSD on the ZssdCost scale: min(4080, round(sqrt(max(C, 0)) * scale)).
inline std::uint16_t zssdCostFromExact(std::int32_t c, float scale) noexcept {
  const float f = std::sqrt(static_cast<float>(c < 0 ? 0 : c)) * scale;
  const int v = static_cast<int>(std::nearbyint(f));
  return static_cast<std::uint16_t>(v < kZssdMaxCostValue ? v : kZssdMaxCostValue);
}

/// The kernels of one instruction set (explicit specialisations in detail/zssd_kernels_isa.hpp,
/// for every Isa with isaCompiled(I)).
template <Isa I>
struct ZssdKernels;

/// Tag of an instruction set known at compile time.
template <Isa I>
using IsaTag = std::integral_constant<Isa, I>;

/// @brief Calls f(IsaTag<isa>{}) for a run-time `isa` and returns its result; an Isa that is
/// not compiled in runs the scalar code (callers validate the Isa with checkedIsa first).
template <class F>
decltype(auto) zssdWithIsa(Isa isa, F&& f) {
  switch (isa) {
#if F6D_HAVE_AVX512
    case Isa::Avx512:
      return f(IsaTag<Isa::Avx512>{});
#endif
#if F6D_HAVE_AVX2
    case Isa::Avx2:
      return f(IsaTag<Isa::Avx2>{});
#endif
#if F6D_HAVE_SSE2
    case Isa::Sse2:
      return f(IsaTag<Isa::Sse2>{});
#endif
    default:
      return f(IsaTag<Isa::Scalar>{});
  }
}

}  // namespace f6d::stereo::detail

// The kernels, once per instruction set.
#define F6D_SIMD_ISA_FILE "f6d/stereo/detail/zssd_kernels_isa.hpp"
#define F6D_SIMD_ISA_SCALAR
#include "f6d/core/detail/simd_each_isa.hpp"
