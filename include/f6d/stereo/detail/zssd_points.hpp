// No include guard: included by f6d/stereo/hierarchical_zssd.hpp once per instruction set,
// inside that instruction set's target region (f6d/core/simd.hpp), with F6D_ZSSD_ISA naming it.
/// @file
/// @brief The per-point path of HierarchicalZssd::matchPoints for one instruction set (detail,
/// not public API): a point's pixel rectangles of the finer levels (evalRect) and the chain of
/// levels of one point (matchPoint). See hierarchical_zssd.hpp.

#if !defined(F6D_ZSSD_ISA)
#error "detail/zssd_points.hpp is included by f6d/stereo/hierarchical_zssd.hpp only"
#endif

namespace f6d::stereo {

// Evaluates the pixels of rect `rc` of level l (at most kMaxRect x kMaxRect) with the ranges
// from `src` (level l + 1): writes their integer disparities to out_map (row stride kMaxRect,
// origin rc.x0, rc.y0) or, at level 0, the single pixel's result to final_out.
inline void HierarchicalZssd::evalRect(detail::IsaTag<F6D_ZSSD_ISA>, int l, const Rect& rc,
                                       const MapView& src, Workspace& ws, std::int16_t* out_map,
                                       PixelOut* final_out) {
  using K = detail::ZssdKernels<F6D_ZSSD_ISA>;
  const Level& lv = levels_[std::size_t(l)];
  const int h = radius(), w = lv.w, r = params_.search_radius, n = area();
  constexpr int BW = detail::kZssdBlockW;
  const bool finest = final_out != nullptr;
  if (out_map)
    for (int i = 0; i < kMaxRect * kMaxRect; ++i) out_map[i] = kInvalidDisparity;
  if (finest) *final_out = PixelOut{ZssdStatus::Border};
  const int xa = std::max(rc.x0, h), xe = std::min(rc.x1, w - h - 1);
  const int ya = std::max(rc.y0, h), ye = std::min(rc.y1, lv.h - h - 1);
  if (xa > xe || ya > ye) return;
  const int rows = ye - ya + 1, cols = xe - xa + 1;
  const int x0 = xa;
  const int nd = lv.dmax - lv.dmin + 1;
  // Window sums: rows of `ss` entries for both images (the right ones need 16 + uhi - ulo).
  const std::ptrdiff_t ss = BW + nd + 1;
  ws.sl.reserve(std::size_t(ss) * kMaxRect);
  ws.sr.reserve(std::size_t(ss) * kMaxRect);
  ws.col.reserve(std::size_t(ss + 2 * h));
  ws.colsq.reserve(std::size_t(ss + 2 * h));
  ws.sl2.reserve(std::size_t(BW));
  ws.tex.reserve(std::size_t(BW) * kMaxRect);
  const bool tex_on = finest && params_.texture_threshold > 0;
  const std::int32_t tex_min = rect_tex_min_;
  const FinishCfg cfg = finishCfg(true);
  const bool squares = finest && (tex_on || cfg.high_cost);
  for (int yb = 0; yb < rows; ++yb) {
    std::int32_t* sl = ws.sl.data() + yb * ss;
    std::fill(sl, sl + BW, 0);
    K::windowSums(h, lv.l(0, ya + yb), lv.left.stride(), x0, x0 + cols, sl,
                  squares ? ws.sl2.data() : nullptr, ws.col.data(), ws.colsq.data());
    if (squares)
      for (int xb = 0; xb < cols; ++xb)
        ws.tex[std::size_t(yb * BW + xb)] = detail::zssdTexture(n, sl[xb], ws.sl2[std::size_t(xb)]);
  }
  detail::ZssdBlockRanges& rg = ws.ranges;
  if (ws.cnt.capacity() < std::size_t(nd) + 2) {
    ws.cnt.reserve(std::size_t(nd) + 2);
    std::fill(ws.cnt.data(), ws.cnt.data() + nd + 2, 0);
  }
  ws.runs.reserve(std::size_t(nd) + 1);
  int ulo = std::numeric_limits<int>::max(), uhi = std::numeric_limits<int>::min();
  const int wc = src.w, hc = src.h;
  for (int yb = 0; yb < detail::kZssdMaxRows; ++yb)
    for (int xb = 0; xb < BW; ++xb) {
      const int i = yb * BW + xb;
      rg.slo[i] = rg.elo[i] = 1;
      rg.shi[i] = rg.ehi[i] = 0;
      ws.st[i] = std::uint8_t(ZssdStatus::Border);
    }
  for (int yb = 0; yb < rows; ++yb) {
    const int y = ya + yb;
    // Neighbourhoods clamped to the coarse interior, as bandNeighbourhood.
    const int r0 = std::min(std::max(detail::zssdCeilDiv(y - 2, 2), h), hc - 1 - h);
    const int r1 = std::min(std::max(detail::zssdFloorDiv(y + 2, 2), h), hc - 1 - h);
    for (int xb = 0; xb < cols; ++xb) {
      const int x = x0 + xb;
      const int i = yb * BW + xb;
      ZssdStatus st = ZssdStatus::Valid;
      int slo = 1, shi = 0;
      if (finest && maskedOut(x, y)) {
        st = ZssdStatus::Masked;
      } else {
        const int c0 = std::min(std::max(detail::zssdCeilDiv(x - 2, 2), h), wc - 1 - h);
        const int c1 = std::min(std::max(detail::zssdFloorDiv(x + 2, 2), h), wc - 1 - h);
        int mn = std::numeric_limits<int>::max(), mx = std::numeric_limits<int>::min();
        for (int rr = r0; rr <= r1; ++rr)
          for (int cc = c0; cc <= c1; ++cc) {
            const std::int16_t v = src.at(cc, rr);
            if (v == kInvalidDisparity) continue;
            mn = std::min<int>(mn, v);
            mx = std::max<int>(mx, v);
          }
        if (mn == std::numeric_limits<int>::max()) {
          st = ZssdStatus::NoPrediction;  // (no valid coarse neighbour)
        } else {
          slo = std::max(2 * mn - r, lv.alo[std::size_t(x)]);
          shi = std::min(2 * mx + r, lv.ahi[std::size_t(x)]);
          if (slo > shi)
            st = ZssdStatus::EmptyRange;
          else if (tex_on && ws.tex[std::size_t(i)] < tex_min)
            st = ZssdStatus::LowTexture;
        }
      }
      ws.st[i] = std::uint8_t(st);
      if (st == ZssdStatus::Valid) {
        rg.slo[i] = slo;
        rg.shi[i] = shi;
        rg.elo[i] = std::max(slo - 1, lv.alo[std::size_t(x)]);
        rg.ehi[i] = std::min(shi + 1, lv.ahi[std::size_t(x)]);
        ulo = std::min(ulo, rg.elo[i]);
        uhi = std::max(uhi, rg.ehi[i]);
      }
    }
  }
  if (ulo <= uhi) {
    const int nruns =
        buildRuns(rg.elo, rg.ehi, rows * BW, ulo, uhi, ws.cnt.data(), lv.dmin, ws.runs.data());
    // Right window sums of columns [x0 - uhi, x0 + 16 - ulo), zero where the window does not
    // fit (such lanes are outside every pixel's range).
    const int span = BW + uhi - ulo;
    const int ca = x0 - uhi;
    const int va = std::max(ca, h), ve = std::min(ca + span, w - h);
    for (int yb = 0; yb < rows; ++yb) {
      std::int32_t* sr = ws.sr.data() + yb * ss;
      std::fill(sr, sr + span, 0);
      if (va < ve)
        K::windowSums(h, lv.r(0, ya + yb), lv.right.stride(), va, ve, sr + (va - ca), nullptr,
                      ws.col.data(), nullptr);
    }
    ws.costs.reserve(std::size_t(rows) * std::size_t(nd) * BW);
    detail::ZssdBlockArgs a;
    a.left = lv.l(x0, ya);
    a.right = lv.r(x0, ya);
    a.left_stride = lv.left.stride();
    a.right_stride = lv.right.stride();
    a.sl = ws.sl.data();
    a.sr = ws.sr.data() + uhi;
    a.sum_stride = ss;
    a.rows = rows;
    a.out_row = std::ptrdiff_t(nd) * BW;
    a.out_d = BW;
    K::blockCostsRuns(a, ws.runs.data(), nruns, ws.costs.data(), lv.dmin, h);
    K::blockArgmin(ws.costs.data(), a.out_row, BW, lv.dmin, ws.runs.data(), nruns, rows, rg,
                   ws.best);
  }
  for (int yb = 0; yb < rows; ++yb)
    for (int xb = 0; xb < cols; ++xb) {
      const int i = yb * BW + xb;
      const ZssdStatus st = ZssdStatus(ws.st[i]);
      const int x = x0 + xb, y = ya + yb;
      if (finest) {
        if (st != ZssdStatus::Valid) {
          *final_out = PixelOut{st};
          continue;
        }
        PixelOut p{st, ws.best.best[i], ws.best.bestd[i], ws.best.cm[i], ws.best.cp[i]};
        if (squares) p.tex_l = ws.tex[std::size_t(i)];
        const int xr = x - p.bestd;
        if (cfg.high_cost) {
          std::int32_t sum = 0, sq = 0;
          for (int j = -h; j <= h; ++j) {
            const std::uint8_t* q = lv.r(xr, y + j);
            for (int k = -h; k <= h; ++k) {
              sum += q[k];
              sq += std::int32_t(q[k]) * q[k];
            }
          }
          p.tex_r = detail::zssdTexture(n, sum, sq);
        }
        if (cfg.fine_lr) {
          const Level& top = levels_[std::size_t(num_levels_ - 1)];
          const int cy = std::min(y >> cfg.lr_shift, top.h - 1);
          const int cx = std::min(std::max(xr, 0) >> cfg.lr_shift, top.w - 1);
          p.rmn = top.rmn(cx, cy);
          p.rmx = top.rmx(cx, cy);
        }
        *final_out = p;
      } else if (st == ZssdStatus::Valid) {
        out_map[(y - rc.y0) * kMaxRect + (x - rc.x0)] = std::int16_t(ws.best.bestd[i]);
      }
    }
}

// One point: levels >= dense_from have dense maps; the levels below are evaluated on the
// rectangles of pixels the point's result depends on.
inline void HierarchicalZssd::matchPoint(detail::IsaTag<F6D_ZSSD_ISA>, const Eigen::Vector2f& p,
                                         int dense_from, Workspace& ws, PointDisparity& out) {
  using Tag = detail::IsaTag<F6D_ZSSD_ISA>;
  int x = 0, y = 0;
  if (!nearestPixel(p, levels_[0].w, levels_[0].h, x, y)) {
    out = PointDisparity{};
    return;
  }
  Rect rects[8];
  rects[0] = Rect{x, x, y, y};
  for (int l = 0; l + 1 < dense_from; ++l)
    rects[l + 1] = parentRect(rects[l], levels_[std::size_t(l + 1)]);
  std::int16_t maps[8][kMaxRect * kMaxRect];
  for (int l = dense_from - 1; l >= 0; --l) {
    MapView src;
    const Level& c = levels_[std::size_t(l + 1)];
    src.w = c.w;
    src.h = c.h;
    if (l + 1 == dense_from) {
      src.data = c.disp.data();
      src.stride = c.disp.stride();
    } else {
      src.data = maps[l + 1];
      src.stride = kMaxRect;
      src.x0 = rects[l + 1].x0;
      src.y0 = rects[l + 1].y0;
    }
    if (l > 0) {
      evalRect(Tag{}, l, rects[l], src, ws, maps[l], nullptr);
    } else {
      PixelOut po{ZssdStatus::Border};
      evalRect(Tag{}, 0, rects[0], src, ws, nullptr, &po);
      out = toPoint(po);
    }
  }
}

}  // namespace f6d::stereo
