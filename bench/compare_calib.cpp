// f6d-compare-calib: f6d's stereo calibration pipeline (f6d/calib: chessboard detection,
// corner-model refinement, Schur-complement Levenberg-Marquardt, KB4 model) against OpenCV's
// (cv::findChessboardCorners + cv::cornerSubPix + cv::fisheye::stereoCalibrate, and
// cv::findChessboardCornersSB as a second detector), in the same process on the same images.
//
// Inputs: --left PATTERN --right PATTERN --board CxR --square S (glob patterns, pairs by sorted
// order; CxR = inner corners, columns x rows, OpenCV's patternSize). Default: the real ROS
// fisheye rig, DATA/fisheye_stereo_ros/stereo/{left,right}-*.png, board 8x6, square 1 (DATA:
// env F6D_DATA_DIR, else the build's data directory). --synthetic: the 25 pairs of
// sim::calibrationSequence(sim::defaultRig()) rendered by sim::StereoRenderer (defaultPhotometric
// with noise sigma 2 grey levels, supersampling 4), board 8x8 inner corners, square 0.08; there
// the corners are also compared with the renderer's exact projections (matched modulo the board
// symmetries: the four quarter turns for f6d, those and the mirrored orderings for OpenCV).
//
// f6d: calib::detectViews (Refinement::kModel) at --threads (default 2), right views aligned to
// the left ones by calib::alignStereoOrdering (as f6d-calibrate), calib::calibrateStereo
// <KannalaBrandt4<double>> with InitMethod::kFromBoards. Views where one camera found the board
// are used too (as f6d-calibrate), partial boards included.
// OpenCV (its default threading, cv::getNumThreads()): findChessboardCorners with
// CALIB_CB_ADAPTIVE_THRESH | CALIB_CB_NORMALIZE_IMAGE, then cornerSubPix winSize (5, 5) (an
// 11 x 11 window), no zero zone, criteria EPS + COUNT 30 / 0.01; findChessboardCornersSB with
// CALIB_CB_NORMALIZE_IMAGE | CALIB_CB_ACCURACY (no cornerSubPix: SB refines itself). Then
// fisheye::stereoCalibrate on the pairs found in both images, flags CALIB_RECOMPUTE_EXTRINSIC |
// CALIB_FIX_SKEW, criteria COUNT + EPS 100 / 1e-10; an exception (e.g. its "abs_max <
// threshold" assertion on a degenerate view) is caught and reported.
//
// RMS convention, for both: sqrt(sum |r|^2 / corners) over the corners of both cameras (|r|
// the 2-D reprojection error in px). f6d's Calibration::rms is that. OpenCV's returned value is
// printed as it is, and recomputed in this convention: the board pose of every view is refined
// (LM on both cameras' reprojection errors, intrinsics and R, T fixed at OpenCV's result) and
// the residuals summed; points are projected with f6d's KannalaBrandt4 (OpenCV's fisheye
// model; it reproduces cv::fisheye::projectPoints to 1e-9 px below 90 degrees and, using
// atan2, stays valid beyond, where OpenCV's atan(r / z) breaks down). The same routine applied to
// f6d's result (KB4 = OpenCV's fisheye model, same pixel convention) gives a cross-check of f6d's
// figure.
//
// Timing: images are decoded once before (no disk I/O in the figures); detection + refinement,
// calibration and their sum, wall clock, median of --runs runs (default 3) after a warm-up
// (every detector on the first pair), f6d and OpenCV alternately within each run. Exit 0.
//
// Usage: f6d-compare-calib [--left P --right P --board CxR --square S | --synthetic]
//                          [--runs N] [--threads T]
#include <glob.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <Eigen/Dense>

#include "bench_info.hpp"
#include "compare_common.hpp"
#include "f6d/calib/board_views.hpp"
#include "f6d/calib/calibrate.hpp"
#include "f6d/calib/chessboard.hpp"
#include "f6d/camera/kannala_brandt4.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"

using namespace f6d;
using Kb4 = KannalaBrandt4<double>;

namespace {

// ------------------------------------------------------------------------------- inputs

struct Inputs {
  std::string name;
  std::vector<Image<std::uint8_t>> left, right;
  Size size;
  int rows = 0, cols = 0;
  double square = 1.0;
  bool has_truth = false;
  std::vector<std::vector<sim::CornerObservation>> truth_left, truth_right;
};

std::vector<std::string> globFiles(const std::string& pattern) {
  glob_t g{};
  std::vector<std::string> files;
  if (::glob(pattern.c_str(), 0, nullptr, &g) == 0)
    for (std::size_t i = 0; i < g.gl_pathc; ++i) files.emplace_back(g.gl_pathv[i]);
  globfree(&g);
  std::sort(files.begin(), files.end());
  return files;
}

bool loadFiles(const std::string& lp, const std::string& rp, Inputs& in) {
  const auto lf = globFiles(lp), rf = globFiles(rp);
  if (lf.empty() || lf.size() != rf.size()) {
    std::fprintf(stderr, "f6d-compare-calib: '%s' matches %zu files, '%s' %zu (need equal, > 0)\n",
                 lp.c_str(), lf.size(), rp.c_str(), rf.size());
    return false;
  }
  for (std::size_t i = 0; i < lf.size(); ++i) {
    in.left.push_back(io::readGray8(lf[i]));
    in.right.push_back(io::readGray8(rf[i]));
    if (in.left.back().size() != in.left[0].size() || in.right.back().size() != in.left[0].size()) {
      std::fprintf(stderr, "f6d-compare-calib: '%s' / '%s' differ in size from the first image\n",
                   lf[i].c_str(), rf[i].c_str());
      return false;
    }
  }
  in.size = in.left[0].size();
  return true;
}

void renderSynthetic(Inputs& in) {
  const auto rig = sim::defaultRig();
  const sim::CalibrationSequence seq = sim::calibrationSequence(rig);
  sim::StereoPhotometric ph = sim::defaultPhotometric();
  ph.left.noise_sigma = 2.0;
  ph.right.noise_sigma = 2.0;
  sim::RenderOptions ro;
  ro.supersampling = 4;
  ro.gt_left = 0;
  ro.gt_right = 0;
  sim::StereoRenderer<Equidistant<double>> r(rig, ph, ro);
  in.has_truth = true;
  in.rows = 8;
  in.cols = 8;
  in.square = 0.08;
  in.size = rig.image_size;
  for (std::size_t v = 0; v < seq.scenes.size(); ++v) {
    sim::StereoFrame f;
    sim::FrameSpec spec;
    spec.frame_index = v;
    r.render(seq.scenes[v], spec, f);
    in.left.push_back(std::move(f.left));
    in.right.push_back(std::move(f.right));
    std::vector<sim::CornerObservation> tl, tr;
    r.chessboardCorners(seq.scenes[v], sim::FrameSpec{}, tl, tr);
    in.truth_left.push_back(std::move(tl));
    in.truth_right.push_back(std::move(tr));
  }
}

// ------------------------------------------------------------------ corner error vs truth

// Symmetry g of the R x C grid: detection corner (i, j) -> truth corner (x, y). 0..3: quarter
// turns (1 and 3 for square boards only), 4..7: mirrored orderings (6, 7 square only).
bool symmetry(int g, int R, int C, int i, int j, int& x, int& y) {
  switch (g) {
    case 0:
      x = i, y = j;
      return true;
    case 1:
      x = j, y = R - 1 - i;
      return R == C;
    case 2:
      x = R - 1 - i, y = C - 1 - j;
      return true;
    case 3:
      x = C - 1 - j, y = i;
      return R == C;
    case 4:
      x = R - 1 - i, y = j;
      return true;
    case 5:
      x = i, y = C - 1 - j;
      return true;
    case 6:
      x = j, y = i;
      return R == C;
    default:
      x = C - 1 - j, y = R - 1 - i;
      return R == C;
  }
}

struct CornerError {
  int corners = 0;  // compared (found by the detector)
  int wrong = 0;    // > 1 px from the truth, or no visible truth corner there
  double sum2 = 0, max = 0;
  int mirrored = 0;  // images whose best match is a mirrored ordering
  void add(const CornerError& o) {
    corners += o.corners;
    wrong += o.wrong;
    sum2 += o.sum2;
    max = std::max(max, o.max);
    mirrored += o.mirrored;
  }
  double rms() const { return corners ? std::sqrt(sum2 / corners) : NAN; }
};

// Corners (board index i * cols + j, pixel) against the truth, best symmetry out of `groups`.
CornerError cornerError(const std::vector<std::pair<int, Eigen::Vector2d>>& det,
                        const std::vector<sim::CornerObservation>& truth, int R, int C,
                        int groups) {
  CornerError best;
  best.wrong = 1 << 30;
  if (det.empty()) return CornerError{};
  for (int g = 0; g < groups; ++g) {
    int x0, y0;
    if (!symmetry(g, R, C, 0, 0, x0, y0)) continue;
    CornerError e;
    e.mirrored = g >= 4;
    for (const auto& [k, uv] : det) {
      int x, y;
      symmetry(g, R, C, k / C, k % C, x, y);
      const sim::CornerObservation& t = truth[static_cast<std::size_t>(x * C + y)];
      ++e.corners;
      if (!t.visible) {
        ++e.wrong;
        continue;
      }
      const double d = (t.uv - uv).norm();
      e.wrong += d > 1.0;
      e.sum2 += d * d;
      e.max = std::max(e.max, d);
    }
    if (e.wrong < best.wrong || (e.wrong == best.wrong && e.sum2 < best.sum2)) best = e;
  }
  return best;
}

// ------------------------------------------------------- RMS in one convention (OpenCV model)

struct CvCalib {
  cv::Matx33d K1, K2, R;
  cv::Vec4d D1, D2;
  cv::Vec3d T;
  Kb4 cam[2];  // the same model, projected with atan2 (OpenCV's atan(r / z) fails >= 90 deg)
  void makeModels() {
    for (int k = 0; k < 2; ++k) {
      const cv::Matx33d& K = k ? K2 : K1;
      const cv::Vec4d& D = k ? D2 : D1;
      Kb4::VecN p;
      p << K(0, 0), K(1, 1), K(0, 2), K(1, 2), D[0], D[1], D[2], D[3];
      cam[k] = Kb4(p);
    }
  }
};

struct View {  // one pair's observations, board points per camera (any subset)
  std::vector<cv::Point3d> obj[2];
  std::vector<cv::Point2d> uv[2];
};

// Reprojection residuals of a view at left pose (rvec, tvec).
void residuals(const CvCalib& c, const View& v, const cv::Vec3d& rv, const cv::Vec3d& tv,
               std::vector<double>& r) {
  r.clear();
  for (int cam = 0; cam < 2; ++cam) {
    if (v.obj[cam].empty()) continue;
    cv::Vec3d rr = rv, tt = tv;
    if (cam == 1) {
      cv::Matx33d Rl;
      cv::Rodrigues(rv, Rl);
      cv::Rodrigues(c.R * Rl, rr);
      tt = c.R * tv + c.T;
    }
    cv::Matx33d Rc;
    cv::Rodrigues(rr, Rc);
    for (std::size_t i = 0; i < v.obj[cam].size(); ++i) {
      const cv::Vec3d q = Rc * cv::Vec3d(v.obj[cam][i]) + tt;
      Kb4::Vec2 uv;
      if (!c.cam[cam].project(Kb4::Vec3(q[0], q[1], q[2]), uv)) uv = Kb4::Vec2(1e4, 1e4);
      r.push_back(uv.x() - v.uv[cam][i].x);
      r.push_back(uv.y() - v.uv[cam][i].y);
    }
  }
}

// Candidate left poses of a view: both planar solutions (IPPE) from each camera's rays below
// 80 degrees (fisheye::undistortPoints), the right camera's mapped by R, T.
std::vector<std::pair<cv::Vec3d, cv::Vec3d>> initialPoses(const CvCalib& c, const View& v) {
  std::vector<std::pair<cv::Vec3d, cv::Vec3d>> out;
  for (int cam = 0; cam < 2; ++cam) {
    if (v.uv[cam].size() < 4) continue;
    std::vector<cv::Point2d> n;
    cv::fisheye::undistortPoints(v.uv[cam], n, cam ? c.K2 : c.K1, cam ? c.D2 : c.D1);
    std::vector<cv::Point3d> o;
    std::vector<cv::Point2d> q;
    for (std::size_t i = 0; i < n.size(); ++i)
      if (std::isfinite(n[i].x) && std::isfinite(n[i].y) && std::hypot(n[i].x, n[i].y) < 5.6) {
        o.push_back(v.obj[cam][i]);
        q.push_back(n[i]);
      }
    if (o.size() < 4) continue;
    std::vector<cv::Mat> rs, ts;
    try {
      cv::solvePnPGeneric(o, q, cv::Matx33d::eye(), cv::noArray(), rs, ts, false,
                          cv::SOLVEPNP_IPPE);
    } catch (const cv::Exception&) {
      continue;
    }
    for (std::size_t s = 0; s < rs.size(); ++s) {
      cv::Vec3d r, t;
      rs[s].convertTo(r, CV_64F);
      ts[s].convertTo(t, CV_64F);
      if (cam == 1) {  // p_r = R p_l + T: left pose = R^T (R_r, t_r - T)
        cv::Matx33d Rr;
        cv::Rodrigues(r, Rr);
        cv::Vec3d rl;
        cv::Rodrigues(c.R.t() * Rr, rl);
        r = rl;
        t = c.R.t() * (t - c.T);
      }
      out.emplace_back(r, t);
    }
  }
  return out;
}

// LM on the view's pose (numeric Jacobian) from `x`; returns the sum of squared residuals.
double refinePose(const CvCalib& c, const View& v, Eigen::Matrix<double, 6, 1> x) {
  std::vector<double> r, rp, a, b;
  const auto cost = [&](const Eigen::Matrix<double, 6, 1>& p, std::vector<double>& out) {
    residuals(c, v, cv::Vec3d(p[0], p[1], p[2]), cv::Vec3d(p[3], p[4], p[5]), out);
    double s = 0;
    for (double e : out) s += e * e;
    return s;
  };
  double f = cost(x, r), mu = 1e-3;
  if (!std::isfinite(f)) return f;
  for (int it = 0; it < 100; ++it) {
    const int m = static_cast<int>(r.size());
    Eigen::MatrixXd J(m, 6);
    for (int k = 0; k < 6; ++k) {
      Eigen::Matrix<double, 6, 1> xp = x, xm = x;
      const double h = 1e-7 * std::max(1.0, std::abs(x[k]));
      xp[k] += h;
      xm[k] -= h;
      cost(xp, a);
      cost(xm, b);
      for (int i = 0; i < m; ++i)
        J(i, k) = (a[static_cast<std::size_t>(i)] - b[static_cast<std::size_t>(i)]) / (2 * h);
    }
    const Eigen::Map<const Eigen::VectorXd> e(r.data(), m);
    const Eigen::Matrix<double, 6, 6> A = J.transpose() * J;
    const Eigen::Matrix<double, 6, 1> g = J.transpose() * e;
    bool accepted = false, small = false;
    for (int tries = 0; tries < 12 && !accepted; ++tries) {
      Eigen::Matrix<double, 6, 6> Ad = A;
      Ad.diagonal() *= 1.0 + mu;
      const Eigen::Matrix<double, 6, 1> step = Ad.ldlt().solve(-g);
      const Eigen::Matrix<double, 6, 1> xn = x + step;
      const double fn = cost(xn, rp);
      if (fn < f) {
        accepted = true;
        small = f - fn < 1e-14 * f || step.norm() < 1e-12;
        x = xn, f = fn, r.swap(rp);
        mu = std::max(1e-9, mu * 0.3);
      } else {
        mu *= 10;
      }
    }
    if (!accepted || small) break;
  }
  return f;
}

// Per-corner RMS over both cameras with each view's pose refined from the best of its
// candidate starts (plus `given[v]` where the caller has one, e.g. f6d's own board poses).
double recomputeRms(const CvCalib& c, const std::vector<View>& views, int& corners_out,
                    const std::vector<std::pair<cv::Vec3d, cv::Vec3d>>& given = {}) {
  double sum2 = 0;
  int corners = 0;
  corners_out = 0;
  for (std::size_t i = 0; i < views.size(); ++i) {
    const View& v = views[i];
    auto starts = initialPoses(c, v);
    if (i < given.size()) starts.push_back(given[i]);
    double best = std::numeric_limits<double>::infinity();
    for (const auto& [rv, tv] : starts) {
      Eigen::Matrix<double, 6, 1> x;
      x << rv[0], rv[1], rv[2], tv[0], tv[1], tv[2];
      const double f = refinePose(c, v, x);
      if (f < best) best = f;
    }
    if (!std::isfinite(best)) continue;  // no start: the view is left out (counted below)
    sum2 += best;
    corners += static_cast<int>(v.uv[0].size() + v.uv[1].size());
  }
  corners_out = corners;
  return corners ? std::sqrt(sum2 / corners) : NAN;
}

// ------------------------------------------------------------------------------ pipelines

struct Result {
  std::string name;
  int found_l = 0, found_r = 0, pairs = 0, views = 0;
  bool ok = false;
  std::string error;
  double rms_own = NAN;   // as the library returns it
  double rms = NAN;       // recomputed, common convention
  int rms_corners = 0;    // corners in the recomputed RMS
  double baseline = NAN;  // |T|, board units
  double fx = NAN;        // left fx (px)
  CornerError err;        // vs truth (synthetic)
  std::vector<double> t_det, t_cal;
};

struct OursOut {
  std::vector<calib::BoardView> views;
  std::vector<calib::CornerList> L, R;
  int found_l = 0, found_r = 0, pairs = 0;
};

void oursDetect(const Inputs& in, OursOut& o) {
  const int n = static_cast<int>(in.left.size());
  const calib::BoardSize board{in.rows, in.cols};
  auto load = [&](int i, Image<std::uint8_t>& img) {
    img = i < n ? in.left[static_cast<std::size_t>(i)] : in.right[static_cast<std::size_t>(i - n)];
  };
  o.views = calib::detectViews(2 * n, board, load, calib::Refinement::kModel);
  o.L.clear();
  o.R.clear();
  o.found_l = o.found_r = o.pairs = 0;
  // Pairing as tools/calibrate.cpp does.
  for (int v = 0; v < n; ++v) {
    const auto& a = o.views[static_cast<std::size_t>(v)];
    o.found_l += a.detection.ok();
    calib::BoardView b = o.views[static_cast<std::size_t>(n + v)];
    o.found_r += b.detection.ok();
    if (!a.detection.ok() && !b.detection.ok()) continue;
    int turn = 0;
    if (a.detection.ok() && b.detection.ok() &&
        !calib::alignStereoOrdering(a.detection, b.detection, turn))
      continue;
    if (b.detection.ok() && a.detection.ok()) ++o.pairs;
    calib::alignCornerIndices(board, turn, b.corners);
    if (a.corners.size() + b.corners.size() < 6) continue;
    o.L.push_back(a.corners);
    o.R.push_back(b.corners);
  }
}

calib::Calibration<Kb4> oursCalibrate(const Inputs& in, const OursOut& o) {
  calib::CalibrationOptions co;
  co.image_size = in.size;
  co.init = calib::InitMethod::kFromBoards;
  return calib::calibrateStereo<Kb4>(calib::Board(in.rows, in.cols, in.square), o.L, o.R, co);
}

cv::Point3d boardPoint(const Inputs& in, int k) {
  return cv::Point3d((k % in.cols) * in.square, (k / in.cols) * in.square, 0.0);
}

enum class CvDetector { kClassic, kSB };

struct CvOut {
  std::vector<std::vector<cv::Point2f>> left, right;  // empty: not found
  int found_l = 0, found_r = 0, pairs = 0;
  std::vector<std::vector<cv::Point3d>> obj;
  std::vector<std::vector<cv::Point2d>> il, ir;
};

void cvDetectOne(const cv::Mat& m, cv::Size pattern, CvDetector det,
                 std::vector<cv::Point2f>& corners) {
  corners.clear();
  bool found;
  if (det == CvDetector::kClassic) {
    found = cv::findChessboardCorners(m, pattern, corners,
                                      cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
    if (found)
      cv::cornerSubPix(m, corners, cv::Size(5, 5), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::EPS | cv::TermCriteria::COUNT, 30, 0.01));
  } else {
    found = cv::findChessboardCornersSB(m, pattern, corners,
                                        cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_ACCURACY);
  }
  if (!found) corners.clear();
}

void cvDetect(const Inputs& in, CvDetector det, CvOut& o) {
  const std::size_t n = in.left.size();
  const cv::Size pattern(in.cols, in.rows);
  o.left.assign(n, {});
  o.right.assign(n, {});
  for (std::size_t i = 0; i < n; ++i) {
    cvDetectOne(bench::wrap(in.left[i]), pattern, det, o.left[i]);
    cvDetectOne(bench::wrap(in.right[i]), pattern, det, o.right[i]);
  }
  o.found_l = o.found_r = o.pairs = 0;
  o.obj.clear();
  o.il.clear();
  o.ir.clear();
  const int count = in.rows * in.cols;
  for (std::size_t i = 0; i < n; ++i) {
    o.found_l += !o.left[i].empty();
    o.found_r += !o.right[i].empty();
    if (o.left[i].empty() || o.right[i].empty()) continue;
    ++o.pairs;
    std::vector<cv::Point3d> ob;
    std::vector<cv::Point2d> a, b;
    for (int k = 0; k < count; ++k) {
      ob.push_back(boardPoint(in, k));
      a.emplace_back(o.left[i][static_cast<std::size_t>(k)]);
      b.emplace_back(o.right[i][static_cast<std::size_t>(k)]);
    }
    o.obj.push_back(std::move(ob));
    o.il.push_back(std::move(a));
    o.ir.push_back(std::move(b));
  }
}

// fisheye::stereoCalibrate; false (and `error`) when it throws or has too few pairs.
bool cvCalibrate(const Inputs& in, const CvOut& o, CvCalib& c, double& rms, std::string& error) {
  if (o.obj.size() < 2) {
    error = "fewer than 2 pairs";
    return false;
  }
  cv::Mat K1, D1, K2, D2, R, T;
  try {
    rms = cv::fisheye::stereoCalibrate(
        o.obj, o.il, o.ir, K1, D1, K2, D2, cv::Size(in.size.width, in.size.height), R, T,
        cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW,
        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-10));
  } catch (const cv::Exception& e) {
    error = e.what();
    while (!error.empty() && (error.back() == '\n' || error.back() == ' ')) error.pop_back();
    const auto p = error.find("error: ");
    if (p != std::string::npos) error = error.substr(p);
    return false;
  }
  K1.convertTo(K1, CV_64F);
  K2.convertTo(K2, CV_64F);
  D1.convertTo(D1, CV_64F);
  D2.convertTo(D2, CV_64F);
  R.convertTo(R, CV_64F);
  T.convertTo(T, CV_64F);
  c.K1 = cv::Matx33d(K1);
  c.K2 = cv::Matx33d(K2);
  c.R = cv::Matx33d(R);
  for (int k = 0; k < 4; ++k) c.D1[k] = D1.at<double>(k), c.D2[k] = D2.at<double>(k);
  for (int k = 0; k < 3; ++k) c.T[k] = T.at<double>(k);
  c.makeModels();
  return true;
}

// f6d's result in OpenCV's terms (p_r = R p_l + T).
CvCalib toCv(const calib::Calibration<Kb4>& cal) {
  CvCalib c;
  const auto& a = cal.left.params();
  const auto& b = cal.right.params();
  c.K1 = cv::Matx33d(a[0], 0, a[2], 0, a[1], a[3], 0, 0, 1);
  c.K2 = cv::Matx33d(b[0], 0, b[2], 0, b[1], b[3], 0, 0, 1);
  c.D1 = cv::Vec4d(a[4], a[5], a[6], a[7]);
  c.D2 = cv::Vec4d(b[4], b[5], b[6], b[7]);
  const Eigen::Matrix3d Rlr = cal.T_left_right.rotation();
  const Eigen::Vector3d t = -(Rlr.transpose() * cal.T_left_right.translation());
  for (int i = 0; i < 3; ++i) {
    c.T[i] = t[i];
    for (int j = 0; j < 3; ++j) c.R(i, j) = Rlr(j, i);
  }
  c.makeModels();
  return c;
}

std::vector<std::pair<int, Eigen::Vector2d>> asIndexed(const std::vector<cv::Point2f>& p) {
  std::vector<std::pair<int, Eigen::Vector2d>> o;
  for (std::size_t k = 0; k < p.size(); ++k)
    o.emplace_back(static_cast<int>(k), Eigen::Vector2d(p[k].x, p[k].y));
  return o;
}

// ----------------------------------------------------------------------------------- report

void printTable(const Inputs& in, const std::vector<Result>& res, int runs, int threads) {
  const std::size_t n = in.left.size();
  std::printf("\n%s: %zu pairs %dx%d, board %dx%d inner corners (columns x rows), square %g\n",
              in.name.c_str(), n, in.size.width, in.size.height, in.cols, in.rows, in.square);
  std::printf(
      "RMS: sqrt(sum |r|^2 / corners) over the corners of both cameras (px), each pipeline's "
      "own views;\n  'returned' = the library's own figure, 'common' = recomputed as stated "
      "above (poses refined; KB4 = OpenCV's fisheye model, atan2)\n");
  std::printf(
      "times: ms, median of %d runs after a warm-up (detectors on the first pair);\n  f6d %d "
      "threads, OpenCV %d threads "
      "(cv::getNumThreads, its default)\n",
      runs, threads, cv::getNumThreads());
  std::printf(
      "views: given to the calibration (f6d also takes partial boards and views with the board "
      "in one camera;\n  OpenCV the pairs found in both); fx: left camera (px); |T|: baseline "
      "(board units)\n");
  std::printf("\n  %-30s %6s %6s %5s %5s %9s %9s %8s %8s %9s %9s %9s\n", "pipeline", "left",
              "right", "pairs", "views", "RMS ret.", "RMS comm", "fx", "|T|", "det+ref", "calib",
              "total");
  for (const Result& r : res) {
    const double td = bench::median(r.t_det), tc = bench::median(r.t_cal);
    std::printf("  %-30s %3d/%-2zu %3d/%-2zu %5d %5d", r.name.c_str(), r.found_l, n, r.found_r, n,
                r.pairs, r.views);
    if (r.ok)
      std::printf(" %9.4f %9.4f %8.2f %8.4f", r.rms_own, r.rms, r.fx, r.baseline);
    else
      std::printf(" %9s %9s %8s %8s", "failed", "-", "-", "-");
    std::printf(" %9.1f %9.1f %9.1f\n", td, r.ok ? tc : NAN, r.ok ? td + tc : NAN);
  }
  for (const Result& r : res)
    if (!r.ok) std::printf("  %s: calibration failed: %s\n", r.name.c_str(), r.error.c_str());
  const Result& ours = res[0];
  const double od = bench::median(ours.t_det), oc = bench::median(ours.t_cal);
  std::printf("\n  time ratio f6d / OpenCV        %9s %9s %9s\n", "det+ref", "calib", "total");
  for (std::size_t k = 1; k < res.size(); ++k) {
    const double d = bench::median(res[k].t_det), c = bench::median(res[k].t_cal);
    std::printf("  %-30s %9.3f %9.3f %9.3f\n", ("vs " + res[k].name).c_str(), od / d,
                res[k].ok ? oc / c : NAN, res[k].ok ? (od + oc) / (d + c) : NAN);
  }
  if (in.has_truth) {
    std::printf(
        "\n  corners against the renderer's truth (all found corners, both cameras; f6d matched "
        "modulo quarter turns,\n  OpenCV also mirrored orderings; 'wrong' = > 1 px or not a "
        "visible corner)\n");
    std::printf("  %-30s %8s %9s %9s %6s %9s\n", "pipeline", "corners", "RMS px", "max px", "wrong",
                "mirrored");
    for (const Result& r : res)
      std::printf("  %-30s %8d %9.4f %9.4f %6d %9d\n", r.name.c_str(), r.err.corners, r.err.rms(),
                  r.err.max, r.err.wrong, r.err.mirrored);
  }
  std::printf("  RMS corners in the 'common' figure:");
  for (const Result& r : res) std::printf(" %s %d;", r.name.c_str(), r.rms_corners);
  std::printf("\n");
}

}  // namespace

int main(int argc, char** argv) {
  std::string data = F6D_BENCH_DATA_DIR;
  if (const char* e = std::getenv("F6D_DATA_DIR"); e && *e) data = e;
  std::string lp, rp;
  int cols = 8, rows = 6, runs = 3, threads = 2;
  double square = 1.0;
  bool synthetic = false;
  for (int i = 1; i < argc; ++i) {
    const auto arg = [&](const char* name) { return !std::strcmp(argv[i], name) && i + 1 < argc; };
    if (arg("--left")) {
      lp = argv[++i];
    } else if (arg("--right")) {
      rp = argv[++i];
    } else if (arg("--board")) {
      if (std::sscanf(argv[++i], "%dx%d", &cols, &rows) != 2 || cols < 3 || rows < 3) {
        std::fprintf(stderr, "--board: expected CxR (inner corners), e.g. 8x6\n");
        return 2;
      }
    } else if (arg("--square")) {
      square = std::atof(argv[++i]);
    } else if (arg("--runs")) {
      runs = std::max(1, std::atoi(argv[++i]));
    } else if (arg("--threads")) {
      threads = std::max(1, std::atoi(argv[++i]));
    } else if (!std::strcmp(argv[i], "--synthetic")) {
      synthetic = true;
    } else {
      std::fprintf(stderr,
                   "usage: %s [--left PATTERN --right PATTERN --board CxR --square S | "
                   "--synthetic] [--runs N] [--threads T]\n",
                   argv[0]);
      return 2;
    }
  }
  if (!(square > 0) || lp.empty() != rp.empty()) {
    std::fprintf(stderr, "f6d-compare-calib: give --left and --right together, --square > 0\n");
    return 2;
  }
  setNumThreads(threads);
  std::printf("f6d-compare-calib: isa %s, compiler flags: %s\n", isaName(bestIsa()),
              F6D_BENCH_COMPILER_FLAGS);
  std::printf("OpenCV %s; f6d threads %d, OpenCV threads %d (default)\n", CV_VERSION, threads,
              cv::getNumThreads());
  std::printf("load average: %s\n", bench::loadAverageText().c_str());

  Inputs in;
  if (synthetic) {
    in.name = "synthetic: sim::calibrationSequence(defaultRig()), noise 2 grey levels";
    const auto t0 = bench::Clock::now();
    renderSynthetic(in);
    std::printf("rendered %zu pairs in %.0f ms\n", in.left.size(), bench::msSince(t0));
  } else {
    if (lp.empty()) {
      lp = data + "/fisheye_stereo_ros/stereo/left-*.png";
      rp = data + "/fisheye_stereo_ros/stereo/right-*.png";
    }
    in.name = lp + " | " + rp;
    in.rows = rows;
    in.cols = cols;
    in.square = square;
    if (!loadFiles(lp, rp, in)) return 0;
  }

  std::vector<Result> res(3);
  res[0].name = "f6d (model refine, KB4 LM)";
  res[1].name = "OpenCV classic + cornerSubPix";
  res[2].name = "OpenCV SB";
  OursOut ours;
  calib::Calibration<Kb4> cal;
  CvOut cvo[2];
  CvCalib cvc[2];
  double cv_rms[2] = {NAN, NAN};
  {  // warm-up: every detector on the first pair (a whole warm-up run would double the time)
    Inputs first = in;
    first.left.resize(1);
    first.right.resize(1);
    OursOut w;
    oursDetect(first, w);
    CvOut c;
    cvDetect(first, CvDetector::kClassic, c);
    cvDetect(first, CvDetector::kSB, c);
  }
  for (int run = 1; run <= runs; ++run) {
    {
      std::string err;
      auto t0 = bench::Clock::now();
      oursDetect(in, ours);
      const double td = bench::msSince(t0);
      t0 = bench::Clock::now();
      double tc = NAN;
      try {
        cal = oursCalibrate(in, ours);
        tc = bench::msSince(t0);
        res[0].ok = true;
      } catch (const std::exception& e) {
        res[0].ok = false;
        res[0].error = e.what();
      }
      res[0].t_det.push_back(td);
      res[0].t_cal.push_back(tc);
    }
    for (int k = 0; k < 2; ++k) {
      Result& r = res[static_cast<std::size_t>(k + 1)];
      auto t0 = bench::Clock::now();
      cvDetect(in, k ? CvDetector::kSB : CvDetector::kClassic, cvo[k]);
      const double td = bench::msSince(t0);
      t0 = bench::Clock::now();
      r.ok = cvCalibrate(in, cvo[k], cvc[k], cv_rms[k], r.error);
      const double tc = bench::msSince(t0);
      r.t_det.push_back(td);
      r.t_cal.push_back(tc);
    }
    std::fprintf(stderr, "run %d of %d done\n", run, runs);
  }

  // Figures of the last run.
  Result& o = res[0];
  o.found_l = ours.found_l;
  o.found_r = ours.found_r;
  o.pairs = ours.pairs;
  o.views = static_cast<int>(ours.L.size());
  if (o.ok) {
    o.rms_own = cal.rms;
    o.baseline = cal.T_left_right.translation().norm();
    o.fx = cal.left.params()[0];
    std::vector<View> views;
    for (std::size_t v = 0; v < ours.L.size(); ++v) {
      View w;
      for (int cam = 0; cam < 2; ++cam)
        for (const auto& c : cam ? ours.R[v] : ours.L[v]) {
          w.obj[cam].push_back(boardPoint(in, c.index));
          w.uv[cam].emplace_back(c.uv.x(), c.uv.y());
        }
      views.push_back(std::move(w));
    }
    std::vector<std::pair<cv::Vec3d, cv::Vec3d>> given;
    for (std::size_t v = 0; v < ours.L.size(); ++v) {
      const Eigen::AngleAxisd aa(cal.T_left_board[v].rotation());
      const Eigen::Vector3d w = aa.angle() * aa.axis(), t = cal.T_left_board[v].translation();
      given.emplace_back(cv::Vec3d(w.x(), w.y(), w.z()), cv::Vec3d(t.x(), t.y(), t.z()));
    }
    o.rms = recomputeRms(toCv(cal), views, o.rms_corners, given);
  }
  for (int k = 0; k < 2; ++k) {
    Result& r = res[static_cast<std::size_t>(k + 1)];
    r.found_l = cvo[k].found_l;
    r.found_r = cvo[k].found_r;
    r.pairs = cvo[k].pairs;
    r.views = static_cast<int>(cvo[k].obj.size());
    if (!r.ok) continue;
    r.rms_own = cv_rms[k];
    r.baseline = cv::norm(cvc[k].T);
    r.fx = cvc[k].K1(0, 0);
    std::vector<View> views;
    for (std::size_t v = 0; v < cvo[k].obj.size(); ++v) {
      View w;
      w.obj[0] = w.obj[1] = cvo[k].obj[v];
      w.uv[0] = cvo[k].il[v];
      w.uv[1] = cvo[k].ir[v];
      views.push_back(std::move(w));
    }
    r.rms = recomputeRms(cvc[k], views, r.rms_corners);
  }
  if (in.has_truth) {
    const std::size_t n = in.left.size();
    for (std::size_t i = 0; i < 2 * n; ++i) {
      const auto& truth = i < n ? in.truth_left[i] : in.truth_right[i - n];
      std::vector<std::pair<int, Eigen::Vector2d>> d;
      for (const auto& c : ours.views[i].corners) d.emplace_back(c.index, c.uv);
      res[0].err.add(cornerError(d, truth, in.rows, in.cols, 4));
      for (int k = 0; k < 2; ++k) {
        const auto& p = i < n ? cvo[k].left[i] : cvo[k].right[i - n];
        res[static_cast<std::size_t>(k + 1)].err.add(
            cornerError(asIndexed(p), truth, in.rows, in.cols, 8));
      }
    }
  }
  printTable(in, res, runs, threads);
  if (in.has_truth) {
    const auto rig = sim::defaultRig();
    std::printf("  truth: baseline %.4f m, left fx %.2f px (equidistant + tangential lens)\n",
                rig.baseline(), rig.left.params()[0]);
  }
  std::printf("load average: %s\n", bench::loadAverageText().c_str());
  return 0;
}
