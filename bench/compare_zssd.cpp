// f6d-compare-zssd: dense hierarchical ZSSD (f6d::stereo::HierarchicalZssd) against OpenCV's
// StereoBM on the same rectified pair, in the same process, with the same number of threads.
//
// Pair (default): the synthetic intersection scene (f6d/sim) rendered through the default
// fisheye rig and rectified to the default 1628 x 400 cylinder (f6d/rectify): the paper's
// pipeline. Ground-truth disparity comes from rendering the same frame through the virtual
// cylindrical rig. --middlebury SCENE instead tiles a Middlebury v2 pair (and its ground truth)
// to 1628 x 400.
//
// Both matchers search 128 disparities [0, 128) with the same window (StereoBM blockSize =
// ZSSD window, default 7; StereoBM's other settings are its defaults: prefilter XSOBEL,
// textureThreshold 10, uniquenessRatio 15). Timing: after one warm-up run each, --runs
// (default 21, at least 15) runs of each, interleaved (f6d, OpenCV, f6d, ...) so that load
// changes hit both alike, or with --sequential all f6d runs first (OpenCV's pool threads
// busy-wait for a while after each call, which slows an f6d run that follows at once);
// median and minimum wall time. Also: the sparse path
// (matchPoints) for --points (default 5000) random points of the valid region, checked
// against the dense map at the same pixels; accuracy of both dense maps against the ground
// truth (bad-1 on valid pixels, density = valid / pixels with ground truth).
// Threads: --threads, default f6d::numThreads() (F6D_NUM_THREADS, else one per hardware
// thread). The instruction set is f6d::bestIsa() (the widest the CPU has; F6D_ISA overrides),
// printed in the first line and in the JSON summary.
// The last line with --json is a JSON summary.
//
// Usage: f6d-compare-zssd [--json] [--runs N] [--threads T] [--window W] [--points P]
//                         [--middlebury SCENE] [--sequential]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "bench_info.hpp"
#include "compare_common.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"

namespace {

using f6d::bench::Clock;
using Fisheye = f6d::Equidistant<double>;

using f6d::bench::median;
using f6d::bench::msSince;
using f6d::bench::wrap;
std::string loadAverage() {
  return f6d::bench::loadAverageText();
}

struct Pair {
  std::string name;
  f6d::Image<std::uint8_t> left, right, mask;  // mask: 1 = valid rectified pixel
  f6d::Image<float> truth;                     // NaN = no ground truth
};

// The paper's pipeline: fisheye render -> cylindrical rectification; truth via the virtual rig.
Pair renderedPair() {
  Pair p;
  p.name = "rendered intersection scene, fisheye rig rectified to the 1628x400 cylinder";
  const auto rig = f6d::sim::defaultRig();
  const f6d::RectificationMap<Fisheye> map(rig);
  const auto scene = f6d::sim::intersectionScene();
  f6d::sim::FrameSpec spec;
  spec.time = 1.0;
  spec.T_world_vehicle = scene.scene.ego.pose(spec.time);
  f6d::sim::RenderOptions opt;
  opt.supersampling = 2;
  opt.gt_left = opt.gt_right = f6d::sim::kGtNone;
  f6d::sim::StereoRenderer<Fisheye> fisheye(rig, {}, opt);
  f6d::sim::StereoFrame ff;
  fisheye.render(scene.scene, spec, ff);
  p.left.resize(map.size());
  p.right.resize(map.size());
  map.remap(ff.left, ff.right, p.left, p.right);
  p.mask.resize(map.size());
  const auto ml = map.validMask(f6d::StereoSide::kLeft);
  for (int y = 0; y < p.mask.height(); ++y)
    for (int x = 0; x < p.mask.width(); ++x) p.mask(x, y) = ml(x, y) ? 1 : 0;
  // Ground truth: render through the virtual rectified rig.
  Eigen::Isometry3d T_lr = Eigen::Isometry3d::Identity();
  T_lr.translation() = Eigen::Vector3d(map.baseline(), 0, 0);
  const f6d::StereoRig<f6d::Cylindrical<double>> vr(map.camera(), map.camera(), map.size(), T_lr,
                                                    map.T_vehicle_rect());
  f6d::sim::RenderOptions go;
  go.supersampling = 1;
  go.gt_left = f6d::sim::kGtPoint;
  f6d::sim::StereoRenderer<f6d::Cylindrical<double>> direct(vr, {}, go);
  f6d::sim::StereoFrame fd;
  direct.render(scene.scene, spec, fd);
  f6d::Image<std::uint8_t> status;
  direct.disparity(scene.scene, fd, p.truth, status);
  for (int y = 0; y < p.truth.height(); ++y)
    for (int x = 0; x < p.truth.width(); ++x)
      if (status(x, y) != f6d::sim::kGtVisible || !p.mask(x, y))
        p.truth(x, y) = std::numeric_limits<float>::quiet_NaN();
  return p;
}

// A Middlebury v2 pair tiled horizontally (and its rows reflected) to 1628 x 400.
Pair middleburyPair(const std::string& scene) {
  Pair p;
  const std::string base = std::string(F6D_BENCH_DATA_DIR) + "/middlebury_v2/" + scene + "/";
  const auto l = f6d::io::readGray8(base + "im2.png");
  const auto r = f6d::io::readGray8(base + "im6.png");
  const auto g = f6d::io::readGray8(base + "disp2.png");
  const double scale = scene == "tsukuba" ? 16.0 : 8.0;
  p.name = "Middlebury " + scene + " tiled to 1628x400";
  const int w = 1628, h = 400;
  p.left.resize(w, h);
  p.right.resize(w, h);
  p.mask.resize(w, h);
  p.truth.resize(w, h);
  for (int y = 0; y < h; ++y) {
    const int period = 2 * (l.height() - 1);
    int sy = y % period;
    sy = sy < l.height() ? sy : period - sy;
    for (int x = 0; x < w; ++x) {
      const int sx = x % l.width();
      p.left(x, y) = l(sx, sy);
      p.right(x, y) = r(sx, sy);
      p.mask(x, y) = 1;
      p.truth(x, y) =
          g(sx, sy) ? float(g(sx, sy) / scale) : std::numeric_limits<float>::quiet_NaN();
    }
  }
  return p;
}

struct Accuracy {
  double bad1 = 0, density = 0;
};

template <class Disp>
Accuracy accuracy(const Pair& p, Disp disp) {
  long gt = 0, valid = 0, bad = 0;
  for (int y = 0; y < p.truth.height(); ++y)
    for (int x = 0; x < p.truth.width(); ++x) {
      const float t = p.truth(x, y);
      if (!std::isfinite(t)) continue;
      ++gt;
      float d;
      if (!disp(x, y, d)) continue;
      ++valid;
      bad += std::abs(d - t) > 1.0f;
    }
  return {100.0 * double(bad) / double(std::max(valid, 1L)),
          100.0 * double(valid) / double(std::max(gt, 1L))};
}

}  // namespace

int main(int argc, char** argv) {
  bool json = false, sequential = false;
  int runs = 21, threads = f6d::numThreads(), window = 7, npoints = 5000;
  std::string middlebury;
  for (int i = 1; i < argc; ++i) {
    const auto arg = [&](const char* name) { return !std::strcmp(argv[i], name) && i + 1 < argc; };
    if (!std::strcmp(argv[i], "--json")) {
      json = true;
    } else if (!std::strcmp(argv[i], "--sequential")) {
      sequential = true;
    } else if (arg("--runs")) {
      runs = std::max(15, std::atoi(argv[++i]));
    } else if (arg("--threads")) {
      threads = std::max(1, std::atoi(argv[++i]));
    } else if (arg("--window")) {
      window = std::atoi(argv[++i]);
    } else if (arg("--points")) {
      npoints = std::max(1, std::atoi(argv[++i]));
    } else if (arg("--middlebury")) {
      middlebury = argv[++i];
    } else {
      std::fprintf(stderr,
                   "usage: %s [--json] [--runs N>=15] [--threads T] [--window W] [--points P] "
                   "[--middlebury SCENE] [--sequential]\n",
                   argv[0]);
      return 2;
    }
  }
  const std::string load_before = loadAverage();
  std::printf("f6d-compare-zssd: f6d::stereo::HierarchicalZssd (dense, %s) vs cv::StereoBM\n",
              f6d::isaName(f6d::bestIsa()));
  std::printf("compiler flags: %s\n", F6D_BENCH_COMPILER_FLAGS);
  std::printf("OpenCV %s; load average before: %s (2 cores shared with other jobs)\n", CV_VERSION,
              load_before.c_str());

  const auto t_pair = Clock::now();
  const Pair pair = middlebury.empty() ? renderedPair() : middleburyPair(middlebury);
  const int w = pair.left.width(), h = pair.left.height();
  std::printf("pair: %s, %dx%d (prepared in %.0f ms)\n", pair.name.c_str(), w, h, msSince(t_pair));

  f6d::setNumThreads(threads);
  cv::setNumThreads(threads);
  f6d::stereo::HierarchicalZssdParams prm;
  prm.window = window;
  prm.num_disparities = 128;
  f6d::stereo::HierarchicalZssd zssd(prm);
  auto bm = cv::StereoBM::create(128, window);
  const cv::Mat cl = wrap(pair.left), cr = wrap(pair.right);
  cv::Mat bm_disp;
  f6d::stereo::DisparityImage disp;
  f6d::Image<std::uint8_t> status;

  // Warm-up (allocations, page faults), then interleaved timing.
  zssd.compute(pair.left, pair.right, disp, &status);
  bm->compute(cl, cr, bm_disp);
  std::vector<double> t_f6d, t_cv;
  const auto runF6d = [&] {
    const auto t0 = Clock::now();
    zssd.compute(pair.left, pair.right, disp);
    t_f6d.push_back(msSince(t0));
  };
  const auto runCv = [&] {
    const auto t0 = Clock::now();
    bm->compute(cl, cr, bm_disp);
    t_cv.push_back(msSince(t0));
  };
  if (sequential) {
    for (int r = 0; r < runs; ++r) runF6d();
    for (int r = 0; r < runs; ++r) runCv();
  } else {
    for (int r = 0; r < runs; ++r) {
      runF6d();
      runCv();
    }
  }
  zssd.compute(pair.left, pair.right, disp, &status);
  const double f6d_med = median(t_f6d), cv_med = median(t_cv);
  const double f6d_min = *std::min_element(t_f6d.begin(), t_f6d.end());
  const double cv_min = *std::min_element(t_cv.begin(), t_cv.end());

  // Sparse: random points in the valid region, compared with the dense map.
  std::mt19937 rng(12345);
  std::uniform_real_distribution<float> ux(0.f, float(w - 1)), uy(0.f, float(h - 1));
  std::vector<Eigen::Vector2f> pts;
  while (int(pts.size()) < npoints) {
    const Eigen::Vector2f q(ux(rng), uy(rng));
    if (pair.mask(int(q.x() + 0.5f), int(q.y() + 0.5f))) pts.push_back(q);
  }
  std::vector<f6d::stereo::PointDisparity> sparse;
  zssd.matchPoints(pair.left, pair.right, pts, sparse);  // warm-up
  std::vector<double> t_sparse;
  for (int r = 0; r < runs; ++r) {
    const auto t0 = Clock::now();
    zssd.matchPoints(pair.left, pair.right, pts, sparse);
    t_sparse.push_back(msSince(t0));
  }
  long sparse_valid = 0, sparse_mismatch = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const int x = int(std::floor(pts[i].x() + 0.5f)), y = int(std::floor(pts[i].y() + 0.5f));
    sparse_valid += sparse[i].valid();
    sparse_mismatch +=
        sparse[i].disparity16 != disp.raw(x, y) || std::uint8_t(sparse[i].status) != status(x, y);
  }
  const double sparse_med = median(t_sparse);
  const std::string load_after = loadAverage();

  const Accuracy acc_f6d = accuracy(pair, [&](int x, int y, float& d) {
    if (!disp.valid(x, y)) return false;
    d = disp.at(x, y);
    return true;
  });
  const Accuracy acc_bm = accuracy(pair, [&](int x, int y, float& d) {
    const short v = bm_disp.at<short>(y, x);
    if (v < 0) return false;  // StereoBM marks invalid as (minDisparity - 1) * 16
    d = float(v) / 16.0f;
    return true;
  });

  std::printf("threads: f6d %d, OpenCV %d (hardware %u)\n", f6d::numThreads(), cv::getNumThreads(),
              std::thread::hardware_concurrency());
  std::printf("settings: 128 disparities, window %d; f6d levels %d, search radius %d\n", window,
              prm.levels, prm.search_radius);
  std::printf(
      "dense, wall ms over %d %s runs: f6d median %.2f (min %.2f), "
      "cv::StereoBM median %.2f (min %.2f); StereoBM / f6d = %.2f (medians)\n",
      runs, sequential ? "sequential" : "interleaved", f6d_med, f6d_min, cv_med, cv_min,
      cv_med / f6d_med);
  std::printf("target: f6d dense <= 12 ms and faster than StereoBM: %s\n",
              f6d_med <= 12.0 && f6d_med < cv_med ? "met" : "NOT met");
  std::printf(
      "accuracy vs ground truth (bad > 1 px among valid pixels / density): f6d %.2f %% / "
      "%.1f %%, StereoBM %.2f %% / %.1f %%\n",
      acc_f6d.bad1, acc_f6d.density, acc_bm.bad1, acc_bm.density);
  std::printf("sparse: %d points, median %.2f ms (%.1f %% valid, %ld differ from the dense map)\n",
              npoints, sparse_med, 100.0 * double(sparse_valid) / npoints, sparse_mismatch);
  std::printf("workspace: %.1f MB; load average after: %s\n", zssd.workspaceBytes() / 1e6,
              load_after.c_str());
  if (json)
    std::printf(
        "{\"tool\": \"f6d-compare-zssd\", \"pair\": \"%s\", \"width\": %d, \"height\": %d, "
        "\"num_disparities\": 128, \"window\": %d, \"levels\": %d, \"isa\": \"%s\", "
        "\"threads\": %d, \"opencv_threads\": %d, \"runs\": %d, \"order\": \"%s\", "
        "\"f6d_ms_median\": %.3f, "
        "\"f6d_ms_min\": %.3f, \"opencv_bm_ms_median\": %.3f, \"opencv_bm_ms_min\": %.3f, "
        "\"ratio_bm_over_f6d\": %.3f, \"target_met\": %s, \"f6d_bad1_valid\": %.3f, "
        "\"f6d_density\": %.2f, \"bm_bad1_valid\": %.3f, \"bm_density\": %.2f, "
        "\"sparse_points\": %d, \"sparse_ms_median\": %.3f, \"sparse_mismatch\": %ld, "
        "\"workspace_mb\": %.2f, \"compiler_flags\": \"%s\", \"load_before\": \"%s\", "
        "\"load_after\": \"%s\"}\n",
        middlebury.empty() ? "rendered" : middlebury.c_str(), w, h, window, prm.levels,
        f6d::isaName(zssd.isa()), f6d::numThreads(), cv::getNumThreads(), runs,
        sequential ? "sequential" : "interleaved", f6d_med, f6d_min, cv_med, cv_min,
        cv_med / f6d_med, f6d_med <= 12.0 && f6d_med < cv_med ? "true" : "false", acc_f6d.bad1,
        acc_f6d.density, acc_bm.bad1, acc_bm.density, npoints, sparse_med, sparse_mismatch,
        zssd.workspaceBytes() / 1e6, F6D_BENCH_COMPILER_FLAGS, load_before.c_str(),
        load_after.c_str());
  return 0;
}
