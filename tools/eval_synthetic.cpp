// f6d-eval-synthetic: the stereo pipeline on the synthetic fisheye intersection against exact
// ground truth (paper Section 7.1).
//
// For every scene seed and every frame time: the intersection scene (sim::intersectionScene)
// is rendered through the default fisheye rig (sim::defaultRig, f = 500 px, b = 0.5 m,
// 1628 x 1236; sim::defaultPhotometric: 1 grey level of noise, different gains and offsets
// left/right), rectified cylindrically at 1628 x 400 (150 x 25 degrees) by
// StereoPipeline<Config>, matched by SGM (census 9x7, 8 paths) and by hierarchical ZSSD, and
// scored against the ground truth rendered straight through the matching virtual rig
// (eval/synthetic_eval.hpp: scored pixels, bad-1 with unmatched pixels as errors, density,
// relative depth error at 25-35 m, the 0.5 px prediction), overall and by azimuth band
// (0-30, 30-60, 60-75 degrees).
//
//   f6d-eval-synthetic [--seeds 1,2] [--times 0.4,1.2,2.0] [--scale S] [--json] ...
//
// Run with --help for every option. The last line with --json is a JSON summary.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <memory>
#include <sstream>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "f6d/camera/equidistant.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/eval/synthetic_eval.hpp"
#include "f6d/image/image.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/pipeline/presets.hpp"
#include "f6d/pipeline/road_aligned.hpp"
#include "f6d/pipeline/stereo_pipeline.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/disparity_prior.hpp"
#include "f6d/stereo/cost/sheared_census.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"
#include "f6d/stereo/sgm.hpp"
#include "tool_args.hpp"

namespace {

using Camera = f6d::Equidistant<double>;
using Virtual = f6d::Cylindrical<double>;

template <class Matcher>
struct CylinderConfig {
  using Camera = f6d::Equidistant<double>;
  using Virtual = f6d::Cylindrical<double>;
  using DenseStereo = Matcher;
};
using SgmConfig = f6d::presets::CylindricalSgm;
using SgmShearConfig = CylinderConfig<f6d::presets::RoadShearedCensusSgm8>;  // --ground-shear
using SgmWarpConfig = CylinderConfig<f6d::presets::RoadCensusSgm8>;          // --ground-warp
using SgmPriorConfig = f6d::presets::CylindricalRoadSgm;                     // --ground-prior
using SgmTrackedConfig = f6d::presets::CylindricalTrackedRoadSgm;            // --ground-track
using SgmHalfConfig = f6d::presets::CylindricalHalfResRoadSgm;               // --ground-half
using AccurateConfig = f6d::presets::CylindricalAccurateSgm;
using AccurateWarpConfig = CylinderConfig<f6d::RoadAligned<f6d::presets::AccurateSgm16>>;
using ZssdConfig = f6d::presets::CylindricalZssd;
template <class Config>
using Pipeline = f6d::StereoPipeline<Config>;
/// The SGM pipeline the options choose (the road options are matcher types).
using SgmPipeline =
    std::variant<std::monostate, Pipeline<SgmConfig>, Pipeline<SgmShearConfig>,
                 Pipeline<SgmWarpConfig>, Pipeline<SgmPriorConfig>, Pipeline<SgmTrackedConfig>,
                 Pipeline<SgmHalfConfig>, Pipeline<AccurateConfig>, Pipeline<AccurateWarpConfig>>;

const char* kUsage = R"(usage: f6d-eval-synthetic [options]
Stereo pipeline on the rendered fisheye intersection, scored against exact ground truth.

  --seeds LIST        scene seeds (textures, noise), comma separated (default 1,2)
  --times LIST        frame times in seconds (default 0.4,1.2,2.0)
  --scale S           resolution scale of everything (default 1: fisheye 1628x1236,
                      rectified 1628x400)
  --fisheye-scale F   further scale of the fisheye rig only (default 1; 2: a 3256x2472
                      fisheye, f = 1000 px, into the same rectified size)
  --params NAME       matcher parameters: fisheye (default; pipeline/presets.hpp: census
                      center-symmetric 11x11, P1 16, P2 190, median; ZSSD 9x9), default
                      (the matchers' own defaults: census 9x7, P1 7, P2 86; ZSSD 7x7) or
                      accurate (SGM: the accurate preset, census+gradient over cross
                      supports, 16 paths; not real time; ZSSD as fisheye)
  --supersampling N   samples per pixel of the fisheye render, N x N (default 2)
  --min-distance M    nearest distance the disparity range covers (m, default 2.5)
  --depth-band A,B    ground-truth range interval of the depth error (m, default 25,35)
  --surface S         score only pixels whose ground-truth surface is S: all (default), road
                      (the ground plane) or objects (everything else but the sky)
  --direct            match the pair rendered straight through the virtual cylindrical rig
                      (same sensor model) instead of the rectified fisheye pair: what the
                      matchers do with the full detail of the virtual camera
  --sgm-fill          SGM hole filling on (default off: unmatched pixels count as errors)
  --fill-mismatch M[,T]  how --sgm-fill fills mismatches: median or similar (intensity within
                      T of the closest candidate, default 8); default: the parameter set's own
  --ground-warp       SGM relative to the road: the right image warped by the flat road's
                      disparity, matched, and the road's disparity added back
                      (f6d::RoadAligned<SGM>; any SGM parameters)
  --ground-warp-margin N  disparities below the road searched with --ground-warp (default 8)
  --ground-prior L    with --ground-warp and census SGM: two passes per frame, the road plane
                      fitted to the first, its disparity favoured by up to L in the second
                      (RoadAligned with a DisparityPriorCost)
  --ground-track      with --ground-prior: one pass per frame, the road fitted to the previous
                      frame's result favoured (RoadPriorTracked; the first frame of each seed
                      takes two passes)
  --ground-half       with --ground-prior: this frame's road fitted to a half-resolution first
                      pass, then one full pass (RoadPriorHalfResolution)
  --ego-pitch DEG     the ego vehicle pitches (nose down) by about DEG degrees while braking
                      and rebounds at the stop (EgoMotion::pitch_per_deceleration)
  --cloud-filled      triangulate the filled disparities too (--sgm-fill; default: left out
                      of the cloud and the range image, which the cloud figures score)
  --ground-fit-tolerance T  px from the assumed road that --ground-prior's fit considers
                      (default 8 times --scale)
  --census-lens-step S  census rows spaced by S lens pixels, per column (census SGM;
                      CensusParams::lens_step)
  --ground-error P,H  the road plane assumed by --ground-warp / --ground-shear is tilted by P
                      degrees about the vehicle's x axis and raised by H m (default 0,0): how
                      the road prior copes with pitching and bumps
  --ground-shear      SGM census windows of the right image sheared by the disparity gradient
                      of the flat road (pipeline/ground_plane.hpp) wherever the road could be
  --matchers LIST     sgm, zssd or both (default sgm,zssd)
  --threads N         threads (default: all)
  --dump PREFIX       write, per frame and matcher, PREFIX_s<seed>_t<k>_<matcher>.png: the
                      rectified left image beside the error picture (green: within 1 px,
                      red: wrong, blue: unmatched, black: not scored)
  --quiet             no per-frame lines
  --json              print a JSON summary as the last line
)";

const f6d::tools::CommandLine kCli("f6d-eval-synthetic", kUsage);

std::vector<double> parseList(const std::string& opt, const std::string& v) {
  std::vector<double> out;
  std::stringstream ss(v);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || !end || *end != '\0')
      kCli.usageError(opt + ": not a number: '" + item + "'");
    out.push_back(x);
  }
  if (out.empty()) kCli.usageError(opt + ": empty list");
  return out;
}

enum class Surface { kAll, kRoad, kObjects };

struct Options {
  std::vector<double> seeds{1, 2};
  std::vector<double> times{0.4, 1.2, 2.0};
  double scale = 1.0;
  double fisheye_scale = 1.0;
  bool fisheye_params = true;
  bool accurate = false;  // --params accurate: the accurate SGM (CylindricalAccurateSgm)
  int supersampling = 2;
  double min_distance = 2.5;
  double depth_min = 25.0, depth_max = 35.0;
  bool sgm_fill = false;
  bool direct = false;
  Surface surface = Surface::kAll;
  bool sgm = true, zssd = true;
  int threads = 0;
  bool quiet = false, json = false;
  std::string dump;
  bool ground_shear = false;
  bool ground_warp = false;
  int ground_warp_margin = 8;
  double lens_step = 0.0;
  int ground_prior = 0;
  double fit_tol = 0.0;    // 0: 8 px times --scale
  int fill_mismatch = -1;  // -1: the parameter set's own, 0 median, 1 similar intensity
  int fill_tolerance = 8;
  double ground_pitch_deg = 0, ground_height = 0;  // error of the assumed road plane
  bool ground_track = false, ground_half = false, cloud_filled = false;
  double ego_pitch_deg = 0.0;
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&] { return kCli.value(a, argc, argv, i); };
    if (a == "-h" || a == "--help") {
      kCli.printUsage();
    } else if (a == "--seeds") {
      o.seeds = parseList(a, value());
      for (double s : o.seeds)
        if (!(s >= 0 && s < 4e9 && s == std::floor(s)))
          kCli.usageError("--seeds: non-negative integers");
    } else if (a == "--times") {
      o.times = parseList(a, value());
    } else if (a == "--scale") {
      o.scale = kCli.toDouble(a, value());
    } else if (a == "--fisheye-scale") {
      o.fisheye_scale = kCli.toDouble(a, value());
    } else if (a == "--params") {
      const std::string v = value();
      if (v != "fisheye" && v != "default" && v != "accurate")
        kCli.usageError("--params: fisheye, default or accurate");
      o.fisheye_params = v != "default";
      o.accurate = v == "accurate";
    } else if (a == "--supersampling") {
      o.supersampling = int(kCli.toDouble(a, value()));
    } else if (a == "--min-distance") {
      o.min_distance = kCli.toDouble(a, value());
    } else if (a == "--depth-band") {
      const auto v = parseList(a, value());
      if (v.size() != 2 || !(v[0] > 0 && v[1] > v[0]))
        kCli.usageError("--depth-band: A,B with 0 < A < B");
      o.depth_min = v[0];
      o.depth_max = v[1];
    } else if (a == "--direct") {
      o.direct = true;
    } else if (a == "--surface") {
      const std::string v = value();
      if (v == "all")
        o.surface = Surface::kAll;
      else if (v == "road")
        o.surface = Surface::kRoad;
      else if (v == "objects")
        o.surface = Surface::kObjects;
      else
        kCli.usageError("--surface: all, road or objects");
    } else if (a == "--sgm-fill") {
      o.sgm_fill = true;
    } else if (a == "--matchers") {
      const std::string v = value();
      o.sgm = v.find("sgm") != std::string::npos;
      o.zssd = v.find("zssd") != std::string::npos;
      if (!o.sgm && !o.zssd) kCli.usageError("--matchers: sgm, zssd or sgm,zssd");
    } else if (a == "--threads") {
      o.threads = int(kCli.toDouble(a, value()));
    } else if (a == "--ground-shear") {
      o.ground_shear = true;
    } else if (a == "--ground-warp") {
      o.ground_warp = true;
    } else if (a == "--ground-error") {
      const std::string v = value();
      const auto c = v.find(',');
      if (c == std::string::npos) kCli.usageError("--ground-error: PITCH_DEG,HEIGHT_M");
      o.ground_pitch_deg = kCli.toDouble(a, v.substr(0, c).c_str());
      o.ground_height = kCli.toDouble(a, v.substr(c + 1).c_str());
    } else if (a == "--fill-mismatch") {
      const std::string v = value();
      const std::string kind = v.substr(0, v.find(','));
      if (kind == "median")
        o.fill_mismatch = 0;
      else if (kind == "similar")
        o.fill_mismatch = 1;
      else
        kCli.usageError("--fill-mismatch: median or similar[,T]");
      if (v.find(',') != std::string::npos)
        o.fill_tolerance = int(kCli.toDouble(a, v.substr(v.find(',') + 1).c_str()));
    } else if (a == "--ground-fit-tolerance") {
      o.fit_tol = kCli.toDouble(a, value());
    } else if (a == "--ground-prior") {
      const double v = kCli.toDouble(a, value());
      if (!(v >= 1.0 && v <= 255.0 && v == std::floor(v)))
        kCli.usageError("--ground-prior: an integer in [1, 255]");
      o.ground_prior = int(v);
    } else if (a == "--census-lens-step") {
      o.lens_step = kCli.toDouble(a, value());
    } else if (a == "--ground-track") {
      o.ground_track = true;
    } else if (a == "--ground-half") {
      o.ground_half = true;
    } else if (a == "--cloud-filled") {
      o.cloud_filled = true;
    } else if (a == "--ego-pitch") {
      o.ego_pitch_deg = kCli.toDouble(a, value());
      if (!(std::abs(o.ego_pitch_deg) <= 5.0)) kCli.usageError("--ego-pitch: at most 5 degrees");
    } else if (a == "--ground-warp-margin") {
      o.ground_warp_margin = int(kCli.toDouble(a, value()));
    } else if (a == "--dump") {
      o.dump = value();
    } else if (a == "--quiet") {
      o.quiet = true;
    } else if (a == "--json") {
      o.json = true;
    } else {
      kCli.usageError("unknown option '" + a + "'");
    }
  }
  return o;
}

std::string num(double v, int prec = 4) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", prec + 2, v);
  return buf;
}

std::string listJson(const std::vector<double>& v) {
  std::string j = "[";
  for (std::size_t i = 0; i < v.size(); ++i) j += (i ? "," : "") + num(v[i]);
  return j + "]";
}

void printBands(const char* name, const std::vector<f6d::BandScores>& s) {
  std::printf("%-5s %-9s %9s %8s %8s %8s %8s | %7s %8s %8s %8s %8s\n", name, "azimuth", "pixels",
              "bad-1%", "dens%", "bad1m%", "mean|e|", "px@D", "dens%", "mean%", "median%",
              "0.5px%");
  for (const auto& b : s) {
    char band[32];
    if (&b == &s.front())
      std::snprintf(band, sizeof band, "all");
    else
      std::snprintf(band, sizeof band, "%.0f-%.0f", b.az_lo_deg, b.az_hi_deg);
    std::printf("%-5s %-9s %9ld %8.2f %8.2f %8.2f %8.3f | %7ld %8.1f %8.2f %8.2f %8.2f\n", "", band,
                b.disparity.scored, 100 * b.disparity.bad1Rate(), 100 * b.disparity.density(),
                100 * b.disparity.bad1RateMatched(), b.disparity.meanAbs(), b.depth.scored,
                100 * b.depth.density(), 100 * b.depth.mean(), 100 * b.depth.median(),
                100 * b.depth.predicted());
  }
}

std::string bandsJson(const std::vector<f6d::BandScores>& s) {
  std::string j = "{";
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto& b = s[i];
    char key[32];
    if (i == 0)
      std::snprintf(key, sizeof key, "all");
    else
      std::snprintf(key, sizeof key, "az_%.0f_%.0f", b.az_lo_deg, b.az_hi_deg);
    if (i) j += ",";
    j += std::string("\"") + key + "\":{\"pixels\":" + std::to_string(b.disparity.scored) +
         ",\"bad1\":" + num(b.disparity.bad1Rate()) + ",\"density\":" + num(b.disparity.density()) +
         ",\"bad1_matched\":" + num(b.disparity.bad1RateMatched()) +
         ",\"mean_abs_px\":" + num(b.disparity.meanAbs()) +
         ",\"rms_px\":" + num(b.disparity.rms()) +
         ",\"depth_pixels\":" + std::to_string(b.depth.scored) +
         ",\"depth_density\":" + num(b.depth.density()) +
         ",\"depth_rel_mean\":" + num(b.depth.mean()) +
         ",\"depth_rel_median\":" + num(b.depth.median()) +
         ",\"depth_rel_p90\":" + num(b.depth.quantile(0.9)) +
         ",\"depth_rel_predicted_0p5px\":" + num(b.depth.predicted()) + "}";
  }
  return j + "}";
}

struct Timing {
  double remap = 0, match = 0, mask = 0, tri = 0, total = 0;
  int n = 0;
  std::vector<double> totals;  // per frame
  long passes = 0;             // matching passes (two for a road prior's fitting frame)
  void add(const f6d::StereoTimings& t, int frame_passes = 1) {
    remap += t.remap_ms;
    match += t.match_ms;
    mask += t.mask_ms;
    tri += t.triangulate_ms;
    total += t.total_ms;
    totals.push_back(t.total_ms);
    passes += frame_passes;
    ++n;
  }
  /// The first frame's total and the median of the others (warm).
  double cold() const { return totals.empty() ? 0.0 : totals.front(); }
  double warm() const {
    if (totals.size() < 2) return cold();
    std::vector<double> v(totals.begin() + 1, totals.end());
    std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
    return v[v.size() / 2];
  }
  std::string str() const {
    char buf[200];
    const double k = n ? 1.0 / n : 0.0;
    std::snprintf(buf, sizeof buf,
                  "remap %.1f ms, match %.1f ms, mask %.1f ms, triangulate %.1f ms, total %.1f ms; "
                  "first frame %.1f ms, median of the others %.1f ms; %.2f passes per frame",
                  remap * k, match * k, mask * k, tri * k, total * k, cold(), warm(),
                  double(passes) * k);
    return buf;
  }
  std::string json() const {
    const double k = n ? 1.0 / n : 0.0;
    return "{\"remap_ms\":" + num(remap * k) + ",\"match_ms\":" + num(match * k) +
           ",\"mask_ms\":" + num(mask * k) + ",\"triangulate_ms\":" + num(tri * k) +
           ",\"total_ms\":" + num(total * k) + ",\"cold_ms\":" + num(cold()) +
           ",\"warm_ms\":" + num(warm()) + ",\"passes_per_frame\":" + num(double(passes) * k) + "}";
  }
};

/// The cloud against the true range: of the scored pixels (visible in the right image, inside
/// the left lens mask, selected) those triangulated (density) and, of those, the ones more
/// than 10 % off in range (gross).
struct CloudStats {
  long scored = 0, points = 0, gross = 0;
  double density() const { return scored ? double(points) / double(scored) : 0.0; }
  double grossRate() const { return points ? double(gross) / double(points) : 0.0; }
  std::string str() const {
    char buf[160];
    std::snprintf(buf, sizeof buf, "density %.2f %%, points > 10 %% off in range %.2f %%",
                  100 * density(), 100 * grossRate());
    return buf;
  }
  std::string json() const {
    return "{\"density\":" + num(density()) + ",\"gross10\":" + num(grossRate()) + "}";
  }
};

template <class Config>
typename f6d::StereoPipeline<Config>::Params pipelineParams(const Options& o,
                                                            const f6d::RectificationOptions& ro) {
  typename f6d::StereoPipeline<Config>::Params p;
  p.rectification = ro;
  p.range.min_distance = o.min_distance;
  p.triangulation.include_filled = o.cloud_filled;
  return p;
}

/// The rectified left image above the error picture: green within 1 px, red wrong, blue
/// unmatched, black not scored (no ground truth, outside the lens or not selected).
template <class Virtual>
void writeErrorPicture(const std::string& path, f6d::ImageView<const std::uint8_t> left,
                       const f6d::stereo::DisparityImage& disparity,
                       const f6d::SyntheticGroundTruth<Virtual>& gt,
                       f6d::ImageView<const std::uint8_t> mask,
                       f6d::ImageView<const std::uint8_t> select) {
  const int W = left.width(), H = left.height();
  f6d::Image<f6d::Rgb8> pic(f6d::Size{W, 2 * H});
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const std::uint8_t g = left(x, y);
      pic(x, y) = f6d::Rgb8{g, g, g};
      const float dg = gt.disparity()(x, y);
      const bool scored = gt.status()(x, y) == f6d::sim::kGtVisible && std::isfinite(dg) &&
                          mask(x, y) != 0 && (select.empty() || select(x, y) != 0);
      const auto shade = [&](int r, int gg, int b) {
        const int k = 96 + g * 159 / 255;
        return f6d::Rgb8{std::uint8_t(r * k / 255), std::uint8_t(gg * k / 255),
                         std::uint8_t(b * k / 255)};
      };
      f6d::Rgb8 c{0, 0, 0};
      if (scored) {
        if (!disparity.valid(x, y))
          c = shade(40, 80, 255);
        else if (std::abs(disparity.at(x, y) - dg) > 1.f)
          c = shade(255, 40, 40);
        else
          c = shade(40, 200, 40);
      }
      pic(x, y + H) = c;
    }
  f6d::io::writeImage(path, pic.view());
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  try {
    if ((o.ground_track || o.ground_half) && o.ground_prior == 0)
      kCli.usageError(
          "--ground-track and --ground-half: need --ground-prior (the road they fit "
          "is favoured)");
    if (o.ground_track && o.ground_half)
      kCli.usageError("--ground-track and --ground-half: one or the other");
    if (o.ground_prior > 0 && !o.ground_warp)
      kCli.usageError("--ground-prior: needs --ground-warp");
    if ((o.ground_prior > 0 || o.lens_step > 0.0) && (!o.sgm || o.accurate))
      kCli.usageError(
          "--ground-prior and --census-lens-step: need the census SGM (--params fisheye or "
          "default)");
    if (o.threads > 0) f6d::setNumThreads(o.threads);
    f6d::sim::DefaultRigOptions rig_options;
    rig_options.scale = o.scale * o.fisheye_scale;
    const f6d::StereoRig<Camera> rig = f6d::sim::defaultRig(rig_options);
    f6d::RectificationOptions ro;
    ro.size = f6d::Size{int(std::lround(1628 * o.scale)), int(std::lround(400 * o.scale))};

    // Pipelines: one rectification, shared.
    const f6d::RectificationMap<Camera, Virtual> rect(rig, ro);
    if (o.ground_shear && (!o.sgm || o.accurate))
      kCli.usageError("--ground-shear: needs the census SGM (--params fisheye or default)");
    f6d::require(!(o.ground_shear && o.ground_warp),
                 "--ground-warp and --ground-shear cannot be combined (the warp already aligns "
                 "the road)");
    auto zssd_params = pipelineParams<ZssdConfig>(o, ro);
    if (o.fisheye_params) zssd_params.matcher = f6d::presets::rectifiedFisheyeZssd();
    // The matchers' own parameters: SGM (census or accurate), then the road's.
    auto census = f6d::DenseStereoTraits<f6d::presets::CensusSgm8>::Params();
    if (o.fisheye_params) census = f6d::presets::rectifiedFisheyeSgm();
    auto accurate = f6d::presets::accurateSgm();
    for (f6d::stereo::SgmParams* sp : {&census.sgm, &accurate.sgm}) {
      sp->post.fill_holes = o.sgm_fill;
      if (o.fill_mismatch == 0) sp->post.fill.mismatch = f6d::stereo::MismatchFill::kMedian;
      if (o.fill_mismatch == 1)
        sp->post.fill.mismatch = f6d::stereo::MismatchFill::kSimilarIntensity;
      sp->post.fill.intensity_tolerance = o.fill_tolerance;
    }
    f6d::stereo::CensusParams census_window = census.cost.params();
    census_window.lens_step = o.lens_step;
    census.cost = f6d::stereo::CensusCost(census_window);
    f6d::RoadParams road_params;
    road_params.margin = o.ground_warp_margin;
    if (o.ground_prior > 0) road_params.prior_weight = o.ground_prior;
    road_params.fit_tolerance = o.fit_tol > 0.0 ? o.fit_tol : 8.0 * o.scale;
    {
      const double t = o.ground_pitch_deg * 3.14159265358979323846 / 180.0;
      road_params.plane.normal = Eigen::Vector3d(0.0, std::cos(t), -std::sin(t));
      road_params.plane.offset = o.ground_height;
    }
    // One pipeline type per combination the options offer.
    auto build = [&](auto config, const auto& matcher) {
      using Config = decltype(config);
      auto p = pipelineParams<Config>(o, ro);
      p.matcher = matcher;
      return Pipeline<Config>(rect, p);
    };
    SgmPipeline sgm;
    if (o.sgm && o.accurate) {
      if (o.ground_warp) {
        f6d::DenseStereoTraits<AccurateWarpConfig::DenseStereo>::Params m;
        m.sgm = accurate.sgm;
        m.cost = accurate.cost;
        m.road = road_params;
        sgm.emplace<Pipeline<AccurateWarpConfig>>(build(AccurateWarpConfig(), m));
      } else {
        sgm.emplace<Pipeline<AccurateConfig>>(build(AccurateConfig(), accurate));
      }
    } else if (o.sgm) {
      if (o.ground_shear) {
        f6d::DenseStereoTraits<SgmShearConfig::DenseStereo>::Params m;
        m.sgm = census.sgm;
        m.cost = f6d::stereo::ShearedCensusCost(census.cost.params());
        m.road = road_params;
        sgm.emplace<Pipeline<SgmShearConfig>>(build(SgmShearConfig(), m));
      } else if (o.ground_prior > 0) {
        // The road prior; where its road comes from is the configuration's RoadAligned policy.
        auto prior = [&](auto config) {
          using Config = decltype(config);
          typename f6d::DenseStereoTraits<typename Config::DenseStereo>::Params m;
          m.sgm = census.sgm;
          m.cost = f6d::stereo::DisparityPriorCost<f6d::stereo::CensusCost>(census.cost);
          m.road = road_params;
          sgm.emplace<Pipeline<Config>>(build(config, m));
        };
        if (o.ground_half)
          prior(SgmHalfConfig());
        else if (o.ground_track)
          prior(SgmTrackedConfig());
        else
          prior(SgmPriorConfig());
      } else if (o.ground_warp) {
        f6d::DenseStereoTraits<SgmWarpConfig::DenseStereo>::Params m;
        m.sgm = census.sgm;
        m.cost = census.cost;
        m.road = road_params;
        sgm.emplace<Pipeline<SgmWarpConfig>>(build(SgmWarpConfig(), m));
      } else {
        sgm.emplace<Pipeline<SgmConfig>>(build(SgmConfig(), census));
      }
    }
    std::unique_ptr<Pipeline<ZssdConfig>> zssd;
    if (o.zssd) zssd = std::make_unique<Pipeline<ZssdConfig>>(rect, zssd_params);
    const bool have_sgm = sgm.index() != 0;
    // Calls f with the SGM pipeline, whichever type it is.
    auto withSgm = [&](auto&& f) {
      std::visit(
          [&](auto& pipe) {
            if constexpr (!std::is_same_v<std::decay_t<decltype(pipe)>, std::monostate>) f(pipe);
          },
          sgm);
    };

    const auto geometry = rect.geometry();
    const f6d::stereo::DisparityRange* range_ptr = zssd ? &zssd->disparityRange() : nullptr;
    withSgm([&](auto& pipe) { range_ptr = &pipe.disparityRange(); });
    const f6d::stereo::DisparityRange& range = *range_ptr;
    std::printf(
        "f6d-eval-synthetic: fisheye %dx%d (f = %.0f px, b = %.2f m) -> cylindrical %dx%d "
        "(%.0f x %.0f deg, fu = %.1f px, fv = %.1f px); disparities per column %d..%d (min "
        "distance %.1f m); %s matcher parameters; scored surface: %s%s; %d threads\n",
        rig.image_size.width, rig.image_size.height, rig.left.fx(), rig.baseline(), ro.size.width,
        ro.size.height, ro.hfov_deg, ro.vfov_deg, double(geometry.fu()), double(geometry.fv()),
        range.dmax(0), range.dmax(ro.size.width / 2), o.min_distance,
        o.accurate         ? "accurate"
        : o.fisheye_params ? "fisheye"
                           : "default",
        o.surface == Surface::kAll    ? "all"
        : o.surface == Surface::kRoad ? "road"
                                      : "objects",
        o.direct ? "; pair rendered straight through the virtual rig" : "", f6d::numThreads());

    f6d::SyntheticEvalOptions eo;
    eo.depth_min = o.depth_min;
    eo.depth_max = o.depth_max;
    using Eval = f6d::SyntheticStereoEvaluator<f6d::CylindricalStereo<double>>;
    Eval eval_sgm(geometry, rect.validMask(f6d::StereoSide::kLeft),
                  rect.validMask(f6d::StereoSide::kRight), true, eo);
    Eval eval_zssd = eval_sgm;
    Timing t_sgm, t_zssd;
    CloudStats cloud_sgm, cloud_zssd;
    f6d::StereoFrameResult res;
    f6d::Image<std::uint8_t> select(rect.size());
    withSgm([&](auto& pipe) { pipe.prepareResult(res); });
    if (zssd) zssd->prepareResult(res);

    for (double seed_d : o.seeds) {
      const auto seed = static_cast<std::uint32_t>(seed_d);
      f6d::sim::IntersectionOptions io;
      io.seed = seed;
      if (o.ego_pitch_deg != 0.0)
        io.ego_pitch_per_deceleration =
            o.ego_pitch_deg * 3.14159265358979323846 / 180.0 / io.ego_deceleration;
      // A new sequence: a tracked road starts again (two passes on its first frame).
      withSgm([](auto& pipe) {
        using M = std::decay_t<decltype(pipe.matcher())>;
        if constexpr (std::is_same_v<M, SgmTrackedConfig::DenseStereo>) pipe.matcher().resetRoad();
      });
      const f6d::sim::IntersectionScene scene = f6d::sim::intersectionScene(io);
      f6d::sim::RenderOptions rop;
      rop.supersampling = o.supersampling;
      rop.seed = seed;
      rop.gt_left = f6d::sim::kGtNone;
      f6d::sim::StereoRenderer<Camera> renderer(rig, f6d::sim::defaultPhotometric(), rop);
      f6d::SyntheticGroundTruth<Virtual> gt(rig, rect.camera(), rect.size());
      // --direct: the same sensor model rendered straight through the virtual rig.
      std::unique_ptr<f6d::sim::StereoRenderer<Virtual>> direct;
      if (o.direct)
        direct = std::make_unique<f6d::sim::StereoRenderer<Virtual>>(
            f6d::sim::rectifiedRig(rig, rect.camera(), rect.camera(), rect.size()),
            f6d::sim::defaultPhotometric(), rop);
      f6d::sim::StereoFrame frame, dframe;
      for (std::size_t k = 0; k < o.times.size(); ++k) {
        renderer.render(scene.scene, o.times[k], frame, std::int64_t(k));
        gt.render(scene.scene, frame.spec);
        if (direct) direct->render(scene.scene, frame.spec, dframe);
        if (o.surface != Surface::kAll) {
          const auto& ids = gt.objectId();
          for (int y = 0; y < select.height(); ++y)
            for (int x = 0; x < select.width(); ++x) {
              const bool road = ids(x, y) == f6d::sim::kGroundId;
              const bool object =
                  ids(x, y) >= f6d::sim::kFirstObjectId && ids(x, y) != f6d::sim::kNoPixel;
              select(x, y) = (o.surface == Surface::kRoad ? road : object) ? 1 : 0;
            }
        }
        auto run = [&](auto& pipeline, Eval& eval, Timing& tm, const char* name) {
          if (direct) {
            // Matcher and triangulator of the pipeline on the directly rendered pair.
            using P = std::remove_reference_t<decltype(pipeline)>;
            f6d::DisparityTriangulator<typename P::Geometry> tri(
                pipeline.geometry(), pipeline.T_vehicle_rect(), pipeline.params().triangulation,
                pipeline.size());
            pipeline.match(dframe.left, dframe.right, res.disparity);
            tri.run(res.disparity, dframe.left, res.cloud, res.depth, res.range);
            res.timings = f6d::StereoTimings();
          } else {
            pipeline.process(frame.left, frame.right, res);
          }
          int passes = 1;
          using M = std::decay_t<decltype(pipeline.matcher())>;
          if constexpr (std::is_same_v<M, SgmTrackedConfig::DenseStereo> ||
                        std::is_same_v<M, SgmPriorConfig::DenseStereo> ||
                        std::is_same_v<M, SgmHalfConfig::DenseStereo>)
            passes = pipeline.matcher().lastPasses();
          tm.add(res.timings, passes);
          // The cloud (the range image: the triangulated pixels) against the true range.
          CloudStats& cs = std::strcmp(name, "sgm") == 0 ? cloud_sgm : cloud_zssd;
          for (int y = 0; y < res.range.height(); ++y)
            for (int x = 0; x < res.range.width(); ++x) {
              const float r_gt = gt.range()(x, y);
              if (gt.status()(x, y) != f6d::sim::kGtVisible || !std::isfinite(r_gt) ||
                  rect.validMask(f6d::StereoSide::kLeft)(x, y) == 0 ||
                  (o.surface != Surface::kAll && select(x, y) == 0))
                continue;
              ++cs.scored;
              const float r = res.range(x, y);
              if (!std::isfinite(r)) continue;
              ++cs.points;
              cs.gross += std::abs(r - r_gt) > 0.1f * r_gt;
            }
          if (!o.dump.empty() && std::strcmp(name, o.sgm ? "sgm" : "zssd") == 0) {
            // The rectified pair and the scored ground truth (16-bit PNG, disparity * 16, 0: not
            // scored), for f6d-stereo and f6d-eval-stereo --gt ... --gt-scale 16.
            const std::string stem =
                o.dump + "_s" + std::to_string(seed) + "_t" + std::to_string(k);
            const auto& L = direct ? dframe.left : res.left;
            const auto& R = direct ? dframe.right : res.right;
            f6d::io::writeImage(stem + "_left.png", L.view());
            f6d::io::writeImage(stem + "_right.png", R.view());
            f6d::Image<std::uint16_t> g16(L.size());
            for (int y = 0; y < g16.height(); ++y)
              for (int x = 0; x < g16.width(); ++x) {
                const float dg = gt.disparity()(x, y);
                const bool scored = gt.status()(x, y) == f6d::sim::kGtVisible &&
                                    std::isfinite(dg) && dg > 0.f &&
                                    rect.validMask(f6d::StereoSide::kLeft)(x, y) != 0 &&
                                    (o.surface == Surface::kAll || select(x, y) != 0);
                g16(x, y) = scored ? std::uint16_t(std::lround(dg * 16.f)) : 0;
              }
            f6d::io::writeImage(stem + "_gt.png", g16.view());
          }
          if (!o.dump.empty()) {
            const f6d::ImageView<const std::uint8_t> img =
                direct ? f6d::ImageView<const std::uint8_t>(dframe.left.view())
                       : f6d::ImageView<const std::uint8_t>(res.left.view());
            writeErrorPicture(o.dump + "_s" + std::to_string(seed) + "_t" + std::to_string(k) +
                                  "_" + name + ".png",
                              img, res.disparity, gt, rect.validMask(f6d::StereoSide::kLeft),
                              o.surface == Surface::kAll
                                  ? f6d::ImageView<const std::uint8_t>()
                                  : f6d::ImageView<const std::uint8_t>(select.view()));
          }
          const auto s = eval.add(res.disparity, res.range, gt,
                                  o.surface == Surface::kAll
                                      ? f6d::ImageView<const std::uint8_t>()
                                      : f6d::ImageView<const std::uint8_t>(select.view()));
          if (!o.quiet)
            std::printf(
                "  seed %u t %.2f s %-4s: bad-1 %.2f %% (density %.1f %%), mean |e| %.3f px, "
                "depth 25-35 m |a|<30: mean %.2f %% median %.2f %% (%ld px); %.0f ms\n",
                seed, o.times[k], name, 100 * s[0].disparity.bad1Rate(),
                100 * s[0].disparity.density(), s[0].disparity.meanAbs(), 100 * s[1].depth.mean(),
                100 * s[1].depth.median(), s[1].depth.matched(), res.timings.total_ms);
        };
        withSgm([&](auto& pipe) { run(pipe, eval_sgm, t_sgm, "sgm"); });
        if (zssd) run(*zssd, eval_zssd, t_zssd, "zssd");
      }
    }

    std::printf(
        "\nscored pixels: visible in the right image, inside both lens masks; bad-1 counts "
        "unmatched pixels as errors\n(bad1m: among matched only); depth: relative range "
        "error of matched pixels with ground truth %.0f-%.0f m,\n0.5px: the mean "
        "predicted s_Z/Z for 0.5 px disparity noise\n",
        o.depth_min, o.depth_max);
    std::string json = "{\"tool\":\"f6d-eval-synthetic\",\"size\":[" +
                       std::to_string(ro.size.width) + "," + std::to_string(ro.size.height) +
                       "],\"frames\":" + std::to_string(o.seeds.size() * o.times.size()) +
                       ",\"threads\":" + std::to_string(f6d::numThreads()) + ",\"fisheye_size\":[" +
                       std::to_string(rig.image_size.width) + "," +
                       std::to_string(rig.image_size.height) + "],\"params\":\"" +
                       (o.accurate         ? "accurate"
                        : o.fisheye_params ? "fisheye"
                                           : "default") +
                       "\"" + ",\"depth_band_m\":[" + num(o.depth_min) + "," + num(o.depth_max) +
                       "]" + ",\"seeds\":" + listJson(o.seeds) + ",\"times\":" + listJson(o.times);
    if (have_sgm) {
      printBands("sgm", eval_sgm.scores());
      std::printf("      timings (mean per frame): %s\n", t_sgm.str().c_str());
      std::printf("      cloud: %s\n", cloud_sgm.str().c_str());
      json += ",\"sgm\":{\"bands\":" + bandsJson(eval_sgm.scores()) +
              ",\"timings\":" + t_sgm.json() + ",\"cloud\":" + cloud_sgm.json() + "}";
    }
    if (zssd) {
      printBands("zssd", eval_zssd.scores());
      std::printf("      timings (mean per frame): %s\n", t_zssd.str().c_str());
      std::printf("      cloud: %s\n", cloud_zssd.str().c_str());
      json += ",\"zssd\":{\"bands\":" + bandsJson(eval_zssd.scores()) +
              ",\"timings\":" + t_zssd.json() + ",\"cloud\":" + cloud_zssd.json() + "}";
    }
    json += "}";
    if (o.json) std::printf("%s\n", json.c_str());
  } catch (const f6d::Error& e) {
    std::fprintf(stderr, "f6d-eval-synthetic: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "f6d-eval-synthetic: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
