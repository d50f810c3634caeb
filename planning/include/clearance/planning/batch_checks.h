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
