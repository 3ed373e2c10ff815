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
/// Once per rig (constructor):
/// 1. RectificationMap<Camera, Virtual>: common orientation, virtual camera, remap tables and
///    the valid masks of both rectified images (paper Section 4).
/// 2. The disparity search range per column from the rectified geometry and a minimum distance
///    (Section 5.1: fewer disparities are needed towards the edges of a cylindrical image):
///    stereo::rangeFromMinDistance(geometry, width, min_distance, 0, margin, cap).
/// 3. The dense matcher (DenseStereoTraits<DenseStereo>::make), given the range and the left
///    valid mask; with Params::ground_shear also the road's disparity field
///    (ground_plane.hpp), whose gradient shears the census windows of the right image (SGM
///    with a census cost only); with Params::ground_warp the road's integer disparity g(x, y)
///    and the residual search range [dmin(x) - margin, dmax(x)) (SGM only).
/// 4. The triangulator (geometry, T_vehicle_rect, noise model, column tables). The buffers of
///    a result object are sized by prepareResult() (or by its first process()).
///
/// Per frame (process()), each stage timed in StereoTimings:
/// 1. remap:       both images into the rectified pair (fill value outside the lens);
/// 2. match:       dense left disparity; with Params::ground_warp the right image is first
///                 warped by the road, right_w(x, y) = right(x - g(x, y), y), the matcher
///                 finds the residual r (0 on the road: its smoothness term, checks and hole
///                 filling then work relative to the road), and d = r + g(x - round(r), y),
///                 at least the plain range's dmin(x) (nothing lies beyond infinity). Costs
///                 with setRightColumnShift (census, census+gradient and their cross
///                 aggregation) shift their right descriptors instead of matching a warped
///                 image, so that windows stay those of the unwarped image (fronto-parallel
///                 objects keep square windows); the result is the same relation. With
///                 Params::ground_prior (census SGM) the frame is matched twice: pass 1 on
///                 the warped right image gives the road plane of this frame
///                 (fitGroundPlane), pass 2 matches relative to that plane with the cost of
///                 its disparity lowered (CensusCost::setDisparityPrior). With
///                 Params::census_lens_step the census rows of each column are spaced by the
///                 lens's resolution there (CensusCost::setColumnSteps);
/// 3. mask:        disparities of pixels outside the left valid mask, or whose right bilinear
///                 footprint (columns floor(x - d) and floor(x - d) + 1) leaves the right valid
///                 mask, become invalid: invalid lens regions stay invalid through stereo;
/// 4. triangulate: depth and range images and the point cloud with covariances, in the left
///                 rectified frame and in the vehicle frame (triangulation.hpp).
///
/// Threading: the constructor and process() use f6d::numThreads() threads inside (results,
/// point order included, are identical for any thread count). A pipeline object is not
/// synchronised: one process() at a time; distinct objects are independent.
/// Memory: process() allocates nothing once the first frame has been processed into the same
/// result object (tested with a counting allocator); matcherWorkspaceBytes() reports the
/// matcher's working memory.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Cholesky>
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
#include "f6d/pipeline/ground_plane.hpp"
#include "f6d/pipeline/triangulation.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d {

// ---------------------------------------------------------------------------------------------
// Configuration concept
// ---------------------------------------------------------------------------------------------

namespace detail {

/// True when M's cost policy takes a right-window shear field (CensusCost::setRightShear).
template <class M, class = void>
struct HasRightShear : std::false_type {};
template <class M>
struct HasRightShear<
    M, std::void_t<decltype(std::declval<M&>().cost().setRightShear(
           std::declval<ImageView<const float>>(), std::declval<ImageView<const float>>()))>>
    : std::true_type {};

template <class M, class = void>
struct HasRightColumnShift : std::false_type {};
template <class M>
struct HasRightColumnShift<M, std::void_t<decltype(std::declval<M&>().cost().setRightColumnShift(
                                  std::declval<ImageView<const std::int16_t>>()))>>
    : std::true_type {};

template <class M, class = void>
struct HasColumnSteps : std::false_type {};
template <class M>
struct HasColumnSteps<
    M, std::void_t<decltype(std::declval<M&>().cost().setColumnSteps(
           std::declval<std::vector<std::uint8_t>>(), std::declval<std::vector<std::uint8_t>>()))>>
    : std::true_type {};

template <class M, class = void>
struct HasDisparityPrior : std::false_type {};
template <class M>
struct HasDisparityPrior<M, std::void_t<decltype(std::declval<M&>().cost().setDisparityPrior(
                                std::declval<ImageView<const float>>(), 0))>> : std::true_type {};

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

template <class V>
struct IsRectifiedCamera : std::false_type {};
template <typename S>
struct IsRectifiedCamera<Cylindrical<S>> : std::true_type {};
template <typename S>
struct IsRectifiedCamera<Pinhole<S>> : std::true_type {};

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
  Image<float> depth;                ///< Z in the left rectified frame (m), NaN: no point
  Image<float> range;                ///< distance from the left camera (m), NaN: no point
  PointCloud cloud;                  ///< raster order, rectified and vehicle coordinates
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
    MatcherParams matcher{};               ///< SGM / ZSSD parameters
    TriangulationOptions triangulation{};  ///< noise model, range filter
    std::uint8_t fill = 0;                 ///< grey value of rectified pixels outside the lens
    /// Census windows of the right image sheared by the disparity gradient of the road
    /// (`ground`, in the vehicle frame) wherever a pixel's ray meets it within
    /// `ground_max_range`: matches the road without the fronto-parallel bias (docs/pipeline.md;
    /// about 75 ms more per 1628 x 400 frame). SGM with a census cost only (InvalidArgument
    /// otherwise).
    bool ground_shear = false;
    /// Match relative to the road (see the file comment, per frame 2): the road's integer
    /// disparity is taken out of the right image (its descriptors shifted by the cost, or the
    /// image warped) so that the road has disparity 0 and the matcher's penalties, consistency
    /// checks and hole filling favour the road plane instead of fronto-parallel surfaces
    /// (docs/pipeline.md). `ground_warp_margin` disparities below the
    /// road are searched as well (a road lower than `ground`). SGM only, not together with
    /// ground_shear (InvalidArgument otherwise).
    bool ground_warp = false;
    int ground_warp_margin = 8;
    /// Census window rows spaced by the lens's resolution (0: off, the cost's own step): in
    /// column x the rows of the window are k(x) = max(1, round(lens_step * rows(x))) apart,
    /// rows(x) the rectified rows one source pixel spans there at the image's middle row (per
    /// camera; 1.8 in the middle of the paper's cylinder, 5 at 75 degrees azimuth). SGM with a
    /// census cost only (InvalidArgument otherwise).
    double census_lens_step = 0.0;
    /// Road prior (0: off; needs ground_warp with a census cost, InvalidArgument otherwise):
    /// each frame is matched twice. The first pass (no prior) gives the road plane of this
    /// frame: a robust fit (Tukey weights, in pixels of disparity) to the pixels whose
    /// disparity is within `ground_fit_tolerance` of the assumed road `ground`, so that pitch,
    /// roll and height changes of the vehicle are followed (roadPlane(); the assumed plane is
    /// kept when fewer than 1000 pixels support the fit or it moves by more than 5 degrees or
    /// 0.5 m). The second pass matches relative to that plane with the cost of its disparity
    /// lowered by up to `ground_prior` (CensusCost::setDisparityPrior): where the image does
    /// not tell, the road wins. About twice the matching time.
    int ground_prior = 0;
    double ground_fit_tolerance = 8.0;  ///< px
    GroundPlane ground{};
    double ground_max_range = 200.0;  ///< m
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
        matcher_(MatcherTraits::make(params_.matcher)),
        triangulator_(rect_.geometry(), rect_.T_vehicle_rect(), params_.triangulation,
                      rect_.size()) {
    const auto t0 = std::chrono::steady_clock::now();
    if (params_.ground_warp) {
      require(!params_.ground_shear,
              "StereoPipeline: ground_warp and ground_shear cannot be combined (the warp already "
              "aligns the road)");
      require(MatcherTraits::kSearchesRange,
              "StereoPipeline: ground_warp needs SGM (the matcher is '", MatcherTraits::kName,
              "')");
      require(params_.ground_warp_margin >= 0 && params_.ground_warp_margin <= 64,
              "StereoPipeline: ground_warp_margin must be in [0, 64], got ",
              params_.ground_warp_margin);
      groundDisparity(rect_.geometry(), rect_.T_vehicle_rect(), rect_.size(), params_.ground,
                      params_.ground_max_range, ground_);
      const int W = rect_.size().width, H = rect_.size().height;
      warp_.resize(W, H);
      setWarp(ground_.disparity.view());
      std::vector<int> lo(static_cast<std::size_t>(W)), hi(static_cast<std::size_t>(W));
      for (int x = 0; x < W; ++x) {
        lo[std::size_t(x)] = range_.dmin(x) - params_.ground_warp_margin;
        hi[std::size_t(x)] = range_.dmax(x);
      }
      range_ = stereo::DisparityRange::perColumn(std::move(lo), std::move(hi));
      if constexpr (detail::HasRightColumnShift<DenseStereo>::value) {
        matcher_.cost().setRightColumnShift(warp_.view());  // shifts its right descriptors
        shift_in_cost_ = true;
      } else {
        warped_right_.resize(W, H);  // warps the right image per frame
        warped_right_.fill(0);
      }
    }
    if (params_.ground_prior != 0) {
      require(params_.ground_warp, "StereoPipeline: ground_prior needs ground_warp");
      require(params_.ground_prior > 0, "StereoPipeline: ground_prior must be >= 0, got ",
              params_.ground_prior);
      require(params_.ground_fit_tolerance > 0.0 && params_.ground_fit_tolerance <= 64.0,
              "StereoPipeline: ground_fit_tolerance must be in (0, 64] px, got ",
              params_.ground_fit_tolerance);
      if constexpr (detail::HasDisparityPrior<DenseStereo>::value) {
        const int W = rect_.size().width, H = rect_.size().height;
        pass1_.resize(rect_.size());
        pass1_.setInvalid();
        warped_right_.resize(W, H);
        warped_right_.fill(0);
        prior_centre_.resize(W, H);
        prior_centre_.fill(0.f);
        fit_.reserve(rect_.size());
        frame_ground_ = ground_;
        road_plane_ = params_.ground;
        // Checks lambda against the cost's range now rather than in the first frame.
        matcher_.cost().setDisparityPrior(prior_centre_.view(), params_.ground_prior);
        matcher_.cost().setDisparityPrior({}, 0);
      } else {
        require(false,
                "StereoPipeline: ground_prior needs SGM with a census cost (the matcher "
                "is '",
                MatcherTraits::kName, "')");
      }
    }
    if (params_.census_lens_step > 0.0) {
      require(std::isfinite(params_.census_lens_step) && params_.census_lens_step <= 16.0,
              "StereoPipeline: census_lens_step must be in (0, 16], got ",
              params_.census_lens_step);
      if constexpr (detail::HasColumnSteps<DenseStereo>::value) {
        matcher_.cost().setColumnSteps(lensSteps(StereoSide::kLeft), lensSteps(StereoSide::kRight));
      } else {
        require(false,
                "StereoPipeline: census_lens_step needs SGM with a census cost (the "
                "matcher is '",
                MatcherTraits::kName, "')");
      }
    }
    if (params_.ground_shear) {
      if constexpr (detail::HasRightShear<DenseStereo>::value) {
        groundDisparity(rect_.geometry(), rect_.T_vehicle_rect(), rect_.size(), params_.ground,
                        params_.ground_max_range, ground_);
        matcher_.cost().setRightShear(ground_.gx.view(), ground_.gy.view());
      } else {
        require(false,
                "StereoPipeline: ground_shear needs SGM with a census cost (the matcher "
                "is '",
                MatcherTraits::kName, "')");
      }
    }
    MatcherTraits::prepare(matcher_, range_, rect_.validMask(StereoSide::kLeft));
    build_ms_ =
        rect_.buildMilliseconds() +
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }

  // Owns thread-using matchers and large tables: neither copied nor moved.
  StereoPipeline(const StereoPipeline&) = delete;
  StereoPipeline& operator=(const StereoPipeline&) = delete;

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
    const auto t3 = Clock::now();
    triangulator_.run(out.disparity, out.left, out.cloud, out.depth, out.range);
    const auto t4 = Clock::now();
    out.frame = frames_++;
    out.timings.remap_ms = ms(t0, t1);
    out.timings.match_ms = ms(t1, t2);
    out.timings.mask_ms = ms(t2, t3);
    out.timings.triangulate_ms = ms(t3, t4);
    out.timings.total_ms = ms(t0, t4);
  }

  /// @brief Stage 2 alone on an already rectified pair of size(): the dense left disparity,
  /// relative to the road and converted back with Params::ground_warp (before the lens mask
  /// of stage 3). Use this rather than matcher() directly, whose search range and cost are
  /// those of the residual with ground_warp.
  void match(ImageView<const std::uint8_t> left_rect, ImageView<const std::uint8_t> right_rect,
             stereo::DisparityImage& out) {
    require(left_rect.width() == size().width && left_rect.height() == size().height &&
                right_rect.width() == size().width && right_rect.height() == size().height,
            "StereoPipeline::match: the rectified images are ", left_rect.width(), "x",
            left_rect.height(), " and ", right_rect.width(), "x", right_rect.height(),
            ", the pipeline's size ", size().width, "x", size().height);
    if (params_.ground_warp) {
      if (shift_in_cost_) {
        if constexpr (detail::HasDisparityPrior<DenseStereo>::value) {
          if (params_.ground_prior > 0) {
            // Pass 1 relative to the assumed road, no prior; its road plane; pass 2 below.
            // Pass 1 on the warped right image: windows aligned with the road (not the
            // descriptor shift's unwarped windows, which see its slant: the road's disparity
            // would come out low by a fraction of a pixel and pull the fit).
            setWarp(ground_.disparity.view());
            matcher_.cost().setDisparityPrior({}, 0);
            matcher_.cost().setRightColumnShift({});
            warpRight(right_rect);
            MatcherTraits::compute(matcher_, left_rect, warped_right_, range_, pass1_);
            matcher_.cost().setRightColumnShift(warp_.view());
            unwarpDisparity(pass1_);
            fitRoad(pass1_);
            setWarp(frame_ground_.disparity.view(), &prior_centre_);
            matcher_.cost().setDisparityPrior(prior_centre_.view(), params_.ground_prior);
          }
        }
        MatcherTraits::compute(matcher_, left_rect, right_rect, range_, out);
      } else {
        warpRight(right_rect);
        MatcherTraits::compute(matcher_, left_rect, warped_right_, range_, out);
      }
      unwarpDisparity(out);
    } else {
      MatcherTraits::compute(matcher_, left_rect, right_rect, range_, out);
    }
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
    out.depth.resize(s);
    out.range.resize(s);
    if (images) {
      out.left.fill(0);
      out.right.fill(0);
      out.disparity.setInvalid();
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
  /// The per-column search range (Section 5.1); with Params::ground_warp that of the residual
  /// (margin disparities lower).
  const stereo::DisparityRange& disparityRange() const noexcept { return range_; }
  DenseStereo& matcher() noexcept { return matcher_; }
  const DenseStereo& matcher() const noexcept { return matcher_; }
  const DisparityTriangulator<Geometry>& triangulator() const noexcept { return triangulator_; }
  /// Left rectified frame -> vehicle frame.
  const Eigen::Isometry3d& T_vehicle_rect() const noexcept { return rect_.T_vehicle_rect(); }
  /// The road's disparity field (empty unless Params::ground_shear or ground_warp).
  const GroundDisparity& ground() const noexcept { return ground_; }
  /// The road's integer disparity g(x, y) of Params::ground_warp (0 where there is no road
  /// within ground_max_range; empty without ground_warp).
  ImageView<const std::int16_t> groundWarp() const noexcept { return warp_.view(); }
  /// The right rectified image warped by groundWarp() of the last frame (ground_warp with a
  /// cost that cannot shift its descriptors; empty otherwise).
  ImageView<const std::uint8_t> warpedRight() const noexcept { return warped_right_.view(); }
  /// Whether ground_warp shifts the cost's right descriptors (true) or warps the image.
  bool groundWarpInCost() const noexcept { return shift_in_cost_; }
  /// Frames processed so far.
  std::uint64_t frames() const noexcept { return frames_; }
  /// Wall time of the construction (rectification tables, ranges, matcher set-up), ms.
  double buildMilliseconds() const noexcept { return build_ms_; }
  /// Working memory held by the matcher (its own report; tables and result buffers excluded).
  std::size_t matcherWorkspaceBytes() const { return MatcherTraits::workspaceBytes(matcher_); }
  /// Name of the matcher family ("sgm", "hierarchical-zssd").
  static constexpr const char* matcherName() noexcept { return MatcherTraits::kName; }
  /// The road plane of the last frame (Params::ground_prior; else Params::ground), in the
  /// vehicle frame, and whether it was fitted (false: the assumed plane was kept).
  const GroundPlane& roadPlane() const noexcept { return road_plane_; }
  bool roadPlaneFitted() const noexcept { return road_fitted_; }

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

  /// warp_ = round(g) where g is finite, else 0; with `residual`, also the road's disparity
  /// relative to the warp, g - warp_, where the warp is positive (NaN elsewhere: no prior).
  void setWarp(ImageView<const float> g, Image<float>* residual = nullptr) {
    for (int y = 0; y < g.height(); ++y)
      for (int x = 0; x < g.width(); ++x) {
        const float v = g(x, y);
        const std::int16_t w = std::isfinite(v) ? std::int16_t(std::lround(v)) : std::int16_t(0);
        warp_(x, y) = w;
        if (residual)
          (*residual)(x, y) = w > 0 ? v - float(w) : std::numeric_limits<float>::quiet_NaN();
      }
  }

  /// Params::ground_prior: the road plane of pass 1 (fitGroundPlane) and frame_ground_.
  void fitRoad(const stereo::DisparityImage& d) {
    road_fitted_ =
        fitGroundPlane(rect_.geometry(), rect_.T_vehicle_rect(), d, params_.ground,
                       params_.ground_fit_tolerance, fit_, road_plane_, &ground_.disparity);
    if (!road_fitted_) road_plane_ = params_.ground;
    groundDisparity(rect_.geometry(), rect_.T_vehicle_rect(), size(), road_plane_,
                    params_.ground_max_range, frame_ground_);
  }

  /// Params::census_lens_step: per column of side s, the census row step.
  std::vector<std::uint8_t> lensSteps(StereoSide s) const {
    const int W = size().width;
    const double yc = 0.5 * (size().height - 1);
    std::vector<std::uint8_t> k(static_cast<std::size_t>(W), std::uint8_t(1));
    for (int x = 0; x < W; ++x) {
      Eigen::Vector2d a, b;
      if (!rect_.sourcePoint(s, Eigen::Vector2d(x, yc - 0.5), a) ||
          !rect_.sourcePoint(s, Eigen::Vector2d(x, yc + 0.5), b))
        continue;
      const double src_per_row = (b - a).norm();
      if (!(src_per_row > 1e-9)) continue;
      const long v = std::lround(params_.census_lens_step / src_per_row);
      k[std::size_t(x)] = std::uint8_t(std::clamp<long>(v, 1, stereo::kMaxCensusColumnStep));
    }
    return k;
  }

  /// Params::ground_warp: right_w(x, y) = right(clamp(x - g(x, y)), y).
  void warpRight(ImageView<const std::uint8_t> right) {
    const int W = right.width(), H = right.height();
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          for (int y = y0; y < y1; ++y) {
            const std::uint8_t* src = right.row(y);
            const std::int16_t* g = warp_.row(y);
            std::uint8_t* dst = warped_right_.row(y);
            for (int x = 0; x < W; ++x) dst[x] = src[std::clamp(x - int(g[x]), 0, W - 1)];
          }
        },
        8);
  }

  /// Params::ground_warp: residual r -> d = r + g(x - round(r), y) (the left pixel x with
  /// residual r met the warped right pixel x - r, which shows right(x - r - g(x - r))).
  void unwarpDisparity(stereo::DisparityImage& disp) const {
    const int W = disp.width(), H = disp.height();
    parallelForRange(
        0, H,
        [&](int y0, int y1) {
          for (int y = y0; y < y1; ++y) {
            std::int16_t* d = disp.row(y);
            const std::int16_t* g = warp_.row(y);
            for (int x = 0; x < W; ++x) {
              if (d[x] == stereo::kInvalidDisparity) continue;
              const int r = int(d[x]);
              // round(r) half up, as the hole classification does.
              const int ri = (r + stereo::kDisparityScale / 2) >> stereo::kDisparityFracBits;
              const int xw = std::clamp(x - ri, 0, W - 1);
              // Below the plain range (beyond infinity where there is no road): its bound.
              const int dmin =
                  (range_.dmin(x) + params_.ground_warp_margin) * stereo::kDisparityScale;
              d[x] = std::int16_t(std::max(r + int(g[xw]) * stereo::kDisparityScale, dmin));
            }
          }
        },
        8);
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

  Params params_;
  Rectification rect_;
  stereo::DisparityRange range_;
  DenseStereo matcher_;
  GroundDisparity ground_;    // the shear field the matcher's cost refers to (not moved)
  Image<std::int16_t> warp_;  // ground_warp: g(x, y)
  bool shift_in_cost_ = false;
  Image<std::uint8_t> warped_right_;  // ground_warp: the warped right image (reused)
  // ground_prior: first-pass disparity, fitted road, prior centres, fit samples (x, y, z, d).
  stereo::DisparityImage pass1_;
  GroundDisparity frame_ground_;
  GroundPlane road_plane_;
  bool road_fitted_ = false;
  Image<float> prior_centre_;
  GroundFitWorkspace fit_;
  DisparityTriangulator<Geometry> triangulator_;
  Result result_;
  std::uint64_t frames_ = 0;
  double build_ms_ = 0;
};

}  // namespace f6d
