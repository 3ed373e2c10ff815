// Calibration files of other tools: basalt's JSON (the TUM VI and T265 files of
// ../shared/data/fisheye_calibrations), a Kalibr camchain written here from the TUM VI values of
// that folder's README, ROS camera_info and OpenCV fisheye stereo round trips, and clear errors.
#include <fstream>
#include <sstream>

#include "f6d/io/calib_formats.hpp"
#include "test_support.hpp"
#if __has_include(<nlohmann/json.hpp>)
#include "f6d/io/basalt_json.hpp"
#define F6D_TEST_HAVE_JSON 1
#endif

using namespace f6d;

namespace {

using Kb4Rig = StereoRig<KannalaBrandt4<double>>;
using DsRig = StereoRig<DoubleSphere<double>>;

void writeText(const std::filesystem::path& p, const std::string& s) {
  std::ofstream(p) << s;
}
std::string readText(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
template <class Fn>
std::string errorOf(Fn&& fn) {
  try {
    fn();
  } catch (const FormatError& e) {
    return e.what();
  } catch (const IoError& e) {
    return std::string("IoError: ") + e.what();
  } catch (const InvalidArgument& e) {
    return std::string("InvalidArgument: ") + e.what();
  }
  return "no error";
}
double maxDiff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

// TUM VI 512x512, Kalibr pinhole-equi (../shared/data/fisheye_calibrations/README.md).
const double kTumViCam0[8] = {190.97847715128717,     190.9733070521226,     254.93170605935475,
                              256.8974428996504,      0.0034823894022493434, 0.0007150348452162257,
                              -0.0020532361418706202, 0.00020293673591811182};
const double kTumViCam1[8] = {190.44236969414825,   190.4344384721956,     252.59949716835982,
                              254.91723064636983,   0.0034003170790442797, 0.001766278153469831,
                              -0.00266312569781606, 0.0003299517423931039};
Eigen::Matrix4d tumViTSC(int cam) {  // IMU <- cam, as printed in the README
  Eigen::Matrix4d T;
  if (cam == 0)
    T << -0.99953071, 0.00744168, -0.02971511, 0.04536566, 0.0294408, -0.03459565, -0.99896766,
        -0.071996, -0.00846201, -0.99937369, 0.03436032, -0.04478181, 0, 0, 0, 1;
  else
    T << -0.99951678, 0.00803569, -0.03002713, -0.05566603, 0.03012473, 0.01231336, -0.9994703,
        -0.07010225, -0.0076617, -0.9998919, -0.01254948, -0.0475471, 0, 0, 0, 1;
  return T;
}
// TUM VI 512, Double Sphere, as in tumvi_512_ds_calib.basalt.json (f6d order).
const double kTumViDs0[6] = {158.28600034966977, 158.2743455478755,    254.96116578191653,
                             256.8894394501779,  -0.17213086034353243, 0.5931177593944744};
const double kTumViDs1[6] = {157.91830144176309, 157.8901286125632,    252.56547609702953,
                             255.02489416194656, -0.17114780716007858, 0.5925543396658507};

std::string yamlList(const double* v, int n) {
  std::ostringstream os;
  os.precision(17);
  os << "[";
  for (int i = 0; i < n; ++i) os << (i ? ", " : "") << v[i];
  os << "]";
  return os.str();
}
std::string yamlMatrix4(const Eigen::Matrix4d& T, const std::string& indent) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const double row[4] = {T(i, 0), T(i, 1), T(i, 2), T(i, 3)};
    s += indent + "- " + yamlList(row, 4) + "\n";
  }
  return s;
}

/// A camchain as Kalibr writes it. `model`: "equi" (pinhole-equidistant, README values) or
/// "ds" (ds-none, the basalt DS values, intrinsics in Kalibr's order).
std::string kalibrCamchain(const std::string& model, bool with_T_cn_cnm1 = true) {
  const Eigen::Matrix4d T_c0_imu = tumViTSC(0).inverse(), T_c1_imu = tumViTSC(1).inverse();
  const Eigen::Matrix4d T_c1_c0 = T_c1_imu * tumViTSC(0);
  std::string s;
  for (int c = 0; c < 2; ++c) {
    s += "cam" + std::to_string(c) + ":\n";
    if (c == 1 && with_T_cn_cnm1) s += "  T_cn_cnm1:\n" + yamlMatrix4(T_c1_c0, "  ");
    s += "  T_cam_imu:\n" + yamlMatrix4(c == 0 ? T_c0_imu : T_c1_imu, "  ");
    s += "  cam_overlaps: [" + std::string(c == 0 ? "1" : "0") + "]\n";
    if (model == "equi") {
      const double* p = c == 0 ? kTumViCam0 : kTumViCam1;
      s += "  camera_model: pinhole\n";
      s += "  distortion_coeffs: " + yamlList(p + 4, 4) + "\n";
      s += "  distortion_model: equidistant\n";
      s += "  intrinsics: " + yamlList(p, 4) + "\n";
    } else {
      const double* p = c == 0 ? kTumViDs0 : kTumViDs1;
      const double kalibr[6] = {p[4], p[5], p[0], p[1], p[2], p[3]};  // xi, alpha, fu, fv, pu, pv
      s += "  camera_model: ds\n";
      s += "  distortion_coeffs: []\n";
      s += "  distortion_model: none\n";
      s += "  intrinsics: " + yamlList(kalibr, 6) + "\n";
    }
    s += "  resolution: [512, 512]\n";
    s += "  rostopic: /cam" + std::to_string(c) + "/image_raw\n";
  }
  return s;
}

Kb4Rig testRig(double rx, double ry, double rz, const Eigen::Vector3d& t) {
  KannalaBrandt4<double>::VecN pl, pr;
  pl << 286.60144163375528, 286.4617087423328, 422.2765876951761, 395.2246466040553,
      -0.006762412326815424, 0.045170283325720008, -0.043515167278210638, 0.008374959821591333;
  pr << 286.94962264945976, 286.69078453656996, 431.3293011565108, 390.0750907521924,
      -0.00917659267037002, 0.05074013237676034, -0.04804389088255095, 0.009643678532407408;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = (Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()))
                   .toRotationMatrix();
  T.translation() = t;
  return Kb4Rig(KannalaBrandt4<double>(pl), KannalaBrandt4<double>(pr), Size{848, 800}, T);
}

void checkSameRig(const Kb4Rig& a, const Kb4Rig& b, double tol) {
  CHECK(a.image_size == b.image_size);
  CHECK(maxDiff(a.left.params(), b.left.params()) <= tol);
  CHECK(maxDiff(a.right.params(), b.right.params()) <= tol);
  CHECK(maxDiff(a.T_left_right.matrix(), b.T_left_right.matrix()) <= tol);
}

}  // namespace

#ifdef F6D_TEST_HAVE_JSON
TEST_CASE("basalt JSON: TUM VI double sphere calibration", "[io][calib][data]") {
  const auto path = f6d::test::requireData("fisheye_calibrations/tumvi_512_ds_calib.basalt.json");
  const io::AnyStereoRig any = io::readBasaltCalibration(path.string());
  REQUIRE(std::holds_alternative<DsRig>(any));
  const DsRig& rig = std::get<DsRig>(any);
  CHECK(rig.image_size == (Size{512, 512}));
  for (int i = 0; i < 6; ++i) {
    CHECK(rig.left.params()[i] == kTumViDs0[i]);
    CHECK(rig.right.params()[i] == kTumViDs1[i]);
  }
  // the baseline is the distance of the T_imu_cam translations
  const Eigen::Vector3d p0(0.04548094812071685, -0.07145370002838907, -0.046315428444919249);
  const Eigen::Vector3d p1(-0.05546984222234079, -0.06999334244486549, -0.049092582974927929);
  F6D_CHECK_NEAR(rig.baseline(), (p1 - p0).norm(), 1e-12);
  F6D_CHECK_NEAR(rig.baseline(), 0.1011, 1e-3);
  CHECK(rig.T_left_right.translation().x() > 0.1);  // right camera to the right
  CHECK(rig.T_vehicle_left.matrix() == Eigen::Matrix4d::Identity());

  // the same rig as TUM VI's Kalibr calibration (README): relative rotation within 0.5 degrees,
  // baseline direction within 1 degree, baselines within 1 mm
  const auto dir = f6d::test::scratchDir("calib-basalt-kalibr");
  writeText(dir / "camchain.yaml", kalibrCamchain("equi"));
  const Kb4Rig k = std::get<Kb4Rig>(io::readKalibrCamchain((dir / "camchain.yaml").string()));
  const double rot =
      Eigen::AngleAxisd(k.T_left_right.linear().transpose() * rig.T_left_right.linear()).angle();
  CHECK(rot < 0.5 * M_PI / 180);
  const double dir_angle =
      std::acos(std::min(1.0, k.T_left_right.translation().normalized().dot(
                                  rig.T_left_right.translation().normalized())));
  CHECK(dir_angle < M_PI / 180);
  F6D_CHECK_NEAR(k.baseline(), rig.baseline(), 1e-3);
}

TEST_CASE("basalt JSON: Intel T265 KB4 calibration", "[io][calib][data]") {
  const auto path = f6d::test::requireData("fisheye_calibrations/t265_kb4_calib.basalt.json");
  const io::AnyStereoRig any = io::readBasaltCalibration(path.string());
  REQUIRE(std::holds_alternative<Kb4Rig>(any));
  const Kb4Rig& rig = std::get<Kb4Rig>(any);
  CHECK(rig.image_size == (Size{848, 800}));
  const Kb4Rig ref = testRig(0, 0, 0, Eigen::Vector3d(0.06, 0, 0));  // same intrinsics
  CHECK(maxDiff(rig.left.params(), ref.left.params()) == 0.0);
  CHECK(maxDiff(rig.right.params(), ref.right.params()) == 0.0);
  const Eigen::Vector3d p0(0.011771821143061759, 0.001435668621070267, 0.006322024293795397);
  const Eigen::Vector3d p1(-0.05145343645143931, 0.0009481235034341665, 0.006749932710169054);
  F6D_CHECK_NEAR(rig.baseline(), (p1 - p0).norm(), 1e-12);
  F6D_CHECK_NEAR(rig.baseline(), 0.0633, 1e-3);
  CHECK(rig.T_left_right.translation().x() > 0.06);
  // the rotation between the two imagers is small (both face forward)
  CHECK(Eigen::AngleAxisd(rig.T_left_right.linear()).angle() < 1.0 * M_PI / 180);
}

TEST_CASE("basalt JSON: cereal's value0 wrapper and nested intrinsics, bad files", "[io][calib]") {
  const auto dir = f6d::test::scratchDir("calib-basalt");
  const auto p = (dir / "calib.json").string();
  auto calib = [](const std::string& type, const std::string& params0,
                  const std::string& q0 = "\"qw\": 1") {
    return "{\"value0\": {\"T_imu_cam\": [{\"px\": 0, \"py\": 0, \"pz\": 0, \"qx\": 0, \"qy\": 0, "
           "\"qz\": 0, " +
           q0 +
           "}, {\"px\": 0.1, \"py\": 0, \"pz\": 0, \"qx\": 0, \"qy\": 0, \"qz\": 0, \"qw\": 1}],\n"
           "\"intrinsics\": [{\"camera_type\": \"" +
           type + "\", \"intrinsics\": {" + params0 + "}}, {\"camera_type\": \"" + type +
           "\", \"intrinsics\": {\"fx\": 150, \"fy\": 151, \"cx\": 255, \"cy\": 256, \"xi\": "
           "-0.2, \"alpha\": 0.6, \"k1\": 0, \"k2\": 0, \"k3\": 0, \"k4\": 0}}],\n"
           "\"resolution\": [[512, 512], [512, 512]], \"vignette\": []}}";
  };
  const std::string ds0 =
      "\"fx\": 158, \"fy\": 159, \"cx\": 254, \"cy\": 257, \"xi\": -0.17, \"alpha\": 0.59";
  writeText(p, calib("ds", ds0));
  const auto any = io::readBasaltCalibration(p);
  REQUIRE(std::holds_alternative<DsRig>(any));
  const DsRig& rig = std::get<DsRig>(any);
  CHECK(rig.left.params()[1] == 159);
  CHECK(rig.left.params()[4] == -0.17);
  CHECK(rig.left.params()[5] == 0.59);
  CHECK(rig.right.params()[0] == 150);
  F6D_CHECK_NEAR(rig.T_left_right.translation().x(), 0.1, 1e-15);
  // pinhole and kb4 camera types
  writeText(p, calib("kb4",
                     "\"fx\": 158, \"fy\": 159, \"cx\": 254, \"cy\": 257, \"k1\": 0.01, "
                     "\"k2\": 0, \"k3\": 0, \"k4\": 0.002"));
  CHECK(std::get<Kb4Rig>(io::readBasaltCalibration(p)).left.params()[7] == 0.002);
  writeText(p, calib("pinhole", ds0));
  CHECK(std::holds_alternative<StereoRig<Pinhole<double>>>(io::readBasaltCalibration(p)));

  CHECK_THAT(errorOf([&] { io::readBasaltCalibration((dir / "none.json").string()); }),
             Catch::Contains("IoError") && Catch::Contains("none.json"));
  writeText(p, "{\"value0\": {\"T_imu_cam\": [");
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }),
             Catch::Contains("calib.json") && Catch::Contains("JSON error"));
  writeText(p, calib("eucm", ds0));
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }),
             Catch::Contains("calib.json") && Catch::Contains("camera_type 'eucm'"));
  writeText(p, calib("ds", "\"fx\": 158, \"fy\": 159, \"cx\": 254, \"cy\": 257, \"alpha\": 0.59"));
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }),
             Catch::Contains("missing key 'intrinsics[0].intrinsics.xi'"));
  writeText(p, calib("ds",
                     "\"fx\": \"abc\", \"fy\": 159, \"cx\": 254, \"cy\": 257, \"xi\": 0, "
                     "\"alpha\": 0.59"));
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }),
             Catch::Contains("'intrinsics[0].intrinsics.fx' is not a number"));
  writeText(p, calib("ds",
                     "\"fx\": 1e999, \"fy\": 159, \"cx\": 254, \"cy\": 257, \"xi\": 0, "
                     "\"alpha\": 0.59"));
  // JSON has no infinities: nlohmann rejects the overflow while parsing
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }),
             Catch::Contains("calib.json") && Catch::Contains("overflow"));
  writeText(p, calib("ds",
                     "\"fx\": 158, \"fy\": 159, \"cx\": 254, \"cy\": 257, \"xi\": 0, "
                     "\"alpha\": 1.5"));
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }),
             Catch::Contains("calib.json") && Catch::Contains("alpha"));
  writeText(p, calib("ds", ds0, "\"qw\": 2"));
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }),
             Catch::Contains("'T_imu_cam[0]'") && Catch::Contains("quaternion"));
  writeText(p, calib("ds", ds0, "\"w\": 1"));
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }),
             Catch::Contains("missing key 'T_imu_cam[0].qw'"));
  writeText(p, "{\"value0\": {\"T_imu_cam\": [{}], \"intrinsics\": [], \"resolution\": []}}");
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }),
             Catch::Contains("'T_imu_cam' has 1 entries, expected at least 2"));
  writeText(p, "{\"value0\": {\"intrinsics\": []}}");
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }),
             Catch::Contains("missing key 'T_imu_cam'"));
  std::string mixed = calib("ds", ds0);
  mixed.replace(mixed.rfind("\"ds\""), 4, "\"kb4\"");
  writeText(p, mixed);
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }),
             Catch::Contains("different camera_type"));
  std::string res = calib("ds", ds0);
  res.replace(res.rfind("[512, 512]"), 10, "[640, 480]");
  writeText(p, res);
  CHECK_THAT(errorOf([&] { io::readBasaltCalibration(p); }), Catch::Contains("resolutions"));
}
#endif

TEST_CASE("Kalibr camchain: TUM VI pinhole-equi and ds", "[io][calib]") {
  const auto dir = f6d::test::scratchDir("calib-kalibr");
  const auto p = (dir / "camchain.yaml").string();
  writeText(p, kalibrCamchain("equi"));
  const io::AnyStereoRig any = io::readKalibrCamchain(p);
  REQUIRE(std::holds_alternative<Kb4Rig>(any));
  const Kb4Rig& k = std::get<Kb4Rig>(any);
  CHECK(k.image_size == (Size{512, 512}));
  for (int i = 0; i < 8; ++i) {
    CHECK(k.left.params()[i] == kTumViCam0[i]);
    CHECK(k.right.params()[i] == kTumViCam1[i]);
  }
  const Eigen::Vector3d t0 = tumViTSC(0).topRightCorner<3, 1>(),
                        t1 = tumViTSC(1).topRightCorner<3, 1>();
  F6D_CHECK_NEAR(k.baseline(), (t1 - t0).norm(), 1e-7);  // README rotations have 8 digits
  F6D_CHECK_NEAR(k.baseline(), 0.1011, 1e-3);
  CHECK(k.T_left_right.translation().x() > 0.1);
  // the rotation is made orthonormal
  CHECK(maxDiff(k.T_left_right.linear() * k.T_left_right.linear().transpose(),
                Eigen::Matrix3d::Identity()) < 1e-14);
  // the right camera's centre in the left frame: T_c0_imu * t_imu_c1
  const Eigen::Vector3d c1_in_c0 = (tumViTSC(0).inverse() * tumViTSC(1)).topRightCorner<3, 1>();
  CHECK(maxDiff(k.T_left_right.translation(), c1_in_c0) < 1e-7);

  // without T_cn_cnm1, T_cam_imu of both cameras gives the same pose
  writeText(p, kalibrCamchain("equi", false));
  const Kb4Rig k2 = std::get<Kb4Rig>(io::readKalibrCamchain(p));
  CHECK(maxDiff(k2.T_left_right.matrix(), k.T_left_right.matrix()) < 1e-9);

  // ds: Kalibr's [xi, alpha, fu, fv, pu, pv] becomes (fx, fy, cx, cy, xi, alpha)
  writeText(p, kalibrCamchain("ds"));
  const io::AnyStereoRig any_ds = io::readKalibrCamchain(p);
  REQUIRE(std::holds_alternative<DsRig>(any_ds));
  const DsRig& d = std::get<DsRig>(any_ds);
  for (int i = 0; i < 6; ++i) {
    CHECK(d.left.params()[i] == kTumViDs0[i]);
    CHECK(d.right.params()[i] == kTumViDs1[i]);
  }
  CHECK(maxDiff(d.T_left_right.matrix(), k.T_left_right.matrix()) == 0.0);

  // pinhole without distortion (or radtan with all zeros) is f6d's Pinhole
  std::string s = kalibrCamchain("equi");
  for (std::size_t at; (at = s.find("distortion_model: equidistant")) != std::string::npos;)
    s.replace(at, 29, "distortion_model: radtan");
  std::string zeros = s;
  for (std::size_t at = 0; (at = zeros.find("distortion_coeffs: [", at)) != std::string::npos;) {
    const std::size_t end = zeros.find(']', at);
    const std::string z = "distortion_coeffs: [0, 0, 0, 0]";
    zeros.replace(at, end - at + 1, z);
    at += z.size();
  }
  writeText(p, zeros);
  const io::AnyStereoRig any_pin = io::readKalibrCamchain(p);
  REQUIRE(std::holds_alternative<StereoRig<Pinhole<double>>>(any_pin));
  CHECK(std::get<StereoRig<Pinhole<double>>>(any_pin).left.params()[2] == kTumViCam0[2]);

  // errors name the file and the key
  writeText(p, s);  // pinhole-radtan with distortion
  CHECK_THAT(errorOf([&] { io::readKalibrCamchain(p); }), Catch::Contains("camchain.yaml") &&
                                                              Catch::Contains("'cam0'") &&
                                                              Catch::Contains("pinhole-radtan"));
  std::string omni = kalibrCamchain("equi");
  omni.replace(omni.find("camera_model: pinhole"), 21, "camera_model: omni");
  writeText(p, omni);
  CHECK_THAT(errorOf([&] { io::readKalibrCamchain(p); }),
             Catch::Contains("'cam0.camera_model' 'omni' is not supported"));
  std::string mixed = kalibrCamchain("equi");
  mixed.replace(mixed.rfind("distortion_model: equidistant"), 29, "distortion_model: none");
  writeText(p, mixed);
  CHECK_THAT(errorOf([&] { io::readKalibrCamchain(p); }),
             Catch::Contains("different camera models"));
  std::string fov = kalibrCamchain("equi");
  fov.replace(fov.find("distortion_model: equidistant"), 29, "distortion_model: fov");
  writeText(p, fov);
  CHECK_THAT(errorOf([&] { io::readKalibrCamchain(p); }),
             Catch::Contains("'cam0.distortion_model' 'fov'"));
  std::string count = kalibrCamchain("ds");
  count.replace(count.find("intrinsics: [") + 13, 0, "1, ");
  writeText(p, count);
  CHECK_THAT(errorOf([&] { io::readKalibrCamchain(p); }),
             Catch::Contains("'cam0.intrinsics' has 7 numbers, expected 6"));
  std::string nan = kalibrCamchain("equi");
  nan.replace(nan.find("intrinsics: [") + 13, 0, ".nan, ");
  nan.replace(nan.find(", 190.97847715128717"), 20, "");
  writeText(p, nan);
  CHECK_THAT(errorOf([&] { io::readKalibrCamchain(p); }),
             Catch::Contains("'cam0.intrinsics[0]' is not a finite number"));
  std::string no_pose = kalibrCamchain("equi", false);
  no_pose.replace(no_pose.find("  T_cam_imu:"), 12, "  T_cam_imx:");
  writeText(p, no_pose);
  CHECK_THAT(errorOf([&] { io::readKalibrCamchain(p); }), Catch::Contains("'T_cn_cnm1'"));
  std::string bad_rot = kalibrCamchain("equi");
  bad_rot.replace(bad_rot.find("T_cn_cnm1:\n  - [") + 16, 0, "2");
  writeText(p, bad_rot);
  CHECK_THAT(errorOf([&] { io::readKalibrCamchain(p); }),
             Catch::Contains("'cam1.T_cn_cnm1' is not a rotation"));
  writeText(p, kalibrCamchain("equi").substr(0, kalibrCamchain("equi").find("cam1:")));
  CHECK_THAT(errorOf([&] { io::readKalibrCamchain(p); }), Catch::Contains("missing key 'cam1'"));
  std::string res = kalibrCamchain("equi");
  res.replace(res.find("resolution: [512, 512]"), 22, "resolution: [512]");
  writeText(p, res);
  CHECK_THAT(errorOf([&] { io::readKalibrCamchain(p); }),
             Catch::Contains("'cam0.resolution' has 1 numbers, expected 2"));
  CHECK_THAT(errorOf([&] { io::readKalibrCamchain((dir / "none.yaml").string()); }),
             Catch::Contains("IoError") && Catch::Contains("none.yaml"));
}

TEST_CASE("ROS camera_info pair: write, read back the same rig", "[io][calib]") {
  const auto dir = f6d::test::scratchDir("calib-ros");
  const auto l = (dir / "left.yaml").string(), r = (dir / "right.yaml").string();
  const Kb4Rig rigs[] = {
      testRig(0.01, -0.02, 0.005, Eigen::Vector3d(0.0632, 0.0005, -0.0004)),
      testRig(0.3, 0.2, -0.1, Eigen::Vector3d(0.2, -0.05, 0.1)),
      testRig(0, 0, 0, Eigen::Vector3d(-0.12, 0, 0)),   // right camera on the left
      testRig(0, 0.5, 0, Eigen::Vector3d(0, 0, 0.3))};  // along the axis
  for (const Kb4Rig& rig : rigs) {
    io::writeRosCameraInfoPair(l, r, rig);
    const io::AnyStereoRig back = io::readRosCameraInfoPair(l, r);
    REQUIRE(std::holds_alternative<Kb4Rig>(back));
    checkSameRig(std::get<Kb4Rig>(back), rig, 1e-12);
  }
  const std::string text = readText(l);
  CHECK_THAT(text, Catch::Contains("image_width: 848\nimage_height: 800\ncamera_name: left\n"));
  CHECK_THAT(text, Catch::Contains("distortion_model: equidistant\n"));
  CHECK_THAT(readText(r), Catch::Contains("camera_name: right\n"));
  io::RosCameraInfoOptions opt;
  opt.left_name = "stereo/left";
  opt.rectified_focal = 200;
  io::writeRosCameraInfoPair(l, r, io::AnyStereoRig(rigs[0]), opt);  // through the variant
  CHECK_THAT(readText(l), Catch::Contains("camera_name: stereo/left\n") &&
                              Catch::Contains("projection_matrix:\n  rows: 3\n  cols: 4\n  "
                                              "data: [200, 0, 423.5, 0, 0, 200, 399.5, 0"));
  checkSameRig(std::get<Kb4Rig>(io::readRosCameraInfoPair(l, r)), rigs[0], 1e-12);
  for (const auto& e : std::filesystem::directory_iterator(dir))
    CHECK(e.path().filename().string().find(".tmp") == std::string::npos);
}

TEST_CASE("OpenCV fisheye stereo YAML: write, read back the same rig", "[io][calib]") {
  const auto dir = f6d::test::scratchDir("calib-opencv");
  const auto p = (dir / "stereo.yml").string();
  const Kb4Rig rigs[] = {testRig(0.01, -0.02, 0.005, Eigen::Vector3d(0.0632, 0.0005, -0.0004)),
                         testRig(0.3, 0.2, -0.1, Eigen::Vector3d(0.2, -0.05, 0.1))};
  for (const Kb4Rig& rig : rigs) {
    io::writeOpenCvFisheyeStereo(p, rig);
    checkSameRig(std::get<Kb4Rig>(io::readOpenCvFisheyeStereo(p)), rig, 1e-12);
    checkSameRig(std::get<Kb4Rig>(io::readOpenCvFisheyeStereo(p, Size{848, 800})), rig, 1e-12);
  }
  const std::string text = readText(p);
  CHECK(text.rfind("%YAML:1.0\n---\n", 0) == 0);
  CHECK_THAT(text, Catch::Contains("K1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n") &&
                       Catch::Contains("D2: !!opencv-matrix\n   rows: 4\n   cols: 1\n"));
  // a file without the image size (as OpenCV's stereoCalibrate output) needs it as argument
  writeText(p, text.substr(0, text.find("image_width")) + text.substr(text.find("K1:")));
  CHECK_THAT(errorOf([&] { io::readOpenCvFisheyeStereo(p); }),
             Catch::Contains("stereo.yml") && Catch::Contains("'image_width'"));
  checkSameRig(std::get<Kb4Rig>(io::readOpenCvFisheyeStereo(p, Size{848, 800})), rigs[1], 1e-12);
}

TEST_CASE("writers: models the formats cannot hold, atomic files", "[io][calib]") {
  const auto dir = f6d::test::scratchDir("calib-writers");
  const auto l = (dir / "left.yaml").string(), r = (dir / "right.yaml").string();
  const auto cv = (dir / "stereo.yml").string();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(0.1, 0, 0);
  const DsRig ds(DoubleSphere<double>(), DoubleSphere<double>(), Size{512, 512}, T);
  CHECK_THAT(errorOf([&] { io::writeRosCameraInfoPair(l, r, ds); }),
             Catch::Contains("InvalidArgument") && Catch::Contains("model 'ds'"));
  CHECK_THAT(errorOf([&] { io::writeOpenCvFisheyeStereo(cv, io::AnyStereoRig(ds)); }),
             Catch::Contains("InvalidArgument") && Catch::Contains("model 'ds'"));
  const StereoRig<Equidistant<double>> eq(Equidistant<double>(), Equidistant<double>(),
                                          Size{640, 480}, T);
  CHECK_THAT(errorOf([&] { io::writeOpenCvFisheyeStereo(cv, eq); }),
             Catch::Contains("model 'equidistant'"));
  CHECK(std::filesystem::is_empty(dir));

  // a float kb4 rig is written through its double cast
  const Kb4Rig good = testRig(0.01, 0.02, 0.03, Eigen::Vector3d(0.1, 0.001, 0.002));
  io::writeOpenCvFisheyeStereo(cv, good.cast<float>());
  // (a float rotation is orthonormal to 1e-7 only, so inverting twice moves T by ~1e-8)
  checkSameRig(std::get<Kb4Rig>(io::readOpenCvFisheyeStereo(cv)), good.cast<float>().cast<double>(),
               1e-7);

  // non-finite numbers: InvalidArgument, the files on disk stay as they were
  io::writeOpenCvFisheyeStereo(cv, good);
  io::writeRosCameraInfoPair(l, r, good);
  const std::string before_cv = readText(cv), before_l = readText(l), before_r = readText(r);
  Kb4Rig bad = good;
  bad.T_left_right.translation().y() = std::nan("");
  CHECK_THAT(errorOf([&] { io::writeOpenCvFisheyeStereo(cv, bad); }),
             Catch::Contains("InvalidArgument") && Catch::Contains("not finite"));
  CHECK_THAT(errorOf([&] { io::writeRosCameraInfoPair(l, r, bad); }),
             Catch::Contains("InvalidArgument") && Catch::Contains("not finite"));
  CHECK(readText(cv) == before_cv);
  CHECK(readText(l) == before_l);
  CHECK(readText(r) == before_r);
  // a folder that does not exist: IoError, nothing written
  const auto missing = (dir / "no" / "such").string();
  CHECK_THAT(errorOf([&] { io::writeOpenCvFisheyeStereo(missing + ".yml", good); }),
             Catch::Contains("IoError") && Catch::Contains("such.yml"));
  CHECK_THAT(errorOf([&] { io::writeRosCameraInfoPair(l, missing + "-right.yaml", good); }),
             Catch::Contains("IoError") && Catch::Contains("such-right.yaml"));
  CHECK(readText(l) == before_l);
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    ++files;
    CHECK(e.path().filename().string().find(".tmp") == std::string::npos);
  }
  CHECK(files == 3);
}

TEST_CASE("readAnyRig: f6d rig, Kalibr camchain and OpenCV YAML told apart", "[io][calib]") {
  const auto dir = f6d::test::scratchDir("calib-any");
  const Kb4Rig rig = testRig(0.01, -0.02, 0.005, Eigen::Vector3d(0.0632, 0.0005, -0.0004));
  const auto f6d_path = (dir / "rig.yaml").string();
  io::writeRig(f6d_path, rig);
  checkSameRig(std::get<Kb4Rig>(io::readAnyRig(f6d_path)), rig, 1e-12);
  const auto cv_path = (dir / "stereo.yml").string();
  io::writeOpenCvFisheyeStereo(cv_path, rig);
  checkSameRig(std::get<Kb4Rig>(io::readAnyRig(cv_path)), rig, 1e-12);
  const auto kalibr_path = (dir / "camchain.yaml").string();
  writeText(kalibr_path, kalibrCamchain("equi"));
  const Kb4Rig k = std::get<Kb4Rig>(io::readAnyRig(kalibr_path));
  CHECK(k.left.params()[0] == kTumViCam0[0]);
  const auto other = (dir / "other.yaml").string();
  writeText(other, "foo: 1\n");
  CHECK_THAT(errorOf([&] { io::readAnyRig(other); }),
             Catch::Contains("other.yaml") && Catch::Contains("Kalibr"));
  CHECK_THAT(errorOf([&] { io::readAnyRig((dir / "x.json").string()); }),
             Catch::Contains("readBasaltCalibration"));
}
