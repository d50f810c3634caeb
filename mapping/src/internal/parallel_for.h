#pragma once

#include <cstddef>
#include <functional>

namespace clearance::internal {

/// Runs f(begin, end, worker) over [0, n) split into `threads` contiguous ranges; the calling
/// thread takes the first range. Joins before returning.
void ParallelFor(size_t n, int threads, const std::function<void(size_t, size_t, int)>& f);

}  // namespace clearance::internal
