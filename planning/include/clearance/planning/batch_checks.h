#pragma once

// Batches of robot checks as the planning service answers them: many states, many motions, one
// trajectory. Each stops at the caller's deadline.

#include <algorithm>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "clearance/mapping/deadline.h"
#include "clearance/mapping/parallel.h"
#include "clearance/mapping/status.h"
#include "clearance/planning/robot_checker.h"

namespace clearance::planning {

/// Runs f(part, begin, end) over [0, n) split into at most `threads` contiguous parts (the
/// caller's thread takes part 0; kept threads, clearance/mapping/parallel.h, the others). Fewer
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

/// The report of each of `count` states (packed, num_joints each), over `threads`.
std::vector<StateReport> CheckStateBatch(const RobotChecker& checker, const double* q, size_t count, int threads);

/// The states discrete checks sample over the motions from[i] → to[i] (packed), in double.
double MotionBatchSamples(const RobotChecker& checker, const double* from, const double* to, size_t count);

/// Motions from[i] → to[i] (packed), certified or discrete, over `threads`. A motion is valid only
/// when its start state is too (states_checked counts that check). The deadline's status, naming
/// `what`, once it passes.
Expected<std::vector<MotionReport>> CheckMotionBatch(const RobotChecker& checker, const double* from, const double* to,
                                                     size_t count, bool certified, int threads,
                                                     const Deadline& deadline, const std::string& what);

/// A trajectory's check.
struct TrajectoryReport {
  bool valid{true};
  int first_invalid{-1};             // the start (0), or the end of the first motion that fails
  Verdict verdict{Verdict::kValid};  // why: the first invalid state sampled on that motion; a
                                     // certified check that refuses a motion whose samples all
                                     // pass is kEnvironment (too little clearance to certify)
  float min_clearance_m{0.0f};       // the least sphere clearance along the whole path
};

/// The waypoints (packed, `count` states) as one trajectory: the start, then each motion between
/// consecutive waypoints, certified or discrete; then the least clearance along the path sampled
/// every motion_resolution. The deadline's status, naming `what`, once it passes.
Expected<TrajectoryReport> CheckTrajectory(const RobotChecker& checker, const double* q, size_t count, bool certified,
                                           const Deadline& deadline, const std::string& what);

/// Whether every motion between consecutive waypoints passes the certified check: false at the
/// first that does not, or once the deadline passes (a motion cut short is never called valid).
bool MotionsCertified(const RobotChecker& checker, const std::vector<std::vector<double>>& waypoints,
                      const Deadline& deadline);

/// The robot's spheres (x, y, z, r; world frame) at each of `count` states (packed), in order.
std::vector<float> SpheresAtStates(std::shared_ptr<const RobotModel> model, const double* q, size_t count);
/// ... at each waypoint (each of the model's joint count).
std::vector<float> SpheresAtStates(std::shared_ptr<const RobotModel> model,
                                   const std::vector<std::vector<double>>& waypoints);

}  // namespace clearance::planning
