#pragma once
/// @file
/// @brief Scoring of a disparity map against Middlebury-format ground truth, with the masks
/// of OpenCV's stereo accuracy test (opencv/modules/calib3d/test/test_stereomatching.cpp):
///
/// - Ground truth: the left disparity (Middlebury disp2.png = value / scale, 0 = unknown) and,
///   when available, the right one (disp6.png).
/// - "all": every pixel with known left ground truth, `border` pixels (default 10) from the
///   image edges excluded.
/// - "non-occluded": of those, the pixels whose right position xr = x - round(d) (round half
///   to even, as cvRound) lies inside the image, has known right ground truth, and whose right
///   disparity is not larger than d + occlusion_threshold (1 px): the left/right ground-truth
///   cross-check. Pixels whose right ground truth is unknown belong to neither class but are
///   part of "all". Without right ground truth (tsukuba) every known pixel counts as
///   non-occluded (NoRightGroundTruth::AllNonOccluded, the protocol of this project) or the
///   right map is synthesised by forward-warping the left one (ForwardWarp, what OpenCV's test
///   does).
/// - bad-t: the fraction of the region's pixels with |d - gt| > t, where a pixel WITHOUT a
///   disparity counts as bad (as in the Middlebury tables). rms: root mean square of d - gt
///   over the region's pixels that have a disparity. `missing`: the fraction without one.
///
/// Threading: pure functions.

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <string>

#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d::stereo {

/// What to do when a dataset has no right ground truth.
enum class NoRightGroundTruth {
  AllNonOccluded,  ///< every known pixel counts as non-occluded
  ForwardWarp      ///< synthesise the right map by forward-warping the left (OpenCV's test)
};

struct EvalParams {
  int border = 10;                  ///< ignored border (pixels)
  float occlusion_threshold = 1.f;  ///< left/right ground-truth cross-check tolerance (px)
  NoRightGroundTruth no_right = NoRightGroundTruth::AllNonOccluded;
};

/// Scores of one region.
struct RegionScores {
  long pixels = 0;                                 ///< pixels in the region
  long missing = 0;                                ///< of them without a disparity
  double bad05 = 0, bad1 = 0, bad2 = 0, bad4 = 0;  ///< fractions (0..1), missing count as bad
  double rms = 0;                                  ///< over the pixels with a disparity (px)
};

struct StereoScores {
  RegionScores nonocc;  ///< non-occluded pixels
  RegionScores all;     ///< all pixels with ground truth
  long occluded = 0;    ///< pixels classified occluded
};

/// @brief Middlebury ground-truth PNG (8-bit, value = disparity * scale, 0 = unknown) to
/// disparities in pixels with NaN for unknown.
inline Image<float> groundTruthFromPng(ImageView<const std::uint8_t> png, float scale) {
  require(scale > 0, "groundTruthFromPng: scale must be positive, got ", scale);
  Image<float> gt(png.width(), png.height());
  for (int y = 0; y < png.height(); ++y)
    for (int x = 0; x < png.width(); ++x)
      gt(x, y) =
          png(x, y) == 0 ? std::numeric_limits<float>::quiet_NaN() : float(png(x, y)) / scale;
  return gt;
}

namespace detail {
inline void accumulate(RegionScores& r, float d, float g, double& se, long& valid) {
  ++r.pixels;
  if (!std::isfinite(d)) {
    ++r.missing;
    return;
  }
  const double e = std::abs(double(d) - double(g));
  r.bad05 += e > 0.5;
  r.bad1 += e > 1.0;
  r.bad2 += e > 2.0;
  r.bad4 += e > 4.0;
  se += e * e;
  ++valid;
}
inline void finish(RegionScores& r, double se, long valid) {
  if (r.pixels == 0) return;
  const double n = double(r.pixels);
  r.bad05 = (r.bad05 + double(r.missing)) / n;
  r.bad1 = (r.bad1 + double(r.missing)) / n;
  r.bad2 = (r.bad2 + double(r.missing)) / n;
  r.bad4 = (r.bad4 + double(r.missing)) / n;
  r.rms = valid ? std::sqrt(se / double(valid)) : 0.0;
}
}  // namespace detail

/// @brief Region mask codes of classifyPixels.
enum : std::uint8_t {
  kEvalIgnored = 0,
  kEvalNonOccluded = 1,
  kEvalOccluded = 2,
  kEvalUnknownRight = 3
};

/// @brief Classifies every pixel (kEval* codes) as described in the file comment.
/// @param gt_left  left ground truth (px, NaN = unknown)
/// @param gt_right right ground truth of the same size, or an empty view
inline Image<std::uint8_t> classifyPixels(ImageView<const float> gt_left,
                                          ImageView<const float> gt_right,
                                          const EvalParams& p = {}) {
  requireNonEmpty(gt_left, "classifyPixels: left ground truth");
  if (!gt_right.empty()) requireSameSize(gt_left, gt_right, "classifyPixels");
  require(p.border >= 0, "EvalParams: border must be >= 0, got ", p.border);
  const int w = gt_left.width(), h = gt_left.height();
  Image<float> synth;
  ImageView<const float> right = gt_right;
  if (right.empty() && p.no_right == NoRightGroundTruth::ForwardWarp) {
    // OpenCV: right(x - round(d)) = max over the left pixels mapping there; 0 elsewhere.
    synth = Image<float>(w, h, 0.f);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const float d = gt_left(x, y);
        if (!std::isfinite(d)) continue;
        const long xr = long(x) - std::lrint(d);
        if (xr >= 0 && xr < w) synth(int(xr), y) = std::max(synth(int(xr), y), d);
      }
    right = synth.view();
  }
  Image<std::uint8_t> cls(w, h, kEvalIgnored);
  for (int y = p.border; y < h - p.border; ++y)
    for (int x = p.border; x < w - p.border; ++x) {
      const float d = gt_left(x, y);
      if (!std::isfinite(d)) continue;
      if (right.empty()) {
        cls(x, y) = kEvalNonOccluded;
        continue;
      }
      const long xr = long(x) - std::lrint(d);
      if (xr < 0) {
        cls(x, y) = kEvalOccluded;
        continue;
      }
      if (xr >= w) {  // cannot happen for d >= 0; treat as occluded
        cls(x, y) = kEvalOccluded;
        continue;
      }
      const float dr = right(int(xr), y);
      // Synthesised maps use 0 for "nothing maps here" (OpenCV), real maps NaN for unknown.
      if (!std::isfinite(dr)) {
        cls(x, y) = kEvalUnknownRight;
        continue;
      }
      cls(x, y) = dr > d + p.occlusion_threshold ? kEvalOccluded : kEvalNonOccluded;
    }
  return cls;
}

/// @brief Scores `disp` (px; non-finite = no disparity) against the ground truth.
inline StereoScores evaluateDisparity(ImageView<const float> disp, ImageView<const float> gt_left,
                                      ImageView<const float> gt_right, const EvalParams& p = {}) {
  requireNonEmpty(disp, "evaluateDisparity: disparity");
  requireSameSize(disp, gt_left, "evaluateDisparity: disparity vs ground truth");
  const Image<std::uint8_t> cls = classifyPixels(gt_left, gt_right, p);
  StereoScores s;
  double se_n = 0, se_a = 0;
  long v_n = 0, v_a = 0;
  for (int y = 0; y < disp.height(); ++y)
    for (int x = 0; x < disp.width(); ++x) {
      const std::uint8_t c = cls(x, y);
      if (c == kEvalIgnored) continue;
      const float d = disp(x, y), g = gt_left(x, y);
      detail::accumulate(s.all, d, g, se_a, v_a);
      if (c == kEvalNonOccluded) detail::accumulate(s.nonocc, d, g, se_n, v_n);
      if (c == kEvalOccluded) ++s.occluded;
    }
  detail::finish(s.all, se_a, v_a);
  detail::finish(s.nonocc, se_n, v_n);
  return s;
}

/// evaluateDisparity for a DisparityImage (kInvalidDisparity = no disparity).
inline StereoScores evaluateDisparity(const DisparityImage& disp, ImageView<const float> gt_left,
                                      ImageView<const float> gt_right, const EvalParams& p = {}) {
  Image<float> f;
  disp.toFloat(f);
  return evaluateDisparity(f.view(), gt_left, gt_right, p);
}

/// The Middlebury ground-truth scale of a dataset from OpenCV's datasets.xml contents (lines
/// `name "scale" "unknown"`); 0 when the name is not listed.
inline int middleburyScaleFromXml(const std::string& xml, const std::string& name) {
  std::size_t pos = 0;
  while ((pos = xml.find(name, pos)) != std::string::npos) {
    const bool start_ok = pos == 0 || std::isspace(static_cast<unsigned char>(xml[pos - 1]));
    const std::size_t end = pos + name.size();
    if (start_ok && end < xml.size() && std::isspace(static_cast<unsigned char>(xml[end]))) {
      const std::size_t q0 = xml.find('"', end);
      const std::size_t q1 = q0 == std::string::npos ? q0 : xml.find('"', q0 + 1);
      if (q1 != std::string::npos) return std::atoi(xml.substr(q0 + 1, q1 - q0 - 1).c_str());
    }
    pos = end;
  }
  return 0;
}

}  // namespace f6d::stereo
