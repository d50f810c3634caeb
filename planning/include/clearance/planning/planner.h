#pragma once

#include <memory>
#include <string>
#include <vector>

#include "clearance/planning/robot_checker.h"

namespace clearance::planning {

/// Outcomes, named as MoveIt names them.
enum class PlanCode {
  kSuccess,
  kPlanningFailed,         // PLANNING_FAILED: no path within the budget (the planner ran out of ideas)
  kTimedOut,               // TIMED_OUT: the time budget ended first
  kStartStateInCollision,  // START_STATE_IN_COLLISION
  kGoalInCollision,        // GOAL_IN_COLLISION
  kInvalidRobotState,      // INVALID_ROBOT_STATE: wrong joint count, not finite, or outside the limits
  kInvalidMotionPlan,      // INVALID_MOTION_PLAN: a returned path failed the final re-check
};
const char* PlanCodeName(PlanCode code);

/// The default range: the longest joint-space edge along which no sphere moves more than
/// kDefaultEdgeTravelM by the checker's lever arms. OMPL's own default (a fifth of the joint
/// space's extent, 2.6 rad for a 7-joint arm) makes edges that sweep a metre; in cluttered cells
/// (a cage, a shelf) almost every such extension fails and the trees stop growing.
inline constexpr double kDefaultEdgeTravelM = 0.5;
double DefaultRange(const RobotChecker& checker);

/// The planners PlanRequest::planner names, the default first.
Span<const char* const> PlannerNames();
/// Those names, comma-separated (for error messages and help texts).
std::string PlannerNameList();

/// One planning query in joint space.
struct PlanRequest {
  std::vector<double> start;  // num_joints values
  std::vector<double> goal;   // num_joints values
  // RRTConnect (ours: RRT-Connect with a dynamic sampling domain and balanced trees, see
  // docs/architecture.md) | RRTConnectOMPL (OMPL's) | RRTstar | PRM | LazyPRM | BITstar | KPIECE1
  std::string planner{"RRTConnect"};
  double time_limit_s{1.0};       // planning budget; > 0
  double range{0.0};              // the planner's longest edge in joint space (OMPL's
                                  // "range", Euclidean); 0: DefaultRange(checker), along
                                  // which no sphere moves more than kDefaultEdgeTravelM;
                                  // ignored by planners without one
  bool simplify{true};            // shortcut and smooth the path (within the budget left)
  bool smooth{true};              // simplify ends with OMPL's B-spline smoothing (a pipeline
                                  // that optimises with chomp next shortcuts only)
  bool certified_motions{false};  // certify edges (needs clearances) instead of discrete checks
  double velocity_scale{1.0};     // of the URDF joint velocity limits, for the timing; (0, 1]
  // A start or goal that only the environment refuses (within the margin, or up to
  // escape.max_depth_m inside an obstacle by the map: a pick pose on a perceived map) is left
  // along RobotChecker::Escape's path instead of being refused; the search runs from and to the
  // escapes' ends. Needs gradients: with a checker that has none, such an endpoint is refused.
  bool escape_endpoints{true};
  RobotChecker::EscapeOptions escape;
  // More clearance than the checker's margin, where the scene leaves room for it: the search first
  // asks every sphere to clear preferred_margin_m, for preferred_fraction of the budget, then goes
  // on growing the same trees under the checker's own margin (what they hold clears both). The
  // path is simplified, re-checked (and optimised) under the margin it was found with. Endpoints
  // (or their escapes) that cannot meet the preferred margin: the checker's own from the start.
  // 0 (or not above the checker's margin): one margin.
  double preferred_margin_m{0.0};
  double preferred_fraction{0.5};  // of time_limit_s; (0, 1)
  Deadline deadline;               // the caller's: a cancelled or expired call stops the search
  // Non-zero: every random choice of the search, the simplification and a detour is drawn from
  // generators seeded from this, so the same request on the same map gives the same path (unless
  // the budget, a clock, cut a stage short). RRTConnect, RRTConnectOMPL, RRTstar and LazyPRM; PRM
  // (a roadmap thread), BITstar and KPIECE1 (generators OMPL keeps out of reach) refuse it. 0:
  // OMPL's process-wide generator (different runs, different paths).
  uint64_t seed{0};

  Status Validate(const RobotModel& model) const;
};

struct PlanResult {
  PlanCode code{PlanCode::kPlanningFailed};
  std::string message;                         // what went wrong, for people
  std::vector<std::vector<double>> waypoints;  // start … goal
  std::vector<double> times_s;                 // time of each waypoint from 0
  double planning_ms{0.0};                     // the planner's search
  double simplify_ms{0.0};                     // simplification
  double total_ms{0.0};
  size_t state_checks{0};   // states checked (validity and motion)
  double range{0.0};        // the planner's range it ran with (0: none)
  double path_length{0.0};  // Σ of joint-space segment lengths (rad, m)
  // Waypoints of the start's and the goal's escapes besides the searched path's ends: waypoints
  // [0, start_escape] lead from the start out, [size − 1 − goal_escape, size − 1] back to the goal.
  size_t start_escape{0}, goal_escape{0};
  // Searched segments the final discrete check refused (a certified motion that crossed an
  // unobserved pocket between the states it checked), each replaced by a detour searched with
  // discrete motions in the time left.
  size_t detoured_segments{0};
  // The margin every sphere clears along the searched path (between the escapes, which keep what
  // their endpoints had): the checker's, or the request's preferred one when the path was found
  // within its share of the budget.
  float margin_m{0.0f};
  double preferred_search_ms{0.0};  // the search's time under the preferred margin (0: none)
  bool ok() const { return code == PlanCode::kSuccess; }
};

/// Plans with OMPL over a RealVectorStateSpace bounded by the joint limits, the RobotChecker as
/// state validity checker and motion validator, then re-checks the final path with dense discrete
/// checks before returning it; a segment that fails them is replaced by a detour found with
/// discrete motions in the time left, or the plan fails (INVALID_MOTION_PLAN). Thread-safe (one
/// OMPL setup per call).
PlanResult Plan(std::shared_ptr<const RobotChecker> checker, const PlanRequest& request);

/// The input checks every planner stage makes: false with result's code and message set when the
/// start or goal is malformed (INVALID_ROBOT_STATE) or in collision (START/GOAL_IN_COLLISION).
bool EndpointJointsValid(const RobotModel& model, const PlanRequest& request, PlanResult* result);

/// The states a search runs between: the request's start and goal or, where escape_endpoints lets a
/// refused one be left, the ends of their escapes.
struct SearchEnds {
  std::vector<std::vector<double>> start_escape;  // start … the search's start (just start: none)
  std::vector<std::vector<double>> goal_escape;   // the search's goal … goal (just goal: none)
  const std::vector<double>& start() const { return start_escape.back(); }
  const std::vector<double>& goal() const { return goal_escape.front(); }
  /// The whole trajectory from a path between start() and goal(); sets result's escape counts.
  void Splice(std::vector<std::vector<double>> searched, PlanResult* result) const;
};
/// Checks both endpoints and, where allowed, escapes them, within the request's budget
/// (time_limit_s from now, and its deadline). TIMED_OUT when that runs out while leaving one;
/// false with result's code and message set when the start or goal is in collision (START/
/// GOAL_IN_COLLISION: invalid and, under escape_endpoints, not escapable — the message says why).
bool ResolveEnds(const RobotChecker& checker, const PlanRequest& request, RobotChecker::Scratch* scratch,
                 SearchEnds* ends, PlanResult* result);

/// The smallest environment clearance of any sphere along the path, its segments interpolated every
/// `step` (∞-norm, rad or m) — with an exact environment, the ground-truth check of a returned path.
float MinClearanceAlongPath(const RobotChecker& checker, const std::vector<std::vector<double>>& waypoints,
                            double step);
/// The same within the caller's deadline (looked at every 64 states): its status, naming `what`,
/// when it passes first (DEADLINE_EXCEEDED, or CANCELLED).
Expected<float> MinClearanceAlongPath(const RobotChecker& checker, const std::vector<std::vector<double>>& waypoints,
                                      double step, const Deadline& deadline, const std::string& what);
/// The same walk: the report of the (first) state with that clearance, and the state in `at` when
/// given (min_clearance_m is +∞ and `at` untouched for fewer than two waypoints).
StateReport LeastClearanceAlongPath(const RobotChecker& checker, const std::vector<std::vector<double>>& waypoints,
                                    double step, std::vector<double>* at = nullptr);

/// Σ of joint-space segment lengths (rad, m).
double PathLength(const std::vector<std::vector<double>>& waypoints);

/// Times waypoints at the fastest constant joint speed within scale × the velocity limits.
std::vector<double> TimeParameterize(const RobotModel& model, const std::vector<std::vector<double>>& waypoints,
                                     double velocity_scale);

}  // namespace clearance::planning
