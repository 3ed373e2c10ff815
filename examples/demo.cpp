// f6d-demo: fisheye6d on the simulated intersection of the paper's Fig. 13.
//
// Stages:
//   1. scene    - the intersection scene and the paper's default fisheye rig (f = 500 px,
//                 b = 0.5 m, 1628 x 1236)
//   2. render   - the stereo pair at the requested time with its ground truth, and the exact
//                 rectified ground truth (the scene rendered through the virtual cylindrical rig)
//   3. rectify  - cylindrical (paper Eq. 3, Fig. 8) and, for comparison, planar (Fig. 6)
//                 rectification tables, 1628 x 400 over 150 x 25 degrees
//   4. stereo   - StereoPipeline<Config> three times: SGM (global, Section 5.2), the same SGM
//                 matching relative to the road plane fitted to the frame, which it favours
//                 where the image does not tell (presets::CylindricalRoadSgm: RoadAligned
//                 with a DisparityPriorCost; census rows at the lens's resolution,
//                 CensusParams::lens_step) and hierarchical ZSSD
//                 (local, Section 5.1), each remap -> disparity -> lens mask -> 3D points with
//                 covariances; the time of every stage
//   5. accuracy - against the ground truth: bad-1 (unmatched pixels count as errors), density,
//                 mean |disparity error|, relative depth error at 25-35 m in the central 60
//                 degrees with the 0.5 px noise model's prediction
//   6. write    - left.png, right.png, depth_gt.png (coloured ground-truth range of the left
//                 fisheye camera; red near, blue far, grey sky), depth_gt.pfm (range in metres,
//                 +inf sky); rectified_cylindrical.png and rectified_planar.png (left over right
//                 with epipolar lines), disparity_sgm.png, disparity_road.png (SGM relative to
//                 the road) and disparity_zssd.png (paper Figs. 9
//                 and 10: unmatched dark green, nearer brighter), disparity_sgm.pfm (pixels,
//                 +inf unmatched), depth_sgm.png (coloured range of the SGM points) and
//                 cloud_sgm.ply (the SGM points in the vehicle frame with grey values and their
//                 depth standard deviation sigma_z); rig.yaml (the rig as a rig file, for
//                 f6d-stereo --rig)
//
//   7. 6d       - 6D Vision (f6d::SixDVision) over --frames frames at 25 Hz from 0.6 s before
//                 --time (the crossing car still hidden behind the wall): features, KLT with
//                 prediction, disparities, ego-motion, a bank of 6D Kalman filters per feature,
//                 moving objects; the frame in which the crossing car shows itself and the one in
//                 which it is detected, phantom estimates, the time per stage; sixd.png (arrows to
//                 each feature's position in 0.5 s, red near, green far; objects ringed, as the
//                 paper's Fig. 13) and sixd_birdseye.png (top view of features, objects and the ego
//                 path)
//
// Usage: f6d-demo [--out DIR] [--time T] [--scale S] [--supersampling N] [--threads N]
//                 [--frames N] [--docs DIR]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/io/cloud_ply.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/io/ply.hpp"
#if F6D_HAVE_YAML
#include "f6d/io/rig_file.hpp"
#endif
#include "f6d/eval/sixd_eval.hpp"
#include "f6d/eval/synthetic_eval.hpp"
#include "f6d/pipeline/presets.hpp"
#include "f6d/pipeline/stereo_pipeline.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/sim/sequence.hpp"
#include "f6d/vision/six_d_vision.hpp"
#include "f6d/viz/colormap.hpp"
#include "f6d/viz/disparity.hpp"
#include "f6d/viz/draw.hpp"
#include "f6d/viz/motion.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using Camera = f6d::Equidistant<double>;
using SgmPipeline = f6d::StereoPipeline<f6d::presets::CylindricalSgm>;
using RoadPipeline = f6d::StereoPipeline<f6d::presets::CylindricalRoadSgm>;
using ZssdPipeline = f6d::StereoPipeline<f6d::presets::CylindricalZssd>;
using Cylinder = f6d::RectificationMap<Camera, f6d::Cylindrical<double>>;
using Plane = f6d::RectificationMap<Camera, f6d::Pinhole<double>>;

double secondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct Options {
  std::string out = "f6d-demo-out";
  std::string docs;   // optional: half-size JPEG pictures for docs/
  double time = 1.3;  // s: the crossing car has just appeared from behind the wall
  double scale = 1.0;
  int supersampling = 2;
  int threads = 0;
  int frames = 24;  // 6D Vision sequence length (0: skip the stage)
};

void usage(std::FILE* f) {
  std::fprintf(f,
               "usage: f6d-demo [--out DIR] [--time T] [--scale S] [--supersampling N] "
               "[--threads N] [--docs DIR]\n"
               "  --out DIR          output folder (default ./f6d-demo-out)\n"
               "  --time T           scene time in seconds (default 1.3)\n"
               "  --scale S          rig and rectified resolution scale, 1 = 1628x1236 fisheye, "
               "1628x400 rectified (default 1)\n"
               "  --supersampling N  N x N samples per pixel, 1..8 (default 2)\n"
               "  --threads N        worker threads (default: F6D_NUM_THREADS or all cores)\n"
               "  --frames N         6D Vision over N frames at 25 Hz from --time - 0.6 s (default "
               "24; 0: skip)\n"
               "  --docs DIR         also write half-size JPEG pictures (the ones in docs/img)\n");
}

// Returns false (after printing why) when the arguments are invalid.
bool parseArgs(int argc, char** argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      usage(stdout);
      std::exit(0);
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "f6d-demo: option '%s' needs a value\n", a.c_str());
      return false;
    }
    const std::string v = argv[++i];
    char* end = nullptr;
    if (a == "--out") {
      o.out = v;
    } else if (a == "--docs") {
      o.docs = v;
    } else if (a == "--time") {
      o.time = std::strtod(v.c_str(), &end);
    } else if (a == "--scale") {
      o.scale = std::strtod(v.c_str(), &end);
    } else if (a == "--supersampling") {
      o.supersampling = static_cast<int>(std::strtol(v.c_str(), &end, 10));
    } else if (a == "--frames") {
      o.frames = static_cast<int>(std::strtol(v.c_str(), &end, 10));
    } else if (a == "--threads") {
      o.threads = static_cast<int>(std::strtol(v.c_str(), &end, 10));
    } else {
      std::fprintf(stderr, "f6d-demo: unknown option '%s'\n", a.c_str());
      return false;
    }
    if (end != nullptr && *end != '\0') {
      std::fprintf(stderr, "f6d-demo: '%s' is not a number for %s\n", v.c_str(), a.c_str());
      return false;
    }
  }
  return true;
}

// ---- Stage 1: scene and rig -------------------------------------------------------------------
struct World {
  f6d::sim::IntersectionScene intersection;
  f6d::StereoRig<Camera> rig;
  f6d::sim::StereoPhotometric photometric;
};

World stageScene(const Options& o) {
  f6d::sim::DefaultRigOptions ro;
  ro.scale = o.scale;
  World w{f6d::sim::intersectionScene(), f6d::sim::defaultRig(ro), f6d::sim::defaultPhotometric()};
  const auto& rig = w.rig;
  std::printf(
      "[1 scene   ] intersection (paper Fig. 13): %zu objects, ego %.1f m/s braking at "
      "%.1f s; rig %dx%d, f = %.0f px, b = %.2f m (f b = %.0f m px)\n",
      w.intersection.scene.objects.size(), w.intersection.scene.ego.speed,
      w.intersection.scene.ego.accel_start, rig.image_size.width, rig.image_size.height,
      rig.left.fx(), rig.baseline(), rig.left.fx() * rig.baseline());
  return w;
}

// ---- Stage 2: render ------------------------------------------------------------------------
struct Rendered {
  f6d::sim::StereoFrame frame;
  double table_s = 0.0;
  double render_s = 0.0;
};

Rendered stageRender(const World& w, const Options& o) {
  f6d::sim::RenderOptions ro;
  ro.supersampling = o.supersampling;
  ro.threads = o.threads;
  ro.gt_left = f6d::sim::kGtRange | f6d::sim::kGtObjectId;
  Rendered r;
  auto t0 = Clock::now();
  f6d::sim::StereoRenderer<Camera> renderer(w.rig, w.photometric, ro);
  r.table_s = secondsSince(t0);
  t0 = Clock::now();
  renderer.render(w.intersection.scene, o.time, r.frame, 0);
  r.render_s = secondsSince(t0);
  long car = 0;
  const auto& ids = r.frame.gt_left.object_id;
  for (int y = 0; y < ids.height(); ++y)
    for (int x = 0; x < ids.width(); ++x) car += ids(x, y) == w.intersection.crossing_car;
  const Eigen::Vector3d c =
      (r.frame.spec.T_world_vehicle * w.rig.T_vehicle_left).inverse() *
      w.intersection.scene.objectPose(w.intersection.crossing_car, o.time).translation();
  std::printf(
      "[2 render  ] t = %.2f s: stereo pair in %.3f s (%d threads, %dx%d samples; ray "
      "tables %.3f s once); crossing car %.1f m away, %ld left pixels\n",
      o.time, r.render_s, o.threads > 0 ? o.threads : f6d::numThreads(), o.supersampling,
      o.supersampling, r.table_s, c.norm(), car);
  return r;
}

// ---- Stage 3: rectification tables ------------------------------------------------------------
struct Rectified {
  Cylinder cylinder;
  Plane plane;
  f6d::Image<std::uint8_t> plane_left, plane_right;
};

Rectified stageRectify(const World& w, const Rendered& r, const Options& o) {
  f6d::RectificationOptions ro;
  ro.size = f6d::Size{int(std::lround(1628 * o.scale)), int(std::lround(400 * o.scale))};
  Rectified out{Cylinder(w.rig, ro), Plane(w.rig, ro), {}, {}};
  out.plane_left.resize(ro.size);
  out.plane_right.resize(ro.size);
  const auto t0 = Clock::now();
  out.plane.remap(r.frame.left, r.frame.right, out.plane_left, out.plane_right);
  const double plane_ms = secondsSince(t0) * 1e3;
  const auto& cyl = out.cylinder.camera();
  const auto& pl = out.plane.camera();
  std::printf(
      "[3 rectify ] %dx%d over %.0f x %.0f deg: cylindrical table %.1f ms (fu = %.1f px, fv = "
      "%.1f px), planar table %.1f ms (fu = %.1f px; remap %.1f ms): at the image edge a plane "
      "spends %.1f px per degree, the cylinder %.1f (paper Fig. 6 vs Fig. 8)\n",
      ro.size.width, ro.size.height, ro.hfov_deg, ro.vfov_deg, out.cylinder.buildMilliseconds(),
      cyl.fu(), cyl.fv(), out.plane.buildMilliseconds(), pl.fx(), plane_ms,
      pl.fx() / std::pow(std::cos(ro.hfov_deg / 2 * f6d::sim::kPi / 180), 2) * f6d::sim::kPi / 180,
      cyl.fu() * f6d::sim::kPi / 180);
  return out;
}

// ---- Stage 4: stereo pipelines ----------------------------------------------------------------
struct Stereo {
  std::unique_ptr<SgmPipeline> sgm;
  std::unique_ptr<RoadPipeline> road;  // the same SGM relative to the road
  std::unique_ptr<ZssdPipeline> zssd;
  f6d::StereoFrameResult sgm_result, road_result, zssd_result;
};

void printTimings(const char* name, const f6d::StereoFrameResult& r, double build_ms,
                  std::size_t ws) {
  const f6d::StereoTimings& t = r.timings;
  std::printf(
      "[4 stereo  ] %-4s: remap %.1f ms, disparity %.1f ms, lens mask %.1f ms, triangulation "
      "%.1f ms (%zu points with covariances), total %.1f ms; built in %.1f ms, matcher "
      "workspace %.0f MB\n",
      name, t.remap_ms, t.match_ms, t.mask_ms, t.triangulate_ms, r.cloud.size(), t.total_ms,
      build_ms, double(ws) / 1e6);
}

Stereo stageStereo(const Rectified& rect, const Rendered& r) {
  Stereo s;
  SgmPipeline::Params ps;
  ps.matcher = f6d::presets::rectifiedFisheyeSgm();
  ZssdPipeline::Params pz;
  pz.matcher = f6d::presets::rectifiedFisheyeZssd();
  s.sgm = std::make_unique<SgmPipeline>(rect.cylinder, ps);
  RoadPipeline::Params pr;
  pr.range = ps.range;
  pr.matcher = f6d::presets::rectifiedFisheyeRoadSgm();
  pr.matcher.road.fit_tolerance = 8.0 * double(rect.cylinder.size().width) / 1628.0;  // 8 px full
  s.road = std::make_unique<RoadPipeline>(rect.cylinder, pr);
  s.zssd = std::make_unique<ZssdPipeline>(rect.cylinder, pz);
  const auto& range = s.sgm->disparityRange();
  std::printf(
      "[4 stereo  ] disparity range per column (min distance %.1f m): %d at the centre, %d at "
      "the edges (paper Section 5.1)\n",
      ps.range.min_distance, range.dmax(range.width() / 2), range.dmax(0));
  // Result buffers sized (and touched) up front: the stage times below are those of a first
  // frame without the result's page faults (the matchers' own workspaces still grow here).
  s.sgm->prepareResult(s.sgm_result);
  s.road->prepareResult(s.road_result);
  s.zssd->prepareResult(s.zssd_result);
  s.sgm->process(r.frame.left, r.frame.right, s.sgm_result);
  printTimings("sgm", s.sgm_result, s.sgm->buildMilliseconds(), s.sgm->matcherWorkspaceBytes());
  s.road->process(r.frame.left, r.frame.right, s.road_result);
  printTimings("road", s.road_result, s.road->buildMilliseconds(), s.road->matcherWorkspaceBytes());
  s.zssd->process(r.frame.left, r.frame.right, s.zssd_result);
  printTimings("zssd", s.zssd_result, s.zssd->buildMilliseconds(), s.zssd->matcherWorkspaceBytes());
  return s;
}

// ---- Stage 5: accuracy against the ground truth -----------------------------------------------
void stageAccuracy(const World& w, const Rendered& r, const Rectified& rect, const Stereo& s) {
  const auto t0 = Clock::now();
  f6d::SyntheticGroundTruth<f6d::Cylindrical<double>> gt(w.rig, rect.cylinder.camera(),
                                                         rect.cylinder.size());
  gt.render(w.intersection.scene, r.frame.spec);
  const double gt_s = secondsSince(t0);
  using Eval = f6d::SyntheticStereoEvaluator<f6d::CylindricalStereo<double>>;
  Eval eval(rect.cylinder.geometry(), rect.cylinder.validMask(f6d::StereoSide::kLeft),
            rect.cylinder.validMask(f6d::StereoSide::kRight), true);
  const char* names[3] = {"sgm", "road", "zssd"};
  for (int k = 0; k < 3; ++k) {
    const f6d::StereoFrameResult& res = k == 0   ? s.sgm_result
                                        : k == 1 ? s.road_result
                                                 : s.zssd_result;
    Eval e = eval;
    const auto b = e.add(res.disparity, res.range, gt);
    std::printf(
        "[5 accuracy] %-4s: bad-1 %.1f %% of %ld pixels with ground truth (unmatched count as "
        "errors; density %.1f %%, wrong among matched %.1f %%), mean |d error| %.2f px; depth "
        "at 25-35 m, |azimuth| < 30 deg: mean %.1f %%, median %.1f %% (0.5 px model: %.1f %%)\n",
        names[k], 100 * b[0].disparity.bad1Rate(), b[0].disparity.scored,
        100 * b[0].disparity.density(), 100 * b[0].disparity.bad1RateMatched(),
        b[0].disparity.meanAbs(), 100 * b[1].depth.mean(), 100 * b[1].depth.median(),
        100 * b[1].depth.predicted());
  }
  std::printf("[5 accuracy] ground truth rendered through the virtual cylindrical rig in %.2f s\n",
              gt_s);
}

// ---- Stage 6: write -------------------------------------------------------------------------

void stageWrite(const Rendered& r, const Rectified& rect, const Stereo& s, const Options& o) {
  namespace fs = std::filesystem;
  const auto t0 = Clock::now();
  std::error_code ec;
  fs::create_directories(o.out, ec);
  f6d::require<f6d::IoError>(!ec && fs::is_directory(o.out), "f6d-demo: cannot create folder '",
                             o.out, "': ", ec.message());
  if (!o.docs.empty()) {
    fs::create_directories(o.docs, ec);
    f6d::require<f6d::IoError>(!ec && fs::is_directory(o.docs), "f6d-demo: cannot create folder '",
                               o.docs, "': ", ec.message());
  }
  const auto path = [&](const char* name) { return (fs::path(o.out) / name).string(); };
  std::vector<std::string> written;
  const auto write = [&](const char* name, auto view) {
    using T = std::remove_const_t<typename decltype(view)::value_type>;
    f6d::io::writeImage(path(name), f6d::ImageView<const T>(view));
    written.push_back(path(name));
  };
  const auto writeDoc = [&](const char* name, const f6d::Image<f6d::Rgb8>& img) {
    if (o.docs.empty()) return;
    const std::string p = (fs::path(o.docs) / name).string();
    const f6d::Image<f6d::Rgb8> half = f6d::viz::halve(img.view());
    f6d::io::writeImage(p, half.view(), 85);
    written.push_back(p);
  };
  write("left.png", r.frame.left.view());
  write("right.png", r.frame.right.view());
  f6d::viz::DepthColorOptions dc;
  dc.min_depth = 1.5f;
  dc.max_depth = 80.0f;
  const f6d::Image<f6d::Rgb8> depth_gt = f6d::viz::colorizeDepth(r.frame.gt_left.range, dc);
  write("depth_gt.png", depth_gt.view());
  f6d::io::writePfm(path("depth_gt.pfm"), r.frame.gt_left.range.view());
  written.push_back(path("depth_gt.pfm"));

  const int spacing = std::max(8, int(std::lround(25 * o.scale)));
  const f6d::StereoFrameResult& sg = s.sgm_result;
  const auto cyl = f6d::viz::rectifiedPairPicture(
      sg.left, sg.right, rect.cylinder.validMask(f6d::StereoSide::kLeft),
      rect.cylinder.validMask(f6d::StereoSide::kRight), spacing);
  write("rectified_cylindrical.png", cyl.view());
  writeDoc("pipeline_rectified_cylindrical.jpg", cyl);
  const auto pla = f6d::viz::rectifiedPairPicture(
      rect.plane_left, rect.plane_right, rect.plane.validMask(f6d::StereoSide::kLeft),
      rect.plane.validMask(f6d::StereoSide::kRight), spacing);
  write("rectified_planar.png", pla.view());
  writeDoc("pipeline_rectified_planar.jpg", pla);

  // Disparities as in the paper's Figs. 9 and 10: black at 0, white at 40 % of the largest
  // searched disparity (nearer is brighter), unmatched dark green.
  const float dmax = 0.4f * float(s.sgm->disparityRange().maxDisparity());
  f6d::Image<f6d::Rgb8> dsgm, droad, dzssd;
  f6d::viz::colorizeDisparity(sg.disparity, 0.f, dmax, dsgm);
  f6d::viz::colorizeDisparity(s.road_result.disparity, 0.f, dmax, droad);
  f6d::viz::colorizeDisparity(s.zssd_result.disparity, 0.f, dmax, dzssd);
  write("disparity_sgm.png", dsgm.view());
  write("disparity_road.png", droad.view());
  write("disparity_zssd.png", dzssd.view());
  writeDoc("pipeline_disparity_sgm.jpg", dsgm);
  writeDoc("pipeline_disparity_zssd.jpg", dzssd);
  f6d::Image<float> dpfm;
  sg.disparity.toFloat(dpfm);
  f6d::io::writePfm(path("disparity_sgm.pfm"), std::as_const(dpfm).view());
  written.push_back(path("disparity_sgm.pfm"));
  f6d::viz::DepthColorOptions dcr = dc;
  dcr.min_depth = 4.0f;        // the nearest road in the 25 degree view is 4.5 m away
  dcr.infinite = dcr.invalid;  // no point: black
  const f6d::Image<f6d::Rgb8> depth = f6d::viz::colorizeDepth(sg.range.view(), dcr);
  write("depth_sgm.png", depth.view());
  writeDoc("pipeline_depth_sgm.jpg", depth);

  std::vector<f6d::io::PlyPoint> ply;
  f6d::cloudToPly(sg.cloud, f6d::CloudFrame::kVehicle, ply);
  f6d::io::PlyOptions po;
  po.sigma = true;
  po.comment = "f6d-demo: SGM points of the intersection, vehicle frame (x left, y up, z forward)";
  f6d::io::writePly(path("cloud_sgm.ply"), ply, po);
  written.push_back(path("cloud_sgm.ply"));
#if F6D_HAVE_YAML
  // The rig as a rig file: f6d-stereo left.png right.png --rig rig.yaml runs the same stereo.
  f6d::io::RigMetadata meta;
  meta.source = "f6d-demo: f6d::sim::defaultRig, the paper's fisheye rig (exact, not calibrated)";
  f6d::io::writeRig(path("rig.yaml"), rect.cylinder.rig(), meta);
  written.push_back(path("rig.yaml"));
#endif
  for (const auto& p : written) std::printf("[6 write   ] %s\n", p.c_str());
  std::printf("[6 write   ] %zu files in %.2f s\n", written.size(), secondsSince(t0));
}

}  // namespace

// ---- Stage 7: 6D Vision over a sequence --------------------------------------------------------
struct SixDConfig {
  using Camera = f6d::Equidistant<double>;
  using Virtual = f6d::Cylindrical<double>;
  using Measurement = f6d::filter::CylindricalMeasurement<float>;
  static constexpr int kBankSize = 3;
};

void stageSixD(const World& w, const Options& o) {
  if (o.frames <= 0) return;
  using Vision = f6d::SixDVision<SixDConfig>;
  Vision::Params params;
  params.rectification.size = f6d::Size{static_cast<int>(std::lround(1628 * o.scale)),
                                        static_cast<int>(std::lround(400 * o.scale))};
  Vision vision(w.rig, params);
  f6d::sim::SequenceOptions so;
  so.frame_rate = 25.0;
  so.start_time = o.time - 0.6;  // the crossing car is still hidden
  so.rectification = params.rectification;
  so.render.supersampling = 1;
  so.photometric = w.photometric;
  f6d::sim::SequenceRenderer<Camera> seq(w.intersection.scene, w.rig, so);
  f6d::sim::SequenceFrame frame;
  f6d::SixDFrame out;
  f6d::eval::DetectionLatency latency(static_cast<int>(400 * o.scale * o.scale));
  std::vector<f6d::eval::ObjectEstimate> est;
  std::vector<f6d::eval::ObjectMatch> matches;
  std::vector<double> total, track, disparity, filter;
  int phantoms = 0;
  for (int k = 0; k < o.frames; ++k) {
    seq.render(k, frame);
    vision.process(frame.stereo.left, frame.stereo.right, frame.truth.time, nullptr, out);
    if (k > 0) {
      total.push_back(out.timings.total_ms);
      track.push_back(out.timings.track_ms);
      disparity.push_back(out.timings.disparity_ms);
      filter.push_back(out.timings.filter_ms);
    }
    f6d::eval::toObjectEstimates(out.objects, est);
    matches.resize(est.size());
    f6d::eval::scoreObjects(frame.truth, est.data(), static_cast<int>(est.size()), matches.data());
    latency.add(frame.truth, matches.data(), static_cast<int>(matches.size()));
    for (const auto& m : matches) phantoms += m.truth_index < 0;
  }
  const auto median = [](std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  const auto car = w.intersection.crossing_car;
  std::printf(
      "[7 6d      ] %d frames at 25 Hz (t = %.2f..%.2f s): %zu features, %zu moving "
      "objects in the last frame; crossing car shows itself in frame %d, detected in "
      "frame %d; %d phantom estimates; per warm frame %.1f ms (track %.1f, disparity "
      "%.1f, filters %.1f)\n",
      o.frames, so.start_time, so.start_time + (o.frames - 1) / 25.0, out.features.size(),
      out.objects.size(), latency.firstVisible(car), latency.firstDetected(car), phantoms,
      median(total), median(track), median(disparity), median(filter));
  for (const auto& ob : out.objects)
    std::printf(
        "             object %u: %d vectors at (%.1f, %.1f, %.1f) m moving (%.1f, %.1f, "
        "%.1f) m/s\n",
        ob.id, ob.vectors, ob.position.x(), ob.position.y(), ob.position.z(), ob.velocity.x(),
        ob.velocity.y(), ob.velocity.z());
  // Pictures: arrows to the predicted position in 0.5 s (red near, green far), objects ringed;
  // the bird's-eye view.
  f6d::Image<f6d::Rgb8> pic = f6d::viz::greyToRgb(out.left.view());
  f6d::viz::drawMotionArrows(pic.view(), vision.measurement(), out.features);
  f6d::viz::drawObjectRings(pic.view(), vision.measurement(), out.objects);
  f6d::viz::BirdsEyeView top(600, 600, 10.0);
  for (const f6d::SixDFeature& f : out.features)
    if (f.updates >= 3) top.point(f.state.head<3>().cast<double>(), f6d::Rgb8{110, 110, 120});
  top.objects(out.objects);
  top.egoPath(frame.truth.speed, frame.truth.yaw_rate, 3.0, f6d::viz::colors::kWhite);
  std::filesystem::create_directories(o.out);
  f6d::io::writeImage(o.out + "/sixd.png", pic.view());
  f6d::io::writeImage(o.out + "/sixd_birdseye.png", top.image().view());
}

int main(int argc, char** argv) {
  Options o;
  if (!parseArgs(argc, argv, o)) {
    usage(stderr);
    return 2;
  }
  try {
    if (o.threads > 0) f6d::setNumThreads(o.threads);
    const auto t0 = Clock::now();
    const World w = stageScene(o);
    const Rendered r = stageRender(w, o);
    const Rectified rect = stageRectify(w, r, o);
    const Stereo s = stageStereo(rect, r);
    stageAccuracy(w, r, rect, s);
    stageWrite(r, rect, s, o);
    stageSixD(w, o);
    std::printf("f6d-demo: done in %.2f s\n", secondsSince(t0));
  } catch (const f6d::Error& e) {
    std::fprintf(stderr, "f6d-demo: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "f6d-demo: unexpected error: %s\n", e.what());
    return 1;
  }
  return 0;
}
