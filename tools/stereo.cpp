// f6d-stereo: dense disparity and a 3D point cloud of a stereo pair with Semi-Global Matching
// or hierarchical zero-mean SSD.
//
//   f6d-stereo LEFT RIGHT [-o PREFIX] [options]                     an already-rectified pair
//   f6d-stereo LEFT RIGHT --rig RIG.yaml [-o PREFIX] [options]       a fisheye (or any) pair
//       (also --opencv-rig FILE.yml, OpenCV fisheye stereo FileStorage, or
//        --ros-info LEFT.yaml RIGHT.yaml, a pair of ROS camera_info files)
//
// Rectified pair (Middlebury, KITTI, the output of f6d's rectification): writes PREFIX.pfm
// (disparity in pixels, +inf where none; Middlebury convention) and PREFIX.png (paper Figs.
// 9/10 style: unmatched dark green, nearer brighter); with --focal and --baseline also
// PREFIX.ply. With a rig: the pair is rectified (cylindrical, the paper's Eq. 3, or planar)
// by f6d::StereoPipeline, and the tool writes the rectified images PREFIX_left.png,
// PREFIX_right.png, PREFIX_rectified.png (both with epipolar lines), the disparity as above
// and the point cloud PREFIX.ply (grey values and sigma_z). Run with --help for the options.
// Exit codes: 0 success, 1 error (message names the input), 2 bad usage.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/io/cloud_ply.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/io/ply.hpp"
#include "f6d/pipeline/presets.hpp"
#include "f6d/pipeline/road_aligned.hpp"
#include "f6d/pipeline/stereo_pipeline.hpp"
#include "f6d/pipeline/triangulation.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/census_gradient.hpp"
#include "f6d/stereo/cost/cross_aggregation.hpp"
#include "f6d/stereo/cost/disparity_prior.hpp"
#include "f6d/stereo/cost/mutual_information.hpp"
#include "f6d/stereo/disparity.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"
#include "f6d/stereo/sgm.hpp"
#include "f6d/viz/colormap.hpp"
#include "f6d/viz/disparity.hpp"
#include "f6d/viz/draw.hpp"
#include "tool_args.hpp"
#include "tool_rig.hpp"

using namespace f6d;
using namespace f6d::stereo;

namespace {

const char* kUsage = R"(usage: f6d-stereo LEFT RIGHT [LEFT RIGHT ...] [options]
       f6d-stereo LEFT RIGHT [...] (--rig FILE | --opencv-rig FILE | --ros-info L.yaml R.yaml)
                  [options]
Dense disparity (left image is the reference) by Semi-Global Matching or hierarchical ZSSD.
Writes PREFIX.pfm (pixels, +inf = no disparity), PREFIX.png (coloured, unmatched dark green)
and PREFIX_confidence.pfm (SGM: per-pixel confidence in [0, 1]; 0 where there is no
disparity or where hole filling gave one).
Without a rig the pair must be rectified already; with one it is rectified first and
PREFIX_left.png, PREFIX_right.png, PREFIX_rectified.png and the cloud PREFIX.ply are written too.
Several pairs are matched in turn by the same matcher (a sequence): the outputs of pair i are
PREFIX_000i.*, and the stage times of the first frame (cold) and the median of the others
(warm) are printed at the end.

  -o, --out PREFIX         output prefix (default: disparity)
  --matcher sgm|zssd       Semi-Global Matching (default) or hierarchical zero-mean SSD

 rig (fisheye or any lens of f6d: pinhole, equidistant, kb4, ds; docs/rig_file.md):
  --rig FILE               rig file: fisheye6d YAML, Kalibr camchain, OpenCV YAML or basalt JSON
  --opencv-rig FILE        OpenCV fisheye stereo FileStorage YAML (K1 D1 K2 D2 R T); image size
                           from the images
  --ros-info L.yaml R.yaml pair of ROS camera_info YAML files
  --rectify KIND           cylindrical (default; u = f atan(X/Z), v = f Y/Z) or planar
  --size WxH               rectified size (default 1628x400)
  --hfov DEG, --vfov DEG   rectified field of view (default 150 x 25)
  --min-distance M         nearest distance to match (m, default 2.5): the per-column disparity
                           range follows from it and the geometry; --dmax caps it
  --ground-warp            SGM relative to the road: the right image warped by the disparity
                           of the rig's road plane (vehicle frame y = 0), matched, and the
                           road's disparity added back (f6d::RoadAligned<SGM>)
  --ground-prior L         with --ground-warp: each frame matched twice, the road plane fitted
                           to the first pass and its disparity favoured by up to L in the
                           second (RoadAligned with a DisparityPriorCost; census costs)
  --ground-half            with --ground-prior: the road of each frame fitted to a first pass
                           at half resolution, then one full pass (RoadPriorHalfResolution)
  --census-lens-step S     census window rows spaced by S lens pixels, per column
                           (CensusParams::lens_step; census costs)
  --ply-frame F            rectified (default: x right, y down, z forward) or vehicle (the
                           rig's mounting: x left, y up, z forward)
  With a rig and no --preset the fisheye preset is used (--preset fisheye); any preset
  combines with a rig.

 point cloud:
  --ply PATH               cloud output (default with a rig: PREFIX.ply); --no-ply: none
  --focal F --baseline B   rectified pinhole pair without a rig: focal length (px) and baseline
  --cx X --cy Y            (m) for the cloud; principal point (default: the image centre)
  --max-range M            leave points farther than M metres out of the cloud
  --ascii                  ASCII PLY (default binary little endian)
  --cloud-filled           also triangulate the disparities hole filling added (--fill, the
                           accurate preset); by default they are in PREFIX.pfm and the
                           pictures only (PREFIX_confidence.pfm: 0 there)

 matching:
  --preset NAME            accurate: census+gradient+xagg 9x7, 16 paths, p1 10, p2 120,
                           p2-gradient 20, uniqueness 10, lr 0.5, speckle 100, median, fill
                           (the parameter set of docs/stereo.md); fast: census 9x7, 8 paths,
                           no median/fill; fisheye: census-cs 11x11, 8 paths, p1 16, p2 190,
                           median, ZSSD window 9 (the default with a rig). Each preset sets
                           every matcher option; later options override it.
  --cost NAME              census (default), census-cs (center-symmetric), census-mean,
                           census+gradient, census+gradient+xagg (cross-based aggregation,
                           L1 17, L2 9, vertical 5, 2 iterations), mi (hierarchical mutual information),
                           census+mi
  --window WxH             census window (default 9x7; at most 64 bits)
  --xagg L1,L2,T1,T2,IT[,VL1]
                           cross-based aggregation supports of census+gradient+xagg (default
                           17,9,12,4,2,5: arms up to L1, stricter limit T2 beyond L2; IT passes;
                           VL1: shorter vertical arms)
  --census-step XxY        spacing of the census samples in pixels (default 1x1; sparse census)
  --paths 4|8|16           aggregation paths (default 8)
  --dmin N, --dmax N       disparity range [dmin, dmax) (default 0, 64)
  --p1 N, --p2 N           penalties (default: the matcher's defaults for the cost)
  --p2-gradient G          adapt P2 to the intensity step: P2' = max(P1, P2 G / (G + |dI|))
  --uniqueness PCT         uniqueness ratio in percent (0 = off)
  --lr PX                  left-right check tolerance in pixels (-1 = off)
  --speckle N              remove speckles of at most N pixels (0 = off)
  --speckle-diff PX        speckle region tolerance in pixels (default 1)
  --median                 3x3 median of the valid pixels
  --fill                   fill holes (Hirschmueller 2008): every pixel gets a disparity
  --no-fill                leave them unmatched (after a preset that fills)
  --fill-mismatch M[,T]    how --fill fills a mismatch: median (of the 8 directions, the
                           default) or similar (the median of the directions whose intensity
                           is within T grey levels of the closest, default 8; the accurate
                           preset's)
  --voting                 region voting (Mei 2011) over the --xagg supports before filling
  --no-voting              no region voting (the default)
  --subpixel M             parabola (default), equiangular, none
  --threads N              threads (default: all)
  --right-out PATH         also write the right disparity (integer, PFM; sgm only)
  --zssd-window N          ZSSD window (odd, 3..13; default 7, with a rig 9)
  --zssd-levels N          ZSSD pyramid levels (default 3)
  --quiet                  no summary line
)";

struct Options {
  std::vector<std::string> inputs;  // LEFT RIGHT [LEFT RIGHT ...]
  std::string out = "disparity", cost = "census", right_out;
  std::string matcher = "sgm";
  int paths = 8, dmin = 0, dmax = 64, threads = 0;
  int window_w = 9, window_h = 7;
  int step_x = 1, step_y = 1;
  bool quiet = false;
  SgmParams sgm;
  CrossAggregationParams xagg = CrossAggregationParams::accuratePreset();
  bool p1_set = false, p2_set = false, dmax_set = false, dmin_set = false;
  HierarchicalZssdParams zssd;
  // Rig mode.
  std::string rig, opencv_rig, ros_left, ros_right;
  std::string rectify = "cylindrical", ply_frame = "rectified";
  Size rect_size{1628, 400};
  double hfov = 150.0, vfov = 25.0, min_distance = 2.5;
  bool ground_warp = false;
  int ground_prior = 0;
  bool ground_half = false;
  double lens_step = 0.0;
  // Point cloud.
  std::string ply;
  bool no_ply = false, ascii = false, cloud_filled = false;
  double focal = 0.0, baseline = 0.0;
  double cx = std::numeric_limits<double>::quiet_NaN();
  double cy = std::numeric_limits<double>::quiet_NaN();
  double max_range = std::numeric_limits<double>::infinity();

  bool rigMode() const { return !rig.empty() || !opencv_rig.empty() || !ros_left.empty(); }
};

const f6d::tools::CommandLine kCli("f6d-stereo", kUsage);

/// Matcher defaults without a preset (census 9x7, 8 paths, the matcher's penalties).
void fastPreset(Options& o) {
  const Options defaults;
  o.cost = "census";
  o.window_w = defaults.window_w;
  o.window_h = defaults.window_h;
  o.step_x = o.step_y = 1;
  o.paths = 8;
  o.sgm = SgmParams();
  o.p1_set = o.p2_set = false;
  o.xagg = defaults.xagg;
  o.zssd.window = defaults.zssd.window;
}

/// The parameters of presets.hpp for cylindrically rectified fisheye images.
void fisheyePreset(Options& o) {
  fastPreset(o);
  const auto p = presets::rectifiedFisheyeSgm();
  o.cost = p.cost.params().mode == CensusMode::CenterSymmetric ? "census-cs" : "census";
  o.window_w = p.cost.params().window_width;
  o.window_h = p.cost.params().window_height;
  o.step_x = p.cost.params().step_x;
  o.step_y = p.cost.params().step_y;
  o.sgm = p.sgm;
  o.p1_set = o.p2_set = true;
  o.zssd.window = presets::rectifiedFisheyeZssd().window;
}

/// The `accurate` matcher of presets.hpp (census 9x7 + gradient over cross supports, 16 paths).
void accuratePreset(Options& o) {
  fastPreset(o);
  o.cost = "census+gradient+xagg";
  o.paths = 16;
  o.sgm = presets::accurateSgmParams();
  o.xagg = CrossAggregationParams::accuratePreset();
  o.p1_set = o.p2_set = true;
}

/// Every matcher option a preset sets is set by each (a preset never inherits another's
/// window or cost), so any preset combines with any rig.
void applyPreset(Options& o, const std::string& name) {
  if (name == "accurate")
    accuratePreset(o);
  else if (name == "fast")
    fastPreset(o);
  else if (name == "fisheye")
    fisheyePreset(o);
  else
    kCli.usageError("--preset: accurate, fast or fisheye, got '" + name + "'");
}

Options parse(int argc, char** argv) {
  Options o;
  // With a rig the fisheye parameters are the starting point (options override them).
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--rig" || a == "--opencv-rig" || a == "--ros-info") {
      fisheyePreset(o);
      break;
    }
  }
  int positional = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&] { return kCli.value(a, argc, argv, i); };
    if (a == "-h" || a == "--help") {
      kCli.printUsage();
    } else if (a == "-o" || a == "--out") {
      o.out = value();
    } else if (a == "--matcher") {
      o.matcher = value();
      if (o.matcher != "sgm" && o.matcher != "zssd")
        kCli.usageError("--matcher: unknown matcher '" + o.matcher + "' (sgm or zssd)");
    } else if (a == "--cost") {
      o.cost = value();
      if (o.cost != "census" && o.cost != "census-cs" && o.cost != "census-mean" &&
          o.cost != "census+gradient" && o.cost != "census+gradient+xagg" && o.cost != "mi" &&
          o.cost != "census+mi")
        kCli.usageError("--cost: unknown cost '" + o.cost + "'");
    } else if (a == "--preset") {
      applyPreset(o, value());
    } else if (a == "--window") {
      const std::string v = value();
      if (std::sscanf(v.c_str(), "%dx%d", &o.window_w, &o.window_h) != 2)
        kCli.usageError("--window: expected WxH, got '" + v + "'");
    } else if (a == "--census-step") {
      const std::string v = value();
      if (std::sscanf(v.c_str(), "%dx%d", &o.step_x, &o.step_y) != 2 || o.step_x < 1 ||
          o.step_y < 1)
        kCli.usageError("--census-step: expected XxY with X, Y >= 1, got '" + v + "'");
    } else if (a == "--xagg") {
      const std::string v = value();
      CrossAggregationParams& x = o.xagg;
      x.vertical_l1 = 0;
      const int got = std::sscanf(v.c_str(), "%d,%d,%d,%d,%d,%d", &x.l1, &x.l2, &x.tau1, &x.tau2,
                                  &x.iterations, &x.vertical_l1);
      if (got != 5 && got != 6)
        kCli.usageError("--xagg: expected L1,L2,TAU1,TAU2,ITERATIONS[,VERTICAL_L1], got '" + v +
                        "'");
      try {
        x.validate();
      } catch (const Error& e) {
        kCli.usageError(std::string("--xagg: ") + e.what());
      }
    } else if (a == "--paths") {
      o.paths = kCli.toInt("--paths", value());
      if (o.paths != 4 && o.paths != 8 && o.paths != 16) kCli.usageError("--paths: 4, 8 or 16");
    } else if (a == "--dmin") {
      o.dmin = kCli.toInt("--dmin", value());
      o.dmin_set = true;
    } else if (a == "--dmax") {
      o.dmax = kCli.toInt("--dmax", value());
      o.dmax_set = true;
    } else if (a == "--p1") {
      o.sgm.p1 = kCli.toInt("--p1", value());
      o.p1_set = true;
    } else if (a == "--p2") {
      o.sgm.p2 = kCli.toInt("--p2", value());
      o.p2_set = true;
    } else if (a == "--p2-gradient") {
      o.sgm.p2_gradient = kCli.toInt("--p2-gradient", value());
    } else if (a == "--uniqueness") {
      o.sgm.uniqueness = kCli.toInt("--uniqueness", value());
    } else if (a == "--lr") {
      o.sgm.post.lr_max_diff = float(kCli.toDouble("--lr", value()));
    } else if (a == "--speckle") {
      o.sgm.post.speckle_size = kCli.toInt("--speckle", value());
    } else if (a == "--speckle-diff") {
      o.sgm.post.speckle_diff =
          int(kCli.toDouble("--speckle-diff", value()) * kDisparityScale + 0.5);
    } else if (a == "--median") {
      o.sgm.post.median = true;
    } else if (a == "--fill") {
      o.sgm.post.fill_holes = true;
    } else if (a == "--no-fill") {
      o.sgm.post.fill_holes = false;
    } else if (a == "--fill-mismatch") {
      const std::string v = value();
      const std::string kind = v.substr(0, v.find(','));
      if (kind == "median") {
        o.sgm.post.fill.mismatch = f6d::stereo::MismatchFill::kMedian;
      } else if (kind == "similar") {
        o.sgm.post.fill.mismatch = f6d::stereo::MismatchFill::kSimilarIntensity;
      } else {
        kCli.usageError("--fill-mismatch: median or similar[,T], got '" + v + "'");
      }
      if (v.find(',') != std::string::npos)
        o.sgm.post.fill.intensity_tolerance =
            kCli.toInt("--fill-mismatch", v.substr(v.find(',') + 1).c_str());
    } else if (a == "--voting") {
      o.sgm.post.region_voting = true;
    } else if (a == "--no-voting") {
      o.sgm.post.region_voting = false;
    } else if (a == "--subpixel") {
      const std::string m = value();
      if (m == "parabola")
        o.sgm.subpixel = SubpixelMethod::Parabola;
      else if (m == "equiangular")
        o.sgm.subpixel = SubpixelMethod::Equiangular;
      else if (m == "none")
        o.sgm.subpixel = SubpixelMethod::None;
      else
        kCli.usageError("--subpixel: parabola, equiangular or none");
    } else if (a == "--threads") {
      o.threads = kCli.toInt("--threads", value());
    } else if (a == "--right-out") {
      o.right_out = value();
    } else if (a == "--rig") {
      o.rig = value();
    } else if (a == "--opencv-rig") {
      o.opencv_rig = value();
    } else if (a == "--ros-info") {
      o.ros_left = value();
      o.ros_right = value();
    } else if (a == "--rectify") {
      o.rectify = value();
      if (o.rectify != "cylindrical" && o.rectify != "planar")
        kCli.usageError("--rectify: cylindrical or planar, got '" + o.rectify + "'");
    } else if (a == "--size") {
      const std::string v = value();
      if (std::sscanf(v.c_str(), "%dx%d", &o.rect_size.width, &o.rect_size.height) != 2 ||
          o.rect_size.width <= 0 || o.rect_size.height <= 0)
        kCli.usageError("--size: expected WxH with positive W and H, got '" + v + "'");
    } else if (a == "--hfov") {
      o.hfov = kCli.toDouble("--hfov", value());
    } else if (a == "--vfov") {
      o.vfov = kCli.toDouble("--vfov", value());
    } else if (a == "--min-distance") {
      o.min_distance = kCli.toDouble("--min-distance", value());
    } else if (a == "--ground-warp") {
      o.ground_warp = true;
    } else if (a == "--ground-prior") {
      const std::string v = value();
      char* end = nullptr;
      const long l = std::strtol(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0' || l < 1 || l > 255)
        kCli.usageError("--ground-prior: expected an integer in [1, 255], got '" + v + "'");
      o.ground_prior = int(l);
    } else if (a == "--ground-half") {
      o.ground_half = true;
    } else if (a == "--census-lens-step") {
      const std::string v = value();
      char* end = nullptr;
      const double d = std::strtod(v.c_str(), &end);
      if (v.empty() || *end != '\0' || !(d > 0.0) || !(d <= 16.0))
        kCli.usageError("--census-lens-step: expected a number in (0, 16], got '" + v + "'");
      o.lens_step = d;
    } else if (a == "--ply-frame") {
      o.ply_frame = value();
      if (o.ply_frame != "rectified" && o.ply_frame != "vehicle")
        kCli.usageError("--ply-frame: rectified or vehicle, got '" + o.ply_frame + "'");
    } else if (a == "--ply") {
      o.ply = value();
    } else if (a == "--cloud-filled") {
      o.cloud_filled = true;
    } else if (a == "--no-ply") {
      o.no_ply = true;
    } else if (a == "--ascii") {
      o.ascii = true;
    } else if (a == "--focal") {
      o.focal = kCli.toDouble("--focal", value());
    } else if (a == "--baseline") {
      o.baseline = kCli.toDouble("--baseline", value());
    } else if (a == "--cx") {
      o.cx = kCli.toDouble("--cx", value());
    } else if (a == "--cy") {
      o.cy = kCli.toDouble("--cy", value());
    } else if (a == "--max-range") {
      o.max_range = kCli.toDouble("--max-range", value());
      if (!(o.max_range > 0.0)) kCli.usageError("--max-range: must be > 0");
    } else if (a == "--zssd-window") {
      o.zssd.window = kCli.toInt("--zssd-window", value());
    } else if (a == "--zssd-levels") {
      o.zssd.levels = kCli.toInt("--zssd-levels", value());
    } else if (a == "--quiet") {
      o.quiet = true;
    } else if (!a.empty() && a[0] == '-') {
      kCli.usageError("unknown option '" + a + "'");
    } else {
      o.inputs.push_back(a);
      ++positional;
    }
  }
  if (positional < 2) kCli.usageError("need LEFT and RIGHT images");
  if (positional % 2 != 0)
    kCli.usageError("images come in pairs (LEFT RIGHT [LEFT RIGHT ...]); '" + o.inputs.back() +
                    "' has no partner");
  const int rigs = int(!o.rig.empty()) + int(!o.opencv_rig.empty()) + int(!o.ros_left.empty());
  if (rigs > 1) kCli.usageError("give one of --rig, --opencv-rig and --ros-info");
  if (o.rigMode()) {
    if (o.focal != 0.0 || o.baseline != 0.0)
      kCli.usageError(
          "--focal/--baseline are for rectified pairs; with a rig the geometry is known");
    if (o.dmin_set)
      kCli.usageError("--dmin: with a rig the range starts at 0 (see --min-distance)");
    if (o.cost == "mi" || o.cost == "census+mi")
      kCli.usageError("--cost " + o.cost +
                      ": with a rig use census, census-cs, census-mean or "
                      "census+gradient");
    if (o.paths == 4) kCli.usageError("--paths 4: with a rig use 8 or 16");
    if (o.ground_warp && o.matcher == "zssd") kCli.usageError("--ground-warp: needs --matcher sgm");
    if (o.ground_prior > 0 && !o.ground_warp)
      kCli.usageError("--ground-prior: needs --ground-warp");
    if (o.ground_half && o.ground_prior == 0)
      kCli.usageError("--ground-half: needs --ground-prior");
    if ((o.ground_prior > 0 || o.lens_step > 0.0) &&
        (o.matcher == "zssd" || o.cost.rfind("census+gradient", 0) == 0))
      kCli.usageError(
          "--ground-prior and --census-lens-step: need --matcher sgm with --cost census, "
          "census-cs or census-mean");
  } else {
    if (o.ground_prior > 0 || o.lens_step > 0.0 || o.ground_half)
      kCli.usageError("--ground-prior, --ground-half and --census-lens-step need a rig");
    if (o.ground_warp)
      kCli.usageError(
          "--ground-warp needs a rig (the road plane is the rig's vehicle frame y = 0)");
    if (o.rectify != "cylindrical" || o.ply_frame != "rectified")
      kCli.usageError("--rectify and --ply-frame need a rig (--rig, --opencv-rig or --ros-info)");
    if ((o.focal != 0.0) != (o.baseline != 0.0))
      kCli.usageError(
          "--focal and --baseline go together (the cloud of a rectified pair needs both)");
    if (!o.ply.empty() && o.focal == 0.0)
      kCli.usageError("--ply without a rig needs --focal F and --baseline B");
  }
  if (o.matcher == "zssd" && !o.right_out.empty())
    kCli.usageError("--right-out: only with --matcher sgm");
  o.sgm.post.voting_support = o.xagg;
  return o;
}

using Clock = std::chrono::steady_clock;
double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// Stage times of one frame (ms), in the order the stages run; the first is the total.
using StageTimes = std::vector<std::pair<std::string, double>>;

/// What one matching produced (both modes).
struct Outputs {
  DisparityImage d, dr;
  Image<std::uint8_t> confidence;  // empty: the matcher has none
  bool has_right = false;
  float vis_dmin = 0.f, vis_dmax = 64.f;  // colour scale of PREFIX.png
  Size input;                             // of the input images
  std::string setup;                      // what was matched (rectification, range)
  StageTimes times;
  std::vector<io::PlyPoint> cloud;
  bool has_cloud = false;
};

/// Images of the rectified pair written by rig mode.
struct RectifiedImages {
  Image<std::uint8_t> left, right;
  Image<Rgb8> pair;  // stacked, lens-invalid pixels tinted, epipolar lines
};

/// The input pairs, read one at a time: the same size within a pair and over the sequence.
class Frames {
 public:
  explicit Frames(const std::vector<std::string>& inputs) : inputs_(inputs) {}
  int count() const { return int(inputs_.size() / 2); }
  const std::string& left(int i) const { return inputs_[std::size_t(2 * i)]; }
  const std::string& right(int i) const { return inputs_[std::size_t(2 * i + 1)]; }
  void read(int i, Image<std::uint8_t>& l, Image<std::uint8_t>& r) const {
    l = io::readGray8(left(i));
    r = io::readGray8(right(i));
    require(l.size() == r.size(), "the images differ in size: '", left(i), "' is ", l.width(), "x",
            l.height(), ", '", right(i), "' is ", r.width(), "x", r.height());
    if (i == 0) first_ = l.size();
    require(l.size() == first_, "the pairs differ in size: '", left(i), "' is ", l.width(), "x",
            l.height(), ", '", left(0), "' is ", first_.width, "x", first_.height);
  }

 private:
  std::vector<std::string> inputs_;
  mutable Size first_{};
};

/// Called after every frame with its outputs (rectified images in rig mode, else nullptr).
using Emit = std::function<void(int, Outputs&, RectifiedImages*)>;

CensusParams censusParams(const Options& o) {
  CensusParams cp;
  cp.window_width = o.window_w;
  cp.window_height = o.window_h;
  cp.step_x = o.step_x;
  cp.step_y = o.step_y;
  if (o.cost == "census-cs") cp.mode = CensusMode::CenterSymmetric;
  if (o.cost == "census-mean") cp.mode = CensusMode::Mean;
  return cp;
}

/// The cloud of a rectified pinhole pair (--focal, --baseline).
struct RectifiedCloud {
  std::unique_ptr<DisparityTriangulator<PinholeStereo<double>>> tri;
  PointCloud cloud;
  Image<float> depth, range;

  void run(const Options& o, const Image<std::uint8_t>& l, Outputs& out) {
    if (o.focal == 0.0 || o.no_ply) return;
    if (!tri) {
      require(std::isfinite(o.focal) && o.focal > 0.0, "--focal must be positive, got ", o.focal);
      require(std::isfinite(o.baseline) && o.baseline > 0.0, "--baseline must be positive, got ",
              o.baseline);
      const double cx = std::isnan(o.cx) ? 0.5 * (l.width() - 1) : o.cx;
      const double cy = std::isnan(o.cy) ? 0.5 * (l.height() - 1) : o.cy;
      const PinholeStereo<double> geometry(o.focal, o.focal, cx, cy, o.baseline);
      TriangulationOptions topt;
      topt.max_range = float(o.max_range);
      topt.include_filled = o.cloud_filled;
      tri = std::make_unique<DisparityTriangulator<PinholeStereo<double>>>(
          geometry, Eigen::Isometry3d::Identity(), topt, l.size());
    }
    const auto t0 = Clock::now();
    tri->run(out.d, l.view(), cloud, depth, range, out.confidence.view());
    out.times.emplace_back("triangulate", msSince(t0));
    out.times[0].second += out.times.back().second;
    cloudToPly(cloud, CloudFrame::kRectified, out.cloud);
    out.has_cloud = true;
  }
};

// ------------------------------------------------------------------------------------------
// Rectified pair
// ------------------------------------------------------------------------------------------

/// Every frame of a rectified sequence: read, `match(l, r, out)` (disparity, times), the cloud
/// of --focal / --baseline, emit.
template <class Match>
void forEachRectified(const Options& o, const Frames& frames, const Emit& emit, Match match) {
  RectifiedCloud cloud;
  Image<std::uint8_t> l, r;
  Outputs out;
  for (int i = 0; i < frames.count(); ++i) {
    frames.read(i, l, r);
    out.input = l.size();
    match(l, r, out);
    cloud.run(o, l, out);
    emit(i, out, nullptr);
  }
}

template <class Cost, int Paths>
void run(const Options& o, const Frames& frames, Cost cost, const Emit& emit) {
  SemiGlobalMatcher<Cost, Paths> sgm(o.sgm, std::move(cost));
  forEachRectified(o, frames, emit, [&](const auto& l, const auto& r, Outputs& out) {
    sgm.compute(l, r, o.dmin, o.dmax, out.d);
    out.dr = sgm.rightDisparity();
    out.confidence = sgm.confidence();
    out.has_right = true;
    const SgmTimings& t = sgm.timings();
    out.times = {{"total", t.total_ms},
                 {"prepare", t.prepare_ms},
                 {"aggregate", t.aggregate_ms},
                 {"post", t.post_ms}};
  });
}

template <class Cost>
void runPaths(const Options& o, const Frames& frames, Cost cost, const Emit& emit) {
  if (o.paths == 4)
    run<Cost, 4>(o, frames, std::move(cost), emit);
  else if (o.paths == 8)
    run<Cost, 8>(o, frames, std::move(cost), emit);
  else
    run<Cost, 16>(o, frames, std::move(cost), emit);
}

void runRectified(const Options& o, const Frames& frames, const Emit& emit) {
  require(o.dmax > o.dmin, "--dmin ", o.dmin, " / --dmax ", o.dmax,
          ": the range [dmin, dmax) is empty");
  if (o.matcher == "zssd") {
    HierarchicalZssdParams zp = o.zssd;
    zp.min_disparity = o.dmin;
    zp.num_disparities = o.dmax - o.dmin;
    HierarchicalZssd zssd(zp);
    forEachRectified(o, frames, emit, [&](const auto& l, const auto& r, Outputs& out) {
      const auto t0 = Clock::now();
      zssd.compute(l, r, out.d);
      out.times = {{"total", msSince(t0)}};
    });
  } else if (o.cost == "census" || o.cost == "census-cs" || o.cost == "census-mean") {
    runPaths(o, frames, CensusCost(censusParams(o)), emit);
  } else if (o.cost == "census+gradient") {
    CensusGradientParams gp;
    gp.census = censusParams(o);
    runPaths(o, frames, CensusGradientCost(gp), emit);
  } else if (o.cost == "census+gradient+xagg") {
    CensusGradientParams gp;
    gp.census = censusParams(o);
    runPaths(o, frames, CrossAggregatedCost<CensusGradientCost>(o.xagg, CensusGradientCost(gp)),
             emit);
  } else {
    Options o2 = o;
    if (!o.p1_set) o2.sgm.p1 = MutualInformationCost::kDefaultP1;
    if (!o.p2_set) o2.sgm.p2 = MutualInformationCost::kDefaultP2;
    MiParams mp;
    mp.census_weight = o.cost == "census+mi" ? 16 : 0;
    mp.census = censusParams(o);
    runPaths(o2, frames, MutualInformationCost(mp), emit);
  }
}

// ------------------------------------------------------------------------------------------
// Pair with a rig: f6d::StereoPipeline (rectification, matching, lens mask, triangulation)
// ------------------------------------------------------------------------------------------

template <class Cam, class Virt, class Dense>
struct ToolConfig {
  using Camera = Cam;
  using Virtual = Virt;
  using DenseStereo = Dense;
};

/// The SGM stage times of a pipeline's matcher (the inner one of a RoadAligned), or nullptr.
template <class M>
const SgmTimings* sgmTimings(const M& m) {
  if constexpr (std::is_same_v<std::decay_t<decltype(std::declval<const M&>().timings())>,
                               SgmTimings>)
    return &m.timings();
  else
    return nullptr;
}
template <class M, class P>
const SgmTimings* sgmTimings(const RoadAligned<M, P>& m) {
  return sgmTimings(m.matcher());
}
template <>
const SgmTimings* sgmTimings(const HierarchicalZssd&) {
  return nullptr;
}

template <class Config, class MatcherParams>
void runPipeline(const Options& o, const StereoRig<typename Config::Camera>& rig,
                 const Frames& frames, const MatcherParams& mp, const Emit& emit) {
  using Pipeline = StereoPipeline<Config>;
  typename Pipeline::Params p;
  p.rectification.size = o.rect_size;
  p.rectification.hfov_deg = o.hfov;
  p.rectification.vfov_deg = o.vfov;
  p.range.min_distance = o.min_distance;
  p.range.max_disparities = o.dmax_set ? o.dmax : 0;
  p.matcher = mp;
  p.triangulation.max_range = float(o.max_range);
  p.triangulation.include_filled = o.cloud_filled;
  Pipeline pipeline(rig, p);
  StereoFrameResult res;
  pipeline.prepareResult(res);  // buffers sized (and touched) before the first frame
  Image<std::uint8_t> l, r;
  Outputs out;
  RectifiedImages ri;
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "%s rectification %dx%d, disparities [0, %d) per column, tables %.1f ms once",
                Pipeline::kCylindrical ? "cylindrical" : "planar", o.rect_size.width,
                o.rect_size.height, pipeline.disparityRange().maxDisparity(),
                pipeline.buildMilliseconds());
  out.setup = buf;
  for (int i = 0; i < frames.count(); ++i) {
    frames.read(i, l, r);
    require(l.size() == rig.image_size, "the rig is for ", rig.image_size.width, "x",
            rig.image_size.height, " images, but '", frames.left(i), "' is ", l.width(), "x",
            l.height());
    out.input = l.size();
    pipeline.process(l, r, res);
    out.d = res.disparity;
    if (denseConfidence(pipeline.matcher())) out.confidence = res.confidence;
    out.vis_dmin = 0.f;
    out.vis_dmax = float(std::max(1, pipeline.disparityRange().maxDisparity()));
    const StereoTimings& t = res.timings;
    out.times = {{"total", t.total_ms},
                 {"remap", t.remap_ms},
                 {"match", t.match_ms},
                 {"mask", t.mask_ms},
                 {"triangulate", t.triangulate_ms}};
    if (const SgmTimings* st = sgmTimings(pipeline.matcher())) {
      out.times.emplace_back("sgm prepare", st->prepare_ms);
      out.times.emplace_back("aggregate", st->aggregate_ms);
      out.times.emplace_back("post", st->post_ms);
    }
    ri.left = res.left;
    ri.right = res.right;
    ri.pair = viz::rectifiedPairPicture(res.left, res.right, pipeline.validMask(StereoSide::kLeft),
                                        pipeline.validMask(StereoSide::kRight),
                                        std::max(8, o.rect_size.height / 16));
    if (!o.no_ply) {
      cloudToPly(res.cloud,
                 o.ply_frame == "vehicle" ? CloudFrame::kVehicle : CloudFrame::kRectified,
                 out.cloud);
      out.has_cloud = true;
    }
    emit(i, out, &ri);
  }
}

template <class Cam, class Virt>
void runVirtual(const Options& o, const StereoRig<Cam>& rig, const Frames& frames,
                const Emit& emit) {
  if (o.matcher == "zssd") {
    runPipeline<ToolConfig<Cam, Virt, HierarchicalZssd>>(o, rig, frames, o.zssd, emit);
    return;
  }
  // One pipeline type per combination the options offer: the road options choose the matcher
  // (RoadAligned<SGM>, its cost wrapped in a DisparityPriorCost for --ground-prior).
  auto sgm = [&](auto cost) {
    auto withPaths = [&](auto paths) {
      using Cost = decltype(cost);
      constexpr int kPaths = decltype(paths)::value;
      using Matcher = SemiGlobalMatcher<Cost, kPaths>;
      if constexpr (std::is_same_v<Cost, CensusCost>) {  // parse() allows the prior for census
        if (o.ground_prior > 0) {
          auto withPrior = [&](auto prior) {
            using Road =
                RoadAligned<SemiGlobalMatcher<DisparityPriorCost<Cost>, kPaths>, decltype(prior)>;
            typename DenseStereoTraits<Road>::Params mp;
            mp.sgm = o.sgm;
            mp.cost = DisparityPriorCost<Cost>(cost);
            mp.road.prior_weight = o.ground_prior;
            runPipeline<ToolConfig<Cam, Virt, Road>>(o, rig, frames, mp, emit);
          };
          if (o.ground_half)
            withPrior(RoadPriorHalfResolution());
          else
            withPrior(RoadPriorTwoPass());
          return;
        }
      }
      if (o.ground_warp) {
        using Road = RoadAligned<Matcher>;
        typename DenseStereoTraits<Road>::Params mp;
        mp.sgm = o.sgm;
        mp.cost = cost;
        runPipeline<ToolConfig<Cam, Virt, Road>>(o, rig, frames, mp, emit);
      } else {
        typename DenseStereoTraits<Matcher>::Params mp;
        mp.sgm = o.sgm;
        mp.cost = cost;
        runPipeline<ToolConfig<Cam, Virt, Matcher>>(o, rig, frames, mp, emit);
      }
    };
    if (o.paths == 8)
      withPaths(std::integral_constant<int, 8>());
    else
      withPaths(std::integral_constant<int, 16>());
  };
  if (o.cost == "census+gradient") {
    CensusGradientParams gp;
    gp.census = censusParams(o);
    sgm(CensusGradientCost(gp));
  } else if (o.cost == "census+gradient+xagg") {
    CensusGradientParams gp;
    gp.census = censusParams(o);
    sgm(CrossAggregatedCost<CensusGradientCost>(o.xagg, CensusGradientCost(gp)));
  } else {
    CensusParams cp = censusParams(o);
    cp.lens_step = o.lens_step;
    sgm(CensusCost(cp));
  }
}

io::AnyStereoRig loadRig(const Options& o, Size image_size) {
  if (!o.rig.empty()) return tools::readToolRig(o.rig);
  if (!o.opencv_rig.empty()) return io::readOpenCvFisheyeStereo(o.opencv_rig, image_size);
  return io::readRosCameraInfoPair(o.ros_left, o.ros_right);
}

std::string rigName(const Options& o) {
  if (!o.rig.empty()) return o.rig;
  if (!o.opencv_rig.empty()) return o.opencv_rig;
  return o.ros_left + "' + '" + o.ros_right;
}

/// "total 12.3 (remap 0.4, match 10.1, ...)" of one frame's stage times.
std::string formatTimes(const StageTimes& t) {
  std::string s;
  char buf[64];
  for (std::size_t k = 0; k < t.size(); ++k) {
    std::snprintf(buf, sizeof buf, "%s%s %.1f",
                  k == 1  ? " ("
                  : k > 1 ? ", "
                          : "",
                  t[k].first.c_str(), t[k].second);
    s += buf;
  }
  if (t.size() > 1) s += ")";
  return s + " ms";
}

/// Per stage, the median over frames [1, n) of the recorded times (the warm frames).
StageTimes warmMedian(const std::vector<StageTimes>& all) {
  StageTimes m = all.front();
  for (std::size_t k = 0; k < m.size(); ++k) {
    std::vector<double> v;
    for (std::size_t i = 1; i < all.size(); ++i) v.push_back(all[i][k].second);
    std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
    m[k].second = v[v.size() / 2];
  }
  return m;
}

}  // namespace

int main(int argc, char** argv) {
  Options o = parse(argc, argv);
  try {
    if (o.threads > 0) setNumThreads(o.threads);
    const Frames frames(o.inputs);
    const int n = frames.count();
    std::vector<StageTimes> times;
    // Writes the outputs of frame i (PREFIX.* for one pair, PREFIX_NNNN.* for several).
    const Emit emit = [&](int i, Outputs& out, RectifiedImages* ri) {
      times.push_back(out.times);
      char suffix[32] = "";
      if (n > 1) std::snprintf(suffix, sizeof suffix, "_%04d", i);
      const std::string prefix = o.out + suffix;
      std::vector<std::string> written;
      Image<float> f;
      out.d.toFloat(f);
      io::writePfm(prefix + ".pfm", std::as_const(f).view());
      written.push_back(prefix + ".pfm");
      Image<Rgb8> c;
      viz::colorizeDisparity(out.d, out.vis_dmin, out.vis_dmax, c);
      io::writeImage(prefix + ".png", std::as_const(c).view());
      written.push_back(prefix + ".png");
      long filled = 0;
      if (!out.confidence.empty()) {
        Image<float> cf(out.confidence.size());
        for (int y = 0; y < cf.height(); ++y)
          for (int x = 0; x < cf.width(); ++x) {
            cf(x, y) = float(out.confidence(x, y)) / 255.f;
            filled += isFilled(out.d, out.confidence.view(), x, y);
          }
        io::writePfm(prefix + "_confidence.pfm", std::as_const(cf).view());
        written.push_back(prefix + "_confidence.pfm");
      }
      if (ri) {
        io::writeImage(prefix + "_left.png", std::as_const(ri->left).view());
        io::writeImage(prefix + "_right.png", std::as_const(ri->right).view());
        io::writeImage(prefix + "_rectified.png", std::as_const(ri->pair).view());
        written.insert(written.end(),
                       {prefix + "_left.png", prefix + "_right.png", prefix + "_rectified.png"});
      }
      if (!o.right_out.empty() && out.has_right) {
        Image<float> fr;
        out.dr.toFloat(fr);
        const std::string path = n > 1 ? o.right_out + suffix : o.right_out;
        io::writePfm(path, std::as_const(fr).view());
        written.push_back(path);
      }
      if (out.has_cloud) {
        std::string ply = o.ply.empty() ? prefix + ".ply" : o.ply;
        if (!o.ply.empty() && n > 1) {
          const std::size_t dot = ply.rfind('.');
          ply = dot == std::string::npos ? ply + suffix
                                         : ply.substr(0, dot) + suffix + ply.substr(dot);
        }
        io::PlyOptions po;
        po.binary = !o.ascii;
        po.sigma = true;
        po.confidence = true;
        po.comment = "f6d-stereo " + frames.left(i) + " " + frames.right(i);
        io::writePly(ply, out.cloud, po);
        written.push_back(ply + " (" + std::to_string(out.cloud.size()) + " points)");
      }
      if (o.quiet) return;
      const double pixels = double(out.d.width()) * double(out.d.height());
      char fill[48] = "";
      if (filled > 0) std::snprintf(fill, sizeof fill, " (%.1f%% filled)", 100.0 * filled / pixels);
      std::printf("%s: %dx%d, %s, %s: %.1f%% matched%s, %s%s%s, %d threads\n",
                  frames.left(i).c_str(), out.input.width, out.input.height,
                  o.matcher == "zssd"
                      ? "hierarchical zssd"
                      : (o.cost + ", " + std::to_string(o.paths) + " paths").c_str(),
                  o.rigMode() ? ("rig '" + rigName(o) + "'").c_str() : "rectified pair",
                  100.0 * double(out.d.countValid()) / pixels, fill, out.setup.c_str(),
                  out.setup.empty() ? "" : "; ", formatTimes(out.times).c_str(), numThreads());
      for (const std::string& w : written) std::printf("  wrote %s\n", w.c_str());
    };
    if (o.rigMode()) {
      const Image<std::uint8_t> first = io::readGray8(frames.left(0));
      const io::AnyStereoRig rig = loadRig(o, first.size());
      std::visit(
          [&](const auto& typed) {
            require(typed.image_size == first.size(), "rig '", rigName(o), "' is for ",
                    typed.image_size.width, "x", typed.image_size.height, " images, but '",
                    frames.left(0), "' is ", first.width(), "x", first.height());
            using Cam = std::decay_t<decltype(typed.left)>;
            if (o.rectify == "planar")
              runVirtual<Cam, Pinhole<double>>(o, typed, frames, emit);
            else
              runVirtual<Cam, Cylindrical<double>>(o, typed, frames, emit);
          },
          rig);
    } else {
      runRectified(o, frames, emit);
    }
    if (n > 1 && !o.quiet) {
      std::printf("%d frames: cold (first frame) %s\n", n, formatTimes(times.front()).c_str());
      std::printf("%d frames: warm (median of the other %d) %s\n", n, n - 1,
                  formatTimes(warmMedian(times)).c_str());
    }
  } catch (const Error& e) {
    std::fprintf(stderr, "f6d-stereo: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "f6d-stereo: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
