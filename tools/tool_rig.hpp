#pragma once
// The tools' --rig: a fisheye6d rig file, a Kalibr camchain or OpenCV fisheye YAML
// (io::readAnyRig), and basalt calibration JSON when the tools are built with nlohmann-json
// (target f6d::json).
#include <filesystem>
#include <string>

#include "f6d/io/calib_formats.hpp"
#ifdef F6D_TOOLS_HAVE_JSON
#include "f6d/io/basalt_json.hpp"
#endif

namespace f6d::tools {

inline io::AnyStereoRig readToolRig(const std::string& path) {
#ifdef F6D_TOOLS_HAVE_JSON
  if (std::filesystem::path(path).extension() == ".json") return io::readBasaltCalibration(path);
#endif
  return io::readAnyRig(path);
}

}  // namespace f6d::tools
