#pragma once

#include <algorithm>
#include <cstddef>
#include <thread>
#include <vector>

namespace clearance::server {

/// Runs f(part, begin, end) over [0, n) split into at most `threads` contiguous parts (the
/// caller's thread takes part 0). Fewer than `min_per_thread` items per thread stay on the
/// caller's thread: starting a thread costs about as much as a few thousand sphere checks.
template <typename F>
void SplitWork(size_t n, int threads, size_t min_per_thread, F&& f) {
  const size_t parts = std::max<size_t>(
      1, std::min<size_t>(static_cast<size_t>(std::max(threads, 1)), n / std::max<size_t>(min_per_thread, 1)));
  if (parts == 1) {
    f(size_t{0}, size_t{0}, n);
    return;
  }
  std::vector<std::thread> workers;
  const size_t step = (n + parts - 1) / parts;
  for (size_t p = 1; p < parts; ++p) {
    workers.emplace_back([&, p] { f(p, p * step, std::min(n, (p + 1) * step)); });
  }
  f(size_t{0}, size_t{0}, std::min(n, step));
  for (std::thread& w : workers) w.join();
}

}  // namespace clearance::server
