#pragma once
/// @file
/// @brief Kernels of the Shi-Tomasi detector and the KLT tracker (detail, not public API).
///
/// TrackKernels<I> holds the kernels of Isa I (detail/track_kernels_isa.hpp, compiled once per
/// instruction set inside its target region; see f6d/core/simd.hpp). Every kernel does exact
/// integer arithmetic (the detector's final eigenvalue is a fixed sequence of IEEE float
/// operations, see TrackSimd), so all instruction sets give bit-identical results.
///
/// Detector (responseRows): 3x3 Sobel gradients of an 8-bit image, their products summed over
/// a B x B box (running column sums in a ring of B + 1 product rows), and the smaller
/// eigenvalue of the summed structure tensor, scaled to the mean tensor of gradients in grey
/// levels per pixel: lambda = ((Sxx + Syy) - sqrt((Sxx - Syy)^2 + (2 Sxy)^2)) * scale, with
/// scale = 1 / (2 * 64 * B^2). Sobel values fit 11 bits, so every sum fits int32 for B <= 31.
///
/// KLT (kltTemplate, kltResidual, kltAbsDiff): a w x w window interpolated bilinearly with
/// 14-bit weights: grey values with 5 fractional bits ((s + 2^8) >> 9), Scharr derivatives
/// in Scharr units ((s + 2^13) >> 14). Products are summed in int32 lanes and flushed into
/// int64 every few rows (each lane holds at most 64 products, each below 2^25).
/// Lanes are window columns; a window row is ceil(w / kLanes) vectors, the last one masked.
/// kltResidual and kltAbsDiff keep the pixel pairs (pairsU8) of the w + 1 rows they read in a
/// caller's buffer: with fill == false they reuse the pairs of the previous call at the same
/// integer position (iterations that stay inside one pixel cell), only the weights change.
///
/// Threading: stateless functions; callers pass disjoint outputs per thread.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "f6d/core/simd.hpp"
#include "f6d/track/detail/track_simd.hpp"

namespace f6d::track::detail {

/// Arguments of the detector's response kernel.
struct ResponseArgs {
  const std::uint8_t* img = nullptr;  ///< 8-bit input, row 0
  std::ptrdiff_t stride = 0;          ///< of img, in bytes
  int width = 0, height = 0;
  int block = 5;                   ///< box size B (odd)
  float scale = 0.f;               ///< 1 / (2 * 64 * B^2)
  std::int32_t* ring = nullptr;    ///< (B + 1) * 3 rows of row_len int32 (per thread)
  std::int32_t* col = nullptr;     ///< 3 rows of row_len int32 (per thread)
  int row_len = 0;                 ///< >= width
  float* resp = nullptr;           ///< output, row 0
  std::ptrdiff_t resp_stride = 0;  ///< in floats
  float* row_max = nullptr;  ///< when not null: row_max[y] = max of row y over [max_x0, max_x1)
  int max_x0 = 0, max_x1 = 0;
};

/// Largest KLT window side.
inline constexpr int kKltMaxWindow = 63;
/// Lanes of a template row: the window side rounded up to 16 (the widest vector).
inline constexpr int kKltMaxSpan = 64;

/// A window position at one pyramid level: pointers to the window's top-left pixel.
struct KltWindow {
  const std::uint8_t* img = nullptr;  ///< grey level of the top-left window pixel
  std::ptrdiff_t img_stride = 0;      ///< bytes
  const std::int16_t* dx = nullptr;   ///< Scharr d/dx at the same pixel (template only)
  const std::int16_t* dy = nullptr;   ///< Scharr d/dy at the same pixel (template only)
  std::ptrdiff_t d_stride = 0;        ///< int16 elements
  std::int32_t w0 = 0, w1 = 0;        ///< packed weights (lo | hi << 16) of rows y and y + 1
  int ix = 0, iy = 0;                 ///< integer position of the window centre (for callers)
};

template <Isa I>
struct TrackKernels;

}  // namespace f6d::track::detail

// One specialisation TrackKernels<I> per instruction set.
#define F6D_TRACK_ISA ::f6d::Isa::Scalar
#include "f6d/track/detail/track_kernels_isa.hpp"
#undef F6D_TRACK_ISA

#if F6D_HAVE_SSE2
#define F6D_TRACK_ISA ::f6d::Isa::Sse2
#include "f6d/track/detail/track_kernels_isa.hpp"
#undef F6D_TRACK_ISA
#endif

#if F6D_HAVE_AVX2
F6D_TARGET_AVX2_BEGIN
#define F6D_TRACK_ISA ::f6d::Isa::Avx2
#include "f6d/track/detail/track_kernels_isa.hpp"
#undef F6D_TRACK_ISA
F6D_TARGET_END
#endif

#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
#define F6D_TRACK_ISA ::f6d::Isa::Avx512
#include "f6d/track/detail/track_kernels_isa.hpp"
#undef F6D_TRACK_ISA
F6D_TARGET_END
#endif

namespace f6d::track::detail {

/// The kernels of one instruction set as function pointers (chosen once per object).
struct TrackKernelTable {
  int lanes = 1;
  void (*response)(const ResponseArgs&, int, int) = nullptr;
  void (*templ)(const KltWindow&, int, const std::int32_t*, std::int32_t*, std::int32_t*,
                std::int64_t*) = nullptr;
  void (*residual)(const KltWindow&, int, const std::int32_t*, const std::int32_t*, std::int64_t*,
                   std::int32_t*, bool) = nullptr;
  std::int64_t (*absdiff)(const KltWindow&, int, const std::int32_t*, const std::int32_t*,
                          std::int32_t*, bool) = nullptr;
};

template <Isa I>
TrackKernelTable makeTrackKernelTable() {
  using K = TrackKernels<I>;
  TrackKernelTable t;
  t.lanes = TrackSimd<I>::kLanes;
  t.response = &K::responseRows;
  t.templ = &K::kltTemplate;
  t.residual = &K::kltResidual;
  t.absdiff = &K::kltAbsDiff;
  return t;
}

/// The kernel table of `isa` (which must be usable here; see checkedIsa).
inline TrackKernelTable trackKernelTable(Isa isa) {
  switch (isa) {
#if F6D_HAVE_SSE2
    case Isa::Sse2:
      return makeTrackKernelTable<Isa::Sse2>();
#endif
#if F6D_HAVE_AVX2
    case Isa::Avx2:
      return makeTrackKernelTable<Isa::Avx2>();
#endif
#if F6D_HAVE_AVX512
    case Isa::Avx512:
      return makeTrackKernelTable<Isa::Avx512>();
#endif
    default:
      return makeTrackKernelTable<Isa::Scalar>();
  }
}

}  // namespace f6d::track::detail
