// No include guard: included by detail/zssd_kernels.hpp once per instruction set, through
// f6d/core/detail/simd_each_isa.hpp (inside that instruction set's target region), with
// F6D_SIMD_ISA naming it and F6D_SIMD_ISA_LEVEL its number (0 Scalar, 1 Sse2, 2 Avx2, 3 Avx512).
/// @file
/// @brief The ZSSD kernels of one instruction set (detail, not public API): the explicit
/// specialisation ZssdKernels<F6D_SIMD_ISA>. See detail/zssd_kernels.hpp for what they compute.
///
/// Every function is defined here, textually inside the target region, so that the SIMD
/// wrappers (detail/zssd_simd.hpp) inline into them and the plain loops (window sums) are
/// auto-vectorised for the same target.

#if !defined(F6D_SIMD_ISA) || !defined(F6D_SIMD_ISA_LEVEL)
#error "detail/zssd_kernels_isa.hpp is included by detail/zssd_kernels.hpp only"
#endif

namespace f6d::stereo::detail {

template <>
struct ZssdKernels<F6D_SIMD_ISA> {
  static constexpr Isa kIsa = F6D_SIMD_ISA;
  using S = ZssdSimd<kIsa>;
  using V = typename S::V;
  using M = typename S::M;
  static constexpr int kLanes = S::kLanes;

  // -------------------------------------------------------------------------------------------
  // Window sums
  // -------------------------------------------------------------------------------------------

  /// @brief Window sums of one image row: sum[x - x_begin] = sum_{|i|,|j| <= H} img(x + i, y + j)
  /// and (if sumsq) sumsq[x - x_begin] = sum img^2, for x in [x_begin, x_end). Every pixel read
  /// (rows y - H .. y + H, columns x_begin - H .. x_end - 1 + H) must exist (caller's
  /// precondition; padded images allow windows that cross the image border).
  /// @param row   pointer to img(0, y); rows y - H .. y + H are read at row + k * stride
  /// @param col, colsq scratch of at least x_end - x_begin + 2H entries
  template <int H>
  static void windowSumsRow(const std::uint8_t* row, std::ptrdiff_t stride, int x_begin, int x_end,
                            std::int32_t* sum, std::int32_t* sumsq, std::int32_t* col,
                            std::int32_t* colsq) noexcept {
    constexpr int W = 2 * H + 1;
    const int n = x_end - x_begin;
    if (n <= 0) return;
    const int nc = n + 2 * H;
    const std::uint8_t* base = row - H * stride + (x_begin - H);
    for (int x = 0; x < nc; ++x) col[x] = base[x];
    for (int j = 1; j < W; ++j) {
      const std::uint8_t* p = base + j * stride;
      for (int x = 0; x < nc; ++x) col[x] += p[x];
    }
    std::int32_t* s = sum;
    for (int x = 0; x < n; ++x) s[x] = col[x];
    for (int i = 1; i < W; ++i)
      for (int x = 0; x < n; ++x) s[x] += col[x + i];
    if (sumsq) {
      for (int x = 0; x < nc; ++x) colsq[x] = std::int32_t(base[x]) * base[x];
      for (int j = 1; j < W; ++j) {
        const std::uint8_t* p = base + j * stride;
        for (int x = 0; x < nc; ++x) colsq[x] += std::int32_t(p[x]) * p[x];
      }
      std::int32_t* q = sumsq;
      for (int x = 0; x < n; ++x) q[x] = colsq[x];
      for (int i = 1; i < W; ++i)
        for (int x = 0; x < n; ++x) q[x] += colsq[x + i];
    }
  }

  /// @brief windowSumsRow for `rows` consecutive rows y0 .. y0 + rows - 1 (row0 points at
  /// img(0, y0)): row r's sums go to sum + r * sum_stride (and sumsq + r * sq_stride). The
  /// vertical sums are carried from row to row (one row added, one removed), so a band costs
  /// little more than its rows' horizontal sums.
  template <int H>
  static void windowSumsRows(const std::uint8_t* row0, std::ptrdiff_t stride, int rows, int x_begin,
                             int x_end, std::int32_t* sum, std::ptrdiff_t sum_stride,
                             std::int32_t* sumsq, std::ptrdiff_t sq_stride, std::int32_t* col,
                             std::int32_t* colsq) noexcept {
    constexpr int W = 2 * H + 1;
    const int n = x_end - x_begin;
    if (n <= 0 || rows <= 0) return;
    const int nc = n + 2 * H;
    const std::uint8_t* base = row0 - H * stride + (x_begin - H);
    for (int x = 0; x < nc; ++x) col[x] = base[x];
    for (int j = 1; j < W; ++j) {
      const std::uint8_t* p = base + j * stride;
      for (int x = 0; x < nc; ++x) col[x] += p[x];
    }
    if (sumsq) {
      for (int x = 0; x < nc; ++x) colsq[x] = std::int32_t(base[x]) * base[x];
      for (int j = 1; j < W; ++j) {
        const std::uint8_t* p = base + j * stride;
        for (int x = 0; x < nc; ++x) colsq[x] += std::int32_t(p[x]) * p[x];
      }
    }
    for (int r = 0; r < rows; ++r) {
      if (r > 0) {
        const std::uint8_t* add = base + (r + 2 * H) * stride;
        const std::uint8_t* sub = base + (r - 1) * stride;
        for (int x = 0; x < nc; ++x) col[x] += std::int32_t(add[x]) - std::int32_t(sub[x]);
        if (sumsq)
          for (int x = 0; x < nc; ++x)
            colsq[x] += std::int32_t(add[x]) * add[x] - std::int32_t(sub[x]) * sub[x];
      }
      // Horizontal sums accumulated in registers (one store per output).
      std::int32_t* s = sum + r * sum_stride;
      for (int x = 0; x < n; ++x) {
        std::int32_t acc = 0;
        for (int i = 0; i < W; ++i) acc += col[x + i];
        s[x] = acc;
      }
      if (sumsq) {
        std::int32_t* q = sumsq + r * sq_stride;
        for (int x = 0; x < n; ++x) {
          std::int32_t acc = 0;
          for (int i = 0; i < W; ++i) acc += colsq[x + i];
          q[x] = acc;
        }
      }
    }
  }

  /// Calls f(std::integral_constant<int, H>{}) for a run-time window radius H in 1..6 (6 for
  /// anything else).
  template <class F>
  static void withRadius(int radius, F&& f) noexcept {
    switch (radius) {
      case 1:
        return f(std::integral_constant<int, 1>{});
      case 2:
        return f(std::integral_constant<int, 2>{});
      case 3:
        return f(std::integral_constant<int, 3>{});
      case 4:
        return f(std::integral_constant<int, 4>{});
      case 5:
        return f(std::integral_constant<int, 5>{});
      default:
        return f(std::integral_constant<int, 6>{});
    }
  }

  /// windowSumsRows with a run-time radius 1..6.
  static void windowSumsBand(int radius, const std::uint8_t* row0, std::ptrdiff_t stride, int rows,
                             int x_begin, int x_end, std::int32_t* sum, std::ptrdiff_t sum_stride,
                             std::int32_t* sumsq, std::ptrdiff_t sq_stride, std::int32_t* col,
                             std::int32_t* colsq) noexcept {
    withRadius(radius, [&](auto h) {
      windowSumsRows<decltype(h)::value>(row0, stride, rows, x_begin, x_end, sum, sum_stride, sumsq,
                                         sq_stride, col, colsq);
    });
  }

  /// windowSumsRow with a run-time radius 1..6.
  static void windowSums(int radius, const std::uint8_t* row, std::ptrdiff_t stride, int x_begin,
                         int x_end, std::int32_t* sum, std::int32_t* sumsq, std::int32_t* col,
                         std::int32_t* colsq) noexcept {
    withRadius(radius, [&](auto h) {
      windowSumsRow<decltype(h)::value>(row, stride, x_begin, x_end, sum, sumsq, col, colsq);
    });
  }

  // -------------------------------------------------------------------------------------------
  // Block cost kernel
  // -------------------------------------------------------------------------------------------

  // Lanes [q * kLanes + K, (q + 1) * kLanes + K) of the column-sum vectors col[].
  template <int K>
  static V lanesFrom(const V* col, int q) noexcept {
    constexpr int kBase = K / kLanes, kOff = K % kLanes;
    if constexpr (kOff == 0)
      return col[q + kBase];
    else
      return S::template shiftConcat<kOff>(col[q + kBase], col[q + kBase + 1]);
  }

  // Horizontal window sum: sum_{k < W} lanes shifted by k.
  template <int W, int K = 0>
  static V horizontalSum(const V* col, int q) noexcept {
    if constexpr (K == W - 1)
      return lanesFrom<K>(col, q);
    else
      return S::add(lanesFrom<K>(col, q), horizontalSum<W, K + 1>(col, q));
  }

  template <int H>
  static void blockCostsH(const ZssdBlockArgs& a) noexcept {
    constexpr int LN = kLanes;
    constexpr int W = 2 * H + 1;
    constexpr int N = W * W;
    constexpr int kCols = kZssdBlockW + 2 * H;
    constexpr int kNv = (kCols + LN - 1) / LN;
    constexpr int kNo = kZssdBlockW / LN;
    const V vn = S::set1(N);
    const std::ptrdiff_t ls = a.left_stride, rs = a.right_stride;
    const std::uint8_t* l0 = a.left - H * ls - H;
    for (int d = a.dlo; d <= a.dhi; ++d) {
      const std::uint8_t* r0 = a.right - H * rs - H - d;
      V col[kNv], sq[kNv], sq2[kNv];
      for (int v = 0; v < kNv; ++v) col[v] = S::zero();
      for (int j = 0; j < W; ++j) {
        S::template sqDiffRow<kNv>(l0 + j * ls, r0 + j * rs, sq);
        for (int v = 0; v < kNv; ++v) col[v] = S::add(col[v], sq[v]);
      }
      std::int32_t* o = a.out + (d - a.dlo) * a.out_d;
      for (int yb = 0; yb < a.rows; ++yb) {
        if (yb > 0) {
          const std::uint8_t* ln = l0 + (yb + 2 * H) * ls;
          const std::uint8_t* rn = r0 + (yb + 2 * H) * rs;
          const std::uint8_t* lo = l0 + (yb - 1) * ls;
          const std::uint8_t* ro = r0 + (yb - 1) * rs;
          S::template sqDiffRow<kNv>(ln, rn, sq);
          S::template sqDiffRow<kNv>(lo, ro, sq2);
          for (int v = 0; v < kNv; ++v) col[v] = S::add(col[v], S::sub(sq[v], sq2[v]));
        }
        const std::int32_t* slr = a.sl + yb * a.sum_stride;
        const std::int32_t* srr = a.sr + yb * a.sum_stride - d;
        std::int32_t* orow = o + yb * a.out_row;
        for (int q = 0; q < kNo; ++q) {
          const V hs = horizontalSum<W>(col, q);
          const V df = S::sub(S::loadu(slr + q * LN), S::loadu(srr + q * LN));
          S::storeu(orow + q * LN, S::sub(S::mullo(hs, vn), S::mullo(df, df)));
        }
      }
    }
  }

  /// @brief Costs of a block for d in [a.dlo, a.dhi] (see ZssdBlockArgs), window radius 1..6.
  static void blockCosts(const ZssdBlockArgs& a, int radius) noexcept {
    withRadius(radius, [&](auto h) { blockCostsH<decltype(h)::value>(a); });
  }

  /// @brief blockCosts for every d of the runs [runs[k].lo, runs[k].hi], k < num_runs: the
  /// costs of d at costs + (d - d_base) * a.out_d (a.dlo, a.dhi and a.out are set here).
  static void blockCostsRuns(ZssdBlockArgs a, const ZssdRun* runs, int num_runs,
                             std::int32_t* costs, int d_base, int radius) noexcept {
    for (int k = 0; k < num_runs; ++k) {
      a.dlo = runs[k].lo;
      a.dhi = runs[k].hi;
      a.out = costs + std::ptrdiff_t(a.dlo - d_base) * a.out_d;
      blockCosts(a, radius);
    }
  }

  // -------------------------------------------------------------------------------------------
  // Argmin over per-pixel ranges
  // -------------------------------------------------------------------------------------------

  /// @brief Argmin of the costs of a block over each pixel's S, with neighbours from E.
  /// @param costs  costs[yb * c_row + (d - d_base) * c_d + xb] for every d of the runs
  /// @param runs   disjoint, increasing runs of evaluated disparities covering every pixel's E
  static void blockArgmin(const std::int32_t* costs, std::ptrdiff_t c_row, std::ptrdiff_t c_d,
                          int d_base, const ZssdRun* runs, int num_runs, int rows,
                          const ZssdBlockRanges& r, ZssdBlockBest& b) noexcept {
    constexpr int LN = kLanes;
    constexpr int kNo = kZssdBlockW / LN;
    const V one = S::set1(1);
    const V none = S::set1(kZssdNoCost);
    alignas(64) std::int32_t lane[LN];
    for (int i = 0; i < LN; ++i) lane[i] = i;
    const V vlane = S::load(lane);
    const V vcd = S::set1(std::int32_t(c_d));
    // G independent (row, vector) chains per d keep the compare -> blend latency hidden.
    constexpr int G = kNo >= 4 ? 1 : 4 / kNo;
    for (int yb0 = 0; yb0 < rows; yb0 += G) {
      const int g = std::min(G, rows - yb0);
      V slo1[G][kNo], shi1[G][kNo], best[G][kNo], bestd[G][kNo];
      for (int k = 0; k < g; ++k)
        for (int q = 0; q < kNo; ++q) {
          const int idx = (yb0 + k) * kZssdBlockW + q * LN;
          slo1[k][q] = S::sub(S::load(r.slo + idx), one);
          shi1[k][q] = S::add(S::load(r.shi + idx), one);
          best[k][q] = none;
          bestd[k][q] = S::zero();
        }
      const std::int32_t* c0 = costs + yb0 * c_row;
      for (int k = 0; k < num_runs; ++k) {
        const std::int32_t* cd = c0 + (runs[k].lo - d_base) * c_d;
        V vd = S::set1(runs[k].lo);
        for (int d = runs[k].lo; d <= runs[k].hi; ++d, cd += c_d, vd = S::add(vd, one)) {
          for (int j = 0; j < G; ++j) {
            if (j >= g) break;
            for (int q = 0; q < kNo; ++q) {
              const V c = S::loadu(cd + j * c_row + q * LN);
              const M better = S::ltMasked(S::inRange(vd, slo1[j][q], shi1[j][q]), c, best[j][q]);
              best[j][q] = S::select(better, c, best[j][q]);
              bestd[j][q] = S::select(better, vd, bestd[j][q]);
            }
          }
        }
      }
      for (int k = 0; k < g; ++k)
        for (int q = 0; q < kNo; ++q) {
          const int idx = (yb0 + k) * kZssdBlockW + q * LN;
          const std::int32_t* cr = costs + (yb0 + k) * c_row + q * LN;
          // Neighbours d* -+ 1 where they lie in E (they were evaluated then).
          const M has = S::lt(best[k][q], none);
          const V elo1 = S::sub(S::load(r.elo + idx), one);
          const V ehi1 = S::add(S::load(r.ehi + idx), one);
          const V dm = S::sub(bestd[k][q], one), dp = S::add(bestd[k][q], one);
          const M mm = S::andm(has, S::inRange(dm, elo1, ehi1));
          const M mp = S::andm(has, S::inRange(dp, elo1, ehi1));
          const V base = S::set1(d_base);
          const V im = S::add(S::mullo(S::sub(dm, base), vcd), vlane);
          const V ip = S::add(S::mullo(S::sub(dp, base), vcd), vlane);
          S::store(b.best + idx, best[k][q]);
          S::store(b.bestd + idx, bestd[k][q]);
          S::store(b.cm + idx, S::gather(none, mm, cr, im));
          S::store(b.cp + idx, S::gather(none, mp, cr, ip));
        }
    }
  }

  /// @brief Second-best cost of a full search: min over d in E with |d - bestd| > 1 (for the
  /// uniqueness test); kZssdNoCost when there is none.
  static void blockSecond(const std::int32_t* costs, std::ptrdiff_t c_row, std::ptrdiff_t c_d,
                          int d_base, int dlo, int dhi, int rows, const ZssdBlockRanges& r,
                          const ZssdBlockBest& b, std::int32_t* second) noexcept {
    constexpr int LN = kLanes;
    constexpr int kNo = kZssdBlockW / LN;
    const V one = S::set1(1);
    const V none = S::set1(kZssdNoCost);
    for (int yb = 0; yb < rows; ++yb) {
      for (int q = 0; q < kNo; ++q) {
        const int idx = yb * kZssdBlockW + q * LN;
        const V elo1 = S::sub(S::load(r.elo + idx), one);
        const V ehi1 = S::add(S::load(r.ehi + idx), one);
        const V bd = S::load(b.bestd + idx);
        const V bm = S::sub(bd, one), bp = S::add(bd, one);
        V c2 = none;
        const std::int32_t* c0 = costs + yb * c_row + q * LN;
        V vd = S::set1(dlo);
        for (int d = dlo; d <= dhi; ++d, vd = S::add(vd, one)) {
          const V c = S::loadu(c0 + (d - d_base) * c_d);
          const M m = S::andm(S::inRange(vd, elo1, ehi1), S::orm(S::gt(vd, bp), S::lt(vd, bm)));
          c2 = S::min(c2, S::select(m, c, none));
        }
        S::store(second + idx, c2);
      }
    }
  }

  /// @brief Right-image winners of one row of a full search, for the left-right check: for
  /// every right column xr in [0, w), the smallest cost over the left pixels x = xr + d with d
  /// in that pixel's E = [elo[x], ehi[x]], and its d (the smallest on ties: d ascending, strict
  /// <); kZssdNoCost and 0 when there is none. The winners stay in registers (no store /
  /// reload).
  /// @param costs   cost of (x, d) at costs[(d - d_base) * c_d + x]; read for every x in
  ///                [dlo, w + kLanes + dhi) and d in [dlo, dhi] (garbage outside E is masked)
  /// @param elo,ehi per left column, indexed by x over the same span (empty: elo > ehi)
  /// @param rbest,rbestd at least w + kLanes entries
  static void rowRight(const std::int32_t* costs, std::ptrdiff_t c_d, int d_base, int dlo, int dhi,
                       const std::int32_t* elo, const std::int32_t* ehi, int w, std::int32_t* rbest,
                       std::int32_t* rbestd) noexcept {
    constexpr int LN = kLanes;
    const V one = S::set1(1), none = S::set1(kZssdNoCost);
    for (int xr = 0; xr < w; xr += LN) {
      V best = none, bd = S::zero(), vd = S::set1(dlo);
      const std::int32_t* c = costs + (dlo - d_base) * c_d + xr + dlo;
      for (int d = dlo; d <= dhi; ++d, c += c_d + 1, vd = S::add(vd, one)) {
        const int x = xr + d;
        const V lo1 = S::sub(S::loadu(elo + x), one), hi1 = S::add(S::loadu(ehi + x), one);
        const V cv = S::loadu(c);
        const M m = S::ltMasked(S::inRange(vd, lo1, hi1), cv, best);
        best = S::select(m, cv, best);
        bd = S::select(m, vd, bd);
      }
      S::storeu(rbest + xr, best);
      S::storeu(rbestd + xr, bd);
    }
  }

  // -------------------------------------------------------------------------------------------
  // Cost conversion (ZssdCost)
  // -------------------------------------------------------------------------------------------

  /// Converts n exact costs C to the ZssdCost scale min(4080, round(sqrt(max(C, 0)) * scale))
  /// (zssdCostFromExact) in `out`.
  static void toCost(const std::int32_t* c, int n, float scale, std::uint16_t* out) noexcept {
    int i = 0;
#if F6D_SIMD_ISA_LEVEL == 3
    {
      // maskz forms: see detail/zssd_simd.hpp (GCC 12 maybe-uninitialized false positive).
      constexpr __mmask16 all = 0xFFFF;
      const __m512 s = _mm512_set1_ps(scale);
      const __m512i mx = _mm512_set1_epi32(kZssdMaxCostValue);
      for (; i + 16 <= n; i += 16) {
        __m512i v = _mm512_maskz_max_epi32(all, _mm512_loadu_si512(c + i), _mm512_setzero_si512());
        const __m512 f =
            _mm512_mul_ps(_mm512_maskz_sqrt_ps(all, _mm512_maskz_cvtepi32_ps(all, v)), s);
        v = _mm512_maskz_min_epi32(all, _mm512_maskz_cvtps_epi32(all, f), mx);
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + i),
                            _mm512_maskz_cvtepi32_epi16(all, v));
      }
    }
#endif
#if F6D_SIMD_ISA_LEVEL == 2
    {
      const __m256 s = _mm256_set1_ps(scale);
      const __m256i mx = _mm256_set1_epi32(kZssdMaxCostValue);
      for (; i + 16 <= n; i += 16) {
        __m256i a = _mm256_max_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(c + i)),
                                     _mm256_setzero_si256());
        __m256i b =
            _mm256_max_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(c + i + 8)),
                             _mm256_setzero_si256());
        a = _mm256_min_epi32(
            _mm256_cvtps_epi32(_mm256_mul_ps(_mm256_sqrt_ps(_mm256_cvtepi32_ps(a)), s)), mx);
        b = _mm256_min_epi32(
            _mm256_cvtps_epi32(_mm256_mul_ps(_mm256_sqrt_ps(_mm256_cvtepi32_ps(b)), s)), mx);
        const __m256i p = _mm256_permute4x64_epi64(_mm256_packus_epi32(a, b), 0xD8);
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + i), p);
      }
    }
#endif
    for (; i < n; ++i) out[i] = zssdCostFromExact(c[i], scale);
  }
};

}  // namespace f6d::stereo::detail
