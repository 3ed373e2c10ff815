// Benchmarks of the hierarchical ZSSD matcher (f6d/stereo/hierarchical_zssd.hpp) and of its
// kernels, on the pair of f6d-compare-zssd: the intersection scene rendered through the
// default fisheye rig and rectified to the 1628 x 400 cylinder, 128 disparities, window 7.
//
//   BM_ZssdDense/T          dense map with T threads (bestIsa(): the widest the CPU has)
//   BM_ZssdDenseScalar/T    the same with the plain scalar kernels (Isa::Scalar)
//   BM_ZssdSparse/P/T       P points (random, valid region) with T threads
//   BM_ZssdBlockKernel/I    one 16 x 8 block, 8 disparities (I: 0 scalar, 1 bestIsa())
//   BM_ZssdCostRow          ZssdCost::costRow, 128 disparities for every column
//
// Times are wall clock (UseRealTime); outputs are consumed (DoNotOptimize) so that nothing is
// optimised away. The compiler flags and the thread count are in the context block that
// bench_main.cpp prints.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

#include "f6d/core/parallel.hpp"
#include "f6d/rectify/rectification.hpp"
#include "f6d/sim/renderer.hpp"
#include "f6d/sim/rig.hpp"
#include "f6d/sim/scenes.hpp"
#include "f6d/stereo/cost/zssd.hpp"
#include "f6d/stereo/hierarchical_zssd.hpp"

namespace {

struct ZssdPair {
  f6d::Image<std::uint8_t> left, right, mask;
};

// Rendered once per process (about 3 s), then shared.
const ZssdPair& zssdPair() {
  static const ZssdPair pair = [] {
    ZssdPair p;
    using Fisheye = f6d::Equidistant<double>;
    const auto rig = f6d::sim::defaultRig();
    const f6d::RectificationMap<Fisheye> map(rig);
    const auto scene = f6d::sim::intersectionScene();
    f6d::sim::FrameSpec spec;
    spec.time = 1.0;
    spec.T_world_vehicle = scene.scene.ego.pose(spec.time);
    f6d::sim::RenderOptions opt;
    opt.supersampling = 2;
    opt.gt_left = opt.gt_right = f6d::sim::kGtNone;
    f6d::sim::StereoRenderer<Fisheye> r(rig, {}, opt);
    f6d::sim::StereoFrame f;
    r.render(scene.scene, spec, f);
    p.left.resize(map.size());
    p.right.resize(map.size());
    map.remap(f.left, f.right, p.left, p.right);
    p.mask = f6d::Image<std::uint8_t>(map.validMask(f6d::StereoSide::kLeft));
    return p;
  }();
  return pair;
}

f6d::stereo::HierarchicalZssdParams benchParams() {
  f6d::stereo::HierarchicalZssdParams prm;
  prm.num_disparities = 128;
  prm.window = 7;
  return prm;
}

struct ThreadScope {
  explicit ThreadScope(int t) : saved(f6d::numThreads()) { f6d::setNumThreads(t); }
  ~ThreadScope() { f6d::setNumThreads(saved); }
  int saved;
};

void denseBench(benchmark::State& state, f6d::Isa isa) {
  const ZssdPair& p = zssdPair();
  ThreadScope threads(int(state.range(0)));
  f6d::stereo::HierarchicalZssd m(benchParams(), isa);
  f6d::stereo::DisparityImage d;
  m.compute(p.left, p.right, d);  // warm-up: workspaces
  for (auto _ : state) {
    m.compute(p.left, p.right, d);
    benchmark::DoNotOptimize(d.row(200));
    benchmark::ClobberMemory();
  }
  state.counters["valid_pct"] = 100.0 * double(d.countValid()) / (p.left.width() * 400.0);
  state.SetLabel(f6d::isaName(isa));
}

void BM_ZssdDense(benchmark::State& state) {
  denseBench(state, f6d::bestIsa());
}
BENCHMARK(BM_ZssdDense)->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_ZssdDenseScalar(benchmark::State& state) {
  denseBench(state, f6d::Isa::Scalar);
}
BENCHMARK(BM_ZssdDenseScalar)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

void BM_ZssdSparse(benchmark::State& state) {
  const ZssdPair& p = zssdPair();
  ThreadScope threads(int(state.range(1)));
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> ux(0.f, float(p.left.width() - 1));
  std::uniform_real_distribution<float> uy(0.f, float(p.left.height() - 1));
  std::vector<Eigen::Vector2f> pts;
  while (pts.size() < std::size_t(state.range(0))) {
    const Eigen::Vector2f q(ux(rng), uy(rng));
    if (p.mask(int(q.x() + 0.5f), int(q.y() + 0.5f))) pts.push_back(q);
  }
  f6d::stereo::HierarchicalZssd m(benchParams());
  std::vector<f6d::stereo::PointDisparity> out;
  m.matchPoints(p.left, p.right, pts, out);
  for (auto _ : state) {
    m.matchPoints(p.left, p.right, pts, out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.counters["valid_pct"] =
      100.0 *
      double(std::count_if(out.begin(), out.end(), [](const auto& o) { return o.valid(); })) /
      double(out.size());
}
BENCHMARK(BM_ZssdSparse)
    ->Args({5000, 1})
    ->Args({5000, 2})
    ->Args({500, 2})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

void kernelBench(benchmark::State& state, f6d::Isa isa) {
  namespace d = f6d::stereo::detail;
  const ZssdPair& p = zssdPair();
  constexpr int kPad = 160;
  const int w = p.left.width();
  f6d::Image<std::uint8_t> l(w + 2 * kPad, 40, 0), r(w + 2 * kPad, 40, 0);
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < w; ++x) {
      l(x + kPad, y) = p.left(x, y + 200);
      r(x + kPad, y) = p.right(x, y + 200);
    }
  std::vector<std::int32_t> sums(std::size_t(w + 2 * kPad) * 40, 1000), out(8 * 8 * 16);
  d::ZssdBlockArgs a;
  a.left = l.row(10) + kPad + 600;
  a.right = r.row(10) + kPad + 600;
  a.left_stride = l.stride();
  a.right_stride = r.stride();
  a.sl = sums.data() + std::size_t(10) * (w + 2 * kPad) + kPad + 600;
  a.sr = a.sl;
  a.sum_stride = w + 2 * kPad;
  a.rows = 8;
  a.dlo = 20;
  a.dhi = 27;
  a.out = out.data();
  a.out_row = 8 * 16;
  a.out_d = 16;
  d::zssdWithIsa(isa, [&](auto tag) {
    using K = d::ZssdKernels<decltype(tag)::value>;
    for (auto _ : state) {
      K::blockCosts(a, 3);
      benchmark::DoNotOptimize(out.data());
      benchmark::ClobberMemory();
    }
  });
  state.SetItemsProcessed(state.iterations() * 8 * 8 * 16);  // pixel-disparities
  state.SetLabel(f6d::isaName(isa));
}
void BM_ZssdBlockKernel(benchmark::State& state) {
  kernelBench(state, state.range(0) == 0 ? f6d::Isa::Scalar : f6d::bestIsa());
}
BENCHMARK(BM_ZssdBlockKernel)->Arg(0)->Arg(1);

void BM_ZssdCostRow(benchmark::State& state) {
  const ZssdPair& p = zssdPair();
  f6d::stereo::ZssdCost cost;
  cost.prepare(p.left, p.right);
  const int w = p.left.width(), nd = 128;
  const auto n = static_cast<std::size_t>(w);
  std::vector<std::int32_t> sb(n, 0), se(n, nd), vb(n, 0), ve(n, 0);
  std::vector<std::int64_t> off(n, 0);
  for (int x = 0; x < w; ++x) {
    ve[std::size_t(x)] = std::min(nd, x + 1);
    off[std::size_t(x)] = std::int64_t(x) * nd;
  }
  f6d::stereo::CostRowLayout layout;
  layout.width = w;
  layout.span_begin = sb.data();
  layout.span_end = se.data();
  layout.valid_begin = vb.data();
  layout.valid_end = ve.data();
  layout.offset = off.data();
  layout.row_size = std::int64_t(w) * nd;
  std::vector<std::uint16_t> row(std::size_t(w) * nd);
  int y = 0;
  for (auto _ : state) {
    cost.costRow(y, layout, row.data());
    y = (y + 1) % p.left.height();
    benchmark::DoNotOptimize(row.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * std::int64_t(w) * nd);
}
BENCHMARK(BM_ZssdCostRow)->Unit(benchmark::kMicrosecond);

}  // namespace
