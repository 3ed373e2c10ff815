// Google Benchmark cases of the Semi-Global Matcher and its parts (no OpenCV; see
// bench/compare_stereo.cpp for the comparison with StereoSGBM). Every benchmark consumes its
// output (benchmark::DoNotOptimize on the disparity data and a checksum counter).
//
//   bin/f6d-bench --benchmark_filter=SGM
//
// Input: a textured slanted plane, 1628 x 400 (the paper's cylindrical image size), 128
// disparities unless stated. Threads: f6d::numThreads() (F6D_NUM_THREADS), printed in the
// context block by bench_main.cpp; the "threads" argument sets it per benchmark.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "f6d/core/parallel.hpp"
#include "f6d/stereo/cost/census.hpp"
#include "f6d/stereo/cost/census_gradient.hpp"
#include "f6d/stereo/postprocess.hpp"
#include "f6d/stereo/sgm.hpp"

using namespace f6d;
using namespace f6d::stereo;

namespace {

struct Pair {
  Image<std::uint8_t> left, right;
};

/// Smooth random texture on a slanted plane d = 30 + 0.02 x + 0.01 y (bilinear texture).
const Pair& benchPair() {
  static const Pair p = [] {
    const int w = 1628, h = 400, gw = w / 2 + 80, gh = h / 2 + 4;
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(20.f, 235.f);
    std::vector<float> g(std::size_t(gw) * std::size_t(gh));
    for (auto& v : g) v = u(rng);
    auto tex = [&](double x, double y) {
      const double gx = std::clamp(x / 2.0 + 1.0, 0.0, double(gw - 2));
      const double gy = std::clamp(y / 2.0 + 1.0, 0.0, double(gh - 2));
      const int ix = int(gx), iy = int(gy);
      const double fx = gx - ix, fy = gy - iy;
      auto at = [&](int a, int b) {
        return double(g[std::size_t(b) * std::size_t(gw) + std::size_t(a)]);
      };
      return (1 - fy) * ((1 - fx) * at(ix, iy) + fx * at(ix + 1, iy)) +
             fy * ((1 - fx) * at(ix, iy + 1) + fx * at(ix + 1, iy + 1));
    };
    Pair q;
    q.left.resize(w, h);
    q.right.resize(w, h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        q.left(x, y) = std::uint8_t(std::lround(tex(x + 40.0, y)));
        const double xl = (x + 30.0 + 0.01 * y) / (1 - 0.02);
        q.right(x, y) = std::uint8_t(std::lround(tex(xl + 40.0, y)));
      }
    return q;
  }();
  return p;
}

long checksum(const DisparityImage& d) {
  long s = 0;
  for (int y = 0; y < d.height(); y += 7)
    for (int x = 0; x < d.width(); x += 13) s += d.raw(x, y);
  return s;
}

/// Arguments: threads, instruction set (index into f6d::kAllIsas; -1: f6d::bestIsa()).
template <class Cost, int Paths>
void BM_SGM(benchmark::State& state) {
  const Pair& p = benchPair();
  const int threads = int(state.range(0));
  const Isa isa = state.range(1) < 0 ? bestIsa() : kAllIsas[state.range(1)];
  if (!isaUsable(isa)) {
    state.SkipWithError((std::string(isaName(isa)) + " is not usable on this CPU").c_str());
    return;
  }
  const int saved = numThreads();
  setNumThreads(threads);
  SemiGlobalMatcher<Cost, Paths> sgm(SgmParams(), Cost(), isa);
  DisparityImage d;
  for (auto _ : state) {
    sgm.compute(p.left, p.right, 0, 128, d);
    benchmark::DoNotOptimize(d.row(0));
    benchmark::ClobberMemory();
  }
  setNumThreads(saved);
  state.counters["checksum"] = double(checksum(d));
  state.counters["valid_pct"] = 100.0 * double(d.countValid()) / double(d.width() * d.height());
  state.counters["workspace_MB"] = double(sgm.workspaceBytes()) / 1e6;
  state.counters["threads"] = threads;
  state.counters["aggregate_ms"] = sgm.timings().aggregate_ms;
  state.counters["post_ms"] = sgm.timings().post_ms;
  state.SetLabel(std::string(Cost::kName) + " " + isaName(isa));
}

void BM_CensusTransform(benchmark::State& state) {
  const Pair& p = benchPair();
  CensusCost c;
  for (auto _ : state) {
    c.prepare(p.left, p.right);
    benchmark::DoNotOptimize(c.narrowDescriptors());
    benchmark::ClobberMemory();
  }
}

void BM_CensusCostRow(benchmark::State& state) {
  const Pair& p = benchPair();
  CensusCost c;
  c.prepare(p.left, p.right);
  const int w = p.left.width(), D = 128;
  const auto n = static_cast<std::size_t>(w);
  std::vector<std::int32_t> sb(n), se(n), vb(n), ve(n);
  std::vector<std::int64_t> off(n);
  std::int64_t o = 0;
  for (int x = 0; x < w; ++x) {
    const auto i = std::size_t(x);
    vb[i] = 0;
    ve[i] = std::min(D, x + 1);
    sb[i] = 0;
    se[i] = (ve[i] + kCostChunk - 1) / kCostChunk * kCostChunk;
    off[i] = o;
    o += se[i];
  }
  CostRowLayout L;
  L.width = w;
  L.span_begin = sb.data();
  L.span_end = se.data();
  L.valid_begin = vb.data();
  L.valid_end = ve.data();
  L.offset = off.data();
  L.row_size = o;
  AlignedBuffer<std::uint8_t> out{static_cast<std::size_t>(o)};
  int y = 0;
  for (auto _ : state) {
    c.costRow(y, L, out.data());
    y = (y + 1) % p.left.height();
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * o);
}

void BM_RemoveSpeckles(benchmark::State& state) {
  const Pair& p = benchPair();
  SemiGlobalMatcher<CensusCost, 8> sgm;
  SgmParams sp;
  sp.post.speckle_size = 0;
  sgm.setParams(sp);
  DisparityImage d0, d;
  sgm.compute(p.left, p.right, 0, 128, d0);
  PostprocessWorkspace ws;
  for (auto _ : state) {
    state.PauseTiming();
    d = d0;
    state.ResumeTiming();
    removeSpeckles(d, 100, 16, ws);
    benchmark::DoNotOptimize(d.row(0));
  }
}

}  // namespace

BENCHMARK_TEMPLATE(BM_SGM, CensusCost, 8)
    ->ArgNames({"threads", "isa"})
    ->Args({1, -1})
    ->Args({2, -1})
    ->Args({2, 2})
    ->Args({2, 1})
    ->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_SGM, CensusCost, 16)
    ->ArgNames({"threads", "isa"})
    ->Args({1, -1})
    ->Args({2, -1})
    ->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_SGM, CensusCost, 4)->Args({2, -1})->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_SGM, CensusGradientCost, 8)->Args({2, -1})->Unit(benchmark::kMillisecond);
BENCHMARK_TEMPLATE(BM_SGM, CensusCost, 8)
    ->ArgNames({"threads", "isa"})
    ->Args({2, 0})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);
BENCHMARK(BM_CensusTransform)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CensusCostRow)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RemoveSpeckles)->Unit(benchmark::kMillisecond);
