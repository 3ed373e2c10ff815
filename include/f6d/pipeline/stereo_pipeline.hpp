#pragma once
/// @file
/// @brief StereoPipeline<Config>: the stereo part of the paper's system (Fig. 2) composed at
/// compile time -- fisheye pair -> rectification -> dense disparity -> 3D points with
/// covariances -- built once per rig and run per frame without allocation.
///
/// Composition (docs/architecture.md, docs/pipeline.md). `Config` names one policy per stage:
///
///     struct CarConfig {
///       using Camera      = f6d::Equidistant<double>;    // calibrated source lens model
///       using Virtual     = f6d::Cylindrical<double>;    // rectified camera (or f6d::Pinhole)
///       using DenseStereo = f6d::stereo::SemiGlobalMatcher<f6d::stereo::CensusCost, 8>;
///                                                        // or f6d::stereo::HierarchicalZssd
///     };
///     f6d::StereoPipeline<CarConfig> pipeline(rig, params);   // tables, ranges, workspaces
///     const auto& frame = pipeline.process(left, right);      // per frame, no allocation
///
/// checkStereoPipelineConfig<Config>() names a missing or unsuitable member in its
/// static_assert. Later stages (feature tracking, ego-motion, 6D Kalman filters) will be
/// further optional Config members with defaults, detected the same way, so that existing
/// configurations keep compiling; each stage is one member object of the pipeline and each
/// adds its fields to the per-frame result.
///
/// The road is a matcher, not a pipeline option: `using DenseStereo =
/// f6d::RoadAligned<SemiGlobalMatcher<...>>` (road_aligned.hpp) matches relative to the road,
/// with a road prior when its cost is a DisparityPriorCost; its parameters (RoadParams) are part
/// of the matcher's (Params::matcher.road). Ready-made configurations: presets.hpp.
///
/// Once per rig (constructor):
/// 1. RectificationMap<Camera, Virtual>: common orientation, virtual camera, remap tables and
///    the valid masks of both rectified images (paper Section 4).
/// 2. The disparity search range per column from the rectified geometry and a minimum distance
///    (Section 5.1: fewer disparities are needed towards the edges of a cylindrical image):
///    stereo::rangeFromMinDistance(geometry, width, min_distance, 0, margin, cap).
/// 3. The dense matcher (DenseStereoTraits<DenseStereo>::make), prepared with what is known of
///    the rectified pair (describeRectifiedPair: geometry, vehicle frame, left valid mask, the
///    lens's resolution per column) and the range.
/// 4. The triangulator (geometry, T_vehicle_rect, noise model, column tables). The buffers of
///    a result object are sized by prepareResult() (or by its first process()).
///
/// Per frame (process()), each stage timed in StereoTimings:
/// 1. remap:       both images into the rectified pair (fill value outside the lens);
/// 2. match:       dense left disparity, one call of the matcher (match());
/// 3. mask:        disparities of pixels outside the left valid mask, or whose right bilinear
///                 footprint (columns floor(x - d) and floor(x - d) + 1) leaves the right valid
///                 mask, become invalid: invalid lens regions stay invalid through stereo;
/// 4. triangulate: depth and range images and the point cloud with covariances, in the left
///                 rectified frame and in the vehicle frame (triangulation.hpp).
///
/// Threading: the constructor and process() use f6d::numThreads() threads inside (results,
/// point order included, are identical for any thread count). A pipeline object is not
/// synchronised: one process() at a time; distinct objects are independent. A pipeline is
/// movable (the matcher lives on the heap: it owns its threads), not copyable.
/// Memory: process() allocates nothing once the first frame has been processed into the same
/// result object (tested with a counting allocator); matcherWorkspaceBytes() reports the
/// matcher's working memory.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <type_traits>
#include <utility>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/camera/concept.hpp"
#include "f6d/camera/cylindrical.hpp"
#include "f6d/camera/pinhole.hpp"
#include "f6d/camera/stereo_rig.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/image/image.hpp"
#include "f6d/pipeline/dense_stereo.hpp"
#include "f6d/pipeline/triangulation.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d {

// ---------------------------------------------------------------------------------------------
// Configuration concept
// ---------------------------------------------------------------------------------------------

namespace detail {

template <class C, class = void>
struct ConfigHasCamera : std::false_type {};
template <class C>
struct ConfigHasCamera<C, std::void_t<typename C::Camera>> : std::true_type {};

template <class C, class = void>
struct ConfigHasVirtual : std::false_type {};
template <class C>
struct ConfigHasVirtual<C, std::void_t<typename C::Virtual>> : std::true_type {};

template <class C, class = void>
struct ConfigHasDenseStereo : std::false_type {};
template <class C>
struct ConfigHasDenseStereo<C, std::void_t<typename C::DenseStereo>> : std::true_type {};

}  // namespace detail

/// @brief Compile-time check of a pipeline configuration (see the file comment); a failing
/// static_assert names the missing or unsuitable member. Use as
/// `static_assert(f6d::checkStereoPipelineConfig<Config>());`.
template <class Config>
constexpr bool checkStereoPipelineConfig() {
  static_assert(detail::ConfigHasCamera<Config>::value,
                "StereoPipeline Config: missing `using Camera = ...;` (the source lens model, "
                "e.g. f6d::Equidistant<double>)");
  static_assert(detail::ConfigHasVirtual<Config>::value,
                "StereoPipeline Config: missing `using Virtual = ...;` (the rectified camera: "
                "f6d::Cylindrical<S> or f6d::Pinhole<S>)");
  static_assert(detail::ConfigHasDenseStereo<Config>::value,
                "StereoPipeline Config: missing `using DenseStereo = ...;` (e.g. "
                "f6d::stereo::SemiGlobalMatcher<f6d::stereo::CensusCost, 8> or "
                "f6d::stereo::HierarchicalZssd)");
  if constexpr (detail::ConfigHasCamera<Config>::value) {
    static_assert(checkCameraModel<typename Config::Camera>());
  }
  if constexpr (detail::ConfigHasVirtual<Config>::value) {
    static_assert(detail::IsRectifiedCamera<typename Config::Virtual>::value,
                  "StereoPipeline Config: Virtual must be f6d::Cylindrical<S> (paper Eq. 3) or "
                  "f6d::Pinhole<S> (planar rectification)");
  }
  if constexpr (detail::ConfigHasDenseStereo<Config>::value) {
    static_assert(checkDenseStereo<typename Config::DenseStereo>());
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// Parameters, timings, per-frame result
// ---------------------------------------------------------------------------------------------

/// How the per-column disparity range is derived from the geometry (paper Section 5.1).
struct DisparityRangeOptions {
  /// Nearest distance (m) at which a point must still be matched. Cylindrical: horizontal
  /// range from the left camera's vertical axis; pinhole: range along the column's central ray.
  /// 2.5 m needs 128 disparities in the centre of the default 1628 x 400 cylinder (b = 0.5 m).
  double min_distance = 2.5;
  int margin = 1;           ///< disparities above the geometric maximum (sub-pixel fit), >= 0
  int max_disparities = 0;  ///< if > 0, no column searches beyond this (exclusive)

  void validate() const {
    require(std::isfinite(min_distance) && min_distance > 0.0,
            "DisparityRangeOptions: min_distance must be positive and finite, got ", min_distance);
    require(margin >= 0, "DisparityRangeOptions: margin must be >= 0, got ", margin);
    require(max_disparities >= 0, "DisparityRangeOptions: max_disparities must be >= 0, got ",
            max_disparities);
  }
};

/// Wall-clock time of every per-frame stage of the last process() (milliseconds).
struct StereoTimings {
  double remap_ms = 0;        ///< both images rectified
  double match_ms = 0;        ///< dense disparity
  double mask_ms = 0;         ///< lens-validity masking of the disparity
  double triangulate_ms = 0;  ///< depth, range, point cloud with covariances
  double total_ms = 0;        ///< the whole process() call
};

/// @brief Everything the stereo pipeline produces for one frame. Reuse one object for every
/// frame: its buffers keep their memory.
struct StereoFrameResult {
  std::uint64_t frame = 0;           ///< index of this frame (0 for the first processed)
  Image<std::uint8_t> left, right;   ///< rectified pair (fill value outside the lens)
  stereo::DisparityImage disparity;  ///< left disparity, 1/16 px, masked
  /// Per-pixel confidence of `disparity` (0..255, the matcher's; 255 wherever a matcher
  /// without one found a disparity): 0 where there is none, and where the matcher's hole
  /// filling gave one (stereo::isFilled; left out of depth, range and cloud by default).
  Image<std::uint8_t> confidence;
  Image<float> depth;  ///< Z in the left rectified frame (m), NaN: no point
  Image<float> range;  ///< distance from the left camera (m), NaN: no point
  PointCloud cloud;    ///< raster order, rectified and vehicle coordinates
  StereoTimings timings;
};

// ---------------------------------------------------------------------------------------------
// The pipeline
// ---------------------------------------------------------------------------------------------

/// @brief The composed stereo pipeline (see the file comment).
/// @tparam Config names Camera, Virtual and DenseStereo (checkStereoPipelineConfig)
template <class Config>
class StereoPipeline {
  static_assert(checkStereoPipelineConfig<Config>());

 public:
  using Camera = typename Config::Camera;
  using Virtual = typename Config::Virtual;
  using DenseStereo = typename Config::DenseStereo;
  using Rectification = RectificationMap<Camera, Virtual>;
  /// CylindricalStereo<S> or PinholeStereo<S> (S = Virtual's scalar).
  using Geometry = typename Rectification::Geometry;
  using MatcherTraits = DenseStereoTraits<DenseStereo>;
  using MatcherParams = typename MatcherTraits::Params;
  using Result = StereoFrameResult;
  static constexpr bool kCylindrical = Rectification::kCylindrical;

  /// Run-time parameters of every stage.
  struct Params {
    RectificationOptions rectification{};  ///< size, field of view, orientation
    DisparityRangeOptions range{};         ///< per-column disparity range
    /// The matcher's parameters (DenseStereoTraits<DenseStereo>::Params: SGM penalties and
    /// cost, ZSSD window; RoadAligned's add `road`).
    MatcherParams matcher{};
    TriangulationOptions triangulation{};  ///< noise model, range filter
    std::uint8_t fill = 0;                 ///< grey value of rectified pixels outside the lens
  };

  /// @brief Builds every table and workspace for `rig` (the expensive part, once per rig).
  /// Throws InvalidArgument for bad parameters (naming the field) or an unsuitable rig.
  explicit StereoPipeline(const StereoRig<Camera>& rig, const Params& params = {})
      : StereoPipeline(Rectification(rig, params.rectification), params) {}

  /// @brief As above, reusing an existing rectification (its options replace
  /// params.rectification).
  StereoPipeline(Rectification rectification, const Params& params)
      : params_(withRectification(params, rectification.options())),
        rect_(std::move(rectification)),
        range_(makeRange(rect_, params_.range)),
        matcher_(new DenseStereo(MatcherTraits::make(params_.matcher))),
        triangulator_(rect_.geometry(), rect_.T_vehicle_rect(), params_.triangulation,
                      rect_.size()) {
    const auto t0 = std::chrono::steady_clock::now();
    MatcherTraits::prepare(*matcher_, describeRectifiedPair(rect_), range_);
    build_ms_ =
        rect_.buildMilliseconds() +
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }

  StereoPipeline(const StereoPipeline&) = delete;
  StereoPipeline& operator=(const StereoPipeline&) = delete;
  StereoPipeline(StereoPipeline&&) noexcept = default;
  StereoPipeline& operator=(StereoPipeline&&) noexcept = default;

  /// @brief Processes one fisheye pair into `out` (whose buffers are reused).
  /// @param left, right source images of the rig's image size (InvalidArgument otherwise)
  void process(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
               Result& out) {
    using Clock = std::chrono::steady_clock;
    const auto ms = [](Clock::time_point a, Clock::time_point b) {
      return std::chrono::duration<double, std::milli>(b - a).count();
    };
    const auto t0 = Clock::now();
    prepareResult(out);
    rect_.remap(left, right, out.left.view(), out.right.view(), params_.fill);
    const auto t1 = Clock::now();
    match(out.left, out.right, out.disparity);
    const auto t2 = Clock::now();
    maskDisparity(out.disparity);
    takeConfidence(out.disparity, out.confidence);
    const auto t3 = Clock::now();
    triangulator_.run(out.disparity, out.left, out.cloud, out.depth, out.range, out.confidence);
    const auto t4 = Clock::now();
    out.frame = frames_++;
    out.timings.remap_ms = ms(t0, t1);
    out.timings.match_ms = ms(t1, t2);
    out.timings.mask_ms = ms(t2, t3);
    out.timings.triangulate_ms = ms(t3, t4);
    out.timings.total_ms = ms(t0, t4);
  }

  /// @brief Stage 2 alone on an already rectified pair of size(): the matcher's dense left
  /// disparity (before the lens mask of stage 3).
  void match(ImageView<const std::uint8_t> left_rect, ImageView<const std::uint8_t> right_rect,
             stereo::DisparityImage& out) {
    require(left_rect.width() == size().width && left_rect.height() == size().height &&
                right_rect.width() == size().width && right_rect.height() == size().height,
            "StereoPipeline::match: the rectified images are ", left_rect.width(), "x",
            left_rect.height(), " and ", right_rect.width(), "x", right_rect.height(),
            ", the pipeline's size ", size().width, "x", size().height);
    MatcherTraits::compute(*matcher_, left_rect, right_rect, range_, out);
  }

  /// processes into the pipeline's own result object and returns it (valid until the next
  /// call).
  const Result& process(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right) {
    process(left, right, result_);
    return result_;
  }

  /// @brief Sizes every buffer of `out` for this pipeline (process() does it too; call it
  /// once up front so that even the first frame into `out` does not allocate). Buffers that
  /// are (re)allocated here are also written once, so that the first frame does not pay for
  /// their page faults.
  void prepareResult(Result& out) const {
    const Size s = rect_.size();
    const bool images = out.left.size() != s;
    out.left.resize(s);
    out.right.resize(s);
    out.disparity.resize(s);
    out.confidence.resize(s);
    out.depth.resize(s);
    out.range.resize(s);
    if (images) {
      out.left.fill(0);
      out.right.fill(0);
      out.disparity.setInvalid();
      out.confidence.fill(0);
      out.depth.fill(0.f);
      out.range.fill(0.f);
    }
    const std::size_t n = std::size_t(s.width) * std::size_t(s.height);
    if (out.cloud.points.capacity() < n) {
      out.cloud.points.reserve(n);
      out.cloud.points.resize(n);  // value-initialised: touches the memory once
      out.cloud.points.clear();    // keeps the capacity
    }
  }

  const Params& params() const noexcept { return params_; }
  const Rectification& rectification() const noexcept { return rect_; }
  /// The rectified pair's geometry (Eq. 5 or Eq. 4): measure, triangulate, maxDisparity.
  Geometry geometry() const { return rect_.geometry(); }
  const Virtual& camera() const noexcept { return rect_.camera(); }
  Size size() const noexcept { return rect_.size(); }
  /// 255 where the rectified pixel of that side has a source in the lens.
  ImageView<const std::uint8_t> validMask(StereoSide s) const noexcept {
    return rect_.validMask(s);
  }
  /// The per-column search range (Section 5.1) the matcher was prepared with (RoadAligned
  /// searches its residual below it: RoadAligned::searchRange()).
  const stereo::DisparityRange& disparityRange() const noexcept { return range_; }
  DenseStereo& matcher() noexcept { return *matcher_; }
  const DenseStereo& matcher() const noexcept { return *matcher_; }
  const DisparityTriangulator<Geometry>& triangulator() const noexcept { return triangulator_; }
  /// Left rectified frame -> vehicle frame.
  const Eigen::Isometry3d& T_vehicle_rect() const noexcept { return rect_.T_vehicle_rect(); }
  /// Frames processed so far.
  std::uint64_t frames() const noexcept { return frames_; }
  /// Wall time of the construction (rectification tables, ranges, matcher set-up), ms.
  double buildMilliseconds() const noexcept { return build_ms_; }
  /// Working memory held by the matcher (its own report; tables and result buffers excluded).
  std::size_t matcherWorkspaceBytes() const { return MatcherTraits::workspaceBytes(*matcher_); }
  /// Name of the matcher family ("sgm", "hierarchical-zssd").
  static constexpr const char* matcherName() noexcept { return MatcherTraits::kName; }

 private:
  static Params withRectification(Params p, const RectificationOptions& r) {
    p.rectification = r;
    p.range.validate();
    p.triangulation.validate();
    return p;
  }

  static stereo::DisparityRange makeRange(const Rectification& rect,
                                          const DisparityRangeOptions& o) {
    return stereo::rangeFromMinDistance(rect.geometry(), rect.size().width, o.min_distance, 0,
                                        o.margin, o.max_disparities);
  }

  /// Stage 3 (see the file comment).
  void maskDisparity(stereo::DisparityImage& disp) const {
    const ImageView<const std::uint8_t> ml = rect_.validMask(StereoSide::kLeft);
    const ImageView<const std::uint8_t> mr = rect_.validMask(StereoSide::kRight);
    const int W = disp.width(), H = disp.height();
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          for (int y = y0; y < y1; ++y) {
            std::int16_t* d = disp.row(y);
            const std::uint8_t* l = ml.row(y);
            const std::uint8_t* r = mr.row(y);
            for (int x = 0; x < W; ++x) {
              if (d[x] == stereo::kInvalidDisparity) continue;
              // Right position x - d (1/16 px): footprint columns floor and floor + 1.
              const int xr16 = x * stereo::kDisparityScale - int(d[x]);
              const int x0 =
                  xr16 >= 0
                      ? xr16 >> stereo::kDisparityFracBits
                      : -((-xr16 + stereo::kDisparityScale - 1) >> stereo::kDisparityFracBits);
              const bool frac = (xr16 & (stereo::kDisparityScale - 1)) != 0;
              const int x1 = frac ? x0 + 1 : x0;
              const bool ok = l[x] != 0 && x0 >= 0 && x1 < W && r[x0] != 0 && r[x1] != 0;
              if (!ok) d[x] = stereo::kInvalidDisparity;
            }
          }
        },
        8);
  }

  /// The matcher's confidence where the masked map has a disparity (255 without one), else 0.
  void takeConfidence(const stereo::DisparityImage& disp, Image<std::uint8_t>& conf) const {
    const Image<std::uint8_t>* mc = denseConfidence(*matcher_);
    const bool usable = mc && mc->size() == disp.size();
    const int W = disp.width(), H = disp.height();
    for (int y = 0; y < H; ++y) {
      const std::int16_t* d = disp.row(y);
      const std::uint8_t* m = usable ? mc->row(y) : nullptr;
      std::uint8_t* c = conf.row(y);
      for (int x = 0; x < W; ++x)
        c[x] = d[x] == stereo::kInvalidDisparity ? std::uint8_t(0) : m ? m[x] : std::uint8_t(255);
    }
  }

  Params params_;
  Rectification rect_;
  stereo::DisparityRange range_;
  std::unique_ptr<DenseStereo> matcher_;  // on the heap: a matcher need not be movable
  DisparityTriangulator<Geometry> triangulator_;
  Result result_;
  std::uint64_t frames_ = 0;
  double build_ms_ = 0;
};

}  // namespace f6d
