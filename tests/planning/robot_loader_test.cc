#include "clearance/planning/robot_loader.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <string>

#include "support/test_support.h"

namespace clearance::planning {
namespace {

// One arm of a torso: a shoulder (revolute about z) at `y` on the torso, an elbow of type `elbow`
// (about y), and a hand on a fixed joint. Spheres on every link.
std::string Arm(const std::string& side, const char* y, const char* elbow) {
  const std::string limit =
      std::string(elbow) == "continuous" ? "" : R"(<limit lower="-2" upper="2" effort="1" velocity="1"/>)";
  return R"(
  <link name=")" +
         side +
         R"(_upper"><collision><origin xyz="0.15 0 0"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name=")" +
         side +
         R"(_fore"><collision><origin xyz="0.15 0 0"/><geometry><sphere radius="0.04"/></geometry></collision></link>
  <link name=")" +
         side +
         R"(_hand"><collision><origin xyz="0.05 0 0"/><geometry><sphere radius="0.03"/></geometry></collision></link>
  <joint name=")" +
         side + R"(_shoulder" type="revolute">
    <parent link="torso"/><child link=")" +
         side + R"(_upper"/><origin xyz="0 )" + y + R"( 0.5"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <joint name=")" +
         side + R"(_elbow" type=")" + elbow + R"(">
    <parent link=")" +
         side + R"(_upper"/><child link=")" + side + R"(_fore"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    )" + limit +
         R"(
  </joint>
  <joint name=")" +
         side + R"(_wrist" type="fixed">
    <parent link=")" +
         side + R"(_fore"/><child link=")" + side + R"(_hand"/><origin xyz="0.3 0 0"/>
  </joint>)";
}

// A torso that lifts (prismatic) with two arms of two joints each (the right elbow continuous);
// each arm ends in a hand on a fixed joint, and the right hand carries a fixed finger.
const std::string kTwoArms = R"(<?xml version="1.0"?>
<robot name="two_arms">
  <link name="base"><collision><geometry><sphere radius="0.1"/></geometry></collision></link>
  <link name="torso"><collision><origin xyz="0 0 0.3"/><geometry><sphere radius="0.1"/></geometry></collision></link>
  <link name="right_finger"><collision><origin xyz="0.03 0 0"/><geometry><sphere radius="0.01"/></geometry></collision></link>
  <joint name="lift" type="prismatic">
    <parent link="base"/><child link="torso"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.4" effort="1" velocity="0.1"/>
  </joint>)" + Arm("left", "0.2", "revolute") +
                             Arm("right", "-0.2", "continuous") + R"(
  <joint name="right_finger_joint" type="fixed">
    <parent link="right_hand"/><child link="right_finger"/><origin xyz="0.05 0 0"/>
  </joint>
</robot>)";

// As MoveIt's setup assistant writes them, with names from a fuller description of the robot
// (a camera link and a wheel joint the URDF above lacks).
constexpr const char* kTwoArmsSrdf = R"(<?xml version="1.0"?>
<robot name="two_arms">
  <group name="right_arm">
    <joint name="right_shoulder"/>
    <link name="right_fore"/>
    <joint name="right_wrist"/>
  </group>
  <group name="left_arm"><chain base_link="torso" tip_link="left_hand"/></group>
  <group name="both_arms"><group name="left_arm"/><group name="right_arm"/></group>
  <group name="left_with_lift"><joint name="lift"/><joint name="wheel_joint"/><group name="left_arm"/></group>
  <group name="right_gripper"><link name="right_finger"/></group>
  <end_effector name="right_eef" parent_link="right_hand" group="right_gripper" parent_group="right_arm"/>
  <disable_collisions link1="base" link2="left_upper" reason="Never"/>
  <disable_collisions link1="camera_link" link2="torso" reason="Adjacent"/>
</robot>)";

std::vector<std::string> JointNames(const RobotModel& model, const std::vector<int>& joints) {
  std::vector<std::string> names;
  for (int j : joints) names.push_back(model.joints()[j].name);
  return names;
}

TEST(Srdf, GroupsResolveJointsLinksChainsSubgroupsAndEndEffectors) {
  auto model = *RobotModel::FromUrdf(kTwoArms);
  auto srdf = SrdfModel::Parse(*model, kTwoArmsSrdf);
  ASSERT_TRUE(srdf.has_value()) << srdf.error().ToString();
  // The gripper group moves nothing (its link hangs on fixed joints): it is left out.
  ASSERT_EQ(srdf->groups.size(), 4u);
  EXPECT_EQ(srdf->Find("right_gripper"), nullptr);
  using Names = std::vector<std::string>;
  const PlanningGroup* right = srdf->Find("right_arm");
  ASSERT_NE(right, nullptr);
  EXPECT_EQ(JointNames(*model, right->joints), (Names{"right_shoulder", "right_elbow"}));  // <link>: its parent joint
  EXPECT_EQ(right->tip_links, std::vector<int>{model->FindLink("right_hand")});            // the end effector's parent
  const PlanningGroup* left = srdf->Find("left_arm");
  ASSERT_NE(left, nullptr);
  EXPECT_TRUE(left->chain);
  EXPECT_EQ(JointNames(*model, left->joints), (Names{"left_shoulder", "left_elbow"}));
  EXPECT_EQ(left->tip_links, std::vector<int>{model->FindLink("left_hand")});  // the chain's tip
  const PlanningGroup* both = srdf->Find("both_arms");
  ASSERT_NE(both, nullptr);
  // In the model's order (parents before children, breadth first).
  EXPECT_EQ(JointNames(*model, both->joints), (Names{"left_shoulder", "right_shoulder", "left_elbow", "right_elbow"}));
  std::vector<int> tips = {model->FindLink("left_hand"), model->FindLink("right_hand")};
  std::sort(tips.begin(), tips.end());
  EXPECT_EQ(both->tip_links, tips);
  const PlanningGroup* lifted = srdf->Find("left_with_lift");
  ASSERT_NE(lifted, nullptr);
  EXPECT_EQ(JointNames(*model, lifted->joints), (Names{"lift", "left_shoulder", "left_elbow"}));
  EXPECT_EQ(srdf->Default(), left);  // the first chain group
  // The known pair is disabled; the names the model lacks are warned of, once each, and ignored.
  ASSERT_EQ(srdf->disabled_link_pairs.size(), 1u);
  EXPECT_EQ(srdf->disabled_link_pairs[0], std::make_pair(model->FindLink("base"), model->FindLink("left_upper")));
  ASSERT_EQ(srdf->warnings.size(), 2u);
  EXPECT_NE(srdf->warnings[0].find("'camera_link'"), std::string::npos) << srdf->warnings[0];
  EXPECT_NE(srdf->warnings[1].find("'wheel_joint'"), std::string::npos) << srdf->warnings[1];
  for (const std::string& w : srdf->warnings) EXPECT_EQ(w.find("right_wrist"), std::string::npos) << w;  // fixed, known
}

TEST(Srdf, MalformedGroupsNameWhatIsWrong) {
  auto model = *RobotModel::FromUrdf(kTwoArms);
  auto error = [&](const std::string& body) {
    auto srdf = SrdfModel::Parse(*model, "<robot name='two_arms'>" + body + "</robot>");
    return srdf.has_value() ? std::string("parsed") : srdf.error().message();
  };
  EXPECT_NE(error("<group name='a'><group name='b'/></group><group name='b'><group name='a'/></group>")
                .find("includes itself"),
            std::string::npos);
  EXPECT_NE(error("<group name='a'><chain base_link='left_hand' tip_link='torso'/></group>").find("not an ancestor"),
            std::string::npos);
  EXPECT_NE(error("<group><joint name='lift'/></group>").find("needs a name"), std::string::npos);
  EXPECT_NE(error("<group name='a'><chain base_link='torso'/></group>").find("tip_link"), std::string::npos);
  EXPECT_NE(error("<robot><group name='a'>").find("malformed"), std::string::npos);
  // A group that names an undefined subgroup loads, with a warning.
  auto srdf = SrdfModel::Parse(*model, "<robot><group name='a'><joint name='lift'/><group name='zz'/></group></robot>");
  ASSERT_TRUE(srdf.has_value());
  ASSERT_EQ(srdf->warnings.size(), 1u);
  EXPECT_NE(srdf->warnings[0].find("'zz'"), std::string::npos);
  EXPECT_EQ(srdf->Default(), &srdf->groups[0]);  // no chain group: the first
}

TEST(RobotModel, WithOnlyJointsHoldsTheOthersWhereTheyAre) {
  auto model = *RobotModel::FromUrdf(kTwoArms);
  const std::vector<int> kept = {model->FindJoint("left_shoulder"), model->FindJoint("left_elbow")};
  // Model order: lift, left_shoulder, right_shoulder, left_elbow, right_elbow.
  const std::vector<double> held = {0.25, 0.0, 0.5, 0.7, -1.9};
  ASSERT_EQ(model->num_joints(), 5);
  auto reduced = model->WithOnlyJoints(kept, held);
  ASSERT_TRUE(reduced.has_value()) << reduced.error().ToString();
  ASSERT_EQ((*reduced)->num_joints(), 2);
  EXPECT_EQ((*reduced)->joints()[0].name, "left_shoulder");
  EXPECT_EQ((*reduced)->joints()[1].name, "left_elbow");
  EXPECT_EQ((*reduced)->links().size(), model->links().size());
  EXPECT_FALSE((*reduced)->Moves(0, (*reduced)->FindLink("right_fore")));
  // Every sphere where the full model puts it with the held joints at their values.
  Kinematics full(model), part(*reduced);
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<double> q = held;
    q[kept[0]] = u(rng);
    q[kept[1]] = u(rng);
    const double mine[2] = {q[kept[0]], q[kept[1]]};
    full.Update(q.data());
    part.Update(mine);
    for (size_t i = 0; i < model->spheres().size(); ++i) {
      EXPECT_LT((full.sphere(static_cast<int>(i)) - part.sphere(static_cast<int>(i))).norm(), 1e-6f) << "sphere " << i;
    }
  }
  EXPECT_FALSE(model->WithOnlyJoints({}, held).has_value());
  EXPECT_FALSE(model->WithOnlyJoints({2, 1}, held).has_value());                      // not ascending
  EXPECT_FALSE(model->WithOnlyJoints(kept, {0.25, 0.0, 0.5, 0.7}).has_value());       // too few values
  EXPECT_FALSE(model->WithOnlyJoints(kept, {0.9, 0.0, 0.5, 0.7, -1.9}).has_value());  // lift past its limit
}

TEST(LoadRobot, ForGroupPlansTheGroupAndMakesHeldLinksOneBody) {
  RobotSpec spec;
  spec.urdf_xml = kTwoArms;
  spec.srdf_xml = kTwoArmsSrdf;
  auto robot = LoadRobot(spec);
  ASSERT_TRUE(robot.has_value()) << robot.error().ToString();
  EXPECT_EQ(robot->warnings.size(), 2u);  // the SRDF's
  const std::vector<double> q = {0.1, 0.3, -0.4, 0.5, 0.6};
  auto left = ForGroup(*robot, "left_arm", q);
  ASSERT_TRUE(left.has_value()) << left.error().ToString();
  ASSERT_EQ(left->model->num_joints(), 2);
  ASSERT_EQ(left->srdf.groups.size(), 1u);
  EXPECT_EQ(left->srdf.groups[0].joints, (std::vector<int>{0, 1}));
  // Held links that move together have no pairs left between them: the right arm against the
  // torso, and the torso against the base, whereas the left arm against the right one remains.
  auto has_pair = [](const LoadedRobot& r, const std::string& a, const std::string& b) {
    const int la = r.model->FindLink(a), lb = r.model->FindLink(b);
    for (const auto& p : r.self->link_pairs()) {
      if ((p.link_a == la && p.link_b == lb) || (p.link_a == lb && p.link_b == la)) return true;
    }
    return false;
  };
  EXPECT_TRUE(has_pair(*robot, "right_fore", "base"));
  EXPECT_FALSE(has_pair(*left, "right_fore", "base"));
  EXPECT_TRUE(has_pair(*left, "left_fore", "right_fore"));
  EXPECT_FALSE(has_pair(*left, "base", "left_upper"));  // the SRDF's
  // No group named: the default (first chain) group; a group of every joint: the robot itself.
  auto by_default = ForGroup(*robot, "", q);
  ASSERT_TRUE(by_default.has_value());
  EXPECT_EQ(by_default->model->num_joints(), 2);
  auto unknown = ForGroup(*robot, "torso", q);
  ASSERT_FALSE(unknown.has_value());
  EXPECT_NE(unknown.error().message().find("right_arm, left_arm, both_arms, left_with_lift"), std::string::npos)
      << unknown.error().message();
  EXPECT_FALSE(ForGroup(*robot, "left_arm", {0.1}).has_value());
  // Without an SRDF: no groups, every joint plans, the pairs are sampled (and said so).
  spec.srdf_xml.clear();
  auto sampled = LoadRobot(spec);
  ASSERT_TRUE(sampled.has_value());
  EXPECT_TRUE(sampled->srdf.groups.empty());
  ASSERT_EQ(sampled->warnings.size(), 1u);
  EXPECT_NE(sampled->warnings[0].find("sampling"), std::string::npos);
  EXPECT_EQ(ForGroup(*sampled, "", q)->model->num_joints(), 5);
}

TEST(LoadRobot, FetchAndBaxterLoadWithTheirSrdfsWarningOfWhatTheirUrdfsLack) {
  CLEARANCE_REQUIRE_SHARED("robots/baxter/baxter.srdf");
  const std::string dir = testing::SharedDir() + "/robots/";
  struct Case {
    std::string robot, group, missing_link, tip;
    int joints;
  };
  for (const Case& c : {Case{"fetch", "arm_with_torso", "bellows_link2", "wrist_roll_link", 8},
                        Case{"baxter", "both_arms", "collision_head_link", "left_gripper", 14}}) {
    SCOPED_TRACE(c.robot);
    RobotSpec spec;
    spec.urdf_xml = testing::ReadFile(dir + c.robot + "/" + c.robot + "_spherized.urdf");
    spec.srdf_xml = testing::ReadFile(dir + c.robot + "/" + c.robot + ".srdf");
    auto robot = LoadRobot(spec);
    ASSERT_TRUE(robot.has_value()) << robot.error().ToString();
    bool named = false;
    for (const std::string& w : robot->warnings) named |= w.find("'" + c.missing_link + "'") != std::string::npos;
    EXPECT_TRUE(named) << "no warning names " << c.missing_link;
    const PlanningGroup* g = robot->srdf.Find(c.group);
    ASSERT_NE(g, nullptr);
    EXPECT_EQ(static_cast<int>(g->joints.size()), c.joints);
    EXPECT_NE(std::find(g->tip_links.begin(), g->tip_links.end(), robot->model->FindLink(c.tip)), g->tip_links.end());
    EXPECT_GT(robot->self->disabled_link_pairs(), 10u);
  }
}

}  // namespace
}  // namespace clearance::planning
