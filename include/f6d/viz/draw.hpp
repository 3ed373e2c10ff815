#pragma once
/// @file
/// @brief Simple drawing for pictures of the pipeline: grey to colour, lines (clipped),
/// markers, epipolar lines across rectified pairs, tinting a masked region, joining images
/// side by side or stacked, and halving an image for small documentation pictures.
///
/// Coordinates are pixel centres ((0, 0) is the centre of the top-left pixel). Everything that
/// draws clips to the image; nothing throws except for mismatched sizes (InvalidArgument).
/// Threading: pure functions on the images passed in.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <utility>

#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"

namespace f6d::viz {

/// A few colours for overlays.
namespace colors {
inline constexpr Rgb8 kRed{230, 40, 40};
inline constexpr Rgb8 kGreen{40, 210, 70};
inline constexpr Rgb8 kYellow{250, 220, 40};
inline constexpr Rgb8 kCyan{30, 210, 230};
inline constexpr Rgb8 kWhite{255, 255, 255};
inline constexpr Rgb8 kBlack{0, 0, 0};
}  // namespace colors

/// Grey image to RGB (out must have the same size).
inline void greyToRgb(ImageView<const std::uint8_t> grey, ImageView<Rgb8> out) {
  requireSameSize(grey, out, "viz::greyToRgb");
  for (int y = 0; y < grey.height(); ++y) {
    const std::uint8_t* s = grey.row(y);
    Rgb8* d = out.row(y);
    for (int x = 0; x < grey.width(); ++x) d[x] = Rgb8{s[x], s[x], s[x]};
  }
}

/// Returns the grey image as RGB.
inline Image<Rgb8> greyToRgb(ImageView<const std::uint8_t> grey) {
  Image<Rgb8> out(grey.width(), grey.height());
  greyToRgb(grey, out.view());
  return out;
}

/// Mixes colour c into pixel p with weight alpha in [0, 1].
inline Rgb8 mix(Rgb8 p, Rgb8 c, float alpha) {
  const float a = std::clamp(alpha, 0.f, 1.f);
  auto m = [a](std::uint8_t u, std::uint8_t v) {
    return static_cast<std::uint8_t>(std::lround(float(u) + (float(v) - float(u)) * a));
  };
  return Rgb8{m(p.r, c.r), m(p.g, c.g), m(p.b, c.b)};
}

/// Blends colour c (weight alpha) into pixel (x, y) if it lies inside the image.
inline void plot(ImageView<Rgb8> img, int x, int y, Rgb8 c, float alpha = 1.f) {
  if (!img.contains(x, y)) return;
  Rgb8& p = img(x, y);
  p = alpha >= 1.f ? c : mix(p, c, alpha);
}

/// @brief Line from (x0, y0) to (x1, y1) (pixel centres), one pixel wide, clipped to the image
/// (DDA: one pixel per step along the major axis).
inline void drawLine(ImageView<Rgb8> img, double x0, double y0, double x1, double y1, Rgb8 c,
                     float alpha = 1.f) {
  if (!(std::isfinite(x0) && std::isfinite(y0) && std::isfinite(x1) && std::isfinite(y1))) return;
  // Clip the parameter range to the image box extended by one pixel (Liang-Barsky).
  double t0 = 0.0, t1 = 1.0;
  const double dx = x1 - x0, dy = y1 - y0;
  const double lo[2] = {-1.0, -1.0}, hi[2] = {double(img.width()), double(img.height())};
  const double p0[2] = {x0, y0}, dd[2] = {dx, dy};
  for (int k = 0; k < 2; ++k) {
    if (dd[k] == 0.0) {
      if (p0[k] < lo[k] || p0[k] > hi[k]) return;
      continue;
    }
    double ta = (lo[k] - p0[k]) / dd[k], tb = (hi[k] - p0[k]) / dd[k];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return;
  }
  const double ax = x0 + t0 * dx, ay = y0 + t0 * dy;
  const double bx = x0 + t1 * dx, by = y0 + t1 * dy;
  const double len = std::max(std::abs(bx - ax), std::abs(by - ay));
  const int n = int(std::ceil(len));
  for (int i = 0; i <= n; ++i) {
    const double t = n == 0 ? 0.0 : double(i) / double(n);
    plot(img, int(std::lround(ax + t * (bx - ax))), int(std::lround(ay + t * (by - ay))), c, alpha);
  }
}

/// Cross of half size r centred on (x, y).
inline void drawCross(ImageView<Rgb8> img, double x, double y, int r, Rgb8 c) {
  drawLine(img, x - r, y, x + r, y, c);
  drawLine(img, x, y - r, x, y + r, c);
}

/// Circle of radius r centred on (x, y) (outline).
inline void drawCircle(ImageView<Rgb8> img, double x, double y, double r, Rgb8 c) {
  const int n = std::max(8, int(std::ceil(2.0 * 3.14159265358979 * r)));
  for (int i = 0; i < n; ++i) {
    const double a0 = 2.0 * 3.14159265358979 * i / n, a1 = 2.0 * 3.14159265358979 * (i + 1) / n;
    drawLine(img, x + r * std::cos(a0), y + r * std::sin(a0), x + r * std::cos(a1),
             y + r * std::sin(a1), c);
  }
}

/// @brief Horizontal lines every `spacing` rows (starting at row `first`), blended with
/// weight alpha: the epipolar lines of a rectified pair (corresponding points share a row).
inline void drawEpipolarLines(ImageView<Rgb8> img, int spacing, Rgb8 c, float alpha = 0.7f,
                              int first = -1) {
  require(spacing > 0, "viz::drawEpipolarLines: spacing must be positive, got ", spacing);
  const int start = first >= 0 ? first : spacing / 2;
  for (int y = start; y < img.height(); y += spacing)
    for (int x = 0; x < img.width(); ++x) plot(img, x, y, c, alpha);
}

/// Tints the pixels where mask == 0 (e.g. outside the lens) with colour c, weight alpha.
inline void tintMasked(ImageView<Rgb8> img, ImageView<const std::uint8_t> mask, Rgb8 c,
                       float alpha = 0.5f) {
  requireSameSize(img, mask, "viz::tintMasked");
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x)
      if (mask(x, y) == 0) img(x, y) = mix(img(x, y), c, alpha);
}

/// How concatenate() places its images.
enum class Layout { kSideBySide, kStacked };

/// @brief Joins images side by side (tops aligned) or stacked (left edges aligned) with `gap`
/// pixels of `background` between them; smaller images are padded with the background.
template <typename T>
Image<T> concatenate(std::initializer_list<ImageView<const T>> images, Layout layout, int gap,
                     T background) {
  require(images.size() > 0, "viz::concatenate: no images");
  require(gap >= 0, "viz::concatenate: gap must be >= 0, got ", gap);
  int w = 0, h = 0;
  for (const auto& im : images) {
    if (layout == Layout::kSideBySide) {
      w += im.width();
      h = std::max(h, im.height());
    } else {
      h += im.height();
      w = std::max(w, im.width());
    }
  }
  const int gaps = gap * int(images.size() - 1);
  if (layout == Layout::kSideBySide)
    w += gaps;
  else
    h += gaps;
  Image<T> out(w, h, background);
  int off = 0;
  for (const auto& im : images) {
    if (layout == Layout::kSideBySide) {
      out.roi(off, 0, im.width(), im.height()).copyFrom(im);
      off += im.width() + gap;
    } else {
      out.roi(0, off, im.width(), im.height()).copyFrom(im);
      off += im.height() + gap;
    }
  }
  return out;
}

/// @brief A rectified pair as one picture: left over right (4 px white gap), pixels outside
/// each lens mask tinted red, green epipolar lines every `spacing` rows (as drawEpipolarLines).
/// Throws InvalidArgument when an image and its mask differ in size or spacing <= 0.
inline Image<Rgb8> rectifiedPairPicture(ImageView<const std::uint8_t> left,
                                        ImageView<const std::uint8_t> right,
                                        ImageView<const std::uint8_t> mask_left,
                                        ImageView<const std::uint8_t> mask_right, int spacing) {
  Image<Rgb8> a = greyToRgb(left), b = greyToRgb(right);
  tintMasked(a.view(), mask_left, colors::kRed, 0.35f);
  tintMasked(b.view(), mask_right, colors::kRed, 0.35f);
  drawEpipolarLines(a.view(), spacing, colors::kGreen, 0.8f);
  drawEpipolarLines(b.view(), spacing, colors::kGreen, 0.8f);
  return concatenate<Rgb8>({std::as_const(a).view(), std::as_const(b).view()}, Layout::kStacked, 4,
                           colors::kWhite);
}

/// @brief Half-size image (2 x 2 box mean; an odd last row or column is averaged with itself):
/// for documentation pictures.
inline Image<Rgb8> halve(ImageView<const Rgb8> img) {
  const int w = (img.width() + 1) / 2, h = (img.height() + 1) / 2;
  Image<Rgb8> out(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int xa = 2 * x, ya = 2 * y;
      const int xb = std::min(xa + 1, img.width() - 1), yb = std::min(ya + 1, img.height() - 1);
      const Rgb8 a = img(xa, ya), b = img(xb, ya), c = img(xa, yb), d = img(xb, yb);
      auto avg = [](int p, int q, int r, int s) { return std::uint8_t((p + q + r + s + 2) / 4); };
      out(x, y) = Rgb8{avg(a.r, b.r, c.r, d.r), avg(a.g, b.g, c.g, d.g), avg(a.b, b.b, c.b, d.b)};
    }
  return out;
}

}  // namespace f6d::viz
