#pragma once

#include <cstddef>
#include <functional>

namespace clearance::internal {

/// Runs f(begin, end, worker) over [0, n) split into `threads` contiguous ranges; the calling
/// thread takes the first range. Joins before returning.
void ParallelFor(size_t n, int threads, const std::function<void(size_t, size_t, int)>& f);

/// Runs f(begin, end, worker) over [0, n) in chunks of `grain` that `threads` workers take in
/// turn (for items of uneven cost); each worker's calls see its own `worker` in [0, threads).
/// The calling thread is worker 0. Joins before returning.
void ParallelForDynamic(size_t n, int threads, size_t grain, const std::function<void(size_t, size_t, int)>& f);

}  // namespace clearance::internal
