#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

#include "internal/parallel_for.h"

namespace clearance::internal {

void ParallelFor(size_t n, int threads, const std::function<void(size_t, size_t, int)>& f) {
  const size_t workers = std::max<size_t>(1, std::min<size_t>(static_cast<size_t>(threads), n));
  if (workers <= 1) {
    if (n > 0) f(0, n, 0);
    return;
  }
  const size_t chunk = (n + workers - 1) / workers;
  std::vector<std::thread> pool;
  pool.reserve(workers - 1);
  for (size_t w = 1; w < workers; ++w) {
    const size_t begin = w * chunk;
    const size_t end = std::min(n, begin + chunk);
    if (begin >= end) break;
    pool.emplace_back([&f, begin, end, w] { f(begin, end, static_cast<int>(w)); });
  }
  f(0, std::min(n, chunk), 0);
  for (std::thread& t : pool) t.join();
}

void ParallelForDynamic(size_t n, int threads, size_t grain, const std::function<void(size_t, size_t, int)>& f) {
  grain = std::max<size_t>(1, grain);
  const size_t chunks = (n + grain - 1) / grain;
  const size_t workers = std::max<size_t>(1, std::min<size_t>(static_cast<size_t>(threads), chunks));
  if (workers <= 1) {
    if (n > 0) f(0, n, 0);
    return;
  }
  std::atomic<size_t> next{0};
  const auto run = [&](int worker) {
    for (size_t c = next.fetch_add(1, std::memory_order_relaxed); c < chunks;
         c = next.fetch_add(1, std::memory_order_relaxed)) {
      f(c * grain, std::min(n, (c + 1) * grain), worker);
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(workers - 1);
  for (size_t w = 1; w < workers; ++w) pool.emplace_back(run, static_cast<int>(w));
  run(0);
  for (std::thread& t : pool) t.join();
}

}  // namespace clearance::internal
