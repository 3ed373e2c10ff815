// Benchmarks of the 6D Kalman filter bank (f6d/filter/filter_bank.hpp): one frame of predict +
// update of every feature, with the full cylindrical measurement model (float) on the paper's
// rectified pair (150 x 25 degrees on 1628 x 400, b = 0.5 m).
//
//   BM_FilterBank/N/K           N features, K hypotheses, numThreads() threads, bestIsa()
//   BM_FilterBankThreads/N/K/T  the same with T threads
//   BM_FilterBankScalar/N/K     the plain scalar kernels (Isa::Scalar), numThreads() threads
//   BM_FilterPredict/N/K        predict alone, numThreads() threads
//
// Features: static points 5-40 m ahead within +-70 degrees azimuth, measured every frame with
// fixed noisy measurements while the ego vehicle stands still (so the filters stay in their
// normal regime: most updates accepted). Times are wall clock (UseRealTime); the states are
// consumed (DoNotOptimize). The compiler flags and the thread count are in the context block
// that bench_main.cpp prints.
#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <vector>

#include "f6d/core/parallel.hpp"
#include "f6d/filter/filter_bank.hpp"
#include "f6d/filter/measurement.hpp"

namespace {

using Meas = f6d::filter::CylindricalMeasurement<float>;

struct ThreadScope {
  explicit ThreadScope(int t) : saved(f6d::numThreads()) {
    if (t > 0) f6d::setNumThreads(t);
  }
  ~ThreadScope() { f6d::setNumThreads(saved); }
  int saved;
};

Meas benchModel() {
  Eigen::Isometry3f T_vehicle_rect = Eigen::Isometry3f::Identity();
  T_vehicle_rect.linear() = Eigen::Vector3f(-1.0f, -1.0f, 1.0f).asDiagonal();
  T_vehicle_rect.translation() = Eigen::Vector3f(0.25f, 1.25f, 0.3f);
  return Meas(f6d::CylindricalStereo<float>(621.8f, 902.3f, 813.5f, 199.5f, 0.5f),
              T_vehicle_rect.inverse(Eigen::Isometry));
}

template <int K>
std::array<f6d::filter::MotionHypothesis, K> benchHypotheses() {
  const auto all = f6d::filter::presets::stationaryCrossingOncoming();
  std::array<f6d::filter::MotionHypothesis, K> h;
  for (int k = 0; k < K; ++k) h[k] = all[k % 4];
  return h;
}

/// A bank of n initialised features and their per-frame measurements.
template <int K>
struct BankSetup {
  f6d::filter::FilterBank<Meas, K> bank;
  std::vector<int> slots;
  std::vector<Eigen::Vector3f> z;
  BankSetup(int n, f6d::Isa isa) : bank(benchModel(), benchHypotheses<K>(), {}, isa) {
    const Meas m = benchModel();
    bank.reserve(n);
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> U(0.0f, 1.0f);
    std::normal_distribution<float> N(0.0f, 0.5f);
    const Eigen::Isometry3f I = Eigen::Isometry3f::Identity();
    while (int(slots.size()) < n) {
      const float az = (-70.0f + 140.0f * U(rng)) * 3.14159265f / 180.0f;
      const float r = 5.0f + 35.0f * U(rng);
      const Eigen::Vector3f pr(r * std::sin(az), 0.5f - U(rng), r * std::cos(az));
      const Eigen::Vector3f pv = m.T_rect_vehicle().inverse(Eigen::Isometry) * pr;
      Eigen::Vector3f zi = Eigen::Vector3f::Zero(), zp = Eigen::Vector3f::Zero();
      if (!m.measure(pv, zi)) continue;
      zp = zi + Eigen::Vector3f(N(rng), N(rng), N(rng));
      const int s = int(slots.size());
      if (!bank.initialize(s, zp, zi, I, 0.04f)) continue;
      slots.push_back(s);
      z.push_back(zi + Eigen::Vector3f(N(rng), N(rng), N(rng)));
    }
  }
  void frame() {
    bank.predict(Eigen::Isometry3f::Identity(), 0.04f);
    bank.update(slots.data(), z.data(), int(slots.size()));
  }
};

template <int K>
void bankBench(benchmark::State& state, f6d::Isa isa, int threads) {
  ThreadScope scope(threads);
  BankSetup<K> b(int(state.range(0)), isa);
  b.frame();  // warm-up: thread pool
  for (auto _ : state) {
    b.frame();
    benchmark::DoNotOptimize(b.bank.state(0));
    benchmark::ClobberMemory();
  }
  int accepted = 0;
  for (int s : b.slots) accepted += b.bank.lastAccepted(s, 0) ? 1 : 0;
  state.counters["accepted_pct"] = 100.0 * accepted / double(b.slots.size());
  state.counters["threads"] = f6d::numThreads();
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.SetLabel(f6d::isaName(isa));
}

template <int K>
void predictBench(benchmark::State& state) {
  BankSetup<K> b(int(state.range(0)), f6d::bestIsa());
  b.frame();
  for (auto _ : state) {
    b.bank.predict(Eigen::Isometry3f::Identity(), 0.04f);
    benchmark::DoNotOptimize(b.bank.state(0));
    benchmark::ClobberMemory();
  }
  state.counters["threads"] = f6d::numThreads();
  state.SetLabel(f6d::isaName(f6d::bestIsa()));
}

void BM_FilterBank(benchmark::State& state) {
  if (state.range(1) == 3)
    bankBench<3>(state, f6d::bestIsa(), 0);
  else
    bankBench<4>(state, f6d::bestIsa(), 0);
}
BENCHMARK(BM_FilterBank)
    ->Args({1000, 3})
    ->Args({5000, 3})
    ->Args({10000, 3})
    ->Args({5000, 4})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

void BM_FilterBankThreads(benchmark::State& state) {
  bankBench<3>(state, f6d::bestIsa(), int(state.range(2)));
}
BENCHMARK(BM_FilterBankThreads)
    ->Args({5000, 3, 1})
    ->Args({5000, 3, 2})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

void BM_FilterBankScalar(benchmark::State& state) {
  bankBench<3>(state, f6d::Isa::Scalar, 0);
}
BENCHMARK(BM_FilterBankScalar)->Args({5000, 3})->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_FilterPredict(benchmark::State& state) {
  predictBench<3>(state);
}
BENCHMARK(BM_FilterPredict)->Args({5000, 3})->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
