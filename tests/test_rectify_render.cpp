// Rectification against the renderer (f6d/sim): the intersection scene rendered through the
// fisheye rig and remapped agrees with the same scene rendered straight through the virtual
// cylindrical rig, and ground-truth scene points land on the same row in both rectified views
// when taken through the fixed-point tables. Half-resolution rig (814 x 618 -> 814 x 200) to
// keep the test fast; bench/compare_rectify.cpp reports the full-size figures.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "test_support.hpp"

namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using f6d::StereoSide;
using f6d::test::throughTable;
using Fisheye = f6d::Equidistant<double>;

/// Noise-free, linear sensor without vignetting (vignetting depends on the image radius and
/// would differ between the fisheye and the rectified camera).
f6d::sim::StereoPhotometric plainPhotometric() {
  f6d::sim::Photometric p;
  p.gain = 1.0;
  p.gamma = 1.0;
  return {p, p};
}

/// The rectified rig of a RectificationMap as a StereoRig the renderer can render.
template <class Map>
f6d::StereoRig<f6d::Cylindrical<double>> virtualRig(const Map& m) {
  Eigen::Isometry3d T_lr = Eigen::Isometry3d::Identity();
  T_lr.translation() = Vector3d(m.baseline(), 0, 0);
  return f6d::StereoRig<f6d::Cylindrical<double>>(m.camera(), m.camera(), m.size(), T_lr,
                                                  m.T_vehicle_rect());
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * double(v.size() - 1))];
}

/// Statistics of |remapped - reference| over the valid pixels of one rectified image.
struct DiffStats {
  double mean = 0, median = 0, p90 = 0, p99 = 0, max = 0;
  std::size_t n = 0;
};

template <class Map, class Ref>
DiffStats diffStats(const Map& m, StereoSide s, const f6d::Image<std::uint8_t>& remapped,
                    const Ref& reference) {
  std::vector<double> d;
  for (int y = 0; y < m.size().height; ++y)
    for (int x = 0; x < m.size().width; ++x)
      if (m.validMask(s)(x, y)) d.push_back(std::abs(double(remapped(x, y)) - reference(x, y)));
  DiffStats st;
  st.n = d.size();
  for (double v : d) st.mean += v;
  st.mean /= double(d.size());
  st.median = percentile(d, 0.5);
  st.p90 = percentile(d, 0.9);
  st.p99 = percentile(d, 0.99);
  st.max = percentile(d, 1.0);
  return st;
}

std::ostream& operator<<(std::ostream& os, const DiffStats& s) {
  return os << "mean " << s.mean << ", median " << s.median << ", p90 " << s.p90 << ", p99 "
            << s.p99 << ", max " << s.max << " grey levels over " << s.n << " pixels";
}

std::string toString(const DiffStats& s) {
  std::ostringstream os;
  os << s;
  return os.str();
}

/// Renders the intersection scene through the fisheye rig of `scale` and through the virtual
/// rig of `m`, remaps the fisheye pair and returns the statistics against the direct render
/// (and, in `exact`, against the float bilinear interpolation of the same 8-bit fisheye image).
template <class Map>
void renderAndCompare(const f6d::StereoRig<Fisheye>& rig, const Map& m, DiffStats out[2],
                      DiffStats exact[2], f6d::sim::StereoFrame* keep = nullptr) {
  const auto scene = f6d::sim::intersectionScene();
  f6d::sim::FrameSpec spec;
  spec.time = 1.0;
  spec.T_world_vehicle = scene.scene.ego.pose(spec.time);
  f6d::sim::RenderOptions opt;
  opt.supersampling = 2;
  opt.gt_left = keep ? f6d::sim::kGtPoint : f6d::sim::kGtNone;
  opt.gt_right = f6d::sim::kGtNone;
  f6d::sim::StereoRenderer<Fisheye> fisheye(rig, plainPhotometric(), opt);
  f6d::sim::StereoFrame local;
  f6d::sim::StereoFrame& ff = keep ? *keep : local;
  fisheye.render(scene.scene, spec, ff);
  opt.gt_left = f6d::sim::kGtNone;
  f6d::sim::StereoRenderer<f6d::Cylindrical<double>> direct(virtualRig(m), plainPhotometric(), opt);
  f6d::sim::StereoFrame fd;
  direct.render(scene.scene, spec, fd);
  f6d::Image<std::uint8_t> rl(m.size()), rr(m.size());
  m.remap(ff.left, ff.right, rl, rr);
  for (StereoSide s : {StereoSide::kLeft, StereoSide::kRight}) {
    const int k = s == StereoSide::kLeft ? 0 : 1;
    const auto& src = k == 0 ? ff.left : ff.right;
    out[k] = diffStats(m, s, k == 0 ? rl : rr, k == 0 ? fd.left : fd.right);
    // The exact float bilinear interpolation of the same 8-bit image at the exact position.
    f6d::Image<double> bil(m.size());
    for (int y = 0; y < m.size().height; ++y)
      for (int x = 0; x < m.size().width; ++x) {
        Vector2d q(0, 0);
        if (!m.sourcePoint(s, Vector2d(x, y), q)) continue;
        const int x0 = std::min(static_cast<int>(q.x()), src.width() - 2);
        const int y0 = std::min(static_cast<int>(q.y()), src.height() - 2);
        const double ax = q.x() - x0, ay = q.y() - y0;
        bil(x, y) = (1 - ay) * ((1 - ax) * src(x0, y0) + ax * src(x0 + 1, y0)) +
                    ay * ((1 - ax) * src(x0, y0 + 1) + ax * src(x0 + 1, y0 + 1));
      }
    exact[k] = diffStats(m, s, k == 0 ? rl : rr, bil);
  }
}

}  // namespace

TEST_CASE("remapped fisheye renders match renders through the virtual cylindrical rig") {
  // Half the paper's resolution: 814 x 618 fisheye (f = 250 px) to 814 x 200 (150 x 25 deg).
  f6d::sim::DefaultRigOptions ro;
  ro.scale = 0.5;
  const auto rig = f6d::sim::defaultRig(ro);
  f6d::RectificationOptions o;
  o.size = {814, 200};
  const f6d::RectificationMap<Fisheye> m(rig, o);
  DiffStats direct[2], exact[2];
  f6d::sim::StereoFrame ff;
  renderAndCompare(rig, m, direct, exact, &ff);
  for (int k = 0; k < 2; ++k) {
    INFO((k == 0 ? "left" : "right") << " vs direct render: " << direct[k]);
    INFO((k == 0 ? "left" : "right") << " vs float bilinear of the same image: " << exact[k]);
    CHECK(direct[k].n == std::size_t(814) * 200);
    // The implementation: the fixed-point remap is the float bilinear interpolation of the
    // same image to within rounding plus the 1/256 px position quantisation.
    CHECK(exact[k].mean <= 0.35);
    CHECK(exact[k].max <= 1.5);
    // Against the direct render the difference is the resolution the fisheye image lacks: the
    // virtual camera samples 1.24 (u) and 1.8 (v) times finer than this lens (a bicubic
    // interpolation of the float image does no better). Typical pixels agree within 2 grey
    // levels; the mean is ~4.5 here and 1.8 with a fisheye of twice the resolution (the hidden
    // "[slow]" test below and f6d-compare-rectify --accuracy).
    CHECK(direct[k].median <= 2.0);
    CHECK(direct[k].mean <= 6.0);
  }

  // Ground-truth scene points of the left fisheye image, projected into the right fisheye
  // image, taken through both tables: the same rectified row.
  const auto& gt = ff.gt_left;
  REQUIRE((gt.flags & f6d::sim::kGtPoint));
  const Eigen::Isometry3d T_rl = rig.T_right_left();
  double worst = 0;
  int n = 0;
  for (int y = 2; y < rig.image_size.height; y += 7)
    for (int x = 2; x < rig.image_size.width; x += 7) {
      const auto& p = gt.point(x, y);
      if (!std::isfinite(p.x) || !std::isfinite(p.z)) continue;
      const Vector3d pr = T_rl * Vector3d(p.x, p.y, p.z);
      Fisheye::Vec2 sr;
      if (!rig.right.project(pr, sr)) continue;
      Vector2d ul(0, 0), ur(0, 0);
      if (!throughTable(m, StereoSide::kLeft, Vector2d(x, y), ul) ||
          !throughTable(m, StereoSide::kRight, sr, ur))
        continue;
      worst = std::max(worst, std::abs(ul.y() - ur.y()));
      ++n;
    }
  INFO("ground-truth points: max |v_left - v_right| through the tables " << worst << " px over "
                                                                         << n << " points");
  CHECK(n > 500);
  CHECK(worst <= 0.05);
}

TEST_CASE("full size: 2x fisheye remapped to 1628x400 within 2 grey levels of the direct render",
          "[.][slow]") {
  // Hidden (a few seconds): f6d-test-rectify-render "[slow]".
  for (double scale : {1.0, 2.0}) {
    f6d::sim::DefaultRigOptions ro;
    ro.scale = scale;
    const auto rig = f6d::sim::defaultRig(ro);
    const f6d::RectificationMap<Fisheye> m(rig);
    DiffStats direct[2], exact[2];
    renderAndCompare(rig, m, direct, exact);
    for (int k = 0; k < 2; ++k) {
      std::printf("fisheye %dx%d (f = %.0f px) -> 1628x400, %s: vs direct render: %s\n",
                  rig.image_size.width, rig.image_size.height, rig.left.fx(),
                  k == 0 ? "left" : "right", toString(direct[k]).c_str());
      std::printf("    vs float bilinear of the same image: %s\n", toString(exact[k]).c_str());
      if (scale == 2.0) CHECK(direct[k].mean <= 2.0);
      CHECK(exact[k].mean <= 0.35);
    }
  }
}
