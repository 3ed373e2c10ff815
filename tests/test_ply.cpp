// PLY point-cloud output: header as MeshLab/CloudCompare expect, values read back by an
// independent parser, atomic writes.
#include <cstring>
#include <fstream>
#include <sstream>

#include "f6d/io/ply.hpp"
#include "test_support.hpp"

using namespace f6d;

namespace {
std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
}  // namespace

TEST_CASE("writePly binary and ascii round trip", "[io][ply]") {
  const auto dir = f6d::test::scratchDir("ply");
  std::vector<io::PlyPoint> pts;
  for (int i = 0; i < 100; ++i)
    pts.push_back({Eigen::Vector3f(0.1f * i, -0.5f * i, 3.0f + i), std::uint8_t(i * 2), 0.01f * i});

  io::PlyOptions opt;
  opt.sigma = true;
  io::writePly((dir / "b.ply").string(), pts, opt);
  const std::string b = slurp(dir / "b.ply");
  const auto hdr_end = b.find("end_header\n");
  REQUIRE(hdr_end != std::string::npos);
  const std::string header = b.substr(0, hdr_end);
  CHECK(header.rfind("ply\nformat binary_little_endian 1.0\n", 0) == 0);
  CHECK(header.find("element vertex 100\n") != std::string::npos);
  CHECK(header.find("property uchar red\n") != std::string::npos);
  const std::size_t rec = 12 + 3 + 4;
  const char* body = b.data() + hdr_end + std::strlen("end_header\n");
  REQUIRE(b.size() - (hdr_end + 11) == rec * pts.size());
  for (int i = 0; i < 100; ++i) {
    float xyz[3], s;
    std::memcpy(xyz, body + rec * i, 12);
    std::memcpy(&s, body + rec * i + 15, 4);
    CHECK(xyz[0] == pts[i].p.x());
    CHECK(xyz[2] == pts[i].p.z());
    CHECK(static_cast<std::uint8_t>(body[rec * i + 12]) == pts[i].grey);
    CHECK(s == pts[i].sigma_z);
  }

  opt.binary = false;
  opt.sigma = false;
  io::writePly((dir / "a.ply").string(), pts, opt);
  std::istringstream a(slurp(dir / "a.ply"));
  std::string line;
  while (std::getline(a, line) && line != "end_header") {
  }
  for (int i = 0; i < 100; ++i) {
    float x, y, z;
    int r, g, bl;
    REQUIRE(a >> x >> y >> z >> r >> g >> bl);
    F6D_CHECK_NEAR(x, pts[i].p.x(), 1e-5);
    F6D_CHECK_NEAR(y, pts[i].p.y(), 1e-5);
    CHECK(r == pts[i].grey);
    CHECK(bl == g);
  }
}

TEST_CASE("writePly: the confidence property, binary and ascii", "[io][ply]") {
  const auto dir = f6d::test::scratchDir("ply_conf");
  std::vector<io::PlyPoint> pts;
  for (int i = 0; i < 20; ++i) {
    io::PlyPoint q;
    q.p = Eigen::Vector3f(float(i), 1.f, 2.f);
    q.grey = std::uint8_t(i);
    q.sigma_z = 0.5f * float(i);
    q.confidence = std::uint8_t(255 - 10 * i);
    pts.push_back(q);
  }
  io::PlyOptions opt;
  opt.sigma = true;
  opt.confidence = true;
  io::writePly((dir / "b.ply").string(), pts, opt);
  const std::string b = slurp(dir / "b.ply");
  const auto hdr_end = b.find("end_header\n");
  REQUIRE(hdr_end != std::string::npos);
  const std::string header = b.substr(0, hdr_end);
  // The property follows sigma_z, as the records do.
  REQUIRE(header.find("property float sigma_z\nproperty uchar confidence\n") != std::string::npos);
  const std::size_t rec = 12 + 3 + 4 + 1;
  const char* body = b.data() + hdr_end + std::strlen("end_header\n");
  REQUIRE(b.size() - (hdr_end + 11) == rec * pts.size());
  for (int i = 0; i < 20; ++i) {
    float s;
    std::memcpy(&s, body + rec * i + 15, 4);
    CHECK(s == pts[i].sigma_z);
    CHECK(static_cast<std::uint8_t>(body[rec * i + 19]) == pts[i].confidence);
  }
  opt.binary = false;
  io::writePly((dir / "a.ply").string(), pts, opt);
  std::istringstream a(slurp(dir / "a.ply"));
  std::string line;
  while (std::getline(a, line) && line != "end_header") {
  }
  for (int i = 0; i < 20; ++i) {
    float x, y, z, s;
    int r, g, bl, c;
    REQUIRE(a >> x >> y >> z >> r >> g >> bl >> s >> c);
    CHECK(c == pts[i].confidence);
  }
}

TEST_CASE("writePly into a missing folder throws and leaves nothing", "[io][ply]") {
  const auto dir = f6d::test::scratchDir("ply-missing");
  const auto target = dir / "no-such-folder" / "c.ply";
  CHECK_THROWS_AS(io::writePly(target.string(), {}), IoError);
  CHECK_FALSE(std::filesystem::exists(target));
  CHECK(std::filesystem::is_empty(dir));
}
