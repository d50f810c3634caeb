#pragma once

#include <memory>
#include <string>
#include <vector>

#include "clearance/mapping/distance_field.h"
#include "clearance/planning/robot_checker.h"

namespace clearance::planning {

/// Every parameter of the CHOMP-style trajectory optimisation.
struct OptimizerConfig {
  static constexpr int kMaxWaypoints = 10000;
  int waypoints{32};                  // N, start and goal included; in [3, kMaxWaypoints]
  double smoothness_weight{1.0};      // on Σ‖q_{k+1} − q_k‖² (velocity); finite, >= 0
  double acceleration_weight{1.0};    // on Σ‖q_{k+1} − 2q_k + q_{k−1}‖²; >= 0
  double obstacle_weight{10.0};       // on the obstacle term; >= 0
  double epsilon_m{0.1};              // ε of CHOMP's hinge: clearances above it cost nothing; > 0
  double self_epsilon_m{0.02};        // the same for self-collision sphere pairs' distances; > 0
  std::string algorithm{"LD_LBFGS"};  // LD_LBFGS | LD_MMA | LD_SLSQP
  int max_iterations{300};            // objective evaluations at most; >= 1
  double time_limit_s{1.0};           // wall time at most; > 0
  double tolerance{1e-4};             // relative change of the cost that stops it; > 0

  Status Validate() const;
};

struct OptimizeResult {
  Status status;                               // ok, or why no valid trajectory came out
  std::vector<std::vector<double>> waypoints;  // the optimised trajectory, start … goal
  int iterations{0};                           // objective evaluations
  double cost_before{0.0};
  double cost_after{0.0};
  double obstacle_cost_before{0.0};  // the obstacle and self-collision terms, unweighted
  double obstacle_cost_after{0.0};
  float min_clearance_m{0.0f};  // over the waypoints, after
  bool valid{false};            // the re-check by the RobotChecker passed
  double optimize_ms{0.0};
};

/// CHOMP-style optimisation with NLopt: N waypoints between the fixed start and goal; cost =
/// smoothness (squared finite-difference velocity and acceleration) + obstacle cost (CHOMP's
/// smooth hinge on each sphere's clearance, weighted by the sphere's speed) + self-collision cost
/// (the same hinge on the surface distance of each pair the checker's SelfCollision checks, with
/// self_epsilon_m, weighted by 1 / (N − 1): the trajectory's time step), with analytic gradients
/// (sphere Jacobianᵀ × distance gradient, and the speed weight's own derivative); the joint
/// limits are bounds. The field is read with unknown space taken as free (the checker's
/// re-check applies the real policy). The result is re-checked with `checker` (discrete
/// motions) before it is returned: `valid` says whether it passed.
/// `seed` holds the warm start: two states (a straight line) or any path, resampled to N.
/// The optimisation's cost of a whole trajectory (config.waypoints states, start and goal
/// included) and, when `gradient` is not null, its gradient with respect to the interior states
/// ((waypoints − 2) × num_joints values, state after state).
double TrajectoryCost(const RobotChecker& checker, const DistanceField& field, const OptimizerConfig& config,
                      const std::vector<std::vector<double>>& waypoints, std::vector<double>* gradient);

/// The whole call, re-check included, keeps to the earlier of config.time_limit_s and `deadline`:
/// the search stops at 85 % of it, and a re-check that cannot finish in time makes the status
/// DEADLINE_EXCEEDED (or CANCELLED), never a trajectory called valid unchecked.
OptimizeResult Optimize(std::shared_ptr<const RobotChecker> checker, std::shared_ptr<const DistanceField> field,
                        const std::vector<std::vector<double>>& seed, const OptimizerConfig& config,
                        const Deadline& deadline = Deadline::Never());

}  // namespace clearance::planning
