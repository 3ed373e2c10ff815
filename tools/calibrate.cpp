// f6d-calibrate: chessboard calibration of a fisheye stereo rig (or one camera) from images.
//
//   f6d-calibrate --left 'DIR/left*.png' --right 'DIR/right*.png' --board 9x6 --square 0.02423
//                 --model equidistant --out rig.yaml [--report report.json] [--pictures DIR]
//   f6d-calibrate --images 'DIR/*.png' --board 9x6 --square 0.025 --model kb4 --out cam.yaml
//
// Detects the board in every image (raw fisheye images, no undistortion), refines the corners
// by the corner model, calibrates with Levenberg-Marquardt (board poses eliminated by the Schur
// complement) and writes the rig file of docs/rig_file.md with its calibration block, or for
// one camera a camera file. Exit codes: 0 success, 1 error (message names the input), 2 usage.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "f6d/calib/board_views.hpp"
#include "f6d/calib/calibrate.hpp"
#include "f6d/core/atomic_file.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/io/calib_formats.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/io/rig_file.hpp"
#include "f6d/viz/colormap.hpp"
#include "f6d/viz/draw.hpp"
#include "tool_args.hpp"

using namespace f6d;

namespace {

constexpr const char* kUsage =
    R"(usage: f6d-calibrate (--left PATTERN --right PATTERN | --images PATTERN) --board CxR
                     --square S --model M --out FILE [options]
Chessboard calibration of a fisheye stereo rig (or of one camera with --images).

  --left PATTERN      left images, a glob pattern in quotes ('DIR/left*.png'), sorted by name
  --right PATTERN     right images, as many as left ones (pairs by sorted order)
  --images PATTERN    mono calibration: one camera's images
  --board CxR         inner corners, columns x rows (OpenCV's pattern size, e.g. 9x6)
  --square S          square side (m; any unit works, translations come out in it)
  --model M           equidistant (the paper's r = f theta + Heikkila-Silven), kb4 (OpenCV
                      fisheye / Kalibr pinhole-equi), ds (double sphere) or pinhole
  --out FILE          rig file (stereo, docs/rig_file.md) or camera file (mono), YAML
  --report FILE       JSON report: RMS, per-view RMS, views used and rejected, parameters with
                      standard deviations, outlier views
  --pictures DIR      residuals_{left,right}.png (residual vectors over the image, magnified,
                      as the paper's Fig. 5), coverage_left.png (corners per cell: where more
                      views are needed), uncertainty_left.png (projection uncertainty of each
                      pixel's ray from the parameter covariance)
  --refine R          model (default: corner-model fit), gradient (cornerSubPix-like), none
  --focal-px F        nominal focal length (px) for the paper's default start; default: found
                      from the boards
  --drop-outliers     drop the views flagged as outliers and solve again
  --ros DIR           also write DIR/left.yaml and DIR/right.yaml (ROS camera_info, kb4 only)
  --opencv FILE       also write OpenCV fisheye stereo YAML (kb4 only)
  --threads N         worker threads (default: all cores)
  --quiet             no progress bar
)";

constexpr tools::CommandLine kCli("f6d-calibrate", kUsage);

struct Options {
  std::string left, right, images, out, report, pictures, ros, opencv;
  int cols = 0, rows = 0;
  double square = 0.0;
  std::string model;
  calib::Refinement refine = calib::Refinement::kModel;
  double focal_px = 0.0;
  bool drop_outliers = false, quiet = false;
  int threads = 0;
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") kCli.printUsage();
    if (a == "--left") {
      o.left = kCli.value(a, argc, argv, i);
    } else if (a == "--right") {
      o.right = kCli.value(a, argc, argv, i);
    } else if (a == "--images") {
      o.images = kCli.value(a, argc, argv, i);
    } else if (a == "--board") {
      const std::string v = kCli.value(a, argc, argv, i);
      const auto x = v.find('x');
      if (x == std::string::npos)
        kCli.usageError("--board: expected CxR, e.g. 9x6, got '" + v + "'");
      o.cols = kCli.toInt(a, v.substr(0, x));
      o.rows = kCli.toInt(a, v.substr(x + 1));
      if (o.cols < 3 || o.rows < 3) kCli.usageError("--board: needs at least 3x3 inner corners");
    } else if (a == "--square") {
      o.square = kCli.toDouble(a, kCli.value(a, argc, argv, i));
      if (!(o.square > 0.0)) kCli.usageError("--square must be positive");
    } else if (a == "--model") {
      o.model = kCli.value(a, argc, argv, i);
      if (o.model != "equidistant" && o.model != "kb4" && o.model != "ds" && o.model != "pinhole")
        kCli.usageError("--model: one of equidistant, kb4, ds, pinhole; got '" + o.model + "'");
    } else if (a == "--out") {
      o.out = kCli.value(a, argc, argv, i);
    } else if (a == "--report") {
      o.report = kCli.value(a, argc, argv, i);
    } else if (a == "--pictures") {
      o.pictures = kCli.value(a, argc, argv, i);
    } else if (a == "--ros") {
      o.ros = kCli.value(a, argc, argv, i);
    } else if (a == "--opencv") {
      o.opencv = kCli.value(a, argc, argv, i);
    } else if (a == "--refine") {
      const std::string v = kCli.value(a, argc, argv, i);
      if (v == "model")
        o.refine = calib::Refinement::kModel;
      else if (v == "gradient")
        o.refine = calib::Refinement::kGradient;
      else if (v == "none")
        o.refine = calib::Refinement::kNone;
      else
        kCli.usageError("--refine: one of model, gradient, none; got '" + v + "'");
    } else if (a == "--focal-px") {
      o.focal_px = kCli.toDouble(a, kCli.value(a, argc, argv, i));
      if (!(o.focal_px > 0.0)) kCli.usageError("--focal-px must be positive");
    } else if (a == "--threads") {
      o.threads = kCli.toInt(a, kCli.value(a, argc, argv, i));
      if (o.threads < 1) kCli.usageError("--threads must be >= 1");
    } else if (a == "--drop-outliers") {
      o.drop_outliers = true;
    } else if (a == "--quiet") {
      o.quiet = true;
    } else {
      kCli.usageError("unknown option '" + a + "'");
    }
  }
  const bool stereo = !o.left.empty() || !o.right.empty();
  if (stereo && !o.images.empty()) kCli.usageError("give --left/--right or --images, not both");
  if (stereo && (o.left.empty() || o.right.empty()))
    kCli.usageError("stereo calibration needs --left and --right");
  if (!stereo && o.images.empty()) kCli.usageError("give --left and --right, or --images");
  if (o.cols == 0) kCli.usageError("--board is required");
  if (o.square == 0.0) kCli.usageError("--square is required");
  if (o.model.empty()) kCli.usageError("--model is required");
  if (o.out.empty()) kCli.usageError("--out is required");
  if (!stereo && (!o.ros.empty() || !o.opencv.empty()))
    kCli.usageError("--ros and --opencv need a stereo calibration");
  if ((!o.ros.empty() || !o.opencv.empty()) && o.model != "kb4")
    kCli.usageError("--ros and --opencv hold the kb4 model only (--model kb4)");
  return o;
}

void progressBar(const char* what, int done, int total) {
  const int width = 40;
  const int fill = total > 0 ? width * done / total : width;
  std::fprintf(stderr, "\r%s [%.*s%*s] %d/%d", what, fill,
               "========================================", width - fill, "", done, total);
  if (done >= total) std::fputc('\n', stderr);
  std::fflush(stderr);
}

void writeFileAtomically(const std::string& path, const std::string& text) {
  AtomicFileWriter w(path, false);
  w.stream() << text;
  w.commit();
}

std::string jsonString(const std::string& s) {
  std::string o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\')
      o += '\\', o += c;
    else if (static_cast<unsigned char>(c) < 0x20)
      o += ' ';
    else
      o += c;
  }
  return o + "\"";
}
std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

template <class Model>
void writeCameraFile(const std::string& path, const Model& cam, Size size, double rms, int views) {
  std::ostringstream s;
  s.precision(17);
  s << "# fisheye6d camera (f6d-calibrate, mono)\nf6d_camera: 1\nmodel: " << Model::kName
    << "\nimage_size: [" << size.width << ", " << size.height << "]\nparams: [";
  for (int k = 0; k < Model::N; ++k) s << (k ? ", " : "") << cam.params()[k];
  s << "]\nparam_names: [";
  for (int k = 0; k < Model::N; ++k) s << (k ? ", " : "") << Model::paramNames()[k];
  s << "]\ncalibration:\n  rms_px: " << rms << "\n  views: " << views << "\n";
  writeFileAtomically(path, s.str());
}

// Residual vectors magnified by `scale` over a grey background, like the paper's Fig. 5.
template <class Model>
void residualPicture(const std::string& path, const calib::Calibration<Model>& cal,
                     const std::vector<calib::CornerList>& left,
                     const std::vector<calib::CornerList>& right, int camera, double scale) {
  Image<Rgb8> pic(cal.image_size.width, cal.image_size.height, Rgb8{40, 40, 40});
  for (const auto& r : cal.residuals) {
    if (r.camera != camera) continue;
    const auto& list = camera == 0 ? left[r.view] : right[r.view];
    for (const auto& c : list) {
      if (c.index != r.corner) continue;
      viz::drawLine(pic.view(), c.uv.x(), c.uv.y(), c.uv.x() + scale * r.residual.x(),
                    c.uv.y() + scale * r.residual.y(), viz::colors::kYellow);
      viz::plot(pic.view(), static_cast<int>(std::lround(c.uv.x())),
                static_cast<int>(std::lround(c.uv.y())), viz::colors::kRed);
      break;
    }
  }
  io::writeImage(path, ImageView<const Rgb8>(pic.view()));
}

// A grid of values drawn as a colour ramp, scaled up to the image size.
void gridPicture(const std::string& path, const Image<float>& grid, Size size, float lo, float hi) {
  Image<Rgb8> pic(size.width, size.height, Rgb8{0, 0, 0});
  const double sx = static_cast<double>(grid.width()) / size.width;
  const double sy = static_cast<double>(grid.height()) / size.height;
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const float v = grid.view()(std::min(grid.width() - 1, static_cast<int>(x * sx)),
                                  std::min(grid.height() - 1, static_cast<int>(y * sy)));
      if (!std::isfinite(v)) continue;
      pic.view()(x, y) = viz::rampColor(std::clamp((v - lo) / (hi - lo), 0.0f, 1.0f));
    }
  io::writeImage(path, ImageView<const Rgb8>(pic.view()));
}

template <class Model>
int run(const Options& o) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const bool stereo = o.images.empty();
  std::vector<std::string> lefts =
      tools::globFiles(stereo ? o.left : o.images, stereo ? "--left" : "--images");
  std::vector<std::string> rights;
  if (stereo) {
    rights = tools::globFiles(o.right, "--right");
    require(rights.size() == lefts.size(), "--left matches ", lefts.size(), " images but --right ",
            rights.size(), "; pairs need equal lists");
  }
  const calib::BoardSize board{o.rows, o.cols};
  // Image size from the first image; every image must have it.
  const Size size = io::readGray8(lefts[0]).size();
  const int n_images = static_cast<int>(lefts.size() + rights.size());
  auto load = [&](int i, Image<std::uint8_t>& img) {
    const std::string& f = i < static_cast<int>(lefts.size()) ? lefts[static_cast<std::size_t>(i)]
                                                              : rights[i - lefts.size()];
    img = io::readGray8(f);
    require(img.size() == size, "'", f, "' is ", img.width(), "x", img.height(),
            ", the first image ", size.width, "x", size.height);
  };
  std::function<void(int)> progress;
  if (!o.quiet) progress = [&](int d) { progressBar("boards", d, n_images); };
  const auto views = calib::detectViews(n_images, board, load, o.refine, {}, progress);
  const auto t_detect = Clock::now();
  std::vector<calib::CornerList> L, R;
  std::vector<int> view_of;  // calibration view -> image pair index
  int found_l = 0, found_r = 0;
  for (std::size_t v = 0; v < lefts.size(); ++v) {
    const auto& a = views[v];
    found_l += a.detection.ok();
    if (!stereo) {
      if (a.corners.size() < 6) continue;
      L.push_back(a.corners);
      view_of.push_back(static_cast<int>(v));
      continue;
    }
    calib::BoardView b = views[lefts.size() + v];
    found_r += b.detection.ok();
    if (!a.detection.ok() && !b.detection.ok()) continue;
    int turn = 0;
    if (a.detection.ok() && b.detection.ok() &&
        !calib::alignStereoOrdering(a.detection, b.detection, turn))
      continue;
    // Carry the aligned indices over to the refined list of the right view.
    calib::alignCornerIndices(board, turn, b.corners);
    if (a.corners.size() + b.corners.size() < 6) continue;
    L.push_back(a.corners);
    R.push_back(b.corners);
    view_of.push_back(static_cast<int>(v));
  }
  (void)found_r;
  if (L.empty())
    throw InvalidArgument("no " + std::to_string(o.cols) + "x" + std::to_string(o.rows) +
                          " board (inner corners, columns x rows) found in any image");
  const calib::Board cb(o.rows, o.cols, o.square);
  calib::CalibrationOptions co;
  co.image_size = size;
  if (o.focal_px > 0) {
    co.init = calib::InitMethod::kNominal;
    co.nominal_focal_px = o.focal_px;
  } else {
    co.init = calib::InitMethod::kFromBoards;
  }
  co.drop_outliers = o.drop_outliers;
  const calib::Calibration<Model> cal =
      stereo ? calib::calibrateStereo<Model>(cb, L, R, co) : calib::calibrateMono<Model>(cb, L, co);
  const auto t_cal = Clock::now();
  const double ms_detect = std::chrono::duration<double, std::milli>(t_detect - t0).count();
  const double ms_cal = std::chrono::duration<double, std::milli>(t_cal - t_detect).count();

  std::printf("images %d, boards found: left %d of %zu", n_images, found_l, lefts.size());
  if (stereo) std::printf(", right %d of %zu", found_r, rights.size());
  std::printf("; views used %zu\n", L.size() - cal.dropped_views.size());
  std::printf("RMS %.4f px", cal.rms);
  if (stereo) std::printf(" (left %.4f, right %.4f)", cal.camera_rms[0], cal.camera_rms[1]);
  std::printf(", %d iterations, %s\n", cal.iterations,
              cal.converged ? "converged" : "NOT converged");
  for (std::size_t k = 0; k < cal.names.size(); ++k)
    std::printf("  %-18s %.6g +- %.3g\n", cal.names[k].c_str(),
                cal.values[static_cast<Eigen::Index>(k)],
                cal.sd.size() ? cal.sd[static_cast<Eigen::Index>(k)] : NAN);
  for (int v : cal.outlier_views)
    std::printf(
        "outlier view: %s (RMS %.3f px)%s\n",
        lefts[static_cast<std::size_t>(view_of[static_cast<std::size_t>(v)])].c_str(),
        cal.view_rms_both[static_cast<std::size_t>(v)],
        std::find(cal.dropped_views.begin(), cal.dropped_views.end(), v) != cal.dropped_views.end()
            ? ", dropped"
            : "");
  std::printf("time: detection and refinement %.0f ms, calibration %.0f ms, %d threads\n",
              ms_detect, ms_cal, numThreads());

  // Cross-validation: the even and the odd views calibrated apart, their projections of the
  // same rays compared with the difference the covariance predicts.
  const int step = std::max(8, size.width / 64);
  bool have_cv = false;
  std::array<double, 2> cv_diff{NAN, NAN}, cv_pred{NAN, NAN};
  if ((!o.report.empty() || !o.pictures.empty()) && L.size() >= 8) {
    const auto cv =
        calib::crossValidate<Model>(cb, L, stereo ? R : std::vector<calib::CornerList>{}, co, step);
    cv_diff = cv.rms_difference;
    cv_pred = cv.rms_predicted;
    have_cv = true;
    std::printf(
        "cross-validation (even / odd views): projection difference RMS %.3f px, "
        "predicted by the covariance %.3f px (left)",
        cv_diff[0], cv_pred[0]);
    if (stereo) std::printf("; %.3f vs %.3f px (right)", cv_diff[1], cv_pred[1]);
    std::printf("\n");
  }

  // Outputs.
  io::RigMetadata meta;
  meta.units = "m";
  meta.rms_px = cal.rms;
  meta.views = static_cast<int>(L.size() - cal.dropped_views.size());
  meta.source = "f6d-calibrate, model " + o.model + ", " + std::to_string(meta.views) + " views";
  if (stereo) {
    const StereoRig<Model> rig = cal.rig();
    io::writeRig(o.out, rig, meta);
    if constexpr (std::is_same_v<Model, KannalaBrandt4<double>>) {
      if (!o.ros.empty()) {
        std::filesystem::create_directories(o.ros);
        io::writeRosCameraInfoPair(o.ros + "/left.yaml", o.ros + "/right.yaml", rig);
      }
      if (!o.opencv.empty()) io::writeOpenCvFisheyeStereo(o.opencv, rig);
    }
  } else {
    writeCameraFile(o.out, cal.left, size, cal.rms, meta.views);
  }
  std::printf("wrote %s\n", o.out.c_str());
  if (!o.report.empty()) {
    std::ostringstream j;
    j << "{\n  \"model\": " << jsonString(o.model)
      << ",\n  \"stereo\": " << (stereo ? "true" : "false") << ",\n  \"image_size\": ["
      << size.width << ", " << size.height << "],\n  \"rms_px\": " << num(cal.rms)
      << ",\n  \"camera_rms_px\": [" << num(cal.camera_rms[0]) << ", " << num(cal.camera_rms[1])
      << "],\n  \"converged\": " << (cal.converged ? "true" : "false")
      << ",\n  \"iterations\": " << cal.iterations << ",\n  \"parameters\": [";
    for (std::size_t k = 0; k < cal.names.size(); ++k)
      j << (k ? "," : "") << "\n    {\"name\": " << jsonString(cal.names[k])
        << ", \"value\": " << num(cal.values[static_cast<Eigen::Index>(k)])
        << ", \"sd\": " << num(cal.sd.size() ? cal.sd[static_cast<Eigen::Index>(k)] : NAN) << "}";
    j << "\n  ],\n  \"views\": [";
    for (std::size_t v = 0; v < L.size(); ++v) {
      const int img = view_of[v];
      const bool dropped = std::find(cal.dropped_views.begin(), cal.dropped_views.end(),
                                     static_cast<int>(v)) != cal.dropped_views.end();
      const bool outlier = std::find(cal.outlier_views.begin(), cal.outlier_views.end(),
                                     static_cast<int>(v)) != cal.outlier_views.end();
      j << (v ? "," : "")
        << "\n    {\"left\": " << jsonString(lefts[static_cast<std::size_t>(img)]);
      if (stereo) j << ", \"right\": " << jsonString(rights[static_cast<std::size_t>(img)]);
      j << ", \"corners\": [" << L[v].size();
      if (stereo) j << ", " << R[v].size();
      j << "], \"rms_px\": " << num(cal.view_rms_both[v])
        << ", \"outlier\": " << (outlier ? "true" : "false")
        << ", \"used\": " << (dropped ? "false" : "true") << "}";
    }
    j << "\n  ],\n  \"rejected_images\": [";
    bool first = true;
    for (std::size_t v = 0; v < lefts.size(); ++v) {
      if (std::find(view_of.begin(), view_of.end(), static_cast<int>(v)) != view_of.end()) continue;
      j << (first ? "" : ",") << "\n    {\"left\": " << jsonString(lefts[v]);
      if (stereo) j << ", \"right\": " << jsonString(rights[v]);
      j << ", \"reason\": "
        << jsonString(views[v].detection.ok() ? "too few corners" : views[v].detection.reason)
        << "}";
      first = false;
    }
    j << "\n  ],\n  \"cross_validation\": ";
    if (have_cv)
      j << "{\"difference_rms_px\": [" << num(cv_diff[0]) << ", " << num(cv_diff[1])
        << "], \"predicted_rms_px\": [" << num(cv_pred[0]) << ", " << num(cv_pred[1]) << "]}";
    else
      j << "null";
    j << ",\n  \"time_ms\": {\"detection\": " << num(ms_detect)
      << ", \"calibration\": " << num(ms_cal) << "}\n}\n";
    writeFileAtomically(o.report, j.str());
    std::printf("wrote %s\n", o.report.c_str());
  }
  if (!o.pictures.empty()) {
    std::filesystem::create_directories(o.pictures);
    // Residuals magnified so that the RMS residual spans 1 % of the image width.
    const double scale = std::round(0.01 * size.width / std::max(cal.rms, 1e-4));
    residualPicture(o.pictures + "/residuals_left.png", cal, L, R, 0, scale);
    if (stereo) residualPicture(o.pictures + "/residuals_right.png", cal, L, R, 1, scale);
    gridPicture(o.pictures + "/coverage_left.png", calib::coverage(L, size, step), size, 0.0f,
                8.0f);
    const Image<float> u = calib::projectionUncertainty(cal, 0, step);
    gridPicture(o.pictures + "/uncertainty_left.png", u, size, 0.0f, 0.5f);
    std::printf(
        "wrote %s/{residuals,coverage,uncertainty}_left.png (residuals x%.0f, coverage 0..8 "
        "corners per cell, uncertainty 0..0.5 px)\n",
        o.pictures.c_str(), scale);
  }
  return cal.converged ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  try {
    if (o.threads > 0) setNumThreads(o.threads);
    if (o.model == "equidistant") return run<Equidistant<double>>(o);
    if (o.model == "kb4") return run<KannalaBrandt4<double>>(o);
    if (o.model == "ds") return run<DoubleSphere<double>>(o);
    return run<Pinhole<double>>(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "f6d-calibrate: %s\n", e.what());
    return 1;
  }
}
