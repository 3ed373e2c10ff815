// Conversion between camera models (f6d/calib/model_conversion.hpp): published calibrations
// converted between KB4, the paper's equidistant model and the double sphere, with the residual
// of each conversion printed and bounded by what was measured.

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include <catch2/catch.hpp>

#include "f6d/calib/model_conversion.hpp"
#include "f6d/sim/rig.hpp"
#include "test_support.hpp"

using namespace f6d;
using calib::convertCamera;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

/// TUM VI 512 cam0, Kalibr pinhole-equi (KB4).
KannalaBrandt4<double> tumviKb4() {
  KannalaBrandt4<double>::VecN p;
  p << 190.97847715128717, 190.9733070521226, 254.93170605935475, 256.8974428996504,
      0.0034823894022493434, 0.0007150348452162257, -0.0020532361418706202, 0.00020293673591811182;
  return KannalaBrandt4<double>(p);
}

/// The first number after `"key":` at or after `from` in `text`.
double jsonNumber(const std::string& text, const std::string& key, std::size_t from) {
  const std::size_t k = text.find("\"" + key + "\"", from);
  REQUIRE(k != std::string::npos);
  const std::size_t colon = text.find(':', k);
  REQUIRE(colon != std::string::npos);
  return std::stod(text.substr(colon + 1));
}

/// basalt's TUM VI 512 cam0 double-sphere calibration, read from the shared data file.
DoubleSphere<double> basaltTumviDs() {
  const auto path = test::requireData("fisheye_calibrations/tumvi_512_ds_calib.basalt.json");
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  const std::size_t intr = text.find("\"intrinsics\"");
  REQUIRE(intr != std::string::npos);
  DoubleSphere<double>::VecN p;
  p << jsonNumber(text, "fx", intr), jsonNumber(text, "fy", intr), jsonNumber(text, "cx", intr),
      jsonNumber(text, "cy", intr), jsonNumber(text, "xi", intr), jsonNumber(text, "alpha", intr);
  return DoubleSphere<double>(p);
}

template <class M>
void printParams(const char* what, const M& cam) {
  std::printf("  %s (%s):", what, M::kName);
  for (int i = 0; i < M::N; ++i)
    std::printf(" %s=%.6g", M::paramNames()[std::size_t(i)], double(cam.params()[i]));
  std::printf("\n");
}

template <class R>
void printResult(const char* what, const R& r) {
  std::printf(
      "%s: rms %.3g px, max %.3g px, %d used, %d failed, %d skipped, max angle %.2f deg "
      "(sampled %.2f), %d LM steps\n",
      what, r.rms, r.max_residual, r.samples_used, r.samples_failed, r.pixels_skipped,
      r.max_angle / kDeg, r.sampled_max_angle / kDeg, r.lm.iterations);
  printParams("result", r.camera);
}

/// RMS and largest distance between the projections by `a` and by `b` of the rays of `a`'s
/// pixels at most `max_angle` off the axis, on a grid (spacing 4 px) over an image of `size`.
template <class A, class B>
void compareOverImage(const A& a, const B& b, Size size, double max_angle, double& rms,
                      double& max) {
  double sum2 = 0;
  int n = 0;
  max = 0;
  for (int y = 0; y < size.height; y += 4)
    for (int x = 0; x < size.width; x += 4) {
      const Eigen::Vector2d uv(x, y);
      Eigen::Vector3d ray;
      Eigen::Vector2d uv2;
      if (!a.unproject(uv, ray) || std::acos(std::min(1.0, ray.z())) > max_angle ||
          !b.project(ray, uv2))
        continue;
      const double d = (uv2 - uv).norm();
      sum2 += d * d;
      max = std::max(max, d);
      ++n;
    }
  REQUIRE(n > 0);
  rms = std::sqrt(sum2 / n);
}

/// Half the field of view of the TUM VI lenses (195 degrees).
constexpr double kTumviHalfFov = 97.5 * kDeg;

}  // namespace

TEST_CASE("TUM VI KB4 to double sphere against basalt's calibration", "[calib][conversion]") {
  const Size size{512, 512};
  const auto kb4 = tumviKb4();
  const auto basalt = basaltTumviDs();
  printParams("basalt  ", basalt);
  std::printf("  third-party conversion: fx=157.949 fy=157.945 alpha=0.593647 xi=-0.172946\n");
  double rms, max;
  compareOverImage(basalt, kb4, size, kTumviHalfFov, rms, max);
  std::printf("  basalt DS vs Kalibr KB4 within 97.5 deg: rms %.3g px, max %.3g px\n", rms, max);
  compareOverImage(basalt, kb4, size, kPi, rms, max);
  std::printf("  basalt DS vs Kalibr KB4 over the whole image: rms %.3g px, max %.3g px\n", rms,
              max);

  // The whole 512x512 square reaches 115 degrees in its corners, beyond the lens's 97.5: there
  // the least-squares optimum is another double sphere (xi > 0) than any calibration from
  // images would give, since nothing constrains a calibration there.
  const auto full = convertCamera<DoubleSphere<double>>(kb4, size);
  printResult("TUM VI KB4 -> DS, whole image", full);
  CHECK(full.samples_failed == 0);
  CHECK(full.sampled_max_angle > 110 * kDeg);
  CHECK(full.rms < 0.11);
  CHECK(full.max_residual < 1.9);

  // Within the hemisphere and within the lens's field: basalt's calibration and the
  // third-party conversion.
  calib::ConversionOptions o;
  o.max_angle = 90 * kDeg;
  const auto r90 = convertCamera<DoubleSphere<double>>(kb4, size, o);
  printResult("TUM VI KB4 -> DS, within 90 deg", r90);
  compareOverImage(r90.camera, basalt, size, kTumviHalfFov, rms, max);
  std::printf("  vs basalt DS within 97.5 deg: rms %.3g px, max %.3g px\n", rms, max);
  CHECK(r90.rms < 0.015);
  CHECK(r90.max_residual < 0.1);
  const auto& p = r90.camera.params();
  CHECK(std::abs(p[0] - 157.949) < 0.3);
  CHECK(std::abs(p[0] - basalt.fx()) < 0.6);
  CHECK(std::abs(p[4] - basalt.xi()) < 0.003);
  CHECK(std::abs(p[5] - basalt.alpha()) < 0.001);
  CHECK(std::abs(p[2] - kb4.cx()) < 0.01);
  CHECK(std::abs(p[3] - kb4.cy()) < 0.01);
  // The converted camera reproduces Kalibr's KB4 to 0.01 px; what separates it from basalt's
  // is the 0.44 px RMS by which the two published calibrations disagree.
  CHECK(rms < 0.5);

  o.max_angle = kTumviHalfFov;
  const auto r97 = convertCamera<DoubleSphere<double>>(kb4, size, o);
  printResult("TUM VI KB4 -> DS, within 97.5 deg", r97);
  compareOverImage(r97.camera, basalt, size, kTumviHalfFov, rms, max);
  std::printf("  vs basalt DS within 97.5 deg: rms %.3g px, max %.3g px\n", rms, max);
  CHECK(r97.rms < 0.04);
  CHECK(r97.max_residual < 0.3);
  CHECK(std::abs(r97.camera.fx() - basalt.fx()) < 2.5);
  CHECK(std::abs(r97.camera.xi() - basalt.xi()) < 0.015);
  CHECK(std::abs(r97.camera.alpha() - basalt.alpha()) < 0.003);
  CHECK(rms < 0.5);
}

TEST_CASE("KB4 and equidistant convert into each other", "[calib][conversion]") {
  const Size size{512, 512};
  const auto kb4 = tumviKb4();
  // The equidistant model's radial polynomial is KB4's without k4 (theta^9): over the whole
  // square (115 degrees in the corners) that term is worth half a pixel at the corners.
  const auto to_eq = convertCamera<Equidistant<double>>(kb4, size);
  printResult("TUM VI KB4 -> Equidistant, whole image", to_eq);
  CHECK(to_eq.samples_failed == 0);
  CHECK(to_eq.rms < 0.04);
  CHECK(to_eq.max_residual < 0.6);
  CHECK(to_eq.camera.thetaMax() >= to_eq.sampled_max_angle);
  CHECK(std::abs(to_eq.camera.params()[7]) < 1e-5);  // no tangential terms appear
  CHECK(std::abs(to_eq.camera.params()[8]) < 1e-5);

  calib::ConversionOptions o;
  o.max_angle = kTumviHalfFov;
  const auto to_eq_fov = convertCamera<Equidistant<double>>(kb4, size, o);
  printResult("TUM VI KB4 -> Equidistant, within 97.5 deg", to_eq_fov);
  CHECK(to_eq_fov.rms < 0.015);
  CHECK(to_eq_fov.max_residual < 0.07);

  // Back: KB4 holds every radial-only equidistant camera (the fitted p1, p2 of 1e-6 remain).
  const auto back = convertCamera<KannalaBrandt4<double>>(to_eq.camera, size);
  printResult("  ... -> KB4", back);
  CHECK(back.rms < 0.001);
  CHECK(back.max_residual < 0.005);

  // The paper's rig without tangential terms: KB4 with k4 = 0 is exactly this model.
  const auto rig = sim::defaultRig();
  auto radial_only = rig.left.params();
  radial_only[7] = radial_only[8] = 0;
  const Equidistant<double> eq(radial_only, rig.left.requestedMaxTheta());
  const auto to_kb4 = convertCamera<KannalaBrandt4<double>>(eq, rig.image_size);
  printResult("rig (radial only) Equidistant -> KB4", to_kb4);
  CHECK(to_kb4.rms < 1e-6);
  CHECK(std::abs(to_kb4.camera.params()[4] - radial_only[4]) < 1e-8);
  CHECK(std::abs(to_kb4.camera.params()[7]) < 1e-8);
}

TEST_CASE("a model converted to its own type keeps its parameters", "[calib][conversion]") {
  const Size size{512, 512};
  const auto kb4 = tumviKb4();
  const auto r1 = convertCamera<KannalaBrandt4<double>>(kb4, size);
  printResult("KB4 -> KB4", r1);
  CHECK(r1.rms < 1e-6);
  for (int i = 0; i < 8; ++i)
    CHECK(std::abs(r1.camera.params()[i] - kb4.params()[i]) <=
          1e-6 * std::max(1.0, std::abs(kb4.params()[i])));

  const auto ds = basaltTumviDs();
  const auto r2 = convertCamera<DoubleSphere<double>>(ds, size);
  printResult("DS -> DS", r2);
  CHECK(r2.rms < 1e-6);
  for (int i = 0; i < 6; ++i)
    CHECK(std::abs(r2.camera.params()[i] - ds.params()[i]) <=
          1e-6 * std::max(1.0, std::abs(ds.params()[i])));

  const auto rig = sim::defaultRig();
  const auto r3 = convertCamera<Equidistant<double>>(rig.left, rig.image_size);
  printResult("rig Equidistant -> Equidistant", r3);
  CHECK(r3.rms < 1e-6);
  for (int i = 0; i < 9; ++i)
    CHECK(std::abs(r3.camera.params()[i] - rig.left.params()[i]) <=
          1e-6 * std::max(1.0, std::abs(rig.left.params()[i])));
}

TEST_CASE("basalt's TUM VI double sphere to KB4", "[calib][conversion]") {
  const Size size{512, 512};
  const auto ds = basaltTumviDs();
  const auto r = convertCamera<KannalaBrandt4<double>>(ds, size);
  printResult("TUM VI DS -> KB4", r);
  printParams("Kalibr  ", tumviKb4());
  CHECK(r.samples_failed == 0);
  CHECK(r.rms < 0.001);
  CHECK(r.max_residual < 0.015);
  CHECK(std::abs(r.camera.fx() - ds.fx() / (1 + ds.xi())) < 0.5);
  // The converted camera unprojects each sample pixel to the source's ray (to 1.6e-4 rad in the
  // corners, at 119 degrees, where the fitted KB4's theta_d flattens; far less elsewhere).
  double worst = 0;
  for (const auto& s : r.samples) {
    Eigen::Vector3d ray;
    REQUIRE(r.camera.unproject(s.pixel, ray));
    worst = std::max(worst, std::acos(std::min(1.0, ray.dot(s.ray))));
  }
  std::printf("  largest angle between the two cameras' rays: %.3g rad\n", worst);
  CHECK(worst < 3e-4);
}

TEST_CASE("the paper's rig beyond 90 degrees to KB4 and double sphere", "[calib][conversion]") {
  const auto rig = sim::defaultRig();
  // KB4 has no tangential terms: the rig's p1 = 1e-4, p2 = -5e-5 remain.
  const auto kb4 = convertCamera<KannalaBrandt4<double>>(rig.left, rig.image_size);
  printResult("rig Equidistant -> KB4", kb4);
  CHECK(kb4.sampled_max_angle > 120 * kDeg);
  CHECK(kb4.samples_failed == 0);
  CHECK(kb4.rms < 0.15);
  CHECK(kb4.max_residual < 0.6);
  CHECK(kb4.camera.thetaMax() >= kb4.sampled_max_angle);

  const auto ds = convertCamera<DoubleSphere<double>>(rig.left, rig.image_size);
  printResult("rig Equidistant -> DS", ds);
  CHECK(ds.samples_failed == 0);
  CHECK(ds.rms < 0.35);
  CHECK(ds.max_residual < 2.6);
  CHECK(ds.camera.thetaMax() >= ds.sampled_max_angle);
}

TEST_CASE("conversion options, failures and errors", "[calib][conversion]") {
  const auto rig = sim::defaultRig();
  calib::ConversionOptions o;
  o.max_angle = 80 * kDeg;
  o.spacing = 16;
  const auto r = convertCamera<KannalaBrandt4<double>>(rig.left, rig.image_size, o);
  printResult("rig Equidistant -> KB4 within 80 deg", r);
  CHECK(r.sampled_max_angle <= o.max_angle);
  CHECK(r.pixels_skipped > 0);
  CHECK(r.camera.thetaMax() <= r.sampled_max_angle + o.domain_margin + 1e-12);

  // A pinhole cannot project rays at or beyond 90 degrees: those samples fail (NaN residual),
  // the solver goes on with the others (least squares of a pinhole over this field shrinks the
  // focal length towards zero; only the bookkeeping is checked here).
  o.max_angle = kPi;
  const auto pin = convertCamera<Pinhole<double>>(rig.left, rig.image_size, o);
  printResult("rig Equidistant -> pinhole", pin);
  int beyond = 0;
  for (const auto& s : pin.samples) {
    beyond += s.ray.z() <= 0;
    if (s.ray.z() <= 0) CHECK(std::isnan(s.residual));
  }
  CHECK(beyond > 0);
  CHECK(pin.samples_failed == beyond);
  CHECK(pin.samples_used + pin.samples_failed == int(pin.samples.size()));

  // Float models: fitted in double, returned in float.
  const auto f = convertCamera<KannalaBrandt4<float>>(tumviKb4().cast<float>(), Size{512, 512});
  CHECK(f.rms < 1e-3);

  CHECK_THROWS_AS(convertCamera<KannalaBrandt4<double>>(rig.left, Size{0, 10}), InvalidArgument);
  o.max_angle = 1e-6;
  CHECK_THROWS_AS(convertCamera<KannalaBrandt4<double>>(rig.left, rig.image_size, o),
                  InvalidArgument);
  o = {};
  o.spacing = 0;
  CHECK_THROWS_AS(convertCamera<KannalaBrandt4<double>>(rig.left, rig.image_size, o),
                  InvalidArgument);
}
