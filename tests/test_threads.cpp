// Thread-count independence outside SGM: remap, rectification map building, triangulation and
// the renderer give bit-identical results for 1, 2, 3 and 7 threads (f6d::setNumThreads), and
// use the thread count that is set.
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstring>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include <catch2/catch.hpp>

#include "f6d/camera/equidistant.hpp"
#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/image/image.hpp"
#include "f6d/pipeline/triangulation.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/rectify/remap.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "test_support.hpp"

namespace {

using f6d::Image;
using f6d::Isa;
using f6d::StereoSide;
using Fisheye = f6d::Equidistant<double>;

constexpr int kThreadCounts[] = {1, 2, 3, 7};

/// Restores the thread count at scope exit.
struct ThreadGuard {
  int saved = f6d::numThreads();
  ~ThreadGuard() { f6d::setNumThreads(saved); }
};

using f6d::test::sameImage;

bool sameBits(float a, float b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

bool samePoint(const f6d::CloudPoint& a, const f6d::CloudPoint& b) {
  bool same = a.grey == b.grey && sameBits(a.u, b.u) && sameBits(a.v, b.v) &&
              sameBits(a.disparity, b.disparity);
  for (int k = 0; k < 3; ++k)
    same = same && sameBits(a.p_rect[k], b.p_rect[k]) && sameBits(a.p_vehicle[k], b.p_vehicle[k]);
  for (std::size_t k = 0; k < a.cov.size(); ++k) same = same && sameBits(a.cov[k], b.cov[k]);
  return same;
}

/// The paper's rig at half resolution (814 x 618).
f6d::StereoRig<Fisheye> halfRig() {
  f6d::sim::DefaultRigOptions o;
  o.scale = 0.5;
  return f6d::sim::defaultRig(o);
}

f6d::RectificationOptions rectOptions() {
  f6d::RectificationOptions o;
  o.size = {1628, 400};  // 150 x 25 degrees; a pair has enough pixels for 7 remap threads
  return o;
}

/// Distinct threads that run the `chunks` chunks of one parallel loop when every chunk waits
/// (up to 10 s) until `chunks` threads have entered: each thread then holds one chunk.
int threadsUsed(int chunks) {
  std::mutex m;
  std::condition_variable cv;
  std::set<std::thread::id> ids;
  f6d::parallelForChunks(0, chunks, chunks, [&](int, int) {
    std::unique_lock<std::mutex> lock(m);
    ids.insert(std::this_thread::get_id());
    cv.notify_all();
    cv.wait_for(lock, std::chrono::seconds(10),
                [&] { return static_cast<int>(ids.size()) >= chunks; });
  });
  return static_cast<int>(ids.size());
}

}  // namespace

TEST_CASE("parallel loops use the thread count that is set, beyond the core count", "[threads]") {
  ThreadGuard guard;
  for (int t : kThreadCounts) {
    f6d::setNumThreads(t);
    INFO("threads " << t);
    CHECK(f6d::numThreads() == t);
    // t chunks that wait for each other: t threads run at once.
    CHECK(threadsUsed(t) == t);
  }
}

TEST_CASE("remap of a rectified pair is bit-exact for 1, 2, 3 and 7 threads and every usable Isa",
          "[threads]") {
  ThreadGuard guard;
  f6d::setNumThreads(2);
  const auto rig = halfRig();
  const f6d::RectificationMap<Fisheye> rect(rig, rectOptions());
  // Rendered source images of the intersection scene.
  const auto is = f6d::sim::intersectionScene();
  f6d::sim::RenderOptions ro;
  ro.gt_left = f6d::sim::kGtNone;
  ro.supersampling = 1;
  f6d::sim::StereoRenderer<Fisheye> renderer(rig, f6d::sim::defaultPhotometric(), ro);
  f6d::sim::StereoFrame frame;
  renderer.render(is.scene, 1.0, frame, 0);

  f6d::setNumThreads(1);
  Image<std::uint8_t> ref_l(rect.size()), ref_r(rect.size());
  rect.remap(frame.left, frame.right, ref_l, ref_r, 3, Isa::Scalar);
  // The map's instruction set: bestIsa() by default, else the constructor's or setIsa()'s.
  CHECK(rect.isa() == f6d::bestIsa());
  f6d::RectificationMap<Fisheye> forced(rig, rectOptions(), Isa::Scalar);
  CHECK(forced.isa() == Isa::Scalar);
  CHECK(forced.table(StereoSide::kRight).isa() == Isa::Scalar);
  CHECK_THROWS_AS(forced.setIsa(static_cast<Isa>(17)), f6d::InvalidArgument);
  CHECK(forced.isa() == Isa::Scalar);
  for (Isa isa : f6d::usableIsas()) {
    for (int t : kThreadCounts) {
      f6d::setNumThreads(t);
      INFO("isa " << f6d::isaName(isa) << " threads " << t);
      Image<std::uint8_t> l(rect.size()), r(rect.size()), one(rect.size());
      l.fill(0);
      r.fill(0);
      one.fill(0);
      rect.remap(frame.left, frame.right, l, r, 3, isa);
      CHECK(sameImage(l, ref_l));
      CHECK(sameImage(r, ref_r));
      rect.remap(StereoSide::kRight, frame.right, one, 3, isa);
      CHECK(sameImage(one, ref_r));
      forced.setIsa(isa);  // the map's setting (kAuto)
      one.fill(0);
      forced.remap(StereoSide::kLeft, frame.left, one, 3);
      CHECK(sameImage(one, ref_l));
    }
  }
}

TEST_CASE("rectification tables are identical for 1, 2, 3 and 7 threads", "[threads]") {
  ThreadGuard guard;
  const auto rig = halfRig();
  f6d::setNumThreads(1);
  const f6d::RectificationMap<Fisheye> ref(rig, rectOptions());
  Image<float> ref_mx, ref_my;
  ref.sourceMaps(StereoSide::kLeft, ref_mx, ref_my);
  for (int t : kThreadCounts) {
    f6d::setNumThreads(t);
    INFO("threads " << t);
    const f6d::RectificationMap<Fisheye> m(rig, rectOptions());
    for (StereoSide s : {StereoSide::kLeft, StereoSide::kRight}) {
      CHECK(sameImage(m.table(s).coordinates(), ref.table(s).coordinates()));
      CHECK(sameImage(m.table(s).fractions(), ref.table(s).fractions()));
      CHECK(sameImage(m.table(s).validMask(), ref.table(s).validMask()));
    }
    Image<float> mx, my;
    m.sourceMaps(StereoSide::kLeft, mx, my);
    CHECK(sameImage(mx, ref_mx));
    CHECK(sameImage(my, ref_my));
  }
}

TEMPLATE_TEST_CASE("triangulation is identical for 1, 2, 3 and 7 threads", "[threads]",
                   f6d::CylindricalStereo<double>, f6d::CylindricalStereo<float>,
                   f6d::PinholeStereo<double>) {
  using Geometry = TestType;
  using S = typename Geometry::Scalar;
  ThreadGuard guard;
  const Geometry geo(S(155.5), S(225.5), S(203), S(49.5), S(0.5));
  const int W = 407, H = 203;
  f6d::stereo::DisparityImage d(W, H);
  Image<std::uint8_t> grey(W, H);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const int v = (x * 37 + y * 11) % 1200 - 100;
      d.raw(x, y) = (x + y) % 13 == 0 ? f6d::stereo::kInvalidDisparity : std::int16_t(v);
      grey(x, y) = static_cast<std::uint8_t>(x ^ y);
    }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.2, 1.3, -0.4);
  f6d::TriangulationOptions opt;
  opt.max_range = 60.f;
  f6d::setNumThreads(1);
  f6d::DisparityTriangulator<Geometry> ref_tri(geo, T, opt, {W, H});
  f6d::PointCloud ref;
  Image<float> ref_depth, ref_range;
  ref_tri.run(d, grey, ref, ref_depth, ref_range);
  REQUIRE(ref.size() > 1000);
  for (int t : kThreadCounts) {
    f6d::setNumThreads(t);
    INFO("threads " << t);
    f6d::DisparityTriangulator<Geometry> tri(geo, T, opt, {W, H});
    f6d::PointCloud cloud;
    Image<float> depth, range;
    for (int rep = 0; rep < 2; ++rep) {  // the second run reuses the outputs
      tri.run(d, grey, cloud, depth, range);
      CHECK(sameImage(depth, ref_depth));
      CHECK(sameImage(range, ref_range));
      REQUIRE(cloud.size() == ref.size());
      long differing = 0;
      for (std::size_t i = 0; i < cloud.size(); ++i)
        differing += !samePoint(cloud.points[i], ref.points[i]);
      CHECK(differing == 0);
    }
  }
}

TEST_CASE("the renderer is identical for 1, 2, 3 and 7 threads (images and ground truth)",
          "[threads]") {
  ThreadGuard guard;
  f6d::sim::DefaultRigOptions ro;
  ro.scale = 0.2;  // 326 x 247
  const auto rig = f6d::sim::defaultRig(ro);
  const auto is = f6d::sim::intersectionScene();
  f6d::sim::StereoPhotometric ph = f6d::sim::defaultPhotometric();
  ph.left.noise_sigma = ph.right.noise_sigma = 2.0;
  f6d::sim::RenderOptions opt;  // threads = 0: f6d::numThreads()
  opt.supersampling = 2;
  opt.seed = 11;
  opt.gt_left = f6d::sim::kGtAll;
  opt.gt_right = f6d::sim::kGtAll;
  opt.float_output = true;
  struct Result {
    f6d::sim::StereoFrame f0, f1;
    Image<f6d::sim::Float2> right_uv;
    Image<std::uint8_t> status;
    f6d::sim::FlowGroundTruth flow;
  };
  const auto render = [&](int threads, Result& r) {
    f6d::setNumThreads(threads);
    f6d::sim::StereoRenderer<Fisheye> renderer(rig, ph, opt);
    renderer.render(is.scene, 0.8, r.f0, 4);
    renderer.render(is.scene, 0.9, r.f1, 5);
    renderer.correspondence(is.scene, r.f0, r.right_uv, r.status);
    renderer.flow(is.scene, r.f0, r.f1, r.flow);
  };
  Result ref;
  render(1, ref);
  for (int t : kThreadCounts) {
    INFO("threads " << t);
    Result r;
    render(t, r);
    for (const auto* p : {&r.f0, &r.f1}) {
      const f6d::sim::StereoFrame& a = *p;
      const f6d::sim::StereoFrame& b = p == &r.f0 ? ref.f0 : ref.f1;
      CHECK(sameImage(a.left, b.left));
      CHECK(sameImage(a.right, b.right));
      CHECK(sameImage(a.left_grey, b.left_grey));
      CHECK(sameImage(a.right_grey, b.right_grey));
      for (const auto* g : {&a.gt_left, &a.gt_right}) {
        const f6d::sim::GroundTruth& ga = *g;
        const f6d::sim::GroundTruth& gb = g == &a.gt_left ? b.gt_left : b.gt_right;
        CHECK(sameImage(ga.range, gb.range));
        CHECK(sameImage(ga.depth, gb.depth));
        CHECK(sameImage(ga.point, gb.point));
        CHECK(sameImage(ga.object_id, gb.object_id));
        CHECK(sameImage(ga.velocity, gb.velocity));
      }
    }
    CHECK(sameImage(r.right_uv, ref.right_uv));
    CHECK(sameImage(r.status, ref.status));
    CHECK(sameImage(r.flow.flow, ref.flow.flow));
    CHECK(sameImage(r.flow.point1, ref.flow.point1));
    CHECK(sameImage(r.flow.status, ref.flow.status));
  }
}
