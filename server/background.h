#pragma once

#include <exception>
#include <optional>
#include <type_traits>
#include <utility>

#include "clearance/mapping/parallel.h"

namespace clearance::server {

/// How much lower than the query threads the daemon runs its heavy work (the mapping thread,
/// planning, optimisation, saving, meshing), in nice steps: under a full load the scheduler then
/// gives a CheckSpheres or QueryDistance call the core first (a nice-5 thread has a third of a
/// nice-0 thread's weight), and the heavy work takes the time the queries leave. Not more: nice
/// 10 starved the mapping thread to a tenth of a core beside any busy nice-0 process (two
/// ThreadSanitizer suites side by side missed their 30 s scan deadlines). Raising one's own nice
/// value needs no privilege; lowering it back does, so heavy work runs on threads of its own
/// rather than on the RPC threads that also serve queries.
inline constexpr int kBackgroundNice = 5;

/// Lowers the calling thread's priority by kBackgroundNice and names it (at most 15 characters,
/// as `top -H` and `perf sched` show it); threads it starts inherit both.
void BecomeBackgroundThread(const char* name);

/// Runs f() on a thread kBackgroundNice lower than the caller's, named clr-heavy, and waits for
/// it: returns what f returns; what f throws is rethrown here. For RPC handlers whose work takes
/// milliseconds to seconds. The threads are kept between calls (clearance/mapping/parallel.h),
/// and each call has one to itself at once.
template <typename F>
decltype(auto) RunInBackground(F&& f) {
  using R = decltype(f());
  if constexpr (std::is_void_v<R>) {
    RunInBackground([&] {
      f();
      return true;  // one body below: a void task returns a placeholder
    });
  } else {
    std::exception_ptr error;
    std::optional<R> out;
    RunOnKeptThread("clr-heavy", kBackgroundNice, [&] {
      try {
        out.emplace(f());
      } catch (...) {
        error = std::current_exception();
      }
    });
    if (error) std::rethrow_exception(error);
    return R(std::move(*out));
  }
}

}  // namespace clearance::server
