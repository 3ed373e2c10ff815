// f6d-compare-stereo: f6d's Semi-Global Matcher against OpenCV's StereoSGBM (and StereoBM) in
// the same process, on the same pairs, scored by the same code (f6d/eval/disparity_eval.hpp).
//
// (a) accuracy: Middlebury v2 (tsukuba, venus, barn2, bull, poster, sawtooth; im2 left, im6
//     right), ONE parameter set for f6d (the "accurate" preset, docs/stereo.md) and for OpenCV
//     (block size 1, P1 8, P2 32, uniqueness 10, speckles 100 / 2 px, disp12MaxDiff 1, the
//     values of OpenCV's sample, in modes SGBM, HH, SGBM_3WAY, HH4). OpenCV's left border is
//     padded by the disparity range (replicated) and cropped afterwards; its holes are filled by
//     f6d's hole filling (classified with OpenCV's own right disparity, from the mirrored pair).
//     64 disparities for every scene. Bad-1 on non-occluded and all pixels, per scene.
// (b) radiometric robustness: the right image changed by gain 0.75, gamma 0.8, offset +10 and
//     a radial vignetting that darkens the corners by 30 %; average bad-1 before and after.
// (c) speed: a rendered cylindrical rectified pair (sim, 1628 x 400), 128 disparities, 2
//     threads (f6d::setNumThreads, cv::setNumThreads), median wall time of --runs runs (>= 15):
//     f6d census 8 and 16 paths (default parameters: uniqueness, left-right check, speckles;
//     no median, no hole filling) against StereoSGBM MODE_SGBM and MODE_HH (block size 3; both
//     run on one thread whatever cv::setNumThreads says), its parallel modes MODE_SGBM_3WAY and
//     MODE_HH4 (which use the threads) and StereoBM (block size 15). OpenCV computes columns
//     >= 128 only (no padding: in its favour). --threads N sets both libraries' thread count.
//
// Usage: f6d-compare-stereo [--data DIR] [--runs N] [--skip-accuracy] [--skip-radiometric]
//                           [--skip-speed] [--threads N] [--json]
// Prints every figure with the thread counts and compiler flags; --json adds a one-line JSON
// summary as the last line.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "bench_info.hpp"
#include "compare_common.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/eval/disparity_eval.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/pipeline/presets.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/census_gradient.hpp"
#include "f6d/stereo/cost/cross_aggregation.hpp"
#include "f6d/stereo/cost/mutual_information.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"
#include "f6d/stereo/postprocess.hpp"
#include "f6d/stereo/sgm.hpp"

using namespace f6d;
using namespace f6d::stereo;
namespace fs = std::filesystem;

namespace {

const char* kScenes[] = {"tsukuba", "venus", "barn2", "bull", "poster", "sawtooth"};
const int kScales[] = {16, 8, 8, 8, 8, 8};
constexpr int kNumDisp = 64;

double loadAverage() {
  return f6d::bench::loadAverage1();
}

cv::Mat toMat(const Image<std::uint8_t>& img) {
  cv::Mat m(img.height(), img.width(), CV_8UC1);
  for (int y = 0; y < img.height(); ++y)
    std::copy(img.row(y), img.row(y) + img.width(), m.ptr<std::uint8_t>(y));
  return m;
}

DisparityImage fromCv(const cv::Mat& d16) {
  DisparityImage d(d16.cols, d16.rows);
  for (int y = 0; y < d16.rows; ++y)
    for (int x = 0; x < d16.cols; ++x) {
      const short v = d16.at<short>(y, x);
      d.raw(x, y) = v < 0 ? kInvalidDisparity : std::int16_t(v);
    }
  return d;
}

const char* modeName(int mode) {
  switch (mode) {
    case cv::StereoSGBM::MODE_SGBM:
      return "SGBM";
    case cv::StereoSGBM::MODE_HH:
      return "HH";
    case cv::StereoSGBM::MODE_SGBM_3WAY:
      return "SGBM_3WAY";
    case cv::StereoSGBM::MODE_HH4:
      return "HH4";
  }
  return "?";
}

cv::Ptr<cv::StereoSGBM> makeSgbm(int mode, int num_disp, int block) {
  const int P1 = 8 * block * block, P2 = 32 * block * block;
  return cv::StereoSGBM::create(0, num_disp, block, P1, P2, 1, 63, 10, 100, 2, mode);
}

SgmParams accurateParams() {
  return f6d::presets::accurateSgmParams();
}

/// OpenCV SGBM with the left border padded by the range, cropped; right disparity from the
/// mirrored pair; holes filled by f6d's fillHoles with `fp` (by default the accurate preset's
/// own hole filling, the left image as its guide: "filled the same way").
DisparityImage opencvFilled(const cv::Mat& l, const cv::Mat& r, int mode, bool fill,
                            PostprocessWorkspace& ws,
                            const HoleFillParams& fp = accurateParams().post.fill) {
  const int nd = kNumDisp;
  auto sgbm = makeSgbm(mode, nd, 1);
  cv::Mat lp, rp, d16;
  cv::copyMakeBorder(l, lp, 0, 0, nd, 0, cv::BORDER_REPLICATE);
  cv::copyMakeBorder(r, rp, 0, 0, nd, 0, cv::BORDER_REPLICATE);
  sgbm->compute(lp, rp, d16);
  DisparityImage d = fromCv(d16(cv::Rect(nd, 0, l.cols, l.rows)));
  if (fill) {
    cv::Mat lf, rf, dr16;
    cv::flip(r, lf, 1);
    cv::flip(l, rf, 1);
    cv::copyMakeBorder(lf, lp, 0, 0, nd, 0, cv::BORDER_REPLICATE);
    cv::copyMakeBorder(rf, rp, 0, 0, nd, 0, cv::BORDER_REPLICATE);
    sgbm->compute(lp, rp, dr16);
    cv::Mat drc = dr16(cv::Rect(nd, 0, l.cols, l.rows)).clone();
    cv::flip(drc, drc, 1);
    const DisparityImage dr = fromCv(drc);
    const ImageView<const std::uint8_t> guide(l.data, l.cols, l.rows, int(l.step));
    fillHoles(d, &dr, fp, ws, guide);
  }
  return d;
}

/// The cost of f6d's "accurate" preset (pipeline/presets.hpp) and its supports,
/// CrossAggregationParams::accuratePreset() (docs/stereo.md).
using f6d::presets::AccurateCost;
CrossAggregationParams accurateAggregation() {
  return CrossAggregationParams::accuratePreset();
}

/// f6d's "accurate" preset (docs/stereo.md, f6d-stereo --preset accurate), 16 paths,
/// AccurateCost.
struct SceneData {
  std::string name;
  Image<std::uint8_t> left, right;
  Image<float> gt_left, gt_right;
};

Image<std::uint8_t> radiometricChange(const Image<std::uint8_t>& img) {
  Image<std::uint8_t> o(img.width(), img.height());
  const double cx = 0.5 * (img.width() - 1), cy = 0.5 * (img.height() - 1);
  const double r2max = cx * cx + cy * cy;
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x) {
      const double v = 255.0 * 0.75 * std::pow(img(x, y) / 255.0, 0.8) + 10.0;
      const double vig = 1.0 - 0.3 * ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / r2max;
      o(x, y) = std::uint8_t(std::clamp(std::lround(v * vig), 0L, 255L));
    }
  return o;
}

template <class Cost, int Paths>
StereoScores runF6d(const SceneData& s, const Image<std::uint8_t>& right, const SgmParams& p,
                    Cost cost) {
  SemiGlobalMatcher<Cost, Paths> sgm(p, std::move(cost));
  DisparityImage d;
  sgm.compute(s.left, right, 0, kNumDisp, d);
  return evaluateDisparity(d, s.gt_left.view(), s.gt_right.view());
}

/// The accurate preset with Mei 2011's iterative region voting (tau_S 20, tau_H 40 %, 5 rounds,
/// the aggregation's supports) before the hole filling: the SGM without hole filling, then
/// voting, hole filling and the final median as in the SGM.
StereoScores runAccurateVoting(const SceneData& s) {
  SgmParams p = accurateParams();
  p.post.fill_holes = false;
  SemiGlobalMatcher<AccurateCost, 16> sgm(p, AccurateCost(accurateAggregation()));
  DisparityImage d;
  sgm.compute(s.left, s.right, 0, kNumDisp, d);
  RegionVotingWorkspace vw;
  regionVoting(d, s.left, accurateAggregation(), RegionVotingParams(), vw);
  PostprocessWorkspace ws;
  fillHoles(d, &sgm.rightDisparity(), p.post.fill, ws, s.left.view());
  medianFilter3x3(d, ws);
  return evaluateDisparity(d, s.gt_left.view(), s.gt_right.view());
}

struct Row {
  std::string method;
  std::vector<double> nonocc, all;
  double avg() const {
    double a = 0;
    for (double v : nonocc) a += v;
    return nonocc.empty() ? 0 : a / double(nonocc.size());
  }
};

void printTable(const std::vector<Row>& rows) {
  std::printf("  %-34s", "method (bad-1 %: non-occl / all)");
  for (const char* n : kScenes) std::printf(" %13s", n);
  std::printf("   average\n");
  for (const auto& r : rows) {
    std::printf("  %-34s", r.method.c_str());
    for (std::size_t i = 0; i < r.nonocc.size(); ++i)
      std::printf("  %5.2f / %5.2f", 100 * r.nonocc[i], 100 * r.all[i]);
    std::printf("   %5.2f\n", 100 * r.avg());
  }
}

std::string jsonRows(const std::vector<Row>& rows) {
  std::ostringstream os;
  os.precision(5);
  os << "[";
  for (std::size_t k = 0; k < rows.size(); ++k) {
    if (k) os << ",";
    os << "{\"method\":\"" << rows[k].method << "\",\"avg_nonocc_bad1\":" << 100 * rows[k].avg()
       << ",\"nonocc\":[";
    for (std::size_t i = 0; i < rows[k].nonocc.size(); ++i)
      os << (i ? "," : "") << 100 * rows[k].nonocc[i];
    os << "],\"all\":[";
    for (std::size_t i = 0; i < rows[k].all.size(); ++i)
      os << (i ? "," : "") << 100 * rows[k].all[i];
    os << "]}";
  }
  os << "]";
  return os.str();
}

struct Timing {
  double median_ms = 0;  ///< wall clock, median of the runs
  double min_ms = 0;     ///< wall clock, fastest run
  double cpu_ms = 0;     ///< process CPU time per run (all threads), median
};

double processCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}

template <class F>
Timing timeRuns(F&& f, int runs) {
  f();  // warm-up (first-touch of buffers)
  std::vector<double> t, c;
  for (int i = 0; i < runs; ++i) {
    const double c0 = processCpuMs();
    const auto t0 = std::chrono::steady_clock::now();
    f();
    t.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    c.push_back(processCpuMs() - c0);
  }
  std::sort(t.begin(), t.end());
  std::sort(c.begin(), c.end());
  return {t[t.size() / 2], t.front(), c[c.size() / 2]};
}

}  // namespace

int main(int argc, char** argv) {
  std::string data = F6D_BENCH_DATA_DIR;
  int runs = 21;
  bool json = false, do_acc = true, do_rad = true, do_speed = true;
  int speed_threads = 2;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--data" && i + 1 < argc)
      data = argv[++i];
    else if (a == "--runs" && i + 1 < argc)
      runs = std::max(15, std::atoi(argv[++i]));
    else if (a == "--json")
      json = true;
    else if (a == "--skip-accuracy")
      do_acc = false;
    else if (a == "--skip-radiometric")
      do_rad = false;
    else if (a == "--skip-speed")
      do_speed = false;
    else if (a == "--threads" && i + 1 < argc)
      speed_threads = std::max(1, std::atoi(argv[++i]));
    else {
      std::fprintf(stderr,
                   "usage: f6d-compare-stereo [--data DIR] [--runs N] [--skip-accuracy] "
                   "[--skip-radiometric] [--skip-speed] [--threads N] [--json]\n");
      return 2;
    }
  }
  std::printf("f6d-compare-stereo: compiler flags: %s\n", F6D_BENCH_COMPILER_FLAGS);
  std::printf(
      "  f6d ISA %s (chosen at run time; F6D_ISA overrides), OpenCV %s, hardware threads "
      "%u, load average %.2f\n",
      isaName(bestIsa()), CV_VERSION, std::thread::hardware_concurrency(), loadAverage());
  std::ostringstream js;
  js << "{\"compiler_flags\":\"" << F6D_BENCH_COMPILER_FLAGS << "\",\"isa\":\""
     << isaName(bestIsa()) << "\"";

  try {
    std::vector<SceneData> scenes;
    const fs::path mb = fs::path(data) / "middlebury_v2";
    if ((do_acc || do_rad) && fs::exists(mb)) {
      for (int i = 0; i < 6; ++i) {
        SceneData s;
        s.name = kScenes[i];
        const fs::path d = mb / kScenes[i];
        s.left = io::readGray8((d / "im2.png").string());
        s.right = io::readGray8((d / "im6.png").string());
        s.gt_left =
            groundTruthFromPng(io::readGray8((d / "disp2.png").string()), float(kScales[i]));
        if (fs::exists(d / "disp6.png"))
          s.gt_right =
              groundTruthFromPng(io::readGray8((d / "disp6.png").string()), float(kScales[i]));
        scenes.push_back(std::move(s));
      }
    } else if (do_acc || do_rad) {
      std::printf("  (no Middlebury data under %s: accuracy and radiometric parts skipped)\n",
                  mb.string().c_str());
      do_acc = do_rad = false;
    }
    setNumThreads(2);
    cv::setNumThreads(2);
    PostprocessWorkspace ws;

    // ---------------------------------------------------------------- (a) accuracy
    if (do_acc) {
      std::printf(
          "\n(a) Middlebury v2, %d disparities, masks of OpenCV's stereo test, border 10, "
          "pixels without disparity count as bad; tsukuba (no right GT): all known "
          "pixels non-occluded\n",
          kNumDisp);
      std::vector<Row> rows;
      Row ours{"f6d SGM accurate (c+g+xagg, 16p)", {}, {}};
      // The accurate preset without the aggregation (the preset before cross aggregation) and
      // with Mei 2011's larger supports (L1 34, L2 17, 4 iterations), same SGM parameters.
      Row plain{"f6d SGM census+grad, 16p", {}, {}};
      Row xmei{"f6d c+g+xagg Mei L34 4it, 16p", {}, {}};
      Row vote{"f6d accurate + region voting", {}, {}};
      Row census{"f6d SGM census 9x7, 8p, filled", {}, {}};
      Row mi{"f6d SGM HMI, 8p, filled", {}, {}};
      double t_ours = 0, t_plain = 0, t_mei = 0;
      auto msSince = [](std::chrono::steady_clock::time_point t0) {
        return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
            .count();
      };
      for (const auto& s : scenes) {
        auto t0 = std::chrono::steady_clock::now();
        StereoScores sc = runF6d<AccurateCost, 16>(s, s.right, accurateParams(),
                                                   AccurateCost(accurateAggregation()));
        t_ours += msSince(t0) / 6;
        ours.nonocc.push_back(sc.nonocc.bad1);
        ours.all.push_back(sc.all.bad1);
        t0 = std::chrono::steady_clock::now();
        sc = runF6d<CensusGradientCost, 16>(s, s.right, accurateParams(), CensusGradientCost());
        t_plain += msSince(t0) / 6;
        plain.nonocc.push_back(sc.nonocc.bad1);
        plain.all.push_back(sc.all.bad1);
        t0 = std::chrono::steady_clock::now();
        sc = runF6d<AccurateCost, 16>(s, s.right, accurateParams(), AccurateCost());
        t_mei += msSince(t0) / 6;
        xmei.nonocc.push_back(sc.nonocc.bad1);
        xmei.all.push_back(sc.all.bad1);
        sc = runAccurateVoting(s);
        vote.nonocc.push_back(sc.nonocc.bad1);
        vote.all.push_back(sc.all.bad1);
        SgmParams cp = accurateParams();
        sc = runF6d<CensusCost, 8>(s, s.right, cp, CensusCost());
        census.nonocc.push_back(sc.nonocc.bad1);
        census.all.push_back(sc.all.bad1);
        SgmParams mp = accurateParams();
        mp.p1 = MutualInformationCost::kDefaultP1;
        mp.p2 = MutualInformationCost::kDefaultP2;
        sc = runF6d<MutualInformationCost, 8>(s, s.right, mp, MutualInformationCost());
        mi.nonocc.push_back(sc.nonocc.bad1);
        mi.all.push_back(sc.all.bad1);
      }
      rows.push_back(ours);
      rows.push_back(plain);
      rows.push_back(xmei);
      rows.push_back(vote);
      rows.push_back(census);
      rows.push_back(mi);
      Row best_cv, hh4;
      for (int mode : {cv::StereoSGBM::MODE_SGBM, cv::StereoSGBM::MODE_HH,
                       cv::StereoSGBM::MODE_SGBM_3WAY, cv::StereoSGBM::MODE_HH4}) {
        Row r{std::string("OpenCV ") + modeName(mode) + " bs1, filled by f6d", {}, {}};
        for (const auto& s : scenes) {
          const DisparityImage d = opencvFilled(toMat(s.left), toMat(s.right), mode, true, ws);
          const StereoScores sc = evaluateDisparity(d, s.gt_left.view(), s.gt_right.view());
          r.nonocc.push_back(sc.nonocc.bad1);
          r.all.push_back(sc.all.bad1);
        }
        if (best_cv.nonocc.empty() || r.avg() < best_cv.avg()) best_cv = r;
        if (mode == cv::StereoSGBM::MODE_HH4) hh4 = r;
        rows.push_back(r);
      }
      // MODE_HH4 filled by Hirschmueller's plain median fill (the usual reference figures).
      Row hh4_median{"OpenCV HH4 bs1, median fill (reference)", {}, {}};
      for (const auto& s : scenes) {
        const DisparityImage d = opencvFilled(toMat(s.left), toMat(s.right),
                                              cv::StereoSGBM::MODE_HH4, true, ws, HoleFillParams());
        const StereoScores sc = evaluateDisparity(d, s.gt_left.view(), s.gt_right.view());
        hh4_median.nonocc.push_back(sc.nonocc.bad1);
        hh4_median.all.push_back(sc.all.bad1);
      }
      rows.push_back(hh4_median);
      printTable(rows);
      std::printf(
          "  time per pair (mean, matcher construction to disparity, %d threads): f6d accurate "
          "%.1f ms, census+grad %.1f ms, xagg Mei %.1f ms\n",
          numThreads(), t_ours, t_plain, t_mei);
      // Against the best OpenCV average and against MODE_HH4 (the reference mode): the ratio of
      // averages and the scenes f6d is lower on.
      auto compare = [&](const Row& ref, const std::string& name) {
        int better = 0;
        for (std::size_t i = 0; i < ours.nonocc.size(); ++i)
          better += ours.nonocc[i] < ref.nonocc[i];
        std::printf(
            "  f6d accurate vs %s: average %.2f %% vs %.2f %% (ratio %.2f), lower on %d of 6 "
            "scenes\n",
            name.c_str(), 100 * ours.avg(), 100 * ref.avg(), ours.avg() / ref.avg(), better);
        return better;
      };
      const int better = compare(best_cv, "best OpenCV (" + best_cv.method + ")");
      const int better_hh4 = compare(hh4, "OpenCV MODE_HH4");
      compare(hh4_median, "OpenCV MODE_HH4 with the median fill");
      js << ",\"accuracy\":{\"rows\":" << jsonRows(rows) << ",\"best_opencv\":\"" << best_cv.method
         << "\",\"ratio\":" << ours.avg() / best_cv.avg() << ",\"scenes_better\":" << better
         << ",\"ratio_hh4\":" << ours.avg() / hh4.avg() << ",\"scenes_better_hh4\":" << better_hh4
         << "}";
    }

    // ---------------------------------------------------------------- (b) radiometric
    if (do_rad) {
      std::printf(
          "\n(b) radiometric change of the right image: gain 0.75, gamma 0.8, offset "
          "+10, vignetting -30 %% in the corners (average bad-1 non-occluded, %%)\n");
      struct Rad {
        std::string name;
        double before = 0, after = 0;
      };
      std::vector<Rad> rad;
      auto f6dRun = [&](const std::string& name, auto make, SgmParams p, auto paths_tag) {
        constexpr int P = decltype(paths_tag)::value;
        Rad r{name};
        for (const auto& s : scenes) {
          const Image<std::uint8_t> changed = radiometricChange(s.right);
          r.before += runF6d<decltype(make()), P>(s, s.right, p, make()).nonocc.bad1 / 6;
          r.after += runF6d<decltype(make()), P>(s, changed, p, make()).nonocc.bad1 / 6;
        }
        rad.push_back(r);
      };
      SgmParams mp = accurateParams();
      mp.p1 = MutualInformationCost::kDefaultP1;
      mp.p2 = MutualInformationCost::kDefaultP2;
      f6dRun(
          "f6d census 9x7, 8 paths", [] { return CensusCost(); }, accurateParams(),
          std::integral_constant<int, 8>());
      f6dRun(
          "f6d HMI, 8 paths", [] { return MutualInformationCost(); }, mp,
          std::integral_constant<int, 8>());
      MiParams mc;
      mc.census_weight = 16;
      f6dRun(
          "f6d census+HMI, 8 paths", [mc] { return MutualInformationCost(mc); }, mp,
          std::integral_constant<int, 8>());
      f6dRun(
          "f6d census+gradient, 16 paths", [] { return CensusGradientCost(); }, accurateParams(),
          std::integral_constant<int, 16>());
      f6dRun(
          "f6d accurate (c+g+xagg), 16 paths", [] { return AccurateCost(accurateAggregation()); },
          accurateParams(), std::integral_constant<int, 16>());
      {
        // The paper's local method: hierarchical ZSSD (defaults, window 7, 3 levels), holes
        // filled as for the others (no right map: every hole is filled as a mismatch).
        Rad r{"f6d hierarchical ZSSD, filled"};
        HierarchicalZssdParams zp;
        zp.num_disparities = kNumDisp;
        HierarchicalZssd zssd(zp);
        PostprocessWorkspace pw;
        auto score = [&](const SceneData& sc, const Image<std::uint8_t>& right) {
          DisparityImage d;
          zssd.compute(sc.left, right, d);
          fillHoles(d, nullptr, HoleFillParams(), pw);
          return evaluateDisparity(d, sc.gt_left.view(), sc.gt_right.view()).nonocc.bad1;
        };
        for (const auto& sc : scenes) {
          r.before += score(sc, sc.right) / 6;
          r.after += score(sc, radiometricChange(sc.right)) / 6;
        }
        rad.push_back(r);
      }
      for (int mode : {cv::StereoSGBM::MODE_SGBM, cv::StereoSGBM::MODE_HH4}) {
        Rad r{std::string("OpenCV ") + modeName(mode) + " bs1"};
        for (const auto& s : scenes) {
          const Image<std::uint8_t> changed = radiometricChange(s.right);
          r.before += evaluateDisparity(opencvFilled(toMat(s.left), toMat(s.right), mode, true, ws),
                                        s.gt_left.view(), s.gt_right.view())
                          .nonocc.bad1 /
                      6;
          r.after += evaluateDisparity(opencvFilled(toMat(s.left), toMat(changed), mode, true, ws),
                                       s.gt_left.view(), s.gt_right.view())
                         .nonocc.bad1 /
                     6;
        }
        rad.push_back(r);
      }
      js << ",\"radiometric\":[";
      for (std::size_t i = 0; i < rad.size(); ++i) {
        std::printf("  %-32s %6.2f -> %6.2f  (%+.2f points)\n", rad[i].name.c_str(),
                    100 * rad[i].before, 100 * rad[i].after, 100 * (rad[i].after - rad[i].before));
        js << (i ? "," : "") << "{\"method\":\"" << rad[i].name
           << "\",\"before\":" << 100 * rad[i].before << ",\"after\":" << 100 * rad[i].after << "}";
      }
      js << "]";
    }

    // ---------------------------------------------------------------- (c) speed
    if (do_speed) {
      const int W = 1628, H = 400, D = 128;
      // A rendered cylindrical rectified pair of the intersection scene (the paper's setting).
      const auto phys = sim::defaultRig();
      const auto rig = sim::cylindricalRig(phys, W, H);
      sim::RenderOptions ro;
      ro.supersampling = 2;
      sim::StereoRenderer<Cylindrical<double>> renderer(rig, sim::defaultPhotometric(), ro);
      const auto scene = sim::intersectionScene();
      sim::StereoFrame frame;
      renderer.render(scene.scene, 1.0, frame, 1);
      const Image<std::uint8_t>& l = frame.left;
      const Image<std::uint8_t>& r = frame.right;
      setNumThreads(speed_threads);
      cv::setNumThreads(speed_threads);
      std::printf(
          "\n(c) speed: rendered cylindrical pair %dx%d, %d disparities, f6d threads %d, "
          "OpenCV threads %d, median of %d runs (wall clock), load average %.2f\n",
          W, H, D, numThreads(), cv::getNumThreads(), runs, loadAverage());
      DisparityImage d;
      SemiGlobalMatcher<CensusCost, 8> s8;
      SemiGlobalMatcher<CensusCost, 16> s16;
      const Timing t8 = timeRuns([&] { s8.compute(l, r, 0, D, d); }, runs);
      const double valid8 = double(d.countValid()) / double(W * H);
      const Timing t16 = timeRuns([&] { s16.compute(l, r, 0, D, d); }, runs);
      const cv::Mat lm = toMat(l), rm = toMat(r);
      cv::Mat out;
      auto sgbm = makeSgbm(cv::StereoSGBM::MODE_SGBM, D, 3);
      const Timing tsgbm = timeRuns([&] { sgbm->compute(lm, rm, out); }, runs);
      auto hh = makeSgbm(cv::StereoSGBM::MODE_HH, D, 3);
      const Timing thh = timeRuns([&] { hh->compute(lm, rm, out); }, std::max(15, runs / 2));
      auto sgbm3 = makeSgbm(cv::StereoSGBM::MODE_SGBM_3WAY, D, 3);
      const Timing tsgbm3 = timeRuns([&] { sgbm3->compute(lm, rm, out); }, runs);
      auto hh4 = makeSgbm(cv::StereoSGBM::MODE_HH4, D, 3);
      const Timing thh4 = timeRuns([&] { hh4->compute(lm, rm, out); }, std::max(15, runs / 2));
      auto bm = cv::StereoBM::create(D, 15);
      const Timing tbm = timeRuns([&] { bm->compute(lm, rm, out); }, runs);
      const std::size_t ws8 = s8.workspaceBytes(), ws16 = s16.workspaceBytes();
      auto line = [](const char* name, const Timing& t) {
        std::printf("  %-30s median %7.1f ms  min %7.1f ms  CPU %7.1f ms/frame\n", name,
                    t.median_ms, t.min_ms, t.cpu_ms);
      };
      line("f6d SGM census 9x7, 8 paths", t8);
      line("f6d SGM census 9x7, 16 paths", t16);
      line("OpenCV MODE_SGBM (1 thread)", tsgbm);
      line("OpenCV MODE_HH (1 thread)", thh);
      line("OpenCV MODE_SGBM_3WAY (parallel)", tsgbm3);
      line("OpenCV MODE_HH4 (parallel)", thh4);
      line("OpenCV StereoBM 15x15", tbm);
      std::printf(
          "  f6d 8 paths: %.1f %% matched, workspace %.1f MB; 16 paths: workspace %.1f MB\n",
          100 * valid8, double(ws8) / 1e6, double(ws16) / 1e6);
      std::printf(
          "  ratios (median wall): MODE_SGBM / f6d-8 %.2fx, MODE_HH / f6d-8 %.2fx, "
          "MODE_HH / f6d-16 %.2fx, StereoBM / f6d-8 %.2fx\n",
          tsgbm.median_ms / t8.median_ms, thh.median_ms / t8.median_ms,
          thh.median_ms / t16.median_ms, tbm.median_ms / t8.median_ms);
      std::printf("  ratios (min wall):    MODE_SGBM / f6d-8 %.2fx, MODE_HH / f6d-8 %.2fx\n",
                  tsgbm.min_ms / t8.min_ms, thh.min_ms / t8.min_ms);
      std::printf(
          "  against the parallel modes (same thread count): MODE_SGBM_3WAY / f6d-8 %.2fx, "
          "MODE_HH4 / f6d-16 %.2fx, MODE_HH4 / f6d-8 %.2fx (MODE_SGBM and MODE_HH use one "
          "thread: their ratios compare single-threaded OpenCV with f6d on %d threads)\n",
          tsgbm3.median_ms / t8.median_ms, thh4.median_ms / t16.median_ms,
          thh4.median_ms / t8.median_ms, numThreads());
      std::printf("  load average at the end %.2f (other work on the machine inflates times)\n",
                  loadAverage());
      js << ",\"speed\":{\"width\":" << W << ",\"height\":" << H << ",\"disparities\":" << D
         << ",\"threads\":" << numThreads() << ",\"runs\":" << runs
         << ",\"f6d_census8_ms\":" << t8.median_ms << ",\"f6d_census8_min_ms\":" << t8.min_ms
         << ",\"f6d_census16_ms\":" << t16.median_ms << ",\"f6d_census16_min_ms\":" << t16.min_ms
         << ",\"opencv_sgbm_ms\":" << tsgbm.median_ms << ",\"opencv_hh_ms\":" << thh.median_ms
         << ",\"opencv_bm_ms\":" << tbm.median_ms << ",\"opencv_sgbm_3way_ms\":" << tsgbm3.median_ms
         << ",\"opencv_hh4_ms\":" << thh4.median_ms
         << ",\"ratio_sgbm\":" << tsgbm.median_ms / t8.median_ms
         << ",\"ratio_hh\":" << thh.median_ms / t8.median_ms << ",\"workspace8_bytes\":" << ws8
         << ",\"workspace16_bytes\":" << ws16 << ",\"load_average\":" << loadAverage() << "}";
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "f6d-compare-stereo: error: %s\n", e.what());
    return 1;
  }
  js << "}";
  if (json) std::printf("%s\n", js.str().c_str());
  return 0;
}
