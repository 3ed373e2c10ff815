// f6d-isa-speed: the per-frame kernels of the stereo floor timed with the instruction set this
// build and CPU choose (f6d::bestIsa(), F6D_ISA overrides), so that a default build (no -march)
// and a -march=native build can be compared back to back by scripts/compare_native.sh:
//   - SGM census 9x7, 8 and 16 paths, 1628 x 400, 128 disparities (rendered cylindrical pair);
//   - remap of both fisheye images (1628 x 1236) into the 1628 x 400 cylindrical pair;
//   - dense hierarchical ZSSD, 128 disparities, on the same rectified pair.
// Median wall time of --runs runs (>= 5) each, after a warm-up run.
//
// Usage: f6d-isa-speed [--runs N] [--threads T] [--json]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "bench_info.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"
#include "f6d/stereo/sgm.hpp"

namespace {

template <class F>
double medianMs(F&& f, int runs) {
  f();  // warm-up: first touch of the buffers
  std::vector<double> t;
  for (int i = 0; i < runs; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    t.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 11, threads = 2;
  bool json = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) {
      runs = std::max(5, std::atoi(argv[++i]));
    } else if (a == "--threads" && i + 1 < argc) {
      threads = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--json") {
      json = true;
    } else {
      std::fprintf(stderr, "usage: f6d-isa-speed [--runs N] [--threads T] [--json]\n");
      return 2;
    }
  }
  try {
    f6d::setNumThreads(threads);
    const f6d::Isa isa = f6d::bestIsa();
    // The fisheye pair of the default rig and its cylindrical rectification.
    const auto rig = f6d::sim::defaultRig();
    f6d::sim::RenderOptions ro;
    ro.supersampling = 1;
    f6d::sim::StereoRenderer<f6d::Equidistant<double>> renderer(rig, f6d::sim::defaultPhotometric(),
                                                                ro);
    const auto scene = f6d::sim::intersectionScene();
    f6d::sim::StereoFrame frame;
    renderer.render(scene.scene, 1.0, frame, 1);
    const f6d::RectificationMap<f6d::Equidistant<double>> rect(rig);
    f6d::Image<std::uint8_t> l(rect.size()), r(rect.size());
    rect.remap(frame.left, frame.right, l.view(), r.view());

    f6d::stereo::SemiGlobalMatcher<f6d::stereo::CensusCost, 8> s8;
    f6d::stereo::SemiGlobalMatcher<f6d::stereo::CensusCost, 16> s16;
    f6d::stereo::HierarchicalZssdParams zp;
    zp.num_disparities = 128;
    f6d::stereo::HierarchicalZssd zssd(zp);
    f6d::stereo::DisparityImage d;
    const int D = 128;
    const double t8 = medianMs([&] { s8.compute(l, r, 0, D, d); }, runs);
    // Stage medians of the 8-path matcher (cost preparation, aggregation, post-processing).
    std::vector<double> prep, agg, post;
    const double t8s = medianMs(
        [&] {
          s8.compute(l, r, 0, D, d);
          prep.push_back(s8.timings().prepare_ms);
          agg.push_back(s8.timings().aggregate_ms);
          post.push_back(s8.timings().post_ms);
        },
        runs);
    (void)t8s;
    auto med = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    const double t16 = medianMs([&] { s16.compute(l, r, 0, D, d); }, runs);
    const double tremap =
        medianMs([&] { rect.remap(frame.left, frame.right, l.view(), r.view()); }, 3 * runs);
    const double tzssd = medianMs([&] { zssd.compute(l, r, d); }, 3 * runs);

    std::printf("f6d-isa-speed: compiler flags: %s\n", F6D_BENCH_COMPILER_FLAGS);
    std::printf("  isa %s (sgm %s, zssd %s, remap %s), threads %d, median of %d runs\n",
                f6d::isaName(isa), f6d::isaName(s8.isa()), f6d::isaName(zssd.isa()),
                f6d::isaName(rect.isa()), f6d::numThreads(), runs);
    std::printf("  SGM census 8 paths  %dx%dx%d  %8.2f ms\n", l.width(), l.height(), D, t8);
    std::printf("    stages: cost preparation %.2f, aggregation %.2f, post-processing %.2f ms\n",
                med(prep), med(agg), med(post));
    std::printf("  SGM census 16 paths %dx%dx%d  %8.2f ms\n", l.width(), l.height(), D, t16);
    std::printf("  remap both images   %dx%d      %8.3f ms\n", l.width(), l.height(), tremap);
    std::printf("  dense ZSSD          %dx%dx%d  %8.2f ms\n", l.width(), l.height(), D, tzssd);
    if (json)
      std::printf(
          "{\"flags\":\"%s\",\"isa\":\"%s\",\"threads\":%d,\"sgm8_ms\":%.3f,\"sgm16_ms\":%.3f,"
          "\"remap_ms\":%.4f,\"zssd_ms\":%.3f,\"sgm8_prepare_ms\":%.3f,\"sgm8_aggregate_ms\":%.3f,"
          "\"sgm8_post_ms\":%.3f}\n",
          F6D_BENCH_COMPILER_FLAGS, f6d::isaName(isa), f6d::numThreads(), t8, t16, tremap, tzssd,
          med(prep), med(agg), med(post));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "f6d-isa-speed: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
