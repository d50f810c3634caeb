// A planner's own OMPL setup checking through the service: a sphere robot flying around a known
// wall, planned with RRTConnect through ServiceStateValidityChecker / ServiceMotionValidator.

#include "clearance/client/ompl_adapter.h"

#include <gtest/gtest.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>

#include "convert.h"
#include "service_fixture.h"

namespace clearance::testing {
namespace {

namespace ob = ompl::base;
namespace og = ompl::geometric;

constexpr float kRadius = 0.1f;

// A wall x ∈ [-0.1, 0.1], y ∈ [-2, 1], z ∈ [-2, 2]: the way from x < 0 to x > 0 is around y > 1.
const Primitive kWall = Primitive::Box({0.0f, -0.5f, 0.0f}, {0.1f, 1.5f, 2.0f});

struct SphereRobotWorld {
  ServiceFixture fixture{ServiceFixture::DefaultOptions()};
  std::shared_ptr<client::Client> client;
  std::shared_ptr<ob::RealVectorStateSpace> space = std::make_shared<ob::RealVectorStateSpace>(3);
  ob::SpaceInformationPtr si;
  std::shared_ptr<client::ServiceStateValidityChecker> checker;

  SphereRobotWorld() {
    v1::SetObstaclesRequest set;
    server::ObstacleToProto("wall", kWall, set.add_obstacles());
    v1::ObstaclesReply reply;
    EXPECT_TRUE(fixture.client().SetObstacles(set, &reply).ok());
    client = fixture.NewClient({});
    ob::RealVectorBounds bounds(3);
    bounds.setLow(-2.0);
    bounds.setHigh(2.0);
    space->setBounds(bounds);
    si = std::make_shared<ob::SpaceInformation>(space);
    // The map holds only the known wall: everything else is unknown and counts as free here.
    checker = std::make_shared<client::ServiceStateValidityChecker>(
        si, client,
        [](const ob::State* s, std::vector<float>* xyzr) {
          const auto* v = s->as<ob::RealVectorStateSpace::StateType>();
          xyzr->insert(xyzr->end(), {float(v->values[0]), float(v->values[1]), float(v->values[2]), kRadius});
        },
        client::ServiceCheckOptions{0.0f, v1::UNKNOWN_POLICY_FREE});
    si->setStateValidityChecker(checker);
    si->setMotionValidator(std::make_shared<client::ServiceMotionValidator>(si, checker));
    si->setStateValidityCheckingResolution(0.002);  // of the space's extent (6.9 m): 1.4 cm steps
    si->setup();
  }
  ob::ScopedState<ob::RealVectorStateSpace> At(double x, double y, double z) {
    ob::ScopedState<ob::RealVectorStateSpace> s(space);
    s[0] = x;
    s[1] = y;
    s[2] = z;
    return s;
  }
};

TEST(OmplAdapter, StatesAndMotionsFollowTheKnownWall) {
  SphereRobotWorld setup;
  EXPECT_TRUE(setup.checker->isValid(setup.At(-1, 0, 0).get()));
  EXPECT_FALSE(setup.checker->isValid(setup.At(0.15, 0, 0).get()));  // sphere reaches into the wall
  EXPECT_NEAR(setup.checker->clearance(setup.At(-1, 0, 0).get()), 0.9 - kRadius, 1e-4);
  auto* motion = setup.si->getMotionValidator().get();
  EXPECT_FALSE(motion->checkMotion(setup.At(-1, 0, 0).get(), setup.At(1, 0, 0).get()));
  EXPECT_TRUE(motion->checkMotion(setup.At(-1, 1.5, 0).get(), setup.At(1, 1.5, 0).get()));
  std::pair<ob::State*, double> last(setup.si->allocState(), 0.0);
  EXPECT_FALSE(motion->checkMotion(setup.At(-1, 0, 0).get(), setup.At(1, 0, 0).get(), last));
  // The last valid state lies within one checked segment before the sphere touches the wall at x = −0.2.
  const double segment = setup.si->getStateValidityCheckingResolution() * setup.space->getMaximumExtent();
  const double x = last.first->as<ob::RealVectorStateSpace::StateType>()->values[0];
  EXPECT_LE(x, -0.2);
  EXPECT_GT(x, -0.2 - segment);
  setup.si->freeState(last.first);
  EXPECT_FALSE(setup.checker->isValid(setup.At(3, 0, 0).get()));  // outside the bounds
}

TEST(OmplAdapter, RrtConnectPlansAroundTheWall) {
  SphereRobotWorld setup;
  og::SimpleSetup ss(setup.si);
  ss.setPlanner(std::make_shared<og::RRTConnect>(setup.si));
  ss.setStartAndGoalStates(setup.At(-1, 0, 0), setup.At(1, 0, 0));
  ASSERT_EQ(ss.solve(20.0), ob::PlannerStatus::EXACT_SOLUTION);
  og::PathGeometric path = ss.getSolutionPath();
  path.interpolate(2000);
  // Discrete motion checks every `step` let the sphere graze an edge by at most r − √(r² − (step/2)²).
  const double step = setup.si->getStateValidityCheckingResolution() * setup.space->getMaximumExtent();
  const double graze = kRadius - std::sqrt(kRadius * kRadius - 0.25 * step * step);
  for (size_t i = 0; i < path.getStateCount(); ++i) {
    const auto* v = path.getState(i)->as<ob::RealVectorStateSpace::StateType>();
    const Vec3f p(float(v->values[0]), float(v->values[1]), float(v->values[2]));
    ASSERT_GT(kWall.SignedDistance(p), kRadius - graze - 1e-5) << p.transpose();
  }
  EXPECT_TRUE(setup.checker->last_error().ok());
}

}  // namespace
}  // namespace clearance::testing
