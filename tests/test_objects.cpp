// Moving objects from 6D vectors (f6d/objects/clustering.hpp): clustering by position and
// velocity direction, the five-vector minimum, no phantom objects from static or noisy static
// vectors, identities over frames while the ego vehicle moves and turns, time to collision and
// closest approach against hand-computed cases and a brute-force reference, bad input.
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <set>
#include <vector>

#include "f6d/objects/clustering.hpp"
#include "test_support.hpp"

using namespace f6d;
using namespace f6d::objects;
using Eigen::Isometry3f;
using Eigen::Matrix3f;
using Eigen::Vector3f;

namespace {

// `count` vectors on a box of half sizes `half` around `centre`, all moving with `vel`, with
// position and velocity noise drawn from their (diagonal) covariances.
void addObject(std::vector<ObjectVector>& out, const Vector3f& centre, const Vector3f& half,
               const Vector3f& vel, int count, std::mt19937& rng, float pos_sigma = 0.05f,
               float vel_sigma = 0.3f) {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::normal_distribution<float> nz(0.f, 1.f);
  for (int i = 0; i < count; ++i) {
    ObjectVector o;
    o.position = centre + Vector3f(half.x() * u(rng), half.y() * u(rng), half.z() * u(rng)) +
                 pos_sigma * Vector3f(nz(rng), nz(rng), nz(rng));
    o.velocity = vel + vel_sigma * Vector3f(nz(rng), nz(rng), nz(rng));
    o.position_cov = Matrix3f::Identity() * (pos_sigma * pos_sigma);
    o.velocity_cov = Matrix3f::Identity() * (vel_sigma * vel_sigma);
    o.feature_id = static_cast<std::uint32_t>(out.size());
    out.push_back(o);
  }
}

// Static vectors: velocities drawn from N(0, C_v) with an anisotropic C_v (depth larger).
void addStatic(std::vector<ObjectVector>& out, int count, std::mt19937& rng, float sx = 0.3f,
               float sz = 0.9f) {
  std::uniform_real_distribution<float> ux(-20.f, 20.f), uz(3.f, 40.f), uy(0.f, 3.f);
  std::normal_distribution<float> nz(0.f, 1.f);
  for (int i = 0; i < count; ++i) {
    ObjectVector o;
    o.position = Vector3f(ux(rng), uy(rng), uz(rng));
    o.velocity = Vector3f(sx * nz(rng), 0.1f * nz(rng), sz * nz(rng));
    o.position_cov = Vector3f(0.01f, 0.01f, 0.2f).asDiagonal();
    o.velocity_cov = Vector3f(sx * sx, 0.01f, sz * sz).asDiagonal();
    o.feature_id = static_cast<std::uint32_t>(out.size());
    out.push_back(o);
  }
}

const Isometry3f kIdentity = Isometry3f::Identity();

}  // namespace

TEST_CASE("objects: nearby objects moving in different directions are two clusters", "[objects]") {
  std::mt19937 rng(1);
  std::vector<ObjectVector> v;
  // A crosses to the left, B (1.8 m behind A) comes towards the ego vehicle.
  addObject(v, Vector3f(0, 0.8f, 15), Vector3f(1.5f, 0.5f, 0.5f), Vector3f(6, 0, 0), 40, rng);
  addObject(v, Vector3f(0.5f, 0.8f, 16.8f), Vector3f(0.8f, 0.5f, 1.5f), Vector3f(0, 0, -8), 40,
            rng);
  addStatic(v, 500, rng);
  ObjectTracker tr;
  std::vector<TrackedObject> out;
  tr.update(v.data(), static_cast<int>(v.size()), kIdentity, 0.1f, EgoPath{}, out);
  REQUIRE(out.size() == 2);
  CHECK(out[0].id == 1);
  CHECK(out[1].id == 2);
  CHECK(out[0].vectors == 40);
  CHECK(out[1].vectors == 40);
  CHECK((out[0].position - Vector3f(0, 0.8f, 15)).norm() < 0.3f);
  CHECK((out[1].position - Vector3f(0.5f, 0.8f, 16.8f)).norm() < 0.3f);
  CHECK((out[0].velocity - Vector3f(6, 0, 0)).norm() < 0.3f);
  CHECK((out[1].velocity - Vector3f(0, 0, -8)).norm() < 0.3f);
  // Every member carries its object's id, every static vector none.
  const auto& ids = tr.vectorObjectIds();
  for (std::size_t i = 0; i < v.size(); ++i)
    CHECK(ids[i] == (i < 40 ? 1u : i < 80 ? 2u : ObjectTracker::kNoObject));
  // The two are close enough to be linked: moving the same way they are one object.
  std::vector<ObjectVector> w(v.begin(), v.begin() + 80);
  for (std::size_t i = 40; i < 80; ++i) w[i].velocity = w[i - 40].velocity;
  ObjectTracker tr2;
  tr2.update(w.data(), 80, kIdentity, 0.1f, EgoPath{}, out);
  REQUIRE(out.size() == 1);
  CHECK(out[0].vectors == 80);
}

TEST_CASE("objects: four moving vectors are no object, five are", "[objects]") {
  std::mt19937 rng(2);
  std::vector<ObjectVector> v;
  addObject(v, Vector3f(2, 1, 10), Vector3f(0.4f, 0.3f, 0.4f), Vector3f(0, 0, 5), 5, rng);
  for (std::size_t i = 0; i < v.size(); ++i)  // members of different certainty
    v[i].position_cov *= float(1 + i);
  ObjectTracker tr;
  std::vector<TrackedObject> out;
  tr.update(v.data(), 4, kIdentity, 0.1f, EgoPath{}, out);
  CHECK(out.empty());
  tr.reset();
  tr.update(v.data(), 5, kIdentity, 0.1f, EgoPath{}, out);
  REQUIRE(out.size() == 1);
  CHECK(out[0].vectors == 5);
  CHECK(out[0].age == 0);
  CHECK(out[0].missed == 0);
  // Weighted means and covariance (member covariance / n plus spread) by hand.
  double sw = 0, swv = 0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), vel = Eigen::Vector3d::Zero();
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (int i = 0; i < 5; ++i) {
    const double w = 1.0 / v[i].position_cov.trace(), wv = 1.0 / v[i].velocity_cov.trace();
    sw += w;
    swv += wv;
    p += w * v[i].position.cast<double>();
    vel += wv * v[i].velocity.cast<double>();
    C += w * v[i].position_cov.cast<double>();
  }
  p /= sw;
  vel /= swv;
  C /= sw * 5;
  for (int i = 0; i < 5; ++i) {
    const Eigen::Vector3d d = v[i].position.cast<double>() - p;
    C += (1.0 / v[i].position_cov.trace()) * d * d.transpose() / sw;
  }
  CHECK((out[0].position.cast<double>() - p).norm() <= 1e-5);
  CHECK((out[0].velocity.cast<double>() - vel).norm() <= 1e-5);
  CHECK((out[0].position_cov.cast<double>() - C).norm() <= 1e-5 * C.norm());
  // Bounds of the members.
  float xmin = 1e9f, xmax = -1e9f;
  for (int i = 0; i < 5; ++i) {
    xmin = std::min(xmin, v[i].position.x());
    xmax = std::max(xmax, v[i].position.x());
  }
  CHECK(out[0].bounds[0] == xmin);
  CHECK(out[0].bounds[1] == xmax);
  // Slower than min_speed: static.
  for (auto& o : v) o.velocity *= 0.15f;
  tr.reset();
  tr.update(v.data(), 5, kIdentity, 0.1f, EgoPath{}, out);
  CHECK(out.empty());
}

TEST_CASE("objects: a flat cluster below min_top_height is no object, one reaching it is",
          "[objects]") {
  std::mt19937 rng(9);
  std::vector<ObjectVector> v;
  // Members between 0.15 and 0.35 m (a mismatched road patch), moving together.
  addObject(v, Vector3f(-3, 0.25f, 12), Vector3f(0.5f, 0.1f, 0.5f), Vector3f(4, 0, 0), 8, rng, 0.f,
            0.2f);
  ClusterParams p;
  p.min_top_height = 0.4f;
  ObjectTracker tr(p);
  std::vector<TrackedObject> out;
  tr.update(v.data(), int(v.size()), kIdentity, 0.1f, EgoPath{}, out);
  CHECK(out.empty());
  // One member at 0.45 m: the cluster reaches up and is an object with all its members.
  v[3].position.y() = 0.45f;
  tr.reset();
  tr.update(v.data(), int(v.size()), kIdentity, 0.1f, EgoPath{}, out);
  REQUIRE(out.size() == 1);
  CHECK(out[0].vectors == 8);
  // Without the rule (the default) the flat cluster is an object too.
  v[3].position.y() = 0.25f;
  ObjectTracker plain;
  plain.update(v.data(), int(v.size()), kIdentity, 0.1f, EgoPath{}, out);
  CHECK(out.size() == 1);
  ClusterParams bad;
  bad.min_top_height = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_AS(bad.validate(), InvalidArgument);
}

TEST_CASE("objects: static and noisy static vectors make no phantom objects", "[objects]") {
  ObjectTracker tr;
  std::vector<TrackedObject> out;
  std::vector<ObjectVector> v;
  // Exactly static, dense.
  std::mt19937 rng(3);
  addStatic(v, 3000, rng, 0.3f, 0.9f);
  for (auto& o : v) o.velocity.setZero();
  tr.update(v.data(), static_cast<int>(v.size()), kIdentity, 0.1f, EgoPath{}, out);
  CHECK(out.empty());
  // Noisy: velocities drawn from their covariance over 30 frames. Some vectors pass the
  // moving test (so the linkage is exercised), none forms an object.
  int passing = 0, objects = 0;
  for (int frame = 0; frame < 30; ++frame) {
    v.clear();
    addStatic(v, 3000, rng, 0.5f, 1.2f);
    for (const auto& o : v) {
      const float s = o.velocity.norm();
      const float sig = std::sqrt(o.velocity.dot(o.velocity_cov * o.velocity)) / s;
      passing += s >= 1.0f && s >= 3.f * sig;
    }
    tr.update(v.data(), static_cast<int>(v.size()), kIdentity, 0.1f, EgoPath{}, out);
    objects += static_cast<int>(out.size());
  }
  INFO("vectors passing the moving test: " << passing);
  CHECK(passing > 100);
  CHECK(objects == 0);
}

TEST_CASE("objects: ids are kept over frames while the ego vehicle turns", "[objects]") {
  std::mt19937 rng(4);
  const float dt = 0.1f, v_ego = 8.f, w_ego = 0.25f;
  // Ego pose in the world (vehicle frame at t = 0 is the world frame).
  const auto pose = [&](float t) {
    const float a = w_ego * t;
    Isometry3f T = Isometry3f::Identity();
    T.linear() = Eigen::AngleAxisf(a, Vector3f::UnitY()).toRotationMatrix();
    T.translation() = Vector3f(v_ego / w_ego * (1 - std::cos(a)), 0, v_ego / w_ego * std::sin(a));
    return T;
  };
  // A crosses from the right, B comes towards us in the other lane; member offsets fixed.
  const Vector3f a0(-14, 0.8f, 30), va(5, 0, 0), b0(4, 0.8f, 45), vb(0, 0, -9);
  std::vector<Vector3f> offs_a, offs_b;
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (int i = 0; i < 25; ++i)
    offs_a.push_back(Vector3f(2.f * u(rng), 0.6f * u(rng), 0.8f * u(rng)));
  for (int i = 0; i < 25; ++i)
    offs_b.push_back(Vector3f(0.8f * u(rng), 0.6f * u(rng), 2.f * u(rng)));
  ObjectTracker tr;
  std::vector<TrackedObject> out;
  std::uint32_t id_a = 0, id_b = 0;
  std::normal_distribution<float> nz(0.f, 1.f);
  Isometry3f prev_pose = pose(0);
  for (int k = 0; k < 30; ++k) {
    const float t = k * dt;
    const Isometry3f T_wv = pose(t);
    const Isometry3f T_vw = T_wv.inverse();
    const Isometry3f T_curr_prev = T_vw * prev_pose;
    prev_pose = T_wv;
    // A hidden in frames 10-11 (coasts), B hidden in frames 20-24 (lost, then new).
    const bool see_a = !(k == 10 || k == 11), see_b = !(k >= 20 && k <= 24);
    std::vector<ObjectVector> v;
    addStatic(v, 300, rng);  // static world: velocity over ground is noise
    const auto emit = [&](const Vector3f& c0, const Vector3f& vel,
                          const std::vector<Vector3f>& offs) {
      for (const auto& off : offs) {
        ObjectVector o;
        o.position = T_vw * (c0 + vel * t + off) + 0.05f * Vector3f(nz(rng), nz(rng), nz(rng));
        o.velocity = T_vw.linear() * vel + 0.3f * Vector3f(nz(rng), nz(rng), nz(rng));
        o.position_cov = Matrix3f::Identity() * 0.0025f;
        o.velocity_cov = Matrix3f::Identity() * 0.09f;
        v.push_back(o);
      }
    };
    if (see_a) emit(a0, va, offs_a);
    if (see_b) emit(b0, vb, offs_b);
    EgoPath ego;
    ego.speed = v_ego;
    ego.yaw_rate = w_ego;
    tr.update(v.data(), static_cast<int>(v.size()), T_curr_prev, dt, ego, out);
    const Vector3f a_true = T_vw * (a0 + va * t), b_true = T_vw * (b0 + vb * t);
    const TrackedObject* oa = nullptr;
    const TrackedObject* ob = nullptr;
    for (const auto& o : out) {
      if ((o.position - a_true).norm() < 1.0f) oa = &o;
      if ((o.position - b_true).norm() < 1.0f) ob = &o;
    }
    INFO("frame " << k);
    if (k == 0) {
      REQUIRE(oa);
      REQUIRE(ob);
      id_a = oa->id;
      id_b = ob->id;
      CHECK(id_a != id_b);
    }
    // A: seen or coasting on its prediction, always the same id.
    REQUIRE(oa);
    CHECK(oa->id == id_a);
    CHECK(oa->missed == (k == 10 ? 1 : k == 11 ? 2 : 0));
    CHECK(oa->age == k);
    if (k < 20) {
      REQUIRE(ob);
      CHECK(ob->id == id_b);
    } else if (k >= 20 && k <= 22) {
      REQUIRE(ob);  // coasting, max_missed = 3
      CHECK(ob->missed == k - 19);
      CHECK(ob->vectors == 0);
    } else if (k == 23 || k == 24) {
      CHECK(ob == nullptr);  // gone after max_missed frames
    } else {
      REQUIRE(ob);  // seen again: a new object
      CHECK(ob->id == 3u);
      CHECK(ob->age == k - 25);
    }
    CHECK(out.size() == 1u + (ob ? 1u : 0u));
  }
}

TEST_CASE("objects: time to collision and closest approach", "[objects]") {
  float ttc, ca, ct;
  EgoPath ego;  // half width 1 m, horizon 3 s
  // Straight ahead at 20 m, approaching at 10 m/s, ego standing: the 1 m disc is reached when
  // 20 - 10 t = 1.
  collisionCheck(Vector3f(0, 0, 20), Vector3f(0, 0, -10), ego, ttc, ca, ct);
  F6D_CHECK_NEAR(ttc, 1.9, 1e-5);
  F6D_CHECK_NEAR(ca, 0, 1e-4);
  F6D_CHECK_NEAR(ct, 2.0, 1e-6);
  // Crossing from the right at 5 m/s while the ego drives 10 m/s: both at (0, 20) at t = 2,
  // d(t) = |t - 2| sqrt(125).
  ego.speed = 10;
  collisionCheck(Vector3f(-10, 0, 20), Vector3f(5, 0, 0), ego, ttc, ca, ct);
  F6D_CHECK_NEAR(ttc, 2 - 1 / std::sqrt(125.0), 1e-5);
  F6D_CHECK_NEAR(ca, 0, 1e-4);
  F6D_CHECK_NEAR(ct, 2.0, 1e-6);
  // Driving away slower than the ego: the gap closes at 5 m/s, 20 - 5 * 3 = 5 m at the horizon.
  collisionCheck(Vector3f(0, 0, 20), Vector3f(0, 0, 5), ego, ttc, ca, ct);
  CHECK(std::isinf(ttc));
  F6D_CHECK_NEAR(ca, 5, 1e-4);
  F6D_CHECK_NEAR(ct, 3, 1e-6);
  // Passing at 3 m beside a standing ego vehicle.
  ego.speed = 0;
  collisionCheck(Vector3f(3, 0, 30), Vector3f(0, 0, -10), ego, ttc, ca, ct);
  CHECK(std::isinf(ttc));
  F6D_CHECK_NEAR(ca, 3, 1e-4);
  F6D_CHECK_NEAR(ct, 3, 1e-6);
  // Already inside the disc.
  collisionCheck(Vector3f(0.5f, 0, 0.2f), Vector3f(0, 0, 1), ego, ttc, ca, ct);
  CHECK(ttc == 0.f);
  // Turning left on a 20 m radius: the ego is at (20 (1 - cos 0.5), 0, 20 sin 0.5) at t = 1,
  // where the object arrives too; TTC against a brute-force reference sampled every 1e-5 s.
  ego.speed = 10;
  ego.yaw_rate = 0.5f;
  const Vector3f meet(20 * (1 - std::cos(0.5f)), 0, 20 * std::sin(0.5f));
  const Vector3f vel(0, 0, -4);
  const Vector3f p0 = meet - vel;
  collisionCheck(p0, vel, ego, ttc, ca, ct);
  CHECK(meet.x() > 0);  // positive yaw rate turns left (+x)
  F6D_CHECK_NEAR(ca, 0, 1e-4);
  F6D_CHECK_NEAR(ct, 1.0, 1e-6);
  double ref = std::numeric_limits<double>::infinity();
  for (int k = 0; k <= 300000; ++k) {
    const double t = k * 1e-5, a = 0.5 * t;
    const double ex = 20 * (1 - std::cos(a)), ez = 20 * std::sin(a);
    const double dx = p0.x() + vel.x() * t - ex, dz = p0.z() + vel.z() * t - ez;
    if (std::sqrt(dx * dx + dz * dz) <= 1.0) {
      ref = t;
      break;
    }
  }
  REQUIRE(std::isfinite(ref));
  F6D_CHECK_NEAR(ttc, ref, 2e-4);

  // Through the tracker: a symmetric object straight ahead approaching at 10 m/s from 20 m.
  std::vector<ObjectVector> v;
  for (int i = 0; i < 6; ++i) {
    ObjectVector o;
    const float s = (i % 2 ? 1.f : -1.f) * (0.3f + 0.2f * float(i / 2));
    o.position = Vector3f(s, 0.8f, 20);
    o.velocity = Vector3f(0, 0, -10);
    o.position_cov = Matrix3f::Identity() * 0.01f;
    o.velocity_cov = Matrix3f::Identity() * 0.04f;
    v.push_back(o);
  }
  ObjectTracker tr;
  std::vector<TrackedObject> out;
  tr.update(v.data(), 6, kIdentity, 0.1f, EgoPath{}, out);
  REQUIRE(out.size() == 1);
  F6D_CHECK_NEAR(out[0].time_to_collision, 1.9, 1e-4);
  CHECK((out[0].predicted - Vector3f(0, 0.8f, 15)).norm() < 1e-4f);
}

TEST_CASE("objects: bad input", "[objects]") {
  ObjectTracker tr;
  std::vector<TrackedObject> out;
  std::vector<ObjectVector> v(6);
  for (auto& o : v) o.velocity = Vector3f(0, 0, 5);
  v[3].velocity.x() = std::nanf("");
  CHECK_THROWS_WITH(tr.update(v.data(), 6, kIdentity, 0.1f, EgoPath{}, out),
                    Catch::Contains("vector 3"));
  v[3].velocity.x() = 0;
  v[4].position_cov(2, 2) = std::numeric_limits<float>::infinity();
  CHECK_THROWS_WITH(tr.update(v.data(), 6, kIdentity, 0.1f, EgoPath{}, out),
                    Catch::Contains("vector 4"));
  v[4].position_cov(2, 2) = 1;
  CHECK_NOTHROW(tr.update(v.data(), 6, kIdentity, 0.1f, EgoPath{}, out));
  CHECK_THROWS_AS(tr.update(v.data(), -1, kIdentity, 0.1f, EgoPath{}, out), InvalidArgument);
  CHECK_THROWS_AS(tr.update(nullptr, 3, kIdentity, 0.1f, EgoPath{}, out), InvalidArgument);
  CHECK_THROWS_AS(tr.update(v.data(), 6, kIdentity, 0.f, EgoPath{}, out), InvalidArgument);
  CHECK_THROWS_AS(tr.update(v.data(), 6, kIdentity, std::nanf(""), EgoPath{}, out),
                  InvalidArgument);
  Isometry3f T = kIdentity;
  T.translation().x() = std::nanf("");
  CHECK_THROWS_WITH(tr.update(v.data(), 6, T, 0.1f, EgoPath{}, out),
                    Catch::Contains("T_curr_prev"));
  EgoPath ego;
  ego.half_width = -1;
  CHECK_THROWS_WITH(tr.update(v.data(), 6, kIdentity, 0.1f, ego, out),
                    Catch::Contains("half_width"));
  ego = {};
  ego.speed = std::nanf("");
  CHECK_THROWS_AS(tr.update(v.data(), 6, kIdentity, 0.1f, ego, out), InvalidArgument);
  CHECK_NOTHROW(tr.update(v.data(), 0, kIdentity, 0.1f, EgoPath{}, out));
  CHECK(out.size() == 1);  // the object of the frame before, coasting
  const auto bad = [](auto set, const char* field) {
    ClusterParams p;
    set(p);
    CHECK_THROWS_WITH(ObjectTracker(p), Catch::Contains(field));
  };
  bad([](ClusterParams& p) { p.min_vectors = 1; }, "min_vectors");
  bad([](ClusterParams& p) { p.max_distance = 0; }, "max_distance");
  bad([](ClusterParams& p) { p.max_angle_deg = 200; }, "max_angle_deg");
  bad([](ClusterParams& p) { p.min_speed = -1; }, "min_speed");
  bad([](ClusterParams& p) { p.min_speed_sigmas = std::nanf(""); }, "min_speed_sigmas");
  bad([](ClusterParams& p) { p.max_missed = -1; }, "max_missed");
  bad([](ClusterParams& p) { p.match_gate = 0; }, "match_gate");
  bad([](ClusterParams& p) { p.prediction_time = -1; }, "prediction_time");
}
