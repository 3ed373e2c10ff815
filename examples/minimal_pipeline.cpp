// The stereo pipeline in its shortest form: a fisheye pair (PNG) and its rig file (YAML) in,
// a disparity picture and a PLY point cloud out. Usage (e.g. on f6d-demo's output):
//   f6d-minimal-pipeline LEFT.png RIGHT.png RIG.yaml OUT_DIR  ->  OUT_DIR/disparity.png, cloud.ply
#include <cstdio>
#include <exception>
#include <filesystem>
#include <utility>
#include <variant>
#include <vector>

#include "f6d/io/cloud_ply.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/io/ply.hpp"
#include "f6d/io/rig_file.hpp"
#include "f6d/pipeline/presets.hpp"
#include "f6d/pipeline/stereo_pipeline.hpp"
#include "f6d/viz/disparity.hpp"

int main(int argc, char** argv) try {
  if (argc != 5) return std::fprintf(stderr, "usage: %s LEFT RIGHT RIG OUT_DIR\n", argv[0]), 2;
  using Pipeline = f6d::StereoPipeline<f6d::presets::CylindricalSgm>;  // equidistant, cylinder
  const auto rig = std::get<f6d::StereoRig<f6d::Equidistant<double>>>(f6d::io::readRig(argv[3]));
  Pipeline::Params params;
  params.matcher = f6d::presets::rectifiedFisheyeSgm();  // census 11x11, SGM 8 paths
  Pipeline pipeline(rig, params);  // rectification tables and workspaces, once per rig
  f6d::StereoFrameResult frame;
  pipeline.process(f6d::io::readGray8(argv[1]), f6d::io::readGray8(argv[2]), frame);
  const std::filesystem::path out = argv[4];
  std::filesystem::create_directories(out);
  f6d::Image<f6d::Rgb8> picture;
  const float dmax = float(pipeline.disparityRange().maxDisparity());
  f6d::viz::colorizeDisparity(frame.disparity, 0.f, dmax, picture);
  f6d::io::writeImage((out / "disparity.png").string(), std::as_const(picture).view());
  std::vector<f6d::io::PlyPoint> points;
  f6d::cloudToPly(frame.cloud, f6d::CloudFrame::kVehicle, points);  // x left, y up, z forward
  f6d::io::writePly((out / "cloud.ply").string(), points);
  std::printf("%zu points in %.1f ms\n", points.size(), frame.timings.total_ms);
} catch (const std::exception& e) {
  std::fprintf(stderr, "f6d-minimal-pipeline: %s\n", e.what());
  return 1;
}
