// The CHOMP-style optimiser: analytic gradients against finite differences, a straight line
// through an obstacle pushed out of it, bad configurations refused.

#include "clearance/planning/optimizer.h"

#include <gtest/gtest.h>

#include "support/analytic_world.h"
#include "support/gantry.h"

namespace clearance::planning {
namespace {

using Analytic = testing::AnalyticWorld;

std::vector<std::vector<double>> Line(const std::vector<double>& a, const std::vector<double>& b, int n) {
  std::vector<std::vector<double>> out;
  for (int k = 0; k < n; ++k) {
    std::vector<double> q(a.size());
    for (size_t j = 0; j < a.size(); ++j) q[j] = a[j] + (b[j] - a[j]) * k / (n - 1);
    out.push_back(q);
  }
  return out;
}

// TrajectoryCost's gradient against central differences of `step` for every interior variable,
// within abs + rel · |numeric|; returns the gradient.
std::vector<double> ExpectGradientMatches(const Analytic& world, const OptimizerConfig& config,
                                          const std::vector<std::vector<double>>& path, double step, double abs,
                                          double rel) {
  const size_t dof = path.front().size();
  std::vector<double> gradient;
  TrajectoryCost(*world.checker, *world.field, config, path, &gradient);
  EXPECT_EQ(gradient.size(), (path.size() - 2) * dof);
  for (size_t v = 0; v < gradient.size(); ++v) {
    auto plus = path, minus = path;
    plus[1 + v / dof][v % dof] += step;
    minus[1 + v / dof][v % dof] -= step;
    const double numeric = (TrajectoryCost(*world.checker, *world.field, config, plus, nullptr) -
                            TrajectoryCost(*world.checker, *world.field, config, minus, nullptr)) /
                           (2 * step);
    EXPECT_NEAR(gradient[v], numeric, abs + rel * std::abs(numeric)) << "variable " << v;
  }
  return gradient;
}

TEST(Optimizer, GradientMatchesFiniteDifferences) {
  auto drone = RobotModel::FreeSphere(0.2, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  Analytic world(drone, {Primitive::Sphere({0.0f, 0.05f, 0.02f}, 0.3f)});
  OptimizerConfig config;
  config.waypoints = 12;
  auto path = Line({-1, 0, 0}, {1, 0.1, 0}, config.waypoints);
  path[4][1] += 0.07;  // not symmetric, some waypoints inside the obstacle, some in the hinge
  path[6][2] -= 0.05;
  // The field is float: differences of ~1e-7 m over 2e-5 m steps limit agreement to ~1e-2.
  const std::vector<double> gradient = ExpectGradientMatches(world, config, path, 1e-5, 2e-2, 1e-3);
  double largest = 0;
  for (const double g : gradient) largest = std::max(largest, std::abs(g));
  EXPECT_GT(largest, 1.0);  // the obstacle term is active
}

// The gantry (tests/support/gantry.h) with its probe-post pairs checked or not, the environment
// far away.
Analytic GantryWorld(bool self_collision) {
  auto gantry = RobotModel::FromUrdf(testing::kGantryUrdf);
  EXPECT_TRUE(gantry.has_value()) << gantry.error().ToString();
  return Analytic(*gantry, {Primitive::Box({5.0f, 0.0f, 0.0f}, {0.1f, 0.1f, 0.1f})}, 0.0f,
                  self_collision ? SelfCollision::AllPairs(**gantry) : nullptr);
}

// The self-collision term: the gantry's probe against its post, some waypoints inside the post,
// some in the hinge (the environment is far away).
TEST(Optimizer, SelfCollisionGradientMatchesFiniteDifferences) {
  const Analytic world = GantryWorld(/*self_collision=*/true);
  OptimizerConfig config;
  config.waypoints = 12;
  auto path = Line({-0.5, 0.05}, {0.4, 0.2}, config.waypoints);
  path[4][1] += 0.03;
  const std::vector<double> gradient = ExpectGradientMatches(world, config, path, 1e-6, 1e-4, 1e-4);
  // Without the self-collision pairs only smoothness is left: the term is active.
  const Analytic alone = GantryWorld(/*self_collision=*/false);
  std::vector<double> smooth;
  TrajectoryCost(*alone.checker, *alone.field, config, path, &smooth);
  double differs = 0;
  for (size_t v = 0; v < gradient.size(); ++v) differs = std::max(differs, std::abs(gradient[v] - smooth[v]));
  EXPECT_GT(differs, 0.1);
}

// The straight line across the gantry runs the probe through its post: the optimised one goes
// around it and passes the checker's re-check, self-collision included.
TEST(Optimizer, BendsALineOutOfSelfCollision) {
  const Analytic world = GantryWorld(/*self_collision=*/true);
  OptimizerConfig config;
  config.time_limit_s = 5.0;
  config.max_iterations = 2000;
  auto scratch = world.checker->NewScratch();
  const std::vector<double> a = {-0.6, 0.01}, b = {0.6, -0.01};
  EXPECT_FALSE(world.checker->CheckMotionDiscrete(a.data(), b.data(), scratch.get()).valid);
  const OptimizeResult r = Optimize(world.checker, world.field, {a, b}, config);
  ASSERT_TRUE(r.status.ok()) << r.status.ToString();
  EXPECT_TRUE(r.valid);
  EXPECT_LT(r.obstacle_cost_after, 0.01 * r.obstacle_cost_before);
  for (size_t k = 1; k < r.waypoints.size(); ++k) {
    EXPECT_TRUE(
        world.checker->CheckMotionDiscrete(r.waypoints[k - 1].data(), r.waypoints[k].data(), scratch.get()).valid)
        << "segment " << k;
  }
}

TEST(Optimizer, PushesAStraightLineOutOfAnObstacle) {
  auto drone = RobotModel::FreeSphere(0.15, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  Analytic world(drone, {Primitive::Sphere({0.0f, 0.02f, 0.0f}, 0.3f)});
  for (const char* algorithm : {"LD_LBFGS", "LD_MMA", "LD_SLSQP"}) {
    OptimizerConfig config;
    config.algorithm = algorithm;
    config.time_limit_s = 5.0;
    config.max_iterations = 2000;
    const OptimizeResult r = Optimize(world.checker, world.field, {{-1, 0, 0}, {1, 0, 0}}, config);
    ASSERT_TRUE(r.status.ok()) << algorithm << ": " << r.status.ToString();
    EXPECT_TRUE(r.valid) << algorithm << " min clearance " << r.min_clearance_m;
    EXPECT_LT(r.cost_after, r.cost_before) << algorithm;
    EXPECT_LT(r.obstacle_cost_after, 0.01 * r.obstacle_cost_before) << algorithm;
    EXPECT_GT(r.min_clearance_m, 0.0f) << algorithm;
    EXPECT_GT(r.iterations, 1) << algorithm;
    ASSERT_EQ(r.waypoints.size(), 32u);
    EXPECT_EQ(r.waypoints.front(), (std::vector<double>{-1, 0, 0}));
    EXPECT_EQ(r.waypoints.back(), (std::vector<double>{1, 0, 0}));
  }
}

// A field whose gradients point the wrong way: the obstacle cost's gradient disagrees with its
// values, as it does at the kinks of a real field, so LBFGS's line search finds no descent and
// NLopt ends with its generic failure. That is a stop, not a fault: the optimiser keeps the point
// NLopt accepted last and re-checks it (it answered INTERNAL "NLopt: nlopt failure"; the rpc fuzz
// target found it).
class WrongGradients final : public DistanceField {
 public:
  explicit WrongGradients(std::shared_ptr<const DistanceField> inner) : inner_(std::move(inner)) {}
  DistanceSample Sample(const Vec3f& p_W, Interpolation interpolation) const override {
    DistanceSample s = inner_->Sample(p_W, interpolation);
    s.gradient_W = -s.gradient_W;
    return s;
  }
  void SampleBatch(Span<const Vec3f> points_W, Interpolation interpolation, Span<DistanceSample> out) const override {
    for (size_t i = 0; i < points_W.size(); ++i) out[i] = Sample(points_W[i], interpolation);
  }
  FieldCapabilities capabilities() const override { return inner_->capabilities(); }

 private:
  std::shared_ptr<const DistanceField> inner_;
};

TEST(Optimizer, ALineSearchWithoutDescentIsAStopNotAFault) {
  auto drone = RobotModel::FreeSphere(0.15, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  Analytic world(drone, {Primitive::Sphere({0.0f, 0.02f, 0.0f}, 0.3f)});
  const auto wrong = std::make_shared<WrongGradients>(world.field);
  OptimizerConfig config;
  config.time_limit_s = 5.0;
  config.max_iterations = 2000;
  const std::vector<std::vector<double>> seed = {{-1, 0, 0}, {1, 0, 0}};  // straight through the ball
  const OptimizeResult r = Optimize(world.checker, wrong, seed, config);
  ASSERT_TRUE(r.status.ok()) << r.status.ToString();
  ASSERT_EQ(r.waypoints.size(), static_cast<size_t>(config.waypoints));
  for (const auto& q : r.waypoints) {
    for (double v : q) ASSERT_TRUE(std::isfinite(v));
  }
  EXPECT_LE(r.cost_after, r.cost_before);  // NLopt keeps only points that descend
  EXPECT_FALSE(r.valid);                   // still through the ball: the re-check says so
  EXPECT_EQ(r.waypoints.front(), seed.front());
  EXPECT_EQ(r.waypoints.back(), seed.back());
}

TEST(Optimizer, RefusesBadConfigurationsAndSeeds) {
  auto drone = RobotModel::FreeSphere(0.15, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  Analytic world(drone, {Primitive::Sphere({0.0f, 0.0f, 0.0f}, 0.3f)});
  OptimizerConfig bad;
  bad.algorithm = "GN_DIRECT";
  EXPECT_NE(Optimize(world.checker, world.field, {{-1, 0, 0}, {1, 0, 0}}, bad).status.message().find("GN_DIRECT"),
            std::string::npos);
  bad = OptimizerConfig{};
  bad.waypoints = 2;
  EXPECT_FALSE(Optimize(world.checker, world.field, {{-1, 0, 0}, {1, 0, 0}}, bad).status.ok());
  for (const double eps : {0.0, -0.01, std::nan("")}) {
    bad = OptimizerConfig{};
    bad.self_epsilon_m = eps;
    EXPECT_NE(
        Optimize(world.checker, world.field, {{-1, 0, 0}, {1, 0, 0}}, bad).status.message().find("self_epsilon_m"),
        std::string::npos)
        << eps;
  }
  const OptimizeResult outside = Optimize(world.checker, world.field, {{-1, 0, 0}, {3, 0, 0}}, OptimizerConfig{});
  EXPECT_NE(outside.status.message().find("seed state 1"), std::string::npos) << outside.status.message();
  EXPECT_FALSE(Optimize(world.checker, world.field, {{-1, 0, 0}}, OptimizerConfig{}).status.ok());
  EXPECT_FALSE(Optimize(world.checker, nullptr, {{-1, 0, 0}, {1, 0, 0}}, OptimizerConfig{}).status.ok());
}

}  // namespace
}  // namespace clearance::planning
