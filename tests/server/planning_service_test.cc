// The PlanningService over gRPC: robots from URDF text and the built-in free sphere, state /
// motion / trajectory checks against exact geometry, Plan with OMPL, chomp and both, Optimize,
// the occupancy checker on the same scans, and every bad input with the field it names.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "convert.h"
#include "support/test_support.h"
#include "service_fixture.h"

namespace clearance::testing {
namespace {

constexpr double kRadius = 0.1;
// A wall x ∈ [-0.1, 0.1], y ∈ [-2, 1], z ∈ [-2, 2]: from x < 0 to x > 0 one goes around y > 1.
const Primitive kWall = Primitive::Box({0.0f, -0.5f, 0.0f}, {0.1f, 1.5f, 2.0f});

// Two revolute joints about z; one sphere per link.
constexpr const char* kArmUrdf = R"(<?xml version="1.0"?>
<robot name="arm2">
  <link name="base"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="l1"><collision><origin xyz="0.25 0 0"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="l2"><collision><origin xyz="0.25 0 0"/><geometry><sphere radius="0.04"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="1" velocity="2"/></joint>
</robot>)";

// The same arm with boxes instead of spheres (spheres are fitted).
constexpr const char* kBoxArmUrdf = R"(<?xml version="1.0"?>
<robot name="boxarm">
  <link name="base"/>
  <link name="l1"><collision><origin xyz="0.25 0 0"/><geometry><box size="0.5 0.1 0.1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="2"/></joint>
</robot>)";

v1::CheckOptions FreeUnknown() {
  v1::CheckOptions o;
  o.set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
  return o;
}

class PlanningServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    v1::SetObstaclesRequest set;
    server::ObstacleToProto("wall", kWall, set.add_obstacles());
    v1::ObstaclesReply obstacles;
    ASSERT_TRUE(client().SetObstacles(set, &obstacles).ok());
    v1::LoadRobotRequest load;
    load.set_robot_id("drone");
    load.mutable_free_sphere()->set_radius_m(kRadius);
    server::Vec3ToProto(Vec3f(-2, -2, -2), load.mutable_free_sphere()->mutable_lower_m());
    server::Vec3ToProto(Vec3f(2, 2, 2), load.mutable_free_sphere()->mutable_upper_m());
    v1::LoadRobotReply reply;
    grpc::Status s = client().LoadRobot(load, &reply);
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(reply.robot_id(), "drone");
    ASSERT_EQ(reply.joints_size(), 3);
    EXPECT_EQ(reply.joints(0).type(), "prismatic");
    EXPECT_EQ(reply.sphere_count(), 1u);
  }
  client::Client& client() { return fixture_.client(); }

  v1::CheckStatesReply Check(const std::vector<double>& states, const v1::CheckOptions& options) {
    v1::CheckStatesRequest r;
    r.set_robot_id("drone");
    *r.mutable_states_f64() = client::PackDoubles(states);
    *r.mutable_options() = options;
    v1::CheckStatesReply reply;
    grpc::Status s = client().CheckStates(r, &reply);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return reply;
  }

  // The drone from start to goal with `planner`, 5 s, unknown space free.
  static v1::MotionPlanRequest DroneRequest(const std::string& planner, const std::vector<double>& start,
                                            const std::vector<double>& goal) {
    v1::MotionPlanRequest r;
    r.set_robot_id("drone");
    for (double v : start) r.mutable_start_state()->add_position(v);
    for (double v : goal) r.mutable_goal_state()->add_position(v);
    r.set_planner_id(planner);
    r.set_allowed_planning_time_s(5.0);
    *r.mutable_options() = FreeUnknown();
    return r;
  }
  v1::MotionPlanResponse PlanDrone(const std::string& planner, std::vector<double> start, std::vector<double> goal) {
    const v1::MotionPlanRequest r = DroneRequest(planner, start, goal);
    v1::MotionPlanResponse response;
    grpc::Status s = client().Plan(r, &response);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return response;
  }

  ServiceFixture fixture_{ServiceFixture::DefaultOptions()};
};

// The smallest clearance of the drone's sphere to the wall along the trajectory, sampled every mm.
double ExactClearanceAlong(const v1::RobotTrajectory& t) {
  const std::vector<double> q = client::UnpackDoubles(t.positions_f64());
  double worst = 1e9;
  for (size_t i = 1; i < t.num_waypoints(); ++i) {
    const Eigen::Vector3d a(q[3 * i - 3], q[3 * i - 2], q[3 * i - 1]), b(q[3 * i], q[3 * i + 1], q[3 * i + 2]);
    const int steps = std::max(1, static_cast<int>((b - a).norm() / 0.001));
    for (int k = 0; k <= steps; ++k) {
      const Eigen::Vector3d p = a + (b - a) * (static_cast<double>(k) / steps);
      worst = std::min(worst, static_cast<double>(kWall.SignedDistance(p.cast<float>())) - kRadius);
    }
  }
  return worst;
}

TEST_F(PlanningServiceTest, CheckStatesMatchesTheExactWall) {
  // Free, touching, inside, out of bounds.
  const std::vector<double> states = {-1.0, 0.0, 0.0, -0.15, 0.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.5, 1.5, 0.2};
  const v1::CheckStatesReply reply = Check(states, FreeUnknown());
  ASSERT_EQ(reply.verdicts_size(), 5);
  EXPECT_EQ(reply.verdicts(0), v1::STATE_VERDICT_VALID);
  EXPECT_EQ(reply.verdicts(1), v1::STATE_VERDICT_ENVIRONMENT);  // 5 cm from the wall, radius 10 cm
  EXPECT_EQ(reply.verdicts(2), v1::STATE_VERDICT_ENVIRONMENT);
  EXPECT_EQ(reply.verdicts(3), v1::STATE_VERDICT_OUT_OF_BOUNDS);
  EXPECT_EQ(reply.verdicts(4), v1::STATE_VERDICT_VALID);
  EXPECT_EQ(reply.valid_count(), 2u);
  EXPECT_EQ(reply.valid(), std::string("\x01\x00\x00\x00\x01", 5));
  const std::vector<float> clearance = client::UnpackFloats(reply.min_clearances_f32());
  ASSERT_EQ(clearance.size(), 5u);
  for (int i : {0, 1, 2, 4}) {
    const Vec3f p(states[3 * i], states[3 * i + 1], states[3 * i + 2]);
    EXPECT_NEAR(clearance[i], kWall.SignedDistance(p) - kRadius, 1e-4) << "state " << i;
  }
  // Under the default policy (unknown = occupied) the map, which holds only the known wall, is
  // nowhere free.
  EXPECT_EQ(Check(states, v1::CheckOptions()).valid_count(), 0u);
  // The state at x = -1 has 0.8 m of clearance: a margin above that makes it invalid.
  v1::CheckOptions margin = FreeUnknown();
  margin.set_margin_m(0.85);
  EXPECT_EQ(Check(states, margin).verdicts(0), v1::STATE_VERDICT_ENVIRONMENT);
}

TEST_F(PlanningServiceTest, MotionsAndTrajectories) {
  v1::CheckMotionsRequest m;
  m.set_robot_id("drone");
  *m.mutable_options() = FreeUnknown();
  *m.mutable_from_states_f64() = client::PackDoubles(std::vector<double>{-1, 0, 0, -1, 1.5, 0});
  *m.mutable_to_states_f64() = client::PackDoubles(std::vector<double>{1, 0, 0, 1, 1.5, 0});
  m.mutable_options()->set_margin_m(0.0);  // touching, not half a voxel before (the default)
  for (v1::MotionCheck kind : {v1::MOTION_CHECK_CERTIFIED, v1::MOTION_CHECK_DISCRETE}) {
    m.mutable_options()->set_motion_check(kind);
    v1::CheckMotionsReply reply;
    ASSERT_TRUE(client().CheckMotions(m, &reply).ok());
    EXPECT_EQ(reply.valid(), std::string("\x00\x01", 2)) << kind;
    const std::vector<double> f = client::UnpackDoubles(reply.last_valid_fraction_f64());
    ASSERT_EQ(f.size(), 2u);
    // Through the wall: the sphere touches it at x = -0.2, 40 % of the way. Discrete checks
    // report the last sampled state before it; certified checks the end of the certified prefix
    // (a lower bound: bisection stops at the first midpoint in collision).
    EXPECT_LE(f[0], 0.4 + 1e-9);
    if (kind == v1::MOTION_CHECK_DISCRETE) {
      EXPECT_GT(f[0], 0.39);
    }
    EXPECT_DOUBLE_EQ(f[1], 1.0);
  }

  v1::CheckTrajectoryRequest t;
  t.set_robot_id("drone");
  *t.mutable_options() = FreeUnknown();
  *t.mutable_waypoints_f64() = client::PackDoubles(std::vector<double>{-1, 0, 0, -1, 1.5, 0, 1, 1.5, 0, 1, 0, 0});
  v1::CheckTrajectoryReply reply;
  ASSERT_TRUE(client().CheckTrajectory(t, &reply).ok());
  EXPECT_TRUE(reply.valid());
  EXPECT_EQ(reply.first_invalid_index(), -1);
  EXPECT_NEAR(reply.min_clearance_m(), 0.5 - kRadius, 0.011);  // passing y = 1.5, 0.5 m above the wall's end
  *t.mutable_waypoints_f64() = client::PackDoubles(std::vector<double>{-1, 1.5, 0, -1, 0, 0, 1, 0, 0, 1, 1.5, 0});
  ASSERT_TRUE(client().CheckTrajectory(t, &reply).ok());
  EXPECT_FALSE(reply.valid());
  EXPECT_EQ(reply.first_invalid_index(), 2);
  EXPECT_EQ(reply.first_invalid_verdict(), v1::STATE_VERDICT_ENVIRONMENT);
  EXPECT_LT(reply.min_clearance_m(), -kRadius + 1e-3);  // the centre crosses the wall
}

TEST_F(PlanningServiceTest, PlansAroundTheWallWithEveryPipeline) {
  for (const std::string planner : {"RRTConnect", "RRTConnect+chomp", "PRM"}) {
    const v1::MotionPlanResponse r = PlanDrone(planner, {-1, 0, 0}, {1, 0, 0});
    ASSERT_EQ(r.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << planner << ": " << r.message();
    EXPECT_EQ(r.error_code_name(), "SUCCESS");
    EXPECT_EQ(r.planner_id(), planner);
    const v1::RobotTrajectory& t = r.trajectory();
    ASSERT_GE(t.num_waypoints(), 2u);
    const std::vector<double> q = client::UnpackDoubles(t.positions_f64());
    ASSERT_EQ(q.size(), 3u * t.num_waypoints());
    EXPECT_EQ(std::vector<double>(q.begin(), q.begin() + 3), (std::vector<double>{-1, 0, 0}));
    EXPECT_EQ(std::vector<double>(q.end() - 3, q.end()), (std::vector<double>{1, 0, 0}));
    EXPECT_GT(ExactClearanceAlong(t), 0.0) << planner;
    EXPECT_NEAR(r.min_clearance_m(), ExactClearanceAlong(t), 0.02) << planner;
    const std::vector<double> times = client::UnpackDoubles(t.times_from_start_s_f64());
    ASSERT_EQ(times.size(), t.num_waypoints());
    for (size_t i = 1; i < times.size(); ++i) EXPECT_GT(times[i], times[i - 1]);
    EXPECT_GT(r.path_length(), 2.0);  // the wall is in the way of the 2 m straight line
    EXPECT_GT(r.state_checks(), 0u);
    EXPECT_GT(r.planning_time_s(), 0.0);
    ASSERT_GE(r.stages_size(), 1);
    EXPECT_EQ(r.stages(0).stage(), "plan");
    if (planner == "RRTConnect+chomp") {
      EXPECT_GT(r.optimize().iterations(), 0u);
      EXPECT_LE(r.optimize().cost_after(), r.optimize().cost_before());
    }
  }
  // chomp alone from the straight line, where the line is free: it stays collision-free.
  const v1::MotionPlanResponse line = PlanDrone("chomp", {-1, 1.5, 0}, {1, 1.5, 0});
  ASSERT_EQ(line.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << line.message();
  EXPECT_TRUE(line.optimize().used());
  EXPECT_GT(ExactClearanceAlong(line.trajectory()), 0.0);
}

TEST_F(PlanningServiceTest, TheSameSeedGivesTheSameTrajectory) {
  std::vector<std::string> trajectories;
  for (const uint64_t seed : {11u, 11u, 12u, 13u}) {
    v1::MotionPlanRequest r = DroneRequest("RRTConnect+chomp", {-1, 0, 0}, {1, 0, 0});
    r.set_seed(seed);
    v1::MotionPlanResponse response;
    ASSERT_TRUE(client().Plan(r, &response).ok());
    ASSERT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << response.message();
    trajectories.push_back(response.trajectory().positions_f64());
  }
  EXPECT_EQ(trajectories[0], trajectories[1]) << "seed 11 twice gave two trajectories";
  EXPECT_TRUE(trajectories[2] != trajectories[0] || trajectories[3] != trajectories[0]);
  v1::MotionPlanRequest prm = DroneRequest("PRM", {-1, 0, 0}, {1, 0, 0});
  prm.set_seed(5);
  v1::MotionPlanResponse response;
  const grpc::Status s = client().Plan(prm, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("seed"), std::string::npos) << s.error_message();
}

TEST_F(PlanningServiceTest, MoveItCodesForStatesInCollision) {
  v1::MotionPlanResponse r = PlanDrone("RRTConnect", {0, 0, 0}, {1, 0, 0});
  EXPECT_EQ(r.error_code(), v1::PLAN_ERROR_CODE_START_STATE_IN_COLLISION);
  EXPECT_EQ(r.error_code_name(), "START_STATE_IN_COLLISION");
  EXPECT_EQ(r.trajectory().num_waypoints(), 0u);
  r = PlanDrone("RRTConnect+chomp", {1, 0, 0}, {0, 0.5, 0});
  EXPECT_EQ(r.error_code(), v1::PLAN_ERROR_CODE_GOAL_IN_COLLISION);
  r = PlanDrone("chomp", {0, 0, 0}, {1, 0, 0});
  EXPECT_EQ(r.error_code(), v1::PLAN_ERROR_CODE_START_STATE_IN_COLLISION);
}

// A start 1 cm inside the wall's face (by the map, which holds the exact wall) is refused when
// escape_endpoints is false, and by default left: the trajectory starts at it and never comes
// closer to the wall.
TEST_F(PlanningServiceTest, EscapesAStartInsideTheWallUnlessTurnedOff) {
  v1::MotionPlanRequest r = DroneRequest("RRTConnect+chomp", {-0.19, 0.0, 0.0}, {1.0, 0.0, 0.0});
  v1::MotionPlanResponse response;
  r.set_escape_endpoints(false);
  ASSERT_TRUE(client().Plan(r, &response).ok());
  EXPECT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_START_STATE_IN_COLLISION);
  r.clear_escape_endpoints();  // absent: on
  r.set_escape_max_depth_m(0.005);
  ASSERT_TRUE(client().Plan(r, &response).ok());
  EXPECT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_START_STATE_IN_COLLISION);
  EXPECT_NE(response.message().find("inside an obstacle"), std::string::npos) << response.message();
  r.clear_escape_max_depth_m();  // 2 cm
  ASSERT_TRUE(client().Plan(r, &response).ok());
  ASSERT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << response.message();
  EXPECT_GE(response.start_escape_waypoints(), 1u);
  EXPECT_EQ(response.goal_escape_waypoints(), 0u);
  const std::vector<double> q = client::UnpackDoubles(response.trajectory().positions_f64());
  EXPECT_EQ(std::vector<double>(q.begin(), q.begin() + 3), (std::vector<double>{-0.19, 0, 0}));
  EXPECT_GT(ExactClearanceAlong(response.trajectory()), -0.01 - 0.001);
  r.set_escape_max_depth_m(-1);
  const grpc::Status bad = client().Plan(r, &response);
  EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(bad.error_message().find("escape_max_depth_m"), std::string::npos) << bad.error_message();
}

// preferred_margin_m: around the wall, where there is room, the trajectory clears 5 cm, and the
// reply says which margin it keeps.
TEST_F(PlanningServiceTest, PlansWithThePreferredMarginWhereThereIsRoom) {
  v1::MotionPlanRequest r = DroneRequest("RRTConnect+chomp", {-1.0, 0.0, 0.0}, {1.0, 0.0, 0.0});
  r.set_allowed_planning_time_s(2.0);
  r.set_preferred_margin_m(0.05);
  v1::MotionPlanResponse response;
  ASSERT_TRUE(client().Plan(r, &response).ok());
  ASSERT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << response.message();
  EXPECT_NEAR(response.margin_m(), 0.05, 1e-6);
  EXPECT_GT(ExactClearanceAlong(response.trajectory()), 0.05 - 0.002);
  // Without a preferred margin the path keeps the request's margin: unset, the daemon's default
  // (half a voxel); asked for, the one asked.
  r.set_preferred_margin_m(0.0);
  ASSERT_FALSE(r.options().has_margin_m());
  ASSERT_TRUE(client().Plan(r, &response).ok());
  ASSERT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << response.message();
  EXPECT_NEAR(response.margin_m(), 0.5 * fixture_.core().config().voxel_size_m, 1e-6);
  EXPECT_GT(ExactClearanceAlong(response.trajectory()), 0.5 * fixture_.core().config().voxel_size_m - 0.002);
  r.mutable_options()->set_margin_m(0.0);
  ASSERT_TRUE(client().Plan(r, &response).ok());
  ASSERT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << response.message();
  EXPECT_NEAR(response.margin_m(), 0.0, 1e-6);
}

TEST_F(PlanningServiceTest, OptimizePushesAStraightLineOutOfAnObstacle) {
  // A ball on the straight line from (-1, 1.5, 0) to (1, 1.5, 0).
  v1::SetObstaclesRequest set;
  server::ObstacleToProto("ball", Primitive::Sphere({0.0f, 1.5f, 0.0f}, 0.15f), set.add_obstacles());
  v1::ObstaclesReply obstacles;
  ASSERT_TRUE(client().SetObstacles(set, &obstacles).ok());
  v1::OptimizeRequest o;
  o.set_robot_id("drone");
  *o.mutable_seed_f64() = client::PackDoubles(std::vector<double>{-1, 1.5, 0.01, 1, 1.5, 0.01});
  *o.mutable_options() = FreeUnknown();
  o.mutable_optimizer()->set_waypoints(24);
  o.mutable_optimizer()->set_time_limit_s(5.0);
  o.mutable_optimizer()->set_max_iterations(2000);
  v1::OptimizeReply reply;
  grpc::Status s = client().Optimize(o, &reply);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(reply.trajectory().num_waypoints(), 24u);
  EXPECT_LT(reply.stats().cost_after(), reply.stats().cost_before());
  EXPECT_LT(reply.stats().obstacle_cost_after(), reply.stats().obstacle_cost_before());
  EXPECT_TRUE(reply.valid());
  EXPECT_GT(reply.min_clearance_m(), 0.0f);
  // Every waypoint is clear of the ball by the exact geometry.
  const std::vector<double> q = client::UnpackDoubles(reply.trajectory().positions_f64());
  for (size_t i = 0; i < 24; ++i) {
    const Eigen::Vector3d p(q[3 * i], q[3 * i + 1], q[3 * i + 2]);
    EXPECT_GT((p - Eigen::Vector3d(0, 1.5, 0)).norm() - 0.15 - kRadius, 0.0) << "waypoint " << i;
  }
}

TEST_F(PlanningServiceTest, UrdfRobotsTheirSpheresAndSelfCollision) {
  v1::LoadRobotRequest load;
  load.set_urdf_xml(kArmUrdf);
  v1::LoadRobotReply reply;
  ASSERT_TRUE(client().LoadRobot(load, &reply).ok());
  EXPECT_EQ(reply.robot_id(), "arm2");
  ASSERT_EQ(reply.joints_size(), 2);
  EXPECT_EQ(reply.joints(1).name(), "j2");
  EXPECT_DOUBLE_EQ(reply.joints(1).lower(), -2.5);
  EXPECT_DOUBLE_EQ(reply.joints(1).max_velocity(), 2.0);
  EXPECT_EQ(reply.sphere_count(), 3u);
  ASSERT_EQ(reply.warnings_size(), 1);  // no SRDF
  EXPECT_NE(reply.warnings(0).find("SRDF"), std::string::npos);
  EXPECT_FALSE(reply.unchanged());
  // The same request again finds the robot loaded: the same answer, nothing reloaded. Another
  // description under that id is loaded afresh.
  v1::LoadRobotReply again;
  ASSERT_TRUE(client().LoadRobot(load, &again).ok());
  EXPECT_TRUE(again.unchanged());
  again.set_unchanged(false);
  EXPECT_EQ(again.SerializeAsString(), reply.SerializeAsString());
  v1::LoadRobotRequest other = load;
  other.set_fit_spheres_per_shape(4);
  v1::LoadRobotReply reloaded;
  ASSERT_TRUE(client().LoadRobot(other, &reloaded).ok());
  EXPECT_FALSE(reloaded.unchanged());
  EXPECT_EQ(reloaded.robot_id(), "arm2");
  ASSERT_TRUE(client().LoadRobot(load, &reply).ok());  // the first description again, for what follows
  EXPECT_FALSE(reply.unchanged());

  // Spheres at hand-computed positions: (π/2, 0) and (π/2, π/2).
  v1::GetRobotSpheresRequest g;
  g.set_robot_id("arm2");
  const double h = std::numbers::pi / 2;
  *g.mutable_states_f64() = client::PackDoubles(std::vector<double>{h, 0, h, h});
  v1::GetRobotSpheresReply spheres;
  ASSERT_TRUE(client().GetRobotSpheres(g, &spheres).ok());
  ASSERT_EQ(spheres.sphere_count(), 3u);
  EXPECT_EQ(spheres.sphere_links(2), "l2");
  const std::vector<float> s = client::UnpackFloats(spheres.spheres_xyzr_f32());
  ASSERT_EQ(s.size(), 24u);
  const float expected[24] = {0, 0, 0, 0.05f, 0, 0.25f, 0.1f, 0.05f, 0,      0.75f, 0.1f, 0.04f,
                              0, 0, 0, 0.05f, 0, 0.25f, 0.1f, 0.05f, -0.25f, 0.5f,  0.1f, 0.04f};
  for (int i = 0; i < 24; ++i) EXPECT_NEAR(s[i], expected[i], 1e-6) << i;

  // With a big sphere on l2, folding j2 to its limit brings it onto the base's sphere: with an
  // SRDF that disables only adjacent links, that is a self-collision (the wall is removed first:
  // the base stands in it).
  v1::ObstaclesReply removed;
  ASSERT_TRUE(client().RemoveObstacles({"wall"}, &removed).ok());
  v1::LoadRobotRequest with_srdf = load;
  with_srdf.set_robot_id("arm2_srdf");
  with_srdf.set_sphere_yaml(
      "collision_spheres:\n  base:\n    - center: [0, 0, 0.1]\n      radius: 0.05\n"
      "  l1:\n    - center: [0.25, 0, 0]\n      radius: 0.05\n  l2:\n    - center: [0.45, 0, 0]\n      radius: 0.3\n");
  // The SRDF of a fuller description: its pair naming a link this URDF lacks is warned of, then ignored.
  with_srdf.set_srdf_xml(R"(<robot name="arm2"><disable_collisions link1="base" link2="l1" reason="Adjacent"/>)"
                         R"(<disable_collisions link1="base" link2="camera_link" reason="Never"/></robot>)");
  ASSERT_TRUE(client().LoadRobot(with_srdf, &reply).ok());
  ASSERT_EQ(reply.warnings_size(), 1);
  EXPECT_NE(reply.warnings(0).find("'camera_link'"), std::string::npos) << reply.warnings(0);
  EXPECT_EQ(reply.self_collision_pairs(), 1u);  // base–l2 (l1 is adjacent to both)
  v1::CheckStatesRequest c;
  c.set_robot_id("arm2_srdf");
  *c.mutable_options() = FreeUnknown();
  // j2 = 2.5: l2's sphere centre is 0.303 m from the base's, closer than 0.05 + 0.3.
  *c.mutable_states_f64() = client::PackDoubles(std::vector<double>{0, 0, 0, 2.5});
  v1::CheckStatesReply states;
  ASSERT_TRUE(client().CheckStates(c, &states).ok());
  ASSERT_EQ(states.verdicts_size(), 2);
  EXPECT_EQ(states.verdicts(0), v1::STATE_VERDICT_VALID);
  EXPECT_EQ(states.verdicts(1), v1::STATE_VERDICT_SELF_COLLISION);

  // Box shapes: spheres fitted, and a warning says so.
  v1::LoadRobotRequest boxes;
  boxes.set_urdf_xml(kBoxArmUrdf);
  ASSERT_TRUE(client().LoadRobot(boxes, &reply).ok());
  EXPECT_GT(reply.sphere_count(), 1u);
  ASSERT_GE(reply.warnings_size(), 1);
  EXPECT_NE(reply.warnings(0).find("fitted"), std::string::npos);
}

// Every bad input gets INVALID_ARGUMENT (or the code named) with the offending field in the
// message, and the daemon keeps answering.
TEST_F(PlanningServiceTest, BadInputsNameTheirField) {
  struct Case {
    std::string name;
    std::function<grpc::Status()> call;
    grpc::StatusCode code;
    std::string mentions;
  };
  auto load = [&](std::function<void(v1::LoadRobotRequest*)> edit) {
    return [this, edit] {
      v1::LoadRobotRequest r;
      r.set_urdf_xml(kArmUrdf);
      edit(&r);
      v1::LoadRobotReply reply;
      return client().LoadRobot(r, &reply);
    };
  };
  auto plan = [&](std::function<void(v1::MotionPlanRequest*)> edit) {
    return [this, edit] {
      v1::MotionPlanRequest r;
      r.set_robot_id("drone");
      for (double v : {-1.0, 0.0, 0.0}) r.mutable_start_state()->add_position(v);
      for (double v : {1.0, 0.0, 0.0}) r.mutable_goal_state()->add_position(v);
      *r.mutable_options() = FreeUnknown();
      edit(&r);
      v1::MotionPlanResponse response;
      return client().Plan(r, &response);
    };
  };
  auto check = [&](std::function<void(v1::CheckStatesRequest*)> edit) {
    return [this, edit] {
      v1::CheckStatesRequest r;
      r.set_robot_id("drone");
      *r.mutable_states_f64() = client::PackDoubles(std::vector<double>{0.5, 0.5, 0.5});
      edit(&r);
      v1::CheckStatesReply reply;
      return client().CheckStates(r, &reply);
    };
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const auto kInvalid = grpc::StatusCode::INVALID_ARGUMENT;
  const std::vector<Case> cases = {
      {"malformed URDF", load([](auto* r) { r->set_urdf_xml("<robot name='x'><link name="); }), kInvalid, "urdf_xml"},
      {"empty URDF", load([](auto* r) { r->clear_urdf_xml(); }), kInvalid, "urdf_xml"},
      {"sphere YAML with an unknown link", load([](auto* r) {
         r->set_sphere_yaml("collision_spheres:\n  nolink:\n    - center: [0, 0, 0]\n      radius: 0.1\n");
       }),
       kInvalid, "nolink"},
      {"negative radius", load([](auto* r) {
         r->set_sphere_yaml("collision_spheres:\n  l1:\n    - center: [0, 0, 0]\n      radius: -0.1\n");
       }),
       kInvalid, "l1"},
      {"malformed SRDF",
       load([](auto* r) { r->set_srdf_xml("<robot name='arm2'><disable_collisions link1='base'/></robot>"); }),
       kInvalid, "srdf_xml: SRDF line 1: disable_collisions needs link1 and link2"},
      {"bad robot id", load([](auto* r) { r->set_robot_id("a b"); }), kInvalid, "robot_id"},
      {"free sphere with no radius", load([](auto* r) {
         r->clear_urdf_xml();
         r->mutable_free_sphere();
       }),
       kInvalid, "free_sphere.radius_m"},
      {"unknown robot id", check([](auto* r) { r->set_robot_id("nobody"); }), kInvalid, "robot_id 'nobody'"},
      {"wrong joint count", check([](auto* r) {
         *r->mutable_states_f64() = client::PackDoubles(std::vector<double>{1, 2});
       }),
       kInvalid, "states_f64"},
      {"NaN joint", check([nan](auto* r) {
         *r->mutable_states_f64() = client::PackDoubles(std::vector<double>{0, nan, 0});
       }),
       kInvalid, "states_f64: state 0, joint y"},
      {"no states", check([](auto* r) { r->clear_states_f64(); }), kInvalid, "states_f64 is empty"},
      {"negative margin", check([](auto* r) { r->mutable_options()->set_margin_m(-1); }), kInvalid, "options.margin_m"},
      {"unknown checker", check([](auto* r) { r->mutable_options()->set_checker(static_cast<v1::Checker>(9)); }),
       kInvalid, "options.checker"},
      {"occupancy map off", check([](auto* r) { r->mutable_options()->set_checker(v1::CHECKER_OCCUPANCY); }),
       grpc::StatusCode::FAILED_PRECONDITION, "occupancy_enabled"},
      {"map version not reached", check([](auto* r) { r->mutable_options()->set_min_map_version(1u << 30); }),
       grpc::StatusCode::FAILED_PRECONDITION, "min_map_version"},
      {"goal outside the limits", plan([](auto* r) { r->mutable_goal_state()->set_position(0, 2.5); }), kInvalid,
       "goal_state.position[0] (joint x) = 2.5 is outside its limits [-2, 2]"},
      {"NaN start", plan([nan](auto* r) { r->mutable_start_state()->set_position(2, nan); }), kInvalid,
       "start_state.position[2]"},
      {"wrong goal joint count", plan([](auto* r) { r->mutable_goal_state()->add_position(0); }), kInvalid,
       "goal_state"},
      {"unknown joint name", plan([](auto* r) {
         for (const char* n : {"x", "y", "w"}) r->mutable_goal_state()->add_name(n);
       }),
       kInvalid, "goal_state.name[2] 'w'"},
      {"unknown planner", plan([](auto* r) { r->set_planner_id("RRTsharp"); }), kInvalid, "planner_id 'RRTsharp'"},
      {"negative budget", plan([](auto* r) { r->set_allowed_planning_time_s(-1); }), kInvalid,
       "allowed_planning_time_s"},
      {"budget above the cap", plan([](auto* r) { r->set_allowed_planning_time_s(1e6); }), kInvalid,
       "service.max_planning_time_s"},
      {"velocity scale", plan([](auto* r) { r->set_max_velocity_scaling_factor(2); }), kInvalid,
       "max_velocity_scaling_factor"},
      {"negative planner range", plan([](auto* r) { r->set_planner_range(-0.5); }), kInvalid, "planner_range"},
      {"negative preferred margin", plan([](auto* r) { r->set_preferred_margin_m(-0.01); }), kInvalid,
       "preferred_margin_m"},
      {"preferred fraction of 1", plan([](auto* r) {
         r->set_preferred_margin_m(0.05);
         r->set_preferred_fraction(1.0);
       }),
       kInvalid, "preferred_fraction"},
      {"preferred margin without a search", plan([](auto* r) {
         r->set_planner_id("chomp");
         r->set_preferred_margin_m(0.05);
       }),
       kInvalid, "preferred_margin_m applies to an OMPL search"},
      {"bad optimizer algorithm", plan([](auto* r) { r->mutable_optimizer()->set_algorithm("LN_COBYLA"); }), kInvalid,
       "optimizer.algorithm"},
  };
  for (const Case& c : cases) {
    const grpc::Status s = c.call();
    EXPECT_EQ(s.error_code(), c.code) << c.name << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(c.mentions), std::string::npos) << c.name << ": " << s.error_message();
  }
  // Still serving, and the robots are intact.
  v1::MapInfo info;
  EXPECT_TRUE(client().GetMapInfo(&info).ok());
  EXPECT_EQ(Check({-1, 0, 0}, FreeUnknown()).valid_count(), 1u);
}

// The occupancy checker: the daemon's OctoMap of the same scans, against the ESDF and against
// the exact scene.
// A lift (prismatic, z) under an arm of two joints (revolute, then continuous): the SRDF's "arm"
// chain plans the arm with the lift held; "whole" plans all three.
constexpr const char* kLiftArmUrdf = R"(<?xml version="1.0"?>
<robot name="liftarm">
  <link name="base"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="carriage"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="l1"><collision><origin xyz="0.25 0 0"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="l2"><collision><origin xyz="0.25 0 0"/><geometry><sphere radius="0.04"/></geometry></collision></link>
  <joint name="lift" type="prismatic"><parent link="base"/><child link="carriage"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="0.6" effort="1" velocity="0.5"/></joint>
  <joint name="j1" type="revolute"><parent link="carriage"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="2"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/><limit effort="1" velocity="2"/></joint>
</robot>)";
constexpr const char* kLiftArmSrdf = R"(<robot name="liftarm">
  <group name="arm"><chain base_link="carriage" tip_link="l2"/></group>
  <group name="whole"><joint name="lift"/><group name="arm"/></group>
  <disable_collisions link1="base" link2="l1" reason="Never"/>
  <disable_collisions link1="camera" link2="base" reason="Never"/>
</robot>)";

TEST_F(PlanningServiceTest, PlansAndChecksAGroupWithTheOtherJointsHeld) {
  v1::ObstaclesReply removed;
  ASSERT_TRUE(client().RemoveObstacles({"wall"}, &removed).ok());
  // A shelf board at z ∈ [0.55, 0.65] beyond x = 0.6: l2's sphere (at x ≈ 0.75 with the arm
  // stretched along x) hits it only with the lift raised to 0.5.
  v1::SetObstaclesRequest set;
  server::ObstacleToProto("board", Primitive::Box({0.9f, 0.0f, 0.6f}, {0.3f, 0.3f, 0.05f}), set.add_obstacles());
  v1::ObstaclesReply obstacles;
  ASSERT_TRUE(client().SetObstacles(set, &obstacles).ok());
  v1::LoadRobotRequest load;
  load.set_urdf_xml(kLiftArmUrdf);
  load.set_srdf_xml(kLiftArmSrdf);
  v1::LoadRobotReply robot;
  ASSERT_TRUE(client().LoadRobot(load, &robot).ok());
  ASSERT_EQ(robot.warnings_size(), 1);
  EXPECT_NE(robot.warnings(0).find("'camera'"), std::string::npos) << robot.warnings(0);
  ASSERT_EQ(robot.groups_size(), 2);
  EXPECT_EQ(robot.groups(0).name(), "arm");
  ASSERT_EQ(robot.groups(0).joint_names_size(), 2);
  EXPECT_EQ(robot.groups(0).joint_names(0), "j1");
  EXPECT_EQ(robot.groups(0).tip_links(0), "l2");
  EXPECT_EQ(robot.groups(1).joint_names_size(), 3);
  EXPECT_EQ(robot.default_group(), "arm");

  // The arm's states (j1, j2) with the lift held low, then raised.
  auto check = [&](double lift) {
    v1::CheckStatesRequest r;
    r.set_robot_id("liftarm");
    r.set_group_name("arm");
    for (double v : {lift, 0.0, 0.0}) r.mutable_held_state()->add_position(v);
    *r.mutable_states_f64() = client::PackDoubles(std::vector<double>{0.0, 0.0, 3.0, 0.0});
    *r.mutable_options() = FreeUnknown();
    v1::CheckStatesReply reply;
    grpc::Status s = client().CheckStates(r, &reply);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return reply;
  };
  const v1::CheckStatesReply low = check(0.0), high = check(0.5);
  ASSERT_EQ(low.verdicts_size(), 2);
  EXPECT_EQ(low.verdicts(0), v1::STATE_VERDICT_VALID);
  EXPECT_EQ(high.verdicts(0), v1::STATE_VERDICT_ENVIRONMENT);  // raised into the board
  EXPECT_EQ(high.verdicts(1), v1::STATE_VERDICT_VALID);        // turned away from it

  // Plan the arm from pointing away (j1 = 3) to pointing under the board, the lift at 0.2: the
  // goal names the group's joints only; the trajectory holds them.
  v1::MotionPlanRequest plan;
  plan.set_robot_id("liftarm");
  plan.set_group_name("arm");
  for (double v : {0.2, 3.0, 0.0}) plan.mutable_start_state()->add_position(v);
  plan.mutable_goal_state()->add_name("j2");
  plan.mutable_goal_state()->add_position(0.5);
  plan.mutable_goal_state()->add_name("j1");
  plan.mutable_goal_state()->add_position(0.0);
  *plan.mutable_options() = FreeUnknown();
  v1::MotionPlanResponse response;
  grpc::Status s = client().Plan(plan, &response);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << response.message();
  ASSERT_EQ(response.trajectory().joint_names_size(), 2);
  EXPECT_EQ(response.trajectory().joint_names(0), "j1");
  const std::vector<double> q = client::UnpackDoubles(response.trajectory().positions_f64());
  EXPECT_NEAR(q[q.size() - 2], 0.0, 1e-9);
  EXPECT_NEAR(q.back(), 0.5, 1e-9);
  // No group named: the default ("arm") plans, and a whole goal that moves the lift is refused.
  plan.clear_group_name();
  plan.clear_goal_state();
  for (double v : {0.4, 0.0, 0.5}) plan.mutable_goal_state()->add_position(v);
  s = client().Plan(plan, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("moves joint lift"), std::string::npos) << s.error_message();
  plan.set_group_name("whole");  // the lift planned too: below the board (0.4 + 0.1 < 0.55)
  ASSERT_TRUE(client().Plan(plan, &response).ok());
  EXPECT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << response.message();
  EXPECT_EQ(response.trajectory().joint_names_size(), 3);
  plan.set_group_name("hand");
  s = client().Plan(plan, &response);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("no planning group 'hand' (it has arm, whole)"), std::string::npos)
      << s.error_message();
}

// Robots of the field with their SRDFs through the daemon: they load with warnings naming what
// their URDFs lack, report their groups, and plan their MotionBenchMaker group (an empty map,
// unknown space free) between two states of one of their problems.
TEST_F(PlanningServiceTest, FetchAndBaxterLoadAndPlanTheirGroups) {
  CLEARANCE_REQUIRE_SHARED("robots/baxter/baxter.srdf");
  v1::ObstaclesReply removed;
  ASSERT_TRUE(client().RemoveObstacles({"wall"}, &removed).ok());
  struct Case {
    std::string robot, group, missing;
    std::vector<std::string> names;
    std::vector<double> start, goal;
  };
  const Case cases[] = {
      {"fetch",
       "arm_with_torso",
       "bellows_link2",
       {"torso_lift_joint", "shoulder_pan_joint", "shoulder_lift_joint", "upperarm_roll_joint", "elbow_flex_joint",
        "forearm_roll_joint", "wrist_flex_joint", "wrist_roll_joint"},
       {0.1, 1.32, 1.4, -0.2, 1.72, 0, 1.66, 0},
       {0.0007148, 0.7743693, -0.0265182, -1.6685615, -1.2090335, -0.0581463, 0.5950336, 1.7162472}},
      {"baxter",
       "both_arms",
       "collision_head_link",
       {"left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2", "right_s0", "right_s1", "right_e0",
        "right_e1", "right_w0", "right_w1", "right_w2"},
       {-0.00345146, 0.0118884, 0.00421845, 1.39861, 0.0145728, 0.238918, 0.00076699, 0.00115049, 0.0145728, 0.00230097,
        1.41586, -0.00115049, 0.253107, -0.18868},
       {-1.242800, -0.201538, 0.501588, 1.296966, 2.757759, 0.933143, 2.851867, 1.201137, -0.741296, -0.769196,
        1.541444, 2.938384, 0.731699, -2.454471}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.robot);
    const std::string dir = SharedDir() + "/robots/" + c.robot + "/";
    v1::LoadRobotRequest load;
    *load.mutable_urdf_xml() = testing::ReadFile(dir + c.robot + "_spherized.urdf");
    *load.mutable_srdf_xml() = testing::ReadFile(dir + c.robot + ".srdf");
    v1::LoadRobotReply robot;
    grpc::Status s = client().LoadRobot(load, &robot);
    ASSERT_TRUE(s.ok()) << s.error_message();
    bool named = false;
    for (const std::string& w : robot.warnings()) named |= w.find("'" + c.missing + "'") != std::string::npos;
    EXPECT_TRUE(named);
    bool has_group = false;
    for (const v1::PlanningGroupInfo& g : robot.groups()) has_group |= g.name() == c.group;
    EXPECT_TRUE(has_group);
    v1::MotionPlanRequest plan;
    plan.set_robot_id(robot.robot_id());
    plan.set_group_name(c.group);
    for (size_t i = 0; i < c.names.size(); ++i) {
      plan.mutable_start_state()->add_name(c.names[i]);
      plan.mutable_start_state()->add_position(c.start[i]);
      plan.mutable_goal_state()->add_name(c.names[i]);
      plan.mutable_goal_state()->add_position(c.goal[i]);
    }
    plan.set_allowed_planning_time_s(5.0);
    *plan.mutable_options() = FreeUnknown();
    v1::MotionPlanResponse response;
    s = client().Plan(plan, &response);
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << response.message();
    EXPECT_EQ(response.trajectory().joint_names_size(), static_cast<int>(c.names.size()));
  }
}

TEST(PlanningServiceOccupancy, BothCheckersAgreeWithTheSceneAwayFromSurfaces) {
  constexpr float kDroneRadius = 0.3f;
  ServiceFixture::Options options = ServiceFixture::DefaultOptions();
  // Both maps under UNKNOWN_POLICY_FREE: the ESDF without frontier sites, which bound unknown
  // space whatever the policy (the default; see EsdfConfig::frontier_sites).
  options.map.esdf.frontier_sites = false;
  options.map.occupancy_enabled = true;
  ServiceFixture fixture(options);
  for (int i = 0; i < 8; ++i) {
    v1::IntegrateReply reply;
    ASSERT_TRUE(fixture.client().IntegrateDepth(DepthRequest(i, 8, true), &reply).ok());
  }
  v1::LoadRobotRequest load;
  load.set_robot_id("drone");
  load.mutable_free_sphere()->set_radius_m(kDroneRadius);
  server::Vec3ToProto(Vec3f(-2.4f, -2.4f, -2.4f), load.mutable_free_sphere()->mutable_lower_m());
  server::Vec3ToProto(Vec3f(2.4f, 2.4f, 2.4f), load.mutable_free_sphere()->mutable_upper_m());
  v1::LoadRobotReply loaded;
  ASSERT_TRUE(fixture.client().LoadRobot(load, &loaded).ok());

  // States on a grid through the room's middle.
  std::vector<double> states;
  for (double x = -1.2; x <= 1.2; x += 0.1) {
    for (double y = -1.2; y <= 1.2; y += 0.1) states.insert(states.end(), {x, y, 0.05});
  }
  const size_t count = states.size() / 3;
  v1::CheckStatesRequest r;
  r.set_robot_id("drone");
  *r.mutable_states_f64() = client::PackDoubles(states);
  r.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);  // both maps leave the objects' insides unknown
  v1::CheckStatesReply esdf, occupancy;
  ASSERT_TRUE(fixture.client().CheckStates(r, &esdf).ok());
  r.mutable_options()->set_checker(v1::CHECKER_OCCUPANCY);
  grpc::Status s = fixture.client().CheckStates(r, &occupancy);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(occupancy.map_version(), esdf.map_version());
  const Scene scene = ServiceScene();
  std::vector<float> centres(states.begin(), states.end());
  client::DistanceResult observed;
  ASSERT_TRUE(fixture.client().QueryDistance(centres, &observed, false).ok());
  size_t agree = 0, decided = 0;
  for (size_t i = 0; i < count; ++i) {
    const Vec3f p(states[3 * i], states[3 * i + 1], states[3 * i + 2]);
    const float centre = scene.SignedDistance(p);
    agree += esdf.valid()[i] == occupancy.valid()[i];
    if (!observed.observed[i]) continue;  // unobserved centres carry no distance in the ESDF
    // Where the answer is clear by more than a voxel plus the TSDF's blur, both must give it:
    // free well away from surfaces; in collision where the sphere, centred in observed free
    // space, overlaps a surface deeply. (Objects' insides are unobserved: free under this policy.)
    bool expect_free;
    if (centre - kDroneRadius > 0.2f) {
      expect_free = true;
    } else if (centre > 0.05f && centre - kDroneRadius < -0.15f) {
      expect_free = false;
    } else {
      continue;
    }
    ++decided;
    EXPECT_EQ(esdf.valid()[i] != 0, expect_free) << "esdf at " << p.transpose();
    EXPECT_EQ(occupancy.valid()[i] != 0, expect_free) << "occupancy at " << p.transpose();
  }
  EXPECT_GT(decided, count / 3);
  EXPECT_GT(static_cast<double>(agree) / count, 0.85);
  // Certified motions are the ESDF's only; discrete motions work on both.
  v1::CheckMotionsRequest m;
  m.set_robot_id("drone");
  *m.mutable_options() = r.options();
  m.mutable_options()->set_motion_check(v1::MOTION_CHECK_DISCRETE);
  *m.mutable_from_states_f64() = client::PackDoubles(std::vector<double>{-1.2, -1.2, 0.05});
  *m.mutable_to_states_f64() = client::PackDoubles(std::vector<double>{1.2, 1.2, 0.05});  // through the ball
  v1::CheckMotionsReply motions;
  ASSERT_TRUE(fixture.client().CheckMotions(m, &motions).ok());
  EXPECT_EQ(motions.valid(), std::string("\x00", 1));
  m.mutable_options()->set_motion_check(v1::MOTION_CHECK_CERTIFIED);
  grpc::Status certified = fixture.client().CheckMotions(m, &motions);
  EXPECT_EQ(certified.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(certified.error_message().find("options.motion_check"), std::string::npos) << certified.error_message();
  v1::MotionPlanRequest p;
  p.set_robot_id("drone");
  p.set_planner_id("RRTConnect+chomp");
  for (double v : {-1.2, -1.2, 0.05}) p.mutable_start_state()->add_position(v);
  for (double v : {1.2, 1.2, 0.05}) p.mutable_goal_state()->add_position(v);
  *p.mutable_options() = r.options();
  v1::MotionPlanResponse response;
  grpc::Status chomp = fixture.client().Plan(p, &response);
  EXPECT_EQ(chomp.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(chomp.error_message().find("planner_id"), std::string::npos) << chomp.error_message();
  // RRTConnect plans on the occupancy map (discrete motions), around the ball.
  p.set_planner_id("RRTConnect");
  p.set_allowed_planning_time_s(5);
  ASSERT_TRUE(fixture.client().Plan(p, &response).ok());
  EXPECT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << response.message();
  // A plan on the ESDF, then the same checks again: the same verdicts and clearances, to the bit
  // (every call reads the snapshot's compact copy of the ESDF).
  p.mutable_options()->set_checker(v1::CHECKER_ESDF);
  ASSERT_TRUE(fixture.client().Plan(p, &response).ok());
  EXPECT_EQ(response.error_code(), v1::PLAN_ERROR_CODE_SUCCESS) << response.message();
  r.mutable_options()->set_checker(v1::CHECKER_ESDF);
  v1::CheckStatesReply again;
  ASSERT_TRUE(fixture.client().CheckStates(r, &again).ok());
  EXPECT_EQ(again.map_version(), esdf.map_version());
  EXPECT_EQ(again.valid(), esdf.valid());
  EXPECT_EQ(again.min_clearances_f32(), esdf.min_clearances_f32());
}

}  // namespace
}  // namespace clearance::testing
