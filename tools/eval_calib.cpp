// f6d-eval-calib: the calibration pipeline against the renderer's exact geometry on the built-in
// calibration sequence (the figures of docs/calibration.md).
//
//   f6d-eval-calib [--poses N] [--scale S] [--noise G] [--blur S] [--model M] [--seed K]
//                  [--threads N]
//
// Renders the synthetic fisheye rig's calibration sequence (board centres over the whole
// image, corners beyond 85 degrees off the axis, blur, noise), detects and refines the board
// in both images of every pose, and reports: boards found among the usable views (>= 30 of the
// 64 corners visible), wrong grids (a found corner farther than max(1 px, a quarter of the
// square) from its true position under every rotation of the board: a wrong index or a stray
// point), stereo index agreement, the corner error against the truth of
// the detector, the corner-model fit and the gradient refiner, then the stereo calibration from
// the default initial values: RMS against the noise floor (the refined corners' error against
// the truth, times sqrt(1 - parameters / residuals); and the same error with each view's mean
// removed, the part a board pose absorbs), focal length, principal point and baseline errors. Exit
// codes: 0 success, 1 error, 2 bad usage.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "f6d/calib/board_views.hpp"
#include "f6d/calib/calibrate.hpp"
#include "f6d/camera/double_sphere.hpp"
#include "f6d/camera/kannala_brandt4.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "tool_args.hpp"

using namespace f6d;
using namespace f6d::sim;

namespace {

constexpr const char* kUsage = R"(usage: f6d-eval-calib [options]
Chessboard detection, corner refinement and stereo calibration scored against the renderer's
exact geometry on the synthetic fisheye rig's calibration sequence.

  --poses N     board poses (default 25)
  --scale S     rig scale, 1 = 1628x1236 (default 1)
  --noise G     image noise (grey levels, default 2)
  --blur S      Gaussian blur of the lens (px, default 0.7)
  --model M     equidistant (default, the rig's own model), kb4 or ds
  --seed K      seed of the board poses (default 7)
  --max-tilt D  largest tilt of a board against the viewing ray (degrees, default 40)
  --threads N   worker threads (default: all cores)
)";
constexpr tools::CommandLine kCli("f6d-eval-calib", kUsage);

struct Options {
  int poses = 25;
  double scale = 1.0, noise = 2.0, blur = 0.7;
  std::string model = "equidistant";
  int seed = 7;
  double max_tilt = 40.0;
  int threads = 0;
};

// Board rotation under which the detection fits the truth best, and its wrong corners.
int bestRotation(const calib::ChessboardDetection& d, const std::vector<CornerObservation>& truth,
                 int& wrong) {
  const int R = d.board.rows, C = d.board.cols;
  int best = -1;
  wrong = 1 << 30;
  for (int g = 0; g < 4; ++g) {
    if ((g & 1) && R != C) continue;
    int bad = 0;
    for (int i = 0; i < R; ++i)
      for (int j = 0; j < C; ++j) {
        const std::size_t k = static_cast<std::size_t>(i) * C + j;
        if (!d.found[k]) continue;
        int x, y;
        calib::boardRotation(g, R, C, i, j, x, y);
        bad += (truth[static_cast<std::size_t>(x) * C + y].uv - d.corners[k]).norm() >
               std::max(1.0, 0.25 * d.spacing);
      }
    if (bad < wrong) wrong = bad, best = g;
  }
  return best;
}

template <class Model>
int run(const Options& o) {
  using Clock = std::chrono::steady_clock;
  DefaultRigOptions ro;
  ro.scale = o.scale;
  const auto rig = defaultRig(ro);
  CalibrationOptions co;
  co.poses = o.poses;
  co.seed = static_cast<std::uint32_t>(o.seed);
  co.max_tilt = o.max_tilt * kPi / 180.0;
  const CalibrationSequence seq = calibrationSequence(rig, co);
  StereoPhotometric ph = defaultPhotometric();
  ph.left.noise_sigma = ph.right.noise_sigma = o.noise;
  ph.left.blur_sigma = ph.right.blur_sigma = o.blur;
  RenderOptions ren;
  ren.supersampling = 4;
  CameraRenderer<Equidistant<double>> rl(rig.left, rig.image_size, rig.T_vehicle_left, ph.left, 0,
                                         ren);
  CameraRenderer<Equidistant<double>> rr(rig.right, rig.image_size,
                                         rig.T_vehicle_left * rig.T_left_right, ph.right, 1, ren);
  const int P = static_cast<int>(seq.scenes.size());
  std::vector<Image<std::uint8_t>> images(static_cast<std::size_t>(2 * P));
  std::vector<std::vector<CornerObservation>> truth(static_cast<std::size_t>(2 * P));
  for (int p = 0; p < P; ++p) {
    const Scene& s = seq.scenes[static_cast<std::size_t>(p)];
    rl.render(s, FrameSpec{}, images[static_cast<std::size_t>(p)]);
    rr.render(s, FrameSpec{}, images[static_cast<std::size_t>(P + p)]);
    truth[static_cast<std::size_t>(p)] = rl.chessboardCorners(s, FrameSpec{});
    truth[static_cast<std::size_t>(P + p)] = rr.chessboardCorners(s, FrameSpec{});
  }
  const calib::BoardSize board{seq.board.innerRows(), seq.board.innerCols()};
  auto load = [&](int i, Image<std::uint8_t>& img) { img = images[static_cast<std::size_t>(i)]; };
  const auto t0 = Clock::now();
  auto views = calib::detectViews(2 * P, board, load, calib::Refinement::kModel);
  const double ms_model = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();

  // Detection against the truth.
  int usable = 0, found_usable = 0, found = 0, wrong_grids = 0, far_theta = 0;
  double e_det = 0, e_model = 0, e_grad = 0, e_model_centred = 0;
  int n_det = 0, n_model = 0, n_grad = 0, model_failed = 0;
  std::vector<int> rot(static_cast<std::size_t>(2 * P), -1);
  for (int i = 0; i < 2 * P; ++i) {
    const auto& t = truth[static_cast<std::size_t>(i)];
    int visible = 0;
    for (const auto& c : t) visible += c.visible;
    auto& v = views[static_cast<std::size_t>(i)];
    const bool ok = v.detection.ok();
    if (visible >= 30) {
      ++usable;
      found_usable += ok;
    }
    if (!ok) continue;
    ++found;
    int wrong = 0;
    const int g = bestRotation(v.detection, t, wrong);
    rot[static_cast<std::size_t>(i)] = g;
    if (wrong > 0) {
      ++wrong_grids;
      std::printf("wrong grid: %s view %d, %d corners off\n", i < P ? "left" : "right", i % P,
                  wrong);
      continue;
    }
    auto truthOf = [&](int k) -> const CornerObservation& {
      int x, y;
      calib::boardRotation(g, board.rows, board.cols, k / board.cols, k % board.cols, x, y);
      return t[static_cast<std::size_t>(x) * board.cols + y];
    };
    for (int k = 0; k < board.count(); ++k)
      if (v.detection.found[static_cast<std::size_t>(k)]) {
        e_det += (v.detection.corners[static_cast<std::size_t>(k)] - truthOf(k).uv).squaredNorm();
        ++n_det;
      }
    Eigen::Vector2d mean_err = Eigen::Vector2d::Zero();
    for (const auto& c : v.corners) mean_err += c.uv - truthOf(c.index).uv;
    if (!v.corners.empty()) mean_err /= static_cast<double>(v.corners.size());
    for (const auto& c : v.corners) {
      const auto& tc = truthOf(c.index);
      e_model += (c.uv - tc.uv).squaredNorm();
      e_model_centred += (c.uv - tc.uv - mean_err).squaredNorm();
      ++n_model;
      const Eigen::Vector3d& p = tc.p_cam;
      far_theta += std::atan2(std::hypot(p.x(), p.y()), p.z()) > 85.0 * kPi / 180.0;
    }
    model_failed += v.rejected;
    calib::BoardView gv = v;
    calib::refineView(images[static_cast<std::size_t>(i)].view(), calib::Refinement::kGradient, gv);
    for (const auto& c : gv.corners) {
      e_grad += (c.uv - truthOf(c.index).uv).squaredNorm();
      ++n_grad;
    }
  }
  const double rms_model = std::sqrt(e_model / std::max(1, n_model));
  std::printf(
      "rig %dx%d, %d poses (tilt up to %.0f deg), noise %.1f, blur %.2f px, model %s, "
      "%d threads\n",
      rig.image_size.width, rig.image_size.height, P, o.max_tilt, o.noise, o.blur, Model::kName,
      numThreads());
  std::printf("boards found: %d of %d usable views (%.1f %%), %d found in all, wrong grids %d\n",
              found_usable, usable, 100.0 * found_usable / std::max(1, usable), found, wrong_grids);
  std::printf("corners refined %d (%d beyond 85 deg), refinement failed %d\n", n_model, far_theta,
              model_failed);
  std::printf(
      "corner error vs truth (RMS per corner, px): detector %.4f, corner model %.4f, "
      "gradient %.4f\n",
      std::sqrt(e_det / std::max(1, n_det)), rms_model, std::sqrt(e_grad / std::max(1, n_grad)));
  const double rms_model_centred = std::sqrt(e_model_centred / std::max(1, n_model));
  std::printf(
      "corner model error with each view's mean error removed: %.4f px (the shared "
      "part moves the board pose)\n",
      rms_model_centred);

  // Stereo: aligned indices, then calibration.
  std::vector<calib::CornerList> L, R;
  int agree = 0, pairs = 0;
  for (int p = 0; p < P; ++p) {
    const auto& a = views[static_cast<std::size_t>(p)];
    calib::BoardView b = views[static_cast<std::size_t>(P + p)];
    if (!a.detection.ok() && !b.detection.ok()) continue;
    if (a.detection.ok() && b.detection.ok()) {
      int turn = 0;
      calib::alignStereoOrdering(a.detection, b.detection, turn);
      calib::alignCornerIndices(board, turn, b.corners);
      int wrong = 0;
      const int gr = bestRotation(b.detection, truth[static_cast<std::size_t>(P + p)], wrong);
      ++pairs;
      agree += gr == rot[static_cast<std::size_t>(p)];
    }
    L.push_back(a.corners);
    R.push_back(b.corners);
  }
  std::printf("stereo pairs with both boards: %d, same indices in both views: %d\n", pairs, agree);
  calib::CalibrationOptions opt;
  opt.image_size = rig.image_size;
  opt.init = calib::InitMethod::kFromBoards;
  const auto t1 = Clock::now();
  const calib::Calibration<Model> cal = calib::calibrateStereo<Model>(
      calib::Board(board.rows, board.cols, seq.board.square), L, R, opt);
  const double ms_cal = std::chrono::duration<double, std::milli>(Clock::now() - t1).count();
  const double floor = rms_model * std::sqrt(1.0 - static_cast<double>(cal.num_parameters) /
                                                       std::max(1, cal.num_residuals));
  const double floor_views = rms_model_centred;
  std::printf(
      "calibration RMS %.4f px, %d iterations, %s; noise floor %.4f px if the corner "
      "errors were independent (ratio %.3f), %.4f px without each view's shared error "
      "(ratio %.3f)\n",
      cal.rms, cal.iterations, cal.converged ? "converged" : "NOT converged", floor,
      cal.rms / floor, floor_views, cal.rms / floor_views);
  if constexpr (std::is_same_v<Model, Equidistant<double>>) {
    for (int c = 0; c < 2; ++c) {
      const auto& est = c == 0 ? cal.left : cal.right;
      const auto& tru = c == 0 ? rig.left : rig.right;
      std::printf("%s: fx %+.4f, fy %+.4f, cx %+.4f, cy %+.4f px (errors)\n", c ? "right" : "left",
                  est.params()[0] - tru.params()[0], est.params()[1] - tru.params()[1],
                  est.params()[2] - tru.params()[2], est.params()[3] - tru.params()[3]);
    }
  }
  const double b_true = rig.T_left_right.translation().norm();
  const double b_est = cal.T_left_right.translation().norm();
  const double rot_err =
      Eigen::AngleAxisd(cal.T_left_right.linear().transpose() * rig.T_left_right.linear()).angle();
  std::printf("baseline %.6f m (true %.6f): error %+.4f %%; relative rotation error %.4f deg\n",
              b_est, b_true, 100.0 * (b_est - b_true) / b_true, rot_err * 180.0 / kPi);
  std::printf("time: detection + corner model %.0f ms for %d images, calibration %.0f ms\n",
              ms_model, 2 * P, ms_cal);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") kCli.printUsage();
    if (a == "--poses")
      o.poses = kCli.toInt(a, kCli.value(a, argc, argv, i));
    else if (a == "--scale")
      o.scale = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--noise")
      o.noise = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--blur")
      o.blur = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--model")
      o.model = kCli.value(a, argc, argv, i);
    else if (a == "--seed")
      o.seed = kCli.toInt(a, kCli.value(a, argc, argv, i));
    else if (a == "--max-tilt")
      o.max_tilt = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--threads")
      o.threads = kCli.toInt(a, kCli.value(a, argc, argv, i));
    else
      kCli.usageError("unknown option '" + a + "'");
  }
  if (o.poses < 4 || o.poses > 400) kCli.usageError("--poses must be in [4, 400]");
  if (o.model != "equidistant" && o.model != "kb4" && o.model != "ds")
    kCli.usageError("--model: one of equidistant, kb4, ds");
  try {
    if (o.threads > 0) setNumThreads(o.threads);
    if (o.model == "kb4") return run<KannalaBrandt4<double>>(o);
    if (o.model == "ds") return run<DoubleSphere<double>>(o);
    return run<Equidistant<double>>(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "f6d-eval-calib: %s\n", e.what());
    return 1;
  }
}
