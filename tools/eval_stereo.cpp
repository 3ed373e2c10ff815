// f6d-eval-stereo: scores a disparity map against Middlebury-format ground truth with the masks
// of OpenCV's stereo accuracy test (see f6d/eval/disparity_eval.hpp).
//
//   f6d-eval-stereo DISPARITY (--middlebury DIR | --gt disp2.png --gt-scale S [--gt-right
//                   disp6.png]) [--disp-scale S] [--border 10] [--json]
//
// DISPARITY: a PFM (pixels; inf/NaN = no disparity) or an 8/16-bit PNG holding
// disparity * --disp-scale (0 = no disparity). With --middlebury DIR the ground truth is
// DIR/disp2.png (and DIR/disp6.png when present), its scale looked up by the folder's name in
// DIR/../datasets.xml (or --gt-scale). Pixels without a disparity count as errors.
// --json prints a JSON summary as the last line. Exit codes: 0, 1 error, 2 bad usage.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "f6d/core/error.hpp"
#include "f6d/eval/disparity_eval.hpp"
#include "f6d/io/image_io.hpp"
#include "tool_args.hpp"

using namespace f6d;
using namespace f6d::stereo;
namespace fs = std::filesystem;

namespace {

const char* kUsage = R"(usage: f6d-eval-stereo DISPARITY [options]
Scores DISPARITY (PFM in pixels with inf = none, or PNG = disparity * --disp-scale with 0 = none)
against Middlebury ground truth. Masks as OpenCV's stereo test: left/right ground-truth cross-check
(1 px) for the non-occluded pixels, a 10 px border ignored. Pixels without disparity count as bad.

  --middlebury DIR     ground truth DIR/disp2.png (+ DIR/disp6.png if present), scale from
                       DIR/../datasets.xml (by the folder name) unless --gt-scale is given
  --gt FILE            left ground truth: PNG of disparity * scale, 0 = unknown (8-bit as
                       Middlebury v2, 16-bit as KITTI), or PFM in pixels, inf = unknown
  --gt-right FILE      right ground truth, same formats (optional)
  --gt-scale S         ground-truth scale of a PNG (tsukuba 16, the other 2001 scenes 8,
                       KITTI 256)
  --disp-scale S       scale of a PNG disparity (default 1; ignored for PFM)
  --border N           ignored border in pixels (default 10)
  --no-right MODE      without right ground truth: all (every known pixel non-occluded,
                       default) or warp (forward-warp the left map, as OpenCV's test)
  --json               print a JSON summary as the last line
)";

const f6d::tools::CommandLine kCli("f6d-eval-stereo", kUsage);

bool endsWith(std::string s, const std::string& suffix) {
  for (auto& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

/// A PNG of disparity * scale (8 or 16 bit) in pixels; 0 becomes `unknown`.
Image<float> disparityFromPng(const std::string& path, double scale, float unknown) {
  const Image<std::uint16_t> png = io::readGray16(path);
  Image<float> d(png.width(), png.height());
  for (int y = 0; y < d.height(); ++y)
    for (int x = 0; x < d.width(); ++x)
      d(x, y) = png(x, y) == 0 ? unknown : float(double(png(x, y)) / scale);
  return d;
}

Image<float> readDisparity(const std::string& path, double scale) {
  if (endsWith(path, ".pfm")) return io::readPfm(path);
  return disparityFromPng(path, scale, std::numeric_limits<float>::infinity());
}

/// Ground truth: PFM in pixels (Middlebury v3; inf or NaN = unknown, scale ignored), or a PNG of
/// disparity * scale with 0 = unknown, 8-bit (Middlebury v2) or 16-bit (KITTI: scale 256).
Image<float> readGroundTruth(const std::string& path, double scale) {
  if (endsWith(path, ".pfm")) {
    Image<float> g = io::readPfm(path);
    for (int y = 0; y < g.height(); ++y)
      for (int x = 0; x < g.width(); ++x)
        if (!std::isfinite(g(x, y))) g(x, y) = std::numeric_limits<float>::quiet_NaN();
    return g;
  }
  if (io::probe(path).bitDepth <= 8) return groundTruthFromPng(io::readGray8(path), float(scale));
  require(scale > 0, "f6d-eval-stereo: ground-truth scale must be positive, got ", scale);
  return disparityFromPng(path, scale, std::numeric_limits<float>::quiet_NaN());
}

void printRegion(const char* name, const RegionScores& r) {
  std::printf(
      "  %-13s %8ld px  bad-0.5 %6.2f%%  bad-1 %6.2f%%  bad-2 %6.2f%%  bad-4 %6.2f%%  "
      "rms %6.3f px  missing %5.2f%%\n",
      name, r.pixels, 100 * r.bad05, 100 * r.bad1, 100 * r.bad2, 100 * r.bad4, r.rms,
      r.pixels ? 100.0 * double(r.missing) / double(r.pixels) : 0.0);
}

std::string jsonRegion(const RegionScores& r) {
  std::ostringstream os;
  os.precision(6);
  os << "{\"pixels\":" << r.pixels << ",\"bad0.5\":" << 100 * r.bad05
     << ",\"bad1\":" << 100 * r.bad1 << ",\"bad2\":" << 100 * r.bad2 << ",\"bad4\":" << 100 * r.bad4
     << ",\"rms\":" << r.rms
     << ",\"missing\":" << (r.pixels ? 100.0 * double(r.missing) / double(r.pixels) : 0.0) << "}";
  return os.str();
}

std::string jsonEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += c;
  }
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  std::string disp_path, mb_dir, gt_path, gt_right_path;
  double gt_scale = 0, disp_scale = 1;
  bool json = false;
  EvalParams ep;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&] { return kCli.value(a, argc, argv, i); };
    if (a == "-h" || a == "--help") {
      kCli.printUsage();
    } else if (a == "--middlebury") {
      mb_dir = value();
    } else if (a == "--gt") {
      gt_path = value();
    } else if (a == "--gt-right") {
      gt_right_path = value();
    } else if (a == "--gt-scale") {
      gt_scale = kCli.toDouble(a, value());
    } else if (a == "--disp-scale") {
      disp_scale = kCli.toDouble(a, value());
    } else if (a == "--border") {
      ep.border = int(kCli.toDouble(a, value()));
    } else if (a == "--no-right") {
      const std::string m = value();
      if (m == "all")
        ep.no_right = NoRightGroundTruth::AllNonOccluded;
      else if (m == "warp")
        ep.no_right = NoRightGroundTruth::ForwardWarp;
      else
        kCli.usageError("--no-right: all or warp");
    } else if (a == "--json") {
      json = true;
    } else if (!a.empty() && a[0] == '-') {
      kCli.usageError("unknown option '" + a + "'");
    } else if (disp_path.empty()) {
      disp_path = a;
    } else {
      kCli.usageError("too many arguments ('" + a + "')");
    }
  }
  if (disp_path.empty()) kCli.usageError("need a DISPARITY file");
  if (mb_dir.empty() == gt_path.empty())
    kCli.usageError("give either --middlebury DIR or --gt FILE");
  if (!(disp_scale > 0)) kCli.usageError("--disp-scale must be positive");
  if (ep.border < 0) kCli.usageError("--border must be >= 0");
  try {
    std::string name;
    if (!mb_dir.empty()) {
      const fs::path dir(mb_dir);
      name = fs::path(mb_dir).lexically_normal().filename().string();
      if (name.empty())
        name = fs::path(mb_dir).lexically_normal().parent_path().filename().string();
      gt_path = (dir / "disp2.png").string();
      if (gt_right_path.empty() && fs::exists(dir / "disp6.png"))
        gt_right_path = (dir / "disp6.png").string();
      if (gt_scale == 0) {
        const fs::path xml = dir.parent_path() / "datasets.xml";
        std::ifstream in(xml.empty() ? fs::path("datasets.xml") : xml);
        require<IoError>(bool(in), "f6d-eval-stereo: cannot read '", xml.string(),
                         "' for the ground-truth scale of '", name, "' (give --gt-scale)");
        std::stringstream ss;
        ss << in.rdbuf();
        gt_scale = middleburyScaleFromXml(ss.str(), name);
        require(gt_scale > 0, "f6d-eval-stereo: dataset '", name, "' is not listed in '",
                xml.string(), "' (give --gt-scale)");
      }
    }
    require(gt_scale > 0 || endsWith(gt_path, ".pfm"),
            "f6d-eval-stereo: --gt-scale is required with a PNG --gt");
    const Image<float> disp = readDisparity(disp_path, disp_scale);
    const Image<float> gl = readGroundTruth(gt_path, gt_scale);
    Image<float> gr;
    if (!gt_right_path.empty()) gr = readGroundTruth(gt_right_path, gt_scale);
    require(disp.size() == gl.size(), "'", disp_path, "' is ", disp.width(), "x", disp.height(),
            " but the ground truth '", gt_path, "' is ", gl.width(), "x", gl.height());
    const StereoScores s = evaluateDisparity(disp.view(), gl.view(), gr.view(), ep);
    std::printf("%s vs %s%s (scale %g, border %d):\n", disp_path.c_str(), gt_path.c_str(),
                gr.empty() ? (ep.no_right == NoRightGroundTruth::AllNonOccluded
                                  ? " (no right GT: all known pixels non-occluded)"
                                  : " (no right GT: forward-warped)")
                           : "",
                gt_scale, ep.border);
    printRegion("non-occluded", s.nonocc);
    printRegion("all", s.all);
    std::printf("  occluded      %8ld px\n", s.occluded);
    if (json)
      std::printf(
          "{\"disparity\":\"%s\",\"ground_truth\":\"%s\",\"dataset\":\"%s\",\"nonocc\":%s,"
          "\"all\":%s,\"occluded\":%ld}\n",
          jsonEscape(disp_path).c_str(), jsonEscape(gt_path).c_str(), jsonEscape(name).c_str(),
          jsonRegion(s.nonocc).c_str(), jsonRegion(s.all).c_str(), s.occluded);
  } catch (const Error& e) {
    std::fprintf(stderr, "f6d-eval-stereo: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "f6d-eval-stereo: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
