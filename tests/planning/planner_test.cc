// OMPL planning through the RobotChecker: the free sphere and the Panda find paths around a wall,
// and every returned path is collision-free against the exact geometry under dense interpolation.

#include "clearance/planning/planner.h"

#include <gtest/gtest.h>

#include <fstream>
#include <limits>
#include <sstream>
#include <tuple>

#include "clearance/planning/pipeline.h"
#include "support/analytic_world.h"
#include "support/scene_sphere_checker.h"
#include "support/test_support.h"

namespace clearance::planning {
namespace {

using testing::SceneSphereChecker;

TEST(Plan, FreeSphereGoesAroundAWallWithEveryPlanner) {
  Scene scene;
  scene.Add(Primitive::Box({0.0f, -0.3f, 0.0f}, {0.1f, 1.3f, 2.0f}));  // open only for y > 1
  auto drone = RobotModel::FreeSphere(0.1, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  CheckerConfig config;
  config.motion_resolution = 0.01;
  auto checker = *RobotChecker::Create(drone, nullptr, std::make_shared<SceneSphereChecker>(scene), config);
  for (const char* planner : PlannerNames()) {
    PlanRequest request;
    request.start = {-1.0, 0.0, 0.0};
    request.goal = {1.0, 0.0, 0.0};
    request.planner = planner;
    request.time_limit_s = 2.0;
    const PlanResult r = Plan(checker, request);
    ASSERT_TRUE(r.ok()) << planner << ": " << PlanCodeName(r.code) << " " << r.message;
    ASSERT_GE(r.waypoints.size(), 3u) << planner;  // it cannot go straight
    EXPECT_EQ(r.waypoints.front(), request.start);
    EXPECT_EQ(r.waypoints.back(), request.goal);
    // Discrete checks every 1 cm (∞-norm: up to √3 cm apart) can let a 0.1 m sphere graze an edge
    // between two checked states by at most r − √(r² − (δ/2)²).
    const double delta = config.motion_resolution * std::sqrt(3.0);
    const double graze = 0.1 - std::sqrt(0.01 - 0.25 * delta * delta);
    EXPECT_GT(MinClearanceAlongPath(*checker, r.waypoints, 1e-4), -graze) << planner;
    EXPECT_GE(r.path_length, 2.0 * std::hypot(1.0, 1.0) - 1e-6) << planner;  // around the wall's edge
    ASSERT_EQ(r.times_s.size(), r.waypoints.size());
    EXPECT_GT(r.times_s.back(), 0.0);
    EXPECT_GT(r.state_checks, 0u);
  }
  // The range bounds the search's edges (unsimplified: simplification joins them). By default it
  // is the step along which the sphere moves at most kDefaultEdgeTravelM: 0.5 / √3 over x, y, z.
  EXPECT_NEAR(DefaultRange(*checker), kDefaultEdgeTravelM / std::sqrt(3.0), 1e-12);
  for (const double requested : {0.0, 0.2, 0.5}) {
    const double range = requested > 0.0 ? requested : DefaultRange(*checker);
    PlanRequest ranged;
    ranged.start = {-1.0, 0.0, 0.0};
    ranged.goal = {1.0, 0.0, 0.0};
    ranged.range = requested;
    ranged.simplify = false;
    const PlanResult p = Plan(checker, ranged);
    ASSERT_TRUE(p.ok()) << p.message;
    EXPECT_DOUBLE_EQ(p.range, range);
    for (size_t i = 1; i < p.waypoints.size(); ++i) {
      EXPECT_LE(PathLength({p.waypoints[i - 1], p.waypoints[i]}), range + 1e-9) << "range " << range << " edge " << i;
    }
  }
  // Certified edges give a path too.
  PlanRequest certified;
  certified.start = {-1.0, 0.0, 0.0};
  certified.goal = {1.0, 0.0, 0.0};
  certified.certified_motions = true;
  const PlanResult c = Plan(checker, certified);
  ASSERT_TRUE(c.ok()) << c.message;
  // The returned path was re-checked discretely, but every edge the search kept was certified:
  // simplification only shortcuts through certified-checked motions too.
  EXPECT_GT(MinClearanceAlongPath(*checker, c.waypoints, 1e-4), 0.0);
}

// A seeded request gives the same path every time; another seed, another path; planners whose
// randomness a seed cannot reach refuse one.
TEST(Plan, TheSameSeedGivesTheSamePath) {
  Scene scene;
  scene.Add(Primitive::Box({0.0f, 0.0f, 0.0f}, {0.1f, 1.0f, 1.0f}));  // around it by any of four sides
  auto drone = RobotModel::FreeSphere(0.1, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  CheckerConfig config;
  config.motion_resolution = 0.01;
  auto checker = *RobotChecker::Create(drone, nullptr, std::make_shared<SceneSphereChecker>(scene), config);
  for (const char* planner : {"RRTConnect", "RRTConnectOMPL", "RRTstar", "LazyPRM"}) {
    PlanRequest request;
    request.start = {-1.0, 0.0, 0.0};
    request.goal = {1.0, 0.0, 0.0};
    request.planner = planner;
    request.time_limit_s = 5.0;
    request.simplify = std::string(planner) != "RRTstar";  // RRTstar refines until its clock runs out
    if (std::string(planner) == "RRTstar") request.time_limit_s = 0.2;
    std::vector<std::vector<std::vector<double>>> paths;
    for (const uint64_t seed : {7u, 7u, 8u, 9u}) {
      request.seed = seed;
      const PlanResult r = Plan(checker, request);
      ASSERT_TRUE(r.ok()) << planner << " seed " << seed << ": " << r.message;
      paths.push_back(r.waypoints);
    }
    if (std::string(planner) == "RRTstar") {
      // Its search runs for the whole budget, so the clock decides how far: only its first
      // waypoints (the tree's first expansions) are the same.
      EXPECT_EQ(paths[0].front(), paths[1].front());
      continue;
    }
    EXPECT_EQ(paths[0], paths[1]) << planner << ": seed 7 twice gave two paths";
    EXPECT_TRUE(paths[2] != paths[0] || paths[3] != paths[0]) << planner << ": seeds 8 and 9 gave seed 7's path";
  }
  PlanRequest refused;
  refused.start = {-1.0, 0.0, 0.0};
  refused.goal = {1.0, 0.0, 0.0};
  refused.seed = 3;
  for (const char* planner : {"PRM", "BITstar", "KPIECE1"}) {
    refused.planner = planner;
    const Status s = refused.Validate(*drone);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << planner;
    EXPECT_NE(s.message().find("seed"), std::string::npos) << s.message();
  }
}

// Our RRTConnect's sampling domain shrinks around nodes whose steps fail; a tree in a pocket must
// still get out. A 0.1 m sphere starts inside a hollow cube (inner half-size 0.5 m) whose only
// opening is a 0.3 m square hole in its +x wall, and its goal lies outside behind the -x wall:
// a path leaves through the hole, collision-free, its unsimplified edges no longer than the range.
TEST(Plan, RRTConnectLeavesAPocketThroughItsOnlyHole) {
  Scene scene;
  const float in = 0.5f, wall = 0.05f, hole = 0.15f;
  const float mid = in + wall;  // a wall's centre plane
  scene.Add(Primitive::Box({-mid, 0.0f, 0.0f}, {wall, mid + wall, mid + wall}));
  scene.Add(Primitive::Box({0.0f, mid, 0.0f}, {mid + wall, wall, mid + wall}));
  scene.Add(Primitive::Box({0.0f, -mid, 0.0f}, {mid + wall, wall, mid + wall}));
  scene.Add(Primitive::Box({0.0f, 0.0f, mid}, {mid + wall, mid + wall, wall}));
  scene.Add(Primitive::Box({0.0f, 0.0f, -mid}, {mid + wall, mid + wall, wall}));
  // The +x wall: four slabs around the hole |y|, |z| < hole.
  const float side = 0.5f * (mid + wall - hole), at = hole + side;
  scene.Add(Primitive::Box({mid, at, 0.0f}, {wall, side, mid + wall}));
  scene.Add(Primitive::Box({mid, -at, 0.0f}, {wall, side, mid + wall}));
  scene.Add(Primitive::Box({mid, 0.0f, at}, {wall, hole, side}));
  scene.Add(Primitive::Box({mid, 0.0f, -at}, {wall, hole, side}));
  auto drone = RobotModel::FreeSphere(0.1, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  auto checker = *RobotChecker::Create(drone, nullptr, std::make_shared<SceneSphereChecker>(scene), CheckerConfig{});
  ASSERT_FALSE(checker->CheckState(std::vector<double>{mid, 0.3, 0.0}.data(), checker->NewScratch().get()).valid());
  for (const uint64_t seed : {1u, 2u, 3u}) {
    PlanRequest request;
    request.start = {0.0, 0.2, -0.1};
    request.goal = {-1.2, 0.0, 0.3};
    request.certified_motions = true;
    request.simplify = false;
    request.time_limit_s = 10.0;
    request.seed = seed;
    const PlanResult r = Plan(checker, request);
    ASSERT_TRUE(r.ok()) << "seed " << seed << ": " << PlanCodeName(r.code) << " " << r.message;
    EXPECT_EQ(r.waypoints.front(), request.start);
    EXPECT_EQ(r.waypoints.back(), request.goal);
    EXPECT_GT(MinClearanceAlongPath(*checker, r.waypoints, 1e-4), 0.0) << "seed " << seed;
    bool through_hole = false;
    for (size_t i = 1; i < r.waypoints.size(); ++i) {
      EXPECT_LE(PathLength({r.waypoints[i - 1], r.waypoints[i]}), r.range + 1e-9) << "seed " << seed;
      through_hole |= r.waypoints[i][0] > mid + wall + 0.1;  // was outside the +x wall
    }
    EXPECT_TRUE(through_hole) << "seed " << seed << ": no way out but the hole";
  }
}

// The path walk behind CheckTrajectory's and Plan's min_clearance_m stops at the caller's deadline
// with its status; without one it reads every state.
TEST(MinClearanceAlongPath, StopsAtTheDeadline) {
  Scene scene;
  scene.Add(Primitive::Sphere({0.0f, 0.0f, 0.0f}, 0.5f));
  auto drone = RobotModel::FreeSphere(0.1, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  auto checker = *RobotChecker::Create(drone, nullptr, std::make_shared<SceneSphereChecker>(scene), CheckerConfig{});
  const std::vector<std::vector<double>> path = {{-1.5, 1.0, 0.0}, {1.5, 1.0, 0.0}};
  const Expected<float> late = MinClearanceAlongPath(*checker, path, 1e-7, Deadline::In(0.01), "the walk");
  ASSERT_FALSE(late.has_value());  // 3e7 states: seconds of work
  EXPECT_EQ(late.error().code(), StatusCode::kDeadlineExceeded);
  EXPECT_NE(late.error().message().find("the walk"), std::string::npos) << late.error().message();
  const Expected<float> whole = MinClearanceAlongPath(*checker, path, 1e-3, Deadline::In(60.0), "the walk");
  ASSERT_TRUE(whole.has_value()) << whole.error().ToString();
  EXPECT_FLOAT_EQ(*whole, MinClearanceAlongPath(*checker, path, 1e-3));
  EXPECT_NEAR(*whole, 0.4f, 1e-3f);  // at x = 0: 1 m from the centre, 0.5 + 0.1 of radii
}

TEST(Plan, RefusesBadQueriesWithMoveItCodes) {
  Scene scene;
  scene.Add(Primitive::Sphere({0.0f, 0.0f, 0.0f}, 0.5f));
  auto drone = RobotModel::FreeSphere(0.1, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  auto checker = *RobotChecker::Create(drone, nullptr, std::make_shared<SceneSphereChecker>(scene), CheckerConfig{});
  PlanRequest r;
  r.start = {0.0, 0.0, 0.0};
  r.goal = {1.5, 0.0, 0.0};
  EXPECT_EQ(Plan(checker, r).code, PlanCode::kStartStateInCollision);
  r.start = {1.5, 0.0, 0.0};
  r.goal = {0.2, 0.0, 0.0};
  EXPECT_EQ(Plan(checker, r).code, PlanCode::kGoalInCollision);
  r.goal = {3.0, 0.0, 0.0};
  PlanResult outside = Plan(checker, r);
  EXPECT_EQ(outside.code, PlanCode::kInvalidRobotState);
  EXPECT_NE(outside.message.find("goal"), std::string::npos) << outside.message;
  r.goal = {1.5, 1.0};
  EXPECT_EQ(Plan(checker, r).code, PlanCode::kInvalidRobotState);
  r.goal = {NAN, 0, 0};
  EXPECT_EQ(Plan(checker, r).code, PlanCode::kInvalidRobotState);
  r.goal = {-1.5, 0.0, 0.0};
  r.range = -1.0;
  PlanResult bad_range = Plan(checker, r);
  EXPECT_EQ(bad_range.code, PlanCode::kPlanningFailed);
  EXPECT_NE(bad_range.message.find("range"), std::string::npos) << bad_range.message;
  r.range = 0.0;
  r.planner = "Dijkstra";
  PlanResult unknown = Plan(checker, r);
  EXPECT_EQ(unknown.code, PlanCode::kPlanningFailed);
  EXPECT_NE(unknown.message.find("Dijkstra"), std::string::npos);
}

// An escape answers to the plan's budget: one that runs out while leaving the start is TIMED_OUT,
// not a refused start. (Its steps were unbounded: a many-sphere robot's could run seconds past a
// short budget; the rpc fuzz target found a Plan with a 26 ms budget still running after 11 s.)
TEST(Plan, AnEscapeStopsWhenTheBudgetRunsOut) {
  auto drone = RobotModel::FreeSphere(0.1, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  const testing::AnalyticWorld world(drone, {Primitive::Box({0.0f, 0.0f, 0.0f}, {0.1f, 1.0f, 1.0f})}, 0.05f);
  PlanRequest r;
  r.start = {-0.22, 0.0, 0.0};  // within the margin: the start must be left by an escape
  r.goal = {-0.5, 0.5, 0.3};
  r.certified_motions = true;
  for (const char* id : {"RRTConnect", "RRTConnect+chomp", "chomp"}) {  // every stage that leaves
    r.time_limit_s = 1e-9;
    const PlanResult p = PlanPipeline(world.checker, world.field, *ParsePlannerId(id), r, OptimizerConfig{}).plan;
    EXPECT_EQ(p.code, PlanCode::kTimedOut) << id << ": " << PlanCodeName(p.code) << " " << p.message;
    EXPECT_NE(p.message.find("leaving the start"), std::string::npos) << id << ": " << p.message;
    r.time_limit_s = 1.0;  // with time for it, the same request is planned
    const PlanResult planned = PlanPipeline(world.checker, world.field, *ParsePlannerId(id), r, OptimizerConfig{}).plan;
    EXPECT_TRUE(planned.ok()) << id << ": " << PlanCodeName(planned.code) << " " << planned.message;
  }
}

// A drone whose start and goal sit within the margin of a wall's face (the goal 1 cm inside it):
// refused when the request turns escapes off; by default every stage returns a path
// from the very start to the very goal whose spheres never come closer to the wall than the
// endpoints are, and whose searched part keeps the margin.
TEST(Plan, EscapesEndpointsWithinTheMarginUnlessTurnedOff) {
  auto drone = RobotModel::FreeSphere(0.1, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  const testing::AnalyticWorld world(drone, {Primitive::Box({0.0f, 0.0f, 0.0f}, {0.1f, 1.0f, 1.0f})}, 0.05f);
  PlanRequest r;
  r.start = {-0.22, 0.0, 0.0};  // clearance 2 cm
  r.goal = {-0.19, 0.5, 0.3};   // 1 cm inside
  r.certified_motions = true;
  r.escape_endpoints = false;
  EXPECT_EQ(Plan(world.checker, r).code, PlanCode::kStartStateInCollision);
  r.escape_endpoints = true;  // the default
  EXPECT_TRUE(PlanRequest{}.escape_endpoints);
  r.escape.max_depth_m = 0.005f;
  const PlanResult deep = Plan(world.checker, r);
  EXPECT_EQ(deep.code, PlanCode::kGoalInCollision);
  EXPECT_NE(deep.message.find("inside an obstacle"), std::string::npos) << deep.message;
  r.escape.max_depth_m = 0.02f;
  const float least_end = -0.01f;
  for (const char* id : {"RRTConnect", "RRTConnect+chomp", "chomp"}) {
    const PipelineResult out = PlanPipeline(world.checker, world.field, *ParsePlannerId(id), r, OptimizerConfig{});
    const PlanResult& p = out.plan;
    ASSERT_TRUE(p.ok()) << id << ": " << PlanCodeName(p.code) << " " << p.message;
    EXPECT_EQ(p.waypoints.front(), r.start) << id;
    EXPECT_EQ(p.waypoints.back(), r.goal) << id;
    ASSERT_GE(p.start_escape, 1u) << id;
    ASSERT_GE(p.goal_escape, 1u) << id;
    ASSERT_EQ(p.times_s.size(), p.waypoints.size()) << id;
    EXPECT_GT(MinClearanceAlongPath(*world.checker, p.waypoints, 1e-4), least_end - 0.5 * r.escape.step_m) << id;
    // The searched part, between the escapes' ends, is valid and keeps the margin (up to what
    // discrete re-checks every 5 mm can graze, far less than a centimetre).
    const std::vector<std::vector<double>> searched(p.waypoints.begin() + p.start_escape,
                                                    p.waypoints.end() - p.goal_escape);
    auto scratch = world.checker->NewScratch();
    EXPECT_TRUE(world.checker->IsValid(searched.front().data(), scratch.get())) << id;
    EXPECT_TRUE(world.checker->IsValid(searched.back().data(), scratch.get())) << id;
    EXPECT_GT(MinClearanceAlongPath(*world.checker, searched, 1e-4), 0.04) << id;
  }
}

// A wall across the drone's whole space with a full-height slot of half-width g at y = 0: in it
// the drone (r 0.1) clears the wall by g − 0.1 at most. With a preferred margin of 5 cm over a
// 1 cm one, a 20 cm slot is passed clearing 5 cm (the preferred margin); a 13 cm one (3 cm at
// best) only once the search falls back to the 1 cm margin, on the trees it grew under the 5 cm
// one. Endpoints within the preferred margin skip it; bad values are refused naming the field.
TEST(Plan, PrefersTheLargerMarginWhereTheSceneLeavesRoomForIt) {
  auto drone = RobotModel::FreeSphere(0.1, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  auto slot = [&](float g) {
    return testing::AnalyticWorld(drone,
                                  {Primitive::Box({0.0f, -g - 1.2f, 0.0f}, {0.1f, 1.2f, 2.2f}),
                                   Primitive::Box({0.0f, g + 1.2f, 0.0f}, {0.1f, 1.2f, 2.2f})},
                                  0.01f);
  };
  PlanRequest r;
  r.start = {-1.0, 0.5, 0.0};
  r.goal = {1.0, -0.5, 0.0};
  r.certified_motions = true;
  r.time_limit_s = 1.0;
  r.preferred_margin_m = 0.05;
  const testing::AnalyticWorld wide = slot(0.2f), narrow = slot(0.13f);
  for (const char* id : {"RRTConnect", "RRTConnect+chomp"}) {
    const PipelineResult out = PlanPipeline(wide.checker, wide.field, *ParsePlannerId(id), r, OptimizerConfig{});
    ASSERT_TRUE(out.plan.ok()) << id << ": " << out.plan.message;
    EXPECT_FLOAT_EQ(out.plan.margin_m, 0.05f) << id;
    EXPECT_GT(MinClearanceAlongPath(*wide.checker, out.plan.waypoints, 1e-4), 0.049) << id;
  }
  const PlanResult fallback = Plan(narrow.checker, r);
  ASSERT_TRUE(fallback.ok()) << PlanCodeName(fallback.code) << " " << fallback.message;
  EXPECT_FLOAT_EQ(fallback.margin_m, 0.01f);
  const float through = MinClearanceAlongPath(*narrow.checker, fallback.waypoints, 1e-4);
  EXPECT_GT(through, 0.0099f);
  EXPECT_LT(through, 0.0301f);
  EXPECT_GT(fallback.preferred_search_ms, 0.0);  // the preferred margin's share ran first
  // Without the preferred margin the same query answers at once with the 1 cm one.
  PlanRequest plain = r;
  plain.preferred_margin_m = 0.0;
  const PlanResult one = Plan(narrow.checker, plain);
  ASSERT_TRUE(one.ok()) << one.message;
  EXPECT_FLOAT_EQ(one.margin_m, 0.01f);
  EXPECT_EQ(one.preferred_search_ms, 0.0);
  // A start 3 cm from the wall cannot meet 5 cm: without escapes the search runs under 1 cm from
  // the start; by default the start is escaped to where it clears 5 cm, and the search keeps 5 cm.
  PlanRequest close = r;
  close.start = {-0.23, 0.5, 0.0};
  close.escape_endpoints = false;
  const PlanResult near = Plan(wide.checker, close);
  ASSERT_TRUE(near.ok()) << near.message;
  EXPECT_FLOAT_EQ(near.margin_m, 0.01f);
  EXPECT_EQ(near.preferred_search_ms, 0.0);
  EXPECT_EQ(near.start_escape, 0u);
  close.escape_endpoints = true;
  const PlanResult left = Plan(wide.checker, close);
  ASSERT_TRUE(left.ok()) << left.message;
  EXPECT_FLOAT_EQ(left.margin_m, 0.05f);
  EXPECT_GE(left.start_escape, 1u);
  EXPECT_EQ(left.waypoints.front(), close.start);
  // The escape never comes closer to the wall than the start (3 cm), the searched part keeps 5 cm.
  EXPECT_GT(MinClearanceAlongPath(*wide.checker, left.waypoints, 1e-4), 0.03f - 0.001f);
  const std::vector<std::vector<double>> searched(left.waypoints.begin() + left.start_escape, left.waypoints.end());
  EXPECT_GT(MinClearanceAlongPath(*wide.checker, searched, 1e-4), 0.049f);
  for (const auto& [margin, fraction, field] :
       {std::tuple{double(NAN), 0.5, "preferred_margin_m"}, std::tuple{-0.01, 0.5, "preferred_margin_m"},
        std::tuple{0.05, 1.0, "preferred_fraction"}, std::tuple{0.05, 0.0, "preferred_fraction"}}) {
    PlanRequest bad = r;
    bad.preferred_margin_m = margin;
    bad.preferred_fraction = fraction;
    const PlanResult b = Plan(wide.checker, bad);
    EXPECT_EQ(b.code, PlanCode::kPlanningFailed) << field;
    EXPECT_NE(b.message.find(field), std::string::npos) << b.message;
  }
}

// Nothing perceived but a small unobserved pocket at the origin, under "unknown is occupied": its
// observed surroundings are all clear, so certification lets a motion straight through it (it
// bounds observed obstacles only), and shortcutting pulls the path onto that line. The final
// discrete check refuses the segment, and a detour searched with discrete motions replaces it.
class UnobservedPocket final : public SphereChecker {
 public:
  SphereCheck Check(const Sphere& s, float margin_m, UnknownPolicy unknown) const override {
    SphereCheck c;
    if (s.head<3>().norm() < 0.05f) {
      c.clearance_m = std::numeric_limits<float>::infinity();
      c.free = unknown == UnknownPolicy::kFree;
      return c;
    }
    c.state = Observation::kObserved;
    c.clearance_m = 1.0f;  // no obstacle within a metre
    c.free = c.clearance_m > margin_m;
    return c;
  }
  SphereCheckerCapabilities capabilities() const override { return {true, false, false}; }
};

TEST(Plan, DetoursACertifiedSegmentThatCrossesAnUnobservedPocket) {
  auto drone = RobotModel::FreeSphere(0.02, Eigen::Vector3d(-1, -1, -1), Eigen::Vector3d(1, 1, 1));
  auto checker = *RobotChecker::Create(drone, nullptr, std::make_shared<UnobservedPocket>(), CheckerConfig{});
  auto scratch = checker->NewScratch();
  const double a[3] = {-0.5, 0.0, 0.0}, b[3] = {0.5, 0.0, 0.0};
  ASSERT_TRUE(checker->CheckMotionCertified(a, b, scratch.get()).valid);  // what the detour is for
  ASSERT_FALSE(checker->CheckMotionDiscrete(a, b, scratch.get()).valid);
  PlanRequest r;
  r.start = {a[0], a[1], a[2]};
  r.goal = {b[0], b[1], b[2]};
  r.certified_motions = true;
  int detoured = 0;
  for (int run = 0; run < 5; ++run) {
    const PlanResult p = Plan(checker, r);
    ASSERT_TRUE(p.ok()) << PlanCodeName(p.code) << " " << p.message;
    detoured += p.detoured_segments > 0;
    for (size_t i = 1; i < p.waypoints.size(); ++i) {
      EXPECT_TRUE(checker->CheckMotionDiscrete(p.waypoints[i - 1].data(), p.waypoints[i].data(), scratch.get()).valid)
          << "run " << run << " segment " << i - 1;
    }
  }
  EXPECT_GT(detoured, 0);
  // Discrete motions in the search: nothing to detour.
  r.certified_motions = false;
  const PlanResult discrete = Plan(checker, r);
  ASSERT_TRUE(discrete.ok()) << discrete.message;
  EXPECT_EQ(discrete.detoured_segments, 0u);
}

// A carriage sliding along y (prismatic) carries an arm on a continuous yaw joint and a revolute
// pitch joint; a wall stands in front of the carriage's rail at x ∈ [0.25, 0.35], |y| < 0.3. From
// yaw 3.0 to yaw −3.0 (0.28 rad apart through ±π, 6.0 rad apart the other way) the carriage
// crosses the rail: the arm must turn the short way round and stay clear of the wall.
constexpr const char* kSliderArm = R"(<?xml version="1.0"?>
<robot name="slider_arm">
  <link name="rail"/>
  <link name="carriage"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="turret"/>
  <link name="arm">
    <collision><origin xyz="0.15 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
    <collision><origin xyz="0.3 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
    <collision><origin xyz="0.45 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="slide" type="prismatic"><parent link="rail"/><child link="carriage"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="0.5"/></joint>
  <joint name="yaw" type="continuous"><parent link="carriage"/><child link="turret"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit effort="1" velocity="1"/></joint>
  <joint name="pitch" type="revolute"><parent link="turret"/><child link="arm"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>)";

TEST(Plan, ContinuousAndPrismaticJointsTurnTheShortWayAroundAWall) {
  auto robot = RobotModel::FromUrdf(kSliderArm);
  ASSERT_TRUE(robot.has_value()) << robot.error().ToString();
  ASSERT_EQ((*robot)->joints()[1].type, JointType::kContinuous);
  const testing::AnalyticWorld world(*robot, {Primitive::Box({0.3f, 0.0f, 0.1f}, {0.05f, 0.3f, 0.5f})}, 0.0f,
                                     SelfCollision::AllPairs(**robot));
  const auto& checker = world.checker;
  EXPECT_TRUE(
      checker->CheckState(std::vector<double>{0.0, 3.0 + 2.0 * M_PI, 0.0}.data(), checker->NewScratch().get()).valid())
      << "a continuous joint takes any angle";
  for (const char* pipeline : {"RRTConnect", "RRTConnect+chomp"}) {
    SCOPED_TRACE(pipeline);
    PlanRequest request;
    request.start = {-0.7, 3.0, 0.0};
    request.goal = {0.7, -3.0, 0.0};
    request.time_limit_s = 5.0;
    const PipelineResult result =
        PlanPipeline(checker, world.field, *ParsePlannerId(pipeline), request, OptimizerConfig{});
    const PlanResult& r = result.plan;
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_EQ(r.waypoints.front(), request.start);
    // The goal's angle, reached the short way: −3.0 + 2π.
    EXPECT_NEAR(r.waypoints.back()[1], -3.0 + 2.0 * M_PI, 1e-9);
    EXPECT_NEAR(r.waypoints.back()[0], 0.7, 1e-9);
    double turned = 0.0;
    for (size_t i = 1; i < r.waypoints.size(); ++i) {
      const double step = r.waypoints[i][1] - r.waypoints[i - 1][1];
      EXPECT_LE(std::abs(step), M_PI) << "waypoint " << i;
      turned += std::abs(step);
    }
    EXPECT_LT(turned, 1.5) << "the yaw went the long way round";
    EXPECT_GT(MinClearanceAlongPath(*checker, r.waypoints, 1e-3), 0.0f);
  }
}

TEST(Plan, PandaReachesAroundAWall) {
  CLEARANCE_REQUIRE_SHARED("robots/franka_panda/vamp/panda_spherized.urdf");
  const std::string dir = testing::SharedDir() + "/robots/franka_panda/vamp/";
  auto panda = *RobotModel::FromUrdfFile(dir + "panda_spherized.urdf");
  std::ifstream in(dir + "panda.srdf");
  std::stringstream srdf;
  srdf << in.rdbuf();
  auto self = SelfCollision::FromSrdf(*panda, *SrdfModel::Parse(*panda, srdf.str()));
  Scene scene;
  scene.Add(Primitive::Box({0.45f, 0.0f, 0.35f}, {0.02f, 0.15f, 0.35f}));  // a thin wall in front
  scene.Add(Primitive::Box({0.0f, 0.0f, -0.1f}, {1.0f, 1.0f, 0.04f}));     // the table under the base
  auto checker = *RobotChecker::Create(panda, self, std::make_shared<SceneSphereChecker>(scene), CheckerConfig{});
  PlanRequest r;
  r.start = {-0.9, 0.3, 0.0, -1.8, 0.0, 2.1, 0.785};  // hand left of the wall
  r.goal = {0.9, 0.3, 0.0, -1.8, 0.0, 2.1, 0.785};    // hand right of it
  r.time_limit_s = 5.0;
  r.certified_motions = true;  // so that the exact geometry can be asserted collision-free
  const PlanResult result = Plan(checker, r);
  ASSERT_TRUE(result.ok()) << PlanCodeName(result.code) << " " << result.message;
  EXPECT_GT(MinClearanceAlongPath(*checker, result.waypoints, 2e-3), 0.0);
}

}  // namespace
}  // namespace clearance::planning
