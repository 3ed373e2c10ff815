// Tests of f6d/rectify/rectification.hpp: the common orientation, the virtual cameras and
// geometry objects, the tables against the exact map, epipolar rows through the tables,
// invalid regions, planar versus cylindrical, thread independence and bad input.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "f6d/camera/equidistant.hpp"
#include "f6d/camera/kannala_brandt4.hpp"
#include "f6d/camera/pinhole.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/rig.hpp"
#include "test_support.hpp"

namespace {

using Eigen::Matrix3d;
using Eigen::Vector2d;
using Eigen::Vector3d;
using f6d::RectificationMap;
using f6d::RectificationOptions;
using f6d::StereoSide;
using f6d::test::throughTable;
using Fisheye = f6d::Equidistant<double>;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

struct ThreadGuard {
  int saved = f6d::numThreads();
  ~ThreadGuard() { f6d::setNumThreads(saved); }
};

/// A small version of the paper's rig (quarter resolution) for the fast tests.
f6d::StereoRig<Fisheye> smallRig(double max_theta_deg = 125.0) {
  f6d::sim::DefaultRigOptions o;
  o.scale = 0.25;
  o.max_theta = max_theta_deg * kDeg;
  return f6d::sim::defaultRig(o);
}

RectificationOptions smallOptions() {
  RectificationOptions o;
  o.size = {407, 100};
  return o;
}

/// Random points in the left rectified frame: azimuth within +-az_deg, inside the vertical
/// field of view, 2 to 60 m away.
std::vector<Vector3d> randomPoints(int n, double az_deg, double vfov_deg, std::mt19937& rng) {
  std::uniform_real_distribution<double> az(-az_deg * kDeg, az_deg * kDeg);
  std::uniform_real_distribution<double> el(-0.45 * vfov_deg * kDeg, 0.45 * vfov_deg * kDeg);
  std::uniform_real_distribution<double> range(2.0, 60.0);
  std::vector<Vector3d> pts;
  for (int i = 0; i < n; ++i) {
    const double a = az(rng), t = std::tan(el(rng)), r = range(rng);
    // Y/Z = t: the row; X/Z = tan(a): the column.
    const Vector3d d(std::sin(a), t * std::cos(a), std::cos(a));
    pts.push_back(r * d.normalized());
  }
  return pts;
}

/// Angle of a camera-frame ray off the optical axis.
double theta(const Vector3d& p) {
  return std::atan2(p.head<2>().norm(), p.z());
}

}  // namespace

TEST_CASE("rectified orientation: orthonormal, x along the baseline, the sim's convention") {
  const auto rig = smallRig();
  for (auto mode :
       {f6d::RectifiedOrientation::kMeanOpticalAxis, f6d::RectifiedOrientation::kVehicleLevel}) {
    RectificationOptions o = smallOptions();
    o.orientation = mode;
    const RectificationMap<Fisheye> m(rig, o);
    for (StereoSide s : {StereoSide::kLeft, StereoSide::kRight}) {
      const Matrix3d& R = m.rotation(s);
      F6D_CHECK_NEAR((R * R.transpose() - Matrix3d::Identity()).norm(), 0.0, 1e-12);
      F6D_CHECK_NEAR(R.determinant(), 1.0, 1e-12);
    }
    // The right centre is (b, 0, 0) in the left rectified frame.
    const Vector3d c = m.R_rect_left() * rig.T_left_right.translation();
    F6D_CHECK_NEAR(c.x(), rig.baseline(), 1e-12);
    F6D_CHECK_NEAR(c.y(), 0.0, 1e-12);
    F6D_CHECK_NEAR(c.z(), 0.0, 1e-12);
    F6D_CHECK_NEAR(m.baseline(), 0.5, 1e-12);
    // R_rect_right = R_rect_left R_left_right.
    F6D_CHECK_NEAR((m.R_rect_right() - m.R_rect_left() * rig.T_left_right.linear()).norm(), 0.0,
                   1e-12);
    // T_vehicle_rect maps rectified directions into the vehicle frame like the left camera.
    const Vector3d d(0.3, -0.2, 1.0);
    F6D_CHECK_NEAR(
        (m.T_vehicle_rect().linear() * (m.R_rect_left() * d) - rig.T_vehicle_left.linear() * d)
            .norm(),
        0.0, 1e-12);
    F6D_CHECK_NEAR((m.T_vehicle_rect().translation() - rig.T_vehicle_left.translation()).norm(),
                   0.0, 0.0);
    if (mode == f6d::RectifiedOrientation::kMeanOpticalAxis) {
      // The simulator's rectified rigs use the same frame.
      const Matrix3d R_left_rect = f6d::sim::rectifyingRotation(rig);
      F6D_CHECK_NEAR((m.R_rect_left().transpose() - R_left_rect).norm(), 0.0, 1e-12);
      // z is the mean optical axis made orthogonal to x: it lies in the plane of x and the mean.
      const Vector3d zm = (Vector3d::UnitZ() + rig.T_left_right.linear() * Vector3d::UnitZ());
      F6D_CHECK_NEAR(m.R_rect_left().row(1).dot(zm), 0.0, 1e-12);
    } else {
      // The rectified y axis is the vehicle's down direction (the rig's baseline is level).
      const Vector3d y_vehicle = m.T_vehicle_rect().linear() * Vector3d::UnitY();
      F6D_CHECK_NEAR((y_vehicle - Vector3d(0, -1, 0)).norm(), 0.0, 1e-9);
      const Vector3d z_vehicle = m.T_vehicle_rect().linear() * Vector3d::UnitZ();
      F6D_CHECK_NEAR(z_vehicle.y(), 0.0, 1e-9);  // horizontal
      CHECK(z_vehicle.z() > 0.99);               // forward
    }
  }
}

TEST_CASE("virtual camera, geometry object and the default 150 x 25 degree cylinder") {
  const auto rig = f6d::sim::defaultRig();  // full size: 1628 x 1236
  const RectificationMap<Fisheye> m(rig);
  INFO("build time of both 1628x400 tables: " << m.buildMilliseconds() << " ms with "
                                              << f6d::numThreads() << " threads");
  CHECK(m.size() == (f6d::Size{1628, 400}));
  CHECK(m.sourceSize() == (f6d::Size{1628, 1236}));
  const auto& cam = m.camera();
  F6D_CHECK_NEAR(cam.fu(), 1628.0 / (150 * kDeg), 1e-9);
  F6D_CHECK_NEAR(cam.fv(), 200.0 / std::tan(12.5 * kDeg), 1e-9);
  F6D_CHECK_NEAR(cam.cu(), 813.5, 0);
  F6D_CHECK_NEAR(cam.cv(), 199.5, 0);
  // The image edges are at +-75 degrees azimuth and +-12.5 degrees on the centre column.
  F6D_CHECK_NEAR((-0.5 - cam.cu()) / cam.fu(), -75 * kDeg, 1e-12);
  F6D_CHECK_NEAR(std::atan((399.5 - cam.cv()) / cam.fv()), 12.5 * kDeg, 1e-12);
  // The paper's rig sees the whole rectified field of view.
  CHECK(m.table(StereoSide::kLeft).validCount() == std::size_t(1628) * 400);
  CHECK(m.table(StereoSide::kRight).validCount() == std::size_t(1628) * 400);

  const f6d::CylindricalStereo<double> geo = m.geometry();
  F6D_CHECK_NEAR(geo.baseline(), rig.baseline(), 1e-15);
  F6D_CHECK_NEAR(geo.fu(), cam.fu(), 0);
  // measure() of a rectified-frame point = projection through both source cameras and back.
  std::mt19937 rng(1);
  double worst_u = 0, worst_v = 0, worst_d = 0;
  for (const Vector3d& p : randomPoints(500, 72, 25, rng)) {
    Vector3d uvd;
    REQUIRE(geo.measure(p, uvd));
    const Vector3d pl = m.R_rect_left().transpose() * p;
    const Vector3d pr = rig.T_right_left() * pl;
    Fisheye::Vec2 sl, sr;
    REQUIRE(rig.left.project(pl, sl));
    REQUIRE(rig.right.project(pr, sr));
    Vector2d ul(0, 0), ur(0, 0);
    REQUIRE(m.rectifiedPoint(StereoSide::kLeft, sl, ul));
    REQUIRE(m.rectifiedPoint(StereoSide::kRight, sr, ur));
    worst_u = std::max(worst_u, std::abs(ul.x() - uvd.x()));
    worst_v = std::max({worst_v, std::abs(ul.y() - uvd.y()), std::abs(ur.y() - uvd.y())});
    worst_d = std::max(worst_d, std::abs(ul.x() - ur.x() - uvd.z()));
  }
  INFO("max |u|, |v|, |d| error: " << worst_u << " " << worst_v << " " << worst_d);
  CHECK(worst_u < 1e-6);
  CHECK(worst_v < 1e-6);
  CHECK(worst_d < 1e-6);
}

TEST_CASE("rows are epipolar: exactly, and through the fixed-point tables to 0.05 px") {
  const auto rig = f6d::sim::defaultRig();
  for (auto mode :
       {f6d::RectifiedOrientation::kMeanOpticalAxis, f6d::RectifiedOrientation::kVehicleLevel}) {
    RectificationOptions o;
    o.orientation = mode;
    const RectificationMap<Fisheye> m(rig, o);
    std::mt19937 rng(17);
    double exact = 0, table = 0;
    int n = 0;
    for (const Vector3d& p : randomPoints(3000, 74, 24, rng)) {
      const Vector3d pl = m.R_rect_left().transpose() * p;
      const Vector3d pr = rig.T_right_left() * pl;
      Fisheye::Vec2 sl, sr;
      if (!rig.left.project(pl, sl) || !rig.right.project(pr, sr)) continue;
      Vector2d el(0, 0), er(0, 0), tl(0, 0), tr(0, 0);
      REQUIRE(m.rectifiedPoint(StereoSide::kLeft, sl, el));
      REQUIRE(m.rectifiedPoint(StereoSide::kRight, sr, er));
      exact = std::max(exact, std::abs(el.y() - er.y()));
      if (!throughTable(m, StereoSide::kLeft, sl, tl) ||
          !throughTable(m, StereoSide::kRight, sr, tr))
        continue;
      table = std::max(table, std::abs(tl.y() - tr.y()));
      ++n;
    }
    INFO("orientation " << int(mode) << ": max |v_left - v_right| exact " << exact
                        << " px, through the tables " << table << " px over " << n << " points");
    CHECK(n > 2500);
    CHECK(exact < 1e-6);
    CHECK(table <= 0.05);
  }
}

TEST_CASE("planar rectification keeps rows epipolar too") {
  const auto rig = smallRig();
  RectificationOptions o;
  o.size = {800, 200};
  o.hfov_deg = 120;
  o.vfov_deg = 40;
  const RectificationMap<Fisheye, f6d::Pinhole<double>> m(rig, o);
  const f6d::PinholeStereo<double> geo = m.geometry();
  std::mt19937 rng(3);
  double worst = 0, worst_d = 0;
  for (const Vector3d& p : randomPoints(1000, 55, 35, rng)) {
    const Vector3d pl = m.R_rect_left().transpose() * p;
    Fisheye::Vec2 sl, sr;
    REQUIRE(rig.left.project(pl, sl));
    REQUIRE(rig.right.project(rig.T_right_left() * pl, sr));
    Vector2d ul(0, 0), ur(0, 0);
    REQUIRE(m.rectifiedPoint(StereoSide::kLeft, sl, ul));
    REQUIRE(m.rectifiedPoint(StereoSide::kRight, sr, ur));
    Vector3d uvd;
    REQUIRE(geo.measure(p, uvd));
    worst = std::max(worst, std::abs(ul.y() - ur.y()));
    worst_d = std::max(worst_d, std::abs(ul.x() - ur.x() - uvd.z()));
  }
  CHECK(worst < 1e-6);
  CHECK(worst_d < 1e-6);
}

TEST_CASE("table entries are the exact map within the fixed-point step") {
  const auto rig = smallRig();
  const RectificationMap<Fisheye> m(rig, smallOptions());
  double worst = 0;
  for (StereoSide s : {StereoSide::kLeft, StereoSide::kRight}) {
    f6d::Image<float> mx, my;
    m.sourceMaps(s, mx, my);
    for (int y = 0; y < m.size().height; ++y)
      for (int x = 0; x < m.size().width; ++x) {
        Vector2d exact(0, 0), q(0, 0);
        REQUIRE(m.sourcePoint(s, Vector2d(x, y), exact));
        REQUIRE(m.table(s).sourcePoint(x, y, q.x(), q.y()));
        worst = std::max(worst, (exact - q).cwiseAbs().maxCoeff());
        // The float maps hold the same exact positions (rounded to float).
        F6D_REQUIRE_NEAR(mx(x, y), exact.x(), 1e-4);
        F6D_REQUIRE_NEAR(my(x, y), exact.y(), 1e-4);
      }
  }
  INFO("max |table - exact| = " << worst << " px");
  CHECK(worst <= 1.0 / 256 + 1e-9);
}

TEST_CASE("pixels outside the lens's valid region are invalid (Equidistant and KB4 theta_max)") {
  ThreadGuard guard;
  // Equidistant with a 60 degree domain: the +-75 degree cylinder loses its outer columns.
  const auto rig = smallRig(60.0);
  const RectificationMap<Fisheye> m(rig, smallOptions());
  const double tmax = rig.left.thetaMax();
  REQUIRE(std::abs(tmax - 60 * kDeg) < 1e-9);
  const double margin = 2.0 / rig.left.fx();  // two source pixels in angle
  for (StereoSide s : {StereoSide::kLeft, StereoSide::kRight}) {
    const auto& t = m.table(s);
    const Fisheye& cam = s == StereoSide::kLeft ? rig.left : rig.right;
    std::size_t invalid = 0;
    for (int y = 0; y < m.size().height; ++y)
      for (int x = 0; x < m.size().width; ++x) {
        const auto& cyl = m.camera();
        Vector3d ray;
        REQUIRE(cyl.unproject(Vector2d(x, y), ray));
        const double th = theta(m.rotation(s).transpose() * ray);
        if (t.valid(x, y)) {
          REQUIRE(th <= tmax);
          double sx = 0, sy = 0;
          REQUIRE(t.sourcePoint(x, y, sx, sy));
          const auto x0 = std::floor(std::min(sx, rig.image_size.width - 2.0));
          const auto y0 = std::floor(std::min(sy, rig.image_size.height - 2.0));
          REQUIRE(cam.isValidPixel(Fisheye::Vec2(x0, y0)));
          REQUIRE(cam.isValidPixel(Fisheye::Vec2(x0 + 1, y0 + 1)));
        } else {
          ++invalid;
          REQUIRE(th > tmax - margin);
          CHECK(m.validMask(s)(x, y) == 0);
        }
      }
    // About (75 - 60) / 75 of the columns are outside (a bit more at the top and bottom rows).
    const double frac = double(invalid) / (m.size().width * m.size().height);
    INFO("invalid fraction " << frac);
    CHECK(frac > 0.18);
    CHECK(frac < 0.26);
    // Remap writes the fill value there.
    f6d::Image<std::uint8_t> src(rig.image_size.width, rig.image_size.height, 100), out(m.size());
    m.remap(s, src, out, 7);
    for (int y = 0; y < m.size().height; ++y)
      for (int x = 0; x < m.size().width; ++x) REQUIRE(out(x, y) == (t.valid(x, y) ? 100 : 7));
  }

  // KB4 (OpenCV's fisheye model) with a 65 degree cap, on a pinhole-centred imager.
  using KB4 = f6d::KannalaBrandt4<double>;
  KB4::VecN p;
  p << 250, 250, 399.5, 299.5, 0.01, -0.002, 0.0, 0.0;
  const KB4 kb(p, 65 * kDeg);
  Eigen::Isometry3d T_lr = Eigen::Isometry3d::Identity();
  T_lr.translation() = Vector3d(0.3, 0, 0);
  const f6d::StereoRig<KB4> krig(kb, kb, f6d::Size{800, 600}, T_lr);
  RectificationOptions ko;
  ko.size = {600, 150};
  ko.vfov_deg = 40;
  const RectificationMap<KB4> km(krig, ko);
  std::size_t bad = 0, invalid = 0;
  const auto& kt = km.table(StereoSide::kLeft);
  for (int y = 0; y < ko.size.height; ++y)
    for (int x = 0; x < ko.size.width; ++x) {
      Vector3d ray;
      REQUIRE(km.camera().unproject(Vector2d(x, y), ray));
      const double th = theta(km.rotation(StereoSide::kLeft).transpose() * ray);
      if (kt.valid(x, y)) bad += th > kb.thetaMax();
      if (!kt.valid(x, y)) {
        ++invalid;
        bad += th < kb.thetaMax() - 2.0 / 250;
      }
    }
  CHECK(bad == 0);
  CHECK(invalid > 0);

  // The tables do not depend on the thread count.
  f6d::setNumThreads(1);
  const RectificationMap<Fisheye> m1(rig, smallOptions());
  f6d::setNumThreads(3);
  const RectificationMap<Fisheye> m3(rig, smallOptions());
  for (StereoSide s : {StereoSide::kLeft, StereoSide::kRight}) {
    const auto& a = m1.table(s);
    const auto& b = m3.table(s);
    long diff = 0;
    for (int y = 0; y < a.size().height; ++y)
      for (int x = 0; x < a.size().width; ++x)
        diff += a.coordinates()(x, y) != b.coordinates()(x, y) ||
                a.fractions()(x, y) != b.fractions()(x, y) ||
                a.validMask()(x, y) != b.validMask()(x, y);
    CHECK(diff == 0);
  }
}

TEST_CASE("pixels whose footprint leaves a small source image are invalid") {
  // A 60 degree pinhole pair cannot fill a 150 degree cylinder.
  const f6d::Pinhole<double> pin(500, 500, 319.5, 239.5);
  Eigen::Isometry3d T_lr = Eigen::Isometry3d::Identity();
  T_lr.translation() = Vector3d(0.2, 0, 0);
  const f6d::StereoRig<f6d::Pinhole<double>> rig(pin, pin, f6d::Size{640, 480}, T_lr);
  RectificationOptions o;
  o.size = {500, 120};
  const RectificationMap<f6d::Pinhole<double>> m(rig, o);
  const auto& t = m.table(StereoSide::kLeft);
  for (int y = 0; y < o.size.height; ++y)
    for (int x = 0; x < o.size.width; ++x) {
      Vector2d uv(0, 0);
      const bool in_front = m.sourcePoint(StereoSide::kLeft, Vector2d(x, y), uv);
      const bool inside = in_front && uv.x() >= 0.5 / 128 && uv.y() >= 0.5 / 128 &&
                          uv.x() <= 639 - 0.5 / 128 && uv.y() <= 479 - 0.5 / 128;
      const bool outside = !in_front || uv.x() < -0.5 / 128 || uv.y() < -0.5 / 128 ||
                           uv.x() > 639 + 0.5 / 128 || uv.y() > 479 + 0.5 / 128;
      if (inside) REQUIRE(t.valid(x, y));
      if (outside) REQUIRE_FALSE(t.valid(x, y));
    }
  CHECK(t.validCount() > 0);
  CHECK(t.validCount() < std::size_t(500) * 120 / 2);
}

TEST_CASE("planar versus cylindrical at 150 degrees (paper Fig. 6 versus Fig. 8)") {
  // Same centre resolution (fu) as the paper's cylinder: the plane needs 2 tan(75 deg) /
  // (150 deg in rad) = 2.85 times the width, and samples the edge 1 / cos^2(75 deg) = 14.9
  // times more densely than the centre, while the cylinder samples every azimuth alike.
  const auto rig = smallRig();
  const double fu_cyl = 1628.0 / (150 * kDeg);
  const double width_ratio = 2 * std::tan(75 * kDeg) / (150 * kDeg);
  F6D_CHECK_NEAR(width_ratio, 2.851, 0.001);
  const int planar_width = static_cast<int>(std::ceil(1628 * width_ratio));
  RectificationOptions po;
  po.size = {planar_width, 400};
  po.hfov_deg = 150;
  po.vfov_deg = 25;
  const RectificationMap<Fisheye, f6d::Pinhole<double>> planar(rig, po);
  const RectificationMap<Fisheye> cyl(rig, RectificationOptions{});
  F6D_CHECK_NEAR(planar.camera().fx() / fu_cyl, 1.0, 1e-3);
  F6D_CHECK_NEAR(cyl.camera().fu(), fu_cyl, 1e-9);
  // Pixels per degree of azimuth at the centre and at 74 degrees.
  const auto ppd = [](auto&& u_of_az, double az) {
    return (u_of_az((az + 0.5) * kDeg) - u_of_az((az - 0.5) * kDeg));
  };
  const auto pu = [&](double a) { return planar.camera().fx() * std::tan(a); };
  const auto cu = [&](double a) { return cyl.camera().fu() * a; };
  const double planar_stretch = ppd(pu, 74) / ppd(pu, 0);
  const double cyl_stretch = ppd(cu, 74) / ppd(cu, 0);
  INFO("planar: width " << planar_width << " px, edge/centre sampling " << planar_stretch
                        << "; cylindrical: width 1628 px, " << cyl_stretch);
  CHECK(planar_stretch > 12.0);
  F6D_CHECK_NEAR(cyl_stretch, 1.0, 1e-9);
  // At the paper's 1628 columns a plane has 2.85 times less resolution at the centre: the
  // shrinking of the parked vehicle in Fig. 6.
  RectificationOptions p1628;
  p1628.hfov_deg = 150;
  const RectificationMap<Fisheye, f6d::Pinhole<double>> planar_small(rig, p1628);
  F6D_CHECK_NEAR(fu_cyl / planar_small.camera().fx(), width_ratio, 1e-3);
}

TEST_CASE("float rigs and float virtual cameras give the same tables within a step") {
  const auto rig = smallRig();
  const RectificationMap<Fisheye> md(rig, smallOptions());
  const auto rigf = rig.cast<float>();
  const RectificationMap<f6d::Equidistant<float>, f6d::Cylindrical<float>> mf(rigf, smallOptions());
  F6D_CHECK_NEAR(mf.camera().fu(), md.camera().fu(), 1e-3);
  const f6d::CylindricalStereo<float> gf = mf.geometry();
  F6D_CHECK_NEAR(gf.baseline(), 0.5, 1e-6);
  double worst = 0;
  std::size_t valid_diff = 0;
  for (int y = 0; y < md.size().height; ++y)
    for (int x = 0; x < md.size().width; ++x) {
      double ax = 0, ay = 0, bx = 0, by = 0;
      const bool va = md.table(StereoSide::kRight).sourcePoint(x, y, ax, ay);
      const bool vb = mf.table(StereoSide::kRight).sourcePoint(x, y, bx, by);
      valid_diff += va != vb;
      if (va && vb) worst = std::max({worst, std::abs(ax - bx), std::abs(ay - by)});
    }
  CHECK(valid_diff == 0);
  CHECK(worst <= 2.0 / 128);
}

TEST_CASE("bad options, rigs and images are rejected with a message naming the problem") {
  using Catch::Matchers::Contains;
  const auto rig = smallRig();
  RectificationOptions o = smallOptions();
  o.size = {0, 100};
  CHECK_THROWS_WITH(RectificationMap<Fisheye>(rig, o), Contains("rectified size must be positive"));
  o = smallOptions();
  o.hfov_deg = 180;
  CHECK_THROWS_WITH((RectificationMap<Fisheye, f6d::Pinhole<double>>(rig, o)),
                    Contains("plane cannot cover 180 degrees"));
  CHECK_THROWS_WITH(RectificationMap<Fisheye>(rig, o),
                    Contains("hfov_deg of cylindrical rectification must be in (0, 180)"));
  o.hfov_deg = std::nan("");
  CHECK_THROWS_AS(RectificationMap<Fisheye>(rig, o), f6d::InvalidArgument);
  o.hfov_deg = -10;
  CHECK_THROWS_WITH(RectificationMap<Fisheye>(rig, o), Contains("hfov_deg"));
  o = smallOptions();
  o.vfov_deg = 0;
  CHECK_THROWS_WITH(RectificationMap<Fisheye>(rig, o), Contains("vfov_deg"));
  o.vfov_deg = 200;
  CHECK_THROWS_WITH(RectificationMap<Fisheye>(rig, o), Contains("vfov_deg"));

  // A default rig has no baseline.
  CHECK_THROWS_WITH(RectificationMap<f6d::Pinhole<double>>(f6d::StereoRig<f6d::Pinhole<double>>(),
                                                           smallOptions()),
                    Contains("image size"));
  f6d::StereoRig<f6d::Pinhole<double>> zero;
  zero.image_size = {640, 480};
  CHECK_THROWS_WITH(RectificationMap<f6d::Pinhole<double>>(zero, smallOptions()),
                    Contains("baseline"));
  // Baseline along the optical axis: rows parallel to it are undefined.
  auto forward = zero;
  forward.T_left_right.translation() = Vector3d(0, 0, 0.3);
  CHECK_THROWS_WITH(RectificationMap<f6d::Pinhole<double>>(forward, smallOptions()),
                    Contains("parallel to the mean optical axis"));
  // kVehicleLevel with a vertical baseline, and with the right camera on the left.
  auto vertical = zero;
  vertical.T_left_right.translation() = Vector3d(0, 0.3, 0);
  vertical.T_vehicle_left = f6d::vehicleFromCamera<double>(1.2);
  o = smallOptions();
  o.orientation = f6d::RectifiedOrientation::kVehicleLevel;
  CHECK_THROWS_WITH(RectificationMap<f6d::Pinhole<double>>(vertical, o), Contains("vertical"));
  auto swapped = vertical;
  swapped.T_left_right.translation() = Vector3d(-0.3, 0, 0);
  CHECK_THROWS_WITH(RectificationMap<f6d::Pinhole<double>>(swapped, o), Contains("to the right"));

  // Images that do not match the rig or the rectified size.
  const RectificationMap<Fisheye> m(rig, smallOptions());
  f6d::Image<std::uint8_t> src(rig.image_size.width, rig.image_size.height, 0), wrong(320, 240, 0),
      out(m.size()), out2(m.size()), small_out(10, 10);
  CHECK_THROWS_WITH(m.remap(StereoSide::kLeft, wrong, out),
                    Contains("left source image is 320x240 but the rig's imager is 407x309"));
  CHECK_THROWS_WITH(m.remap(src, wrong, out, out2), Contains("right source image is 320x240"));
  CHECK_THROWS_WITH(m.remap(StereoSide::kRight, src, small_out),
                    Contains("right output image is 10x10 but the rectified size is 407x100"));
  CHECK_THROWS_WITH(m.remap(src, src, out, out), Contains("overlaps another image"));
  CHECK_NOTHROW(m.remap(src, src, out, out2));
}

TEST_CASE("remapping a pair equals remapping each image, for every kernel") {
  const auto rig = smallRig();
  const RectificationMap<Fisheye> m(rig, smallOptions());
  std::mt19937 rng(8);
  f6d::Image<std::uint8_t> l(rig.image_size), r(rig.image_size);
  for (int y = 0; y < l.height(); ++y)
    for (int x = 0; x < l.width(); ++x) {
      l(x, y) = static_cast<std::uint8_t>(rng());
      r(x, y) = static_cast<std::uint8_t>(rng());
    }
  f6d::Image<std::uint8_t> rl(m.size()), rr(m.size()), pl(m.size()), pr(m.size());
  m.remap(StereoSide::kLeft, l, rl, 0, f6d::Isa::Scalar);
  m.remap(StereoSide::kRight, r, rr, 0, f6d::Isa::Scalar);
  for (f6d::Isa k : f6d::usableIsas()) {
    m.remap(l, r, pl, pr, 0, k);
    long diff = 0;
    for (int y = 0; y < m.size().height; ++y)
      for (int x = 0; x < m.size().width; ++x)
        diff += (pl(x, y) != rl(x, y)) + (pr(x, y) != rr(x, y));
    INFO("kernel " << f6d::isaName(k));
    CHECK(diff == 0);
  }
}
