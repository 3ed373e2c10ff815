// f6d-track: 6D Vision over a recorded fisheye stereo sequence (features, KLT with prediction,
// per-feature disparity, ego-motion, a bank of 6D Kalman filters per feature, moving objects).
//
//   f6d-track --rig RIG.yaml --left 'DIR/left_*.png' --right 'DIR/right_*.png'
//             (--fps F | --times FILE) [--odometry FILE] --out DIR [options]
//
// Writes DIR/objects.json (per frame: index, time, the ego-motion, objects with id, position
// and velocity over ground in the paper's vehicle frame of that frame, number of vectors,
// covariances, predicted position, time to collision, closest approach), DIR/features_NNNNNN.csv
// (per frame: id, pixel, disparity, state, standard deviations, age, updates, chosen filter),
// DIR/frame_NNNNNN.png (the rectified left image with arrows to each feature's predicted
// position in 0.5 s, coloured by distance, red near, green far; objects boxed) and
// DIR/birdseye_NNNNNN.png (top view of features, objects and the ego path). Exit codes: 0
// success, 1 error (message names the input), 2 bad usage.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

#include "f6d/core/atomic_file.hpp"
#include "f6d/core/error.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/vision/six_d_vision.hpp"
#include "f6d/viz/draw.hpp"
#include "f6d/viz/motion.hpp"
#include "tool_args.hpp"
#include "tool_rig.hpp"

using namespace f6d;

namespace {

const char* kUsage =
    R"(usage: f6d-track --rig RIG.yaml --left PATTERN --right PATTERN (--fps F | --times FILE)
                 --out DIR [options]
6D Vision over a fisheye stereo sequence: every feature's position and velocity over ground
(vehicle frame: x left, y up, z forward) and the moving objects of every frame.

  --rig FILE          rig file: fisheye6d (YAML), Kalibr camchain, OpenCV YAML or basalt JSON
  --left PATTERN      left images, a glob pattern in quotes ('DIR/left_*.png'), sorted by name
  --right PATTERN     right images, as many as left ones
  --fps F             frame rate (time of frame k = k / F)
  --times FILE        one time stamp (s) per frame, one per line, increasing
  --odometry FILE     per frame one line "speed yaw_rate" (m/s, rad/s; positive yaw turns left)
  --out DIR           output folder (created)
  --measurement M     cylindrical (default: the full model, Eq. 5) or virtual-pinhole (the
                      paper's approximation)
  --features N        feature budget (default 5000)
  --pictures EVERY    write the pictures of every EVERY-th frame (default 1; 0: none)
  --threads N         threads (default: all cores or F6D_NUM_THREADS)
  -h, --help          this text
)";

const tools::CommandLine kCli("f6d-track", kUsage);

struct Options {
  std::string rig, left, right, times, odometry, out;
  double fps = 0;
  std::string measurement = "cylindrical";
  int features = 5000;
  int pictures = 1;
  int threads = 0;
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") kCli.printUsage();
    if (a == "--rig")
      o.rig = kCli.value(a, argc, argv, i);
    else if (a == "--left")
      o.left = kCli.value(a, argc, argv, i);
    else if (a == "--right")
      o.right = kCli.value(a, argc, argv, i);
    else if (a == "--fps")
      o.fps = kCli.toDouble(a, kCli.value(a, argc, argv, i));
    else if (a == "--times")
      o.times = kCli.value(a, argc, argv, i);
    else if (a == "--odometry")
      o.odometry = kCli.value(a, argc, argv, i);
    else if (a == "--out")
      o.out = kCli.value(a, argc, argv, i);
    else if (a == "--measurement")
      o.measurement = kCli.value(a, argc, argv, i);
    else if (a == "--features")
      o.features = kCli.toInt(a, kCli.value(a, argc, argv, i));
    else if (a == "--pictures")
      o.pictures = kCli.toInt(a, kCli.value(a, argc, argv, i));
    else if (a == "--threads")
      o.threads = kCli.toInt(a, kCli.value(a, argc, argv, i));
    else
      kCli.usageError("unknown option '" + a + "'");
  }
  if (o.rig.empty()) kCli.usageError("--rig is required");
  if (o.left.empty() || o.right.empty()) kCli.usageError("--left and --right are required");
  if (o.out.empty()) kCli.usageError("--out is required");
  if ((o.fps > 0) == !o.times.empty()) kCli.usageError("give exactly one of --fps and --times");
  if (o.times.empty() && !(o.fps > 0 && std::isfinite(o.fps)))
    kCli.usageError("--fps must be positive");
  if (o.measurement != "cylindrical" && o.measurement != "virtual-pinhole")
    kCli.usageError("--measurement must be cylindrical or virtual-pinhole, got '" + o.measurement +
                    "'");
  if (o.features < 16 || o.features > 10000) kCli.usageError("--features must be in [16, 10000]");
  if (o.pictures < 0) kCli.usageError("--pictures must be >= 0");
  if (o.threads < 0) kCli.usageError("--threads must be >= 0");
  return o;
}

/// Numbers of a text file, `per_line` per non-empty line ('#' starts a comment).
std::vector<std::vector<double>> readTable(const std::string& path, int per_line) {
  std::ifstream in(path);
  if (!in) throw IoError("cannot read '" + path + "'");
  std::vector<std::vector<double>> rows;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ss(line);
    std::vector<double> row;
    std::string tok;
    while (ss >> tok) {
      char* end = nullptr;
      const double v = std::strtod(tok.c_str(), &end);
      if (!end || *end != '\0' || !std::isfinite(v))
        throw FormatError("'" + path + "' line " + std::to_string(lineno) +
                          ": not a finite number: '" + tok + "'");
      row.push_back(v);
    }
    if (row.empty()) continue;
    if (int(row.size()) != per_line)
      throw FormatError("'" + path + "' line " + std::to_string(lineno) + ": " +
                        std::to_string(per_line) + " numbers expected, found " +
                        std::to_string(row.size()));
    rows.push_back(row);
  }
  return rows;
}

std::string numbered(const std::string& dir, const char* stem, std::size_t k, const char* ext) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s_%06zu.%s", stem, k, ext);
  return (std::filesystem::path(dir) / buf).string();
}

void progress(std::size_t done, std::size_t total, double ms_per_frame) {
  const int width = 40;
  const int fill = total ? int(double(width) * double(done) / double(total)) : width;
  std::fprintf(stderr, "\r[%s%s] %zu/%zu frames, %.1f ms/frame", std::string(fill, '#').c_str(),
               std::string(width - fill, '.').c_str(), done, total, ms_per_frame);
  if (done == total) std::fputc('\n', stderr);
}

void jsonMatrix3(std::ostream& o, const Eigen::Matrix3f& m) {
  o << '[';
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) o << (r || c ? "," : "") << m(r, c);
  o << ']';
}
void jsonVec3(std::ostream& o, const Eigen::Vector3f& v) {
  o << '[' << v.x() << ',' << v.y() << ',' << v.z() << ']';
}
double finiteOr(double v, double alt) {
  return std::isfinite(v) ? v : alt;
}

void writeFeatures(const std::string& path, const SixDFrame& f) {
  AtomicFileWriter w(path, false);
  std::ostream& o = w.stream();
  o << "id,u,v,disparity,x,y,z,vx,vy,vz,sx,sy,sz,svx,svy,svz,age,updates,filter\n";
  o << std::setprecision(7);
  for (const SixDFeature& s : f.features) {
    o << s.id << ',' << s.pixel.x() << ',' << s.pixel.y() << ',' << s.disparity;
    for (int k = 0; k < 6; ++k) o << ',' << s.state[k];
    for (int k = 0; k < 6; ++k) {
      const double v = s.covariance(k, k);
      o << ',' << (std::isfinite(v) && v >= 0 ? std::sqrt(v) : -1.0);
    }
    o << ',' << s.age << ',' << s.updates << ',' << s.filter << '\n';
  }
  w.commit();
}

template <class Vision>
void writePictures(const Vision& vision, const SixDFrame& f, const std::string& dir, std::size_t k,
                   const Odometry* odo) {
  Image<Rgb8> pic = viz::greyToRgb(f.left.view());
  viz::drawMotionArrows(pic.view(), vision.measurement(), f.features);
  viz::drawObjectRings(pic.view(), vision.measurement(), f.objects);
  io::writeImage(numbered(dir, "frame", k, "png"), pic.view());

  viz::BirdsEyeView top(600, 600, 10.0);
  for (const SixDFeature& s : f.features) {
    if (s.updates < 1) continue;
    const Eigen::Vector3d p = s.state.template head<3>().template cast<double>();
    const bool moving = s.state.template tail<3>().norm() > 1.0f && s.updates >= 3;
    top.point(p, moving ? viz::distanceColor(float(p.norm())) : Rgb8{110, 110, 120});
  }
  top.objects(f.objects);
  const double speed = odo ? odo->speed : 0.0;
  const double yaw = odo ? odo->yaw_rate : 0.0;
  top.egoPath(speed, yaw, 3.0, viz::colors::kWhite);
  io::writeImage(numbered(dir, "birdseye", k, "png"), top.image().view());
}

template <class Vision>
int run(const Options& o, const StereoRig<typename Vision::Camera>& rig,
        const std::vector<std::string>& lefts, const std::vector<std::string>& rights,
        const std::vector<double>& times, const std::vector<Odometry>& odometry) {
  typename Vision::Params params;
  params.detector.max_features = o.features;
  Vision vision(rig, params);
  std::filesystem::create_directories(o.out);
  std::ostringstream json;
  json << std::setprecision(7) << "{\n  \"frames\": [";
  SixDFrame frame;
  double total_ms = 0;
  std::vector<double> frame_ms;
  for (std::size_t k = 0; k < lefts.size(); ++k) {
    const Image<std::uint8_t> l = io::readGray8(lefts[k]);
    const Image<std::uint8_t> r = io::readGray8(rights[k]);
    require(l.size() == rig.image_size && r.size() == rig.image_size, "'",
            l.size() != rig.image_size ? lefts[k] : rights[k], "' is ",
            (l.size() != rig.image_size ? l : r).width(), "x",
            (l.size() != rig.image_size ? l : r).height(), ", the rig's images are ",
            rig.image_size.width, "x", rig.image_size.height);
    const Odometry* odo = odometry.empty() ? nullptr : &odometry[k];
    vision.process(l, r, times[k], odo, frame);
    total_ms += frame.timings.total_ms;
    frame_ms.push_back(frame.timings.total_ms);
    writeFeatures(numbered(o.out, "features", k, "csv"), frame);
    if (o.pictures > 0 && k % std::size_t(o.pictures) == 0)
      writePictures(vision, frame, o.out, k, odo);
    json << (k ? "," : "") << "\n    {\"index\": " << k << ", \"time\": " << times[k]
         << ", \"features\": " << frame.features.size()
         << ", \"ego_from_vision\": " << (frame.ego_from_vision ? "true" : "false")
         << ", \"ego_translation\": ";
    jsonVec3(json, frame.ego.T_curr_prev.translation().cast<float>());
    json << ", \"objects\": [";
    for (std::size_t j = 0; j < frame.objects.size(); ++j) {
      const auto& ob = frame.objects[j];
      json << (j ? "," : "") << "\n      {\"id\": " << ob.id << ", \"vectors\": " << ob.vectors
           << ", \"age\": " << ob.age << ", \"position\": ";
      jsonVec3(json, ob.position);
      json << ", \"velocity\": ";
      jsonVec3(json, ob.velocity);
      json << ", \"position_covariance\": ";
      jsonMatrix3(json, ob.position_cov);
      json << ", \"velocity_covariance\": ";
      jsonMatrix3(json, ob.velocity_cov);
      json << ", \"predicted\": ";
      jsonVec3(json, ob.predicted);
      json << ", \"time_to_collision\": " << finiteOr(ob.time_to_collision, -1.0)
           << ", \"closest_approach\": " << finiteOr(ob.closest_approach, -1.0) << "}";
    }
    json << "]}";
    progress(k + 1, lefts.size(), total_ms / double(k + 1));
  }
  json << "\n  ]\n}\n";
  AtomicFileWriter w((std::filesystem::path(o.out) / "objects.json").string(), false);
  w.stream() << json.str();
  w.commit();
  std::vector<double> warm(frame_ms.begin() + (frame_ms.size() > 1 ? 1 : 0), frame_ms.end());
  std::sort(warm.begin(), warm.end());
  std::printf("f6d-track: %zu frames, first %.1f ms, median %.1f ms per frame (%d threads)\n",
              lefts.size(), frame_ms.front(), warm.empty() ? 0.0 : warm[warm.size() / 2],
              numThreads());
  return 0;
}

/// The pipeline of the tool: the rig's lens, cylindrical rectification, measurement model M.
template <class C, class M>
struct TrackConfig {
  using Camera = C;
  using Virtual = Cylindrical<double>;
  using Measurement = M;
};

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  try {
    if (o.threads > 0) setNumThreads(o.threads);
    const std::vector<std::string> lefts = tools::globFiles(o.left, "--left");
    const std::vector<std::string> rights = tools::globFiles(o.right, "--right");
    require(lefts.size() == rights.size(), "--left matches ", lefts.size(), " images but --right ",
            rights.size());
    std::vector<double> times(lefts.size());
    if (!o.times.empty()) {
      const auto t = readTable(o.times, 1);
      require(t.size() == lefts.size(), "'", o.times, "' has ", t.size(), " time stamps for ",
              lefts.size(), " frames");
      for (std::size_t k = 0; k < t.size(); ++k) {
        times[k] = t[k][0];
        require(k == 0 || times[k] > times[k - 1], "'", o.times, "': time ", times[k], " of frame ",
                k, " does not increase");
      }
    } else {
      for (std::size_t k = 0; k < times.size(); ++k) times[k] = double(k) / o.fps;
    }
    std::vector<Odometry> odometry;
    if (!o.odometry.empty()) {
      const auto t = readTable(o.odometry, 2);
      require(t.size() == lefts.size(), "'", o.odometry, "' has ", t.size(), " lines for ",
              lefts.size(), " frames");
      for (const auto& row : t) odometry.push_back(Odometry{row[0], row[1]});
    }
    const io::AnyStereoRig any = tools::readToolRig(o.rig);
    return std::visit(
        [&](const auto& rig) -> int {
          using Camera = std::decay_t<decltype(rig.left)>;
          if (o.measurement == "virtual-pinhole")
            return run<SixDVision<TrackConfig<Camera, filter::VirtualPinholeMeasurement<float>>>>(
                o, rig, lefts, rights, times, odometry);
          return run<SixDVision<TrackConfig<Camera, filter::CylindricalMeasurement<float>>>>(
              o, rig, lefts, rights, times, odometry);
        },
        any);
  } catch (const Error& e) {
    std::fprintf(stderr, "f6d-track: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "f6d-track: unexpected error: %s\n", e.what());
    return 1;
  }
}
