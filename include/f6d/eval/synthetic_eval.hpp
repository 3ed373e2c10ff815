#pragma once
/// @file
/// @brief Scoring the stereo pipeline on rendered scenes against exact ground truth, by azimuth
/// band (the paper's accuracy figure, Section 7.1: "less than 6 % relative error at 30 m").
/// Uses the simulator (f6d/sim/); f6d/eval/ is the only production-side folder that does.
///
/// Ground truth. SyntheticGroundTruth renders the scene straight through the virtual rectified
/// rig that matches a RectificationMap (same virtual camera, same common orientation
/// sim::rectifyingRotation == RectificationMap's default, same camera centres), so pixel (x, y)
/// of the ground truth is pixel (x, y) of the pipeline's rectified left image. It gives, per
/// left pixel, the exact disparity d_gt = x - u_right of the surface point on the pixel-centre
/// ray (sim::StereoRenderer::disparity, Eq. 5 for a cylinder), its visibility in the right
/// camera, and the range |p| from the left camera centre.
///
/// Scored pixels ("pixels with ground truth"): the surface point is visible in the right image
/// (not occluded, not sky), the left pixel is inside the left valid mask and the right
/// footprint of d_gt (columns floor(x - d_gt) and floor(x - d_gt) + 1) inside the right valid
/// mask. Per azimuth band |a| in [lo, hi) degrees, a = (x - cu) / fu the column's azimuth:
/// - disparity: density = matched / scored; bad-1 = (matched with |d - d_gt| > 1 px + not
///   matched) / scored, i.e. pixels without a disparity count as errors; mean and RMS of
///   |d - d_gt| over the matched pixels;
/// - depth at distance D (default 25-35 m of ground-truth range): the relative error
///   e = |r_est - r_gt| / r_gt of every matched pixel in that range. r_est lies on the same
///   pixel ray as r_gt, so e is also the relative error of Z and of the horizontal range.
///   Reported: mean and median of e, density, and the prediction of the paper's noise model,
///   the mean over the same pixels of s_Z / Z with s_Z = |dZ/dd| * 0.5 px at (x, y, d_gt).
///
/// Threading: the evaluator is sequential; SyntheticGroundTruth renders with the renderer's
/// threads (deterministic).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "f6d/camera/stereo_rig.hpp"
#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d {

/// @brief Exact rectified ground truth of a scene for a RectificationMap (see the file
/// comment).
template <class Virtual>
class SyntheticGroundTruth {
 public:
  /// @param rig     the physical rig (camera centres, common orientation)
  /// @param camera  the virtual camera of the rectification (RectificationMap::camera())
  /// @param size    the rectified size
  /// @param options render options (supersampling is irrelevant for the ground truth; 1 is
  ///                fastest)
  template <class Camera>
  SyntheticGroundTruth(const StereoRig<Camera>& rig, const Virtual& camera, Size size,
                       const sim::RenderOptions& options = defaultOptions())
      : renderer_(sim::rectifiedRig(rig, camera, camera, size), sim::StereoPhotometric{}, options) {
  }

  static sim::RenderOptions defaultOptions() {
    sim::RenderOptions o;
    o.supersampling = 1;
    o.gt_left = sim::kGtRange | sim::kGtPoint | sim::kGtObjectId;
    return o;
  }

  /// Renders the ground truth of the frame `spec` (time and ego pose of the fisheye frame).
  void render(const sim::Scene& scene, const sim::FrameSpec& spec) {
    frame_.spec = spec;
    renderer_.left().render(scene, spec, frame_.left, &frame_.gt_left,
                            sim::kGtRange | sim::kGtPoint | sim::kGtObjectId);
    renderer_.disparity(scene, frame_, disparity_, status_);
  }

  /// d_gt (px), NaN where the point does not project into the right image or there is none.
  const Image<float>& disparity() const noexcept { return disparity_; }
  /// sim::GtStatus per pixel (kGtVisible: visible in the right image).
  const Image<std::uint8_t>& status() const noexcept { return status_; }
  /// |p| from the left camera centre (m); +inf sky, NaN none.
  const Image<float>& range() const noexcept { return frame_.gt_left.range; }
  /// The surface point p of every pixel in the left rectified frame (m; NaN: none).
  const Image<sim::Float3>& point() const noexcept { return frame_.gt_left.point; }
  /// The object hit by every pixel's ray (sim::kGroundId for the road, sim::kSkyId, ...).
  const Image<sim::ObjectId>& objectId() const noexcept { return frame_.gt_left.object_id; }
  /// The virtual left image (no noise) of the last render.
  const Image<std::uint8_t>& image() const noexcept { return frame_.left; }
  const sim::StereoRenderer<Virtual>& renderer() const noexcept { return renderer_; }

 private:
  sim::StereoRenderer<Virtual> renderer_;
  sim::StereoFrame frame_;
  Image<float> disparity_;
  Image<std::uint8_t> status_;
};

/// Disparity errors of one band.
struct DisparityErrorStats {
  long scored = 0;   ///< pixels with ground truth
  long matched = 0;  ///< of those, with a disparity
  long bad1 = 0;     ///< matched with |d - d_gt| > 1 px
  double sum_abs = 0.0, sum_sq = 0.0;

  static double nan() { return std::numeric_limits<double>::quiet_NaN(); }
  /// (bad1 + unmatched) / scored.
  double bad1Rate() const {
    return scored ? double(bad1 + scored - matched) / double(scored) : nan();
  }
  /// bad1 / matched (errors among the matched pixels only).
  double bad1RateMatched() const { return matched ? double(bad1) / double(matched) : nan(); }
  double density() const { return scored ? double(matched) / double(scored) : nan(); }
  double meanAbs() const { return matched ? sum_abs / double(matched) : nan(); }
  double rms() const { return matched ? std::sqrt(sum_sq / double(matched)) : nan(); }
  void merge(const DisparityErrorStats& o) {
    scored += o.scored;
    matched += o.matched;
    bad1 += o.bad1;
    sum_abs += o.sum_abs;
    sum_sq += o.sum_sq;
  }
};

/// Relative depth errors of one band at the evaluation distance.
struct DepthErrorStats {
  long scored = 0;             ///< pixels with ground truth in the distance interval
  std::vector<float> rel;      ///< |r_est - r_gt| / r_gt of the matched ones
  double sum_predicted = 0.0;  ///< sum over scored pixels of s_Z / Z (0.5 px disparity noise)

  static double nan() { return std::numeric_limits<double>::quiet_NaN(); }
  long matched() const { return long(rel.size()); }
  double density() const { return scored ? double(rel.size()) / double(scored) : nan(); }
  double mean() const {
    if (rel.empty()) return nan();
    double s = 0.0;
    for (float e : rel) s += double(e);
    return s / double(rel.size());
  }
  /// Quantile q in [0, 1] (nearest rank) of the relative errors.
  double quantile(double q) const {
    if (rel.empty()) return nan();
    std::vector<float> v(rel);
    const std::size_t k =
        std::min(v.size() - 1, std::size_t(std::max(0.0, std::ceil(q * double(v.size())) - 1.0)));
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(k), v.end());
    return double(v[k]);
  }
  double median() const { return quantile(0.5); }
  double predicted() const { return scored ? sum_predicted / double(scored) : nan(); }
  void merge(const DepthErrorStats& o) {
    scored += o.scored;
    rel.insert(rel.end(), o.rel.begin(), o.rel.end());
    sum_predicted += o.sum_predicted;
  }
};

/// Scores of one azimuth band.
struct BandScores {
  double az_lo_deg = 0.0, az_hi_deg = 0.0;  ///< |azimuth| in [lo, hi)
  DisparityErrorStats disparity;
  DepthErrorStats depth;
  void merge(const BandScores& o) {
    disparity.merge(o.disparity);
    depth.merge(o.depth);
  }
};

/// Parameters of SyntheticStereoEvaluator.
struct SyntheticEvalOptions {
  /// Azimuth bands (degrees of |azimuth|); the first entry of scores() is all columns.
  std::vector<std::array<double, 2>> bands{{0.0, 30.0}, {30.0, 60.0}, {60.0, 75.0}};
  double depth_min = 25.0, depth_max = 35.0;  ///< ground-truth range interval (m)
  double disparity_sigma = 0.5;               ///< px, for the prediction
  double bad_threshold = 1.0;                 ///< px (bad-1)
};

/// @brief Accumulates the scores of frames (see the file comment).
/// @tparam Geometry CylindricalStereo or PinholeStereo (azimuth from the column, prediction)
template <class Geometry>
class SyntheticStereoEvaluator {
 public:
  SyntheticStereoEvaluator(const Geometry& geometry, ImageView<const std::uint8_t> left_mask,
                           ImageView<const std::uint8_t> right_mask, bool cylindrical,
                           const SyntheticEvalOptions& options = {})
      : geometry_(geometry),
        left_mask_(left_mask),
        right_mask_(right_mask),
        cylindrical_(cylindrical),
        options_(options) {
    requireSameSize(left_mask, right_mask, "SyntheticStereoEvaluator");
    require(options.depth_max > options.depth_min && options.depth_min > 0.0,
            "SyntheticStereoEvaluator: needs 0 < depth_min < depth_max");
    scores_.resize(options.bands.size() + 1);
    scores_[0].az_lo_deg = 0.0;
    scores_[0].az_hi_deg = 90.0;
    for (std::size_t i = 0; i < options.bands.size(); ++i) {
      scores_[i + 1].az_lo_deg = options.bands[i][0];
      scores_[i + 1].az_hi_deg = options.bands[i][1];
    }
  }

  /// |azimuth| of column x in degrees (cylinder: (x - cu) / fu; plane: atan((x - cu) / fu)).
  double azimuthDeg(int x) const {
    const double a = (double(x) - double(geometry_.cu())) / double(geometry_.fu());
    return std::abs(cylindrical_ ? a : std::atan(a)) * 180.0 / 3.14159265358979323846;
  }

  /// @brief Scores one frame and adds it to the totals; returns the scores of this frame alone.
  /// @param disparity estimated left disparity (1/16 px)
  /// @param range     estimated range image (m, NaN where none), e.g. StereoFrameResult::range
  /// @param gt        the frame's ground truth
  /// @param select    optional: only pixels where it is non-zero are scored (e.g. the road)
  template <class Virtual>
  std::vector<BandScores> add(const stereo::DisparityImage& disparity, ImageView<const float> range,
                              const SyntheticGroundTruth<Virtual>& gt,
                              ImageView<const std::uint8_t> select = {}) {
    const ImageView<const float> gd = gt.disparity().view();
    const ImageView<const std::uint8_t> gs = gt.status().view();
    const ImageView<const float> gr = gt.range().view();
    requireSameSize(disparity.view(), left_mask_, "SyntheticStereoEvaluator::add (disparity)");
    requireSameSize(range, left_mask_, "SyntheticStereoEvaluator::add (range)");
    requireSameSize(gd, left_mask_, "SyntheticStereoEvaluator::add (ground truth)");
    if (!select.empty())
      requireSameSize(select, left_mask_, "SyntheticStereoEvaluator::add (select)");
    std::vector<BandScores> frame(scores_.size());
    for (std::size_t i = 0; i < frame.size(); ++i) {
      frame[i].az_lo_deg = scores_[i].az_lo_deg;
      frame[i].az_hi_deg = scores_[i].az_hi_deg;
    }
    const int W = disparity.width(), H = disparity.height();
    std::vector<int> band_of(static_cast<std::size_t>(W), -1);
    for (int x = 0; x < W; ++x) {
      const double a = azimuthDeg(x);
      for (std::size_t b = 1; b < frame.size(); ++b)
        if (a >= frame[b].az_lo_deg && a < frame[b].az_hi_deg) band_of[std::size_t(x)] = int(b);
    }
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const float dg = gd(x, y);
        if (gs(x, y) != sim::kGtVisible || !std::isfinite(dg) || !hasGroundTruth(x, y, dg) ||
            (!select.empty() && select(x, y) == 0))
          continue;
        const bool matched = disparity.valid(x, y);
        const double err = matched ? std::abs(double(disparity.at(x, y)) - double(dg)) : 0.0;
        const double rg = double(gr(x, y));
        const bool in_depth = rg >= options_.depth_min && rg <= options_.depth_max;
        double predicted = 0.0;
        if (in_depth) {
          typename Geometry::Vec3 p;
          typename Geometry::Mat33 J;
          using S = typename Geometry::Scalar;
          if (geometry_.triangulate(typename Geometry::Vec3(S(x), S(y), S(dg)), p, &J))
            predicted = std::abs(double(J(2, 2))) * options_.disparity_sigma / double(p.z());
        }
        const double re = double(range(x, y));
        const bool depth_ok = matched && std::isfinite(re);
        const float rel = depth_ok ? float(std::abs(re - rg) / rg) : 0.f;
        auto accumulate = [&](BandScores& s) {
          DisparityErrorStats& d = s.disparity;
          ++d.scored;
          if (matched) {
            ++d.matched;
            d.bad1 += err > options_.bad_threshold;
            d.sum_abs += err;
            d.sum_sq += err * err;
          }
          if (in_depth) {
            ++s.depth.scored;
            s.depth.sum_predicted += predicted;
            if (depth_ok) s.depth.rel.push_back(rel);
          }
        };
        accumulate(frame[0]);
        const int b = band_of[std::size_t(x)];
        if (b > 0) accumulate(frame[std::size_t(b)]);
      }
    for (std::size_t i = 0; i < frame.size(); ++i) scores_[i].merge(frame[i]);
    ++frames_;
    return frame;
  }

  /// Totals over every frame added: entry 0 all columns, then one per option band.
  const std::vector<BandScores>& scores() const noexcept { return scores_; }
  int frames() const noexcept { return frames_; }
  const SyntheticEvalOptions& options() const noexcept { return options_; }

 private:
  /// The scored-pixel rule of the file comment (masks).
  bool hasGroundTruth(int x, int y, float dg) const {
    if (left_mask_(x, y) == 0) return false;
    const double xr = double(x) - double(dg);
    const int x0 = int(std::floor(xr));
    const int x1 = xr > double(x0) ? x0 + 1 : x0;
    return x0 >= 0 && x1 < left_mask_.width() && right_mask_(x0, y) != 0 && right_mask_(x1, y) != 0;
  }

  Geometry geometry_;
  ImageView<const std::uint8_t> left_mask_, right_mask_;
  bool cylindrical_;
  SyntheticEvalOptions options_;
  std::vector<BandScores> scores_;
  int frames_ = 0;
};

}  // namespace f6d
