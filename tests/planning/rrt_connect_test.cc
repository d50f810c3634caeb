// The RRT-Connect's sampling domain: the states it steps toward are uniform over each node's
// domain, whether drawn from the balls (a domain much smaller than the space) or as uniform
// samples of the space kept by the domain test (a domain as large as the space).

#include "internal/rrt_connect.h"

#include "internal/joint_nearest.h"

#include <gtest/gtest.h>

#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <utility>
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

// How the draws about a root spread: the shares whose offset from it `inner(offset, r)` holds,
// that lie right of it and above it, and how many lie outside the radius or the box [0, w] × [0, h].
struct Spread {
  double inner{0.0}, right{0.0}, above{0.0};
  size_t outside{0};
};
template <typename Inner>
Spread SpreadOf(const std::vector<Eigen::Vector2d>& draws, const Eigen::Vector2d& root, double r, double w, double h,
                Inner&& inner) {
  Spread s;
  for (const Eigen::Vector2d& p : draws) {
    s.outside += (p - root).norm() > r * (1.0 + 1e-9) || !(p.x() >= 0.0 && p.x() <= w && p.y() >= 0.0 && p.y() <= h);
    s.inner += inner(p - root, r);
    s.right += p.x() > root.x();
    s.above += p.y() > root.y();
  }
  const double n = static_cast<double>(std::max<size_t>(draws.size(), 1));
  s.inner /= n;
  s.right /= n;
  s.above /= n;
  return s;
}

// The planner in the box from start to goal, every step refused: for each root, every draw
// within its domain and the bounds, and each share a half (4,000 draws: 1σ ≈ 0.008).
template <typename Inner>
void ExpectHalves(double w, double h, const Eigen::Vector2d& start, const Eigen::Vector2d& goal, Inner&& inner,
                  bool sides = true) {
  const Draws d = Sample(w, h, start, goal, 8000);
  for (const auto& [draws, root] : {std::pair{&d.from_start, start}, std::pair{&d.from_goal, goal}}) {
    EXPECT_GT(draws->size(), 3000u);
    const Spread s = SpreadOf(*draws, root, d.radius, w, h, inner);
    EXPECT_EQ(s.outside, 0u) << "steps toward states outside their node's domain or the bounds";
    EXPECT_NEAR(s.inner, 0.5, 0.035);
    if (!sides) continue;
    EXPECT_NEAR(s.right, 0.5, 0.035);
    EXPECT_NEAR(s.above, 0.5, 0.035);
  }
}

// A uniform disc holds half its draws within r/√2 of its centre.
bool InInnerDisc(const Eigen::Vector2d& offset, double r) { return offset.norm() < r / std::sqrt(2.0); }

TEST(DomainRRTConnect, DrawsFromTheBallsUniformlyOverASmallDomain) {
  // Discs of radius 0.2 × 14.1 (area 25) in a 10 × 10 box: drawn from the balls.
  ExpectHalves(10.0, 10.0, {3.0, 3.0}, {7.0, 7.0}, InInnerDisc);
}

TEST(DomainRRTConnect, KeepsUniformSamplesOverALargeDomain) {
  // A 2 × 40 strip whose discs (radius 8.0, area 202) are larger than it: uniform samples of the
  // strip kept by the domain test. Each domain is the strip's part of a disc, nearly a 2 × 16
  // rectangle: half of it within r/2 of the root along the strip, half on either side.
  ExpectHalves(2.0, 40.0, {1.0, 12.0}, {1.0, 28.0},
               [](const Eigen::Vector2d& offset, double r) { return std::abs(offset.y()) < r / 2.0; });
}

TEST(DomainRRTConnect, BallsCutByTheBoundsStayInside) {
  // Roots in the corners: the discs reach outside the box, the draws must not, and the part
  // inside stays uniform (a quarter disc about the corner root).
  ExpectHalves(10.0, 10.0, {0.0, 0.0}, {10.0, 10.0}, InInnerDisc, /*sides=*/false);
}

// The trees' scan finds what a brute-force search under the joint metric finds: the least
// distance (a turning joint's difference the short way round, whatever turn its values are
// given in) and the first item that has it, over a count of states that is not a whole block.
TEST(JointNearest, FindsTheBruteForceNearestWithTurningJoints) {
  const std::vector<unsigned char> turns = {0, 1, 0, 0, 1, 0, 1, 0};
  JointNearest<int> nearest(turns);
  EXPECT_EQ(nearest.Nearest(std::vector<double>(8, 0.0).data()), 0) << "an empty set has no nearest item";
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> joint(-2.5, 2.5), turn(-12.0, 12.0);
  auto draw = [&] {
    std::vector<double> q(turns.size());
    for (size_t j = 0; j < q.size(); ++j) q[j] = turns[j] ? turn(rng) : joint(rng);
    return q;
  };
  auto metric = [&](const std::vector<double>& a, const std::vector<double>& b) {
    double sum = 0.0;
    for (size_t j = 0; j < a.size(); ++j) {
      const double d = turns[j] ? std::remainder(a[j] - b[j], 2.0 * M_PI) : a[j] - b[j];
      sum += d * d;
    }
    return std::sqrt(sum);
  };
  // Checked at sizes where the states are scanned only (100), where most are in the k-d tree
  // and some added since it was built, and where the tree was built several times over.
  std::vector<std::vector<double>> states;
  int found_nearer = 0;
  for (const int size : {100, 1003, 6000}) {
    while (static_cast<int>(states.size()) < size) {
      states.push_back(draw());
      nearest.Add(states.back().data(), static_cast<int>(states.size()));  // items 1..n: 0 is "none"
    }
    states.push_back(states[size / 2]);  // an equal state added later: the first one wins
    nearest.Add(states.back().data(), static_cast<int>(states.size()));
    ASSERT_EQ(nearest.size(), states.size());
    for (int k = 0; k < 300; ++k) {
      // The duplicated state, one near a stored state, and uniform ones.
      std::vector<double> q = k == 0 ? states[size / 2] : draw();
      if (k % 3 == 1) {
        q = states[rng() % states.size()];
        for (double& v : q) v += 0.01 * joint(rng);
      }
      double best = std::numeric_limits<double>::infinity();
      for (const auto& s : states) best = std::min(best, metric(q, s));
      double found = 0.0;
      const int item = nearest.Nearest(q.data(), &found);
      ASSERT_GE(item, 1);
      EXPECT_NEAR(found, best, 1e-9) << size << " " << k;
      EXPECT_NEAR(metric(q, states[item - 1]), best, 1e-9) << size << " " << k;
      if (k == 0) EXPECT_EQ(item, size / 2 + 1) << size;
      // Whether another state is nearer than a given one: the nearest's (none is) and a random
      // one's (almost always some is), as brute force says.
      for (const size_t given : {static_cast<size_t>(item - 1), static_cast<size_t>(rng() % states.size())}) {
        const double limit = metric(q, states[given]);
        bool nearer = false;
        for (size_t i = 0; i < states.size(); ++i) nearer |= i != given && metric(q, states[i]) < limit - 1e-12;
        EXPECT_EQ(nearest.AnyNearer(q.data(), limit, given), nearer) << size << " " << k << " given " << given;
        found_nearer += nearer;
      }
    }
  }
  EXPECT_GT(found_nearer, 750) << "the random states should mostly have nearer ones";
}

}  // namespace
}  // namespace clearance::planning::internal
