// StereoPipeline<Config>: composition and its compile-time checks, per-column disparity range,
// lens masks kept through stereo, triangulation against the renderer's ground-truth points
// (rectified and vehicle frame, float and double geometry), covariances against the Jacobian
// and the paper's 0.5 px disparity noise, thread-count independence, bad input, and no
// allocation per frame (counted through replaced operator new and, outside sanitizer builds,
// the C allocation functions).
//
// Quarter-resolution rig (407 x 309 fisheye, f = 125 px -> 407 x 100 cylinder) to stay fast.
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <new>
#include <string>
#include <type_traits>
#include <vector>

#include "alloc_counting.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/eval/synthetic_eval.hpp"
#include "f6d/io/cloud_ply.hpp"
#include "f6d/pipeline/presets.hpp"
#include "f6d/pipeline/stereo_pipeline.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/stereo/cost/mutual_information.hpp"
#include "f6d/viz/draw.hpp"
#include "test_support.hpp"

namespace {

using f6d::StereoSide;
using Fisheye = f6d::Equidistant<double>;
using SgmConfig = f6d::presets::CylindricalSgm;
using ZssdConfig = f6d::presets::CylindricalZssd;
using PlanarConfig = f6d::presets::PlanarSgm;
struct FloatConfig {
  using Camera = Fisheye;
  using Virtual = f6d::Cylindrical<float>;
  using DenseStereo = f6d::presets::CensusSgm8;
};
/// Equidistant fisheye -> cylinder -> the matcher M.
template <class M>
struct CylinderConfig {
  using Camera = Fisheye;
  using Virtual = f6d::Cylindrical<double>;
  using DenseStereo = M;
};
using MiSgm = f6d::stereo::SemiGlobalMatcher<f6d::stereo::MutualInformationCost, 8>;
using ShearConfig = CylinderConfig<f6d::presets::RoadShearedCensusSgm8>;  // road-sheared windows
using WarpConfig = CylinderConfig<f6d::presets::RoadCensusSgm8>;  // census shifted by the road
using MiWarpConfig = CylinderConfig<f6d::RoadAligned<MiSgm>>;     // right image warped
using PriorConfig = f6d::presets::CylindricalRoadSgm;             // two passes, road favoured

f6d::StereoRig<Fisheye> smallRig() {
  f6d::sim::DefaultRigOptions o;
  o.scale = 0.25;  // 407 x 309, f = 125 px
  return f6d::sim::defaultRig(o);
}

f6d::RectificationOptions smallRectification() {
  f6d::RectificationOptions o;
  o.size = {407, 100};  // 150 x 25 degrees
  return o;
}

/// One rendered frame of the intersection through the small rig (computed once).
struct Fixture {
  f6d::StereoRig<Fisheye> rig = smallRig();
  f6d::sim::IntersectionScene scene = f6d::sim::intersectionScene();
  f6d::sim::StereoFrame frame, frame2;
  Fixture() {
    f6d::sim::RenderOptions ro;
    ro.gt_left = f6d::sim::kGtNone;
    f6d::sim::StereoRenderer<Fisheye> r(rig, f6d::sim::defaultPhotometric(), ro);
    r.render(scene.scene, 1.2, frame, 0);
    r.render(scene.scene, 1.3, frame2, 1);
  }
};
const Fixture& fixture() {
  static const Fixture f;
  return f;
}

template <class Config>
typename f6d::StereoPipeline<Config>::Params smallParams() {
  typename f6d::StereoPipeline<Config>::Params p;
  p.rectification = smallRectification();
  return p;
}

/// Pixels whose raw disparities differ between two maps of the same size.
long countDiffering(const f6d::stereo::DisparityImage& a, const f6d::stereo::DisparityImage& b) {
  long n = 0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) n += a.raw(x, y) != b.raw(x, y);
  return n;
}

struct NoCamera {
  using Virtual = f6d::Cylindrical<double>;
  using DenseStereo = f6d::presets::CensusSgm8;
};
struct NoMatcher {
  using Camera = Fisheye;
  using Virtual = f6d::Cylindrical<double>;
};
struct NotAMatcher {};

}  // namespace

TEST_CASE("pipeline configuration concept") {
  STATIC_REQUIRE(f6d::checkStereoPipelineConfig<SgmConfig>());
  STATIC_REQUIRE(f6d::checkStereoPipelineConfig<ZssdConfig>());
  STATIC_REQUIRE(f6d::checkStereoPipelineConfig<PlanarConfig>());
  STATIC_REQUIRE(f6d::checkStereoPipelineConfig<FloatConfig>());
  STATIC_REQUIRE(f6d::checkDenseStereo<f6d::stereo::HierarchicalZssd>());
  STATIC_REQUIRE(
      f6d::checkDenseStereo<f6d::stereo::SemiGlobalMatcher<f6d::stereo::CensusCost, 16>>());
  // The detectors behind the static_asserts.
  STATIC_REQUIRE(!f6d::detail::ConfigHasCamera<NoCamera>::value);
  STATIC_REQUIRE(f6d::detail::ConfigHasVirtual<NoCamera>::value);
  STATIC_REQUIRE(!f6d::detail::ConfigHasDenseStereo<NoMatcher>::value);
  STATIC_REQUIRE(!f6d::detail::HasDenseParams<NotAMatcher>::value);
  STATIC_REQUIRE(!f6d::detail::IsRectifiedCamera<Fisheye>::value);
  STATIC_REQUIRE(f6d::detail::IsRectifiedCamera<f6d::Pinhole<float>>::value);
  STATIC_REQUIRE(f6d::StereoPipeline<SgmConfig>::kCylindrical);
  STATIC_REQUIRE(!f6d::StereoPipeline<PlanarConfig>::kCylindrical);
  // Road-aligned matchers are matchers like any other; how they take the road out, and whether
  // a prior is used, follow from the cost's type (rules between them: static_asserts).
  STATIC_REQUIRE(f6d::checkStereoPipelineConfig<ShearConfig>());
  STATIC_REQUIRE(f6d::checkStereoPipelineConfig<WarpConfig>());
  STATIC_REQUIRE(f6d::checkStereoPipelineConfig<MiWarpConfig>());
  STATIC_REQUIRE(f6d::checkStereoPipelineConfig<PriorConfig>());
  STATIC_REQUIRE(f6d::kRoadAlignable<f6d::presets::CensusSgm8>);
  STATIC_REQUIRE(!f6d::kRoadAlignable<f6d::stereo::HierarchicalZssd>);  // no per-column search
  using Shear = ShearConfig::DenseStereo;
  using Warp = WarpConfig::DenseStereo;
  using MiWarp = MiWarpConfig::DenseStereo;
  using Prior = PriorConfig::DenseStereo;
  STATIC_REQUIRE(Shear::kShear);  // shears instead of warping: never both
  STATIC_REQUIRE(!Shear::kShiftInCost);
  STATIC_REQUIRE(!Shear::kPrior);
  STATIC_REQUIRE(Warp::kShiftInCost);
  STATIC_REQUIRE(!Warp::kShear);
  STATIC_REQUIRE(!Warp::kPrior);
  STATIC_REQUIRE(!MiWarp::kShiftInCost);  // warps the image
  STATIC_REQUIRE(Prior::kPrior);
  STATIC_REQUIRE(Prior::kShiftInCost);  // a prior always comes with the warp
  // A prior needs a cost that shifts its descriptors: mutual information does not.
  STATIC_REQUIRE(
      !f6d::stereo::detail::HasRightColumnShift<f6d::stereo::MutualInformationCost>::value);
  // Census rows at the lens's resolution: a census cost (wrapped or not) only.
  STATIC_REQUIRE(f6d::stereo::detail::HasLensResolution<f6d::stereo::CensusCost>::value);
  STATIC_REQUIRE(f6d::stereo::detail::HasLensResolution<
                 f6d::stereo::DisparityPriorCost<f6d::stereo::CensusCost>>::value);
  STATIC_REQUIRE(!f6d::stereo::detail::HasLensResolution<f6d::stereo::ShearedCensusCost>::value);
  STATIC_REQUIRE(!f6d::stereo::detail::HasLensResolution<f6d::stereo::ZssdCost>::value);
  STATIC_REQUIRE(
      !f6d::stereo::detail::HasLensResolution<f6d::stereo::MutualInformationCost>::value);
}

TEST_CASE("a pipeline is movable: the moved-to pipeline processes frames as the original") {
  STATIC_REQUIRE(std::is_nothrow_move_constructible_v<f6d::StereoPipeline<SgmConfig>>);
  STATIC_REQUIRE(std::is_nothrow_move_assignable_v<f6d::StereoPipeline<SgmConfig>>);
  STATIC_REQUIRE(std::is_nothrow_move_constructible_v<f6d::StereoPipeline<PriorConfig>>);
  STATIC_REQUIRE(std::is_nothrow_move_constructible_v<f6d::StereoPipeline<ZssdConfig>>);
  STATIC_REQUIRE(!std::is_copy_constructible_v<f6d::StereoPipeline<SgmConfig>>);
  const Fixture& f = fixture();
  auto check = [&](auto tag, const auto& params) {
    using Pipe = f6d::StereoPipeline<typename decltype(tag)::type>;
    Pipe reference(f.rig, params), original(f.rig, params);
    f6d::StereoFrameResult r_ref, r_moved, r_assigned;
    // One frame before the move (workspaces grown, frame counter at 1), one after.
    reference.process(f.frame2.left, f.frame2.right, r_ref);
    original.process(f.frame2.left, f.frame2.right, r_moved);
    reference.process(f.frame.left, f.frame.right, r_ref);
    Pipe moved(std::move(original));
    moved.process(f.frame.left, f.frame.right, r_moved);
    CHECK(r_moved.frame == 1);
    CHECK(countDiffering(r_moved.disparity, r_ref.disparity) == 0);
    REQUIRE(r_moved.cloud.size() == r_ref.cloud.size());
    long differ = 0;
    for (std::size_t i = 0; i < r_ref.cloud.size(); ++i)
      differ += !(r_moved.cloud.points[i].p_rect == r_ref.cloud.points[i].p_rect);
    CHECK(differ == 0);
    // Move assignment over a pipeline built with other parameters.
    auto other = params;
    other.range.min_distance = 4.0;
    Pipe assigned(f.rig, other);
    assigned = std::move(moved);
    assigned.process(f.frame.left, f.frame.right, r_assigned);
    CHECK(assigned.params().range.min_distance == params.range.min_distance);
    CHECK(countDiffering(r_assigned.disparity, r_ref.disparity) == 0);
  };
  check(std::common_type<SgmConfig>(), smallParams<SgmConfig>());
  auto pp = smallParams<PriorConfig>();
  pp.matcher.road.fit_tolerance = 3.0;
  check(std::common_type<PriorConfig>(), pp);
  check(std::common_type<ShearConfig>(), smallParams<ShearConfig>());
  check(std::common_type<ZssdConfig>(), smallParams<ZssdConfig>());
}

TEST_CASE("per-column disparity range from the geometry and the minimum distance") {
  const Fixture& f = fixture();
  auto p = smallParams<SgmConfig>();
  p.range.min_distance = 3.0;
  const f6d::StereoPipeline<SgmConfig> cyl(f.rig, p);
  const auto& r = cyl.disparityRange();
  REQUIRE(r.width() == 407);
  const auto geo = cyl.geometry();
  for (int x = 0; x < 407; x += 29) {
    CHECK(r.dmin(x) == 0);
    CHECK(r.dmax(x) == int(std::ceil(geo.maxDisparity(double(x), 3.0))) + 1 + 1);
  }
  // Cylinder: fewer disparities towards the edges (paper Section 5.1); plane: more.
  CHECK(r.dmax(0) < r.dmax(203));
  CHECK(r.dmax(406) < r.dmax(203));
  auto pp = smallParams<PlanarConfig>();
  pp.range.min_distance = 3.0;
  const f6d::StereoPipeline<PlanarConfig> planar(f.rig, pp);
  CHECK(planar.disparityRange().dmax(0) > planar.disparityRange().dmax(203));
  // A cap.
  p.range.max_disparities = 20;
  const f6d::StereoPipeline<SgmConfig> capped(f.rig, p);
  CHECK(capped.disparityRange().maxDisparity() == 20);
}

TEST_CASE("lens masks stay invalid through stereo (SGM and ZSSD)") {
  const Fixture& f = fixture();
  // A cylinder wider and taller than the paper's, so that it reaches beyond the image circle.
  auto ps = smallParams<SgmConfig>();
  auto pz = smallParams<ZssdConfig>();
  ps.rectification.hfov_deg = pz.rectification.hfov_deg = 176.0;
  ps.rectification.vfov_deg = pz.rectification.vfov_deg = 150.0;
  f6d::StereoPipeline<SgmConfig> sgm(f.rig, ps);
  f6d::StereoPipeline<ZssdConfig> zssd(f.rig, pz);
  const auto ml = sgm.validMask(StereoSide::kLeft), mr = sgm.validMask(StereoSide::kRight);
  long invalid_left = 0, invalid_right = 0;
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 407; ++x) {
      invalid_left += ml(x, y) == 0;
      invalid_right += mr(x, y) == 0;
    }
  INFO(invalid_left << " invalid left pixels, " << invalid_right << " right");
  REQUIRE(invalid_left > 2000);
  REQUIRE(invalid_right > 2000);
  for (int k = 0; k < 2; ++k) {
    const f6d::StereoFrameResult& res = k == 0 ? sgm.process(f.frame.left, f.frame.right)
                                               : zssd.process(f.frame.left, f.frame.right);
    long bad = 0, valid = 0;
    for (int y = 0; y < 100; ++y)
      for (int x = 0; x < 407; ++x) {
        if (!res.disparity.valid(x, y)) continue;
        ++valid;
        const double xr = x - double(res.disparity.at(x, y));
        const int x0 = int(std::floor(xr));
        const int x1 = xr > x0 ? x0 + 1 : x0;
        bad += ml(x, y) == 0 || x0 < 0 || x1 >= 407 || mr(x0, y) == 0 || mr(x1, y) == 0;
      }
    INFO((k == 0 ? "sgm" : "zssd") << ": " << valid << " valid pixels");
    CHECK(valid > 407 * 100 / 4);
    CHECK(bad == 0);
    if (k == 0) {
      // Without the mask stage the matcher does match into the invalid regions: the check
      // above can fail.
      f6d::stereo::DisparityImage raw;
      sgm.matcher().compute(res.left, res.right, sgm.disparityRange(), raw);
      long raw_bad = 0;
      for (int y = 0; y < 100; ++y)
        for (int x = 0; x < 407; ++x) raw_bad += raw.valid(x, y) && ml(x, y) == 0;
      CHECK(raw_bad > 100);
    }
    // Pixels outside the lens carry the fill value and have no point.
    for (int y = 0; y < 100; ++y)
      for (int x = 0; x < 407; ++x)
        if (ml(x, y) == 0) {
          CHECK(res.left(x, y) == 0);
          CHECK(std::isnan(res.range(x, y)));
        }
  }
}

template <class Geometry>
void checkTriangulationAgainstGroundTruth() {
  // Ground-truth disparities (rounded to 1/16 px) through the triangulator: the renderer's
  // surface points, within what the 1/32 px rounding moves them.
  const Fixture& f = fixture();
  const f6d::RectificationMap<Fisheye, f6d::Cylindrical<double>> rect(f.rig, smallRectification());
  f6d::SyntheticGroundTruth<f6d::Cylindrical<double>> gt(f.rig, rect.camera(), rect.size());
  gt.render(f.scene.scene, f.frame.spec);
  f6d::stereo::DisparityImage d;
  d.fromFloat(gt.disparity().view());
  const auto g = rect.geometry();
  using S = typename Geometry::Scalar;
  const Geometry geo(S(g.fu()), S(g.fv()), S(g.cu()), S(g.cv()), S(g.baseline()));
  f6d::TriangulationOptions opt;
  opt.max_range = 80.f;
  f6d::DisparityTriangulator<Geometry> tri(geo, rect.T_vehicle_rect(), opt, rect.size());
  f6d::PointCloud cloud;
  f6d::Image<float> depth, range;
  tri.run(d, rect.validMask(StereoSide::kLeft), cloud, depth, range);
  REQUIRE(cloud.size() > 10000);
  const Eigen::Isometry3d T = rect.T_vehicle_rect();
  long checked = 0, worst_i = -1;
  double worst = 0;
  float last_key = -1;
  bool ordered = true;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const f6d::CloudPoint& c = cloud.points[i];
    const float key = c.v * 1e4f + c.u;
    ordered = ordered && key > last_key;
    last_key = key;
    const int x = int(c.u), y = int(c.v);
    const f6d::sim::Float3 q = gt.point()(x, y);
    const Eigen::Vector3d p_gt(q.x, q.y, q.z);
    const Eigen::Vector3d p(c.p_rect.cast<double>());
    // Tolerance: how far the disparity rounding (<= 1/32 px) can move the point (exactly, on
    // both sides: depth is not linear in d), plus the scalar's precision.
    typename Geometry::Vec3 p0, pa, pb;
    const S dd = S(c.disparity);
    REQUIRE(geo.triangulate(typename Geometry::Vec3(S(x), S(y), dd), p0));
    REQUIRE(geo.triangulate(typename Geometry::Vec3(S(x), S(y), dd + S(1.0 / 32)), pa));
    REQUIRE(geo.triangulate(typename Geometry::Vec3(S(x), S(y), dd - S(1.0 / 32)), pb));
    const double eps = std::is_same_v<S, float> ? 3e-4 : 1e-6;
    const double tol = std::max((pa - p0).template cast<double>().norm(),
                                (pb - p0).template cast<double>().norm()) *
                           1.01 +
                       eps * p_gt.norm();
    const double err = (p - p_gt).norm();
    if (!(err <= tol) && (worst_i < 0 || err / tol > worst)) {
      worst = err / tol;
      worst_i = long(i);
    }
    // Vehicle frame.
    const Eigen::Vector3d pv_gt = T * p_gt;
    F6D_CHECK_NEAR((c.p_vehicle.cast<double>() - pv_gt).norm(), 0.0, tol + 1e-5 * pv_gt.norm());
    F6D_CHECK_NEAR(depth(x, y), p_gt.z(), tol + 1e-5 * p_gt.norm());
    F6D_CHECK_NEAR(range(x, y), p.norm(), 1e-4 * p.norm());
    CHECK(c.p_rect.norm() <= 80.f);
    ++checked;
  }
  INFO("worst point " << worst_i << " off by " << worst << " x its tolerance");
  CHECK(worst_i == -1);
  CHECK(ordered);
  CHECK(checked == long(cloud.size()));
}

TEST_CASE("triangulation reproduces the renderer's points (double geometry)") {
  checkTriangulationAgainstGroundTruth<f6d::CylindricalStereo<double>>();
}
TEST_CASE("triangulation reproduces the renderer's points (float geometry)") {
  checkTriangulationAgainstGroundTruth<f6d::CylindricalStereo<float>>();
}

template <typename S>
void checkFastPathAgainstTriangulate() {
  // The triangulator's cylindrical tables against CylindricalStereo::triangulate on every
  // column and a range of disparities (including ones that leave the valid azimuths).
  const f6d::CylindricalStereo<S> geo(S(155.5), S(225.5), S(203), S(49.5), S(0.5));
  const int W = 407, H = 100;
  f6d::stereo::DisparityImage d(W, H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) d.raw(x, y) = std::int16_t((x * 37 + y * 11) % 1200 - 100);
  f6d::Image<std::uint8_t> grey(W, H, 7);
  f6d::DisparityTriangulator<f6d::CylindricalStereo<S>> tri(geo, Eigen::Isometry3d::Identity(), {},
                                                            {W, H});
  f6d::PointCloud cloud;
  f6d::Image<float> depth, range;
  tri.run(d, grey, cloud, depth, range);
  const double tol = std::is_same_v<S, float> ? 2e-5 : 1e-12;
  long expected = 0, bad = 0;
  std::size_t i = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      typename f6d::CylindricalStereo<S>::Vec3 p;
      typename f6d::CylindricalStereo<S>::Mat33 J;
      const S dd = S(d.raw(x, y)) / S(16);
      if (!geo.triangulate({S(x), S(y), dd}, p, &J)) {
        bad += !std::isnan(depth(x, y));
        continue;
      }
      ++expected;
      REQUIRE(i < cloud.size());
      const f6d::CloudPoint& c = cloud.points[i++];
      bad += c.u != float(x) || c.v != float(y);
      bad += !((c.p_rect - p.template cast<float>()).norm() <= tol * p.norm() + 1e-30);
      const Eigen::Matrix<S, 3, 3> Sg =
          J * Eigen::Matrix<S, 3, 1>(S(1) / S(12), S(1) / S(12), S(0.25)).asDiagonal() *
          J.transpose();
      bad += !((c.covarianceRect() - Sg.template cast<float>()).norm() <=
               1e-5 * Sg.template cast<float>().norm() + 1e-30);
    }
  CHECK(expected > W * H / 2);
  CHECK(long(cloud.size()) == expected);
  CHECK(bad == 0);
}

TEST_CASE("cylindrical triangulation tables equal CylindricalStereo::triangulate") {
  checkFastPathAgainstTriangulate<double>();
  checkFastPathAgainstTriangulate<float>();
}

TEST_CASE("point covariance: Jacobian propagation of 0.5 px disparity noise") {
  const Fixture& f = fixture();
  f6d::StereoPipeline<SgmConfig> pipe(f.rig, smallParams<SgmConfig>());
  const auto& res = pipe.process(f.frame.left, f.frame.right);
  REQUIRE(res.cloud.size() > 1000);
  const auto geo = pipe.geometry();
  const double su = 1.0 / std::sqrt(12.0);
  int low_confidence = 0;
  for (std::size_t i = 0; i < res.cloud.size(); i += 97) {
    const f6d::CloudPoint& c = res.cloud.points[i];
    // s_d = 0.5 px widened by the matcher's confidence (gain 1): 0.5 .. 1 px.
    REQUIRE(c.confidence > 0);  // filled pixels stay out of the cloud
    REQUIRE(c.confidence == res.confidence(int(c.u), int(c.v)));
    const double sd = 0.5 * (1.0 + (1.0 - c.confidence / 255.0));
    low_confidence += c.confidence < 128;
    // Central differences of triangulate() give the Jacobian.
    Eigen::Matrix3d J;
    const Eigen::Vector3d uvd(c.u, c.v, c.disparity);
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-4;
      Eigen::Vector3d a = uvd, b = uvd, pa, pb;
      a[k] += h;
      b[k] -= h;
      REQUIRE(geo.triangulate(a, pa));
      REQUIRE(geo.triangulate(b, pb));
      J.col(k) = (pa - pb) / (2 * h);
    }
    const Eigen::Matrix3d S =
        J * Eigen::Vector3d(su * su, su * su, sd * sd).asDiagonal() * J.transpose();
    const Eigen::Matrix3d C = c.covarianceRect().cast<double>();
    F6D_CHECK_NEAR((C - S).norm(), 0.0, 1e-3 * S.norm());
    // Depth uncertainty of the paper's model: s_Z ~ |dZ/dd| * 0.5 px.
    F6D_CHECK_NEAR(std::sqrt(C(2, 2)), std::sqrt(S(2, 2)), 1e-3 * std::sqrt(S(2, 2)));
    // Vehicle frame: R C R^T.
    const Eigen::Matrix3d R = pipe.T_vehicle_rect().linear();
    F6D_CHECK_NEAR((res.cloud.covarianceVehicle(i).cast<double>() - R * C * R.transpose()).norm(),
                   0.0, 1e-4 * C.norm());
  }
  CHECK(low_confidence > 0);  // the widening was exercised
  // PLY vertices: sigma_z is the z standard deviation of the chosen frame.
  std::vector<f6d::io::PlyPoint> ply;
  f6d::cloudToPly(res.cloud, f6d::CloudFrame::kVehicle, ply);
  REQUIRE(ply.size() == res.cloud.size());
  F6D_CHECK_NEAR(ply[0].sigma_z, std::sqrt(res.cloud.covarianceVehicle(0)(2, 2)),
                 1e-4 * ply[0].sigma_z);
  CHECK(ply[0].p == res.cloud.points[0].p_vehicle);
  CHECK(ply[0].grey == res.cloud.points[0].grey);
}

TEST_CASE("filled disparities: marked, out of depth, range and cloud unless asked for") {
  const Fixture& f = fixture();
  auto p = smallParams<SgmConfig>();
  p.matcher.sgm.post.fill_holes = true;
  f6d::StereoPipeline<SgmConfig> pipe(f.rig, p);
  f6d::StereoFrameResult res;
  pipe.process(f.frame.left, f.frame.right, res);
  long filled = 0, measured = 0;
  for (int y = 0; y < res.disparity.height(); ++y)
    for (int x = 0; x < res.disparity.width(); ++x) {
      const bool is_filled = f6d::stereo::isFilled(res.disparity, res.confidence.view(), x, y);
      filled += is_filled;
      measured += res.disparity.valid(x, y) && !is_filled;
      if (is_filled) CHECK(std::isnan(res.depth(x, y)));
      if (!res.disparity.valid(x, y)) CHECK(res.confidence(x, y) == 0);
    }
  REQUIRE(filled > 100);
  REQUIRE(measured > 1000);
  CHECK(long(res.cloud.size()) <= measured);
  for (const f6d::CloudPoint& c : res.cloud.points) REQUIRE(c.confidence > 0);
  p.triangulation.include_filled = true;
  f6d::StereoPipeline<SgmConfig> with(f.rig, p);
  f6d::StereoFrameResult all;
  with.process(f.frame.left, f.frame.right, all);
  CHECK(all.cloud.size() > res.cloud.size());
  long zero = 0;
  for (const f6d::CloudPoint& c : all.cloud.points) zero += c.confidence == 0;
  CHECK(zero > 0);
  CHECK(long(all.cloud.size()) - zero == long(res.cloud.size()));
}

TEST_CASE("pipeline output does not depend on the thread count") {
  const Fixture& f = fixture();
  const int saved = f6d::numThreads();
  f6d::StereoFrameResult r[3];
  for (int t : {1, 2, 3}) {
    f6d::setNumThreads(t);
    f6d::StereoPipeline<SgmConfig> pipe(f.rig, smallParams<SgmConfig>());
    pipe.process(f.frame.left, f.frame.right, r[t - 1]);
  }
  f6d::setNumThreads(saved);
  for (int t = 1; t < 3; ++t) {
    const bool same_disp = countDiffering(r[t].disparity, r[0].disparity) == 0;
    bool same_cloud = r[t].cloud.size() == r[0].cloud.size();
    for (std::size_t i = 0; same_cloud && i < r[0].cloud.size(); ++i)
      same_cloud = r[t].cloud.points[i].p_rect == r[0].cloud.points[i].p_rect &&
                   r[t].cloud.points[i].cov == r[0].cloud.points[i].cov;
    CHECK(same_disp);
    CHECK(same_cloud);
  }
}

TEST_CASE("no allocation per frame (SGM, ZSSD, planar)") {
  const Fixture& f = fixture();
  INFO("C allocation functions counted too: " << F6D_TEST_COUNTS_MALLOC);
  auto run = [&](auto& pipe) {
    f6d::StereoFrameResult res;
    pipe.process(f.frame.left, f.frame.right, res);  // first frame: workspaces grow
    const long n = f6d::test::countAllocations([&] {
      pipe.process(f.frame2.left, f.frame2.right, res);
      pipe.process(f.frame.left, f.frame.right, res);
    });
    CHECK(res.frame == 2);
    CHECK(res.cloud.size() > 0);
    const long own = f6d::test::countAllocations([&] {
      pipe.process(f.frame2.left, f.frame2.right);  // the pipeline's own result...
    });
    const long own2 =
        f6d::test::countAllocations([&] { pipe.process(f.frame.left, f.frame.right); });
    CHECK(own2 == 0);  // ... allocates on its first use only
    (void)own;
    return n;
  };
  {
    f6d::StereoPipeline<SgmConfig> pipe(f.rig, smallParams<SgmConfig>());
    CHECK(run(pipe) == 0);
  }
  {
    f6d::StereoPipeline<ZssdConfig> pipe(f.rig, smallParams<ZssdConfig>());
    CHECK(run(pipe) == 0);
  }
  {
    auto p = smallParams<PlanarConfig>();
    p.rectification.hfov_deg = 120.0;
    f6d::StereoPipeline<PlanarConfig> pipe(f.rig, p);
    CHECK(run(pipe) == 0);
  }
  {
    f6d::StereoPipeline<ShearConfig> pipe(f.rig, smallParams<ShearConfig>());
    CHECK(run(pipe) == 0);
  }
  {
    f6d::StereoPipeline<WarpConfig> pipe(f.rig, smallParams<WarpConfig>());
    CHECK(run(pipe) == 0);
  }
  {
    auto p = smallParams<PriorConfig>();
    f6d::stereo::CensusParams c;
    c.lens_step = 0.65;
    p.matcher.cost =
        f6d::stereo::DisparityPriorCost<f6d::stereo::CensusCost>(f6d::stereo::CensusCost(c));
    f6d::StereoPipeline<PriorConfig> pipe(f.rig, p);
    CHECK(run(pipe) == 0);
  }
  // The counter does count.
  CHECK(f6d::test::countAllocations([] {
          std::vector<int> v(100);
          (void)v;
        }) >= 1);
#if F6D_TEST_COUNTS_MALLOC
  CHECK(f6d::test::countAllocations([] {
          f6d::Image<std::uint8_t> im(64, 64);
          (void)im;
        }) >= 1);
#endif
}

TEST_CASE("timings, frame counter and accessors") {
  const Fixture& f = fixture();
  f6d::StereoPipeline<ZssdConfig> pipe(f.rig, smallParams<ZssdConfig>());
  CHECK(pipe.frames() == 0);
  const auto& r1 = pipe.process(f.frame.left, f.frame.right);
  CHECK(r1.frame == 0);
  const auto& r2 = pipe.process(f.frame.left, f.frame.right);
  CHECK(r2.frame == 1);
  CHECK(pipe.frames() == 2);
  const f6d::StereoTimings& t = r2.timings;
  CHECK(t.remap_ms >= 0);
  CHECK(t.match_ms >= 0);
  CHECK(t.mask_ms >= 0);
  CHECK(t.triangulate_ms >= 0);
  CHECK(t.total_ms >= t.remap_ms);
  CHECK(t.total_ms >= t.match_ms);
  CHECK(pipe.buildMilliseconds() > 0);
  CHECK(pipe.matcherWorkspaceBytes() > 0);
  CHECK(std::string(pipe.matcherName()) == "hierarchical-zssd");
  CHECK(pipe.size() == f6d::Size{407, 100});
  CHECK(r2.left.size() == pipe.size());
  CHECK(r2.cloud.R_vehicle_rect.isApprox(pipe.T_vehicle_rect().linear().cast<float>()));
}

TEST_CASE("bad input is rejected with a message naming it") {
  const Fixture& f = fixture();
  f6d::StereoPipeline<SgmConfig> pipe(f.rig, smallParams<SgmConfig>());
  f6d::Image<std::uint8_t> small(100, 100, 0);
  f6d::StereoFrameResult res;
  CHECK_THROWS_WITH(pipe.process(small, f.frame.right, res),
                    Catch::Contains("left source image is 100x100"));
  auto p = smallParams<SgmConfig>();
  p.range.min_distance = -1;
  CHECK_THROWS_WITH(f6d::StereoPipeline<SgmConfig>(f.rig, p), Catch::Contains("min_distance"));
  p = smallParams<SgmConfig>();
  p.triangulation.disparity_sigma = -0.5f;
  CHECK_THROWS_WITH(f6d::StereoPipeline<SgmConfig>(f.rig, p), Catch::Contains("disparity_sigma"));
  p = smallParams<SgmConfig>();
  p.rectification.hfov_deg = 190;
  CHECK_THROWS_AS(f6d::StereoPipeline<SgmConfig>(f.rig, p), f6d::InvalidArgument);
  p = smallParams<SgmConfig>();
  p.matcher.sgm.p2 = 1;
  CHECK_THROWS_WITH(f6d::StereoPipeline<SgmConfig>(f.rig, p), Catch::Contains("p2"));
}

TEST_CASE("viz/draw: lines, epipolar lines, masks, joining, halving") {
  using f6d::Rgb8;
  namespace viz = f6d::viz;
  const Rgb8 k{0, 0, 0}, w{255, 255, 255};
  f6d::Image<Rgb8> img(20, 10, k);
  // A diagonal: every pixel (i, i) set, nothing else in the first row but (0, 0).
  viz::drawLine(img.view(), 0, 0, 9, 9, w);
  for (int i = 0; i < 10; ++i) CHECK(img(i, i) == w);
  long set = 0;
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 20; ++x) set += img(x, y) == w;
  CHECK(set == 10);
  // Clipping: a line far outside draws nothing, one crossing the image draws inside only.
  f6d::Image<Rgb8> c(20, 10, k);
  viz::drawLine(c.view(), -100, -50, -10, -5, w);
  viz::drawLine(c.view(), 1e9, 3, 2e9, 3, w);
  viz::drawLine(c.view(), 0, 0, std::nan(""), 5, w);
  set = 0;
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 20; ++x) set += c(x, y) == w;
  CHECK(set == 0);
  viz::drawLine(c.view(), -50, 4, 70, 4, w);
  for (int x = 0; x < 20; ++x) CHECK(c(x, 4) == w);
  // Epipolar lines every 4 rows from row 2, blended.
  f6d::Image<Rgb8> e(8, 12, k);
  viz::drawEpipolarLines(e.view(), 4, w, 1.0f);
  for (int y = 0; y < 12; ++y) CHECK((e(3, y) == w) == (y % 4 == 2));
  CHECK_THROWS_AS(viz::drawEpipolarLines(e.view(), 0, w), f6d::InvalidArgument);
  // Tint where the mask is 0.
  f6d::Image<std::uint8_t> m(8, 12, 255);
  m(1, 1) = 0;
  f6d::Image<Rgb8> t(8, 12, k);
  viz::tintMasked(t.view(), m.view(), w, 0.5f);
  CHECK(t(1, 1) == Rgb8{128, 128, 128});
  CHECK(t(2, 1) == k);
  // Joining and halving.
  const f6d::Image<Rgb8> a(3, 2, w), b(2, 4, k);
  const auto s =
      viz::concatenate<Rgb8>({a.view(), b.view()}, viz::Layout::kSideBySide, 1, Rgb8{9, 9, 9});
  CHECK(s.size() == f6d::Size{6, 4});
  CHECK(s(0, 0) == w);
  CHECK(s(3, 0) == Rgb8{9, 9, 9});
  CHECK(s(4, 3) == k);
  CHECK(s(0, 3) == Rgb8{9, 9, 9});
  const auto v = viz::concatenate<Rgb8>({a.view(), b.view()}, viz::Layout::kStacked, 0, w);
  CHECK(v.size() == f6d::Size{3, 6});
  CHECK(v(1, 3) == k);
  CHECK(v(2, 3) == w);
  f6d::Image<Rgb8> h(3, 3, k);
  h(0, 0) = Rgb8{100, 0, 0};
  h(1, 0) = Rgb8{200, 0, 0};
  h(2, 2) = Rgb8{0, 40, 0};
  const auto hh = viz::halve(h.view());
  CHECK(hh.size() == f6d::Size{2, 2});
  CHECK(hh(0, 0) == Rgb8{75, 0, 0});  // (100 + 200 + 0 + 0 + 2) / 4
  CHECK(hh(1, 1) == Rgb8{0, 40, 0});  // odd edge averaged with itself
  const auto g = viz::greyToRgb(m.view());
  CHECK(g(1, 1) == k);
  CHECK(g(0, 0) == w);
}

TEST_CASE("viz/draw: rectified pair picture (stacked, masks tinted, epipolar lines)") {
  using f6d::Rgb8;
  namespace viz = f6d::viz;
  f6d::Image<std::uint8_t> l(12, 6, 100), r(12, 6, 50), ml(12, 6, 255), mr(12, 6, 255);
  ml(0, 0) = 0;  // one pixel outside the left lens
  const f6d::Image<Rgb8> p = viz::rectifiedPairPicture(l, r, ml, mr, 4);
  REQUIRE(p.width() == 12);
  REQUIRE(p.height() == 6 + 4 + 6);
  const auto eq = [](Rgb8 a, Rgb8 b) { return a.r == b.r && a.g == b.g && a.b == b.b; };
  // Left on top (grey 100), white gap, right below (grey 50); rows 2 of each carry a line.
  CHECK(eq(p(5, 0), Rgb8{100, 100, 100}));
  CHECK(eq(p(5, 7), viz::colors::kWhite));
  CHECK(eq(p(5, 11), Rgb8{50, 50, 50}));
  CHECK(eq(p(5, 2), viz::mix(Rgb8{100, 100, 100}, viz::colors::kGreen, 0.8f)));
  CHECK(eq(p(5, 12), viz::mix(Rgb8{50, 50, 50}, viz::colors::kGreen, 0.8f)));
  CHECK(eq(p(0, 0), viz::mix(Rgb8{100, 100, 100}, viz::colors::kRed, 0.35f)));
  CHECK(eq(p(1, 0), Rgb8{100, 100, 100}));
  CHECK_THROWS_AS(viz::rectifiedPairPicture(l, r, ml, f6d::Image<std::uint8_t>(3, 3, 1), 4),
                  f6d::InvalidArgument);
}

TEST_CASE("road shear: the road's field from the rig, used by the sheared census SGM") {
  const Fixture& f = fixture();
  auto p = smallParams<ShearConfig>();
  const int saved = f6d::numThreads();
  f6d::StereoFrameResult r[2], plain;
  for (int t : {1, 2}) {
    f6d::setNumThreads(t);
    f6d::StereoPipeline<ShearConfig> pipe(f.rig, p);
    pipe.process(f.frame.left, f.frame.right, r[t - 1]);
    if (t == 1) {
      // The field is groundDisparity of the pipeline's own geometry; the plain range is searched.
      const auto& ground = pipe.matcher().ground();
      f6d::GroundDisparity expected;
      f6d::groundDisparity(pipe.geometry(), pipe.T_vehicle_rect(), pipe.size(), f6d::GroundPlane(),
                           p.matcher.road.max_range, expected);
      REQUIRE(ground.gy.size() == pipe.size());
      CHECK(pipe.matcher().searchRange() == pipe.disparityRange());
      CHECK(pipe.matcher().groundWarp().empty());
      long road = 0, differ = 0;
      for (int y = 0; y < pipe.size().height; ++y)
        for (int x = 0; x < pipe.size().width; ++x) {
          road += std::isfinite(ground.disparity(x, y));
          differ += ground.gy(x, y) != expected.gy(x, y) || ground.gx(x, y) != expected.gx(x, y);
        }
      CHECK(road > long(pipe.size().width) * pipe.size().height / 4);  // the lower part: road
      CHECK(differ == 0);
    }
  }
  f6d::setNumThreads(saved);
  f6d::StereoPipeline<SgmConfig> pipe_plain(f.rig, smallParams<SgmConfig>());
  pipe_plain.process(f.frame.left, f.frame.right, plain);
  long differ_threads = 0, differ_plain = 0;
  for (int y = 0; y < plain.disparity.height(); ++y)
    for (int x = 0; x < plain.disparity.width(); ++x) {
      differ_threads += r[0].disparity.raw(x, y) != r[1].disparity.raw(x, y);
      differ_plain += r[0].disparity.raw(x, y) != plain.disparity.raw(x, y);
    }
  CHECK(differ_threads == 0);
  CHECK(differ_plain > 0);  // the sheared windows are in use
  // Only a matcher with a per-column search and a cost can be road aligned (static_assert).
  STATIC_REQUIRE(!f6d::kRoadAlignable<f6d::stereo::HierarchicalZssd>);
  // A ShearedCensusCost without a field is the census.
  f6d::stereo::ShearedCensusCost none;
  CHECK(!none.sheared());
}

namespace {
/// The road-warp checks of one configuration (see the test case below).
template <class Config>
void checkGroundWarp(const Fixture& f, const typename f6d::StereoPipeline<Config>::Params& p,
                     f6d::StereoFrameResult& out, bool expect_in_cost) {
  using Road = typename Config::DenseStereo;
  f6d::StereoPipeline<Config> pipe(f.rig, p);
  pipe.process(f.frame.left, f.frame.right, out);
  const Road& road_matcher = pipe.matcher();
  CHECK(Road::kShiftInCost == expect_in_cost);
  const int W = pipe.size().width, H = pipe.size().height;
  // g = round(road disparity of the rig), 0 where there is no road.
  f6d::GroundDisparity expected;
  f6d::groundDisparity(pipe.geometry(), pipe.T_vehicle_rect(), pipe.size(), f6d::GroundPlane(),
                       p.matcher.road.max_range, expected);
  const auto g = road_matcher.groundWarp();
  REQUIRE(g.width() == W);
  REQUIRE(g.height() == H);
  long road = 0, bad_g = 0, bad_w = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float e = expected.disparity(x, y);
      const int ge = std::isfinite(e) ? int(std::lround(e)) : 0;
      road += ge > 0;
      bad_g += g(x, y) != ge;
      if (!expect_in_cost) {
        const int src = std::clamp(x - int(g(x, y)), 0, W - 1);
        bad_w += road_matcher.warpedRight()(x, y) != out.right(src, y);
      }
    }
  CHECK(road > long(W) * H / 5);
  CHECK(bad_g == 0);
  CHECK(bad_w == 0);
  if (expect_in_cost) CHECK(road_matcher.warpedRight().empty());
  // The residual range: margin disparities below the plain range (the pipeline's).
  const auto plain_range = f6d::stereo::rangeFromMinDistance(
      pipe.geometry(), W, p.range.min_distance, 0, p.range.margin, p.range.max_disparities);
  const auto& residual = road_matcher.searchRange();
  for (int x = 0; x < W; ++x) {
    REQUIRE(pipe.disparityRange().dmin(x) == plain_range.dmin(x));
    REQUIRE(residual.dmin(x) == plain_range.dmin(x) - p.matcher.road.margin);
    REQUIRE(residual.dmax(x) == plain_range.dmax(x));
  }
  // The same matcher, by hand, on (left, warped right) or with the cost's column shift, gives
  // the residual r; the pipeline's disparity is r + g(x - round(r)) (at least the plain
  // range's dmin) wherever it kept one.
  auto matcher = f6d::DenseStereoTraits<typename Road::InnerMatcher>::make(p.matcher);
  f6d::stereo::DisparityImage res;
  if constexpr (Road::kShiftInCost) {
    REQUIRE(expect_in_cost);
    matcher.cost().setRightColumnShift(g);
    matcher.compute(out.left, out.right, residual, res);
  } else {
    REQUIRE(!expect_in_cost);
    matcher.compute(out.left, road_matcher.warpedRight(), residual, res);
  }
  long kept = 0, wrong = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const std::int16_t d = out.disparity.raw(x, y);
      if (d == f6d::stereo::kInvalidDisparity) continue;
      ++kept;
      const int rr = res.raw(x, y);
      if (rr == f6d::stereo::kInvalidDisparity) {
        ++wrong;
        continue;
      }
      const int ri = int(std::floor((rr + 8) / 16.0));  // round half up, as the pipeline
      const int xw = std::clamp(x - ri, 0, W - 1);
      // Never below the plain range (beyond infinity where there is no road).
      wrong += d != std::max(rr + 16 * g(xw, y), 16 * plain_range.dmin(x));
    }
  CHECK(kept > long(W) * H / 2);
  CHECK(wrong == 0);
  // match(): stage 2 alone on the rectified pair, the same disparities before the lens mask.
  f6d::stereo::DisparityImage again;
  pipe.match(out.left, out.right, again);
  long differ = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (out.disparity.raw(x, y) != f6d::stereo::kInvalidDisparity)
        differ += again.raw(x, y) != out.disparity.raw(x, y);
  CHECK(differ == 0);
  f6d::Image<std::uint8_t> small(W - 1, H);
  CHECK_THROWS_WITH(pipe.match(small, small, again), Catch::Contains("StereoPipeline::match"));
}

}  // namespace

TEST_CASE("road warp: matched relative to the road, the road's disparity added back") {
  const Fixture& f = fixture();
  auto p = smallParams<WarpConfig>();
  const int saved = f6d::numThreads();
  f6d::StereoFrameResult r[2];
  for (int t : {1, 2}) {
    f6d::setNumThreads(t);
    checkGroundWarp<WarpConfig>(f, p, r[t - 1], true);  // census: descriptors shifted
  }
  {
    // A cost without the shift (mutual information): the right image is warped.
    auto pm = smallParams<MiWarpConfig>();
    f6d::StereoFrameResult rm;
    checkGroundWarp<MiWarpConfig>(f, pm, rm, false);
  }
  f6d::setNumThreads(saved);
  CHECK(countDiffering(r[0].disparity, r[1].disparity) == 0);
  // ZSSD (no per-column search) and warp with shear are types that do not exist (see the
  // configuration test); refused at run time: a bad margin, and a road matcher used unprepared.
  auto bad = p;
  bad.matcher.road.margin = -1;
  CHECK_THROWS_WITH(f6d::StereoPipeline<WarpConfig>(f.rig, bad),
                    Catch::Contains("margin must be in [0, 64]"));
  WarpConfig::DenseStereo unprepared;
  f6d::stereo::DisparityImage d;
  CHECK_THROWS_WITH(unprepared.compute(f.frame.left, f.frame.right, d),
                    Catch::Contains("call prepare() first"));
}

TEST_CASE("road prior: the road plane fitted per frame, its disparity favoured in pass 2") {
  const Fixture& f = fixture();
  auto p = smallParams<PriorConfig>();
  auto& road = p.matcher.road;
  road.prior_weight = 4;
  road.fit_tolerance = 3.0;  // px at this quarter resolution (8 at full size)
  // The assumed road pitched by 1.5 degrees and 10 cm too high: the fit to the first pass comes
  // close to the renderer's road (the vehicle frame's y = 0).
  const double a = 1.5 * 3.14159265358979323846 / 180.0;
  road.plane.normal = Eigen::Vector3d(0.0, std::cos(a), std::sin(a));
  road.plane.offset = 0.10;
  const int saved = f6d::numThreads();
  f6d::StereoFrameResult r[2];
  for (int t : {1, 2}) {
    f6d::setNumThreads(t);
    f6d::StereoPipeline<PriorConfig> pipe(f.rig, p);
    pipe.process(f.frame.left, f.frame.right, r[t - 1]);
    const auto& road_matcher = pipe.matcher();
    REQUIRE(road_matcher.roadPlaneFitted());
    const f6d::GroundPlane& g = road_matcher.roadPlane();
    // The road's disparity of the fitted, the assumed and the true plane, compared over the
    // true road's pixels.
    f6d::GroundDisparity truth, assumed, fit_field;
    f6d::groundDisparity(pipe.geometry(), pipe.T_vehicle_rect(), pipe.size(), f6d::GroundPlane(),
                         road.max_range, truth);
    f6d::groundDisparity(pipe.geometry(), pipe.T_vehicle_rect(), pipe.size(), road.plane,
                         road.max_range, assumed);
    f6d::groundDisparity(pipe.geometry(), pipe.T_vehicle_rect(), pipe.size(), g, road.max_range,
                         fit_field);
    double se_fit = 0, se_assumed = 0;
    long n = 0;
    for (int y = 0; y < pipe.size().height; ++y)
      for (int x = 0; x < pipe.size().width; ++x) {
        const float d0 = truth.disparity(x, y), d1 = assumed.disparity(x, y),
                    d2 = fit_field.disparity(x, y);
        if (!std::isfinite(d0) || !std::isfinite(d1) || !std::isfinite(d2)) continue;
        se_fit += double(d2 - d0) * double(d2 - d0);
        se_assumed += double(d1 - d0) * double(d1 - d0);
        ++n;
      }
    REQUIRE(n > 5000);
    const double rms_fit = std::sqrt(se_fit / double(n)),
                 rms_assumed = std::sqrt(se_assumed / double(n));
    INFO("fitted plane " << g.normal.transpose() << ", " << g.offset << "; road disparity RMS "
                         << rms_fit << " px against " << rms_assumed << " px assumed");
    // Measured: 0.19 against 0.68 px. The fit is exact on exact disparities
    // (test_ground_plane.cpp); what is left is the matcher's bias at this quarter resolution.
    CHECK(rms_assumed > 0.5);
    CHECK(rms_fit < 0.4 * rms_assumed);
    CHECK(g.normal.norm() == Approx(1.0));
    // The warp is the fitted road's rounded disparity.
    const int W = pipe.size().width, H = pipe.size().height;
    f6d::GroundDisparity fitted;
    f6d::groundDisparity(pipe.geometry(), pipe.T_vehicle_rect(), pipe.size(), g, road.max_range,
                         fitted);
    long bad_g = 0;
    f6d::Image<float> centre(W, H);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const float e = fitted.disparity(x, y);
        const int ge = std::isfinite(e) ? int(std::lround(e)) : 0;
        bad_g += road_matcher.groundWarp()(x, y) != ge;
        centre(x, y) =
            std::isfinite(e) && ge > 0 ? e - float(ge) : std::numeric_limits<float>::quiet_NaN();
      }
    CHECK(bad_g == 0);
    // Pass 2 by hand: the same matcher with the fitted warp and the prior at the fitted road,
    // r -> r + g(x - round r) (at least the plain range's dmin), equals match().
    f6d::stereo::DisparityImage again;
    pipe.match(r[t - 1].left, r[t - 1].right, again);
    auto matcher = f6d::DenseStereoTraits<PriorConfig::DenseStereo::InnerMatcher>::make(p.matcher);
    matcher.cost().setRightColumnShift(road_matcher.groundWarp());
    matcher.cost().setFavouredDisparity(centre.view(), road.prior_weight);
    f6d::stereo::DisparityImage res;
    matcher.compute(r[t - 1].left, r[t - 1].right, road_matcher.searchRange(), res);
    long kept = 0, wrong = 0, masked_differ = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const int rr = res.raw(x, y);
        int expected = f6d::stereo::kInvalidDisparity;
        if (rr != f6d::stereo::kInvalidDisparity) {
          const int ri = int(std::floor((rr + 8) / 16.0));
          const int xw = std::clamp(x - ri, 0, W - 1);
          expected = std::max(rr + 16 * road_matcher.groundWarp()(xw, y),
                              16 * pipe.disparityRange().dmin(x));
        }
        kept += expected != f6d::stereo::kInvalidDisparity;
        wrong += again.raw(x, y) != expected;
        if (r[t - 1].disparity.raw(x, y) != f6d::stereo::kInvalidDisparity)
          masked_differ += r[t - 1].disparity.raw(x, y) != again.raw(x, y);
      }
    CHECK(kept > long(W) * H / 2);
    CHECK(wrong == 0);
    CHECK(masked_differ == 0);
  }
  f6d::setNumThreads(saved);
  CHECK(countDiffering(r[0].disparity, r[1].disparity) == 0);
  // A prior without the warp and a prior on a cost that cannot shift (mutual information) are
  // types that do not exist (see the configuration test). Refused at run time: a weight below 1
  // or above the cost's maxCost(), a bad tolerance.
  auto neg = p;
  neg.matcher.road.prior_weight = -2;
  CHECK_THROWS_WITH(f6d::StereoPipeline<PriorConfig>(f.rig, neg),
                    Catch::Contains("prior_weight must be >= 1"));
  auto tol = p;
  tol.matcher.road.fit_tolerance = 0.0;
  CHECK_THROWS_WITH(f6d::StereoPipeline<PriorConfig>(f.rig, tol), Catch::Contains("fit_tolerance"));
  auto big = p;
  big.matcher.road.prior_weight = 1000;
  CHECK_THROWS_WITH(f6d::StereoPipeline<PriorConfig>(f.rig, big),
                    Catch::Contains("weight must be in [0, "));
}

/// RMS (px) over the true road's pixels of the road disparity of `plane` against the true road's.
template <class Pipe>
double roadDisparityRms(const Pipe& pipe, const f6d::GroundPlane& plane, double max_range) {
  f6d::GroundDisparity truth, field;
  f6d::groundDisparity(pipe.geometry(), pipe.T_vehicle_rect(), pipe.size(), f6d::GroundPlane(),
                       max_range, truth);
  f6d::groundDisparity(pipe.geometry(), pipe.T_vehicle_rect(), pipe.size(), plane, max_range,
                       field);
  double se = 0;
  long n = 0;
  for (int y = 0; y < pipe.size().height; ++y)
    for (int x = 0; x < pipe.size().width; ++x) {
      const float d0 = truth.disparity(x, y), d1 = field.disparity(x, y);
      if (!std::isfinite(d0) || !std::isfinite(d1)) continue;
      se += double(d1 - d0) * double(d1 - d0);
      ++n;
    }
  REQUIRE(n > 5000);
  return std::sqrt(se / double(n));
}

TEST_CASE("road prior in one pass: half-resolution first pass, or the road tracked") {
  const Fixture& f = fixture();
  using HalfConfig = CylinderConfig<f6d::presets::HalfResRoadPriorCensusSgm8>;
  using TrackedConfig = CylinderConfig<f6d::presets::TrackedRoadPriorCensusSgm8>;
  f6d::RoadParams road;
  road.prior_weight = 4;
  road.fit_tolerance = 3.0;
  const double a = 1.5 * 3.14159265358979323846 / 180.0;
  road.plane.normal = Eigen::Vector3d(0.0, std::cos(a), std::sin(a));
  road.plane.offset = 0.10;
  // Half resolution: this frame's road from the coarse pass, one full pass; the same output
  // on 1 and 2 threads.
  auto hp = smallParams<HalfConfig>();
  hp.matcher.road = road;
  const int saved = f6d::numThreads();
  f6d::StereoFrameResult h[2];
  for (int t : {1, 2}) {
    f6d::setNumThreads(t);
    f6d::StereoPipeline<HalfConfig> pipe(f.rig, hp);
    pipe.process(f.frame.left, f.frame.right, h[t - 1]);
    REQUIRE(pipe.matcher().roadPlaneFitted());
    CHECK(pipe.matcher().lastPasses() == 1);
    const double rms_fit = roadDisparityRms(pipe, pipe.matcher().roadPlane(), road.max_range);
    const double rms_assumed = roadDisparityRms(pipe, road.plane, road.max_range);
    INFO("half resolution: road disparity RMS " << rms_fit << " px, assumed " << rms_assumed);
    CHECK(rms_assumed > 0.5);
    CHECK(rms_fit < 0.5 * rms_assumed);
    CHECK(h[t - 1].disparity.countValid() > std::size_t(pipe.size().width) * 50);
  }
  f6d::setNumThreads(saved);
  CHECK(countDiffering(h[0].disparity, h[1].disparity) == 0);
  // Tracked: two passes on the first frame, then one with the road fitted to the last result;
  // resetRoad() starts again.
  auto tp = smallParams<TrackedConfig>();
  tp.matcher.road = road;
  f6d::StereoPipeline<TrackedConfig> pipe(f.rig, tp);
  f6d::StereoFrameResult r;
  pipe.process(f.frame.left, f.frame.right, r);
  auto& m = pipe.matcher();
  CHECK(m.lastPasses() == 2);
  REQUIRE(m.tracking());
  const f6d::GroundPlane tracked = m.trackedRoad();
  CHECK(roadDisparityRms(pipe, tracked, road.max_range) <
        0.5 * roadDisparityRms(pipe, road.plane, road.max_range));
  pipe.process(f.frame2.left, f.frame2.right, r);
  CHECK(m.lastPasses() == 1);
  CHECK(m.roadPlane().normal == tracked.normal);
  CHECK(m.roadPlane().offset == tracked.offset);
  // predictRoad: a point of the plane moved by the vehicle's motion lies on the moved plane.
  const f6d::GroundPlane before = m.trackedRoad();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.02, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.1, -0.05, -1.2);
  m.predictRoad(T);
  const f6d::GroundPlane after = m.trackedRoad();
  for (const Eigen::Vector3d& q : {Eigen::Vector3d(1, 0, 5), Eigen::Vector3d(-2, 0, 20)}) {
    // The point of `before` below q.
    const Eigen::Vector3d p =
        q + (before.offset - before.normal.dot(q)) / before.normal.squaredNorm() * before.normal;
    CHECK(before.normal.dot(p) == Approx(before.offset).margin(1e-12));
    CHECK(after.normal.dot(T * p) == Approx(after.offset).margin(1e-9));
  }
  m.resetRoad();
  CHECK(!m.tracking());
  pipe.process(f.frame.left, f.frame.right, r);
  CHECK(m.lastPasses() == 2);
}

TEST_CASE("census lens_step: census rows spaced by the lens's resolution, per column") {
  const Fixture& f = fixture();
  auto p = smallParams<SgmConfig>();
  f6d::stereo::CensusParams c;
  c.lens_step = 0.65;
  p.matcher.cost = f6d::stereo::CensusCost(c);
  f6d::StereoPipeline<SgmConfig> pipe(f.rig, p);
  const auto& cost = pipe.matcher().cost();
  REQUIRE(cost.columnSteps());
  const int W = pipe.size().width;
  const double yc = 0.5 * (pipe.size().height - 1);
  int centre_step = 0, edge_step = 0;
  for (StereoSide s : {StereoSide::kLeft, StereoSide::kRight}) {
    const auto& steps = s == StereoSide::kLeft ? cost.columnStepsLeft() : cost.columnStepsRight();
    REQUIRE(int(steps.size()) == W);
    long differ = 0;
    for (int x = 0; x < W; ++x) {
      Eigen::Vector2d a, b;
      int expected = 1;
      if (pipe.rectification().sourcePoint(s, Eigen::Vector2d(x, yc - 0.5), a) &&
          pipe.rectification().sourcePoint(s, Eigen::Vector2d(x, yc + 0.5), b))
        expected = int(std::clamp<long>(std::lround(0.65 / (b - a).norm()), 1,
                                        f6d::stereo::kMaxCensusColumnStep));
      differ += int(steps[std::size_t(x)]) != expected;
    }
    CHECK(differ == 0);
    centre_step = steps[std::size_t(W / 2)];
    edge_step = steps[std::size_t(W - 1)];
  }
  // The cylinder stretches the fisheye vertically towards the edges (1.8 rows per lens pixel in
  // the middle, about 5 at 75 degrees).
  CHECK(centre_step == 1);
  CHECK(edge_step >= 3);
  f6d::StereoFrameResult out;
  pipe.process(f.frame.left, f.frame.right, out);
  long matched = 0;
  for (int y = 0; y < out.disparity.height(); ++y)
    for (int x = 0; x < out.disparity.width(); ++x) matched += out.disparity.valid(x, y);
  CHECK(matched > long(W) * pipe.size().height / 2);
  // The same through the road prior's cost wrapper (it forwards setLensResolution).
  auto pp = smallParams<PriorConfig>();
  pp.matcher.cost =
      f6d::stereo::DisparityPriorCost<f6d::stereo::CensusCost>(f6d::stereo::CensusCost(c));
  const f6d::StereoPipeline<PriorConfig> road(f.rig, pp);
  CHECK(road.matcher().matcher().cost().base().columnStepsLeft() == cost.columnStepsLeft());
  CHECK(road.matcher().matcher().cost().base().columnStepsRight() == cost.columnStepsRight());
  // Without lens_step: no column steps. Refused: a step outside [0, 16]; a cost without
  // census rows (ZSSD, mutual information) has no lens_step (configuration test).
  const f6d::StereoPipeline<SgmConfig> plain_pipe(f.rig, smallParams<SgmConfig>());
  CHECK(!plain_pipe.matcher().cost().columnSteps());
  c.lens_step = 20.0;
  CHECK_THROWS_WITH(f6d::stereo::CensusCost(c), Catch::Contains("lens_step must be in [0, 16]"));
  c.lens_step = -1.0;
  CHECK_THROWS_AS(f6d::stereo::CensusCost(c), f6d::InvalidArgument);
}
