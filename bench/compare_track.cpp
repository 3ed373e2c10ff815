// f6d-compare-track: f6d's Shi-Tomasi detector and pyramidal KLT (f6d/track) against OpenCV's
// cv::goodFeaturesToTrack and cv::calcOpticalFlowPyrLK, in the same process, on the same
// images and points.
//
// (a) speed on a rendered moving-camera pair: the intersection scene (f6d/sim) through the
//     default rig's cylindrical rectified left camera, 1628 x 400, at t = 1.00 s and 1.04 s
//     (25 Hz; the ego car drives at about 9 m/s), with the renderer's exact optical flow.
//     Detection: at most 5000 features, quality --quality (default 0.0001, which gives 5000
//     on this image), min distance 7, block 5, no absolute threshold (OpenCV: the same, Sobel
//     3x3, Shi-Tomasi). KLT:
//     the f6d-detected features, window 11 x 11, 3 levels, 20 iterations / epsilon 0.01, f6d
//     without the forward-backward check (as OpenCV) and with it (the default); "predicted" seeds
//     f6d with the true position plus Gaussian noise (sigma --noise px, default 0.5) and uses 1
//     level. f6d's time is split into pushFrame (pyramid and derivatives of the new frame, once per
//     frame) and track; OpenCV's calcOpticalFlowPyrLK builds both pyramids per call, so it is also
//     timed on pyramids built beforehand (cv::buildOpticalFlowPyramid). Median wall time of --runs
//     runs (>= 15) after a warm-up, at --threads (default 2) and at 1 thread (f6d::setNumThreads,
//     cv::setNumThreads); each f6d figure is timed alternately with its OpenCV counterpart
//     (f6d, OpenCV, f6d, ...) so that load changes hit both alike.
// (b) accuracy: mean endpoint error against the exact flow (rendered pair) and against the
//     Middlebury ground truth (RubberWhale frames 10/11, .flo) at the f6d-detected features,
//     window 11, 3 levels, for f6d and OpenCV; each at its own tracked points and at the
//     points both track.
//
// OpenCV's LK lives in its video module; the comparisons with it are compiled when
// F6D_HAVE_OPENCV_VIDEO is defined (and opencv_video linked), else only the detector is
// compared and the f6d tracker timed alone.
//
// Usage: f6d-compare-track [--data DIR] [--runs N] [--threads T] [--quality Q] [--noise SIGMA]
// Prints the thread counts, the instruction set and the compiler flags with the figures.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#ifndef F6D_HAVE_OPENCV_VIDEO
#define F6D_HAVE_OPENCV_VIDEO 0
#endif
#if F6D_HAVE_OPENCV_VIDEO
#include <opencv2/video/tracking.hpp>
#endif

#include "bench_info.hpp"
#include "compare_common.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/track/features.hpp"
#include "f6d/track/klt.hpp"

using namespace f6d;
using Vec2 = Eigen::Vector2f;

namespace {

template <class F>
double medianMs(F&& f, int runs) {
  f();  // warm-up
  std::vector<double> t;
  for (int i = 0; i < runs; ++i) {
    const auto t0 = bench::Clock::now();
    f();
    t.push_back(bench::msSince(t0));
  }
  return bench::median(t);
}

/// Medians of f and g timed alternately (f, g, f, g, ...), so that load changes hit both alike.
template <class F, class G>
void medianPair(F&& f, G&& g, int runs, double& tf, double& tg) {
  f();
  g();
  std::vector<double> a, b;
  for (int i = 0; i < runs; ++i) {
    auto t0 = bench::Clock::now();
    f();
    a.push_back(bench::msSince(t0));
    t0 = bench::Clock::now();
    g();
    b.push_back(bench::msSince(t0));
  }
  tf = bench::median(a);
  tg = bench::median(b);
}

[[maybe_unused]] std::vector<cv::Point2f> toCv(const std::vector<Vec2>& p) {
  std::vector<cv::Point2f> o;
  for (const Vec2& q : p) o.emplace_back(q.x(), q.y());
  return o;
}

struct Epe {
  double mean = 0;
  int n = 0;
  int above1 = 0;
};

template <class Valid, class Pos, class Gt>
Epe endpointError(std::size_t n, Valid valid, Pos pos, const std::vector<Vec2>& pts, Gt gt) {
  Epe e;
  double s = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!valid(i)) continue;
    float u, v;
    if (!gt(int(pts[i].x()), int(pts[i].y()), u, v)) continue;
    const Vec2 q = pos(i);
    const double d = std::hypot(q.x() - pts[i].x() - u, q.y() - pts[i].y() - v);
    s += d;
    e.above1 += d > 1.0;
    ++e.n;
  }
  e.mean = e.n ? s / e.n : 0.0;
  return e;
}

/// f6d and OpenCV LK at the same points; prints the end-point errors against `gt`.
template <class Gt>
void accuracy(const char* name, const Image<std::uint8_t>& a, const Image<std::uint8_t>& b,
              const std::vector<Vec2>& pts, Gt gt) {
  track::KltParams kp;  // window 11, 3 levels, 20 iterations, epsilon 0.01
  track::PyramidalKlt klt(kp);
  klt.pushFrame(a);
  klt.pushFrame(b);
  const std::size_t n = pts.size();
  std::vector<Vec2> q(n), q_nofb(n);
  std::vector<track::TrackStatus> st(n), st_nofb(n);
  klt.track(pts.data(), nullptr, n, q.data(), st.data());
  kp.fb_threshold = 0.f;
  kp.max_residual = 1e9f;
  klt.setParams(kp);
  klt.pushFrame(a);
  klt.pushFrame(b);
  klt.track(pts.data(), nullptr, n, q_nofb.data(), st_nofb.data());
  std::vector<cv::Point2f> cq(n);
  std::vector<unsigned char> cs(n, 0);
#if F6D_HAVE_OPENCV_VIDEO
  {
    const cv::Mat ma = bench::wrap(a), mb = bench::wrap(b);
    const std::vector<cv::Point2f> cp = toCv(pts);
    std::vector<float> err;
    cv::calcOpticalFlowPyrLK(
        ma, mb, cp, cq, cs, err, cv::Size(11, 11), 2,
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.01));
  }
#endif
  const auto f6dOk = [&](std::size_t i) { return st[i] == track::TrackStatus::kTracked; };
  const auto f6dNoFbOk = [&](std::size_t i) { return st_nofb[i] == track::TrackStatus::kTracked; };
  const auto cvOk = [&](std::size_t i) { return cs[i] != 0; };
  const auto f6dPos = [&](std::size_t i) { return q[i]; };
  const auto f6dNoFbPos = [&](std::size_t i) { return q_nofb[i]; };
  const auto cvPos = [&](std::size_t i) { return Vec2(cq[i].x, cq[i].y); };
  const auto both = [&](std::size_t i) { return f6dOk(i) && cvOk(i); };
  const auto bothNoFb = [&](std::size_t i) { return f6dNoFbOk(i) && cvOk(i); };
  const Epe e1 = endpointError(n, f6dOk, f6dPos, pts, gt);
  const Epe e1n = endpointError(n, f6dNoFbOk, f6dNoFbPos, pts, gt);
  const Epe e2 = endpointError(n, cvOk, cvPos, pts, gt);
  const Epe c1 = endpointError(n, both, f6dPos, pts, gt);
  const Epe c2 = endpointError(n, both, cvPos, pts, gt);
  const Epe d1 = endpointError(n, bothNoFb, f6dNoFbPos, pts, gt);
  const Epe d2 = endpointError(n, bothNoFb, cvPos, pts, gt);
  double max_diff = 0;
  int common = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (bothNoFb(i)) {
      ++common;
      max_diff = std::max(max_diff, double((q_nofb[i] - cvPos(i)).norm()));
    }
  std::printf(
      "\n%s: %zu f6d features, window 11, 3 levels; mean end-point error (px) at points with "
      "ground truth\n",
      name, n);
  std::printf(
      "  largest |f6d - OpenCV| over the %d points both track (f6d without FB / residual): %.4f "
      "px\n",
      common, max_diff);
  std::printf("  %-40s %6s %9s %8s\n", "", "points", "mean EPE", ">1 px");
  std::printf("  %-40s %6d %9.4f %8d\n", "f6d (default checks), own points", e1.n, e1.mean,
              e1.above1);
  std::printf("  %-40s %6d %9.4f %8d\n", "f6d (no FB / residual), own points", e1n.n, e1n.mean,
              e1n.above1);
  std::printf("  %-40s %6d %9.4f %8d\n", "OpenCV calcOpticalFlowPyrLK, own points", e2.n, e2.mean,
              e2.above1);
  std::printf("  %-40s %6d %9.4f %8d\n", "f6d (default) at points both track", c1.n, c1.mean,
              c1.above1);
  std::printf("  %-40s %6d %9.4f %8d\n", "OpenCV at the same points", c2.n, c2.mean, c2.above1);
  std::printf("  %-40s %6d %9.4f %8d\n", "f6d (no FB / residual) at common points", d1.n, d1.mean,
              d1.above1);
  std::printf("  %-40s %6d %9.4f %8d\n", "OpenCV at the same points", d2.n, d2.mean, d2.above1);
}

bool readFlo(const std::string& path, int& w, int& h, std::vector<float>& uv) {
  std::ifstream f(path, std::ios::binary);
  char magic[4];
  if (!f.read(magic, 4) || std::memcmp(magic, "PIEH", 4) != 0) return false;
  std::int32_t ww = 0, hh = 0;
  f.read(reinterpret_cast<char*>(&ww), 4);
  f.read(reinterpret_cast<char*>(&hh), 4);
  if (!f || ww <= 0 || hh <= 0) return false;
  w = ww, h = hh;
  uv.resize(std::size_t(w) * std::size_t(h) * 2);
  return bool(
      f.read(reinterpret_cast<char*>(uv.data()), std::streamsize(uv.size() * sizeof(float))));
}

}  // namespace

int main(int argc, char** argv) {
  std::string data = F6D_BENCH_DATA_DIR;
  int runs = 31, threads = 2;
  double noise = 0.5;
  double quality = 0.0001;
  for (int i = 1; i < argc; ++i) {
    const auto arg = [&](const char* name) { return !std::strcmp(argv[i], name) && i + 1 < argc; };
    if (arg("--data")) {
      data = argv[++i];
    } else if (arg("--runs")) {
      runs = std::max(15, std::atoi(argv[++i]));
    } else if (arg("--threads")) {
      threads = std::max(1, std::atoi(argv[++i]));
    } else if (arg("--quality")) {
      quality = std::atof(argv[++i]);
    } else if (arg("--noise")) {
      noise = std::max(0.0, std::atof(argv[++i]));
    } else {
      std::fprintf(
          stderr,
          "usage: %s [--data DIR] [--runs N>=15] [--threads T] [--quality Q] [--noise SIGMA]\n",
          argv[0]);
      return 2;
    }
  }
  std::printf("f6d-compare-track: isa %s, compiler flags: %s\n", isaName(bestIsa()),
              F6D_BENCH_COMPILER_FLAGS);
  std::printf("load average: %s\n", bench::loadAverageText().c_str());

  // ------------------------------------------------------------------ the rendered pair
  const int W = 1628, H = 400;
  const auto rig = sim::cylindricalRig(sim::defaultRig(), W, H);
  sim::RenderOptions ro;
  ro.supersampling = 2;
  sim::StereoRenderer<Cylindrical<double>> renderer(rig, sim::defaultPhotometric(), ro);
  const auto scene = sim::intersectionScene();
  sim::StereoFrame f0, f1;
  renderer.render(scene.scene, 1.00, f0, 0);
  renderer.render(scene.scene, 1.04, f1, 1);
  sim::FlowGroundTruth flow;
  renderer.flow(scene.scene, f0, f1, flow);
  const Image<std::uint8_t>& a = f0.left;
  const Image<std::uint8_t>& b = f1.left;
  const auto simGt = [&](int x, int y, float& u, float& v) {
    if (flow.status(x, y) != sim::kGtVisible) return false;
    u = flow.flow(x, y).x;
    v = flow.flow(x, y).y;
    return std::isfinite(u) && std::isfinite(v);
  };

  track::DetectorParams dp;  // 5000, distance 7, block 5
  dp.quality = float(quality);
  dp.min_eigenvalue = 0.f;  // OpenCV has no absolute threshold
  track::ShiTomasiDetector det(dp);
  std::vector<Vec2> pts;
  det.detect(a, {}, {}, nullptr, 0, 5000, pts);
  std::printf("\nrendered intersection pair %dx%d (t = 1.00 s, 1.04 s): f6d finds %zu features\n",
              W, H, pts.size());
  const std::size_t n = pts.size();
  std::mt19937 rng(7);
  std::normal_distribution<float> nd(0.f, float(noise));
  std::vector<Vec2> pred(n);
  int with_gt = 0;
  for (std::size_t i = 0; i < n; ++i) {
    float u, v;
    if (simGt(int(pts[i].x()), int(pts[i].y()), u, v)) {
      pred[i] = pts[i] + Vec2(u + nd(rng), v + nd(rng));
      ++with_gt;
    } else {
      pred[i] = Vec2(NAN, NAN);
    }
  }
  std::printf("predictions (true flow + N(0, %.2f px)) for %d of them (the others: none)\n", noise,
              with_gt);

  // ------------------------------------------------------------------ (a) speed
  const cv::Mat ma = bench::wrap(a), mb = bench::wrap(b);
  [[maybe_unused]] const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20,
                                               0.01);
#if F6D_HAVE_OPENCV_VIDEO
  const std::vector<cv::Point2f> cp = toCv(pts);
  std::vector<cv::Point2f> cq;
  std::vector<unsigned char> cs;
  std::vector<float> cerr;
  std::vector<cv::Mat> pyr_a, pyr_b;
  cv::buildOpticalFlowPyramid(ma, pyr_a, cv::Size(11, 11), 2, true);
  cv::buildOpticalFlowPyramid(mb, pyr_b, cv::Size(11, 11), 2, true);
#endif

  track::KltParams kp_nofb;
  kp_nofb.fb_threshold = 0.f;
  track::PyramidalKlt klt_nofb(kp_nofb), klt_fb;
  klt_nofb.pushFrame(a);
  klt_nofb.pushFrame(b);
  klt_fb.pushFrame(a);
  klt_fb.pushFrame(b);
  std::vector<Vec2> q(n);
  std::vector<track::TrackStatus> st(n);
  std::vector<Vec2> dets;
  std::vector<cv::Point2f> cvcorners;
  long sink = 0;

  struct Row {
    const char* what;
    double f6d[2], cv[2];
  };
  std::vector<Row> rows;
  const int thread_counts[2] = {threads, 1};
  double t_det[2], t_cvdet[2], t_push[2], t_nopred[2], t_pred[2], t_fb_nopred[2], t_fb_pred[2],
      t_cvlk[2], t_cvlk_pyr[2], t_cvlk_pred[2];
  for (int k = 0; k < 2; ++k) {
    setNumThreads(thread_counts[k]);
    cv::setNumThreads(thread_counts[k]);
    medianPair(
        [&] {
          det.detect(a, {}, {}, nullptr, 0, 5000, dets);
          sink += long(dets.size());
        },
        [&] {
          cv::goodFeaturesToTrack(ma, cvcorners, 5000, quality, 7, cv::noArray(), 5, false);
          sink += long(cvcorners.size());
        },
        runs, t_det[k], t_cvdet[k]);
    // pushFrame(b) twice keeps (b, b) as the pair: time it on a separate tracker.
    track::PyramidalKlt klt_push;
    klt_push.pushFrame(a);
    const auto push = [&] { klt_push.pushFrame(b); };
    const auto nopred = [&] {
      klt_nofb.track(pts.data(), nullptr, n, q.data(), st.data());
      sink += int(st[0]);
    };
    const auto predicted = [&] {
      klt_nofb.track(pts.data(), pred.data(), n, q.data(), st.data());
      sink += int(st[0]);
    };
#if F6D_HAVE_OPENCV_VIDEO
    // Each f6d figure timed alternately with its OpenCV counterpart.
    std::vector<cv::Point2f> init(n);  // OpenCV seeded with the same predictions, 1 level
    for (std::size_t i = 0; i < n; ++i)
      init[i] = pred[i].allFinite() ? cv::Point2f(pred[i].x(), pred[i].y()) : cp[i];
    medianPair(
        push,
        [&] {
          cv::calcOpticalFlowPyrLK(ma, mb, cp, cq, cs, cerr, cv::Size(11, 11), 2, crit);
          sink += cs[0];
        },
        runs, t_push[k], t_cvlk[k]);
    medianPair(
        nopred,
        [&] {
          cv::calcOpticalFlowPyrLK(pyr_a, pyr_b, cp, cq, cs, cerr, cv::Size(11, 11), 2, crit);
          sink += cs[0];
        },
        runs, t_nopred[k], t_cvlk_pyr[k]);
    medianPair(
        predicted,
        [&] {
          cq = init;
          cv::calcOpticalFlowPyrLK(ma, mb, cp, cq, cs, cerr, cv::Size(11, 11), 0, crit,
                                   cv::OPTFLOW_USE_INITIAL_FLOW);
          sink += cs[0];
        },
        runs, t_pred[k], t_cvlk_pred[k]);
#else
    t_push[k] = medianMs(push, runs);
    t_nopred[k] = medianMs(nopred, runs);
    t_pred[k] = medianMs(predicted, runs);
    t_cvlk[k] = t_cvlk_pyr[k] = t_cvlk_pred[k] = std::nan("");
#endif
    t_fb_nopred[k] = medianMs(
        [&] {
          klt_fb.track(pts.data(), nullptr, n, q.data(), st.data());
          sink += int(st[0]);
        },
        runs);
    t_fb_pred[k] = medianMs(
        [&] {
          klt_fb.track(pts.data(), pred.data(), n, q.data(), st.data());
          sink += int(st[0]);
        },
        runs);
  }
  std::printf(
      "\n(a) speed, median of %d runs (wall clock, ms); f6d threads / OpenCV threads as the column "
      "says\n",
      runs);
  std::printf("  %-58s %10s %10s\n", "", (std::to_string(threads) + " thr").c_str(), "1 thr");
  const auto line = [&](const char* what, const double* t) {
    std::printf("  %-58s %10.3f %10.3f\n", what, t[0], t[1]);
  };
  std::printf(
      "  detection: quality %g, min distance 7, block 5, at most 5000: f6d finds %zu, OpenCV %zu\n",
      quality, dets.size(), cvcorners.size());
  line("f6d detect", t_det);
  line("OpenCV goodFeaturesToTrack", t_cvdet);
  std::printf("  %-58s %9.2fx %9.2fx\n", "  ratio OpenCV / f6d", t_cvdet[0] / t_det[0],
              t_cvdet[1] / t_det[1]);
  line("f6d pushFrame (pyramid + Scharr of one frame)", t_push);
  line("f6d track, no prediction, 3 levels, no FB", t_nopred);
  line("f6d track, predicted, 1 level, no FB", t_pred);
  line("f6d track, no prediction, with FB check (default)", t_fb_nopred);
  line("f6d track, predicted, with FB check (default)", t_fb_pred);
  if (!F6D_HAVE_OPENCV_VIDEO)
    std::printf("  (OpenCV's video module is not linked: no calcOpticalFlowPyrLK figures)\n");
  line("OpenCV calcOpticalFlowPyrLK (images: builds both pyramids)", t_cvlk);
  line("OpenCV calcOpticalFlowPyrLK (pyramids built beforehand)", t_cvlk_pyr);
  line("OpenCV calcOpticalFlowPyrLK, same predictions, 1 level", t_cvlk_pred);
  const double pp0 = t_push[0] + t_pred[0], pp1 = t_push[1] + t_pred[1];
  const double pn0 = t_push[0] + t_nopred[0], pn1 = t_push[1] + t_nopred[1];
  std::printf("  %-58s %10.3f %10.3f\n", "f6d per frame: pushFrame + track, predicted, no FB", pp0,
              pp1);
  std::printf("  %-58s %10.3f %10.3f\n", "f6d per frame: pushFrame + track, no prediction, no FB",
              pn0, pn1);
  std::printf("  %-58s %9.2fx %9.2fx\n", "  ratio OpenCV (images) / f6d per frame predicted",
              t_cvlk[0] / pp0, t_cvlk[1] / pp1);
  std::printf("  %-58s %9.2fx %9.2fx\n", "  ratio OpenCV (images) / f6d per frame no prediction",
              t_cvlk[0] / pn0, t_cvlk[1] / pn1);
  std::printf("  %-58s %9.2fx %9.2fx\n", "  ratio OpenCV (pyramids) / f6d track predicted",
              t_cvlk_pyr[0] / t_pred[0], t_cvlk_pyr[1] / t_pred[1]);
  std::printf("  %-58s %9.2fx %9.2fx\n", "  ratio OpenCV predicted / f6d per frame predicted",
              t_cvlk_pred[0] / pp0, t_cvlk_pred[1] / pp1);
  std::printf("  %-58s %9.2fx %9.2fx\n", "  ratio OpenCV (pyramids) / f6d track no prediction",
              t_cvlk_pyr[0] / t_nopred[0], t_cvlk_pyr[1] / t_nopred[1]);
  std::printf("load average: %s (sink %ld)\n", bench::loadAverageText().c_str(), sink);
  setNumThreads(threads);
  cv::setNumThreads(threads);

  // ------------------------------------------------------------------ (b) accuracy
  accuracy("(b) rendered pair against the exact flow", a, b, pts, simGt);
  {
    track::PyramidalKlt kp1;
    kp1.pushFrame(a);
    kp1.pushFrame(b);
    kp1.track(pts.data(), pred.data(), n, q.data(), st.data());
    const Epe e = endpointError(
        n,
        [&](std::size_t i) { return st[i] == track::TrackStatus::kTracked && pred[i].allFinite(); },
        [&](std::size_t i) { return q[i]; }, pts, simGt);
    std::printf("  %-40s %6d %9.4f %8d\n", "f6d predicted (1 level, default checks)", e.n, e.mean,
                e.above1);
#if F6D_HAVE_OPENCV_VIDEO
    std::vector<cv::Point2f> init(n);
    for (std::size_t i = 0; i < n; ++i)
      init[i] = pred[i].allFinite() ? cv::Point2f(pred[i].x(), pred[i].y()) : cp[i];
    cq = init;
    cv::calcOpticalFlowPyrLK(ma, mb, cp, cq, cs, cerr, cv::Size(11, 11), 0, crit,
                             cv::OPTFLOW_USE_INITIAL_FLOW);
    const Epe ec = endpointError(
        n, [&](std::size_t i) { return cs[i] != 0 && pred[i].allFinite(); },
        [&](std::size_t i) { return Vec2(cq[i].x, cq[i].y); }, pts, simGt);
    std::printf("  %-40s %6d %9.4f %8d\n", "OpenCV predicted (1 level)", ec.n, ec.mean, ec.above1);
    kp1.setParams([] {
      track::KltParams k;
      k.fb_threshold = 0.f;
      k.max_residual = 1e9f;
      return k;
    }());
    kp1.pushFrame(a);
    kp1.pushFrame(b);
    kp1.track(pts.data(), pred.data(), n, q.data(), st.data());
    const Epe en = endpointError(
        n,
        [&](std::size_t i) { return st[i] == track::TrackStatus::kTracked && pred[i].allFinite(); },
        [&](std::size_t i) { return q[i]; }, pts, simGt);
    std::printf("  %-40s %6d %9.4f %8d\n", "f6d predicted (no FB / residual)", en.n, en.mean,
                en.above1);
#endif
  }
  const std::string dir = data + "/optical_flow";
  int fw = 0, fh = 0;
  std::vector<float> flo;
  if (!readFlo(dir + "/RubberWhale.flo", fw, fh, flo)) {
    std::printf("\nRubberWhale not found under %s: skipped\n", dir.c_str());
    return 0;
  }
  const Image<std::uint8_t> ra = io::readGray8(dir + "/RubberWhale1.png");
  const Image<std::uint8_t> rb = io::readGray8(dir + "/RubberWhale2.png");
  std::vector<Vec2> rpts;
  det.detect(ra, {}, {}, nullptr, 0, 5000, rpts);
  const auto floGt = [&](int x, int y, float& u, float& v) {
    const std::size_t k = (std::size_t(y) * std::size_t(fw) + std::size_t(x)) * 2;
    u = flo[k];
    v = flo[k + 1];
    return std::abs(u) < 1e9f && std::abs(v) < 1e9f;
  };
  accuracy("(b) Middlebury RubberWhale 10 -> 11 against the ground truth", ra, rb, rpts, floGt);
  return 0;
}
