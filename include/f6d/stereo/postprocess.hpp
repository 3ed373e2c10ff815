#pragma once
/// @file
/// @brief Post-processing of disparity maps: left-right consistency check, speckle removal,
/// a 3x3 median that respects invalid pixels, and hole filling as in Hirschmueller 2008
/// (Section 3.4 and 4.3: occlusions filled from the background, mismatches interpolated), and
/// the iterative region voting of Mei et al. 2011 (Section 2.4) over cross supports.
///
/// All functions work on DisparityImage (1/16 pixel, kInvalidDisparity = no disparity) and
/// take a PostprocessWorkspace whose buffers are reused, so that a per-frame loop allocates
/// nothing once the largest image has been seen.
///
/// Threading: removeSpeckles can split its work over the threads of a detail::ThreadTeam
/// (identical results for any thread count); the others are sequential. Distinct workspaces
/// may be used concurrently on distinct images.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "f6d/core/error.hpp"
#include "f6d/core/memory.hpp"
#include "f6d/core/thread_team.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/cost/cross_aggregation.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d::stereo::detail {
using f6d::detail::ThreadTeam;
}  // namespace f6d::stereo::detail

namespace f6d::stereo {

/// Reusable buffers of the post-processing functions.
struct PostprocessWorkspace {
  AlignedBuffer<std::int32_t> labels;     ///< speckle region labels (w h)
  AlignedBuffer<std::int32_t> stack;      ///< speckle flood-fill stack (w h)
  AlignedBuffer<std::int32_t> sizes;      ///< speckle region sizes (w h)
  AlignedBuffer<std::int32_t> parent;     ///< speckle region union-find parents (w h)
  AlignedBuffer<std::int16_t> planes;     ///< hole filling: 4 planes of w h values
  AlignedBuffer<std::int16_t> rows;       ///< hole filling: 8 row buffers of w values
  AlignedBuffer<std::uint8_t> planes_i;   ///< hole filling: intensities of the 4 planes
  AlignedBuffer<std::uint8_t> rows_i;     ///< hole filling: intensities of the row buffers
  AlignedBuffer<std::uint8_t> hole_kind;  ///< hole filling: 0 valid, 1 mismatch, 2 occlusion
  Image<std::int16_t> tmp;                ///< median output

  /// Bytes held.
  std::size_t bytes() const noexcept {
    return labels.bytes() + stack.bytes() + sizes.bytes() + parent.bytes() + planes.bytes() +
           rows.bytes() + planes_i.bytes() + rows_i.bytes() + hole_kind.bytes() +
           std::size_t(tmp.stride() * tmp.height()) * sizeof(std::int16_t);
  }
};

/// @brief Left-right consistency check: invalidates every left pixel whose right pixel
/// x - round(d) is outside the image, has no disparity, or differs by more than `max_diff`
/// pixels (|d_left - d_right| > max_diff, in 1/16 pixel precision).
/// @param left     left disparity (modified)
/// @param right    right disparity of the same size, d_right(xr) = xl - xr
/// @param max_diff tolerance (pixels), >= 0
inline void leftRightCheck(DisparityImage& left, const DisparityImage& right, float max_diff) {
  requireSameSize(left.view(), right.view(), "leftRightCheck");
  require(max_diff >= 0, "leftRightCheck: max_diff must be >= 0, got ", max_diff);
  const int tol = int(max_diff * kDisparityScale + 0.5f);
  const int w = left.width();
  for (int y = 0; y < left.height(); ++y) {
    std::int16_t* l = left.row(y);
    const std::int16_t* r = right.row(y);
    for (int x = 0; x < w; ++x) {
      if (l[x] == kInvalidDisparity) continue;
      const int d = l[x];
      const int xr = x - (d >= 0 ? (d + kDisparityScale / 2) >> kDisparityFracBits
                                 : -((-d + kDisparityScale / 2) >> kDisparityFracBits));
      if (xr < 0 || xr >= w || r[xr] == kInvalidDisparity || std::abs(int(r[xr]) - d) > tol)
        l[x] = kInvalidDisparity;
    }
  }
}

/// @brief Speckle removal (as OpenCV's filterSpeckles): 4-connected regions of valid pixels
/// whose neighbours differ by at most `max_diff` (1/16 pixel units) are invalidated when they
/// have at most `max_size` pixels.
///
/// The image is labelled in horizontal bands, one per thread (on `threads` threads of `team`
/// when given), each region labelled by the index of its first pixel; regions that meet across
/// a band boundary are then merged with a union-find (the smaller label becomes the root), so
/// every region ends with its exact size: the result does not depend on the thread count.
inline void removeSpeckles(DisparityImage& disp, int max_size, int max_diff,
                           PostprocessWorkspace& ws, detail::ThreadTeam* team = nullptr,
                           int threads = 1) {
  require(max_size >= 0, "removeSpeckles: max_size must be >= 0, got ", max_size);
  require(max_diff >= 0, "removeSpeckles: max_diff must be >= 0, got ", max_diff);
  require(disp.width() <= 32767 && disp.height() <= 32767,
          "removeSpeckles: images up to 32767 pixels wide and high, got ", disp.width(), "x",
          disp.height());
  if (max_size == 0 || disp.empty()) return;
  const int w = disp.width(), h = disp.height();
  const std::size_t n = std::size_t(w) * std::size_t(h);
  ws.labels.reserve(n);
  ws.stack.reserve(n);
  ws.sizes.reserve(n);
  ws.parent.reserve(n);
  std::int32_t* labels = ws.labels.data();  // region label = index of its first pixel
  std::int32_t* stack = ws.stack.data();
  std::int32_t* sizes = ws.sizes.data();    // at a label: the region's size (summed at roots)
  std::int32_t* parent = ws.parent.data();  // at a label: union-find parent
  const std::int16_t inv = kInvalidDisparity;
  const int bands = team ? std::clamp(threads, 1, std::max(1, h / 2)) : 1;
  auto bandBegin = [&](int b) { return int(std::int64_t(h) * b / bands); };
  auto label = [&](int band) {
    const int y0 = bandBegin(band), y1 = bandBegin(band + 1);
    std::int32_t* st = stack + std::size_t(y0) * std::size_t(w);  // disjoint stack parts
    std::fill(labels + std::size_t(y0) * std::size_t(w), labels + std::size_t(y1) * std::size_t(w),
              -1);
    for (int y = y0; y < y1; ++y) {
      const std::int16_t* row = disp.row(y);
      for (int x = 0; x < w; ++x) {
        const std::int32_t i = y * w + x;
        if (row[x] == inv || labels[i] >= 0) continue;
        labels[i] = i;
        parent[i] = i;
        std::size_t top = 0;
        st[top++] = (y << 16) | x;
        std::int32_t count = 0;
        while (top > 0) {
          // Stack entries are packed (y << 16 | x): no division per pixel.
          const std::int32_t p = st[--top];
          ++count;
          const int px = p & 0xFFFF, py = p >> 16;
          const std::int16_t* rp = disp.row(py);
          const int dp = rp[px];
          std::int32_t* lp = labels + std::size_t(py) * std::size_t(w);
          auto visit = [&](const std::int16_t* rq, std::int32_t* lq, int qx, int qy) {
            if (lq[qx] >= 0) return;
            const int dq = rq[qx];
            if (dq == inv || std::abs(dq - dp) > max_diff) return;
            lq[qx] = i;
            st[top++] = (qy << 16) | qx;
          };
          if (px > 0) visit(rp, lp, px - 1, py);
          if (px + 1 < w) visit(rp, lp, px + 1, py);
          if (py > y0) visit(disp.row(py - 1), lp - w, px, py - 1);
          if (py + 1 < y1) visit(disp.row(py + 1), lp + w, px, py + 1);
        }
        sizes[i] = count;
      }
    }
  };
  if (bands > 1)
    team->runEach(bands, label);
  else
    label(0);
  // Merge the regions that touch across band boundaries (sizes summed at the roots).
  auto find = [parent](std::int32_t a) {
    while (parent[a] != a) a = parent[a];
    return a;
  };
  for (int band = 1; band < bands; ++band) {
    const int hm = bandBegin(band);
    const std::int16_t* r0 = disp.row(hm - 1);
    const std::int16_t* r1 = disp.row(hm);
    for (int x = 0; x < w; ++x) {
      if (r0[x] == inv || r1[x] == inv || std::abs(int(r0[x]) - int(r1[x])) > max_diff) continue;
      const std::int32_t a = find(labels[std::size_t(hm - 1) * std::size_t(w) + std::size_t(x)]);
      const std::int32_t b = find(labels[std::size_t(hm) * std::size_t(w) + std::size_t(x)]);
      if (a == b) continue;
      const std::int32_t root = std::min(a, b), child = std::max(a, b);
      parent[child] = root;
      sizes[root] += sizes[child];
    }
  }
  // Invalidate the small regions.
  auto mark = [&](int band) {
    const int y0 = bandBegin(band), y1 = bandBegin(band + 1);
    for (int y = y0; y < y1; ++y) {
      std::int16_t* row = disp.row(y);
      const std::int32_t* lab = labels + std::size_t(y) * std::size_t(w);
      for (int x = 0; x < w; ++x)
        if (row[x] != inv && sizes[find(lab[x])] <= max_size) row[x] = inv;
    }
  };
  if (bands > 1)
    team->runEach(bands, mark);
  else
    mark(0);
}

namespace detail {
inline void sortNetworkPair(std::int16_t& a, std::int16_t& b) {
  const std::int16_t lo = std::min(a, b), hi = std::max(a, b);
  a = lo;
  b = hi;
}
/// Median of 9 values (19 compare-exchanges; Paeth / Devillard).
inline std::int16_t median9(std::int16_t p0, std::int16_t p1, std::int16_t p2, std::int16_t p3,
                            std::int16_t p4, std::int16_t p5, std::int16_t p6, std::int16_t p7,
                            std::int16_t p8) {
  sortNetworkPair(p1, p2);
  sortNetworkPair(p4, p5);
  sortNetworkPair(p7, p8);
  sortNetworkPair(p0, p1);
  sortNetworkPair(p3, p4);
  sortNetworkPair(p6, p7);
  sortNetworkPair(p1, p2);
  sortNetworkPair(p4, p5);
  sortNetworkPair(p7, p8);
  p3 = std::max(p0, p3);
  p5 = std::min(p5, p8);
  sortNetworkPair(p4, p7);
  p6 = std::max(p3, p6);
  p4 = std::max(p1, p4);
  p2 = std::min(p2, p5);
  p4 = std::min(p4, p7);
  sortNetworkPair(p4, p2);
  p4 = std::max(p6, p4);
  return std::min(p4, p2);
}
/// @brief The lower median of the valid ones of 9 values (kInvalidDisparity: missing, the
/// smallest int16): all 9 sorted (Batcher's odd-even merge network, 28 compare-exchanges,
/// checked on every 0-1 input), the m missing ones first, so the lower median of the 9 - m
/// valid ones is at index (8 + m) / 2. Branch-free: the compiler vectorises a loop over it.
/// Returns kInvalidDisparity when all are missing.
#if defined(__GNUC__)
__attribute__((always_inline))
#endif
inline std::int16_t
validMedian9(std::int16_t p0, std::int16_t p1, std::int16_t p2, std::int16_t p3, std::int16_t p4,
             std::int16_t p5, std::int16_t p6, std::int16_t p7, std::int16_t p8) {
  const auto missing = [](std::int16_t v) { return std::int16_t(v == kInvalidDisparity); };
  const std::int16_t m =
      std::int16_t(missing(p0) + missing(p1) + missing(p2) + missing(p3) + missing(p4) +
                   missing(p5) + missing(p6) + missing(p7) + missing(p8));
  sortNetworkPair(p0, p1);
  sortNetworkPair(p2, p3);
  sortNetworkPair(p4, p5);
  sortNetworkPair(p6, p7);
  sortNetworkPair(p0, p2);
  sortNetworkPair(p1, p3);
  sortNetworkPair(p4, p6);
  sortNetworkPair(p5, p7);
  sortNetworkPair(p1, p2);
  sortNetworkPair(p5, p6);
  sortNetworkPair(p0, p4);
  sortNetworkPair(p1, p5);
  sortNetworkPair(p2, p6);
  sortNetworkPair(p3, p7);
  sortNetworkPair(p2, p4);
  sortNetworkPair(p3, p5);
  sortNetworkPair(p1, p2);
  sortNetworkPair(p3, p4);
  sortNetworkPair(p5, p6);
  sortNetworkPair(p0, p8);
  sortNetworkPair(p4, p8);
  sortNetworkPair(p2, p4);
  sortNetworkPair(p3, p5);
  sortNetworkPair(p6, p8);
  sortNetworkPair(p1, p2);
  sortNetworkPair(p3, p4);
  sortNetworkPair(p5, p6);
  sortNetworkPair(p7, p8);
  // Selects as masks (no branches): r = p[(8 + m) / 2].
  const auto pick = [](std::int16_t r, std::int16_t v, bool take) {
    const std::int16_t mask = std::int16_t(-std::int16_t(take));
    return std::int16_t((v & mask) | (r & ~mask));
  };
  std::int16_t r = p4;
  r = pick(r, p5, m >= 2);
  r = pick(r, p6, m >= 4);
  r = pick(r, p7, m >= 6);
  r = pick(r, p8, m >= 8);
  return r;
}
}  // namespace detail

/// @brief 3x3 median of the valid pixels: an invalid pixel stays invalid; a valid pixel gets
/// the median of the valid pixels of its 3x3 neighbourhood inside the image (the lower median
/// when their number is even).
inline void medianFilter3x3(DisparityImage& disp, PostprocessWorkspace& ws) {
  const int w = disp.width(), h = disp.height();
  if (w == 0 || h == 0) return;
  ws.tmp.resize(w, h);
  constexpr std::int16_t inv = kInvalidDisparity;
  // A pixel at the image border: the window's pixels outside the image are missing.
  auto border = [&](int x, int y) {
    std::int16_t v[9];
    int i = 0;
    for (int dy = -1; dy <= 1; ++dy) {
      const int yy = y + dy;
      const bool row_in = yy >= 0 && yy < h;
      const std::int16_t* r = disp.row(row_in ? yy : y);
      for (int dx = -1; dx <= 1; ++dx, ++i) {
        const int xx = x + dx;
        v[i] = row_in && xx >= 0 && xx < w ? r[xx] : inv;
      }
    }
    return detail::validMedian9(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8]);
  };
  for (int y = 0; y < h; ++y) {
    const std::int16_t* r1 = disp.row(y);
    std::int16_t* o = ws.tmp.row(y);
    if (y == 0 || y + 1 == h || w < 3) {
      for (int x = 0; x < w; ++x) o[x] = r1[x] == inv ? inv : border(x, y);
      continue;
    }
    const std::int16_t* r0 = disp.row(y - 1);
    const std::int16_t* r2 = disp.row(y + 1);
    o[0] = r1[0] == inv ? inv : border(0, y);
    for (int x = 1; x + 1 < w; ++x) {
      const std::int16_t m = detail::validMedian9(r0[x - 1], r0[x], r0[x + 1], r1[x - 1], r1[x],
                                                  r1[x + 1], r2[x - 1], r2[x], r2[x + 1]);
      o[x] = r1[x] == inv ? inv : m;  // (m is inv too when all are missing)
    }
    o[w - 1] = r1[w - 1] == inv ? inv : border(w - 1, y);
  }
  disp.view().copyFrom(ws.tmp.view());
}

/// How hole filling chooses the disparity of a mismatch.
enum class MismatchFill {
  kMedian,           ///< the median of the 8 directional candidates (Hirschmueller 2008)
  kSimilarIntensity  ///< the median of the candidates whose guide intensity is nearest p's
};

/// How hole filling treats the pixels without disparity.
struct HoleFillParams {
  /// Tolerance (pixels) of the consistency test that separates mismatches from occlusions:
  /// a hole at x is a mismatch when a right pixel xr maps to |xr + d_right(xr) - x| <=
  /// lr_tolerance. 0 (exact, the default) keeps the occluded pixels next to a foreground edge
  /// occlusions.
  int lr_tolerance = 0;
  /// kSimilarIntensity (Mei et al. 2011, Section 2.4, "proper interpolation", made robust):
  /// of the 8 candidates, those whose guide intensity differs from p's by at most
  /// intensity_tolerance more than the closest one's are kept and their median taken, so that
  /// a hole next to a depth edge takes the surface it looks like. Needs the guide image.
  MismatchFill mismatch = MismatchFill::kMedian;
  int intensity_tolerance = 8;  ///< grey levels, 0..255

  /// Throws InvalidArgument naming the offending parameter.
  void validate() const {
    require(lr_tolerance >= 0, "HoleFillParams: lr_tolerance must be >= 0, got ", lr_tolerance);
    require(intensity_tolerance >= 0 && intensity_tolerance <= 255,
            "HoleFillParams: intensity_tolerance must be in [0, 255], got ", intensity_tolerance);
  }
};

/// @brief Fills every pixel without disparity (Hirschmueller 2008, Section 4.3).
///
/// Each hole is first classified. With a right disparity map: a hole p is a mismatch when some
/// disparity d gives a consistent pair (|d_right(x - d) - d| <= lr_tolerance), an occlusion
/// otherwise. Without one: a hole is an occlusion when the nearest valid disparity to its right
/// on the row exceeds the one to its left by more than lr_tolerance (the left image sees
/// background there that the right image does not), a mismatch otherwise. Then the nearest
/// valid disparities along 8 directions are collected; an occlusion takes the second lowest
/// (the background, robust to one outlier), a mismatch the median (or, with
/// MismatchFill::kSimilarIntensity, the median of the candidates that look like p in `guide`).
/// Pixels with no valid disparity in any direction stay invalid.
/// @param disp  left disparity map, filled in place
/// @param right right disparity map of the same size, or nullptr
/// @param guide the left image (same size), needed by MismatchFill::kSimilarIntensity only
/// Throws InvalidArgument for bad parameters, sizes, or a missing guide.
inline void fillHoles(DisparityImage& disp, const DisparityImage* right, const HoleFillParams& p,
                      PostprocessWorkspace& ws, ImageView<const std::uint8_t> guide = {}) {
  p.validate();
  if (right) requireSameSize(disp.view(), right->view(), "fillHoles");
  const bool similar = p.mismatch == MismatchFill::kSimilarIntensity;
  if (similar) {
    require(!guide.empty(), "fillHoles: MismatchFill::kSimilarIntensity needs the guide image");
    require(guide.width() == disp.width() && guide.height() == disp.height(),
            "fillHoles: the guide image is ", guide.width(), "x", guide.height(),
            ", the disparity ", disp.width(), "x", disp.height());
  }
  const int w = disp.width(), h = disp.height();
  if (w == 0 || h == 0) return;
  const std::size_t n = std::size_t(w) * std::size_t(h);
  const std::int16_t inv = kInvalidDisparity;
  ws.hole_kind.reserve(n);
  ws.planes.reserve(4 * n);
  ws.rows.reserve(8 * std::size_t(w));
  if (similar) {
    ws.planes_i.reserve(4 * n);
    ws.rows_i.reserve(8 * std::size_t(w));
  }
  std::uint8_t* kind = ws.hole_kind.data();

  // 1. Classification.
  std::size_t holes = 0;
  for (int y = 0; y < h; ++y) {
    const std::int16_t* d = disp.row(y);
    std::uint8_t* k = kind + std::size_t(y) * std::size_t(w);
    for (int x = 0; x < w; ++x) k[x] = d[x] == inv ? 2 : 0;
    if (right) {
      // A left column x is "consistent" when a right pixel xr maps onto x +- tolerance.
      const std::int16_t* r = right->row(y);
      for (int xr = 0; xr < w; ++xr) {
        if (r[xr] == inv) continue;
        const int xl = xr + ((r[xr] + kDisparityScale / 2) >> kDisparityFracBits);
        for (int t = -p.lr_tolerance; t <= p.lr_tolerance; ++t) {
          const int xx = xl + t;
          if (xx >= 0 && xx < w && k[xx] == 2) k[xx] = 1;
        }
      }
    } else {
      int x = 0;
      while (x < w) {
        if (d[x] != inv) {
          ++x;
          continue;
        }
        int e = x;
        while (e < w && d[e] == inv) ++e;
        const int dl = x > 0 ? d[x - 1] : inv;
        const int dr = e < w ? d[e] : inv;
        const bool occl = dl != inv && dr != inv && dr - dl > p.lr_tolerance * kDisparityScale;
        if (!occl)
          for (int i = x; i < e; ++i) k[i] = 1;
        x = e;
      }
    }
    for (int x = 0; x < w; ++x) holes += k[x] != 0;
  }
  if (holes == 0) return;

  // 2. Nearest valid disparity along 8 directions. Forward sweep: from the left, up-left, up,
  //    up-right (stored in 4 planes for the holes); backward sweep: from the right,
  //    down-right, down, down-left, combined with the stored four.
  //    With kSimilarIntensity the guide intensity of each candidate travels with it.
  std::int16_t* planes = ws.planes.data();
  std::uint8_t* planes_i = similar ? ws.planes_i.data() : nullptr;
  std::int16_t* rb = ws.rows.data();
  std::uint8_t* ib = similar ? ws.rows_i.data() : nullptr;
  std::int16_t* prev[3] = {rb, rb + w, rb + 2 * w};  // UL, U, UR of the previous row
  std::int16_t* cur[3] = {rb + 3 * w, rb + 4 * w, rb + 5 * w};
  std::uint8_t* prev_i[3] = {ib, ib + w, ib + 2 * w};
  std::uint8_t* cur_i[3] = {ib + 3 * w, ib + 4 * w, ib + 5 * w};
  auto swapRows = [&] {
    for (int i = 0; i < 3; ++i) {
      std::swap(prev[i], cur[i]);
      std::swap(prev_i[i], cur_i[i]);
    }
  };
  auto clearRows = [&] {
    for (int i = 0; i < 3; ++i) {
      std::fill(prev[i], prev[i] + w, inv);
      if (similar) std::fill(prev_i[i], prev_i[i] + w, std::uint8_t(0));
    }
  };
  clearRows();
  for (int y = 0; y < h; ++y) {
    const std::int16_t* d = disp.row(y);
    const std::uint8_t* g = similar ? guide.row(y) : nullptr;
    const std::uint8_t* k = kind + std::size_t(y) * std::size_t(w);
    std::int16_t left = inv;
    std::uint8_t left_i = 0;
    for (int x = 0; x < w; ++x) {
      if (d[x] != inv) {
        left = d[x];
        cur[0][x] = cur[1][x] = cur[2][x] = d[x];
        if (similar) left_i = cur_i[0][x] = cur_i[1][x] = cur_i[2][x] = g[x];
        continue;
      }
      cur[0][x] = x > 0 ? prev[0][x - 1] : inv;
      cur[1][x] = prev[1][x];
      cur[2][x] = x + 1 < w ? prev[2][x + 1] : inv;
      if (similar) {
        cur_i[0][x] = x > 0 ? prev_i[0][x - 1] : 0;
        cur_i[1][x] = prev_i[1][x];
        cur_i[2][x] = x + 1 < w ? prev_i[2][x + 1] : 0;
      }
      if (k[x]) {
        const std::size_t i = std::size_t(y) * std::size_t(w) + std::size_t(x);
        planes[i] = left;
        planes[n + i] = cur[0][x];
        planes[2 * n + i] = cur[1][x];
        planes[3 * n + i] = cur[2][x];
        if (similar) {
          planes_i[i] = left_i;
          planes_i[n + i] = cur_i[0][x];
          planes_i[2 * n + i] = cur_i[1][x];
          planes_i[3 * n + i] = cur_i[2][x];
        }
      }
    }
    swapRows();
  }
  clearRows();
  // Backward: prev[0] = from down-right, prev[1] = from down, prev[2] = from down-left.
  for (int y = h - 1; y >= 0; --y) {
    std::int16_t* d = disp.row(y);
    const std::uint8_t* g = similar ? guide.row(y) : nullptr;
    const std::uint8_t* k = kind + std::size_t(y) * std::size_t(w);
    std::int16_t rightv = inv;
    std::uint8_t right_i = 0;
    // Filled values must not propagate: keep the original row in the row buffers.
    for (int x = w - 1; x >= 0; --x) {
      const std::int16_t orig = k[x] ? inv : d[x];
      if (orig != inv) {
        rightv = orig;
        cur[0][x] = cur[1][x] = cur[2][x] = orig;
        if (similar) right_i = cur_i[0][x] = cur_i[1][x] = cur_i[2][x] = g[x];
        continue;
      }
      cur[0][x] = x + 1 < w ? prev[0][x + 1] : inv;
      cur[1][x] = prev[1][x];
      cur[2][x] = x > 0 ? prev[2][x - 1] : inv;
      if (similar) {
        cur_i[0][x] = x + 1 < w ? prev_i[0][x + 1] : 0;
        cur_i[1][x] = prev_i[1][x];
        cur_i[2][x] = x > 0 ? prev_i[2][x - 1] : 0;
      }
      if (!k[x]) continue;
      const std::size_t i = std::size_t(y) * std::size_t(w) + std::size_t(x);
      std::int16_t v[8];
      int m = 0;
      const std::int16_t cand[8] = {planes[i], planes[n + i], planes[2 * n + i], planes[3 * n + i],
                                    rightv,    cur[0][x],     cur[1][x],         cur[2][x]};
      if (similar && k[x] == 1) {
        const std::uint8_t cand_i[8] = {planes_i[i],         planes_i[n + i], planes_i[2 * n + i],
                                        planes_i[3 * n + i], right_i,         cur_i[0][x],
                                        cur_i[1][x],         cur_i[2][x]};
        int diff[8], best = 256;
        for (int c = 0; c < 8; ++c) {
          diff[c] = std::abs(int(cand_i[c]) - int(g[x]));
          if (cand[c] != inv) best = std::min(best, diff[c]);
        }
        for (int c = 0; c < 8; ++c)
          if (cand[c] != inv && diff[c] <= best + p.intensity_tolerance) v[m++] = cand[c];
      } else {
        for (std::int16_t c : cand)
          if (c != inv) v[m++] = c;
      }
      if (m == 0) continue;
      std::sort(v, v + m);
      d[x] = k[x] == 2 ? v[m >= 2 ? 1 : 0] : v[(m - 1) / 2];
    }
    swapRows();
  }
}

/// Parameters of regionVoting (Mei et al. 2011, Section 2.4, "iterative region voting").
struct RegionVotingParams {
  int min_votes = 20;  ///< tau_S: a pixel is filled only when more valid pixels vote, >= 0
  int min_share = 40;  ///< tau_H (percent): the mode must hold more of the votes, 0..99
  int iterations = 5;  ///< rounds (pixels filled in one round vote in the next), 0..16

  /// Throws InvalidArgument naming the offending parameter.
  void validate() const {
    require(min_votes >= 0, "RegionVotingParams: min_votes must be >= 0, got ", min_votes);
    require(min_share >= 0 && min_share <= 99,
            "RegionVotingParams: min_share must be in [0, 99], got ", min_share);
    require(iterations >= 0 && iterations <= 16,
            "RegionVotingParams: iterations must be in [0, 16], got ", iterations);
  }
};

/// Reusable buffers of regionVoting.
struct RegionVotingWorkspace {
  AlignedBuffer<std::uint8_t> arms;  ///< hl, hr, up, dn planes (w h each)
  DisparityImage prev;               ///< the previous round
  AlignedBuffer<std::int32_t> hist;  ///< votes per integer disparity

  std::size_t bytes() const noexcept {
    return arms.bytes() + hist.bytes() +
           std::size_t(prev.view().stride()) * std::size_t(prev.height()) * 2;
  }
};

/// @brief Iterative region voting (Mei et al. 2011, Section 2.4): every invalid pixel p
/// collects the integer disparities (round(d)) of the valid pixels of its cross support (the
/// horizontal arms along p's vertical arm, arms as in cross_aggregation.hpp from `left` with
/// `support`); when more than min_votes pixels vote and the most frequent disparity d* (the
/// smaller one on ties) holds more than min_share percent of the votes, p gets d* (integer).
/// Each round reads the result of the previous one only (Jacobi), so the result does not depend
/// on the order of the pixels.
/// @return the number of pixels filled
/// Throws InvalidArgument for bad parameters or sizes (disp and left must have the same size).
inline long regionVoting(DisparityImage& disp, ImageView<const std::uint8_t> left,
                         const CrossAggregationParams& support, const RegionVotingParams& p,
                         RegionVotingWorkspace& ws) {
  support.validate();
  p.validate();
  requireNonEmpty(left, "regionVoting");
  require(disp.width() == left.width() && disp.height() == left.height(),
          "regionVoting: the disparity is ", disp.width(), "x", disp.height(), ", the image ",
          left.width(), "x", left.height());
  const int w = disp.width(), h = disp.height();
  const std::size_t wh = std::size_t(w) * std::size_t(h);
  // Integer disparities (round half up) and their range.
  auto toInt = [](int v) {
    const int t = v + kDisparityScale / 2;
    return t >= 0 ? t / kDisparityScale : -((-t + kDisparityScale - 1) / kDisparityScale);
  };
  int lo = 0, hi = -1;
  long invalid = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::int16_t v = disp.raw(x, y);
      if (v == kInvalidDisparity) {
        ++invalid;
        continue;
      }
      const int d = toInt(v);
      if (hi < lo) {
        lo = hi = d;
      } else {
        lo = std::min(lo, d);
        hi = std::max(hi, d);
      }
    }
  if (invalid == 0 || hi < lo || p.iterations == 0) return 0;
  ws.arms.reserve(4 * wh);
  detail::crossArms(left, support, ws.arms.data());
  const std::uint8_t *hl = ws.arms.data(), *hr = hl + wh, *up = hr + wh, *dn = up + wh;
  ws.hist.reserve(std::size_t(hi - lo + 1));
  std::int32_t* hist = ws.hist.data();
  std::fill(hist, hist + (hi - lo + 1), 0);
  long filled = 0;
  for (int it = 0; it < p.iterations; ++it) {
    ws.prev.resize(w, h);
    for (int y = 0; y < h; ++y) std::copy(disp.row(y), disp.row(y) + w, ws.prev.row(y));
    long round = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        if (ws.prev.raw(x, y) != kInvalidDisparity) continue;
        const std::size_t i = std::size_t(y) * std::size_t(w) + std::size_t(x);
        int votes = 0, best = -1, best_n = 0;
        for (int yy = y - up[i]; yy <= y + dn[i]; ++yy) {
          const std::size_t q = std::size_t(yy) * std::size_t(w) + std::size_t(x);
          const std::int16_t* r = ws.prev.row(yy);
          for (int xx = x - hl[q]; xx <= x + hr[q]; ++xx) {
            if (r[xx] == kInvalidDisparity) continue;
            const int k = toInt(r[xx]) - lo;
            const int n = ++hist[k];
            ++votes;
            if (n > best_n || (n == best_n && k < best)) {
              best_n = n;
              best = k;
            }
          }
        }
        if (votes > 0)  // clear the histogram
          for (int yy = y - up[i]; yy <= y + dn[i]; ++yy) {
            const std::size_t q = std::size_t(yy) * std::size_t(w) + std::size_t(x);
            const std::int16_t* r = ws.prev.row(yy);
            for (int xx = x - hl[q]; xx <= x + hr[q]; ++xx)
              if (r[xx] != kInvalidDisparity) hist[toInt(r[xx]) - lo] = 0;
          }
        if (votes > p.min_votes && long(best_n) * 100 > long(votes) * p.min_share) {
          disp.raw(x, y) = std::int16_t((best + lo) * kDisparityScale);
          ++round;
        }
      }
    filled += round;
    if (round == 0) break;
  }
  return filled;
}

// ------------------------------------------------------------------------------------------
// The post-processing stage
// ------------------------------------------------------------------------------------------

/// @brief Parameters of the post-processing stage (DisparityPostprocessor), in its order:
/// median of the left (and right) map with the left-right check on the filtered maps,
/// speckle removal, median, region voting, hole filling, median.
struct PostprocessParams {
  /// Left-right check tolerance (pixels) when a right disparity is given; < 0 disables it.
  /// (SemiGlobalMatcher checks its integer winners with it while matching unless `median`.)
  float lr_max_diff = 1;
  int speckle_size = 100;  ///< largest speckle removed (pixels); 0 disables
  int speckle_diff = 16;   ///< speckle region tolerance (1/16 pixel)
  /// 3x3 median of the valid pixels (Hirschmueller 2008): of the left and the right map before
  /// the left-right check, again after speckle removal, and after hole filling.
  bool median = false;
  /// Mei et al. 2011's iterative region voting (regionVoting over the cross supports
  /// `voting_support` of the guide image) for the pixels left without disparity.
  bool region_voting = false;
  RegionVotingParams voting;
  CrossAggregationParams voting_support = CrossAggregationParams::accuratePreset();
  bool fill_holes = false;  ///< Hirschmueller's hole filling (every pixel gets a disparity)
  HoleFillParams fill;      ///< how fill_holes fills (the guide image guides it)

  /// Throws InvalidArgument naming the offending parameter.
  void validate() const {
    require(std::isfinite(lr_max_diff) && lr_max_diff <= 1000,
            "PostprocessParams: lr_max_diff must be finite and <= 1000, got ", lr_max_diff);
    require(speckle_size >= 0, "PostprocessParams: speckle_size must be >= 0, got ", speckle_size);
    require(speckle_diff >= 0, "PostprocessParams: speckle_diff must be >= 0, got ", speckle_diff);
    if (fill_holes) fill.validate();
    if (region_voting) {
      voting.validate();
      voting_support.validate();
    }
  }
};

/// @brief The post-processing stage of a dense matcher, callable on any disparity map (the
/// SGM runs one; a ZSSD or external map may be given to another). Owns its workspaces: no
/// allocation once the largest image has been seen. Not synchronised.
class DisparityPostprocessor {
 public:
  /// Which steps apply(): kFilter the median / left-right check and the speckles only (the
  /// coarse levels of a hierarchy), kAll also the final median, voting and filling.
  enum class Steps { kFilter, kAll };

  /// Throws InvalidArgument (PostprocessParams::validate).
  explicit DisparityPostprocessor(const PostprocessParams& params = {}) : params_(params) {
    params_.validate();
  }
  const PostprocessParams& params() const noexcept { return params_; }
  void setParams(const PostprocessParams& p) {
    p.validate();
    params_ = p;
  }

  /// @brief Post-processes `left` in place.
  /// @param right   the right map (d_R(xr) = xl - xr), filtered too; nullptr: no left-right
  ///                check, and hole filling cannot tell occlusions from mismatches
  /// @param guide   the left image (region voting, guided filling); may be empty when neither
  ///                is used
  /// @param team    threads for the speckle removal (nullptr: the caller's thread only)
  /// @param confidence per-pixel confidence of `left` (same size) or nullptr: set to 0 where
  ///                the checks removed the disparity, and left at 0 where voting or filling
  ///                gave one (so that `valid && confidence == 0` marks a filled pixel)
  void apply(DisparityImage& left, DisparityImage* right, ImageView<const std::uint8_t> guide,
             Steps steps = Steps::kAll, detail::ThreadTeam* team = nullptr, int threads = 1,
             Image<std::uint8_t>* confidence = nullptr) {
    if (right) requireSameSize(left.view(), right->view(), "DisparityPostprocessor (right map)");
    const PostprocessParams& p = params_;
    if (p.median) {
      medianFilter3x3(left, ws_);
      if (right) {
        medianFilter3x3(*right, ws_);
        if (p.lr_max_diff >= 0) leftRightCheck(left, *right, p.lr_max_diff);
      }
    }
    if (p.speckle_size > 0)
      removeSpeckles(left, p.speckle_size, p.speckle_diff, ws_, team, threads);
    if (confidence) clearConfidence(left, *confidence);
    if (steps == Steps::kFilter) return;
    if (p.median) medianFilter3x3(left, ws_);
    if (p.region_voting) {
      requireSameSize(left.view(), guide, "DisparityPostprocessor (guide image for voting)");
      regionVoting(left, guide, p.voting_support, p.voting, voting_ws_);
    }
    if (p.fill_holes) {
      fillHoles(left, right, p.fill, ws_, guide);
      if (p.median) medianFilter3x3(left, ws_);  // smooths the filled values
    }
  }

  /// Bytes of the workspaces held.
  std::size_t workspaceBytes() const noexcept { return ws_.bytes() + voting_ws_.bytes(); }

 private:
  /// Confidence 0 where `disp` has no disparity (the pixels voting and filling may fill).
  static void clearConfidence(const DisparityImage& disp, Image<std::uint8_t>& confidence) {
    requireSameSize(disp.view(), confidence.view(), "DisparityPostprocessor (confidence)");
    for (int y = 0; y < disp.height(); ++y) {
      const std::int16_t* d = disp.row(y);
      std::uint8_t* c = confidence.row(y);
      for (int x = 0; x < disp.width(); ++x)
        c[x] = d[x] == kInvalidDisparity ? std::uint8_t(0) : c[x];
    }
  }

  PostprocessParams params_;
  PostprocessWorkspace ws_;
  RegionVotingWorkspace voting_ws_;
};

}  // namespace f6d::stereo
