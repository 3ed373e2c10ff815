// Chessboard detection against the renderer's exact corner projections (fisheye views over the
// whole field, partial boards, a board with an odd + even corner count) and on the real ROS
// fisheye rig's images.

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "f6d/calib/chessboard.hpp"
#include "f6d/io/image_io.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::sim;
using calib::boardRotation;
using calib::BoardSize;
using calib::BoardStatus;
using calib::ChessboardDetection;
using calib::ChessboardDetector;

namespace {

struct Match {
  int rotation = -1;  // board rotation that maps the detection onto the truth
  int wrong = 0;      // corners more than 1 px from the truth under that rotation
  double rms = 0.0;   // error of the found corners (px)
};

// Compares a detection with the truth, allowing only the rotations `allowed` (bit g).
Match compare(const ChessboardDetection& d, const std::vector<CornerObservation>& truth,
              BoardSize b, int allowed) {
  Match best;
  best.wrong = 1 << 30;
  for (int g = 0; g < 4; ++g) {
    if (!(allowed & (1 << g))) continue;
    Match m;
    m.rotation = g;
    int n = 0;
    for (int i = 0; i < b.rows; ++i)
      for (int j = 0; j < b.cols; ++j) {
        const std::size_t k = static_cast<std::size_t>(i) * b.cols + j;
        if (!d.found[k]) continue;
        int x, y;
        boardRotation(g, b.rows, b.cols, i, j, x, y);
        const double e = (truth[static_cast<std::size_t>(x) * b.cols + y].uv - d.corners[k]).norm();
        m.wrong += e > 1.0;
        m.rms += e * e;
        ++n;
      }
    m.rms = n ? std::sqrt(m.rms / n) : 0.0;
    if (m.wrong < best.wrong) best = m;
  }
  return best;
}

}  // namespace

TEST_CASE("chessboard: board rotations, hand-written indices") {
  // A 4 x 4 board: corner (0, 1) under the four quarter turns.
  const int expect4[4][2] = {{0, 1}, {1, 3}, {3, 2}, {2, 0}};
  for (int g = 0; g < 4; ++g) {
    CAPTURE(g);
    int x, y;
    boardRotation(g, 4, 4, 0, 1, x, y);
    CHECK(x == expect4[g][0]);
    CHECK(y == expect4[g][1]);
  }
  // A 3 x 5 board (half turn only): (0, 0) -> (2, 4), (1, 3) -> (1, 1), (2, 1) -> (0, 3).
  int x, y;
  boardRotation(2, 3, 5, 0, 0, x, y);
  CHECK((x == 2 && y == 4));
  boardRotation(2, 3, 5, 1, 3, x, y);
  CHECK((x == 1 && y == 1));
  boardRotation(2, 3, 5, 2, 1, x, y);
  CHECK((x == 0 && y == 3));
  // Every turn is a bijection of the square board's corners; 1 and 3 undo each other, 2 twice
  // is the identity.
  for (int g = 0; g < 4; ++g) {
    std::vector<int> hit(16, 0);
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) {
        boardRotation(g, 4, 4, i, j, x, y);
        REQUIRE((x >= 0 && x < 4 && y >= 0 && y < 4));
        ++hit[static_cast<std::size_t>(x) * 4 + y];
        int u, w;
        boardRotation((4 - g) & 3, 4, 4, x, y, u, w);
        CHECK((u == i && w == j));
      }
    CHECK(std::count(hit.begin(), hit.end(), 1) == 16);
  }
  // alignedCornerIndex inverts the turn alignStereoOrdering applies: corner k after the turn
  // is corner boardRotation(g, k) before.
  const BoardSize b{4, 4};
  for (int g = 0; g < 4; ++g)
    for (int k = 0; k < 16; ++k) {
      boardRotation(g, 4, 4, k / 4, k % 4, x, y);
      CHECK(calib::alignedCornerIndex(b, g, x * 4 + y) == k);
    }
  CHECK(calib::alignedCornerIndex(b, 1, 1) == 8);  // (0, 1) -> (2, 0)
  CHECK(calib::alignedCornerIndex(BoardSize{3, 5}, 2, 0) == 14);
}

TEST_CASE("chessboard: fisheye views over the whole field, full and partial boards") {
  const auto rig = defaultRig();
  const CalibrationSequence seq = calibrationSequence(rig);
  Photometric ph = defaultPhotometric().left;
  ph.noise_sigma = 2.0;
  ph.blur_sigma = 0.7;
  RenderOptions opt;
  opt.supersampling = 4;
  CameraRenderer<Equidistant<double>> r(rig.left, rig.image_size, rig.T_vehicle_left, ph, 0, opt);
  const BoardSize board{8, 8};  // 9 x 9 squares: every quarter turn keeps the colours
  ChessboardDetector det(board);
  int found = 0, usable = 0, full = 0, partial = 0;
  // Centre, edges, the image corners (beyond 85 degrees), boards leaving the image, no board.
  for (int v : {0, 4, 12, 20, 21, 22, 23, 24}) {
    CAPTURE(v);
    Image<std::uint8_t> img;
    r.render(seq.scenes[static_cast<std::size_t>(v)], FrameSpec{}, img);
    const auto truth = r.chessboardCorners(seq.scenes[static_cast<std::size_t>(v)], FrameSpec{});
    int visible = 0, inside = 0;
    for (const auto& c : truth) {
      visible += c.visible;
      inside += c.visible && c.uv.x() > 8 && c.uv.y() > 8 && c.uv.x() < img.width() - 9 &&
                c.uv.y() < img.height() - 9;
    }
    const ChessboardDetection d = det.detect(img.view());
    if (visible >= 30) {
      ++usable;
      CHECK(d.ok());
    }
    if (!d.ok()) {
      CHECK(!d.reason.empty());
      continue;
    }
    ++found;
    full += d.status == BoardStatus::kFull;
    partial += d.status == BoardStatus::kPartial;
    const Match m = compare(d, truth, board, 0xF);
    CHECK(m.wrong == 0);  // never a wrong grid, wrong index or misplaced corner
    CHECK(m.rms < 0.2);
    CHECK(d.found_count >= inside - 2);
    CHECK(d.found_count <= visible);
    if (d.status == BoardStatus::kFull) CHECK(visible == 64);
  }
  CHECK(usable == 6);
  CHECK(found == usable);
  CHECK(full >= 1);
  CHECK(partial >= 3);
}

TEST_CASE("chessboard: a 6 x 9 board is indexed exactly (its colours fix the rotation)") {
  const auto rig = defaultRig(DefaultRigOptions{0.75});
  CalibrationOptions co;
  co.board = ChessboardSpec{7, 10, 0.06, 0.04, 0.004};
  co.poses = 16;
  const CalibrationSequence seq = calibrationSequence(rig, co);
  Photometric ph = defaultPhotometric().left;
  ph.noise_sigma = 2.0;
  RenderOptions opt;
  opt.supersampling = 4;
  CameraRenderer<Equidistant<double>> r(rig.left, rig.image_size, rig.T_vehicle_left, ph, 0, opt);
  const BoardSize board{6, 9};
  ChessboardDetector det(board);
  int found = 0;
  for (int v : {1, 5, 6, 9, 10}) {
    CAPTURE(v);
    Image<std::uint8_t> img;
    r.render(seq.scenes[static_cast<std::size_t>(v)], FrameSpec{}, img);
    const auto truth = r.chessboardCorners(seq.scenes[static_cast<std::size_t>(v)], FrameSpec{});
    const ChessboardDetection d = det.detect(img.view());
    if (!d.ok()) continue;
    ++found;
    const Match m = compare(d, truth, board, 0x1);  // the identity only
    CHECK(m.wrong == 0);
  }
  CHECK(found >= 4);
}

TEST_CASE("chessboard: the stereo views of a symmetric board get the same indices") {
  const auto rig = defaultRig(DefaultRigOptions{0.5});
  const CalibrationSequence seq = calibrationSequence(rig);
  Photometric ph = defaultPhotometric().left;
  RenderOptions opt;
  opt.supersampling = 4;
  CameraRenderer<Equidistant<double>> rl(rig.left, rig.image_size, rig.T_vehicle_left, ph, 0, opt);
  CameraRenderer<Equidistant<double>> rr(rig.right, rig.image_size,
                                         rig.T_vehicle_left * rig.T_left_right, ph, 1, opt);
  const BoardSize board{8, 8};
  ChessboardDetector det(board);
  int pairs = 0;
  for (int v : {6, 12, 18}) {
    CAPTURE(v);
    const Scene& s = seq.scenes[static_cast<std::size_t>(v)];
    Image<std::uint8_t> a, b;
    rl.render(s, FrameSpec{}, a);
    rr.render(s, FrameSpec{}, b);
    const ChessboardDetection dl = det.detect(a.view());
    ChessboardDetection dr = det.detect(b.view());
    if (!dl.ok() || !dr.ok()) continue;
    // Turn the right view by a quarter to provoke a disagreement, then align it.
    ChessboardDetection turned = dr;
    for (int i = 0; i < 8; ++i)
      for (int j = 0; j < 8; ++j) {
        int x, y;
        boardRotation(1, 8, 8, i, j, x, y);
        turned.corners[static_cast<std::size_t>(i) * 8 + j] =
            dr.corners[static_cast<std::size_t>(x) * 8 + y];
        turned.found[static_cast<std::size_t>(i) * 8 + j] =
            dr.found[static_cast<std::size_t>(x) * 8 + y];
      }
    const ChessboardDetection before = turned;
    REQUIRE(calib::alignStereoOrdering(dl, turned));
    // The reporting overload applies the same turn, and alignCornerIndices carries it over to
    // a list of the turned view's corner indices (each index finds its corner again).
    ChessboardDetection turned2 = before;
    int turn = -1;
    REQUIRE(calib::alignStereoOrdering(dl, turned2, turn));
    CHECK((turn >= 0 && turn < 4));
    CHECK((turned2.corners == turned.corners));
    CHECK((turned2.found == turned.found));
    struct Index {
      int index;
    };
    std::vector<Index> list;
    for (int k = 0; k < 64; ++k)
      if (before.found[static_cast<std::size_t>(k)]) list.push_back({k});
    std::vector<Index> aligned = list;
    calib::alignCornerIndices(board, turn, aligned);
    for (std::size_t q = 0; q < list.size(); ++q) {
      const auto kb = static_cast<std::size_t>(list[q].index);
      const auto ka = static_cast<std::size_t>(aligned[q].index);
      CHECK(turned2.found[ka]);
      CHECK((turned2.corners[ka] == before.corners[kb]));
    }
    const auto tl = rl.chessboardCorners(s, FrameSpec{});
    const auto tr = rr.chessboardCorners(s, FrameSpec{});
    const Match ml = compare(dl, tl, board, 0xF);
    const Match mr = compare(turned, tr, board, 0xF);
    CHECK(ml.wrong == 0);
    CHECK(mr.wrong == 0);
    CHECK(ml.rotation == mr.rotation);
    ++pairs;
  }
  CHECK(pairs == 3);
}

TEST_CASE("chessboard: real fisheye rig (ROS), 92 images") {
  const auto dir = test::requireData("fisheye_stereo_ros/stereo");
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".png") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  REQUIRE(files.size() == 92);
  ChessboardDetector det(BoardSize{6, 8});
  int found = 0, full = 0;
  for (const auto& f : files) {
    const auto img = io::readGray8(f);
    const ChessboardDetection d = det.detect(img.view());
    found += d.ok();
    full += d.status == BoardStatus::kFull;
    if (!d.ok()) continue;
    // A found grid is a board: neighbours are between 0.3 and 3 median spacings apart.
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j + 1 < 8; ++j) {
        const std::size_t k = static_cast<std::size_t>(i) * 8 + j;
        if (!d.found[k] || !d.found[k + 1]) continue;
        const double len = (d.corners[k + 1] - d.corners[k]).norm();
        CHECK(len > 0.3 * d.spacing);
        CHECK(len < 3.0 * d.spacing);
      }
  }
  CHECK(found >= 91);
  CHECK(full >= 85);
}

TEST_CASE("chessboard: bad input") {
  CHECK_THROWS_AS(ChessboardDetector(BoardSize{2, 5}), InvalidArgument);
  calib::ChessboardParams p;
  p.sigma = 0.0;
  CHECK_THROWS_AS(ChessboardDetector(BoardSize{6, 8}, p), InvalidArgument);
  ChessboardDetector det(BoardSize{6, 8});
  CHECK_THROWS_AS(det.detect(ImageView<const std::uint8_t>()), InvalidArgument);
  const Image<std::uint8_t> flat(64, 48, 128);
  const ChessboardDetection d = det.detect(flat.view());
  CHECK(d.status == BoardStatus::kNotFound);
  CHECK(!d.reason.empty());
}

TEST_CASE("chessboard: real pinhole stereo pairs (OpenCV's sample), 28 images") {
  const auto dir = test::requireData("pinhole_stereo_chessboard");
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".jpg") files.push_back(e.path().string());
  REQUIRE(files.size() == 28);
  ChessboardDetector det(BoardSize{6, 9});
  int full = 0;
  for (const auto& f : files)
    full += det.detect(io::readGray8(f).view()).status == BoardStatus::kFull;
  CHECK(full == 28);
}
