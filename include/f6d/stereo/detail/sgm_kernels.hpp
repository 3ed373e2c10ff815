#pragma once
/// @file
/// @brief The inner kernels of the Semi-Global Matcher: the scalar reference here, and the
/// SIMD kernels written once over f6d/core/detail/simd_ops.hpp in detail/sgm_kernels_isa.hpp
/// and compiled for Sse2, Avx2 and Avx512 (identical results to the reference, tested).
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

#include "f6d/core/detail/simd_ops.hpp"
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

/// The SIMD kernels of one instruction set: explicit specialisations for every compiled Isa
/// other than Scalar, written once in detail/sgm_kernels_isa.hpp.
template <Isa I>
struct SgmSimd;

}  // namespace f6d::stereo::detail

#define F6D_SIMD_ISA_FILE "f6d/stereo/detail/sgm_kernels_isa.hpp"
#include "f6d/core/detail/simd_each_isa.hpp"

namespace f6d::stereo::detail {

/// Dispatch on the instruction set. kStream: s_out may be written with non-temporal stores
/// (the caller issues storeFence() before the sums are read by another thread).
template <Isa I, bool kStream, int ND, class CostT, class PathT>
inline void aggregateColumn(ColumnArgs<ND, CostT, PathT>& a) {
  if constexpr (I == Isa::Scalar)
    aggregateColumnScalar<ND, CostT, PathT>(a);
  else if constexpr (isaCompiled(I))
    SgmSimd<I>::template aggregateColumn<ND, CostT, PathT, kStream>(a);
}

/// `s_min` is the minimum over the whole span (aggregateColumn's s_min); the SIMD versions
/// use it instead of a first pass, the scalar reference ignores it.
template <Isa I>
inline WtaResult wtaColumn(const std::uint16_t* s, int n, int vb, int ve, std::uint16_t s_min) {
  if constexpr (I == Isa::Scalar) {
    (void)n;
    (void)s_min;
    return wtaColumnScalar(s, vb, ve);
  } else if constexpr (isaCompiled(I)) {
    return SgmSimd<I>::wtaColumn(s, n, vb, ve, s_min);
  } else {
    return WtaResult{-1, kInfCost, kInfCost};
  }
}

template <Isa I>
inline void wtaRightRow(const std::uint16_t* srow, const RowSpans& L, std::uint16_t* rc,
                        std::int16_t* rd) {
  if constexpr (I == Isa::Scalar)
    wtaRightRowScalar(srow, L, rc, rd);
  else if constexpr (isaCompiled(I))
    SgmSimd<I>::wtaRightRow(srow, L, rc, rd);
}

#if F6D_HAVE_AVX512
F6D_TARGET_AVX512_BEGIN
/// p2Run's body for uint8 path costs: 64 pixels per step through the 256-entry table in four
/// registers (VBMI byte permutes). Returns the number of pixels done (a multiple of 64).
inline int p2RunBytesAvx512(const std::uint8_t* a, const std::uint8_t* b, const std::uint8_t* lut,
                            std::uint8_t* out, int n) {
  using U8 = f6d::detail::LaneOps<Isa::Avx512, std::uint8_t>;
  int x = 0;
  const __m512i t0 = U8::loadu(lut), t1 = U8::loadu(lut + 64);
  const __m512i t2 = U8::loadu(lut + 128), t3 = U8::loadu(lut + 192);
  for (; x + 64 <= n; x += 64) {
    const __m512i idx = U8::absDiff(U8::loadu(a + x), U8::loadu(b + x));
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
    using U8 = f6d::detail::LaneOps<Isa::Sse2, std::uint8_t>;
    alignas(16) std::uint8_t idx[16];
    for (; x + 16 <= n; x += 16) {
      U8::store(idx, U8::absDiff(U8::loadu(a + x), U8::loadu(b + x)));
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
