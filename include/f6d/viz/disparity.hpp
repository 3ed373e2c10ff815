#pragma once
/// @file
/// @brief Pictures of disparity maps (stereo::DisparityImage) for inspection and figures.
///
/// Threading: pure functions; distinct output images may be written from distinct threads.

#include <algorithm>
#include <cstdint>

#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"
#include "f6d/stereo/disparity.hpp"

namespace f6d::viz {

/// @brief Colours a disparity map like the paper's Figs. 9 and 10: pixels without disparity
/// dark green, valid pixels grey, brighter when nearer (larger disparity), linear between
/// `dmin` (black) and `dmax` (white), clamped.
inline void colorizeDisparity(const stereo::DisparityImage& disp, float dmin, float dmax,
                              Image<Rgb8>& out) {
  require(dmax > dmin, "colorizeDisparity: dmax (", dmax, ") must exceed dmin (", dmin, ")");
  out.resize(disp.width(), disp.height());
  const float scale = 255.f / ((dmax - dmin) * float(stereo::kDisparityScale));
  const float offset = dmin * float(stereo::kDisparityScale);
  for (int y = 0; y < disp.height(); ++y) {
    const std::int16_t* s = disp.row(y);
    Rgb8* d = out.row(y);
    for (int x = 0; x < disp.width(); ++x) {
      if (s[x] == stereo::kInvalidDisparity) {
        d[x] = Rgb8{0, 90, 0};
      } else {
        const float g = std::clamp((float(s[x]) - offset) * scale, 0.f, 255.f);
        const auto v = static_cast<std::uint8_t>(g + 0.5f);
        d[x] = Rgb8{v, v, v};
      }
    }
  }
}

}  // namespace f6d::viz
