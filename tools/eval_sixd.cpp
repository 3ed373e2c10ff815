// f6d-eval-sixd: 6D Vision against the renderer's exact ground truth on the built-in
// intersection sequences (the figures of docs/vision.md).
//
//   f6d-eval-sixd [--scenario crossing|pedestrians|cyclist|static] [--frames N] [--fps F]
//                 [--start T] [--scale S] [--features N] [--measurement cylindrical|
//                 virtual-pinhole|both] [--odometry] [--threads N] [--out DIR] [--quiet]
//
// Per run: the frame in which each moving object first shows >= 400 pixels in the rectified
// left image and the frame of its first detection; its velocity direction and speed errors
// 10 frames later; phantom objects (estimates with no moving object within 3 m) over the
// sequence; per-feature velocity errors of static features (>= 10 updates, <= 25 m) and of
// the moving objects' features (lateral, >= 4 updates); the mean NEES of features with >= 10
// updates against the 95 % band; velocity error and NEES by azimuth (0, 45, 70 degrees);
// ego-motion errors per frame; the median time of every stage (warm frames).
// Exit codes: 0 success, 1 error, 2 bad usage.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/eval/sixd_eval.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/sim/sequence.hpp"
#include "f6d/vision/six_d_vision.hpp"
#include "f6d/viz/draw.hpp"
#include "f6d/viz/motion.hpp"
#include "tool_args.hpp"

using namespace f6d;

namespace {

const char* kUsage = R"(usage: f6d-eval-sixd [options]
6D Vision on a rendered intersection sequence, scored against the exact ground truth.

  --scenario S     crossing (default: the paper's Fig. 13 car from behind a wall), pedestrians
                   (crossing at 1.5 m/s, Fig. 15), cyclist, static (nothing moves; the ego
                   vehicle drives and turns: every object found is a phantom)
  --frames N       frames (default 25)
  --fps F          frame rate (default 25)
  --start T        time of the first frame (s; default: scenario's)
  --scale S        rig scale, 1 = 1628x1236 fisheye, 1628x400 rectified (default 1)
  --features N     feature budget (default 5000)
  --measurement M  cylindrical (default), virtual-pinhole, or both (one after the other)
  --odometry       give the pipeline the true speed and yaw rate of every frame
  --yaw-rate W     ego yaw rate of the static scenario (rad/s, default 0.36)
  --threads N      threads (default: all cores)
  --out DIR        write a picture per frame (arrows, objects) and a bird's-eye view
  --max-residual R KLT residual limit (mean |grey difference|; default: the library's)
  --fb F           KLT forward-backward limit (px; default: the library's)
  --quality Q      Shi-Tomasi quality (default: the library's)
  --stationary-nis N  SixDOptions::stationary_nis (default: the library's, off)
  --min-object-height H  SixDOptions::min_object_height (m; default: the library's)
  --min-top-height H  ClusterParams::min_top_height (m; default: the library's)
  --no-road-hypothesis  per-point disparities without the road check
  --dense          features' disparities from a dense census 9x7 SGM-8 (cylindrical model)
  --quiet          no per-frame lines
  --explain        per phantom object, the features near it (within 2 m, faster than 1 m/s):
                   pixel, disparity, updates, chosen filter, velocity, estimated and true
                   range, the object the pixel truly sees
)";

const tools::CommandLine kCli("f6d-eval-sixd", kUsage);

struct Options {
  std::string scenario = "crossing";
  int frames = 25;
  double fps = 25;
  double start = std::numeric_limits<double>::quiet_NaN();
  double scale = 1.0;
  int features = 5000;
  std::string measurement = "cylindrical";
  bool odometry = false;
  double yaw_rate = 0.36;
  int threads = 0;
  std::string out;
  bool quiet = false;
  bool explain = false;
  double max_residual = -1, fb = -1, quality = -1, stationary_nis = -1;
  double min_object_height = std::numeric_limits<double>::quiet_NaN();
  double min_top_height = std::numeric_limits<double>::quiet_NaN();
  bool road_hypothesis = true;
  bool dense = false;
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") kCli.printUsage();
    if (a == "--scenario")
      o.scenario = kCli.value(a, argc, argv, i);
    else if (a == "--frames")
      o.frames = kCli.toInt(a, kCli.value(a, argc, argv, i));
    else if (a == "--fps")
      o.fps = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--start")
      o.start = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--scale")
      o.scale = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--features")
      o.features = kCli.toInt(a, kCli.value(a, argc, argv, i));
    else if (a == "--measurement")
      o.measurement = kCli.value(a, argc, argv, i);
    else if (a == "--odometry")
      o.odometry = true;
    else if (a == "--yaw-rate")
      o.yaw_rate = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--threads")
      o.threads = kCli.toInt(a, kCli.value(a, argc, argv, i));
    else if (a == "--out")
      o.out = kCli.value(a, argc, argv, i);
    else if (a == "--quiet")
      o.quiet = true;
    else if (a == "--explain")
      o.explain = true;
    else if (a == "--max-residual")
      o.max_residual = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--fb")
      o.fb = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--quality")
      o.quality = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--min-top-height")
      o.min_top_height = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--dense")
      o.dense = true;
    else if (a == "--no-road-hypothesis")
      o.road_hypothesis = false;
    else if (a == "--min-object-height")
      o.min_object_height = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--stationary-nis")
      o.stationary_nis = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else
      kCli.usageError("unknown option '" + a + "'");
  }
  if (o.scenario != "crossing" && o.scenario != "pedestrians" && o.scenario != "cyclist" &&
      o.scenario != "static")
    kCli.usageError("--scenario must be crossing, pedestrians, cyclist or static");
  if (o.frames < 2) kCli.usageError("--frames must be >= 2");
  if (!(o.fps > 0)) kCli.usageError("--fps must be positive");
  if (!(o.scale > 0 && o.scale <= 2)) kCli.usageError("--scale must be in (0, 2]");
  if (o.features < 16 || o.features > 10000) kCli.usageError("--features must be in [16, 10000]");
  if (o.measurement != "cylindrical" && o.measurement != "virtual-pinhole" &&
      o.measurement != "both")
    kCli.usageError("--measurement must be cylindrical, virtual-pinhole or both");
  return o;
}

struct Scenario {
  sim::IntersectionScene is;
  double start = 0;
};

Scenario makeScenario(const Options& o) {
  sim::IntersectionOptions io;
  Scenario s;
  if (o.scenario == "crossing") {
    s.start = 0.7;
  } else if (o.scenario == "pedestrians") {
    io.crossing_pedestrians = true;
    s.start = io.crossing_time - 1.0;
  } else if (o.scenario == "cyclist") {
    io.cyclist = true;
    io.cyclist_across = true;
    s.start = 0.5;
  } else {
    io.moving_objects = false;
    io.ego_deceleration = 0.0;
    io.ego_yaw_rate = o.yaw_rate;
    s.start = 0.0;
  }
  s.is = sim::intersectionScene(io);
  if (std::isfinite(o.start)) s.start = o.start;
  return s;
}

double median(std::vector<double> v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

/// --explain: the features near each phantom object of frame k (within 2 m of its centre,
/// faster than 1 m/s, >= 2 updates), with the true range and object at their pixels.
void explainPhantoms(int k, const SixDFrame& out, const std::vector<eval::ObjectMatch>& matches,
                     const sim::GroundTruth& gt, const Eigen::Isometry3d& T_vehicle_rect) {
  for (std::size_t i = 0; i < matches.size(); ++i) {
    if (matches[i].truth_index >= 0) continue;
    const auto& ob = out.objects[i];
    std::printf("  frame %d: phantom %u at (%.1f, %.1f, %.1f) m\n", k, ob.id, ob.position.x(),
                ob.position.y(), ob.position.z());
    for (const auto& f : out.features) {
      const Eigen::Vector3f pos = f.state.head<3>(), vel = f.state.tail<3>();
      if (f.updates < 2 || (pos - ob.position).norm() > 2.f || vel.norm() < 1.f) continue;
      const int x = int(std::lround(f.pixel.x())), y = int(std::lround(f.pixel.y()));
      if (x < 0 || y < 0 || x >= gt.range.width() || y >= gt.range.height()) continue;
      const double est_range = (T_vehicle_rect.inverse() * pos.cast<double>()).norm();
      std::printf(
          "    feature %u at (%.1f, %.1f) px, d %.2f px, %d updates, filter %d, velocity (%.1f, "
          "%.1f, %.1f) m/s, range %.2f m (true %.2f m, object %d)\n",
          f.id, f.pixel.x(), f.pixel.y(), f.disparity, f.updates, f.filter, vel.x(), vel.y(),
          vel.z(), est_range, gt.range(x, y), int(gt.object_id(x, y)));
    }
  }
}

/// Rotation angle (deg) and translation (m) between two motions.
void motionError(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double& rot_deg,
                 double& trans_m) {
  const Eigen::Isometry3d d = a.inverse() * b;
  rot_deg = Eigen::AngleAxisd(d.linear()).angle() * 180.0 / 3.14159265358979;
  trans_m = d.translation().norm();
}

template <class M>
struct VisionConfig {
  using Camera = Equidistant<double>;
  using Virtual = Cylindrical<double>;
  using Measurement = M;
  static constexpr int kBankSize = 3;
};

/// --dense: the features' disparities read from a census 9x7 SGM-8 disparity image.
struct DenseVisionConfig : VisionConfig<filter::CylindricalMeasurement<float>> {
  using DenseStereo = presets::CensusSgm8;
};

template <class Config>
int run(const Options& o, const char* name) {
  using Vision = SixDVision<Config>;
  const Scenario sc = makeScenario(o);
  sim::DefaultRigOptions ro;
  ro.scale = o.scale;
  const auto rig = sim::defaultRig(ro);
  typename Vision::Params params;
  params.detector.max_features = o.features;
  if (o.max_residual >= 0) params.klt.max_residual = float(o.max_residual);
  if (o.fb >= 0) params.klt.fb_threshold = float(o.fb);
  if (o.quality >= 0) params.detector.quality = float(o.quality);
  if (o.stationary_nis >= 0) params.options.stationary_nis = float(o.stationary_nis);
  if (std::isfinite(o.min_object_height))
    params.options.min_object_height = float(o.min_object_height);
  if (std::isfinite(o.min_top_height)) params.objects.min_top_height = float(o.min_top_height);
  params.options.road_hypothesis = o.road_hypothesis;
  params.rectification.size =
      Size{int(std::lround(1628 * o.scale)), int(std::lround(400 * o.scale))};
  Vision vision(rig, params);

  sim::SequenceOptions so;
  so.frame_rate = o.fps;
  so.start_time = sc.start;
  so.rectification = params.rectification;
  sim::SequenceRenderer<Equidistant<double>> seq(sc.is.scene, rig, so);
  sim::SequenceFrame frame;
  SixDFrame out;
  eval::DetectionLatency latency(400);
  std::vector<eval::FeatureEstimate> est;
  std::vector<eval::FeatureScore> scores;
  std::vector<eval::ObjectEstimate> oest;
  std::vector<eval::ObjectMatch> matches;
  // Accumulated figures.
  std::vector<eval::FeatureScore> static10, moving4, nees10;
  std::vector<double> ego_rot, ego_trans;
  std::vector<double> disp_err[2];  // |d - d_true| of measured features: inside, at depth edges
  const auto geo = vision.rectification().geometry();
  int phantoms = 0, phantom_frames = 0;
  std::vector<std::vector<double>> t_stage(9);
  double render_s = 0;
  // Object errors 10 frames after the first detection.
  std::vector<std::pair<sim::ObjectId, eval::ObjectMatch>> late_results;

  if (!o.out.empty()) std::filesystem::create_directories(o.out);
  std::printf(
      "f6d-eval-sixd: scenario %s, measurement %s, %d frames at %.1f Hz from t = %.2f s, "
      "%dx%d rectified, %d features, %d threads%s\n",
      o.scenario.c_str(), name, o.frames, o.fps, sc.start, vision.size().width,
      vision.size().height, o.features, numThreads(), o.odometry ? ", odometry given" : "");
  for (int k = 0; k < o.frames; ++k) {
    const auto r0 = std::chrono::steady_clock::now();
    seq.render(k, frame);
    render_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();
    Odometry odo{frame.truth.speed, frame.truth.yaw_rate};
    vision.process(frame.stereo.left, frame.stereo.right, frame.truth.time,
                   o.odometry ? &odo : nullptr, out);
    if (k > 0) {
      const SixDTimings& t = out.timings;
      const double v[9] = {t.remap_ms,   t.track_ms,  t.disparity_ms, t.ego_ms,  t.filter_ms,
                           t.objects_ms, t.detect_ms, t.dense_ms,     t.total_ms};
      for (int q = 0; q < 9; ++q) t_stage[std::size_t(q)].push_back(v[q]);
      double er, et;
      motionError(out.ego.T_curr_prev, frame.truth.T_curr_prev, er, et);
      ego_rot.push_back(er);
      ego_trans.push_back(et);
    }
    // Features.
    eval::toFeatureEstimates(out.features, est);
    scores.resize(est.size());
    eval::scoreFeatures(frame.rectified_gt, seq.T_vehicle_rect(), est.data(), int(est.size()),
                        scores.data());
    for (const auto& s : scores) {
      if (!s.valid) continue;
      if (!s.moving && s.updates >= 10 && s.range <= 25.f) static10.push_back(s);
      if (s.moving && s.updates >= 4) moving4.push_back(s);
      if (s.updates >= 10) nees10.push_back(s);
    }
    // Per-feature disparities against the truth at their pixels (depth edge: the true range
    // varies by more than 10 % inside the 9x9 window around the pixel).
    for (const auto& f : out.features) {
      if (!f.measured) continue;
      const auto& gt = frame.rectified_gt;
      const int x = int(std::lround(f.pixel.x())), y = int(std::lround(f.pixel.y()));
      if (x < 4 || y < 4 || x + 4 >= gt.range.width() || y + 4 >= gt.range.height()) continue;
      Eigen::Vector3d ray, uvd;
      const double r = gt.range(x, y);
      if (!(r > 0 && r < 1000) ||
          !geo.triangulate(Eigen::Vector3d(f.pixel.x(), f.pixel.y(), 1), ray))
        continue;
      if (!geo.measure(ray.normalized() * r, uvd)) continue;
      double rmin = r, rmax = r;
      for (int dy = -4; dy <= 4; ++dy)
        for (int dx = -4; dx <= 4; ++dx) {
          rmin = std::min(rmin, double(gt.range(x + dx, y + dy)));
          rmax = std::max(rmax, double(gt.range(x + dx, y + dy)));
        }
      disp_err[rmax > 1.1 * rmin ? 1 : 0].push_back(std::abs(double(f.disparity) - uvd.z()));
    }
    // Objects.
    eval::toObjectEstimates(out.objects, oest);
    matches.resize(oest.size());
    eval::scoreObjects(frame.truth, oest.data(), int(oest.size()), matches.data());
    latency.add(frame.truth, matches.data(), int(matches.size()));
    int ph = 0;
    for (const auto& m : matches) ph += m.truth_index < 0;
    if (o.explain) explainPhantoms(k, out, matches, frame.rectified_gt, seq.T_vehicle_rect());
    phantoms += ph;
    phantom_frames += ph > 0;
    for (const auto& ob : frame.truth.objects) {
      if (!ob.moving) continue;
      const int det = latency.firstDetected(ob.id);
      if (det >= 0 && k == det + 10) {
        for (std::size_t i = 0; i < matches.size(); ++i) {
          if (matches[i].truth_index >= 0 &&
              frame.truth.objects[std::size_t(matches[i].truth_index)].id == ob.id) {
            late_results.emplace_back(ob.id, matches[i]);
            break;
          }
        }
      }
    }
    if (!o.quiet) {
      std::printf("  frame %3d t=%.3f: %zu features, %zu objects (%d phantom), %.1f ms", k,
                  frame.truth.time, out.features.size(), out.objects.size(), ph,
                  out.timings.total_ms);
      for (const auto& ob : frame.truth.objects)
        if (ob.moving && ob.visible_pixels > 0)
          std::printf(", %s %d px", ob.name.c_str(), ob.visible_pixels);
      std::printf("\n");
      for (std::size_t i = 0; i < matches.size(); ++i) {
        const auto& ob = out.objects[i];
        std::printf(
            "    object %u: %d vectors at (%.1f, %.1f, %.1f) m, velocity (%.1f, %.1f, %.1f) "
            "m/s: %s\n",
            ob.id, ob.vectors, ob.position.x(), ob.position.y(), ob.position.z(), ob.velocity.x(),
            ob.velocity.y(), ob.velocity.z(),
            matches[i].truth_index < 0
                ? "phantom"
                : frame.truth.objects[std::size_t(matches[i].truth_index)].name.c_str());
      }
    }
    if (!o.out.empty()) {
      Image<Rgb8> pic = viz::greyToRgb(out.left.view());
      viz::drawMotionArrows(pic.view(), vision.measurement(), out.features);
      viz::drawObjectRings(pic.view(), vision.measurement(), out.objects);
      char buf[64];
      std::snprintf(buf, sizeof buf, "%s_%03d.png", name, k);
      io::writeImage((std::filesystem::path(o.out) / buf).string(), pic.view());
    }
  }

  // Report.
  std::printf("f6d-eval-sixd: results (%s, %s)\n", o.scenario.c_str(), name);
  const sim::FrameTruth& last = frame.truth;
  for (const auto& ob : last.objects) {
    if (!ob.moving) continue;
    const int fv = latency.firstVisible(ob.id), fd = latency.firstDetected(ob.id);
    std::printf(
        "  object '%s': first >= 400 px in frame %d, first detected in frame %d "
        "(latency %d frames)\n",
        ob.name.c_str(), fv, fd, latency.latencyFrames(ob.id));
  }
  for (const auto& lr : late_results) {
    const sim::ObjectTruth* t = last.find(lr.first);
    std::printf(
        "  object '%s' 10 frames after detection: direction error %.1f deg, speed error "
        "%.2f m/s, centre error %.2f m\n",
        t ? t->name.c_str() : "?", lr.second.direction_error_deg, lr.second.speed_error,
        lr.second.center_error);
  }
  std::printf("  phantom objects: %d estimates in %d of %d frames\n", phantoms, phantom_frames,
              o.frames);
  const auto summary = [](std::vector<eval::FeatureScore>& v, const char* what) {
    eval::FeatureSummary s = eval::summarizeFeatures(v.data(), int(v.size()));
    std::printf(
        "  %s: %ld samples, velocity error median %.3f m/s (p90 %.3f), lateral median "
        "%.3f m/s, position error median %.3f m, NEES mean %.2f\n",
        what, s.used, s.velocity.median, s.velocity.p90, s.lateral_velocity.median,
        s.position.median, s.nees.mean);
    return s;
  };
  summary(static10, "static features (>= 10 updates, <= 25 m)");
  summary(moving4, "moving objects' features (>= 4 updates)");
  const eval::FeatureSummary sn = summary(nees10, "all features (>= 10 updates)");
  if (sn.nees.count > 0) {
    const auto band = eval::neesBand(6, sn.nees.count, 0.95);
    std::printf(
        "  mean NEES %.2f (median %.2f; chi2(6) median 5.35), 95 %% band for %ld samples of "
        "chi2(6): [%.2f, %.2f]\n",
        sn.nees.mean, sn.nees.median, sn.nees.count, band.lo, band.hi);
  }
  for (int e = 0; e < 2; ++e) {
    std::vector<double>& v = disp_err[e];
    if (v.empty()) continue;
    long n1 = 0, n3 = 0;
    for (const double x : v) {
      n1 += x > 1.0;
      n3 += x > 3.0;
    }
    std::printf(
        "  per-feature disparity against truth (%s): %zu samples, |error| median %.3f px, "
        "> 1 px %.1f %%, > 3 px %.1f %%\n",
        e == 0 ? "away from depth edges" : "at depth edges", v.size(), median(v),
        100.0 * double(n1) / double(v.size()), 100.0 * double(n3) / double(v.size()));
  }
  // By azimuth of the static features.
  const double bins[3][2] = {{0, 15}, {35, 55}, {60, 80}};
  const char* bin_names[3] = {"0", "45", "70"};
  for (int b = 0; b < 3; ++b) {
    std::vector<eval::FeatureScore> sel;
    for (const auto& s : nees10)
      if (!s.moving && s.azimuth_deg >= bins[b][0] && s.azimuth_deg < bins[b][1]) sel.push_back(s);
    eval::FeatureSummary s = eval::summarizeFeatures(sel.data(), int(sel.size()));
    std::printf(
        "  azimuth ~%s deg: %ld static features (>= 10 updates), velocity error median "
        "%.3f m/s, NEES mean %.2f\n",
        bin_names[b], s.used, s.velocity.median, s.nees.mean);
  }
  std::printf(
      "  ego-motion error per frame: rotation median %.4f deg (max %.4f), translation "
      "median %.4f m (max %.4f)\n",
      median(ego_rot), ego_rot.empty() ? 0.0 : *std::max_element(ego_rot.begin(), ego_rot.end()),
      median(ego_trans),
      ego_trans.empty() ? 0.0 : *std::max_element(ego_trans.begin(), ego_trans.end()));
  const char* stage_names[9] = {"remap",   "track",  "disparity", "ego",  "filter",
                                "objects", "detect", "dense",     "total"};
  std::printf("  median per warm frame (ms):");
  for (int q = 0; q < 9; ++q)
    std::printf(" %s %.2f", stage_names[q], median(t_stage[std::size_t(q)]));
  std::printf("\n  rendering took %.1f s\n", render_s);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  try {
    if (o.threads > 0) setNumThreads(o.threads);
    int rc = 0;
    if (o.dense) return run<DenseVisionConfig>(o, "cylindrical, dense census SGM-8");
    if (o.measurement == "cylindrical" || o.measurement == "both")
      rc |= run<VisionConfig<filter::CylindricalMeasurement<float>>>(o, "cylindrical");
    if (o.measurement == "virtual-pinhole" || o.measurement == "both")
      rc |= run<VisionConfig<filter::VirtualPinholeMeasurement<float>>>(o, "virtual-pinhole");
    return rc;
  } catch (const Error& e) {
    std::fprintf(stderr, "f6d-eval-sixd: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "f6d-eval-sixd: unexpected error: %s\n", e.what());
    return 1;
  }
}
