#pragma once
/// @file
/// @brief SixDVision<Config>: the 6D Vision half of the paper's system (Section 6, Fig. 11)
/// composed at compile time -- fisheye pair -> rectification -> features tracked by KLT with
/// prediction -> per-feature disparity -> ego-motion -> one bank of 6D Kalman filters per
/// feature -> moving objects by clustering 6D vectors -- one call per stereo frame.
///
/// Composition. `Config` names one policy per stage; the members after Virtual are optional
/// and default to the library's choice (checkSixDVisionConfig<Config>() names a wrong one):
///
///     struct Car6D {
///       using Camera      = f6d::Equidistant<double>;                 // calibrated lens
///       using Virtual     = f6d::Cylindrical<double>;                 // rectified camera
///       using Measurement = f6d::filter::CylindricalMeasurement<float>;  // Eq. 5 (or
///                           // VirtualPinholeMeasurement: the paper's approximation;
///                           // PinholeMeasurement with Virtual = Pinhole)
///       static constexpr int kBankSize = 3;                           // filters per feature
///       // using DenseStereo = f6d::stereo::SemiGlobalMatcher<...>;   // optional: feature
///                           // disparities read from a dense map instead of sparse ZSSD
///     };
///     f6d::SixDVision<Car6D> vision(rig, params);       // tables, workspaces: once per rig
///     const f6d::SixDFrame& f = vision.process(left, right, t, &odometry);  // per frame
///
/// Per frame (process()), each stage timed in SixDTimings:
/// 1. remap:     both images into the rectified pair (RectificationMap, paper Section 4).
/// 2. track:     the left image's pyramid; every feature tracked from the previous frame by
///               pyramidal KLT, seeded by its predicted pixel: the chosen filter's state (or,
///               before a filter exists, the triangulated point taken as static) moved by the
///               predicted ego-motion (odometry when given, else the last estimate) and
///               projected through the measurement model; fewer pyramid levels are then used.
/// 3. detect:    Shi-Tomasi features refill where tracks were lost (inside the lens mask,
///               away from tracked features), denser around moving features (paper 6.1).
/// 4. disparity: one sub-pixel disparity per feature, tracked and new, in one call
///               (hierarchical ZSSD's per-point path, or the dense matcher's map when Config
///               names one).
/// 5. ego:       the rig's motion from the 3D points of features that were static so far
///               (weighted closed form in RANSAC, refined on the reprojection error), fused
///               with odometry when given; odometry alone when vision fails.
/// 6. filter:    every bank predicted with the ego-motion taken out and updated with (u, v, d);
///               a feature seen in two frames starts its bank (two-frame initialisation).
/// 7. objects:   6D vectors of features with enough updates clustered by position and velocity
///               direction; objects keep their identities from frame to frame.
///
/// Coordinates: features' states, objects and the ego-motion are in the paper's vehicle frame
/// (x left, y up, z forward, the rig's T_vehicle_left), velocities over ground in the current
/// vehicle frame's axes; pixels are those of the rectified left image.
///
/// Threading: the stages use f6d::numThreads() threads inside; results are identical for any
/// thread count. One process() at a time per object. Memory: per-frame buffers are members
/// sized once (features up to DetectorParams::max_features); process() reuses them.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "f6d/camera/concept.hpp"
#include "f6d/camera/cylindrical.hpp"
#include "f6d/camera/pinhole.hpp"
#include "f6d/camera/stereo_rig.hpp"
#include "f6d/core/error.hpp"
#include "f6d/filter/filter_bank.hpp"
#include "f6d/filter/measurement.hpp"
#include "f6d/image/image.hpp"
#include "f6d/motion/ego_motion.hpp"
#include "f6d/objects/clustering.hpp"
#include "f6d/pipeline/ground_plane.hpp"
#include "f6d/pipeline/presets.hpp"
#include "f6d/pipeline/stereo_pipeline.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/stereo/disparity.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"
#include "f6d/stereo/road_hypothesis.hpp"
#include "f6d/track/features.hpp"
#include "f6d/track/klt.hpp"

namespace f6d {

// ---------------------------------------------------------------------------------------------
// Configuration concept
// ---------------------------------------------------------------------------------------------

namespace detail {

template <class C, class = void>
struct SixDHasDense : std::false_type {};
template <class C>
struct SixDHasDense<C, std::void_t<typename C::DenseStereo>>
    : std::bool_constant<!std::is_void_v<typename C::DenseStereo>> {};

template <class C, class = void>
struct SixDHasMeasurement : std::false_type {};
template <class C>
struct SixDHasMeasurement<C, std::void_t<typename C::Measurement>> : std::true_type {};

template <class C, class = void>
struct SixDBankSize : std::integral_constant<int, 3> {};
template <class C>
struct SixDBankSize<C, std::void_t<decltype(C::kBankSize)>>
    : std::integral_constant<int, int(C::kBankSize)> {};

/// The default measurement model of a rectified camera: the full model of its images.
template <class Virtual>
struct DefaultMeasurement {
  using type = filter::CylindricalMeasurement<float>;
};
template <class S>
struct DefaultMeasurement<Pinhole<S>> {
  using type = filter::PinholeMeasurement<float>;
};

template <class C, bool = SixDHasMeasurement<C>::value>
struct SixDMeasurementOf {
  using type = typename C::Measurement;
};
template <class C>
struct SixDMeasurementOf<C, false> {
  using type = typename DefaultMeasurement<typename C::Virtual>::type;
};

/// The default bank of K filters: stationary, walking, vehicle, crossing (the first K).
template <int K>
std::array<filter::MotionHypothesis, K> defaultHypotheses() {
  const filter::MotionHypothesis all[4] = {filter::presets::stationary(),
                                           filter::presets::walking(), filter::presets::vehicle(),
                                           filter::presets::crossing(1.0f)};
  std::array<filter::MotionHypothesis, K> h{};
  for (int k = 0; k < K && k < 4; ++k) h[std::size_t(k)] = all[k];
  return h;
}

/// Parameters of the optional dense matcher (an empty struct without one).
struct SixDNoDenseParams {};
template <class C, bool = SixDHasDense<C>::value>
struct SixDDenseParams {
  using type = SixDNoDenseParams;
};
template <class C>
struct SixDDenseParams<C, true> {
  using type = typename DenseStereoTraits<typename C::DenseStereo>::Params;
};

/// StereoPipeline configuration of the optional dense stage.
template <class C>
struct SixDDenseConfig {
  using Camera = typename C::Camera;
  using Virtual = typename C::Virtual;
  using DenseStereo = typename C::DenseStereo;
};

}  // namespace detail

/// @brief Compile-time check of a SixDVision configuration; a failing static_assert names the
/// missing or unsuitable member. Use as `static_assert(f6d::checkSixDVisionConfig<Config>());`.
template <class Config>
constexpr bool checkSixDVisionConfig() {
  static_assert(detail::ConfigHasCamera<Config>::value,
                "SixDVision Config: missing `using Camera = ...;` (the source lens model, e.g. "
                "f6d::Equidistant<double>)");
  static_assert(detail::ConfigHasVirtual<Config>::value,
                "SixDVision Config: missing `using Virtual = ...;` (the rectified camera: "
                "f6d::Cylindrical<S> or f6d::Pinhole<S>)");
  if constexpr (detail::ConfigHasCamera<Config>::value && detail::ConfigHasVirtual<Config>::value) {
    using Virtual = typename Config::Virtual;
    using M = typename detail::SixDMeasurementOf<Config>::type;
    static_assert(filter::checkMeasurementModel<M>());
    static_assert(
        M::kCylindricalImages == RectificationMap<typename Config::Camera, Virtual>::kCylindrical,
        "SixDVision Config: the Measurement does not fit the rectified camera: "
        "CylindricalMeasurement and VirtualPinholeMeasurement need Virtual = "
        "f6d::Cylindrical<S>, PinholeMeasurement needs Virtual = f6d::Pinhole<S>");
    static_assert(
        detail::SixDBankSize<Config>::value >= 1 && detail::SixDBankSize<Config>::value <= 4,
        "SixDVision Config: kBankSize (filters per feature) must be in [1, 4]");
    if constexpr (detail::SixDHasDense<Config>::value)
      static_assert(checkDenseStereo<typename Config::DenseStereo>());
  }
  return true;
}

// ---------------------------------------------------------------------------------------------
// Per-frame input and output
// ---------------------------------------------------------------------------------------------

/// The vehicle's own motion sensors at a frame (paper 6.1: "inertial sensor data").
struct Odometry {
  double speed = 0;     ///< forward speed (m/s, vehicle +z)
  double yaw_rate = 0;  ///< rad/s about vehicle +y (positive turns left)
};

/// @brief The rules between the stages of SixDVision (each stage's own parameters are in its
/// own struct).
struct SixDOptions {
  std::uint8_t fill = 0;            ///< grey value of rectified pixels outside the lens
  int min_updates_for_objects = 2;  ///< filter updates before a feature's 6D vector is clustered
  /// @brief m above the road (vehicle y): lower 6D vectors are road surface and are not
  /// clustered. Road points whose disparity is too large by a factor 1/r appear h (1 - r)
  /// above the road (h: camera height, 1.25 m on the default rig); the per-point matcher's
  /// mismatches on the slanted road (r ~ 0.7) lift them by up to 0.4 m. Chosen by
  /// leave-one-scenario-out over the rendered sequences (docs/vision.md).
  float min_object_height = 0.4f;
  /// @brief Running NIS below which a feature's zero-velocity hypothesis (the bank's first, when
  /// its prior velocity is zero) still explains it: such a feature is static for the object
  /// stage whatever hypothesis the bank prefers; 0 = off (default). 7.81 (chi2(3) 95 %) removes
  /// about a fifth of the phantom objects and delays slow movers (pedestrians) by about 5
  /// frames (docs/vision.md).
  float stationary_nis = 0.f;
  /// @brief Per-point disparities below the horizon are checked against the road hypothesis
  /// (stereo/road_hypothesis.hpp: a window sheared like the road of the rig's plane, vehicle
  /// y = 0) and replaced by it where it explains the point better (sparse disparity only).
  bool road_hypothesis = true;
  float static_speed = 1.0f;          ///< m/s: features faster than this leave the ego-motion set
  int max_missed_disparities = 2;     ///< consecutive frames without a disparity before a drop
  int dense_radius = 24;              ///< px: half size of the denser detection square of a mover
  double odometry_speed_sigma = 0.1;  ///< m/s, of Odometry::speed
  double odometry_yaw_rate_sigma = 0.01;  ///< rad/s, of Odometry::yaw_rate

  void validate() const {
    require(min_updates_for_objects >= 1, "SixDOptions: min_updates_for_objects must be >= 1, got ",
            min_updates_for_objects);
    require(std::isfinite(min_object_height), "SixDOptions: min_object_height must be finite, got ",
            min_object_height);
    require(std::isfinite(stationary_nis) && stationary_nis >= 0.f,
            "SixDOptions: stationary_nis must be finite and >= 0, got ", stationary_nis);
    require(std::isfinite(static_speed) && static_speed > 0.f,
            "SixDOptions: static_speed must be positive, got ", static_speed);
    require(max_missed_disparities >= 0, "SixDOptions: max_missed_disparities must be >= 0, got ",
            max_missed_disparities);
    require(dense_radius >= 0 && dense_radius <= 512,
            "SixDOptions: dense_radius must be in [0, 512], got ", dense_radius);
    require(std::isfinite(odometry_speed_sigma) && odometry_speed_sigma > 0 &&
                std::isfinite(odometry_yaw_rate_sigma) && odometry_yaw_rate_sigma > 0,
            "SixDOptions: odometry sigmas must be positive");
  }
};

/// One tracked feature of a frame.
struct SixDFeature {
  std::uint32_t id = 0;                   ///< unique over the sequence
  Eigen::Vector2f pixel{0, 0};            ///< rectified left image (px)
  float disparity = 0;                    ///< px (0: none this frame)
  Eigen::Matrix<float, 6, 1> state;       ///< X, Y, Z, Vx, Vy, Vz (vehicle frame, over ground)
  Eigen::Matrix<float, 6, 6> covariance;  ///< of state
  int age = 0;                            ///< frames tracked (1: detected in this frame)
  int updates = 0;                        ///< filter updates so far (0: no filter yet)
  int filter = -1;                        ///< chosen hypothesis of the bank (-1: no filter)
  bool measured = false;                  ///< a disparity was found in this frame
};

/// Wall-clock time of every per-frame stage of the last process() (milliseconds).
struct SixDTimings {
  double remap_ms = 0;      ///< both images rectified
  double dense_ms = 0;      ///< dense matcher (0 without one)
  double track_ms = 0;      ///< pyramid + KLT with prediction
  double disparity_ms = 0;  ///< per-feature disparities (tracked and new features)
  double ego_ms = 0;        ///< ego-motion
  double filter_ms = 0;     ///< predict + update of every bank
  double objects_ms = 0;    ///< clustering and object tracking
  double detect_ms = 0;     ///< Shi-Tomasi refill
  double total_ms = 0;      ///< the whole process() call
};

/// @brief Everything SixDVision produces for one frame (reused from frame to frame).
struct SixDFrame {
  std::uint64_t frame = 0;                      ///< index (0 for the first processed)
  double time = 0;                              ///< s
  Image<std::uint8_t> left, right;              ///< rectified pair
  stereo::DisparityImage disparity;             ///< dense disparity (empty without a matcher)
  std::vector<SixDFeature> features;            ///< tracked features (new ones with age 1)
  std::vector<objects::TrackedObject> objects;  ///< moving objects
  motion::Motion ego;                           ///< T_curr_prev of this frame (vehicle frames)
  bool ego_from_vision = false;                 ///< false: odometry or the previous estimate
  SixDTimings timings;
};

// ---------------------------------------------------------------------------------------------
// The pipeline
// ---------------------------------------------------------------------------------------------

/// @brief The composed 6D Vision system (see the file comment).
template <class Config>
class SixDVision {
  static_assert(checkSixDVisionConfig<Config>());

 public:
  using Camera = typename Config::Camera;
  using Virtual = typename Config::Virtual;
  using Measurement = typename detail::SixDMeasurementOf<Config>::type;
  static constexpr int kBankSize = detail::SixDBankSize<Config>::value;
  static constexpr bool kDense = detail::SixDHasDense<Config>::value;
  using Rectification = RectificationMap<Camera, Virtual>;
  using Bank = filter::FilterBank<Measurement, kBankSize>;
  using Hypotheses = std::array<filter::MotionHypothesis, kBankSize>;
  using Vec2f = Eigen::Vector2f;
  using Vec3f = Eigen::Vector3f;

  /// Run-time parameters, one struct per stage.
  struct Params {
    RectificationOptions rectification{};  ///< size, field of view, orientation
    DisparityRangeOptions range{};         ///< per-column disparity range
    track::DetectorParams detector{};      ///< Shi-Tomasi (max_features: the feature budget)
    track::KltParams klt = defaultKlt();   ///< pyramidal KLT
    stereo::HierarchicalZssdParams zssd =
        presets::rectifiedFisheyeZssd();  ///< per-feature disparity
    stereo::RoadHypothesisParams road{};  ///< the road check of the per-feature disparity
    filter::MeasurementNoise noise{};     ///< sigma of u, v, d (px)
    /// The bank's motion models (default: stationary, walking, vehicle, crossing; the first K).
    Hypotheses hypotheses = detail::defaultHypotheses<kBankSize>();
    filter::BankParams bank = defaultBank();  ///< innovation memory, gate, choice
    motion::EgoMotionParams ego{};            ///< RANSAC, refinement
    objects::ClusterParams objects{};         ///< clustering, identities
    SixDOptions options{};                    ///< the rules between the stages
    /// The dense matcher's parameters when Config names a DenseStereo (else empty).
    typename detail::SixDDenseParams<Config>::type dense{};
  };

  /// @brief Builds every table and workspace for `rig`. Throws InvalidArgument for bad
  /// parameters (naming the field) or an unsuitable rig.
  explicit SixDVision(const StereoRig<Camera>& rig, const Params& params = {})
      : params_(validated(params)),
        rect_(std::make_unique<Rectification>(rig, params_.rectification)),
        dense_(makeDense(rect_, params_)),
        model_(Measurement::fromRectification(rectification(), params_.noise)),
        detector_(params_.detector),
        klt_(params_.klt),
        zssd_(params_.zssd),
        bank_(model_, params_.hypotheses, params_.bank),
        ego_(params_.ego),
        tracker_(params_.objects),
        stationary_first_(params_.hypotheses[0].velocity.isZero()) {
    const Size s = rectification().size();
    range_ = stereo::rangeFromMinDistance(rectification().geometry(), s.width,
                                          params_.range.min_distance, 0, params_.range.margin,
                                          params_.range.max_disparities);
    zssd_.setRange(range_);
    // Features need a disparity: valid in the left image, and the right match of a far point
    // inside the lens.
    const ImageView<const std::uint8_t> ml = rectification().validMask(StereoSide::kLeft);
    const ImageView<const std::uint8_t> mr = rectification().validMask(StereoSide::kRight);
    feature_mask_.resize(s);
    for (int y = 0; y < s.height; ++y) {
      const std::uint8_t* l = ml.row(y);
      const std::uint8_t* r = mr.row(y);
      std::uint8_t* o = feature_mask_.row(y);
      for (int x = 0; x < s.width; ++x) {
        const int xr = x - range_.dmin(x);  // the match of a far point
        o[x] = (l[x] != 0 && xr >= 0 && r[xr] != 0) ? 255 : 0;
      }
    }
    zssd_.setValidMask(ml);
    if (!kDense && params_.options.road_hypothesis)
      groundDisparity(rectification().geometry(), T_vehicle_rect(), s, GroundPlane{}, 200.0, road_);
    dense_mask_.resize(s);
    dense_mask_.fill(0);
    const int cap = params_.detector.max_features;
    slots_.resize(std::size_t(cap));
    free_.reserve(std::size_t(cap));
    for (int i = cap - 1; i >= 0; --i) free_.push_back(i);
    bank_.reserve(cap);
    ego_.reserve(cap);
    tracker_.reserve(cap);
    active_.reserve(std::size_t(cap));
    const std::size_t n = std::size_t(cap);
    pts_prev_.reserve(n);
    pts_pred_.reserve(n);
    pts_next_.reserve(n);
    status_.reserve(n);
    pd_.reserve(n);
    new_pts_.reserve(n);
    upd_slots_.reserve(n);
    upd_z_.reserve(n);
    dense_boxes_.reserve(n);
    e_prev_.reserve(n);
    e_curr_.reserve(n);
    e_cprev_.reserve(n);
    e_ccurr_.reserve(n);
    e_z_.reserve(n);
    vectors_.reserve(n);
    existing_.reserve(n);
  }

  SixDVision(const SixDVision&) = delete;
  SixDVision& operator=(const SixDVision&) = delete;
  SixDVision(SixDVision&&) noexcept = default;
  SixDVision& operator=(SixDVision&&) noexcept = default;

  /// @brief Processes one stereo frame into `out` (whose buffers are reused).
  /// @param left, right source images of the rig's image size
  /// @param time        time stamp (s), increasing from frame to frame
  /// @param odometry    the vehicle's speed and yaw rate at this frame, or nullptr
  void process(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right, double time,
               const Odometry* odometry, SixDFrame& out) {
    using Clock = std::chrono::steady_clock;
    const auto ms = [](Clock::time_point a, Clock::time_point b) {
      return std::chrono::duration<double, std::milli>(b - a).count();
    };
    require(std::isfinite(time), "SixDVision::process: time must be finite, got ", time);
    require(frames_ == 0 || time > last_time_, "SixDVision::process: time ", time,
            " s does not increase (previous frame at ", last_time_, " s)");
    if (odometry)
      require(std::isfinite(odometry->speed) && std::isfinite(odometry->yaw_rate),
              "SixDVision::process: odometry must be finite (speed ", odometry->speed,
              ", yaw rate ", odometry->yaw_rate, ")");
    const Size s = rectification().size();
    const auto t0 = Clock::now();
    out.left.resize(s);
    out.right.resize(s);
    rectification().remap(left, right, out.left.view(), out.right.view(), params_.options.fill);
    const auto t1 = Clock::now();
    if constexpr (kDense) {
      dense_->match(out.left, out.right, out.disparity);
    }
    const auto t2 = Clock::now();
    const bool first = frames_ == 0;
    const float dt = first ? 0.f : float(time - last_time_);

    // Predicted ego-motion for the tracker's seeds.
    motion::Motion predicted;
    bool have_prediction = false;
    if (!first) {
      if (odometry) {
        predicted = motion::motionFromOdometry(odometry->speed, odometry->yaw_rate, dt,
                                               params_.options.odometry_speed_sigma,
                                               params_.options.odometry_yaw_rate_sigma);
        have_prediction = true;
      } else if (last_ego_.valid && last_ego_.dt > 0) {
        predicted = scaleMotion(last_ego_, double(dt) / last_ego_.dt);
        have_prediction = true;
      }
    }

    // 2. Track.
    klt_.pushFrame(out.left);
    if (!first) trackFeatures(have_prediction, predicted, dt);
    const auto t3 = Clock::now();

    // 3. Refill where tracks were lost (before the disparities: one matching call for all).
    detectFeatures(out);
    const auto t4 = Clock::now();

    // 4. Disparities of every feature.
    measureFeatures(out);
    const auto t5 = Clock::now();

    // 5. Ego-motion.
    motion::Motion ego;
    bool ego_vision = false;
    if (!first) {
      ego_vision = estimateEgo(dt, ego);
      if (odometry) {
        // `predicted` is the odometry's motion over this frame's dt.
        ego = ego_vision ? motion::fuseMotion(ego, predicted) : predicted;
      } else if (!ego_vision) {
        ego = have_prediction ? predicted : identityMotion(dt);
      }
      last_ego_ = ego;
    }
    const auto t6 = Clock::now();

    // 6. Filters.
    if (!first) runFilters(ego, dt);
    const auto t7 = Clock::now();

    // 7. Objects.
    if (!first) {
      vectors_.clear();
      for (const int i : active_) {
        const Slot& sl = slots_[std::size_t(i)];
        if (!bank_.active(i) || bank_.updates(i) < params_.options.min_updates_for_objects)
          continue;
        if (stationary_first_ && params_.options.stationary_nis > 0.f && bank_.chosen(i) != 0 &&
            bank_.nis(i, 0) < params_.options.stationary_nis)
          continue;
        const Eigen::Matrix<float, 6, 1> x = bank_.state(i);
        if (x[1] < params_.options.min_object_height) continue;
        const Eigen::Matrix<float, 6, 6> P = bank_.covariance(i);
        objects::ObjectVector v;
        v.position = x.head<3>();
        v.velocity = x.tail<3>();
        v.position_cov = P.topLeftCorner<3, 3>();
        v.velocity_cov = P.bottomRightCorner<3, 3>();
        v.feature_id = sl.id;
        vectors_.push_back(v);
      }
      objects::EgoPath path;
      if (odometry) {
        path.speed = float(odometry->speed);
        path.yaw_rate = float(odometry->yaw_rate);
      } else {
        // Speed and yaw rate from the ego-motion (forward translation, yaw about +y).
        const Eigen::Isometry3d T_prev_curr = ego.T_curr_prev.inverse();
        path.speed = float(T_prev_curr.translation().z() / double(dt));
        const Eigen::Matrix3d R = T_prev_curr.linear();
        path.yaw_rate = float(std::atan2(R(0, 2), R(2, 2)) / double(dt));
      }
      tracker_.update(vectors_.data(), int(vectors_.size()), ego.T_curr_prev.cast<float>(), dt,
                      path, out.objects);
      // Objects the tracker coasts (not seen in this frame) keep their identity inside it but
      // are not reported.
      out.objects.erase(
          std::remove_if(out.objects.begin(), out.objects.end(),
                         [](const objects::TrackedObject& ob) { return ob.missed > 0; }),
          out.objects.end());
    } else {
      out.objects.clear();
    }
    const auto t8 = Clock::now();

    // Output.
    writeFeatures(out);
    out.frame = frames_++;
    out.time = time;
    out.ego = first ? identityMotion(0.0) : ego;
    out.ego_from_vision = ego_vision;
    last_time_ = time;
    out.timings.remap_ms = ms(t0, t1);
    out.timings.dense_ms = ms(t1, t2);
    out.timings.track_ms = ms(t2, t3);
    out.timings.detect_ms = ms(t3, t4);
    out.timings.disparity_ms = ms(t4, t5);
    out.timings.ego_ms = ms(t5, t6);
    out.timings.filter_ms = ms(t6, t7);
    out.timings.objects_ms = ms(t7, t8);
    out.timings.total_ms = ms(t0, t8);
  }

  /// processes into the pipeline's own frame object and returns it (valid until the next call).
  const SixDFrame& process(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
                           double time, const Odometry* odometry = nullptr) {
    process(left, right, time, odometry, frame_);
    return frame_;
  }

  /// Forgets every feature and object (the next frame starts like the first).
  void reset() {
    for (const int i : active_) {
      bank_.deactivate(i);
      free_.push_back(i);
    }
    active_.clear();
    tracker_.reset();
    frames_ = 0;
    last_ego_ = motion::Motion{};
  }

  const Params& params() const noexcept { return params_; }
  const Rectification& rectification() const noexcept {
    if constexpr (kDense)
      return dense_->rectification();
    else
      return *rect_;
  }
  const Measurement& measurement() const noexcept { return model_; }
  const Bank& bank() const noexcept { return bank_; }
  Size size() const noexcept { return rectification().size(); }
  /// Left rectified frame -> vehicle frame.
  const Eigen::Isometry3d& T_vehicle_rect() const noexcept {
    return rectification().T_vehicle_rect();
  }
  /// Pixels where features may be detected (left valid, right match inside the lens).
  ImageView<const std::uint8_t> featureMask() const noexcept { return feature_mask_.view(); }
  std::uint64_t frames() const noexcept { return frames_; }

 private:
  struct Slot {
    std::uint32_t id = 0;
    Vec2f pixel{0, 0};
    Vec3f z{0, 0, 0};       // model-space measurement of this frame
    Vec3f z_prev{0, 0, 0};  // of the previous frame
    bool has_z = false, has_z_prev = false;
    float disparity = 0;
    int age = 0;
    int missed = 0;  // consecutive frames without a disparity
  };

  /// Stricter than the tracker's own defaults: a drifting track makes a phantom velocity.
  static track::KltParams defaultKlt() {
    track::KltParams k;
    k.max_residual = 8.f;
    k.fb_threshold = 0.5f;
    return k;
  }

  static filter::BankParams defaultBank() {
    filter::BankParams b;
    b.choose_by_likelihood = true;  // NIS + ln det S: no bias towards the widest model
    return b;
  }

  static Params validated(const Params& p) {
    p.detector.validate();
    p.klt.validate();
    p.zssd.validate();
    p.road.validate();
    p.noise.validate();
    p.bank.validate();
    p.ego.validate();
    p.objects.validate();
    p.options.validate();
    p.range.validate();
    return p;
  }

  struct NoDense {};
  using DensePipeline =
      std::conditional_t<kDense, StereoPipeline<detail::SixDDenseConfig<Config>>, NoDense>;

  /// The dense stage takes over the rectification (one set of tables).
  static std::unique_ptr<DensePipeline> makeDense(std::unique_ptr<Rectification>& rect,
                                                  const Params& p) {
    if constexpr (kDense) {
      typename DensePipeline::Params sp;
      sp.rectification = p.rectification;
      sp.range = p.range;
      sp.matcher = p.dense;
      auto d = std::make_unique<DensePipeline>(std::move(*rect), sp);
      rect.reset();
      return d;
    } else {
      (void)rect;
      (void)p;
      return nullptr;
    }
  }

  static motion::Motion identityMotion(double dt) {
    motion::Motion m;
    m.T_curr_prev.setIdentity();
    m.covariance.setIdentity();
    m.covariance *= 1e6;
    m.dt = dt;
    m.valid = false;
    return m;
  }

  /// The motion `m` stretched to a time step f times as long (constant velocity and turn rate).
  static motion::Motion scaleMotion(const motion::Motion& m, double f) {
    motion::Motion r = m;
    const Eigen::AngleAxisd aa(m.T_curr_prev.linear());
    r.T_curr_prev.linear() = Eigen::AngleAxisd(aa.angle() * f, aa.axis()).toRotationMatrix();
    r.T_curr_prev.translation() = m.T_curr_prev.translation() * f;
    r.dt = m.dt * f;
    return r;
  }

  void releaseSlot(int i) {
    bank_.deactivate(i);
    free_.push_back(i);
  }

  /// Stage 2: KLT from the previous frame with predicted seeds.
  void trackFeatures(bool have_prediction, const motion::Motion& predicted, float dt) {
    const std::size_t n = active_.size();
    pts_prev_.resize(n);
    pts_pred_.resize(n);
    pts_next_.resize(n);
    status_.resize(n);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const Eigen::Isometry3f T = predicted.T_curr_prev.cast<float>();
    for (std::size_t k = 0; k < n; ++k) {
      const int i = active_[k];
      const Slot& sl = slots_[std::size_t(i)];
      pts_prev_[k] = sl.pixel;
      pts_pred_[k] = Vec2f(nan, nan);
      if (!have_prediction) continue;
      Vec3f p;
      if (bank_.active(i)) {
        const Eigen::Matrix<float, 6, 1> x = bank_.state(i);
        p = T * (x.head<3>() + x.tail<3>() * dt);
      } else if (sl.has_z) {
        if (!model_.triangulate(sl.z, p)) continue;
        p = T * p;  // taken as static until its filter says otherwise
      } else {
        continue;
      }
      Vec2f uv;
      if (model_.toImage(p, uv) && uv.allFinite()) pts_pred_[k] = uv;
    }
    klt_.track(pts_prev_.data(), have_prediction ? pts_pred_.data() : nullptr, n, pts_next_.data(),
               status_.data());
    // Keep the tracked ones (order of active_ preserved).
    std::size_t w = 0;
    const ImageView<const std::uint8_t> mask = feature_mask_.view();
    for (std::size_t k = 0; k < n; ++k) {
      const int i = active_[k];
      Slot& sl = slots_[std::size_t(i)];
      const Vec2f q = pts_next_[k];
      const int xi = int(std::lround(q.x())), yi = int(std::lround(q.y()));
      const bool ok =
          status_[k] == track::TrackStatus::kTracked && mask.contains(xi, yi) && mask(xi, yi) != 0;
      if (!ok) {
        releaseSlot(i);
        continue;
      }
      sl.pixel = q;
      sl.z_prev = sl.z;
      sl.has_z_prev = sl.has_z;
      sl.has_z = false;
      ++sl.age;
      active_[w++] = i;
    }
    active_.resize(w);
  }

  /// Stage 3 for the slots in `list` (indices into slots_): disparity, z.
  void measureSlots(const std::vector<int>& list, const SixDFrame& out) {
    const std::size_t n = list.size();
    pts_prev_.resize(n);
    for (std::size_t k = 0; k < n; ++k) pts_prev_[k] = slots_[std::size_t(list[k])].pixel;
    pd_.resize(n);
    if constexpr (kDense) {
      for (std::size_t k = 0; k < n; ++k) {
        const Vec2f q = pts_prev_[k];
        const int xi = int(std::lround(q.x())), yi = int(std::lround(q.y()));
        stereo::PointDisparity r;
        if (xi >= 0 && yi >= 0 && xi < out.disparity.width() && yi < out.disparity.height()) {
          const std::int16_t d16 = out.disparity.raw(xi, yi);
          if (d16 != stereo::kInvalidDisparity && d16 > 0) {
            r.disparity16 = d16;
            r.disparity = float(d16) / float(stereo::kDisparityScale);
            r.status = stereo::ZssdStatus::Valid;
          }
        }
        pd_[k] = r;
      }
    } else {
      (void)out;
      zssd_.matchPoints(out.left, out.right, pts_prev_.data(), n, pd_.data());
      if (params_.options.road_hypothesis) checkRoad(out, n);
    }
    for (std::size_t k = 0; k < n; ++k) {
      Slot& sl = slots_[std::size_t(list[k])];
      sl.has_z = false;
      sl.disparity = 0;
      if (!pd_[k].valid() || !(pd_[k].disparity > 0.f)) {
        ++sl.missed;
        continue;
      }
      const Vec3f zi(sl.pixel.x(), sl.pixel.y(), pd_[k].disparity);
      Vec3f z;
      if (!model_.fromImage(zi, z)) {
        ++sl.missed;
        continue;
      }
      sl.z = z;
      sl.has_z = true;
      sl.disparity = pd_[k].disparity;
      sl.missed = 0;
    }
  }

  /// The road hypothesis of every valid per-point disparity in pd_ (points pts_prev_).
  void checkRoad(const SixDFrame& out, std::size_t n) {
    const ImageView<const std::uint8_t> l = out.left.view(), r = out.right.view();
    const ImageView<const float> g = road_.disparity.view();
    const stereo::RoadHypothesisParams& rp = params_.road;
    parallelForRange(
        0, int(n),
        [&](int b, int e) {
          for (int k = b; k < e; ++k) {
            stereo::PointDisparity& pd = pd_[std::size_t(k)];
            if (!pd.valid()) continue;
            const Vec2f q = pts_prev_[std::size_t(k)];
            const stereo::RoadHypothesisResult h =
                stereo::checkRoadHypothesis(l, r, g, q.x(), q.y(), pd.disparity, rp);
            if (!h.on_road) continue;
            pd.disparity = h.disparity;
            pd.disparity16 =
                std::int16_t(std::lround(h.disparity * float(stereo::kDisparityScale)));
          }
        },
        64);
  }

  void measureFeatures(const SixDFrame& out) {
    measureSlots(active_, out);
    // Features without a disparity for too long are dropped.
    std::size_t w = 0;
    for (const int i : active_) {
      if (slots_[std::size_t(i)].missed > params_.options.max_missed_disparities) {
        releaseSlot(i);
        continue;
      }
      active_[w++] = i;
    }
    active_.resize(w);
  }

  /// Stage 4: ego-motion from the features that have been static so far.
  bool estimateEgo(float dt, motion::Motion& ego) {
    e_prev_.clear();
    e_curr_.clear();
    e_cprev_.clear();
    e_ccurr_.clear();
    e_z_.clear();
    const float vmax = params_.options.static_speed;
    for (const int i : active_) {
      const Slot& sl = slots_[std::size_t(i)];
      if (!sl.has_z || !sl.has_z_prev) continue;
      if (bank_.active(i) && bank_.updates(i) >= 3 &&
          bank_.state(i).template tail<3>().norm() > vmax)
        continue;
      Vec3f a, b;
      Eigen::Matrix3f Ca, Cb;
      if (!model_.triangulate(sl.z_prev, a, &Ca) || !model_.triangulate(sl.z, b, &Cb)) continue;
      if (!(a.allFinite() && b.allFinite() && Ca.allFinite() && Cb.allFinite())) continue;
      e_prev_.push_back(a);
      e_curr_.push_back(b);
      e_cprev_.push_back(Ca);
      e_ccurr_.push_back(Cb);
      e_z_.push_back(sl.z);
    }
    const int n = int(e_prev_.size());
    if (n < params_.ego.min_inliers) return false;
    return ego_.estimate(model_, e_prev_.data(), e_cprev_.data(), e_curr_.data(), e_ccurr_.data(),
                         e_z_.data(), n, double(dt), ego);
  }

  /// Stage 5: predict every bank, initialise two-frame features, update the rest.
  void runFilters(const motion::Motion& ego, float dt) {
    const Eigen::Isometry3f T = ego.T_curr_prev.cast<float>();
    bank_.predict(T, dt);
    upd_slots_.clear();
    upd_z_.clear();
    for (const int i : active_) {
      const Slot& sl = slots_[std::size_t(i)];
      if (!sl.has_z) continue;
      if (bank_.active(i)) {
        upd_slots_.push_back(i);
        upd_z_.push_back(sl.z);
      } else if (sl.has_z_prev) {
        bank_.initialize(i, sl.z_prev, sl.z, T, dt);
      }
    }
    bank_.update(upd_slots_.data(), upd_z_.data(), int(upd_slots_.size()));
  }

  /// Stage 3: new features where tracks were lost, denser around moving features.
  void detectFeatures(SixDFrame& out) {
    const int cap = params_.detector.max_features;
    const int want = std::min<int>(cap - int(active_.size()), int(free_.size()));
    existing_.clear();
    for (const int i : active_) existing_.push_back(slots_[std::size_t(i)].pixel);
    // Dense mask: squares around features whose filter says they move.
    const Size s = size();
    ImageView<std::uint8_t> dm = dense_mask_.view();
    for (const auto& r : dense_boxes_) {
      for (int y = r[1]; y < r[3]; ++y) std::fill(dm.row(y) + r[0], dm.row(y) + r[2], 0);
    }
    dense_boxes_.clear();
    const int rad = params_.options.dense_radius;
    for (const int i : active_) {
      if (!bank_.active(i) || bank_.updates(i) < params_.options.min_updates_for_objects) continue;
      if (bank_.state(i).template tail<3>().norm() < params_.objects.min_speed) continue;
      const Slot& sl = slots_[std::size_t(i)];
      const int x = int(sl.pixel.x()), y = int(sl.pixel.y());
      const std::array<int, 4> r{std::max(0, x - rad), std::max(0, y - rad),
                                 std::min(s.width, x + rad + 1), std::min(s.height, y + rad + 1)};
      if (r[0] >= r[2] || r[1] >= r[3]) continue;
      for (int yy = r[1]; yy < r[3]; ++yy) std::fill(dm.row(yy) + r[0], dm.row(yy) + r[2], 255);
      dense_boxes_.push_back(r);  // at most one per feature: reserved
    }
    if (want <= 0) return;
    detector_.detect(out.left, feature_mask_.view(), dense_mask_.view(), existing_.data(),
                     existing_.size(), want, new_pts_);
    for (const Vec2f& q : new_pts_) {
      if (free_.empty()) break;
      const int i = free_.back();
      free_.pop_back();
      Slot& sl = slots_[std::size_t(i)];
      sl = Slot{};
      sl.id = next_id_++;
      sl.pixel = q;
      sl.age = 1;
      active_.push_back(i);
    }
  }

  void writeFeatures(SixDFrame& out) const {
    out.features.resize(active_.size());
    for (std::size_t k = 0; k < active_.size(); ++k) {
      const int i = active_[k];
      const Slot& sl = slots_[std::size_t(i)];
      SixDFeature& f = out.features[k];
      f.id = sl.id;
      f.pixel = sl.pixel;
      f.disparity = sl.has_z ? sl.disparity : 0.f;
      f.age = sl.age;
      f.measured = sl.has_z;
      if (bank_.active(i)) {
        f.state = bank_.state(i);
        f.covariance = bank_.covariance(i);
        f.updates = bank_.updates(i);
        f.filter = bank_.chosen(i);
      } else {
        f.state.setZero();
        f.covariance.setZero();
        f.updates = 0;
        f.filter = -1;
        Vec3f p;
        Eigen::Matrix3f C;
        if (sl.has_z && model_.triangulate(sl.z, p, &C)) {
          f.state.head<3>() = p;
          f.covariance.topLeftCorner<3, 3>() = C;
        }
        f.covariance.bottomRightCorner<3, 3>().diagonal().setConstant(
            std::numeric_limits<float>::infinity());
      }
    }
  }

  Params params_;
  std::unique_ptr<Rectification> rect_;  // without a dense stage (which then owns it)
  std::unique_ptr<DensePipeline> dense_;
  Measurement model_;
  track::ShiTomasiDetector detector_;
  track::PyramidalKlt klt_;
  stereo::HierarchicalZssd zssd_;
  Bank bank_;
  motion::EgoMotionEstimator ego_;
  objects::ObjectTracker tracker_;
  stereo::DisparityRange range_;
  GroundDisparity road_;  // the rig's road (sparse disparity's road hypothesis)
  Image<std::uint8_t> feature_mask_, dense_mask_;
  std::vector<std::array<int, 4>> dense_boxes_;

  std::vector<Slot> slots_;
  std::vector<int> free_, active_;
  std::uint32_t next_id_ = 1;
  std::vector<Vec2f> pts_prev_, pts_pred_, pts_next_, new_pts_, existing_;
  std::vector<track::TrackStatus> status_;
  std::vector<stereo::PointDisparity> pd_;
  std::vector<int> upd_slots_;
  std::vector<Vec3f> upd_z_, e_prev_, e_curr_, e_z_;
  std::vector<Eigen::Matrix3f> e_cprev_, e_ccurr_;
  std::vector<objects::ObjectVector> vectors_;
  bool stationary_first_ = false;  // the bank's first hypothesis has a zero prior velocity
  motion::Motion last_ego_;
  double last_time_ = 0;
  std::uint64_t frames_ = 0;
  SixDFrame frame_;
};

}  // namespace f6d
