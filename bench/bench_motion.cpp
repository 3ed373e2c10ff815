// Benchmarks of the ego-motion estimator (f6d/motion/ego_motion.hpp) and of the clustering of
// 6D vectors into moving objects (f6d/objects/clustering.hpp).
//
//   BM_EgoMotion/N        N points seen in two frames through a cylindrical stereo model,
//                         0.3 px noise, 30 % on two moving objects, 5 % gross mismatches;
//                         RANSAC (100 hypotheses), closed form, Gauss-Newton; 2 threads
//   BM_EgoMotion1T/N      the same on 1 thread
//   BM_Clustering/N       N vectors: 60 % static with velocity noise, the rest on 20 moving
//                         objects; moving test, grid linkage, clusters, identities, collision
//                         check (runs on the calling thread)
//
// Times are wall clock (UseRealTime); outputs are consumed (DoNotOptimize). The compiler flags
// and the thread count are in the context block that bench_main.cpp prints.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "f6d/camera/rectified_stereo.hpp"
#include "f6d/core/parallel.hpp"
#include "f6d/motion/ego_motion.hpp"
#include "f6d/objects/clustering.hpp"

namespace {

struct MotionThreadScope {
  explicit MotionThreadScope(int t) : saved(f6d::numThreads()) { f6d::setNumThreads(t); }
  ~MotionThreadScope() { f6d::setNumThreads(saved); }
  int saved;
};

// Vehicle -> rectified left camera (camera 1.25 m above the road) -> CylindricalStereo.
struct BenchStereoModel {
  using Scalar = double;
  using Vec3 = Eigen::Vector3d;
  using Mat33 = Eigen::Matrix3d;
  f6d::CylindricalStereo<double> cam{420.0, 420.0, 640.0, 200.0, 0.5};
  Eigen::Isometry3d T_vehicle_rect = [] {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Vector3d(-1, -1, 1).asDiagonal();
    T.translation() = Eigen::Vector3d(0, 1.25, 0);
    return T;
  }();
  Eigen::Isometry3d T_rect_vehicle = T_vehicle_rect.inverse();
  double sigma = 0.3;

  bool measure(const Vec3& p, Vec3& z, Mat33* H) const {
    Mat33 J;
    if (!cam.measure(T_rect_vehicle * p, z, H ? &J : nullptr)) return false;
    if (H) *H = J * T_rect_vehicle.linear();
    return true;
  }
  Mat33 noise(const Vec3&) const { return Mat33::Identity() * (sigma * sigma); }
};

struct MotionData {
  std::vector<Eigen::Vector3f> pp, pc, z;
  std::vector<Eigen::Matrix3f> Cp, Cc;
};

MotionData motionData(const BenchStereoModel& m, int n) {
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> az(-1.2, 1.2), rr(4.0, 30.0), hy(0.0, 3.0), u01(0, 1);
  std::normal_distribution<double> nz(0.0, 1.0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.03, Eigen::Vector3d::UnitY()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(0.05, 0.01, -1.5);
  Eigen::Isometry3d To[2] = {T, T};
  To[0].translation() += Eigen::Vector3d(1.0, 0, 1.2);
  To[1].translation() += Eigen::Vector3d(-0.8, 0, -1.0);
  MotionData d;
  const Eigen::Vector3d sig = Eigen::Vector3d::Constant(m.sigma);
  while (static_cast<int>(d.pp.size()) < n) {
    const double a = az(rng), r = rr(rng);
    const Eigen::Vector3d p0(r * std::sin(a), hy(rng), r * std::cos(a));
    const double c = u01(rng);
    Eigen::Vector3d p1 = c < 0.3 ? To[c < 0.15 ? 0 : 1] * p0 : T * p0;
    if (c >= 0.3 && c < 0.35) p1 = Eigen::Vector3d(30 * u01(rng) - 15, hy(rng), 5 + 25 * u01(rng));
    Eigen::Vector3d z0, z1, q0, q1;
    if (!m.measure(p0, z0, nullptr) || !m.measure(p1, z1, nullptr)) continue;
    for (int k = 0; k < 3; ++k) {
      z0[k] += m.sigma * nz(rng);
      z1[k] += m.sigma * nz(rng);
    }
    if (!m.cam.triangulate(z0, q0) || !m.cam.triangulate(z1, q1)) continue;
    if (q0.z() < 1.0 || q1.z() < 1.0) continue;
    const Eigen::Matrix3d Rv = m.T_vehicle_rect.linear();
    d.pp.push_back((m.T_vehicle_rect * q0).cast<float>());
    d.pc.push_back((m.T_vehicle_rect * q1).cast<float>());
    d.z.push_back(z1.cast<float>());
    d.Cp.push_back((Rv * m.cam.pointCovariance(z0, sig) * Rv.transpose()).cast<float>());
    d.Cc.push_back((Rv * m.cam.pointCovariance(z1, sig) * Rv.transpose()).cast<float>());
  }
  return d;
}

void egoMotionBench(benchmark::State& state, int threads) {
  const int n = static_cast<int>(state.range(0));
  const BenchStereoModel model;
  const MotionData d = motionData(model, n);
  MotionThreadScope scope(threads);
  f6d::motion::EgoMotionEstimator est;
  est.reserve(n);
  std::vector<std::uint8_t> inl(static_cast<std::size_t>(n));
  f6d::motion::Motion out;
  est.estimate(model, d.pp.data(), d.Cp.data(), d.pc.data(), d.Cc.data(), d.z.data(), n, 0.1, out,
               inl.data());
  for (auto _ : state) {
    est.estimate(model, d.pp.data(), d.Cp.data(), d.pc.data(), d.Cc.data(), d.z.data(), n, 0.1, out,
                 inl.data());
    benchmark::DoNotOptimize(out.T_curr_prev.matrix().data());
    benchmark::DoNotOptimize(inl.data());
    benchmark::ClobberMemory();
  }
  state.counters["inliers"] = out.inliers;
  state.SetItemsProcessed(state.iterations() * n);
}

void BM_EgoMotion(benchmark::State& state) {
  egoMotionBench(state, 2);
}
void BM_EgoMotion1T(benchmark::State& state) {
  egoMotionBench(state, 1);
}
BENCHMARK(BM_EgoMotion)->Arg(1000)->Arg(5000)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_EgoMotion1T)->Arg(5000)->UseRealTime()->Unit(benchmark::kMicrosecond);

std::vector<f6d::objects::ObjectVector> clusterData(int n) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<float> ux(-20.f, 20.f), uz(3.f, 50.f), uy(0.f, 3.f), u(-1, 1);
  std::normal_distribution<float> nz(0.f, 1.f);
  std::vector<f6d::objects::ObjectVector> v;
  const int n_static = n * 6 / 10, objects = 20;
  for (int i = 0; i < n_static; ++i) {
    f6d::objects::ObjectVector o;
    o.position = Eigen::Vector3f(ux(rng), uy(rng), uz(rng));
    o.velocity = Eigen::Vector3f(0.4f * nz(rng), 0.1f * nz(rng), 1.0f * nz(rng));
    o.position_cov = Eigen::Vector3f(0.01f, 0.01f, 0.2f).asDiagonal();
    o.velocity_cov = Eigen::Vector3f(0.16f, 0.01f, 1.0f).asDiagonal();
    v.push_back(o);
  }
  for (int k = 0; k < objects; ++k) {
    const Eigen::Vector3f c(ux(rng), 0.8f, uz(rng));
    const float a = 3.14159265f * u(rng);
    const Eigen::Vector3f vel(8 * std::sin(a), 0, 8 * std::cos(a));
    const int count = (n - n_static) / objects + (k < (n - n_static) % objects ? 1 : 0);
    for (int i = 0; i < count; ++i) {
      f6d::objects::ObjectVector o;
      o.position = c + Eigen::Vector3f(2 * u(rng), 0.7f * u(rng), 1.0f * u(rng));
      o.velocity = vel + 0.3f * Eigen::Vector3f(nz(rng), nz(rng), nz(rng));
      o.position_cov = Eigen::Matrix3f::Identity() * 0.01f;
      o.velocity_cov = Eigen::Matrix3f::Identity() * 0.09f;
      v.push_back(o);
    }
  }
  return v;
}

void BM_Clustering(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto v = clusterData(n);
  MotionThreadScope scope(2);
  f6d::objects::ObjectTracker tr;
  tr.reserve(n);
  std::vector<f6d::objects::TrackedObject> out;
  out.reserve(64);
  f6d::objects::EgoPath ego;
  ego.speed = 10;
  tr.update(v.data(), n, Eigen::Isometry3f::Identity(), 0.1f, ego, out);
  for (auto _ : state) {
    tr.update(v.data(), n, Eigen::Isometry3f::Identity(), 0.1f, ego, out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.counters["objects"] = static_cast<double>(out.size());
  state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_Clustering)->Arg(1000)->Arg(5000)->UseRealTime()->Unit(benchmark::kMicrosecond);

}  // namespace
