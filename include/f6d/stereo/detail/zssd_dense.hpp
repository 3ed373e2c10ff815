// No include guard: included by f6d/stereo/hierarchical_zssd.hpp once per instruction set,
// inside that instruction set's target region (f6d/core/simd.hpp), with F6D_ZSSD_ISA naming it.
/// @file
/// @brief The dense levels of HierarchicalZssd for one instruction set (detail, not public
/// API): the coarsest level's full search (processFull), the finer levels' predicted search
/// (processFine) and the per-block helpers they inline (window sums of a band, coarse
/// neighbourhoods, the right-winner hull, block setup, finishing checks). See hierarchical_zssd.hpp
/// for the algorithm. All of it is compiled for the target of F6D_ZSSD_ISA, so the kernels of
/// detail/zssd_kernels.hpp inline into the band loops.

#if !defined(F6D_ZSSD_ISA)
#error "detail/zssd_dense.hpp is included by f6d/stereo/hierarchical_zssd.hpp only"
#endif

namespace f6d::stereo {

/// @brief The finishing checks and the sub-pixel vertex of n pixels (n a multiple of the
/// ISA's lanes): st_in (a ZssdStatus) passes through unless Valid; then, by priority,
/// RangeEdge if a neighbour cost is missing, NoMinimum if one is below the best,
/// LowCurvature if cm - 2c + cp (in float) is not above min_k, HighCost if
/// c > max_cost (tex_l + tex_r) (c = N ZSSD, tex = N^2 var: rho > max_cost), LeftRight if
/// bestd is outside [s rmn - tol, s rmx + tol] (rmn, rmx: the coarse right-winner hull at
/// the right pixel; +-kRightNone bounds always pass); else Valid with d16 = 16 bestd +
/// offset, offset = round-half-even(8 (cm - cp) / ((cm - c) + (cp - c))) (the parabola vertex
/// in 1/16 pixel, |offset| <= 4 for a minimum), rounded by adding and subtracting 1.5 * 2^23.
/// The same operations for every ISA (detail/zssd_simd.hpp), so the same bits.
inline void HierarchicalZssd::finishLanes(detail::IsaTag<F6D_ZSSD_ISA>, int n,
                                          const std::int32_t* st_in, const std::int32_t* best,
                                          const std::int32_t* bestd, const std::int32_t* cm,
                                          const std::int32_t* cp, const std::int32_t* tex_l,
                                          const std::int32_t* tex_r, const std::int32_t* rmn,
                                          const std::int32_t* rmx, const FinishCfg& cfg,
                                          std::int32_t* st_out, std::int32_t* d16) noexcept {
  using S = detail::ZssdSimd<F6D_ZSSD_ISA>;
  using V = typename S::V;
  using F = typename S::F;
  const V none = S::set1(detail::kZssdNoCost), zero = S::zero();
  const F f0 = S::fset1(0.0f), f1 = S::fset1(1.0f), f8 = S::fset1(8.0f);
  const F fm8 = S::fset1(-8.0f), magic = S::fset1(12582912.0f);
  const F min_k = S::fset1(cfg.min_k), max_cost = S::fset1(cfg.max_cost);
  const V scale = S::set1(1 << cfg.lr_shift), tol = S::set1(cfg.lr_tol);
  const V invalid = S::set1(kInvalidDisparity), sixteen = S::set1(kDisparityScale);
  for (int i = 0; i < n; i += S::kLanes) {
    const V vb = S::loadu(best + i), vd = S::loadu(bestd + i);
    const V vm = S::loadu(cm + i), vp = S::loadu(cp + i);
    const auto edge = S::orm(S::eq(vm, none), S::eq(vp, none));
    const auto nomin = S::orm(S::lt(vm, vb), S::lt(vp, vb));
    const F fc = S::cvtf(vb), fm = S::cvtf(vm), fp = S::cvtf(vp);
    const F den = S::fadd(S::fsub(fm, fc), S::fsub(fp, fc));
    const auto pos = S::fgt(den, f0);
    const auto flat = S::orm(S::fgt(f1, S::fselect(pos, f1, f0)), S::flt(den, min_k));
    V st = zero;
    if (cfg.fine_lr) {
      const V lo = S::sub(S::mullo(S::loadu(rmn + i), scale), tol);
      const V hi = S::add(S::mullo(S::loadu(rmx + i), scale), tol);
      st = S::select(S::orm(S::lt(vd, lo), S::gt(vd, hi)),
                     S::set1(std::int32_t(ZssdStatus::LeftRight)), st);
    }
    if (cfg.high_cost) {
      const F contrast = S::fadd(S::cvtf(S::loadu(tex_l + i)), S::cvtf(S::loadu(tex_r + i)));
      st = S::select(S::fgt(fc, S::fmul(max_cost, contrast)),
                     S::set1(std::int32_t(ZssdStatus::HighCost)), st);
    }
    st = S::select(flat, S::set1(std::int32_t(ZssdStatus::LowCurvature)), st);
    st = S::select(nomin, S::set1(std::int32_t(ZssdStatus::NoMinimum)), st);
    st = S::select(edge, S::set1(std::int32_t(ZssdStatus::RangeEdge)), st);
    const V si = S::loadu(st_in + i);
    st = S::select(S::eq(si, zero), st, si);
    const F num = S::fmul(S::fsub(fm, fp), f8);
    const F q = S::fdiv(num, S::fselect(pos, den, f1));
    const F qc = S::fmin(S::fmax(q, fm8), f8);
    const V off = S::ftrunc(S::fsub(S::fadd(qc, magic), magic));
    S::storeu(st_out + i, st);
    S::storeu(d16 + i, S::select(S::eq(st, zero), S::add(S::mullo(vd, sixteen), off), invalid));
  }
}

/// @brief The inputs of the finishing checks at the right pixel x - bestd of 16 lanes
/// (x = x0 + lane): tr = texr[x - bestd] and the coarse hull hn / hx at column
/// min(max(x - bestd, 0) >> shift, cmax). Null rows are skipped (outputs untouched).
inline void HierarchicalZssd::gatherRight(detail::IsaTag<F6D_ZSSD_ISA>, const std::int32_t* texr,
                                          const std::int32_t* hull_lo, const std::int32_t* hull_hi,
                                          int x0, int shift, int cmax, const std::int32_t* bestd,
                                          std::int32_t* tr, std::int32_t* hn,
                                          std::int32_t* hx) noexcept {
  using S = detail::ZssdSimd<F6D_ZSSD_ISA>;
  using V = typename S::V;
  constexpr int LN = S::kLanes;
  alignas(64) std::int32_t lane[LN];
  for (int i = 0; i < LN; ++i) lane[i] = i;
  const auto all = S::eq(S::zero(), S::zero());
  const V vmax = S::set1(cmax);
  for (int q = 0; q < detail::kZssdBlockW / LN; ++q) {
    const V idx = S::sub(S::add(S::set1(x0 + q * LN), S::load(lane)), S::load(bestd + q * LN));
    if (texr) S::store(tr + q * LN, S::gather(S::zero(), all, texr, idx));
    if (hull_lo) {
      const V c = S::min(S::sra(S::max(idx, S::zero()), shift), vmax);
      S::store(hn + q * LN, S::gather(S::zero(), all, hull_lo, c));
      S::store(hx + q * LN, S::gather(S::zero(), all, hull_hi, c));
    }
  }
}

/// Ranges and early statuses of one block row (16 lanes) of a finer level: S =
/// [2 mn - r, 2 mx + r] and E = S widened by one, both within A = [alo, ahi]; statuses by
/// priority Masked, NoPrediction, EmptyRange, LowTexture (lanes beyond the interior have
/// an empty A). Empty ranges are stored as lo = 1 > hi = 0; the lanes of acc_lo / acc_hi
/// (kLanes entries, aligned) accumulate the hull of the E ranges (the caller reduces them).
inline void HierarchicalZssd::blockSetupRow(detail::IsaTag<F6D_ZSSD_ISA>, const std::int32_t* mn,
                                            const std::int32_t* mx, const std::int32_t* tx,
                                            const std::int32_t* alo, const std::int32_t* ahi,
                                            const std::uint8_t* mk, int r, std::int32_t tex_min,
                                            detail::ZssdBlockRanges& rg, std::int32_t* sti, int i0,
                                            std::int32_t* acc_lo, std::int32_t* acc_hi) noexcept {
  using S = detail::ZssdSimd<F6D_ZSSD_ISA>;
  using V = typename S::V;
  constexpr int LN = S::kLanes;
  constexpr int kBig = 1 << 30;
  const V vr = S::set1(r), one = S::set1(1), zero = S::zero();
  const V vtex = S::set1(tex_min), vnone = S::set1(kNbNone);
  const V big = S::set1(kBig), nbig = S::set1(-kBig);
  V vlo = S::load(acc_lo), vhi = S::load(acc_hi);
  for (int q = 0; q < detail::kZssdBlockW / LN; ++q) {
    const int o = q * LN;
    const V m0 = S::loadu(mn + o), m1 = S::loadu(mx + o);
    const V a0 = S::loadu(alo + o), a1 = S::loadu(ahi + o);
    const V lo = S::max(S::sub(S::add(m0, m0), vr), a0);
    const V hi = S::min(S::add(S::add(m1, m1), vr), a1);
    V st = zero;
    st = S::select(S::lt(S::loadu(tx + o), vtex), S::set1(int(ZssdStatus::LowTexture)), st);
    st = S::select(S::gt(lo, hi), S::set1(int(ZssdStatus::EmptyRange)), st);
    st = S::select(S::eq(m0, vnone), S::set1(int(ZssdStatus::NoPrediction)), st);
    st = S::select(S::eq(S::loadU8(mk + o), zero), S::set1(int(ZssdStatus::Masked)), st);
    const auto ok = S::eq(st, zero);
    const V el = S::max(S::sub(lo, one), a0), eh = S::min(S::add(hi, one), a1);
    S::store(sti + i0 + o, st);
    S::store(rg.slo + i0 + o, S::select(ok, lo, one));
    S::store(rg.shi + i0 + o, S::select(ok, hi, zero));
    S::store(rg.elo + i0 + o, S::select(ok, el, one));
    S::store(rg.ehi + i0 + o, S::select(ok, eh, zero));
    vlo = S::min(vlo, S::select(ok, el, big));
    vhi = S::max(vhi, S::select(ok, eh, nbig));
  }
  S::store(acc_lo, vlo);
  S::store(acc_hi, vhi);
}

// Window sums of band rows [y0, y0 + rows) of a level, in the layout the kernels read:
// row yb at ws.sl + yb * stride + pad_l_ (column 0), stride = pad_l_ + w + pad_r_; zero where
// the window does not fit.
inline void HierarchicalZssd::bandSums(detail::IsaTag<F6D_ZSSD_ISA>, const Level& lv, int y0,
                                       int rows, Workspace& ws, bool squares,
                                       bool right_squares) const {
  using K = detail::ZssdKernels<F6D_ZSSD_ISA>;
  const int h = radius(), w = lv.w, n = area();
  const std::size_t stride = std::size_t(pad_l_ + w + pad_r_);
  const std::size_t sq = std::size_t(w);  // row stride of sl2 / sr2
  const auto zeroPads = [&](std::int32_t* row) {
    std::memset(row, 0, sizeof(std::int32_t) * std::size_t(pad_l_ + h));
    std::memset(row + pad_l_ + w - h, 0, sizeof(std::int32_t) * std::size_t(pad_r_ + h));
  };
  for (int yb = 0; yb < rows; ++yb) {
    zeroPads(ws.sl.data() + std::size_t(yb) * stride);
    zeroPads(ws.sr.data() + std::size_t(yb) * stride);
  }
  K::windowSumsBand(h, lv.l(0, y0), lv.left.stride(), rows, h, w - h, ws.sl.data() + pad_l_ + h,
                    std::ptrdiff_t(stride), squares ? ws.sl2.data() : nullptr, std::ptrdiff_t(sq),
                    ws.col.data(), ws.colsq.data());
  K::windowSumsBand(h, lv.r(0, y0), lv.right.stride(), rows, h, w - h, ws.sr.data() + pad_l_ + h,
                    std::ptrdiff_t(stride), right_squares ? ws.sr2.data() : nullptr,
                    std::ptrdiff_t(sq), ws.col.data(), ws.colsq.data());
  for (int yb = 0; yb < rows; ++yb) {
    if (squares) {
      std::int32_t* t = ws.tex.data() + std::size_t(yb) * nbStride(w);
      const std::int32_t* s = ws.sl.data() + std::size_t(yb) * stride + pad_l_;
      const std::int32_t* s2 = ws.sl2.data() + std::size_t(yb) * sq;  // s2[i]: x = h + i
      for (int x = 0; x < h; ++x) t[x] = 0;
      for (int x = w - h; x < int(nbStride(w)); ++x) t[x] = 0;
      for (int x = h; x < w - h; ++x) t[x] = detail::zssdTexture(n, s[x], s2[x - h]);
    }
    if (right_squares) {
      std::int32_t* t = ws.texr.data() + std::size_t(yb) * stride;
      zeroPads(t);
      t += pad_l_;
      const std::int32_t* s = ws.sr.data() + std::size_t(yb) * stride + pad_l_;
      const std::int32_t* s2 = ws.sr2.data() + std::size_t(yb) * sq;
      for (int x = h; x < w - h; ++x) t[x] = detail::zssdTexture(n, s[x], s2[x - h]);
    }
  }
}

// For fine rows [y0, y0 + rows) of `fine`: min and max of the valid disparities of `coarse`
// over each pixel's coarse neighbourhood (file comment, step 3); kNbNone / -kNbNone when there
// is none. Rows of ws.mn / ws.mx have nbStride(w) entries (kNbNone beyond w).
inline void HierarchicalZssd::bandNeighbourhood(detail::IsaTag<F6D_ZSSD_ISA>, const Level& fine,
                                                const Level& coarse, int y0, int rows,
                                                Workspace& ws) const {
  const int w = fine.w, wc = coarse.w, hc = coarse.h;
  const std::size_t ms = nbStride(w);
  // Coarse neighbourhoods are clamped to the coarse interior [h, size - 1 - h] (the border
  // has no disparities): a fine pixel near the image border uses the nearest interior ones.
  const int h = radius();
  const auto crow = [&](int r) { return std::min(std::max(r, h), hc - 1 - h); };
  const auto ccol = [&](int c) { return std::min(std::max(c, h), wc - 1 - h); };
  const int ra = crow(detail::zssdCeilDiv(y0 - 2, 2));
  const int rb = crow(detail::zssdFloorDiv(y0 + rows - 1 + 2, 2));
  const int nr = rb - ra + 1;
  ws.hmn.reserve(ms * std::size_t(nr));
  ws.hmx.reserve(ms * std::size_t(nr));
  ws.mn.reserve(ms * std::size_t(rows));
  ws.mx.reserve(ms * std::size_t(rows));
  ws.col.reserve(std::size_t(wc) + 2);
  ws.colsq.reserve(std::size_t(wc) + 2);
  std::int32_t* a = ws.col.data() + 1;    // coarse row, kNbNone where invalid, padded
  std::int32_t* b = ws.colsq.data() + 1;  // coarse row, -kNbNone where invalid, padded
  for (int r = ra; r <= rb; ++r) {
    const std::int16_t* c = coarse.disp.row(r);
    for (int k = 0; k < wc; ++k) {
      const bool v = c[k] != kInvalidDisparity;
      a[k] = v ? std::int32_t(c[k]) : kNbNone;
      b[k] = v ? std::int32_t(c[k]) : -kNbNone;
    }
    // Border columns take the nearest interior column's value (clamped neighbourhoods).
    for (int k = 0; k < h; ++k) {
      a[k] = a[ccol(k)];
      b[k] = b[ccol(k)];
      a[wc - 1 - k] = a[ccol(wc - 1 - k)];
      b[wc - 1 - k] = b[ccol(wc - 1 - k)];
    }
    a[-1] = a[wc] = kNbNone;
    b[-1] = b[wc] = -kNbNone;
    std::int32_t* mn = ws.hmn.data() + std::size_t(r - ra) * ms;
    std::int32_t* mx = ws.hmx.data() + std::size_t(r - ra) * ms;
    // Fine x = 2k: coarse k - 1 .. k + 1; x = 2k + 1: coarse k .. k + 1.
    for (int k = 0; k < wc; ++k) {
      const std::int32_t m2 = std::min(a[k], a[k + 1]), n2 = std::max(b[k], b[k + 1]);
      mn[2 * k] = std::min(m2, a[k - 1]);
      mx[2 * k] = std::max(n2, b[k - 1]);
      mn[2 * k + 1] = m2;
      mx[2 * k + 1] = n2;
    }
  }
  for (int yb = 0; yb < rows; ++yb) {
    const int y = y0 + yb;
    const int r0 = crow(detail::zssdCeilDiv(y - 2, 2));
    const int r1 = crow(detail::zssdFloorDiv(y + 2, 2));
    std::int32_t* mn = ws.mn.data() + std::size_t(yb) * ms;
    std::int32_t* mx = ws.mx.data() + std::size_t(yb) * ms;
    const std::int32_t* a0 = ws.hmn.data() + std::size_t(r0 - ra) * ms;
    const std::int32_t* b0 = ws.hmx.data() + std::size_t(r0 - ra) * ms;
    for (int x = 0; x < w; ++x) {
      mn[x] = a0[x];
      mx[x] = b0[x];
    }
    for (int r = r0 + 1; r <= r1; ++r) {
      const std::int32_t* ar = ws.hmn.data() + std::size_t(r - ra) * ms;
      const std::int32_t* br = ws.hmx.data() + std::size_t(r - ra) * ms;
      for (int x = 0; x < w; ++x) {
        mn[x] = std::min(mn[x], ar[x]);
        mx[x] = std::max(mx[x], br[x]);
      }
    }
    for (int x = w; x < int(ms); ++x) {
      mn[x] = kNbNone;
      mx[x] = -kNbNone;
    }
  }
}

// 3 x 3 min / max of the valid right-image winners of the coarsest level, for the finest
// level's left-right check; [-kRightNone, kRightNone] (always passes) where there is none.
inline void HierarchicalZssd::buildRightHull(detail::IsaTag<F6D_ZSSD_ISA>, Level& top) {
  const int w = top.w, h = top.h;
  top.rmn.resize(w, h);
  top.rmx.resize(w, h);
  hull_tmp_.reserve(2 * std::size_t(w) * std::size_t(h));
  std::int32_t* hn = hull_tmp_.data();
  std::int32_t* hx = hn + std::size_t(w) * std::size_t(h);
  for (int y = 0; y < h; ++y) {
    const std::int16_t* r = top.rdisp.row(y);
    std::int32_t* a = hn + std::size_t(y) * std::size_t(w);
    std::int32_t* b = hx + std::size_t(y) * std::size_t(w);
    for (int x = 0; x < w; ++x) {
      std::int32_t mn = kRightNone, mx = -kRightNone;
      for (int k = std::max(0, x - 1); k <= std::min(w - 1, x + 1); ++k) {
        if (r[k] == kInvalidDisparity) continue;
        mn = std::min<std::int32_t>(mn, r[k]);
        mx = std::max<std::int32_t>(mx, r[k]);
      }
      a[x] = mn;
      b[x] = mx;
    }
  }
  for (int y = 0; y < h; ++y) {
    std::int32_t* a = top.rmn.row(y);
    std::int32_t* b = top.rmx.row(y);
    for (int x = 0; x < w; ++x) {
      a[x] = kRightNone;
      b[x] = -kRightNone;
    }
    for (int k = std::max(0, y - 1); k <= std::min(h - 1, y + 1); ++k) {
      const std::int32_t* c = hn + std::size_t(k) * std::size_t(w);
      const std::int32_t* d = hx + std::size_t(k) * std::size_t(w);
      for (int x = 0; x < w; ++x) {
        a[x] = std::min(a[x], c[x]);
        b[x] = std::max(b[x], d[x]);
      }
    }
    // No right-image winner nearby (image borders): no evidence, the check passes.
    for (int x = 0; x < w; ++x) {
      const bool none = a[x] > b[x];
      a[x] = none ? -kRightNone : a[x];
      b[x] = none ? kRightNone : b[x];
    }
  }
}

// Coarsest level (full search). sink(x, y, PixelOut) receives every pixel when `finest`;
// otherwise the level's integer map is written.
template <class Sink>
void HierarchicalZssd::processFull(detail::IsaTag<F6D_ZSSD_ISA>, int l, bool finest, Sink& sink) {
  using Tag = detail::IsaTag<F6D_ZSSD_ISA>;
  using K = detail::ZssdKernels<F6D_ZSSD_ISA>;
  Level& lv = levels_[std::size_t(l)];
  const int h = radius(), w = lv.w;
  const int nbands = (lv.h - 2 * h + kBandRows - 1) / kBandRows;
  const int nd = lv.dmax - lv.dmin + 1;
  const int cs = (w + detail::kZssdBlockW + 15) / 16 * 16;
  const bool tex_on = finest ? params_.texture_threshold > 0 : params_.coarse_texture_threshold > 0;
  const std::int32_t tex_min =
      textureMin(finest ? params_.texture_threshold : params_.coarse_texture_threshold);
  const int uniq = params_.uniqueness_ratio;
  const bool lr = params_.lr_check;
  // The right-image winners are kept for the finest level's left-right check.
  const bool right_map = !finest && params_.fine_lr_check;
  // Single level: the finishing checks need both textures for max_cost.
  const bool high_cost = finest && params_.max_cost < 2.0f;
  const bool squares = tex_on || high_cost;
  const int nblocks = (w - 2 * h + detail::kZssdBlockW - 1) / detail::kZssdBlockW;
  const std::size_t rstride = std::size_t(pad_l_ + w + pad_r_);
  // The right-winner pass reads costs and E ranges at x = xr + d for xr in [0, w + 16) and
  // every d: slack around the band cost buffer, and E rows with fo columns before x = 0.
  const std::size_t cost_slack =
      std::size_t(std::max(0, -lv.dmin) + std::max(0, lv.dmax) + 4 * detail::kZssdBlockW);
  const std::size_t fo = std::size_t(std::max(0, -lv.dmin) + detail::kZssdBlockW);
  const std::size_t fstride = fo + std::size_t(w + std::max(0, lv.dmax) + 4 * detail::kZssdBlockW);
  if (right_map) lv.rdisp.resize(w, lv.h);
  detail::zssdForBorderRows(w, lv.h, h, [&](int x, int y) {
    if (right_map) lv.rdisp(x, y) = kInvalidDisparity;
    if (finest)
      sink.pixel(x, y, PixelOut{ZssdStatus::Border});
    else
      lv.disp(x, y) = kInvalidDisparity;
  });
  detail::zssdForEachItem(
      nbands, prepareThreads(nbands), [&](int t) -> Workspace& { return workspace(t); },
      [&](Workspace& ws) {
        reserveBandBuffers(ws, w);
        ws.costs.reserve(std::size_t(kBandRows) * std::size_t(nd) * std::size_t(cs) +
                         2 * cost_slack);
        const std::size_t bw = std::size_t(kBandRows) * std::size_t(w);
        ws.fbest.reserve(bw);
        ws.fbestd.reserve(bw);
        ws.fcm.reserve(bw);
        ws.fcp.reserve(bw);
        ws.fsec.reserve(std::max<std::size_t>(bw, kBandRows * detail::kZssdBlockW));
        ws.felo.reserve(std::size_t(kBandRows) * fstride);
        ws.fehi.reserve(std::size_t(kBandRows) * fstride);
        ws.fst.reserve(bw);
        ws.rbest.reserve(rstride);
        ws.rbestd.reserve(rstride);
        ws.bulo.reserve(std::size_t(nblocks));
        ws.buhi.reserve(std::size_t(nblocks));
      },
      [&](Workspace& ws, int band) {
        const int y0 = h + band * kBandRows;
        const int rows = std::min(kBandRows, lv.h - h - y0);
        bandSums(Tag{}, lv, y0, rows, ws, squares, high_cost);
        std::int32_t* band_costs = ws.costs.data() + cost_slack;
        const std::ptrdiff_t c_row = std::ptrdiff_t(nd) * cs;
        // E ranges of the band's pixels for the right-winner pass, empty where unset.
        std::fill(ws.felo.data(), ws.felo.data() + std::size_t(rows) * fstride, 1);
        std::fill(ws.fehi.data(), ws.fehi.data() + std::size_t(rows) * fstride, 0);
        for (int bi = 0; bi < nblocks; ++bi) {
          const int x0 = h + bi * detail::kZssdBlockW;
          int ulo = std::numeric_limits<int>::max(), uhi = std::numeric_limits<int>::min();
          detail::ZssdBlockRanges& rg = ws.ranges;
          for (int yb = 0; yb < rows; ++yb) {
            const int y = y0 + yb;
            for (int xb = 0; xb < detail::kZssdBlockW; ++xb) {
              const int x = x0 + xb;
              const int i = yb * detail::kZssdBlockW + xb;
              ZssdStatus st = ZssdStatus::Valid;
              if (x >= w - h)
                st = ZssdStatus::Border;
              else if (finest && maskedOut(x, y))
                st = ZssdStatus::Masked;
              else if (lv.alo[std::size_t(x)] > lv.ahi[std::size_t(x)])
                st = ZssdStatus::EmptyRange;
              else if (tex_on && ws.tex[std::size_t(yb) * nbStride(w) + std::size_t(x)] < tex_min)
                st = ZssdStatus::LowTexture;
              ws.st[i] = std::uint8_t(st);
              if (st == ZssdStatus::Valid) {
                rg.slo[i] = rg.elo[i] = lv.alo[std::size_t(x)];
                rg.shi[i] = rg.ehi[i] = lv.ahi[std::size_t(x)];
                ulo = std::min(ulo, rg.elo[i]);
                uhi = std::max(uhi, rg.ehi[i]);
              } else {
                rg.slo[i] = rg.elo[i] = 1;
                rg.shi[i] = rg.ehi[i] = 0;
              }
            }
          }
          ws.bulo[std::size_t(bi)] = ulo;
          ws.buhi[std::size_t(bi)] = uhi;
          if (ulo <= uhi) {
            detail::ZssdBlockArgs a = detail::zssdBandBlockArgs(
                lv, x0, y0, rows, ws.sl.data() + pad_l_, ws.sr.data() + pad_l_, rstride);
            a.dlo = ulo;
            a.dhi = uhi;
            a.out = band_costs + std::ptrdiff_t(ulo - lv.dmin) * cs + x0;
            a.out_row = c_row;
            a.out_d = cs;
            K::blockCosts(a, h);
            const detail::ZssdRun run{ulo, uhi};
            K::blockArgmin(band_costs + x0, c_row, cs, lv.dmin, &run, 1, rows, rg, ws.best);
            if (uniq > 0)
              K::blockSecond(band_costs + x0, c_row, cs, lv.dmin, ulo, uhi, rows, rg, ws.best,
                             ws.fsec.data());
          }
          // Copy the block's results into the band arrays.
          for (int yb = 0; yb < rows; ++yb) {
            for (int xb = 0; xb < detail::kZssdBlockW; ++xb) {
              const int x = x0 + xb;
              if (x >= w) break;
              const int i = yb * detail::kZssdBlockW + xb;
              const std::size_t j = std::size_t(yb) * std::size_t(w) + std::size_t(x);
              const bool ok = ws.st[i] == std::uint8_t(ZssdStatus::Valid);
              ws.fst[j] = ws.st[i];
              ws.fbest[j] = ok ? ws.best.best[i] : detail::kZssdNoCost;
              ws.fbestd[j] = ok ? ws.best.bestd[i] : 0;
              ws.fcm[j] = ok ? ws.best.cm[i] : detail::kZssdNoCost;
              ws.fcp[j] = ok ? ws.best.cp[i] : detail::kZssdNoCost;
              ws.felo[std::size_t(yb) * fstride + fo + std::size_t(x)] = rg.elo[i];
              ws.fehi[std::size_t(yb) * fstride + fo + std::size_t(x)] = rg.ehi[i];
            }
          }
          if (uniq > 0 && ulo <= uhi) {
            // Uniqueness (fsec holds this block's second-best costs, [yb * 16 + xb]).
            for (int yb = 0; yb < rows; ++yb)
              for (int xb = 0; xb < detail::kZssdBlockW; ++xb) {
                const int x = x0 + xb;
                if (x >= w) break;
                const int i = yb * detail::kZssdBlockW + xb;
                const std::size_t j = std::size_t(yb) * std::size_t(w) + std::size_t(x);
                if (ws.fst[j] != std::uint8_t(ZssdStatus::Valid)) continue;
                const std::int32_t c2 = ws.fsec[std::size_t(i)];
                if (c2 != detail::kZssdNoCost &&
                    std::int64_t(c2) * 100 < std::int64_t(ws.fbest[j]) * (100 + uniq))
                  ws.fst[j] = std::uint8_t(ZssdStatus::NotUnique);
              }
          }
        }
        // Left-right check: right winners of every row over all blocks.
        if (lr || right_map) {
          for (int yb = 0; yb < rows; ++yb) {
            std::int32_t* rb = ws.rbest.data();
            std::int32_t* rd = ws.rbestd.data();
            const std::int32_t* fl = ws.felo.data() + std::size_t(yb) * fstride + fo;
            const std::int32_t* fh = ws.fehi.data() + std::size_t(yb) * fstride + fo;
            K::rowRight(band_costs + yb * c_row, cs, lv.dmin, lv.dmin, lv.dmax, fl, fh, w, rb, rd);
            if (right_map) {
              std::int16_t* o = lv.rdisp.row(y0 + yb);
              for (int x = 0; x < w; ++x)
                o[x] = (x >= h && x < w - h && rb[x] != detail::kZssdNoCost) ? std::int16_t(rd[x])
                                                                             : kInvalidDisparity;
            }
            const int tol = params_.lr_tolerance;
            for (int x = h; x < w - h && lr; ++x) {
              const std::size_t j = std::size_t(yb) * std::size_t(w) + std::size_t(x);
              if (ws.fst[j] != std::uint8_t(ZssdStatus::Valid)) continue;
              const int d = ws.fbestd[j];
              const int dr = rd[x - d];
              if (rb[x - d] == detail::kZssdNoCost || std::abs(dr - d) > tol)
                ws.fst[j] = std::uint8_t(ZssdStatus::LeftRight);
            }
          }
        }
        // Outputs.
        for (int yb = 0; yb < rows; ++yb) {
          const int y = y0 + yb;
          for (int x = 0; x < w; ++x) {
            const std::size_t j = std::size_t(yb) * std::size_t(w) + std::size_t(x);
            const ZssdStatus st =
                (x < h || x >= w - h) ? ZssdStatus::Border : ZssdStatus(ws.fst[j]);
            if (finest) {
              if (st == ZssdStatus::Valid) {
                PixelOut p{st, ws.fbest[j], ws.fbestd[j], ws.fcm[j], ws.fcp[j]};
                if (squares) p.tex_l = ws.tex[std::size_t(yb) * nbStride(w) + std::size_t(x)];
                if (high_cost)
                  p.tex_r = ws.texr[std::size_t(yb) * rstride + std::size_t(pad_l_ + x - p.bestd)];
                sink.pixel(x, y, p);
              } else {
                sink.pixel(x, y, PixelOut{st});
              }
            } else {
              lv.disp(x, y) =
                  st == ZssdStatus::Valid ? std::int16_t(ws.fbestd[j]) : kInvalidDisparity;
            }
          }
        }
      });
}

// A finer level: ranges from the level above (l + 1), search, checks. At the finest level the
// results go to sink.row(); otherwise to the level's integer map.
template <class Sink>
void HierarchicalZssd::processFine(detail::IsaTag<F6D_ZSSD_ISA>, int l, bool finest, Sink& sink) {
  constexpr Isa I = F6D_ZSSD_ISA;
  using Tag = detail::IsaTag<I>;
  using K = detail::ZssdKernels<I>;
  Level& lv = levels_[std::size_t(l)];
  const Level& coarse = levels_[std::size_t(l + 1)];
  const int h = radius(), w = lv.w, r = params_.search_radius;
  const int nbands = (lv.h - 2 * h + kBandRows - 1) / kBandRows;
  const int nd = lv.dmax - lv.dmin + 1;
  const bool tex_on = finest && params_.texture_threshold > 0;
  const std::int32_t tex_min =
      tex_on ? textureMin(params_.texture_threshold) : std::numeric_limits<std::int32_t>::min();
  const bool mask_on = finest && has_mask_;
  const FinishCfg cfg = finishCfg(true);
  const bool squares = finest && (tex_on || cfg.high_cost);
  const bool right_squares = finest && cfg.high_cost;
  const bool fine_lr = finest && cfg.fine_lr;
  const Level& top = levels_[std::size_t(num_levels_ - 1)];
  const std::size_t rstride = std::size_t(pad_l_ + w + pad_r_);
  const std::size_t ms = nbStride(w);
  constexpr int BW = detail::kZssdBlockW;
  constexpr int kBig = 1 << 30;
  const std::ptrdiff_t c_row = std::ptrdiff_t(nd) * BW;
  // Pixels whose window does not fit into the level.
  auto border = [&](int x, int y) {
    if (finest)
      sink.pixel(x, y, PixelOut{ZssdStatus::Border});
    else
      lv.disp(x, y) = kInvalidDisparity;
  };
  detail::zssdForBorderRows(w, lv.h, h, border);
  detail::zssdForEachItem(
      nbands, prepareThreads(nbands), [&](int t) -> Workspace& { return workspace(t); },
      [&](Workspace& ws) {
        reserveBandBuffers(ws, w);
        ws.costs.reserve(std::size_t(kBandRows) * std::size_t(c_row));
        ws.cnt.reserve(std::size_t(nd) + 2);
        std::fill(ws.cnt.data(), ws.cnt.data() + nd + 2, 0);
        ws.runs.reserve(std::size_t(nd) + 1);
        ws.tex.reserve(ms * kBandRows);
        if (!tex_on) std::fill(ws.tex.data(), ws.tex.data() + ms * kBandRows, 0);
      },
      [&](Workspace& ws, int band) {
        const int y0 = h + band * kBandRows;
        const int rows = std::min(kBandRows, lv.h - h - y0);
        bandSums(Tag{}, lv, y0, rows, ws, squares, right_squares);
        bandNeighbourhood(Tag{}, lv, coarse, y0, rows, ws);
        for (int y = y0; y < y0 + rows; ++y)
          for (int x = 0; x < w; x = (x == h - 1 ? w - h : x + 1)) border(x, y);
        for (int x0 = h; x0 < w - h; x0 += BW) {
          detail::ZssdBlockRanges& rg = ws.ranges;
          std::int32_t* sti = ws.sti;
          int ulo = kBig, uhi = -kBig;
          // Per-pixel ranges and early statuses.
          constexpr int LN = detail::ZssdSimd<I>::kLanes;
          alignas(64) std::int32_t acc_lo[LN], acc_hi[LN];
          for (int i = 0; i < LN; ++i) {
            acc_lo[i] = kBig;
            acc_hi[i] = -kBig;
          }
          for (int yb = 0; yb < rows; ++yb) {
            const std::uint8_t* mk = (mask_on ? mask_.row(y0 + yb) : ones_.data()) + x0;
            blockSetupRow(Tag{}, ws.mn.data() + std::size_t(yb) * ms + x0,
                          ws.mx.data() + std::size_t(yb) * ms + x0,
                          ws.tex.data() + std::size_t(yb) * ms + x0, lv.alo.data() + x0,
                          lv.ahi.data() + x0, mk, r, tex_min, rg, sti, yb * BW, acc_lo, acc_hi);
          }
          for (int i = 0; i < LN; ++i) {
            ulo = acc_lo[i] < ulo ? acc_lo[i] : ulo;
            uhi = acc_hi[i] > uhi ? acc_hi[i] : uhi;
          }
          if (ulo <= uhi) {
            const int nruns = buildRuns(rg.elo, rg.ehi, rows * BW, ulo, uhi, ws.cnt.data(), lv.dmin,
                                        ws.runs.data());
            detail::ZssdBlockArgs a = detail::zssdBandBlockArgs(
                lv, x0, y0, rows, ws.sl.data() + pad_l_, ws.sr.data() + pad_l_, rstride);
            a.out_row = c_row;
            a.out_d = BW;
            K::blockCostsRuns(a, ws.runs.data(), nruns, ws.costs.data(), lv.dmin, h);
            K::blockArgmin(ws.costs.data(), c_row, BW, lv.dmin, ws.runs.data(), nruns, rows, rg,
                           ws.best);
          } else {
            for (int i = 0; i < rows * BW; ++i) ws.best.bestd[i] = 0;
          }
          const int n = std::min(BW, w - h - x0);
          if (finest) {
            alignas(64) std::int32_t d16[detail::kZssdMaxRows * BW];
            alignas(64) std::int32_t tl[BW], tr[BW], hn[BW], hx[BW];
            for (int yb = 0; yb < rows; ++yb) {
              const int i0 = yb * BW;
              const std::int32_t* bd = ws.best.bestd + i0;
              for (int xb = 0; xb < BW; ++xb) {
                tl[xb] = tr[xb] = 0;
                hn[xb] = -kRightNone;
                hx[xb] = kRightNone;
              }
              if (squares) {
                const std::int32_t* tx = ws.tex.data() + std::size_t(yb) * ms + x0;
                for (int xb = 0; xb < BW; ++xb) tl[xb] = tx[xb];
              }
              // Right-pixel inputs at x - bestd (bestd is 0 for lanes without a result).
              const int cy = std::min((y0 + yb) >> cfg.lr_shift, top.h - 1);
              gatherRight(Tag{},
                          right_squares
                              ? ws.texr.data() + std::size_t(yb) * rstride + std::size_t(pad_l_)
                              : nullptr,
                          fine_lr ? top.rmn.row(cy) : nullptr, fine_lr ? top.rmx.row(cy) : nullptr,
                          x0, cfg.lr_shift, top.w - 1, bd, tr, hn, hx);
              finishLanes(Tag{}, BW, sti + i0, ws.best.best + i0, bd, ws.best.cm + i0,
                          ws.best.cp + i0, tl, tr, hn, hx, cfg, sti + i0, d16 + i0);
              sink.row(y0 + yb, x0, n, d16 + i0, sti + i0);
            }
          } else {
            for (int yb = 0; yb < rows; ++yb) {
              std::int16_t* o = lv.disp.row(y0 + yb) + x0;
              const std::int32_t* st = sti + yb * BW;
              const std::int32_t* bd = ws.best.bestd + yb * BW;
              for (int xb = 0; xb < n; ++xb)
                o[xb] = st[xb] == 0 ? std::int16_t(bd[xb]) : kInvalidDisparity;
            }
          }
        }
      });
}

}  // namespace f6d::stereo
