#pragma once
/// @file
/// @brief The parts of HierarchicalZssd that do not depend on the instruction set (detail,
/// not public API; included at the end of f6d/stereo/hierarchical_zssd.hpp): input checks,
/// level setup and pyramids, workspaces, disparity runs, and the scalar finishing of single
/// pixels (sparse results).

#if !defined(F6D_HIERARCHICAL_ZSSD_CLASS)
#error "include f6d/stereo/hierarchical_zssd.hpp instead of detail/zssd_levels.hpp"
#endif

namespace f6d::stereo {

namespace detail {

/// Calls f(x, y) for the pixels of a w x lh level whose window of radius h does not fit
/// vertically: the rows [0, h) and [lh - h, lh).
template <class F>
inline void zssdForBorderRows(int w, int lh, int h, F&& f) {
  for (int y = 0; y < lh; ++y) {
    if (y >= h && y < lh - h) continue;
    for (int x = 0; x < w; ++x) f(x, y);
  }
}

/// The block arguments of a band of a dense level: images at the block's first pixel (x0, y0),
/// `rows` rows, window sums sl, sr of the band (column x of row yb at x + yb * sum_stride);
/// the disparities and the output are the caller's.
template <class Level>
inline ZssdBlockArgs zssdBandBlockArgs(const Level& lv, int x0, int y0, int rows,
                                       const std::int32_t* sl, const std::int32_t* sr,
                                       std::size_t sum_stride) {
  ZssdBlockArgs a;
  a.left = lv.l(x0, y0);
  a.right = lv.r(x0, y0);
  a.left_stride = lv.left.stride();
  a.right_stride = lv.right.stride();
  a.sl = sl + x0;
  a.sr = sr + x0;
  a.sum_stride = std::ptrdiff_t(sum_stride);
  a.rows = rows;
  return a;
}

/// Runs body(ws, item) for every item in [0, items) on `threads` threads (parallelForRange):
/// each thread calls setup(ws) on its workspace ws = workspace_of(t), then takes the next
/// item until none is left. Items write disjoint results, so the result does not depend on
/// which thread runs which item.
template <class WorkspaceOf, class Setup, class Body>
inline void zssdForEachItem(int items, int threads, WorkspaceOf&& workspace_of, Setup&& setup,
                            Body&& body) {
  std::atomic<int> next{0};
  parallelForRange(
      0, threads,
      [&](int t0, int t1) {
        for (int t = t0; t < t1; ++t) {
          auto& ws = workspace_of(t);
          setup(ws);
          for (int i = next++; i < items; i = next++) body(ws, i);
        }
      },
      1, threads);
}

}  // namespace detail

inline void HierarchicalZssd::checkInputs(ImageView<const std::uint8_t> left,
                                          ImageView<const std::uint8_t> right,
                                          const char* who) const {
  require(!left.empty(), who, ": left image is empty");
  require(!right.empty(), who, ": right image is empty");
  requireSameSize(left, right, who);
  const int win = params_.window;
  Size s = left.size();
  for (int l = 0; l < params_.levels; ++l) {
    require(s.width >= win && s.height >= win, who, ": a ", left.width(), "x", left.height(),
            " image is too small for ", params_.levels, " levels with a ", win, "x", win,
            " window (level ", l, " is ", s.width, "x", s.height, ")");
    s = pyrDownSize(s);
  }
  if (has_range_)
    require(range_.width() == left.width(), who, ": the disparity range has ", range_.width(),
            " columns, the images ", left.width());
  if (has_mask_)
    require(mask_size_ == left.size(), who, ": the valid mask is ", mask_size_.width, "x",
            mask_size_.height, ", the images ", left.width(), "x", left.height());
}

inline void HierarchicalZssd::setup(Size s) {
  const int nl = params_.levels;
  const int h = radius();
  if (int(levels_.size()) < nl) levels_.resize(std::size_t(nl));
  num_levels_ = nl;
  // Level 0 range (inclusive bounds).
  int dmin_all = std::numeric_limits<int>::max(), dmax_all = std::numeric_limits<int>::min();
  {
    Level& l0 = levels_[0];
    l0.lo.reserve(std::size_t(s.width));
    l0.hi.reserve(std::size_t(s.width));
    for (int x = 0; x < s.width; ++x) {
      l0.lo[std::size_t(x)] = has_range_ ? range_.dmin(x) : params_.min_disparity;
      l0.hi[std::size_t(x)] =
          has_range_ ? range_.dmax(x) - 1 : params_.min_disparity + params_.num_disparities - 1;
      dmin_all = std::min(dmin_all, l0.lo[std::size_t(x)]);
      dmax_all = std::max(dmax_all, l0.hi[std::size_t(x)]);
    }
  }
  ones_.reserve(std::size_t(s.width) + 2 * detail::kZssdBlockW);
  std::fill(ones_.data(), ones_.data() + s.width + 2 * detail::kZssdBlockW, std::uint8_t(1));
  const auto align64 = [](int v) { return (v + 63) / 64 * 64; };
  pad_l_ = align64(std::max(dmax_all, 0) + 2 * detail::kZssdBlockW + 2 * detail::kZssdMaxRadius);
  pad_r_ = align64(std::max(-dmin_all, 0) + 2 * detail::kZssdPadRight);
  Size ls = s;
  for (int l = 0; l < nl; ++l) {
    Level& lv = levels_[std::size_t(l)];
    lv.w = ls.width;
    lv.h = ls.height;
    lv.pad = pad_l_;
    const int pw = pad_l_ + lv.w + pad_r_;
    if (lv.left.width() != pw || lv.left.height() != lv.h) {
      lv.left.resize(pw, lv.h);
      lv.left.fill(0);
      lv.right.resize(pw, lv.h);
      lv.right.fill(0);
    }
    if (l > 0) {
      const Level& fine = levels_[std::size_t(l - 1)];
      lv.lo.reserve(std::size_t(lv.w));
      lv.hi.reserve(std::size_t(lv.w));
      for (int c = 0; c < lv.w; ++c) {
        int mn = std::numeric_limits<int>::max(), mx = std::numeric_limits<int>::min();
        for (int x = std::max(0, 2 * c - 1); x <= std::min(fine.w - 1, 2 * c + 1); ++x) {
          mn = std::min(mn, fine.lo[std::size_t(x)]);
          mx = std::max(mx, fine.hi[std::size_t(x)]);
        }
        lv.lo[std::size_t(c)] = detail::zssdFloorDiv(mn, 2);
        lv.hi[std::size_t(c)] = detail::zssdCeilDiv(mx, 2);
      }
      lv.disp.resize(lv.w, lv.h);
    }
    lv.dmin = std::numeric_limits<int>::max();
    lv.dmax = std::numeric_limits<int>::min();
    const std::size_t na = std::size_t(lv.w) + 2 * detail::kZssdBlockW;
    lv.alo.reserve(na);
    lv.ahi.reserve(na);
    for (std::size_t x = 0; x < na; ++x) {
      lv.alo[x] = 1;
      lv.ahi[x] = 0;
    }
    for (int x = 0; x < lv.w; ++x) {
      lv.dmin = std::min(lv.dmin, lv.lo[std::size_t(x)]);
      lv.dmax = std::max(lv.dmax, lv.hi[std::size_t(x)]);
      if (x < h || x >= lv.w - h) continue;
      lv.alo[std::size_t(x)] = std::max(lv.lo[std::size_t(x)], x + h - (lv.w - 1));
      lv.ahi[std::size_t(x)] = std::min(lv.hi[std::size_t(x)], x - h);
    }
    ls = pyrDownSize(ls);
  }
}

inline void HierarchicalZssd::buildPyramids(ImageView<const std::uint8_t> left,
                                            ImageView<const std::uint8_t> right) {
  Level& l0 = levels_[0];
  for (int y = 0; y < l0.h; ++y) {
    std::memcpy(l0.left.row(y) + pad_l_, left.row(y), std::size_t(l0.w));
    std::memcpy(l0.right.row(y) + pad_l_, right.row(y), std::size_t(l0.w));
  }
  for (int l = 1; l < num_levels_; ++l) {
    Level& f = levels_[std::size_t(l - 1)];
    Level& c = levels_[std::size_t(l)];
    pyrDown(f.left.roi(pad_l_, 0, f.w, f.h), c.left.roi(pad_l_, 0, c.w, c.h));
    pyrDown(f.right.roi(pad_l_, 0, f.w, f.h), c.right.roi(pad_l_, 0, c.w, c.h));
  }
}

inline int HierarchicalZssd::prepareThreads(int work_items) {
  const int t = std::max(1, std::min(numThreads(), work_items));
  while (int(ws_.size()) < t) ws_.push_back(std::make_unique<Workspace>());
  return t;
}

// Every band buffer a thread needs for a level of width w, reserved before the first band so
// that a thread that happens to get no band in one frame allocates nothing in the next.
inline void HierarchicalZssd::reserveBandBuffers(Workspace& ws, int w) const {
  const int h = radius();
  const std::size_t stride = std::size_t(pad_l_ + w + pad_r_);
  const std::size_t ms = nbStride(w);
  ws.sl.reserve(stride * kBandRows);
  ws.sr.reserve(stride * kBandRows);
  ws.texr.reserve(stride * kBandRows);
  ws.col.reserve(std::size_t(w + 2 * h) + 2);
  ws.colsq.reserve(std::size_t(w + 2 * h) + 2);
  ws.sl2.reserve(std::size_t(w) * kBandRows);
  ws.sr2.reserve(std::size_t(w) * kBandRows);
  ws.tex.reserve(ms * kBandRows);
  ws.hmn.reserve(ms * (kBandRows + 4));
  ws.hmx.reserve(ms * (kBandRows + 4));
  ws.mn.reserve(ms * kBandRows);
  ws.mx.reserve(ms * kBandRows);
}

// The buffers of evalRect (sparse points), for every level below the coarsest.
inline void HierarchicalZssd::reserveRectBuffers(Workspace& ws) const {
  constexpr int BW = detail::kZssdBlockW;
  const int h = radius();
  for (int l = 0; l + 1 < num_levels_; ++l) {
    const int nd = levels_[std::size_t(l)].dmax - levels_[std::size_t(l)].dmin + 1;
    const std::size_t ss = std::size_t(BW + nd + 1);
    ws.sl.reserve(ss * kMaxRect);
    ws.sr.reserve(ss * kMaxRect);
    ws.col.reserve(ss + 2 * std::size_t(h) + 64);
    ws.colsq.reserve(ss + 2 * std::size_t(h) + 64);
    ws.sl2.reserve(std::size_t(BW));
    ws.tex.reserve(std::size_t(BW) * kMaxRect);
    if (ws.cnt.capacity() < std::size_t(nd) + 2) {
      ws.cnt.reserve(std::size_t(nd) + 2);
      std::fill(ws.cnt.data(), ws.cnt.data() + nd + 2, 0);
    }
    ws.runs.reserve(std::size_t(nd) + 1);
    ws.costs.reserve(std::size_t(kMaxRect) * std::size_t(nd) * BW);
  }
}

// Runs of consecutive disparities covering the union of the ranges [elo[i], ehi[i]] (i < n;
// empty ranges have elo > ehi) of a block; [ulo, uhi] is the hull of the union. Hulls below
// kSingleRunWidth are one run; up to 64 disparities the exact runs come from a bit mask, wider
// ones from the difference array cnt (indexed d - dmin, all zero on entry and on return).
// Returns the number of runs.
inline int HierarchicalZssd::buildRuns(const std::int32_t* elo, const std::int32_t* ehi, int n,
                                       int ulo, int uhi, std::int32_t* cnt, int dmin,
                                       detail::ZssdRun* runs) {
  int nr = 0;
  // The runs only have to cover every pixel's E (costs of other disparities are computed but
  // never used), so a narrow hull is taken whole: no gaps worth skipping.
  if (uhi - ulo < kSingleRunWidth) {
    runs[0] = detail::ZssdRun{ulo, uhi};
    return 1;
  }
  if (uhi - ulo < 64) {
    std::uint64_t bits = 0;
    for (int i = 0; i < n; ++i) {
      const bool v = elo[i] <= ehi[i];
      const int a = v ? elo[i] - ulo : 0, b = v ? ehi[i] - ulo : 0;
      const std::uint64_t m = (~std::uint64_t(0) >> (63 - b)) & (~std::uint64_t(0) << a);
      bits |= v ? m : 0;
    }
    int base = ulo;
    while (bits != 0) {
      const int lo = detail::zssdCountTrailingZeros(bits);
      bits >>= lo;
      base += lo;
      const int len = (~bits == 0) ? 64 : detail::zssdCountTrailingZeros(~bits);
      runs[nr++] = detail::ZssdRun{base, base + len - 1};
      bits = len == 64 ? 0 : bits >> len;
      base += len;
    }
    return nr;
  }
  for (int i = 0; i < n; ++i)
    if (elo[i] <= ehi[i]) {
      ++cnt[elo[i] - dmin];
      --cnt[ehi[i] + 1 - dmin];
    }
  int sum = 0;
  bool in = false;
  for (int d = ulo; d <= uhi + 1; ++d) {
    sum += cnt[d - dmin];
    cnt[d - dmin] = 0;
    if (sum > 0 && !in) {
      runs[nr].lo = d;
      in = true;
    } else if (sum <= 0 && in) {
      runs[nr++].hi = d - 1;
      in = false;
    }
  }
  return nr;
}

// Finishing checks of a pixel that passed all earlier ones: local minimum inside A (else
// RangeEdge / NoMinimum), curvature, sub-pixel disparity (finishLanes, the code that the
// dense block loops run per lane).
inline ZssdStatus HierarchicalZssd::finish(const PixelOut& p, std::int16_t* d16) const noexcept {
  std::int32_t st = 0, d = 0;
  const std::int32_t si = std::int32_t(p.status);
  finishLanes(detail::IsaTag<Isa::Scalar>{}, 1, &si, &p.best, &p.bestd, &p.cm, &p.cp, &p.tex_l,
              &p.tex_r, &p.rmn, &p.rmx, finishCfg(num_levels_ > 1), &st, &d);
  *d16 = std::int16_t(d);
  return ZssdStatus(st);
}

inline PointDisparity HierarchicalZssd::toPoint(const PixelOut& p) const noexcept {
  PointDisparity r;
  r.status = finish(p, &r.disparity16);
  if (r.status != ZssdStatus::Valid) return r;
  const double n = area();
  const double k = double(p.cm) - 2.0 * double(p.best) + double(p.cp);
  r.disparity = float(r.disparity16) / float(kDisparityScale);
  r.cost = float(double(p.best) / (n * n));
  r.curvature = float(k / (n * n));
  const double s = params_.noise_sigma;
  r.variance = float(4.0 * s * s * n / k);
  return r;
}

}  // namespace f6d::stereo
