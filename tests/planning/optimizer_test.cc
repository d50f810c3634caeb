// The CHOMP-style optimiser: analytic gradients against finite differences, a straight line
// through an obstacle pushed out of it, bad configurations refused.

#include "clearance/planning/optimizer.h"

#include <gtest/gtest.h>

#include "support/analytic_world.h"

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

TEST(Optimizer, GradientMatchesFiniteDifferences) {
  auto drone = RobotModel::FreeSphere(0.2, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  Analytic world(drone, {Primitive::Sphere({0.0f, 0.05f, 0.02f}, 0.3f)});
  OptimizerConfig config;
  config.waypoints = 12;
  auto path = Line({-1, 0, 0}, {1, 0.1, 0}, config.waypoints);
  path[4][1] += 0.07;  // not symmetric, some waypoints inside the obstacle, some in the hinge
  path[6][2] -= 0.05;
  std::vector<double> gradient;
  TrajectoryCost(*world.checker, *world.field, config, path, &gradient);
  ASSERT_EQ(gradient.size(), 10u * 3u);
  double largest = 0;
  for (size_t v = 0; v < gradient.size(); ++v) {
    auto plus = path, minus = path;
    constexpr double kStep = 1e-5;
    plus[1 + v / 3][v % 3] += kStep;
    minus[1 + v / 3][v % 3] -= kStep;
    const double numeric = (TrajectoryCost(*world.checker, *world.field, config, plus, nullptr) -
                            TrajectoryCost(*world.checker, *world.field, config, minus, nullptr)) /
                           (2 * kStep);
    // The field is float: differences of ~1e-7 m over 2e-5 m steps limit agreement to ~1e-2.
    EXPECT_NEAR(gradient[v], numeric, 2e-2 + 1e-3 * std::abs(numeric)) << "variable " << v;
    largest = std::max(largest, std::abs(gradient[v]));
  }
  EXPECT_GT(largest, 1.0);  // the obstacle term is active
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
  const OptimizeResult outside = Optimize(world.checker, world.field, {{-1, 0, 0}, {3, 0, 0}}, OptimizerConfig{});
  EXPECT_NE(outside.status.message().find("seed state 1"), std::string::npos) << outside.status.message();
  EXPECT_FALSE(Optimize(world.checker, world.field, {{-1, 0, 0}}, OptimizerConfig{}).status.ok());
  EXPECT_FALSE(Optimize(world.checker, nullptr, {{-1, 0, 0}, {1, 0, 0}}, OptimizerConfig{}).status.ok());
}

}  // namespace
}  // namespace clearance::planning
