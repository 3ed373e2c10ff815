#pragma once
/// @file
/// @brief `RoadAligned<Matcher>`: a dense matcher that matches relative to the road, named by a
/// pipeline Config like any other matcher:
///
///     using DenseStereo = f6d::RoadAligned<f6d::stereo::SemiGlobalMatcher<Cost, 8>>;
///
/// How the road is taken out is chosen by the matcher's cost type, at compile time:
///
/// | cost of the inner SGM                        | per frame                                  |
/// |----------------------------------------------|--------------------------------------------|
/// | ShearedCensusCost (cost/sheared_census.hpp)  | right census windows sheared by the road's |
/// |                                              | disparity gradient; the plain range        |
/// | one with setRightColumnShift (CensusCost,    | right descriptors shifted by the road's    |
/// | CensusGradientCost, their CrossAggregated-   | integer disparity g(x, y): the residual r  |
/// | Cost)                                        | is matched, d = r + g(x - round r, y)      |
/// | any other (e.g. MutualInformationCost)       | the right image warped by g, the same      |
/// |                                              | relation                                   |
/// | DisparityPriorCost<Base> (Base shifts)       | two passes: pass 1 (no prior, warped right |
/// |                                              | image) gives this frame's road plane       |
/// |                                              | (fitGroundPlane); pass 2 matches relative  |
/// |                                              | to it with its disparity favoured          |
///
/// Warp (shift or image). The road's integer disparity g(x, y) = round(d_g(x, y))
/// (groundDisparity of RoadParams::plane within max_range; 0 where there is no road) is taken
/// out of the right image, right_w(x, y) = right(x - g(x, y), y), so that the road has
/// disparity 0 and the SGM's penalties, consistency checks and hole filling work relative to
/// the road instead of favouring fronto-parallel surfaces. The residual r is searched in
/// [dmin(x) - margin, dmax(x)) (the plain range of prepare() lowered by RoadParams::margin: a
/// road lower than the plane) and converted back, d = r + g(x - round(r), y) (round half up),
/// at least the plain dmin(x) (nothing lies beyond infinity). A cost that shifts its right
/// descriptors keeps the windows of the unwarped image (fronto-parallel objects keep square
/// windows); matching a warped image gives the same relation with the windows of the warped
/// one.
///
/// Prior. With DisparityPriorCost<Base> every frame is matched twice. Pass 1 on the right image
/// warped by the assumed road (windows aligned with the road: the descriptor shift's unwarped
/// windows see its slant, so that its disparity would come out low by a fraction of a pixel
/// and pull the fit) gives the road plane of this frame: a robust fit (Tukey weights, in
/// pixels of disparity) to the pixels within RoadParams::fit_tolerance of the assumed road, so
/// that pitch, roll and height changes of the vehicle are followed (roadPlane(); the assumed
/// plane is kept when fewer than 1000 pixels support the fit or it moves by more than 5
/// degrees or 0.5 m). Pass 2 matches relative to that plane (its rounded disparity as the
/// shift) with the cost of its residual disparity lowered by up to RoadParams::prior_weight
/// (DisparityPriorCost::setFavouredDisparity): where the image does not tell, the road wins.
/// About twice the matching time. With RoadPriorTracked (the second template argument) one
/// pass per frame: the plane fitted to the previous frame's result (moved by predictRoad() when
/// the vehicle's motion is known) is the one favoured; the first frame (and the one after a
/// failed fit or resetRoad()) takes the two passes. With RoadPriorHalfResolution pass 1 runs at
/// half resolution (pyrDown of both images, half the disparities), then one full pass.
///
/// Rules between the choices are compile-time: the matcher must search a per-column range and
/// expose its cost (SemiGlobalMatcher); a prior needs a cost that shifts its descriptors and no
/// shear. A failing static_assert says which.
///
/// Threading: compute() uses f6d::numThreads() threads (results independent of the count);
/// one compute() at a time per object. Memory: prepare() sizes every buffer; compute()
/// allocates nothing once the inner matcher has seen the first frame. The views the cost is
/// given (shear field, column shift, favoured disparity) refer to this object's own images
/// and are set again before every match.

#include <algorithm>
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

#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/image/image.hpp"
#include "f6d/image/pyramid.hpp"
#include "f6d/pipeline/dense_stereo.hpp"
#include "f6d/pipeline/ground_plane.hpp"
#include "f6d/stereo/cost/concept.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d {

/// The road of RoadAligned (see the file comment).
struct RoadParams {
  GroundPlane plane{};         ///< the assumed road, vehicle frame (StereoRig: y up, y = 0)
  double max_range = 200.0;    ///< farthest road point used (m)
  int margin = 8;              ///< disparities searched below the road (warp), 0..64
  int prior_weight = 4;        ///< largest cost reduction at the fitted road (prior), >= 1
  double fit_tolerance = 8.0;  ///< px from the assumed road to take part in the fit, (0, 64]

  /// Throws InvalidArgument naming the offending field.
  void validate() const {
    require(max_range > 0.0, "RoadParams: max_range must be positive, got ", max_range);
    require(margin >= 0 && margin <= 64, "RoadParams: margin must be in [0, 64], got ", margin);
    require(prior_weight >= 1, "RoadParams: prior_weight must be >= 1, got ", prior_weight);
    require(fit_tolerance > 0.0 && fit_tolerance <= 64.0,
            "RoadParams: fit_tolerance must be in (0, 64] px, got ", fit_tolerance);
  }
};

namespace detail {

/// The matcher's cost type (void when it has no cost()).
template <class M, class = void>
struct MatcherCost {
  using type = void;
};
template <class M>
struct MatcherCost<M, std::void_t<decltype(std::declval<M&>().cost())>> {
  using type = std::decay_t<decltype(std::declval<M&>().cost())>;
};

template <class M, class = void>
struct SearchesRange : std::false_type {};
template <class M>
struct SearchesRange<M, std::void_t<decltype(DenseStereoTraits<M>::kSearchesRange)>>
    : std::bool_constant<DenseStereoTraits<M>::kSearchesRange> {};

/// The rectified geometry as the per-frame road fit needs it, behind one virtual call per
/// frame (RoadAligned<M> is not a template of the geometry).
class RoadGeometry {
 public:
  virtual ~RoadGeometry() = default;
  virtual void field(const GroundPlane& plane, double max_range, GroundDisparity& out) const = 0;
  virtual bool fit(const stereo::DisparityImage& d, const GroundPlane& assumed, double tolerance,
                   GroundFitWorkspace& ws, GroundPlane& out,
                   const Image<float>* assumed_field) const = 0;
};

template <class Geometry>
class RoadGeometryOf final : public RoadGeometry {
 public:
  RoadGeometryOf(const Geometry& g, const Eigen::Isometry3d& T, Size size)
      : geometry_(g), T_(T), size_(size) {}
  void field(const GroundPlane& plane, double max_range, GroundDisparity& out) const override {
    groundDisparity(geometry_, T_, size_, plane, max_range, out);
  }
  bool fit(const stereo::DisparityImage& d, const GroundPlane& assumed, double tolerance,
           GroundFitWorkspace& ws, GroundPlane& out,
           const Image<float>* assumed_field) const override {
    return fitGroundPlane(geometry_, T_, d, assumed, tolerance, ws, out, assumed_field);
  }

 private:
  Geometry geometry_;
  Eigen::Isometry3d T_;
  Size size_;
};

}  // namespace detail

/// RoadAligned's second argument, with a DisparityPriorCost: the road it favours is fitted to
/// this frame by a first pass, every frame matched twice (the default).
struct RoadPriorTwoPass {};
/// ... or fitted to the previous frame's result, one pass per frame: the plane is tracked
/// (moved by RoadAligned::predictRoad when the vehicle's motion is known). The first frame,
/// the frame after resetRoad() and the frame after a failed fit are matched twice, as
/// RoadPriorTwoPass does.
struct RoadPriorTracked {};
/// ... or fitted to this frame by a first pass at half resolution (pyrDown of the left image
/// and of the right image warped by the assumed road, half the disparities: about an eighth of
/// the full pass), then one full pass: a frame's own road at little more than one pass.
struct RoadPriorHalfResolution {};

/// True when M can be wrapped by RoadAligned: it searches the per-column range it is given and
/// exposes its cost (SemiGlobalMatcher).
template <class M>
inline constexpr bool kRoadAlignable =
    detail::SearchesRange<M>::value && !std::is_void_v<typename detail::MatcherCost<M>::type>;

/// @brief A matcher that matches relative to the road (see the file comment).
/// @tparam Matcher a dense matcher with a DenseStereoTraits specialisation that searches the
///   per-column range and has cost() (f6d::stereo::SemiGlobalMatcher<Cost, Paths>)
/// @tparam Prior RoadPriorTwoPass, RoadPriorHalfResolution or RoadPriorTracked (with a
///   DisparityPriorCost)
template <class Matcher, class Prior = RoadPriorTwoPass>
class RoadAligned {
  static_assert(kRoadAlignable<Matcher>,
                "RoadAligned<M>: M must search the per-column range it is given and expose its "
                "cost() (f6d::stereo::SemiGlobalMatcher<Cost, Paths>); a local matcher such as "
                "HierarchicalZssd cannot match relative to the road");

 public:
  using InnerMatcher = Matcher;
  using Inner = DenseStereoTraits<Matcher>;
  using Cost = typename detail::MatcherCost<Matcher>::type;
  /// The road is taken out by shearing the right windows (ShearedCensusCost).
  static constexpr bool kShear = stereo::detail::HasRightShear<Cost>::value;
  /// ... by shifting the right descriptors (census, census + gradient and their aggregation).
  static constexpr bool kShiftInCost = !kShear && stereo::detail::HasRightColumnShift<Cost>::value;
  /// Two passes with this frame's road plane favoured in the second (DisparityPriorCost).
  static constexpr bool kPrior = stereo::detail::HasFavouredDisparity<Cost>::value;
  static_assert(!(kPrior && kShear),
                "RoadAligned: a DisparityPriorCost cannot be combined with a ShearedCensusCost "
                "(the prior is the road's disparity relative to the warp; a shear has none)");
  static_assert(!kPrior || kShiftInCost,
                "RoadAligned: the road prior (DisparityPriorCost<Base>) needs a Base that shifts "
                "its right descriptors (setRightColumnShift: CensusCost, CensusGradientCost)");
  static_assert(std::is_same_v<Prior, RoadPriorTwoPass> ||
                    std::is_same_v<Prior, RoadPriorTracked> ||
                    std::is_same_v<Prior, RoadPriorHalfResolution>,
                "RoadAligned<M, Prior>: Prior is RoadPriorTwoPass, RoadPriorTracked or "
                "RoadPriorHalfResolution");
  /// One pass per frame with the road tracked from the previous frame.
  static constexpr bool kTracked = std::is_same_v<Prior, RoadPriorTracked>;
  /// This frame's road from a half-resolution first pass.
  static constexpr bool kCoarse = std::is_same_v<Prior, RoadPriorHalfResolution>;
  static_assert(!(kTracked || kCoarse) || kPrior,
                "RoadAligned<M, RoadPriorTracked / RoadPriorHalfResolution>: the road is only "
                "favoured with a prior (M's cost a DisparityPriorCost<Base>)");

  /// The inner matcher's parameters (for SGM: sgm, cost) and the road's.
  struct Params : Inner::Params {
    RoadParams road{};
  };

  /// Throws InvalidArgument for bad parameters.
  explicit RoadAligned(const Params& p = {}) : matcher_(Inner::make(p)), road_(p.road) {
    road_.validate();
    if constexpr (kCoarse) coarse_.reset(new Matcher(Inner::make(p)));
  }

  /// @brief Once per rig: the road's disparity field (and integer warp), the residual range,
  /// every buffer; then the inner matcher's prepare with the range it will search.
  /// Throws InvalidArgument (e.g. a prior weight above the cost's maxCost()).
  template <class Geometry>
  void prepare(const RectifiedPairInfo<Geometry>& pair, const stereo::DisparityRange& range) {
    require(range.width() == pair.size.width, "RoadAligned::prepare: the range has ", range.width(),
            " columns, the images ", pair.size.width);
    size_ = pair.size;
    const int W = size_.width, H = size_.height;
    road_geometry_ = std::make_unique<detail::RoadGeometryOf<Geometry>>(
        pair.geometry, pair.T_vehicle_rect, pair.size);
    road_geometry_->field(road_.plane, road_.max_range, ground_);
    plain_ = range;
    if constexpr (kShear) {
      search_ = range;
    } else {
      warp_.resize(W, H);
      setWarp(ground_.disparity.view());
      std::vector<int> lo(static_cast<std::size_t>(W)), hi(static_cast<std::size_t>(W));
      for (int x = 0; x < W; ++x) {
        lo[std::size_t(x)] = range.dmin(x) - road_.margin;
        hi[std::size_t(x)] = range.dmax(x);
      }
      search_ = stereo::DisparityRange::perColumn(std::move(lo), std::move(hi));
      if constexpr (!kShiftInCost || kPrior) {
        warped_right_.resize(W, H);  // the right image warped per frame (pass 1 of a prior)
        warped_right_.fill(0);
      }
      if constexpr (kPrior) {
        pass1_.resize(size_);
        pass1_.setInvalid();
        prior_centre_.resize(W, H);
        prior_centre_.fill(0.f);
        fit_.reserve(size_);
        frame_ground_ = ground_;
        road_plane_ = road_.plane;
        // Checks the weight against the cost's range now rather than in the first frame.
        cost().setFavouredDisparity(prior_centre_.view(), road_.prior_weight);
        cost().setFavouredDisparity({}, 0);
      }
    }
    if constexpr (kCoarse) prepareCoarse(pair);
    Inner::prepare(matcher_, pair, search_);
  }

  /// @brief The dense left disparity of a rectified pair of the prepared size, relative to the
  /// road and converted back (see the file comment). Throws InvalidArgument for other sizes.
  void compute(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right,
               stereo::DisparityImage& out) {
    require(road_geometry_ != nullptr, "RoadAligned::compute: call prepare() first");
    require(left.size() == size_ && right.size() == size_, "RoadAligned::compute: the images are ",
            left.width(), "x", left.height(), " and ", right.width(), "x", right.height(),
            ", prepared for ", size_.width, "x", size_.height);
    if constexpr (kShear) {
      cost().setRightShear(ground_.gx.view(), ground_.gy.view());
      Inner::compute(matcher_, left, right, search_, out);
      return;
    } else {
      if constexpr (kShiftInCost) {
        if constexpr (kPrior) {
          passes_ = 1;
          if constexpr (kCoarse) {
            matchCoarse(left, right);
          } else if (kTracked && tracking_) {
            // The road tracked from the previous frame (predictRoad moved it).
            road_plane_ = tracked_plane_;
            road_fitted_ = true;
            road_geometry_->field(road_plane_, road_.max_range, frame_ground_);
          } else {
            // Pass 1: no prior, the right image warped by the assumed road; its road plane.
            setWarp(ground_.disparity.view());
            cost().setFavouredDisparity({}, 0);
            cost().setRightColumnShift({});
            warpRight(right);
            Inner::compute(matcher_, left, warped_right_.view(), search_, pass1_);
            unwarpDisparity(pass1_);
            fitRoad(pass1_);
            passes_ = 2;
          }
          setWarp(frame_ground_.disparity.view(), &prior_centre_);
          cost().setFavouredDisparity(prior_centre_.view(), road_.prior_weight);
        }
        if constexpr (kTracked) {
          if (passes_ == 1) {
            // One pass on the right image warped by the tracked road, so that the windows
            // follow the road's slant and the fit of this result for the next frame is not
            // pulled low (as pass 1 of the two-pass prior).
            cost().setRightColumnShift({});
            warpRight(right);
            Inner::compute(matcher_, left, warped_right_.view(), search_, out);
          } else {
            cost().setRightColumnShift(warp_.view());
            Inner::compute(matcher_, left, right, search_, out);
          }
          unwarpDisparity(out);
          // The road for the next frame: the fit of this frame's warped match (pass 1, or the
          // one pass).
          if (passes_ == 2) {
            tracking_ = road_fitted_;
            tracked_plane_ = road_plane_;
          } else {
            tracking_ = road_geometry_->fit(out, road_.plane, road_.fit_tolerance, fit_,
                                            tracked_plane_, &ground_.disparity);
          }
          return;
        }
        cost().setRightColumnShift(warp_.view());
        Inner::compute(matcher_, left, right, search_, out);
      } else {
        warpRight(right);
        Inner::compute(matcher_, left, warped_right_.view(), search_, out);
      }
      unwarpDisparity(out);
    }
  }

  Matcher& matcher() noexcept { return matcher_; }
  const Matcher& matcher() const noexcept { return matcher_; }
  const RoadParams& road() const noexcept { return road_; }
  /// The road's disparity field of RoadParams::plane (ground_plane.hpp), after prepare().
  const GroundDisparity& ground() const noexcept { return ground_; }
  /// The road's integer disparity g(x, y) of the last match (of the fitted road with a prior;
  /// 0 where there is no road; empty with a shear).
  ImageView<const std::int16_t> groundWarp() const noexcept { return warp_.view(); }
  /// The right image warped by groundWarp() in the last match (a cost that cannot shift its
  /// descriptors; pass 1 of a prior); empty otherwise.
  ImageView<const std::uint8_t> warpedRight() const noexcept { return warped_right_.view(); }
  /// The range the inner matcher searches: the residual's (margin disparities lower) with a
  /// warp, the plain one with a shear.
  const stereo::DisparityRange& searchRange() const noexcept { return search_; }
  /// The road plane of the last frame (the fitted one with a prior, else RoadParams::plane),
  /// in the vehicle frame, and whether it was fitted (false: the assumed plane was kept).
  const GroundPlane& roadPlane() const noexcept { return kPrior ? road_plane_ : road_.plane; }
  bool roadPlaneFitted() const noexcept { return road_fitted_; }
  /// Matching passes of the last frame (2 for a prior's first pass, else 1).
  int lastPasses() const noexcept { return passes_; }
  /// RoadPriorTracked: whether the next frame has a tracked road (one pass), and that road.
  bool tracking() const noexcept { return tracking_; }
  const GroundPlane& trackedRoad() const noexcept { return tracked_plane_; }
  /// RoadPriorTracked: the vehicle moves by T_next_current (a point p of this frame's vehicle
  /// frame is T p in the next frame's) before the next frame: the tracked road moves with it.
  void predictRoad(const Eigen::Isometry3d& T_next_current) {
    static_assert(kTracked, "RoadAligned::predictRoad: only with RoadPriorTracked");
    const Eigen::Vector3d n = T_next_current.linear() * tracked_plane_.normal;
    tracked_plane_.offset += n.dot(T_next_current.translation());
    tracked_plane_.normal = n;
  }
  /// RoadPriorTracked: forget the tracked road (a new sequence): the next frame is matched twice.
  void resetRoad() noexcept { tracking_ = false; }
  /// The inner matchers' working memory.
  std::size_t workspaceBytes() const {
    return Inner::workspaceBytes(matcher_) + (coarse_ ? Inner::workspaceBytes(*coarse_) : 0);
  }

 private:
  Cost& cost() noexcept { return matcher_.cost(); }

  /// RoadPriorHalfResolution: the half-size pair (pyrDownSize), its range (the residual's,
  /// halved: floor of dmin, ceil of dmax over the two columns) and the lens's resolution (a
  /// half-resolution row spans two).
  template <class Geometry>
  void prepareCoarse(const RectifiedPairInfo<Geometry>& pair) {
    const Size hs = pyrDownSize(size_);
    RectifiedPairInfo<Geometry> half = pair;
    half.size = hs;
    half.left_mask = {};
    const auto floorHalf = [](int v) { return v >= 0 ? v / 2 : -((-v + 1) / 2); };
    std::vector<int> lo(static_cast<std::size_t>(hs.width)), hi(lo.size());
    for (int xh = 0; xh < hs.width; ++xh) {
      const int x0 = 2 * xh, x1 = std::min(2 * xh + 1, size_.width - 1);
      lo[std::size_t(xh)] = floorHalf(std::min(search_.dmin(x0), search_.dmin(x1)));
      hi[std::size_t(xh)] = floorHalf(std::max(search_.dmax(x0), search_.dmax(x1)) + 1);
      hi[std::size_t(xh)] = std::max(hi[std::size_t(xh)], lo[std::size_t(xh)] + 1);
    }
    coarse_range_ = stereo::DisparityRange::perColumn(std::move(lo), std::move(hi));
    for (int side = 0; side < 2; ++side) {
      std::vector<double>& v = half.lens_per_row[side];
      v.assign(std::size_t(hs.width), 0.0);
      for (int xh = 0; xh < hs.width; ++xh)
        v[std::size_t(xh)] = 2.0 * pair.lens_per_row[side][std::size_t(2 * xh)];
    }
    left_half_.resize(hs);
    right_half_.resize(hs);
    left_half_.fill(0);
    right_half_.fill(0);
    Inner::prepare(*coarse_, half, coarse_range_);
  }

  /// RoadPriorHalfResolution: pass 1 at half resolution on the right image warped by the
  /// assumed road, its residual doubled onto the full grid (nearest), unwarped and fitted.
  void matchCoarse(ImageView<const std::uint8_t> left, ImageView<const std::uint8_t> right) {
    setWarp(ground_.disparity.view());
    warpRight(right);
    pyrDown(left, left_half_.view());
    pyrDown(ImageView<const std::uint8_t>(warped_right_.view()), right_half_.view());
    coarse_->cost().setFavouredDisparity({}, 0);
    coarse_->cost().setRightColumnShift({});
    Inner::compute(*coarse_, left_half_.view(), right_half_.view(), coarse_range_, coarse_d_);
    const int W = size_.width, H = size_.height;
    for (int y = 0; y < H; ++y) {
      const std::int16_t* c = coarse_d_.row(y / 2);
      std::int16_t* d = pass1_.row(y);
      for (int x = 0; x < W; ++x) {
        const std::int16_t v = c[x / 2];
        d[x] = v == stereo::kInvalidDisparity ? v : std::int16_t(2 * int(v));
      }
    }
    unwarpDisparity(pass1_);
    fitRoad(pass1_);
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

  /// The road plane of pass 1 (fitGroundPlane) and its disparity field frame_ground_.
  void fitRoad(const stereo::DisparityImage& d) {
    road_fitted_ = road_geometry_->fit(d, road_.plane, road_.fit_tolerance, fit_, road_plane_,
                                       &ground_.disparity);
    if (!road_fitted_) road_plane_ = road_.plane;
    road_geometry_->field(road_plane_, road_.max_range, frame_ground_);
  }

  /// right_w(x, y) = right(clamp(x - g(x, y)), y).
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

  /// Residual r -> d = r + g(x - round(r), y) (the left pixel x with residual r met the warped
  /// right pixel x - r, which shows right(x - r - g(x - r))), at least the plain dmin(x).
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
              const int dmin = plain_.dmin(x) * stereo::kDisparityScale;
              d[x] = std::int16_t(std::max(r + int(g[xw]) * stereo::kDisparityScale, dmin));
            }
          }
        },
        8);
  }

  Matcher matcher_;
  RoadParams road_;
  Size size_{};
  std::unique_ptr<detail::RoadGeometry> road_geometry_;
  stereo::DisparityRange plain_, search_;
  GroundDisparity ground_;            // the assumed road's field (shear: the cost's views)
  Image<std::int16_t> warp_;          // g(x, y)
  Image<std::uint8_t> warped_right_;  // the warped right image (reused)
  // Prior: first-pass disparity, fitted road, prior centres, fit samples.
  stereo::DisparityImage pass1_;
  GroundDisparity frame_ground_;
  GroundPlane road_plane_;
  bool road_fitted_ = false;
  int passes_ = 1;
  GroundPlane tracked_plane_;  // RoadPriorTracked: fitted to the last result
  bool tracking_ = false;
  // RoadPriorHalfResolution: the half-resolution matcher, pair, range and disparity.
  std::unique_ptr<Matcher> coarse_;
  Image<std::uint8_t> left_half_, right_half_;
  stereo::DisparityRange coarse_range_;
  stereo::DisparityImage coarse_d_;
  Image<float> prior_centre_;
  GroundFitWorkspace fit_;
};

/// @brief The pipeline's adapter of RoadAligned<M> (dense_stereo.hpp): its name is the inner
/// matcher's; compute() searches the range of prepare() (the residual's), not the one given.
template <class M, class Prior>
struct DenseStereoTraits<RoadAligned<M, Prior>> {
  using Matcher = RoadAligned<M, Prior>;
  using Params = typename Matcher::Params;
  static constexpr const char* kName = DenseStereoTraits<M>::kName;
  static constexpr bool kSearchesRange = true;

  static Matcher make(const Params& p) { return Matcher(p); }
  template <class Geometry>
  static void prepare(Matcher& m, const RectifiedPairInfo<Geometry>& pair,
                      const stereo::DisparityRange& range) {
    m.prepare(pair, range);
  }
  static void compute(Matcher& m, ImageView<const std::uint8_t> left,
                      ImageView<const std::uint8_t> right, const stereo::DisparityRange&,
                      stereo::DisparityImage& out) {
    m.compute(left, right, out);
  }
  static std::size_t workspaceBytes(const Matcher& m) { return m.workspaceBytes(); }
  /// The inner matcher's (the left image is the reference of both).
  static const Image<std::uint8_t>* confidence(const Matcher& m) {
    return denseConfidence(m.matcher());
  }
};

}  // namespace f6d
