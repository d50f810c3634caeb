#include "clearance/planning/optimizer.h"

#include <nlopt.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

namespace clearance::planning {

Status OptimizerConfig::Validate() const {
  if (waypoints < 3) return InvalidArgument("waypoints must be >= 3");
  if (waypoints > kMaxWaypoints) {
    return InvalidArgument("waypoints must be <= " + std::to_string(kMaxWaypoints) + ", got " +
                           std::to_string(waypoints));
  }
  for (const auto& [name, w] :
       {std::pair{"smoothness_weight", smoothness_weight}, std::pair{"acceleration_weight", acceleration_weight},
        std::pair{"obstacle_weight", obstacle_weight}}) {
    if (!(w >= 0) || !std::isfinite(w)) return InvalidArgument(std::string(name) + " must be finite and >= 0");
  }
  if (!(epsilon_m > 0) || !std::isfinite(epsilon_m)) return InvalidArgument("epsilon_m must be finite and > 0");
  if (!(self_epsilon_m > 0) || !std::isfinite(self_epsilon_m)) {
    return InvalidArgument("self_epsilon_m must be finite and > 0");
  }
  if (algorithm != "LD_LBFGS" && algorithm != "LD_MMA" && algorithm != "LD_SLSQP") {
    return InvalidArgument("algorithm '" + algorithm + "' is unknown (LD_LBFGS, LD_MMA, LD_SLSQP)");
  }
  if (max_iterations < 1) return InvalidArgument("max_iterations must be >= 1");
  if (!(time_limit_s > 0) || !std::isfinite(time_limit_s))
    return InvalidArgument("time_limit_s must be finite and > 0");
  if (!(tolerance > 0) || !std::isfinite(tolerance)) return InvalidArgument("tolerance must be finite and > 0");
  return Status::Ok();
}

namespace {

// CHOMP's hinge on clearance d: linear inside, quadratic up to ε, zero beyond; c'(d) alongside.
double Hinge(double d, double eps, double* slope) {
  if (d < 0.0) {
    *slope = -1.0;
    return -d + 0.5 * eps;
  }
  if (d <= eps) {
    *slope = (d - eps) / eps;
    return 0.5 * (d - eps) * (d - eps) / eps;
  }
  *slope = 0.0;
  return 0.0;
}

struct Problem {
  const RobotChecker* checker;
  const DistanceField* field;
  OptimizerConfig config;
  std::vector<double> start, goal;
  int n{0};         // joints
  int interior{0};  // waypoints between start and goal
  int evaluations{0};
  double last_obstacle{0.0};
  Deadline search_until = Deadline::Never();  // the objective stops NLopt here
  nlopt::opt* opt{nullptr};
  // Working memory, sized once by Allocate: one kinematics per waypoint (Jacobians are computed
  // only where the hinge is active), sphere centres, the trajectory, its gradient, one Jacobian.
  std::vector<Kinematics> kins;
  std::vector<Eigen::Vector3d> centres;  // [waypoint][sphere]
  std::vector<Vec3f> points;             // one waypoint's sphere centres, single precision
  std::vector<float> beyond;             // per sphere: the distance beyond which it costs nothing
  std::vector<DistanceSample> above;     // the field's answer to "is it beyond"
  std::vector<Eigen::Vector3d> pull;     // [waypoint][sphere]: Σ of the cost's gradients at that centre
  std::vector<int> pulled;               // the (waypoint · spheres + sphere) entries of pull in use
  std::vector<char> listed;              // per entry of pull: it is in `pulled`
  std::vector<float> link_bounds;        // per self-collision link pair at one waypoint
  std::vector<double> q, g;
  Eigen::Matrix<double, 3, Eigen::Dynamic> jac;

  void Allocate() {
    const size_t N = static_cast<size_t>(interior + 2);
    kins.assign(N, Kinematics(checker->shared_model()));
    const std::vector<LinkSphere>& spheres = checker->model().spheres();
    centres.assign(N * spheres.size(), Eigen::Vector3d::Zero());
    pull.assign(N * spheres.size(), Eigen::Vector3d::Zero());
    listed.assign(N * spheres.size(), 0);
    pulled.reserve(N * spheres.size());
    points.resize(spheres.size());
    above.resize(spheres.size());
    beyond.resize(spheres.size());
    for (size_t i = 0; i < spheres.size(); ++i) beyond[i] = static_cast<float>(spheres[i].radius + config.epsilon_m);
    jac.resize(3, n);
  }

  // The cost's gradient with respect to sphere i's centre at waypoint k gains v. Start and goal
  // are fixed (their gradient is not a variable), so they take none.
  void Pull(int k, int i, const Eigen::Vector3d& v) {
    if (k == 0 || k == interior + 1) return;
    const int e = k * static_cast<int>(checker->model().spheres().size()) + i;
    if (!listed[e]) {
      listed[e] = 1;
      pulled.push_back(e);
    }
    pull[e] += v;
  }

  // g[k] += w · J_ik(q_k)ᵀ pull_ik for every pulled centre: the chain rule, one Jacobian per
  // (waypoint, sphere) however many terms pulled it (a sphere's own hinge and its neighbours'
  // speed weights).
  void ApplyPulls() {
    const int spheres = static_cast<int>(checker->model().spheres().size());
    for (const int e : pulled) {
      const int k = e / spheres, i = e % spheres;
      kins[k].SphereJacobian(i, jac);
      for (int j = 0; j < n; ++j) g[static_cast<size_t>(k) * n + j] += config.obstacle_weight * jac.col(j).dot(pull[e]);
      pull[e].setZero();
      listed[e] = 0;
    }
    pulled.clear();
  }

  // The whole trajectory (N × n) from the interior variables.
  void Trajectory(const double* x, std::vector<double>* q) const {
    q->resize(static_cast<size_t>(interior + 2) * n);
    std::copy(start.begin(), start.end(), q->begin());
    std::copy(x, x + interior * n, q->begin() + n);
    std::copy(goal.begin(), goal.end(), q->begin() + static_cast<size_t>(interior + 1) * n);
  }

  double Cost(const double* x, double* grad) {
    ++evaluations;
    Trajectory(x, &q);
    const int N = interior + 2;
    g.assign(q.size(), 0.0);
    double cost = 0.0;
    // Smoothness.
    for (int k = 0; k + 1 < N; ++k) {
      for (int j = 0; j < n; ++j) {
        const double d = q[(k + 1) * n + j] - q[k * n + j];
        cost += config.smoothness_weight * d * d;
        g[(k + 1) * n + j] += 2 * config.smoothness_weight * d;
        g[k * n + j] -= 2 * config.smoothness_weight * d;
      }
    }
    for (int k = 1; k + 1 < N; ++k) {
      for (int j = 0; j < n; ++j) {
        const double a = q[(k + 1) * n + j] - 2 * q[k * n + j] + q[(k - 1) * n + j];
        cost += config.acceleration_weight * a * a;
        g[(k + 1) * n + j] += 2 * config.acceleration_weight * a;
        g[k * n + j] -= 4 * config.acceleration_weight * a;
        g[(k - 1) * n + j] += 2 * config.acceleration_weight * a;
      }
    }
    // Obstacles: Σ_k Σ_i c(d_ik) · s_ik with s_ik = ‖x_i(k+1) − x_i(k−1)‖ / 2 (the sphere's speed).
    const int spheres = static_cast<int>(checker->model().spheres().size());
    for (int k = 0; k < N; ++k) {
      kins[k].Update(&q[static_cast<size_t>(k) * n]);
      for (int i = 0; i < spheres; ++i) centres[static_cast<size_t>(k) * spheres + i] = kins[k].sphere_center(i);
    }
    auto centre = [&](int k, int i) -> const Eigen::Vector3d& { return centres[static_cast<size_t>(k) * spheres + i]; };
    double obstacle = 0.0;
    for (int k = 1; k + 1 < N; ++k) {
      // Spheres farther than ε + radius cost nothing: the field's region bounds tell most of them
      // apart without a read; only the others are sampled with their gradient.
      for (int i = 0; i < spheres; ++i) points[i] = centre(k, i).cast<float>();
      field->SampleDistancesAbove(points, beyond, Interpolation::kTrilinear, above);
      for (int i = 0; i < spheres; ++i) {
        if (above[i].distance_m > beyond[i]) continue;  // beyond ε (an unobserved centre reads +inf)
        const DistanceSample s = field->Sample(points[i], Interpolation::kTrilinear);
        const double distance = std::isfinite(s.distance_m) ? s.distance_m : 1e3;
        double slope;
        const double c = Hinge(distance - checker->model().spheres()[i].radius, config.epsilon_m, &slope);
        if (c == 0.0 && slope == 0.0) continue;  // beyond ε: no cost, no gradient
        const Eigen::Vector3d delta = centre(k + 1, i) - centre(k - 1, i);
        const double speed = 0.5 * delta.norm();
        obstacle += c * speed;
        if (grad == nullptr) continue;
        // d/dq_k of c(d(x_i(q_k))) · speed.
        Pull(k, i, s.gradient_W.cast<double>() * (slope * speed));
        // d/dq_{k±1} of the speed weight.
        if (speed > 1e-12 && c != 0.0) {
          const Eigen::Vector3d u = delta / (2.0 * speed) * 0.5 * c;
          Pull(k + 1, i, u);
          Pull(k - 1, i, -u);
        }
      }
    }
    // Self-collision: Σ_k Σ_pairs c(d_ab) / (N − 1) on the pairs the checker checks, d_ab their
    // surface distance; link pairs whose bounding spheres are farther apart than ε are skipped.
    if (const SelfCollision* self = checker->self_collision(); self != nullptr) {
      const std::vector<LinkSphere>& model_spheres = checker->model().spheres();
      const auto& pairs = self->sphere_pairs();
      const auto& links = self->link_pairs();
      const double step = 1.0 / (N - 1);
      link_bounds.resize(links.size());
      for (int k = 1; k + 1 < N; ++k) {
        self->LinkPairBounds(kins[k], link_bounds);
        for (size_t l = 0; l < links.size(); ++l) {
          if (link_bounds[l] > config.self_epsilon_m) continue;
          for (size_t p = links[l].pair_begin; p < links[l].pair_end; ++p) {
            const auto [a, b] = pairs[p];
            const Eigen::Vector3d delta = centre(k, a) - centre(k, b);
            const double length = delta.norm();
            double slope;
            const double c =
                Hinge(length - model_spheres[a].radius - model_spheres[b].radius, config.self_epsilon_m, &slope);
            if (c == 0.0 && slope == 0.0) continue;
            obstacle += c * step;
            if (grad == nullptr || !(length > 1e-12)) continue;
            const Eigen::Vector3d u = delta * (slope * step / length);
            Pull(k, a, u);
            Pull(k, b, -u);
          }
        }
      }
    }
    if (grad != nullptr) ApplyPulls();
    cost += config.obstacle_weight * obstacle;
    last_obstacle = obstacle;
    if (grad != nullptr) std::copy(g.begin() + n, g.begin() + static_cast<size_t>(interior + 1) * n, grad);
    return cost;
  }
};

double Objective(const std::vector<double>& x, std::vector<double>& grad, void* data) {
  Problem* problem = static_cast<Problem*>(data);
  // NLopt's maxtime is checked between evaluations only, and not against a cancelled call.
  if (problem->opt != nullptr && problem->search_until.Expired()) problem->opt->force_stop();
  return problem->Cost(x.data(), grad.empty() ? nullptr : grad.data());
}

// `path` resampled to `count` states evenly spaced by joint-space arc length.
std::vector<std::vector<double>> Resample(const std::vector<std::vector<double>>& path, int count) {
  std::vector<double> arc(path.size(), 0.0);
  for (size_t i = 1; i < path.size(); ++i) {
    double d = 0;
    for (size_t j = 0; j < path[i].size(); ++j) d += (path[i][j] - path[i - 1][j]) * (path[i][j] - path[i - 1][j]);
    arc[i] = arc[i - 1] + std::sqrt(d);
  }
  std::vector<std::vector<double>> out;
  size_t seg = 1;
  for (int k = 0; k < count; ++k) {
    const double s = arc.back() * k / (count - 1);
    while (seg + 1 < path.size() && arc[seg] < s) ++seg;
    const double len = arc[seg] - arc[seg - 1];
    const double t = len > 0 ? std::clamp((s - arc[seg - 1]) / len, 0.0, 1.0) : 0.0;
    std::vector<double> q(path[0].size());
    for (size_t j = 0; j < q.size(); ++j) q[j] = path[seg - 1][j] + t * (path[seg][j] - path[seg - 1][j]);
    out.push_back(q);
  }
  out.front() = path.front();
  out.back() = path.back();
  return out;
}

}  // namespace

double TrajectoryCost(const RobotChecker& checker, const DistanceField& field, const OptimizerConfig& config,
                      const std::vector<std::vector<double>>& waypoints, std::vector<double>* gradient) {
  Problem problem;
  problem.checker = &checker;
  problem.field = &field;
  problem.config = config;
  problem.n = checker.model().num_joints();
  problem.interior = static_cast<int>(waypoints.size()) - 2;
  problem.start = waypoints.front();
  problem.goal = waypoints.back();
  problem.Allocate();
  std::vector<double> x;
  for (int k = 1; k + 1 < static_cast<int>(waypoints.size()); ++k)
    x.insert(x.end(), waypoints[k].begin(), waypoints[k].end());
  if (gradient != nullptr) gradient->assign(x.size(), 0.0);
  return problem.Cost(x.data(), gradient != nullptr ? gradient->data() : nullptr);
}

OptimizeResult Optimize(std::shared_ptr<const RobotChecker> checker, std::shared_ptr<const DistanceField> field,
                        const std::vector<std::vector<double>>& seed, const OptimizerConfig& config,
                        const Deadline& deadline) {
  const auto t0 = std::chrono::steady_clock::now();
  OptimizeResult result;
  if (Status s = config.Validate(); !s.ok()) return result.status = s, result;
  // The search gets 85 % of the budget; the re-check and the conversions the rest.
  const Deadline budget = deadline.Within(config.time_limit_s);
  const Deadline search_until = deadline.Within(0.85 * config.time_limit_s);
  if (field == nullptr) return result.status = FailedPrecondition("no distance field to optimise against"), result;
  const RobotModel& model = checker->model();
  if (seed.size() < 2)
    return result.status = InvalidArgument("the seed needs at least a start and a goal state"), result;
  for (size_t i = 0; i < seed.size(); ++i) {
    if (Status s = model.CheckJoints(seed[i].data(), static_cast<int>(seed[i].size())); !s.ok()) {
      return result.status = InvalidArgument("seed state " + std::to_string(i) + ": " + s.message()), result;
    }
  }
  const std::vector<std::vector<double>> initial = Resample(seed, config.waypoints);
  Problem problem;
  problem.checker = checker.get();
  problem.field = field.get();
  problem.config = config;
  problem.n = model.num_joints();
  problem.interior = config.waypoints - 2;
  problem.start = initial.front();
  problem.goal = initial.back();
  problem.Allocate();

  const int dim = problem.interior * problem.n;
  std::vector<double> x(dim), lower(dim), upper(dim);
  for (int k = 0; k < problem.interior; ++k) {
    for (int j = 0; j < problem.n; ++j) {
      x[k * problem.n + j] = initial[k + 1][j];
      const Joint& joint = model.joints()[j];
      lower[k * problem.n + j] = joint.bounded() ? joint.lower : -HUGE_VAL;  // continuous: any angle
      upper[k * problem.n + j] = joint.bounded() ? joint.upper : HUGE_VAL;
    }
  }
  result.cost_before = problem.Cost(x.data(), nullptr);
  result.obstacle_cost_before = problem.last_obstacle;
  const nlopt::algorithm algorithm = config.algorithm == "LD_MMA"     ? nlopt::LD_MMA
                                     : config.algorithm == "LD_SLSQP" ? nlopt::LD_SLSQP
                                                                      : nlopt::LD_LBFGS;
  nlopt::opt opt(algorithm, static_cast<unsigned>(dim));
  opt.set_lower_bounds(lower);
  opt.set_upper_bounds(upper);
  opt.set_min_objective(Objective, &problem);
  opt.set_maxeval(config.max_iterations);
  opt.set_maxtime(std::max(1e-3, search_until.remaining_s()));
  problem.search_until = search_until;
  problem.opt = &opt;
  opt.set_ftol_rel(config.tolerance);
  double best = result.cost_before;
  try {
    opt.optimize(x, best);
  } catch (const nlopt::roundoff_limited&) {
    // NLopt stops on roundoff with a usable x: keep it.
  } catch (const nlopt::forced_stop&) {
    // Stopped at the search's share of the budget: x holds the best point so far.
  } catch (const std::runtime_error& e) {
    // NLopt's generic failure. LBFGS ends so when its line search finds no descent twice from the
    // same point — the obstacle cost's gradient disagrees with its values at a kink of the field —
    // and leaves x at the last point it accepted. A stop like roundoff, not a fault: keep that x
    // (the re-check below has the last word), unless NLopt said more or x is not a point.
    if (opt.get_errmsg() != nullptr || !std::all_of(x.begin(), x.end(), [](double v) { return std::isfinite(v); })) {
      result.status = Internal(std::string("NLopt: ") + e.what());
      return result;
    }
  } catch (const std::exception& e) {
    result.status = Internal(std::string("NLopt: ") + e.what());
    return result;
  }
  result.iterations = problem.evaluations - 1;
  result.cost_after = problem.Cost(x.data(), nullptr);
  result.obstacle_cost_after = problem.last_obstacle;
  std::vector<double> q;
  problem.Trajectory(x.data(), &q);
  for (int k = 0; k < config.waypoints; ++k) {
    result.waypoints.emplace_back(q.begin() + k * problem.n, q.begin() + (k + 1) * problem.n);
  }
  // The checker has the last word.
  auto scratch = checker->NewScratch();
  scratch->deadline = &budget;
  result.valid = true;
  result.min_clearance_m = std::numeric_limits<float>::infinity();
  for (size_t k = 0; k < result.waypoints.size() && !scratch->Expired(); ++k) {
    const StateReport r = checker->CheckState(result.waypoints[k].data(), scratch.get());
    result.min_clearance_m = std::min(result.min_clearance_m, r.min_clearance_m);
    result.valid &= r.valid();
    if (k > 0) {
      result.valid &=
          checker->CheckMotionDiscrete(result.waypoints[k - 1].data(), result.waypoints[k].data(), scratch.get()).valid;
    }
    if (scratch->Expired() || budget.Expired()) {
      result.valid = false;
      result.status = budget.Check("the re-check of the optimised trajectory");
      result.optimize_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      return result;
    }
  }
  result.status = Status::Ok();
  result.optimize_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace clearance::planning
