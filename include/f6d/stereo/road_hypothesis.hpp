#pragma once
/// @file
/// @brief The road hypothesis of a per-point disparity: does a window sheared like the road
/// explain the point better than the fronto-parallel window the matcher used?
///
/// A square correlation window assumes one disparity over the window. On the road seen by a
/// car's camera the disparity grows by a large fraction of a pixel per image row, so a 9 x 9
/// window on the road near the vehicle spans several pixels of disparity and the matcher's
/// fronto-parallel answer can be off by pixels (too large by a factor of about 1.4 on the
/// rendered intersection: a road point estimated metres too close and decimetres above the road,
/// which the 6D stage then sees as a small obstacle). The test here compares two zero-mean SSD
/// costs of the same left window:
///
/// - flat: every pixel of the window at the matcher's disparity d;
/// - road: every pixel (x, y) of the window at d_g(x, y) + delta, the road's disparity field
///   (f6d::groundDisparity) shifted by an integer delta in [-search, search] (the road of this
///   frame lies near, not on, the assumed plane: pitch, roll, height), sub-pixel by a parabola.
///
/// The point is taken as road when the best road cost is below max_ratio times the flat cost
/// and the best delta is not at the edge of the search (a minimum at the edge means the true
/// disparity lies outside the road's neighbourhood). Its disparity is then d_g + delta* at the
/// point. Right-image samples are interpolated linearly along the row (rows are epipolar); both
/// costs use the same sampler, so a fractional d costs what a fractional road shift costs.
///
/// Threading: pure functions; safe to call from any thread.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"

namespace f6d::stereo {

/// Parameters of checkRoadHypothesis.
struct RoadHypothesisParams {
  int window = 9;          ///< odd window side (px), 3..31
  int search = 2;          ///< integer shifts of the road field tried on each side, 1..8
  float max_ratio = 1.0f;  ///< road cost must be below this times the flat cost, (0, 10]

  void validate() const {
    require(window >= 3 && window <= 31 && window % 2 == 1,
            "RoadHypothesisParams: window must be odd in [3, 31], got ", window);
    require(search >= 1 && search <= 8, "RoadHypothesisParams: search must be in [1, 8], got ",
            search);
    require(std::isfinite(max_ratio) && max_ratio > 0.f && max_ratio <= 10.f,
            "RoadHypothesisParams: max_ratio must be in (0, 10], got ", max_ratio);
  }
};

/// Outcome of checkRoadHypothesis for one point.
struct RoadHypothesisResult {
  bool on_road = false;  ///< the road window explains the point better
  float disparity = 0;   ///< d_g + delta* when on_road, else the input disparity
  float road_cost = std::numeric_limits<float>::infinity();  ///< best road ZSSD (per pixel)
  float flat_cost = std::numeric_limits<float>::infinity();  ///< flat ZSSD at d (per pixel)
};

namespace detail {

/// Zero-mean SSD per pixel of the left window at (xc, yc) against the right image sampled at
/// x - disp(x, y) (linear along the row). `disp(dx, dy)` gives the disparity of window pixel
/// (xc + dx, yc + dy). Infinity where a sample leaves the right image.
template <class Disp>
float roadZssd(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right, int xc,
               int yc, int h, const Disp& disp) {
  float sa = 0, sb = 0, sab2 = 0;
  const int W = right.width();
  for (int dy = -h; dy <= h; ++dy) {
    const std::uint8_t* lr = left.row(yc + dy);
    const std::uint8_t* rr = right.row(yc + dy);
    for (int dx = -h; dx <= h; ++dx) {
      const float xr = float(xc + dx) - disp(dx, dy);
      const float fl = std::floor(xr);
      const int x0 = int(fl);
      if (!(x0 >= 0 && x0 + 1 < W)) return std::numeric_limits<float>::infinity();
      const float t = xr - fl;
      const float b = float(rr[x0]) + t * (float(rr[x0 + 1]) - float(rr[x0]));
      const float a = float(lr[xc + dx]);
      sa += a;
      sb += b;
      sab2 += (a - b) * (a - b);
    }
  }
  const float n = float((2 * h + 1) * (2 * h + 1));
  const float m = sa - sb;
  return std::max(0.f, sab2 - m * m / n) / n;
}

}  // namespace detail

/// @brief The road hypothesis of the point (x, y) of the left image with matched disparity d
/// (see the file comment). `road` is the road's disparity field of the pair (NaN off the road).
/// Returns on_road = false, with the input disparity, where the window leaves the images or
/// touches a pixel without road, or for a non-finite input. Never throws (hot loop); the
/// caller validates `p` once.
inline RoadHypothesisResult checkRoadHypothesis(ImageView<const std::uint8_t> left,
                                                ImageView<const std::uint8_t> right,
                                                ImageView<const float> road, float x, float y,
                                                float d, const RoadHypothesisParams& p) {
  RoadHypothesisResult r;
  r.disparity = d;
  if (!(std::isfinite(x) && std::isfinite(y) && std::isfinite(d))) return r;
  const int h = p.window / 2;
  const int xc = int(std::lround(x)), yc = int(std::lround(y));
  if (xc - h < 0 || yc - h < 0 || xc + h >= left.width() || yc + h >= left.height() ||
      left.width() != right.width() || left.height() != right.height() ||
      road.width() != left.width() || road.height() != left.height())
    return r;
  for (int dy = -h; dy <= h; ++dy)
    for (int dx = -h; dx <= h; ++dx)
      if (!std::isfinite(road(xc + dx, yc + dy))) return r;
  r.flat_cost = detail::roadZssd(left, right, xc, yc, h, [d](int, int) { return d; });
  constexpr int kMaxShifts = 2 * 8 + 1;
  float c[kMaxShifts];
  const int ns = 2 * p.search + 1;
  int best = 0;
  for (int k = 0; k < ns; ++k) {
    const float delta = float(k - p.search);
    c[k] = detail::roadZssd(left, right, xc, yc, h,
                            [&](int dx, int dy) { return road(xc + dx, yc + dy) + delta; });
    if (c[k] < c[best]) best = k;
  }
  r.road_cost = c[best];
  if (best == 0 || best == ns - 1 || !(c[best] < p.max_ratio * r.flat_cost)) return r;
  const float den = c[best - 1] - 2.f * c[best] + c[best + 1];
  const float off = den > 0.f ? 0.5f * (c[best - 1] - c[best + 1]) / den : 0.f;
  // The road field at the point itself (central differences; the window is at least 3 wide).
  const float g0 = road(xc, yc) + 0.5f * (x - float(xc)) * (road(xc + 1, yc) - road(xc - 1, yc)) +
                   0.5f * (y - float(yc)) * (road(xc, yc + 1) - road(xc, yc - 1));
  const float dg = g0 + float(best - p.search) + std::clamp(off, -0.5f, 0.5f);
  if (!(dg > 0.f)) return r;
  r.on_road = true;
  r.disparity = dg;
  return r;
}

}  // namespace f6d::stereo
