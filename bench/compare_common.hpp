#pragma once
// Helpers shared by the f6d-compare-* programs (OpenCV comparisons): timing, the load average
// printed beside every figure, and f6d images seen as cv::Mat without a copy.
#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "f6d/image/image.hpp"

namespace f6d::bench {

using Clock = std::chrono::steady_clock;

inline double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// The median (upper one of an even count); 0 for no values.
inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

/// The three load averages of /proc/loadavg ("n/a" where there is none).
inline std::string loadAverageText() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  if (!(f >> a >> b >> c)) return "n/a";
  return a + " " + b + " " + c;
}

/// The one-minute load average (-1 where there is none).
inline double loadAverage1() {
  std::ifstream f("/proc/loadavg");
  double a = -1;
  if (!(f >> a)) return -1;
  return a;
}

/// An 8-bit f6d image as a cv::Mat header over the same pixels (no copy).
inline cv::Mat wrap(const Image<std::uint8_t>& img) {
  return cv::Mat(img.height(), img.width(), CV_8UC1, const_cast<std::uint8_t*>(img.data()),
                 static_cast<std::size_t>(img.stride()));
}
/// A float f6d image as a cv::Mat header over the same pixels (no copy).
inline cv::Mat wrap(Image<float>& img) {
  return cv::Mat(img.height(), img.width(), CV_32FC1, img.data(),
                 static_cast<std::size_t>(img.stride()) * sizeof(float));
}

}  // namespace f6d::bench
