// f6d-compare-corners: f6d's sub-pixel chessboard-corner refiners (f6d/calib/corner_refine.hpp:
// the corner-model fit and the gradient-orthogonality refiner) against OpenCV's
// cv::cornerSubPix, in the same process, on the same images and from the same starts.
//
// Data: views 12 (image centre), 10 (left edge) and 0 (top-left corner) of the synthetic
// calibration sequence (f6d/sim calibrationSequence) through the default fisheye rig's left
// camera, 1628 x 1236, f = 500 px, the default photometric model with noise 2 grey levels and
// a Gaussian blur of --blur px (default 0.7), 4 x 4 supersampling; the exact projections of the
// board's inner corners are the truth. Corners are kept when a window of radius r + 2 around
// them lies fully on the board, r = clamp(floor(square / 2 - 2), 2, 7) with `square` the
// distance to the nearest neighbouring corner (what a detector knows of the local grid).
// Starts: truth plus a fixed-seed offset uniform in the disc of radius --offset px (default 1).
//
// Methods: f6d model fit and f6d gradient refiner with window radius r per corner;
// cv::cornerSubPix with winSize (5, 5) (an 11 x 11 window) and (11, 11) (23 x 23), and with
// winSize (r, r) per corner (corners grouped by r), zeroZone (-1, -1), criteria
// TermCriteria(EPS + COUNT, 40, 0.001) (OpenCV's tutorial values). Errors: RMS and mean of
// |estimate - truth| over the corners a method reports as converged (cornerSubPix reports no
// failures: all). Time per corner: median of --runs runs over all corners at 1 thread (and
// the f6d batch functions at --threads); OpenCV's cornerSubPix is single-threaded.
//
// Usage: f6d-compare-corners [--runs N] [--threads T] [--blur SIGMA] [--offset PX]
// Prints the thread counts, the instruction set and the compiler flags with the figures.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "bench_info.hpp"
#include "compare_common.hpp"
#include "f6d/calib/corner_refine.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"

using namespace f6d;

namespace {

struct Corner {
  int view = 0;
  Eigen::Vector2d truth, start;
  int radius = 2;
};

struct Score {
  double rms = 0, mean = 0;
  int n = 0;
};

template <class Pos, class Ok>
Score score(const std::vector<Corner>& cs, Pos pos, Ok ok) {
  Score s;
  double se = 0, sa = 0;
  for (std::size_t i = 0; i < cs.size(); ++i) {
    if (!ok(i)) continue;
    const double e = (pos(i) - cs[i].truth).norm();
    se += e * e;
    sa += e;
    ++s.n;
  }
  if (s.n) {
    s.rms = std::sqrt(se / s.n);
    s.mean = sa / s.n;
  }
  return s;
}

// CPU time of the calling thread (ms): on a loaded machine the 1-thread figures in CPU time
// are steadier than wall time.
double threadCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e3 * static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_nsec);
}

struct Timing {
  double wall_ms = 0, cpu_ms = 0;
};

// Median wall time and median calling-thread CPU time of `runs` runs after a warm-up.
template <class F>
Timing medianMs(F&& f, int runs) {
  f();  // warm-up
  std::vector<double> t, c;
  for (int i = 0; i < runs; ++i) {
    const double c0 = threadCpuMs();
    const auto t0 = bench::Clock::now();
    f();
    t.push_back(bench::msSince(t0));
    c.push_back(threadCpuMs() - c0);
  }
  return {bench::median(t), bench::median(c)};
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 7, threads = 2;
  double blur = 0.7, max_offset = 1.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "f6d-compare-corners: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--runs")
      runs = std::max(1, std::atoi(next()));
    else if (a == "--threads")
      threads = std::max(1, std::atoi(next()));
    else if (a == "--blur")
      blur = std::atof(next());
    else if (a == "--offset")
      max_offset = std::atof(next());
    else {
      std::fprintf(stderr,
                   "usage: f6d-compare-corners [--runs N] [--threads T] [--blur SIGMA] "
                   "[--offset PX]\n");
      return 2;
    }
  }
  std::printf("f6d-compare-corners: isa %s, compiler flags: %s, OpenCV %s\n", isaName(bestIsa()),
              F6D_BENCH_COMPILER_FLAGS, CV_VERSION);

  // Render the views and collect the corners.
  const auto rig = sim::defaultRig();
  const sim::CalibrationSequence seq = sim::calibrationSequence(rig);
  sim::Photometric ph = sim::defaultPhotometric().left;
  ph.noise_sigma = 2.0;
  ph.blur_sigma = blur;
  sim::RenderOptions opt;
  opt.supersampling = 4;
  sim::CameraRenderer<Equidistant<double>> r(rig.left, rig.image_size, rig.T_vehicle_left, ph, 0,
                                             opt);
  const int poses[3] = {12, 10, 0};
  std::vector<Image<std::uint8_t>> images;
  std::vector<Corner> corners;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int v = 0; v < 3; ++v) {
    const sim::Scene& scene = seq.scenes[static_cast<std::size_t>(poses[v])];
    Image<std::uint8_t> img;
    sim::GroundTruth gt;
    r.render(scene, sim::FrameSpec{}, img, &gt, sim::kGtObjectId);
    const auto cs = r.chessboardCorners(scene, sim::FrameSpec{});
    for (const auto& c : cs) {
      if (!c.visible) continue;
      double sq = 1e9;
      for (const auto& p : cs)
        if (std::abs(p.row - c.row) + std::abs(p.col - c.col) == 1)
          sq = std::min(sq, (p.uv - c.uv).norm());
      const int rad = std::clamp(static_cast<int>(std::floor(0.5 * sq - 2.0)), 2, 7);
      const int ix = static_cast<int>(std::lround(c.uv.x()));
      const int iy = static_cast<int>(std::lround(c.uv.y()));
      bool on = true;
      for (int y = iy - rad - 2; y <= iy + rad + 2 && on; ++y)
        for (int x = ix - rad - 2; x <= ix + rad + 2; ++x)
          if (!img.view().contains(x, y) || gt.object_id(x, y) != c.board) {
            on = false;
            break;
          }
      if (!on) continue;
      Eigen::Vector2d d;
      do d = Eigen::Vector2d(u(rng), u(rng));
      while (d.norm() > 1.0);
      corners.push_back({v, c.uv, c.uv + max_offset * d, rad});
    }
    images.push_back(std::move(img));
  }
  const std::size_t n = corners.size();
  std::printf(
      "data: views 12, 10, 0 of the calibration sequence, 1628 x 1236, noise 2, blur %.2f px; "
      "%zu corners, starts <= %.2f px from the truth, radius r = 2..7 from the local square\n",
      blur, n, max_offset);

  // Per view: seeds and cv points.
  std::vector<std::vector<calib::CornerSeed>> seeds(3);
  std::vector<std::vector<std::size_t>> index(3);
  for (std::size_t i = 0; i < n; ++i) {
    calib::CornerSeed s;
    s.position = corners[i].start;
    s.radius = corners[i].radius;
    seeds[static_cast<std::size_t>(corners[i].view)].push_back(s);
    index[static_cast<std::size_t>(corners[i].view)].push_back(i);
  }
  std::vector<calib::RefinedCorner> model(n), grad(n);
  auto runF6d = [&](bool use_model, int t) {
    std::vector<calib::RefinedCorner> out;
    for (int v = 0; v < 3; ++v) {
      const auto& sv = seeds[static_cast<std::size_t>(v)];
      if (use_model)
        calib::refineCornersModel(images[static_cast<std::size_t>(v)], sv, out, {}, t);
      else
        calib::refineCornersGradient(images[static_cast<std::size_t>(v)], sv, out, {}, t);
      for (std::size_t k = 0; k < out.size(); ++k)
        (use_model ? model : grad)[index[static_cast<std::size_t>(v)][k]] = out[k];
    }
  };
  std::vector<Eigen::Vector2d> cv5(n), cv11(n), cvr(n);
  const cv::TermCriteria crit(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 40, 0.001);
  // win <= 0: per corner radius (grouped by radius).
  auto runCv = [&](int win, std::vector<Eigen::Vector2d>& res) {
    for (int v = 0; v < 3; ++v) {
      const cv::Mat m = bench::wrap(images[static_cast<std::size_t>(v)]);
      for (int rad = 2; rad <= 7; ++rad) {
        if (win > 0 && rad > 2) break;
        std::vector<cv::Point2f> pts;
        std::vector<std::size_t> ids;
        for (std::size_t i : index[static_cast<std::size_t>(v)]) {
          if (win <= 0 && corners[i].radius != rad) continue;
          pts.emplace_back(static_cast<float>(corners[i].start.x()),
                           static_cast<float>(corners[i].start.y()));
          ids.push_back(i);
        }
        if (pts.empty()) continue;
        const int w = win > 0 ? win : rad;
        cv::cornerSubPix(m, pts, cv::Size(w, w), cv::Size(-1, -1), crit);
        for (std::size_t k = 0; k < ids.size(); ++k)
          res[ids[k]] = Eigen::Vector2d(pts[k].x, pts[k].y);
      }
    }
  };

  cv::setNumThreads(1);
  const Timing t_model1 = medianMs([&] { runF6d(true, 1); }, runs);
  const Timing t_grad1 = medianMs([&] { runF6d(false, 1); }, runs);
  const Timing t_modelT = medianMs([&] { runF6d(true, threads); }, runs);
  const Timing t_gradT = medianMs([&] { runF6d(false, threads); }, runs);
  const Timing t_cv5 = medianMs([&] { runCv(5, cv5); }, runs);
  const Timing t_cv11 = medianMs([&] { runCv(11, cv11); }, runs);
  const Timing t_cvr = medianMs([&] { runCv(0, cvr); }, runs);

  auto all = [](std::size_t) { return true; };
  const Score s_model = score(
      corners, [&](std::size_t i) { return model[i].position; },
      [&](std::size_t i) { return model[i].ok(); });
  const Score s_grad = score(
      corners, [&](std::size_t i) { return grad[i].position; },
      [&](std::size_t i) { return grad[i].ok(); });
  const Score s_cv5 = score(
      corners, [&](std::size_t i) { return cv5[i]; }, all);
  const Score s_cv11 = score(
      corners, [&](std::size_t i) { return cv11[i]; }, all);
  const Score s_cvr = score(
      corners, [&](std::size_t i) { return cvr[i]; }, all);
  const Score s_start = score(
      corners, [&](std::size_t i) { return corners[i].start; }, all);
  // Covariance consistency: median of e^T C^-1 e (chi2(2): 1.39).
  auto medianNse = [&](const std::vector<calib::RefinedCorner>& rc) {
    std::vector<double> v;
    for (std::size_t i = 0; i < n; ++i) {
      if (!rc[i].ok()) continue;
      const Eigen::Vector2d e = rc[i].position - corners[i].truth;
      const Eigen::Matrix2d& C = rc[i].covariance;
      const double det = C(0, 0) * C(1, 1) - C(0, 1) * C(1, 0);
      v.push_back(
          (C(1, 1) * e.x() * e.x() - 2 * C(0, 1) * e.x() * e.y() + C(0, 0) * e.y() * e.y()) / det);
    }
    return bench::median(v);
  };

  const double us = 1000.0 / static_cast<double>(n);
  std::printf("\n%-34s %7s %8s %8s %10s %10s %10s\n", "method", "corners", "RMS px", "mean px",
              "us 1t wall", "us 1t cpu", "us Tt wall");
  std::printf("%-34s %7d %8.4f %8.4f\n", "start (truth + offset)", s_start.n, s_start.rms,
              s_start.mean);
  auto row = [&](const char* name, const Score& sc, const Timing& t1, const Timing* tt) {
    std::printf("%-34s %7d %8.4f %8.4f %10.2f %10.2f", name, sc.n, sc.rms, sc.mean, t1.wall_ms * us,
                t1.cpu_ms * us);
    if (tt)
      std::printf(" %10.2f\n", tt->wall_ms * us);
    else
      std::printf(" %10s\n", "-");
  };
  row("f6d model fit (radius r)", s_model, t_model1, &t_modelT);
  row("f6d gradient (radius r)", s_grad, t_grad1, &t_gradT);
  row("cv::cornerSubPix winSize (5,5)", s_cv5, t_cv5, nullptr);
  row("cv::cornerSubPix winSize (11,11)", s_cv11, t_cv11, nullptr);
  row("cv::cornerSubPix winSize (r,r)", s_cvr, t_cvr, nullptr);
  std::printf("(T = %d threads; radius r per corner:", threads);
  for (int rad = 2; rad <= 7; ++rad) {
    int k = 0;
    for (const Corner& c : corners) k += c.radius == rad;
    std::printf(" r=%d: %d", rad, k);
  }
  std::printf(")\n");
  std::printf(
      "\ncovariance consistency, median e^T C^-1 e (chi2(2) median 1.39): model %.2f, gradient "
      "%.2f\n",
      medianNse(model), medianNse(grad));
  std::printf(
      "times: median of %d runs; f6d 1 thread and %d threads (f6d::parallelForChunks), "
      "OpenCV 1 thread (cv::setNumThreads(1))\n",
      runs, threads);
  std::printf("load average: %s\n", bench::loadAverageText().c_str());
  return 0;
}
