#pragma once
// Test data shared by the calibration tests: the parser of OpenCV's FileStorage point lists
// (../shared/data/opencv_fisheye_jy/{left,right}.xml).

#include <cstddef>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <catch2/catch.hpp>

namespace f6d::test {

/// The point lists `<image_k>` of an OpenCV FileStorage XML file (dims values per point).
inline std::vector<std::vector<Eigen::Vector2d>> readOpenCvViews(const std::string& path) {
  std::ifstream f(path);
  REQUIRE(f.good());
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string s = ss.str();
  std::vector<std::vector<Eigen::Vector2d>> out;
  for (int k = 0;; ++k) {
    const std::string open = "<image_" + std::to_string(k) + ">";
    const std::size_t a = s.find(open);
    if (a == std::string::npos) break;
    const std::size_t b = s.find("</image_" + std::to_string(k) + ">", a);
    REQUIRE(b != std::string::npos);
    std::stringstream body(s.substr(a + open.size(), b - a - open.size()));
    std::vector<Eigen::Vector2d> pts;
    double u = 0, v = 0;
    while (body >> u >> v) pts.emplace_back(u, v);
    out.push_back(pts);
  }
  return out;
}

}  // namespace f6d::test
