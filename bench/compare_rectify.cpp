// f6d-compare-rectify: f6d::remap (fixed-point table of a RectificationMap) against OpenCV's
// cv::remap with its fastest fixed-point maps (CV_16SC2 + CV_16UC1 from cv::convertMaps of the
// same float maps, INTER_LINEAR, BORDER_CONSTANT 0) on the same images in the same run.
//
// Images: the paper's fisheye rig (sim::defaultRig, 1628 x 1236, equidistant f = 500 px)
// rendered on the intersection scene, rectified to the default 1628 x 400 cylinder (150 x 25
// degrees), both cameras per call. --synthetic uses smoothed random images instead.
// Per thread count (1 and 2; cv::setNumThreads and f6d::setNumThreads set alike) every
// repetition times OpenCV and each f6d kernel this CPU can run once, interleaved; medians of
// --repeats runs (default 51) are printed with the ratio OpenCV / f6d. Also: the table build
// time (median of 7), the output difference between the two libraries and of each against the
// exact float bilinear interpolation, the load average before and after, the compiler flags.
// --accuracy also renders the scene straight through the virtual cameras and reports
// |remapped - direct| (mean, percentiles) for the paper's fisheye and for one of twice its
// resolution (slow: renders 3256 x 2472).
// --images DIR writes the pictures of docs/rectification.md (half or quarter size PNGs): the
// left fisheye image, the rectified pair stacked with epipolar lines, and planar versus
// cylindrical rectification at 1628 columns (the paper's Fig. 6 versus Fig. 8).
// With --json the last line is a one-line JSON summary.
//
// Usage: f6d-compare-rectify [--json] [--repeats R] [--synthetic] [--accuracy] [--images DIR]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "bench_info.hpp"
#include "compare_common.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#if __has_include(<stb_image.h>) && __has_include(<stb_image_write.h>)
#include "f6d/io/image_io.hpp"
#define F6D_COMPARE_HAVE_IO 1
#else
#define F6D_COMPARE_HAVE_IO 0
#endif
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"

namespace {

using f6d::bench::Clock;
using Fisheye = f6d::Equidistant<double>;
using Map = f6d::RectificationMap<Fisheye>;

using f6d::bench::median;
using f6d::bench::msSince;
using f6d::bench::wrap;
std::string loadAverage() {
  return f6d::bench::loadAverageText();
}

struct Diff {
  double max = 0, mean = 0;
  long differing = 0;
};

/// |a - b| over the pixels valid in `mask`.
template <class A, class B>
Diff diff(const A& a, const B& b, f6d::ImageView<const std::uint8_t> mask) {
  Diff d;
  long n = 0;
  for (int y = 0; y < mask.height(); ++y)
    for (int x = 0; x < mask.width(); ++x) {
      if (!mask(x, y)) continue;
      const double e = std::abs(double(a(x, y)) - double(b(x, y)));
      d.max = std::max(d.max, e);
      d.mean += e;
      d.differing += e != 0.0;
      ++n;
    }
  d.mean /= double(std::max(1L, n));
  return d;
}

/// Exact float bilinear interpolation of src at the float map positions (the reference both
/// fixed-point implementations approximate).
f6d::Image<double> floatBilinear(const f6d::Image<std::uint8_t>& src, const f6d::Image<float>& mx,
                                 const f6d::Image<float>& my) {
  f6d::Image<double> out(mx.width(), mx.height(), 0.0);
  for (int y = 0; y < mx.height(); ++y)
    for (int x = 0; x < mx.width(); ++x) {
      const double sx = mx(x, y), sy = my(x, y);
      if (sx < 0 || sy < 0) continue;
      const int x0 = std::min(static_cast<int>(sx), src.width() - 2);
      const int y0 = std::min(static_cast<int>(sy), src.height() - 2);
      const double ax = sx - x0, ay = sy - y0;
      out(x, y) = (1 - ay) * ((1 - ax) * src(x0, y0) + ax * src(x0 + 1, y0)) +
                  ay * ((1 - ax) * src(x0, y0 + 1) + ax * src(x0 + 1, y0 + 1));
    }
  return out;
}

f6d::sim::StereoPhotometric plainPhotometric() {
  f6d::sim::Photometric p;
  return {p, p};
}

void renderPair(const f6d::StereoRig<Fisheye>& rig, f6d::sim::StereoFrame& frame,
                int supersampling) {
  const auto scene = f6d::sim::intersectionScene();
  f6d::sim::FrameSpec spec;
  spec.time = 1.0;
  spec.T_world_vehicle = scene.scene.ego.pose(spec.time);
  f6d::sim::RenderOptions opt;
  opt.supersampling = supersampling;
  opt.gt_left = opt.gt_right = f6d::sim::kGtNone;
  f6d::sim::StereoRenderer<Fisheye> r(rig, plainPhotometric(), opt);
  r.render(scene.scene, spec, frame);
}

struct Accuracy {
  std::string rig;
  double mean = 0, median = 0, p90 = 0, p99 = 0;
};

/// |remapped - direct| over the left image (see the file comment).
Accuracy accuracy(double scale) {
  f6d::sim::DefaultRigOptions ro;
  ro.scale = scale;
  const auto rig = f6d::sim::defaultRig(ro);
  const Map m(rig);
  f6d::sim::StereoFrame ff, fd;
  renderPair(rig, ff, 2);
  Eigen::Isometry3d T_lr = Eigen::Isometry3d::Identity();
  T_lr.translation() = Eigen::Vector3d(m.baseline(), 0, 0);
  const f6d::StereoRig<f6d::Cylindrical<double>> vr(m.camera(), m.camera(), m.size(), T_lr,
                                                    m.T_vehicle_rect());
  const auto scene = f6d::sim::intersectionScene();
  f6d::sim::FrameSpec spec;
  spec.time = 1.0;
  spec.T_world_vehicle = scene.scene.ego.pose(spec.time);
  f6d::sim::RenderOptions opt;
  opt.supersampling = 2;
  opt.gt_left = opt.gt_right = f6d::sim::kGtNone;
  f6d::sim::StereoRenderer<f6d::Cylindrical<double>> direct(vr, plainPhotometric(), opt);
  direct.render(scene.scene, spec, fd);
  f6d::Image<std::uint8_t> rl(m.size());
  m.remap(f6d::StereoSide::kLeft, ff.left, rl);
  std::vector<double> d;
  for (int y = 0; y < m.size().height; ++y)
    for (int x = 0; x < m.size().width; ++x)
      if (m.validMask(f6d::StereoSide::kLeft)(x, y))
        d.push_back(std::abs(double(rl(x, y)) - fd.left(x, y)));
  std::sort(d.begin(), d.end());
  Accuracy a;
  std::ostringstream os;
  os << rig.image_size.width << "x" << rig.image_size.height << " f=" << rig.left.fx();
  a.rig = os.str();
  for (double v : d) a.mean += v;
  a.mean /= double(d.size());
  a.median = d[d.size() / 2];
  a.p90 = d[d.size() * 9 / 10];
  a.p99 = d[d.size() * 99 / 100];
  return a;
}

/// Box-filtered downscale by an integer factor k.
f6d::Image<std::uint8_t> shrink(f6d::ImageView<const std::uint8_t> src, int k) {
  f6d::Image<std::uint8_t> out(src.width() / k, src.height() / k);
  for (int y = 0; y < out.height(); ++y)
    for (int x = 0; x < out.width(); ++x) {
      int sum = 0;
      for (int j = 0; j < k; ++j)
        for (int i = 0; i < k; ++i) sum += src(k * x + i, k * y + j);
      out(x, y) = static_cast<std::uint8_t>((sum + k * k / 2) / (k * k));
    }
  return out;
}

/// Grey to RGB with horizontal lines every `step` rows (alternating colours).
f6d::Image<f6d::Rgb8> withLines(f6d::ImageView<const std::uint8_t> a, int step) {
  f6d::Image<f6d::Rgb8> out(a.width(), a.height());
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) {
      const std::uint8_t g = a(x, y);
      out(x, y) = {g, g, g};
      if (y % step == step / 2)
        out(x, y) = (y / step) % 2 ? f6d::Rgb8{255, 60, 40} : f6d::Rgb8{40, 230, 60};
    }
  return out;
}

#if F6D_COMPARE_HAVE_IO
/// Writes the pictures of docs/rectification.md into dir (see the file comment).
void writeImages(const std::string& dir, const f6d::StereoRig<Fisheye>& rig, const Map& m,
                 const f6d::Image<std::uint8_t>& left, const f6d::Image<std::uint8_t>& right) {
  f6d::Image<std::uint8_t> rl(m.size()), rr(m.size());
  m.remap(left, right, rl, rr);
  // The pair at a third of the size (a PNG under 200 KB), lines every 16 rows.
  const f6d::Image<std::uint8_t> sl = shrink(rl, 3), sr = shrink(rr, 3);
  f6d::Image<std::uint8_t> pair(sl.width(), 2 * sl.height() + 4, 255);
  for (int y = 0; y < sl.height(); ++y)
    for (int x = 0; x < sl.width(); ++x) {
      pair(x, y) = sl(x, y);
      pair(x, y + sl.height() + 4) = sr(x, y);
    }
  f6d::Image<f6d::Rgb8> lined = withLines(pair, 16);
  for (int y = sl.height(); y < sl.height() + 4; ++y)
    for (int x = 0; x < sl.width(); ++x) lined(x, y) = {255, 255, 255};
  for (int y = sl.height() + 4; y < pair.height(); ++y)
    for (int x = 0; x < sl.width(); ++x) {
      const int yy = y - sl.height() - 4;
      const std::uint8_t g = pair(x, y);
      lined(x, y) = {g, g, g};
      if (yy % 16 == 8)
        lined(x, y) = (yy / 16) % 2 ? f6d::Rgb8{255, 60, 40} : f6d::Rgb8{40, 230, 60};
    }
  f6d::io::writeImage(dir + "/rectify_pair.png", lined);
  f6d::io::writeImage(dir + "/rectify_fisheye_left.png", shrink(left, 4));
  // Planar rectification of the same image at the same 1628 x 400 and 150 degrees (Fig. 6).
  f6d::RectificationOptions po;
  po.hfov_deg = 150;
  const f6d::RectificationMap<Fisheye, f6d::Pinhole<double>> planar(rig, po);
  f6d::Image<std::uint8_t> pl(planar.size());
  planar.remap(f6d::StereoSide::kLeft, left, pl);
  f6d::io::writeImage(dir + "/rectify_planar_left.png", shrink(pl, 2));
  f6d::io::writeImage(dir + "/rectify_cylindrical_left.png", shrink(rl, 2));
  std::printf("pictures written to %s\n", dir.c_str());
}

#else
void writeImages(const std::string&, const f6d::StereoRig<Fisheye>&, const Map&,
                 const f6d::Image<std::uint8_t>&, const f6d::Image<std::uint8_t>&) {
  std::printf("--images: built without f6d::io (stb), no pictures written\n");
}
#endif

}  // namespace

int main(int argc, char** argv) {
  bool json = false, synthetic = false, with_accuracy = false;
  std::string image_dir;
  int repeats = 51;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) {
      json = true;
    } else if (!std::strcmp(argv[i], "--synthetic")) {
      synthetic = true;
    } else if (!std::strcmp(argv[i], "--accuracy")) {
      with_accuracy = true;
    } else if (!std::strcmp(argv[i], "--images") && i + 1 < argc) {
      image_dir = argv[++i];
    } else if (!std::strcmp(argv[i], "--repeats") && i + 1 < argc) {
      repeats = std::max(15, std::atoi(argv[++i]));
    } else {
      std::fprintf(stderr,
                   "usage: %s [--json] [--repeats R>=15] [--synthetic] [--accuracy] "
                   "[--images DIR]\n",
                   argv[0]);
      return 2;
    }
  }
  const std::string load_before = loadAverage();
  std::printf("f6d-compare-rectify: f6d::remap vs cv::remap (CV_16SC2 + CV_16UC1, INTER_LINEAR)\n");
  std::printf("compiler flags: %s\n", F6D_BENCH_COMPILER_FLAGS);
  std::printf("OpenCV %s; f6d kernels usable:", CV_VERSION);
  for (f6d::Isa k : f6d::usableIsas()) std::printf(" %s", f6d::isaName(k));
  std::printf(" (auto = %s)\n", f6d::isaName(f6d::bestIsa()));
  std::printf("f6d Isa in use: %s (chosen at run time: f6d::bestIsa(), F6D_ISA overrides)\n",
              f6d::isaName(f6d::bestIsa()));
  std::printf("load average before: %s (2 cores shared with other jobs)\n", load_before.c_str());

  const auto rig = f6d::sim::defaultRig();
  // Table build time, 1 and 2 threads: wall median [min] of 11 and process CPU median.
  double build_ms[2] = {0, 0}, build_min[2] = {0, 0}, build_cpu[2] = {0, 0};
  for (int t = 1; t <= 2; ++t) {
    f6d::setNumThreads(t);
    std::vector<double> b, c;
    for (int r = 0; r < 11; ++r) {
      const std::clock_t c0 = std::clock();
      b.push_back(Map(rig).buildMilliseconds());
      c.push_back(1000.0 * double(std::clock() - c0) / CLOCKS_PER_SEC);
    }
    build_ms[t - 1] = median(b);
    build_min[t - 1] = *std::min_element(b.begin(), b.end());
    build_cpu[t - 1] = median(c);
  }
  f6d::setNumThreads(2);
  const Map m(rig);
  std::printf(
      "rig %dx%d -> %dx%d cylindrical (%.0f x %.0f deg); table build (both cameras), wall "
      "median [min] of 11 / CPU: %.1f [%.1f] / %.1f ms (1 thread), %.1f [%.1f] / %.1f ms "
      "(2 threads); %.1f MB per table\n",
      rig.image_size.width, rig.image_size.height, m.size().width, m.size().height,
      m.options().hfov_deg, m.options().vfov_deg, build_ms[0], build_min[0], build_cpu[0],
      build_ms[1], build_min[1], build_cpu[1], m.table(f6d::StereoSide::kLeft).bytes() / 1e6);

  // Source images.
  f6d::Image<std::uint8_t> src[2];
  if (synthetic) {
    std::mt19937 rng(1);
    for (auto& s : src) {
      s.resize(rig.image_size);
      cv::Mat noise(s.height(), s.width(), CV_8UC1);
      cv::randu(noise, 0, 256);
      cv::GaussianBlur(noise, wrap(s), cv::Size(5, 5), 1.2);
    }
  } else {
    f6d::sim::StereoFrame frame;
    renderPair(rig, frame, 1);
    src[0] = frame.left;
    src[1] = frame.right;
  }
  std::printf("images: %s\n", synthetic ? "smoothed random noise" : "rendered intersection scene");
  if (!image_dir.empty()) writeImages(image_dir, rig, m, src[0], src[1]);

  // Float maps -> OpenCV fixed-point maps.
  f6d::Image<float> mx[2], my[2];
  cv::Mat cv_map1[2], cv_map2[2];
  for (int s = 0; s < 2; ++s) {
    m.sourceMaps(static_cast<f6d::StereoSide>(s), mx[s], my[s]);
    cv::convertMaps(wrap(mx[s]), wrap(my[s]), cv_map1[s], cv_map2[s], CV_16SC2);
  }
  f6d::Image<std::uint8_t> ours[2], theirs[2];
  cv::Mat cv_out[2];
  for (int s = 0; s < 2; ++s) {
    ours[s].resize(m.size());
    theirs[s].resize(m.size());
    cv_out[s] = wrap(theirs[s]);
  }
  const auto runCv = [&] {
    for (int s = 0; s < 2; ++s)
      cv::remap(wrap(src[s]), cv_out[s], cv_map1[s], cv_map2[s], cv::INTER_LINEAR,
                cv::BORDER_CONSTANT, cv::Scalar(0));
  };
  const std::vector<f6d::Isa> kernels = f6d::usableIsas();
  const auto runF6d = [&](f6d::Isa k) { m.remap(src[0], src[1], ours[0], ours[1], 0, k); };

  // Wall time (median and minimum) and process CPU time (all threads, median) per call.
  struct Timing {
    double median = 0, min = 0, cpu = 0;
  };
  struct Row {
    int threads;
    int cv_threads;
    Timing cv;
    std::vector<Timing> f6d;  // per kernel
  };
  const auto summarise = [](const std::vector<double>& wall, const std::vector<double>& cpu) {
    Timing t;
    t.median = median(wall);
    t.min = *std::min_element(wall.begin(), wall.end());
    t.cpu = median(cpu);
    return t;
  };
  const auto timed = [](auto&& fn, double& wall, double& cpu) {
    const std::clock_t c0 = std::clock();
    const auto t0 = Clock::now();
    fn();
    wall = msSince(t0);
    cpu = 1000.0 * double(std::clock() - c0) / CLOCKS_PER_SEC;
  };
  std::vector<Row> rows;
  for (int t : {1, 2}) {
    cv::setNumThreads(t);
    f6d::setNumThreads(t);
    std::vector<double> cw, cc;
    std::vector<std::vector<double>> kw(kernels.size()), kc(kernels.size());
    for (int r = 0; r < repeats + 3; ++r) {
      double w = 0, c = 0;
      timed(runCv, w, c);
      if (r >= 3) cw.push_back(w), cc.push_back(c);  // 3 warm-up runs
      for (std::size_t k = 0; k < kernels.size(); ++k) {
        timed([&] { runF6d(kernels[k]); }, w, c);
        if (r >= 3) kw[k].push_back(w), kc[k].push_back(c);
      }
    }
    Row row{f6d::numThreads(), cv::getNumThreads(), summarise(cw, cc), {}};
    for (std::size_t k = 0; k < kernels.size(); ++k) row.f6d.push_back(summarise(kw[k], kc[k]));
    rows.push_back(row);
  }

  std::printf(
      "\nremap of both images (2 x %dx%d from %dx%d), %d runs each, interleaved; wall "
      "median [min] / process CPU median, ms:\n",
      m.size().width, m.size().height, rig.image_size.width, rig.image_size.height, repeats);
  std::printf("  %-8s %-11s %-24s", "threads", "cv threads", "cv::remap");
  for (auto k : kernels) std::printf(" %-24s", f6d::isaName(k));
  std::printf(" ratio cv/f6d(auto)\n");
  const std::size_t best = static_cast<std::size_t>(
      std::find(kernels.begin(), kernels.end(), m.isa()) - kernels.begin());
  const auto cell = [](const Timing& t) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3f [%.3f] / %.3f", t.median, t.min, t.cpu);
    return std::string(buf);
  };
  for (const Row& r : rows) {
    std::printf("  %-8d %-11d %-24s", r.threads, r.cv_threads, cell(r.cv).c_str());
    for (const Timing& v : r.f6d) std::printf(" %-24s", cell(v).c_str());
    std::printf(" %.2f\n", r.cv.median / r.f6d[best].median);
  }
  for (const Row& r : rows) {
    std::printf("  ratios cv/f6d at %d thread(s), wall median (min; CPU):", r.threads);
    for (std::size_t k = 0; k < kernels.size(); ++k)
      std::printf(" %s %.2f (%.2f; %.2f)", f6d::isaName(kernels[k]), r.cv.median / r.f6d[k].median,
                  r.cv.min / r.f6d[k].min, r.cv.cpu / std::max(1e-9, r.f6d[k].cpu));
    std::printf("\n");
  }

  // Output agreement (auto kernel, last run), over pixels valid in the table.
  runCv();
  runF6d(m.isa());
  Diff d_lib, d_ours, d_cv;
  for (int s = 0; s < 2; ++s) {
    const auto mask = m.validMask(static_cast<f6d::StereoSide>(s));
    const f6d::Image<double> exact = floatBilinear(src[s], mx[s], my[s]);
    const Diff a = diff(ours[s], theirs[s], mask), b = diff(ours[s], exact, mask),
               c = diff(theirs[s], exact, mask);
    d_lib.max = std::max(d_lib.max, a.max);
    d_lib.mean += a.mean / 2;
    d_lib.differing += a.differing;
    d_ours.max = std::max(d_ours.max, b.max);
    d_ours.mean += b.mean / 2;
    d_cv.max = std::max(d_cv.max, c.max);
    d_cv.mean += c.mean / 2;
  }
  std::printf(
      "\noutputs: max |f6d - cv| %.0f grey levels (mean %.3f, %ld pixels differ; f6d "
      "uses 1/128 px, OpenCV 1/32 px)\n",
      d_lib.max, d_lib.mean, d_lib.differing);
  std::printf("vs exact float bilinear: f6d max %.3f mean %.3f; OpenCV max %.3f mean %.3f\n",
              d_ours.max, d_ours.mean, d_cv.max, d_cv.mean);

  std::vector<Accuracy> acc;
  if (with_accuracy) {
    std::printf(
        "\nrendered accuracy |remap(fisheye render) - render through the virtual camera|, "
        "left image, 1628x400:\n");
    for (double scale : {1.0, 2.0}) {
      acc.push_back(accuracy(scale));
      const Accuracy& a = acc.back();
      std::printf("  fisheye %s px: mean %.2f, median %.0f, p90 %.0f, p99 %.0f grey levels\n",
                  a.rig.c_str(), a.mean, a.median, a.p90, a.p99);
    }
  }
  const std::string load_after = loadAverage();
  std::printf("load average after: %s\n", load_after.c_str());

  if (json) {
    std::printf(
        "{\"tool\":\"f6d-compare-rectify\",\"flags\":\"%s\",\"images\":\"%s\","
        "\"repeats\":%d,\"build_ms_1t\":%.2f,\"build_ms_2t\":%.2f,\"build_min_ms_2t\":%.2f,"
        "\"auto_kernel\":\"%s\"",
        F6D_BENCH_COMPILER_FLAGS, synthetic ? "synthetic" : "rendered", repeats, build_ms[0],
        build_ms[1], build_min[1], f6d::isaName(m.isa()));
    for (const Row& r : rows) {
      std::printf(",\"t%d\":{\"cv_threads\":%d,\"cv_ms\":%.4f,\"cv_min_ms\":%.4f", r.threads,
                  r.cv_threads, r.cv.median, r.cv.min);
      for (std::size_t k = 0; k < kernels.size(); ++k)
        std::printf(",\"%s_ms\":%.4f,\"%s_min_ms\":%.4f", f6d::isaName(kernels[k]), r.f6d[k].median,
                    f6d::isaName(kernels[k]), r.f6d[k].min);
      std::printf(",\"ratio_auto\":%.3f}", r.cv.median / r.f6d[best].median);
    }
    std::printf(",\"max_diff_vs_cv\":%.0f,\"max_err_vs_float\":%.3f,\"cv_max_err_vs_float\":%.3f",
                d_lib.max, d_ours.max, d_cv.max);
    for (const Accuracy& a : acc)
      std::printf(",\"accuracy_%s\":{\"mean\":%.3f,\"median\":%.1f,\"p90\":%.1f,\"p99\":%.1f}",
                  a.rig.substr(0, a.rig.find(' ')).c_str(), a.mean, a.median, a.p90, a.p99);
    std::printf(",\"load_before\":\"%s\",\"load_after\":\"%s\"}\n", load_before.c_str(),
                load_after.c_str());
  }
  return 0;
}
