// The RRT-Connect's sampling domain: the states it steps toward are uniform over each node's
// domain, whether drawn from the balls (a domain much smaller than the space) or as uniform
// samples of the space kept by the domain test (a domain as large as the space).

#include "internal/rrt_connect.h"

#include <gtest/gtest.h>

#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>

#include <cmath>
#include <memory>
#include <vector>

namespace clearance::planning::internal {
namespace {
namespace ob = ompl::base;

// Refuses every motion and keeps, per tree, the state a step was to reach (the planner's range
// exceeds the space, so that is the sample it kept). The start tree checks root → state, the goal
// tree state → root.
class Recorder final : public ob::MotionValidator {
 public:
  Recorder(const ob::SpaceInformationPtr& si, Eigen::Vector2d start, Eigen::Vector2d goal)
      : ob::MotionValidator(si), start_(start), goal_(goal) {}
  bool checkMotion(const ob::State* a, const ob::State* b) const override {
    const Eigen::Vector2d p = Of(a), q = Of(b);
    if (p == start_ && q != goal_) from_start.push_back(q);
    if (q == goal_ && p != start_) from_goal.push_back(p);
    return false;
  }
  bool checkMotion(const ob::State* a, const ob::State* b, std::pair<ob::State*, double>&) const override {
    return checkMotion(a, b);
  }
  size_t count() const { return from_start.size() + from_goal.size(); }
  mutable std::vector<Eigen::Vector2d> from_start, from_goal;

 private:
  static Eigen::Vector2d Of(const ob::State* s) {
    const double* v = s->as<ob::RealVectorStateSpace::StateType>()->values;
    return {v[0], v[1]};
  }
  Eigen::Vector2d start_, goal_;
};

// The space's sampler, seeded.
class SeededUniform final : public ob::RealVectorStateSampler {
 public:
  explicit SeededUniform(const ob::StateSpace* space) : ob::RealVectorStateSampler(space) { rng_.setLocalSeed(11); }
};

struct Draws {
  std::vector<Eigen::Vector2d> from_start, from_goal;
  double radius{0.0};  // each root's domain after its first failed step
};

// The planner in the box [0, w] × [0, h] from `start` to `goal`, every step refused, until it
// has tried `steps` steps; the domain's radius fixed at 0.2 × the extent after a failure.
Draws Sample(double w, double h, Eigen::Vector2d start, Eigen::Vector2d goal, size_t steps) {
  auto space = std::make_shared<ob::RealVectorStateSpace>(2);
  ob::RealVectorBounds bounds(2);
  bounds.setLow(0, 0.0);
  bounds.setHigh(0, w);
  bounds.setLow(1, 0.0);
  bounds.setHigh(1, h);
  space->setBounds(bounds);
  space->setStateSamplerAllocator([](const ob::StateSpace* s) { return std::make_shared<SeededUniform>(s); });
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker([](const ob::State*) { return true; });
  auto recorder = std::make_shared<Recorder>(si, start, goal);
  si->setMotionValidator(recorder);
  si->setup();
  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  ob::ScopedState<> a(space), b(space);
  a[0] = start.x();
  a[1] = start.y();
  b[0] = goal.x();
  b[1] = goal.y();
  pdef->setStartAndGoalStates(a, b);
  DomainRRTConnect planner(si);
  planner.SetSeed(5);
  planner.SetDomain(0.2, 0.2, 0.0);
  planner.setRange(10.0 * std::hypot(w, h));
  planner.setProblemDefinition(pdef);
  planner.setup();
  const ob::PlannerStatus status =
      planner.solve(ob::PlannerTerminationCondition([&] { return recorder->count() >= steps; }));
  EXPECT_EQ(status, ob::PlannerStatus::TIMEOUT);
  // Each tree's first step was drawn before any failure: uniform over the box.
  Draws d{recorder->from_start, recorder->from_goal, 0.2 * std::hypot(w, h)};
  if (!d.from_start.empty()) d.from_start.erase(d.from_start.begin());
  if (!d.from_goal.empty()) d.from_goal.erase(d.from_goal.begin());
  return d;
}

// Within the domain, and spread as a uniform disc about the root is: half within r/√2, half on
// either side of it along each axis (4,000 draws: 1σ ≈ 0.008).
void ExpectUniformDisc(const std::vector<Eigen::Vector2d>& draws, const Eigen::Vector2d& root, double r) {
  ASSERT_GT(draws.size(), 3000u);
  size_t inner = 0, right = 0, above = 0;
  for (const Eigen::Vector2d& p : draws) {
    const double d = (p - root).norm();
    ASSERT_LE(d, r * (1.0 + 1e-9)) << "a step toward a state outside its node's domain";
    inner += d < r / std::sqrt(2.0);
    right += p.x() > root.x();
    above += p.y() > root.y();
  }
  const double n = static_cast<double>(draws.size());
  EXPECT_NEAR(inner / n, 0.5, 0.035);
  EXPECT_NEAR(right / n, 0.5, 0.035);
  EXPECT_NEAR(above / n, 0.5, 0.035);
}

TEST(DomainRRTConnect, DrawsFromTheBallsUniformlyOverASmallDomain) {
  // Discs of radius 0.2 × 14.1 (area 25) in a 10 × 10 box: drawn from the balls.
  const Eigen::Vector2d start(3.0, 3.0), goal(7.0, 7.0);
  const Draws d = Sample(10.0, 10.0, start, goal, 8000);
  ExpectUniformDisc(d.from_start, start, d.radius);
  ExpectUniformDisc(d.from_goal, goal, d.radius);
}

TEST(DomainRRTConnect, KeepsUniformSamplesOverALargeDomain) {
  // A 2 × 40 strip whose discs (radius 8.0, area 202) are larger than it: uniform samples of the
  // strip kept by the domain test. Each domain is the strip's part of a disc, nearly a 2 × 16
  // rectangle: half of it within r/2 of the root along the strip, half on either side.
  const Eigen::Vector2d start(1.0, 12.0), goal(1.0, 28.0);
  const Draws d = Sample(2.0, 40.0, start, goal, 8000);
  for (const auto* draws : {&d.from_start, &d.from_goal}) {
    ASSERT_GT(draws->size(), 3000u);
    const Eigen::Vector2d root = draws == &d.from_start ? start : goal;
    size_t inner = 0, right = 0, above = 0;
    for (const Eigen::Vector2d& p : *draws) {
      ASSERT_LE((p - root).norm(), d.radius * (1.0 + 1e-9));
      inner += std::abs(p.y() - root.y()) < d.radius / 2.0;
      right += p.x() > root.x();
      above += p.y() > root.y();
    }
    const double n = static_cast<double>(draws->size());
    EXPECT_NEAR(inner / n, 0.5, 0.035);
    EXPECT_NEAR(right / n, 0.5, 0.035);
    EXPECT_NEAR(above / n, 0.5, 0.035);
  }
}

TEST(DomainRRTConnect, BallsCutByTheBoundsStayInside) {
  // Roots by the corners: the discs reach outside the box, the draws must not, and the part
  // inside stays uniform (a quarter disc about the corner root: half within r/√2 of it).
  const Eigen::Vector2d start(0.0, 0.0), goal(10.0, 10.0);
  const Draws d = Sample(10.0, 10.0, start, goal, 8000);
  for (const auto* draws : {&d.from_start, &d.from_goal}) {
    ASSERT_GT(draws->size(), 3000u);
    size_t inner = 0;
    for (const Eigen::Vector2d& p : *draws) {
      ASSERT_TRUE(p.x() >= 0.0 && p.x() <= 10.0 && p.y() >= 0.0 && p.y() <= 10.0) << p.transpose();
      const Eigen::Vector2d root = draws == &d.from_start ? start : goal;
      ASSERT_LE((p - root).norm(), d.radius * (1.0 + 1e-9));
      inner += (p - root).norm() < d.radius / std::sqrt(2.0);
    }
    EXPECT_NEAR(inner / static_cast<double>(draws->size()), 0.5, 0.035);
  }
}

}  // namespace
}  // namespace clearance::planning::internal
