#pragma once

// Work split over threads that are kept between calls. Starting a thread per call costs more than
// its clone: a new thread faults its stack in, and an ending one hands its stack back to the
// kernel (glibc madvises all 8 MiB of it), whose TLB shootdowns stall every other core running
// the process — hundreds a second at one thread per RPC. The threads here start once, wait for
// work, and end after ten idle seconds.

#include <algorithm>
#include <cstddef>
#include <functional>

namespace clearance {

/// Runs f(begin, end, part) over [0, n) split into at most `threads` contiguous parts of equal
/// size; the calling thread takes part 0, kept threads at the caller's priority the others.
/// Returns when all parts have. f must not throw.
void ParallelFor(size_t n, int threads, const std::function<void(size_t, size_t, int)>& f);

/// Runs f(part, begin, end) over [0, n) split into at most `threads` contiguous parts (the
/// caller's thread takes part 0; kept threads, the others). Fewer
/// than `min_per_thread` items per thread stay on the caller's thread: handing work to another
/// thread costs about as much as a few hundred sphere checks.
template <typename F>
void SplitWork(size_t n, int threads, size_t min_per_thread, F&& f) {
  const size_t parts = std::max<size_t>(
      1, std::min<size_t>(static_cast<size_t>(std::max(threads, 1)), n / std::max<size_t>(min_per_thread, 1)));
  if (parts == 1) {
    f(size_t{0}, size_t{0}, n);
    return;
  }
  ParallelFor(n, static_cast<int>(parts),
              [&](size_t begin, size_t end, int part) { f(static_cast<size_t>(part), begin, end); });
}

/// Runs f(begin, end, worker) over [0, n) in chunks of `grain` that `threads` workers take in
/// turn (for items of uneven cost); each worker's calls see its own `worker` in [0, threads).
/// The calling thread is worker 0. Returns when all chunks have. f must not throw.
void ParallelForDynamic(size_t n, int threads, size_t grain, const std::function<void(size_t, size_t, int)>& f);

/// Runs task on a kept thread `nice_offset` (>= 0) nice steps below the calling thread, named
/// `name` (at most 15 characters), and waits for it. The thread is free for this task alone:
/// a task never waits behind another. task must not throw.
void RunOnKeptThread(const char* name, int nice_offset, const std::function<void()>& task);

}  // namespace clearance
