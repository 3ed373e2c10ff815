#pragma once
/// @file
/// @brief Pictures of 6D Vision results: motion arrows in the image (the paper's Figs. 13-15:
/// each arrow from a feature's position to its predicted position in 0.5 s, coloured by
/// distance, red near, green far) and a bird's-eye view of features, objects and the ego
/// vehicle's predicted path.
///
/// Inputs are plain positions and velocities in the paper's vehicle frame (x left, y up, z
/// forward) and pixels of the image drawn on, so that any pipeline can use them.
/// Threading: pure functions on the images passed in.

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <Eigen/Core>

#include "f6d/core/error.hpp"
#include "f6d/image/image.hpp"
#include "f6d/viz/draw.hpp"

namespace f6d::viz {

/// Colour of a distance: red at `near_m` and closer, through yellow, green at `far_m` and
/// beyond (paper Fig. 13).
inline Rgb8 distanceColor(float distance, float near_m = 5.f, float far_m = 40.f) {
  if (!(distance == distance)) return colors::kWhite;
  const float t = std::clamp((distance - near_m) / std::max(1e-3f, far_m - near_m), 0.f, 1.f);
  const auto lerp = [](float a, float b, float f) {
    return static_cast<std::uint8_t>(std::lround(a + (b - a) * f));
  };
  if (t < 0.5f) {
    const float f = t * 2.f;
    return Rgb8{lerp(230, 245, f), lerp(30, 220, f), lerp(30, 30, f)};
  }
  const float f = (t - 0.5f) * 2.f;
  return Rgb8{lerp(245, 40, f), lerp(220, 210, f), lerp(30, 60, f)};
}

/// Arrow from (x0, y0) to (x1, y1) with a head of `head` pixels (no head for short arrows).
inline void drawArrow(ImageView<Rgb8> img, double x0, double y0, double x1, double y1, Rgb8 c,
                      double head = 5.0) {
  drawLine(img, x0, y0, x1, y1, c);
  const double dx = x1 - x0, dy = y1 - y0;
  const double len = std::hypot(dx, dy);
  if (!(len > 2.0)) return;
  const double h = std::min(head, 0.5 * len);
  const double ux = dx / len, uy = dy / len;
  const double ca = std::cos(0.45), sa = std::sin(0.45);
  drawLine(img, x1, y1, x1 - h * (ux * ca - uy * sa), y1 - h * (uy * ca + ux * sa), c);
  drawLine(img, x1, y1, x1 - h * (ux * ca + uy * sa), y1 - h * (uy * ca - ux * sa), c);
}

/// Filled square of half size r centred on (x, y).
inline void drawDot(ImageView<Rgb8> img, double x, double y, int r, Rgb8 c, float alpha = 1.f) {
  const int xi = int(std::lround(x)), yi = int(std::lround(y));
  for (int v = yi - r; v <= yi + r; ++v)
    for (int u = xi - r; u <= xi + r; ++u) plot(img, u, v, c, alpha);
}

/// @brief The paper's Figs. 13-15: for every feature with at least `min_updates` filter updates,
/// an arrow from its position to its predicted position in `horizon` seconds, coloured by its
/// distance (distanceColor). `features`: a range of items with `state` (X, Y, Z, Vx, Vy, Vz in
/// the vehicle frame, e.g. f6d::SixDFeature) and `updates`; `model` maps a vehicle-frame point
/// to a pixel of `img` (`bool toImage(p, uv)`, e.g. a filter measurement model).
template <class Model, class Features>
void drawMotionArrows(ImageView<Rgb8> img, const Model& model, const Features& features,
                      float horizon = 0.5f, int min_updates = 3) {
  for (const auto& f : features) {
    if (f.updates < min_updates) continue;
    const Eigen::Vector3f p = f.state.template head<3>();
    const Eigen::Vector3f q = p + horizon * f.state.template tail<3>();
    Eigen::Vector2f a, b;
    if (!model.toImage(p, a) || !model.toImage(q, b)) continue;
    drawArrow(img, a.x(), a.y(), b.x(), b.y(), distanceColor(p.norm()), 4.0);
  }
}

/// A ring of `radius` pixels around every object's position (`objects`: items with a
/// vehicle-frame `position`, e.g. f6d::objects::TrackedObject), through `model` as above.
template <class Model, class Objects>
void drawObjectRings(ImageView<Rgb8> img, const Model& model, const Objects& objects,
                     double radius = 18.0, Rgb8 color = colors::kCyan) {
  for (const auto& o : objects) {
    Eigen::Vector2f a;
    if (model.toImage(o.position, a)) drawCircle(img, a.x(), a.y(), radius, color);
  }
}

/// @brief Bird's-eye view of the scene around the ego vehicle (top view, vehicle frame).
///
/// The vehicle's origin is drawn at the bottom centre, +z (forward) up, +x (left) to the
/// left; `scale` pixels per metre. toPixel() maps a vehicle-frame point to the picture.
class BirdsEyeView {
 public:
  /// @param width, height picture size (px), both >= 16
  /// @param scale         px per metre, > 0
  BirdsEyeView(int width = 600, int height = 600, double scale = 10.0)
      : image_(width, height), scale_(scale) {
    require(width >= 16 && height >= 16, "BirdsEyeView: size ", width, "x", height,
            " is too small (>= 16 x 16)");
    require(std::isfinite(scale) && scale > 0, "BirdsEyeView: scale must be positive, got ", scale);
    clear();
  }

  /// Dark background with a 10 m grid and the ego vehicle (2 m x 4.5 m box).
  void clear() {
    image_.view().fill(Rgb8{24, 26, 30});
    const Rgb8 grid{52, 56, 64};
    const double W = image_.width(), H = image_.height();
    for (int m = -200; m <= 400; m += 10) {
      const Eigen::Vector2d a = toPixel(Eigen::Vector3d(double(m), 0, -50));
      const Eigen::Vector2d b = toPixel(Eigen::Vector3d(double(m), 0, 400));
      drawLine(image_.view(), a.x(), a.y(), b.x(), b.y(), grid);
      const Eigen::Vector2d c = toPixel(Eigen::Vector3d(-200, 0, double(m)));
      const Eigen::Vector2d d = toPixel(Eigen::Vector3d(200, 0, double(m)));
      if (c.y() >= -1 && c.y() <= H) drawLine(image_.view(), 0, c.y(), W - 1, d.y(), grid);
    }
    box(Eigen::Vector3d(0, 0, -1.0), 1.0, 2.25, Rgb8{200, 200, 210});
  }

  /// Picture coordinates of a vehicle-frame point (x left, z forward; y ignored).
  Eigen::Vector2d toPixel(const Eigen::Vector3d& p) const {
    return Eigen::Vector2d(0.5 * (image_.width() - 1) - p.x() * scale_,
                           (image_.height() - 1) - 4.0 * scale_ - p.z() * scale_);
  }

  /// A point (feature) with colour c.
  void point(const Eigen::Vector3d& p, Rgb8 c, int r = 0) {
    const Eigen::Vector2d q = toPixel(p);
    drawDot(image_.view(), q.x(), q.y(), r, c);
  }
  /// An arrow from p to p + v * horizon.
  void arrow(const Eigen::Vector3d& p, const Eigen::Vector3d& v, double horizon, Rgb8 c) {
    const Eigen::Vector2d a = toPixel(p), b = toPixel(p + v * horizon);
    drawArrow(image_.view(), a.x(), a.y(), b.x(), b.y(), c, 6.0);
  }
  /// Every object (items with vehicle-frame `position` and `velocity`, e.g.
  /// f6d::objects::TrackedObject) as a 2 m box with an arrow to its position in `horizon` s.
  template <class Objects>
  void objects(const Objects& objs, double horizon = 0.5) {
    for (const auto& o : objs) {
      const Eigen::Vector3d p = o.position.template cast<double>();
      box(p, 1.0, 1.0, colors::kCyan);
      arrow(p, o.velocity.template cast<double>(), horizon, colors::kYellow);
    }
  }
  /// An axis-aligned box centred on p with half extents hx (x) and hz (z).
  void box(const Eigen::Vector3d& p, double hx, double hz, Rgb8 c) {
    const Eigen::Vector2d a = toPixel(p + Eigen::Vector3d(hx, 0, hz));
    const Eigen::Vector2d b = toPixel(p - Eigen::Vector3d(hx, 0, hz));
    drawLine(image_.view(), a.x(), a.y(), b.x(), a.y(), c);
    drawLine(image_.view(), b.x(), a.y(), b.x(), b.y(), c);
    drawLine(image_.view(), b.x(), b.y(), a.x(), b.y(), c);
    drawLine(image_.view(), a.x(), b.y(), a.x(), a.y(), c);
  }
  /// The ego vehicle's predicted path: an arc of constant speed and yaw rate over `horizon`.
  void egoPath(double speed, double yaw_rate, double horizon, Rgb8 c) {
    constexpr int kSteps = 60;
    Eigen::Vector3d prev(0, 0, 0);
    for (int i = 1; i <= kSteps; ++i) {
      const double t = horizon * i / kSteps;
      Eigen::Vector3d p;
      if (std::abs(yaw_rate) < 1e-9) {
        p = Eigen::Vector3d(0, 0, speed * t);
      } else {
        const double r = speed / yaw_rate, a = yaw_rate * t;
        p = Eigen::Vector3d(r * (1.0 - std::cos(a)), 0, r * std::sin(a));
      }
      const Eigen::Vector2d q0 = toPixel(prev), q1 = toPixel(p);
      drawLine(image_.view(), q0.x(), q0.y(), q1.x(), q1.y(), c);
      prev = p;
    }
  }

  const Image<Rgb8>& image() const noexcept { return image_; }
  double scale() const noexcept { return scale_; }

 private:
  Image<Rgb8> image_;
  double scale_;
};

}  // namespace f6d::viz
