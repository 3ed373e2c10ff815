// Rectification micro-benchmarks (Google Benchmark, linked into f6d-bench):
// - rectify/build/<threads>: RectificationMap construction for the paper's rig (1628 x 1236
//   equidistant fisheye, both cameras) to the default 1628 x 400 cylinder;
// - rectify/remap/<isa>/<threads>: one 1628 x 400 image from a 1628 x 1236 source, for every
//   instruction set this CPU can run (f6d::usableIsas(): scalar, sse2, avx2, avx512);
// - rectify/remap_pair/<threads>: both images in one call (the map's Isa, f6d::bestIsa()).
// The thread count is the last argument (f6d::setNumThreads); items/s counts output pixels.
// Outputs are passed to benchmark::DoNotOptimize / ClobberMemory.
//
// Run: build/bin/f6d-bench --benchmark_filter='rectify/' --benchmark_repetitions=15
//      --benchmark_report_aggregates_only=true
// (OpenCV's cv::remap on the same images: bin/f6d-compare-rectify.)
#include <benchmark/benchmark.h>

#include <cstdint>
#include <memory>
#include <random>
#include <string>

#include "f6d/core/parallel.hpp"
#include "f6d/core/simd.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/rig.hpp"

namespace {

using Map = f6d::RectificationMap<f6d::Equidistant<double>>;

struct Fixture {
  f6d::StereoRig<f6d::Equidistant<double>> rig = f6d::sim::defaultRig();
  std::unique_ptr<Map> map;
  f6d::Image<std::uint8_t> src[2], out[2];
  Fixture() {
    map = std::make_unique<Map>(rig);
    std::mt19937 rng(1);
    for (int s = 0; s < 2; ++s) {
      src[s].resize(rig.image_size);
      out[s].resize(map->size());
      // A smooth random texture (the content does not change the timing of a remap).
      for (int y = 0; y < src[s].height(); ++y)
        for (int x = 0; x < src[s].width(); ++x)
          src[s](x, y) = static_cast<std::uint8_t>((x * 7 + y * 13 + (rng() & 63)) & 255);
    }
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

struct ThreadScope {
  int saved = f6d::numThreads();
  explicit ThreadScope(int n) { f6d::setNumThreads(n); }
  ~ThreadScope() { f6d::setNumThreads(saved); }
};

void BM_Build(benchmark::State& state) {
  ThreadScope threads(static_cast<int>(state.range(0)));
  const auto& rig = fixture().rig;
  for (auto _ : state) {
    Map m(rig);
    benchmark::DoNotOptimize(m.table(f6d::StereoSide::kRight).coordinates().data());
    benchmark::ClobberMemory();
  }
  state.counters["threads"] = static_cast<double>(f6d::numThreads());
  state.SetItemsProcessed(state.iterations() * 2 * 1628 * 400);
}

void BM_Remap(benchmark::State& state, f6d::Isa isa) {
  ThreadScope threads(static_cast<int>(state.range(0)));
  Fixture& f = fixture();
  for (auto _ : state) {
    f.map->remap(f6d::StereoSide::kLeft, f.src[0], f.out[0], 0, isa);
    benchmark::DoNotOptimize(f.out[0].data());
    benchmark::ClobberMemory();
  }
  state.counters["threads"] = static_cast<double>(f6d::numThreads());
  state.SetItemsProcessed(state.iterations() * f.out[0].width() * f.out[0].height());
}

void BM_RemapPair(benchmark::State& state) {
  ThreadScope threads(static_cast<int>(state.range(0)));
  Fixture& f = fixture();
  for (auto _ : state) {
    f.map->remap(f.src[0], f.src[1], f.out[0], f.out[1]);
    benchmark::DoNotOptimize(f.out[0].data());
    benchmark::DoNotOptimize(f.out[1].data());
    benchmark::ClobberMemory();
  }
  state.counters["threads"] = static_cast<double>(f6d::numThreads());
  state.SetItemsProcessed(state.iterations() * 2 * f.out[0].width() * f.out[0].height());
}

const bool kRegistered = [] {
  benchmark::RegisterBenchmark("rectify/build", BM_Build)
      ->Arg(1)
      ->Arg(2)
      ->Unit(benchmark::kMillisecond)
      ->UseRealTime();
  for (f6d::Isa isa : f6d::usableIsas()) {
    benchmark::RegisterBenchmark((std::string("rectify/remap/") + f6d::isaName(isa)).c_str(),
                                 [isa](benchmark::State& s) { BM_Remap(s, isa); })
        ->Arg(1)
        ->Arg(2)
        ->Unit(benchmark::kMicrosecond)
        ->UseRealTime();
  }
  benchmark::RegisterBenchmark("rectify/remap_pair", BM_RemapPair)
      ->Arg(1)
      ->Arg(2)
      ->Unit(benchmark::kMicrosecond)
      ->UseRealTime();
  return true;
}();

}  // namespace
