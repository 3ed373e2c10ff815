// parallelForRange / parallelForChunks: coverage, fixed chunk boundaries, exceptions, nesting.
#include <atomic>
#include <numeric>
#include <stdexcept>
#include <vector>

#include "f6d/core/parallel.hpp"
#include "test_support.hpp"

using namespace f6d;

TEST_CASE("parallelForChunks covers the range once with fixed chunk boundaries", "[parallel]") {
  for (int threads : {1, 2, 3, 7, 8}) {
    for (int n : {1, 2, 7, 100, 1001}) {
      std::vector<int> hits(static_cast<std::size_t>(n), 0);
      std::vector<std::pair<int, int>> ranges(5, {-1, -1});
      std::atomic<int> calls{0};
      parallelForChunks(
          0, n, 5,
          [&](int b, int e) {
            ++calls;
            for (int i = b; i < e; ++i) ++hits[static_cast<std::size_t>(i)];
            // chunk index from its start: boundaries are n*c/chunks whatever the thread
            for (int c = 0; c < 5; ++c)
              if (b == n * c / 5 && e == n * (c + 1) / 5)
                ranges[static_cast<std::size_t>(c)] = {b, e};
          },
          threads);
      CHECK(calls == std::min(5, n));
      CHECK(std::all_of(hits.begin(), hits.end(), [](int h) { return h == 1; }));
      if (n >= 5)
        for (int c = 0; c < 5; ++c) CHECK(ranges[static_cast<std::size_t>(c)].first == n * c / 5);
    }
  }
}

TEST_CASE("parallelFor sums the same for any thread count, rethrows, and nests", "[parallel]") {
  const int n = 100000;
  std::vector<double> v(n);
  std::iota(v.begin(), v.end(), 0.0);
  for (int t : {1, 2, 4}) {
    std::vector<double> out(n);
    parallelFor(
        0, n,
        [&](int i) { out[static_cast<std::size_t>(i)] = v[static_cast<std::size_t>(i)] * 0.5; }, 1,
        t);
    CHECK(std::accumulate(out.begin(), out.end(), 0.0) == 0.5 * (double(n) * (n - 1) / 2));
  }
  CHECK_THROWS_AS(parallelForRange(
                      0, 10,
                      [](int b, int) {
                        if (b >= 5) throw std::runtime_error("boom");
                      },
                      1, 2),
                  std::runtime_error);
  std::atomic<int> inner{0};
  parallelFor(
      0, 4,
      [&](int) {
        parallelFor(
            0, 10, [&](int) { ++inner; }, 1, 2);
      },
      1, 2);
  CHECK(inner == 40);
  // many short loops in a row (workers start late or never get a chunk): always complete
  std::atomic<long> total{0};
  for (int k = 0; k < 2000; ++k)
    parallelForRange(
        0, 2, [&](int b, int e) { total += e - b; }, 1, 2);
  CHECK(total == 4000);
}
