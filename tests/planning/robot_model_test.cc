#include "clearance/planning/robot_model.h"

#include <gtest/gtest.h>

#include <random>

#include "support/test_support.h"

namespace clearance::planning {
namespace {

// A small arm written for the test: a revolute base about z, a link 0.5 m up, a prismatic joint
// along the link's x, and a fixed tool 0.1 m further; a box and a cylinder to fit spheres to.
constexpr const char* kArm = R"(<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/>
  <link name="upper">
    <collision><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.05" length="0.5"/></geometry></collision>
  </link>
  <link name="slider">
    <collision><origin xyz="0.1 0 0" rpy="0 0 0.3"/><geometry><box size="0.4 0.1 0.05"/></geometry></collision>
    <collision><geometry><sphere radius="0.07"/></geometry></collision>
  </link>
  <link name="tool"/>
  <joint name="yaw" type="revolute">
    <parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="reach" type="prismatic">
    <parent link="upper"/><child link="slider"/><origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.4" effort="1" velocity="1"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="slider"/><child link="tool"/><origin xyz="0.1 0 0"/>
  </joint>
</robot>)";

TEST(RobotModel, ParsesTheTreeAndComputesForwardKinematicsByHand) {
  auto model = RobotModel::FromUrdf(kArm);
  ASSERT_TRUE(model.has_value()) << model.error().ToString();
  const RobotModel& m = **model;
  ASSERT_EQ(m.num_joints(), 2);
  EXPECT_EQ(m.joints()[0].name, "yaw");
  EXPECT_EQ(m.joints()[1].type, JointType::kPrismatic);
  EXPECT_EQ(m.links().size(), 4u);
  EXPECT_EQ(m.spheres().size(), 1u);  // the one <sphere> collision
  Kinematics k(*model);
  const double q[2] = {M_PI / 2, 0.3};
  k.Update(q);
  // Yaw by 90°: the link's x points along world y; the slider is 0.3 m out, the tool 0.1 further.
  const Eigen::Vector3d tool = k.link_pose(m.FindLink("tool")).translation();
  EXPECT_TRUE(tool.isApprox(Eigen::Vector3d(0.0, 0.4, 0.5), 1e-12)) << tool.transpose();
  EXPECT_NEAR(k.sphere(0).y(), 0.3f, 1e-6f);
  EXPECT_NEAR(k.sphere(0).w(), 0.07f, 1e-7f);
}

TEST(RobotModel, SphereJacobiansMatchFiniteDifferences) {
  auto model = RobotModel::FromUrdf(kArm);
  ASSERT_TRUE(model.has_value());
  auto fitted = (*model)->WithFittedSpheres(4, nullptr);
  ASSERT_TRUE(fitted.has_value());
  Kinematics k(*fitted), probe(*fitted);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> yaw(-3, 3), reach(0, 0.4);
  for (int trial = 0; trial < 20; ++trial) {
    double q[2] = {yaw(rng), reach(rng)};
    k.Update(q);
    Eigen::Matrix<double, 3, Eigen::Dynamic> J(3, 2);
    for (size_t i = 0; i < (*fitted)->spheres().size(); ++i) {
      k.SphereJacobian(static_cast<int>(i), J);
      for (int j = 0; j < 2; ++j) {
        constexpr double kStep = 1e-6;
        double qp[2] = {q[0], q[1]}, qm[2] = {q[0], q[1]};
        qp[j] += kStep;
        qm[j] -= kStep;
        probe.Update(qp);
        const Eigen::Vector3d plus = probe.sphere_center(static_cast<int>(i));
        probe.Update(qm);
        const Eigen::Vector3d minus = probe.sphere_center(static_cast<int>(i));
        // Central differences: truncation error ~ kStep² · |d³p/dq³| and rounding ~ 1e-16 / kStep.
        EXPECT_LT(((plus - minus) / (2 * kStep) - J.col(j)).norm(), 1e-8) << "sphere " << i << " joint " << j;
      }
    }
  }
}

TEST(RobotModel, FittedSpheresCoverEveryShape) {
  auto model = RobotModel::FromUrdf(kArm);
  ASSERT_TRUE(model.has_value());
  int meshes = -1;
  auto fitted = (*model)->WithFittedSpheres(6, &meshes);
  ASSERT_TRUE(fitted.has_value());
  EXPECT_EQ(meshes, 0);
  const auto& spheres = (*fitted)->spheres();
  ASSERT_GE(spheres.size(), 3u);
  // Points of the box (on the slider, turned 0.3 rad) and of the cylinder must lie in a sphere of their link.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  const Eigen::Isometry3d box_pose = Eigen::Translation3d(0.1, 0, 0) * Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ());
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d box_point = box_pose * Eigen::Vector3d(0.4 * u(rng), 0.1 * u(rng), 0.05 * u(rng));
    const double a = 2 * M_PI * (u(rng) + 0.5), r = 0.05 * std::sqrt(u(rng) + 0.5);
    const Eigen::Vector3d cylinder_point(r * std::cos(a), r * std::sin(a), 0.25 + 0.5 * u(rng));
    for (const auto& [link, point] : {std::pair{2, box_point}, std::pair{1, cylinder_point}}) {
      bool covered = false;
      for (const LinkSphere& s : spheres) covered |= s.link == link && (point - s.center_L).norm() <= s.radius + 1e-9;
      ASSERT_TRUE(covered) << "link " << link << " point " << point.transpose();
    }
  }
}

TEST(RobotModel, BadUrdfAndSphereFilesNameWhatIsWrong) {
  auto malformed = RobotModel::FromUrdf("<robot name='x'><link name='a'></robot>");
  ASSERT_FALSE(malformed.has_value());
  EXPECT_NE(malformed.error().message().find("malformed URDF"), std::string::npos) << malformed.error().message();
  EXPECT_FALSE(RobotModel::FromUrdf("").has_value());
  std::string no_limit = kArm;
  no_limit.erase(no_limit.find("<limit lower=\"0\""),
                 std::string("<limit lower=\"0\" upper=\"0.4\" effort=\"1\" velocity=\"1\"/>").size());
  auto unlimited = RobotModel::FromUrdf(no_limit);
  ASSERT_FALSE(unlimited.has_value());
  EXPECT_NE(unlimited.error().message().find("reach"), std::string::npos) << unlimited.error().message();

  auto model = *RobotModel::FromUrdf(kArm);
  auto unknown = model->WithSphereYaml("collision_spheres:\n  elbow:\n    - center: [0, 0, 0]\n      radius: 0.1\n");
  ASSERT_FALSE(unknown.has_value());
  EXPECT_NE(unknown.error().message().find("elbow"), std::string::npos);
  auto negative = model->WithSphereYaml("collision_spheres:\n  upper:\n    - center: [0, 0, 0]\n      radius: -0.1\n");
  ASSERT_FALSE(negative.has_value());
  EXPECT_NE(negative.error().message().find("line 3"), std::string::npos) << negative.error().message();
  auto bad_center = model->WithSphereYaml("collision_spheres:\n  upper:\n    - center: [0, 0]\n      radius: 0.1\n");
  ASSERT_FALSE(bad_center.has_value());
  EXPECT_NE(bad_center.error().message().find("center"), std::string::npos);
  EXPECT_FALSE(model->WithSphereYaml("collision_spheres: [unclosed").has_value());
  auto good = model->WithSphereYaml(
      "collision_spheres:\n  upper:\n    - center: [0, 0, 0.1]\n      radius: 0.05\n"
      "    - center: [0, 0, 0.3]\n      radius: 0.05\n");
  ASSERT_TRUE(good.has_value()) << good.error().ToString();
  EXPECT_EQ((*good)->spheres().size(), 2u);

  const double outside[2] = {0.0, 0.5};
  const Status s = model->CheckJoints(outside, 2);
  EXPECT_NE(s.message().find("reach"), std::string::npos) << s.message();
  EXPECT_NE(model->CheckJoints(outside, 3).message().find("expected 2"), std::string::npos);
  const double nan[2] = {NAN, 0.0};
  EXPECT_NE(model->CheckJoints(nan, 2).message().find("yaw"), std::string::npos);
}

// WrapAngle's one-correction path and its remainder path agree with the definition: the result
// lies in [-π, π] and differs from the argument by a whole number of turns, for differences of two
// wrapped angles and for arbitrary angles up to 1e6 turns; non-finite stays non-finite.
TEST(WrapAngle, IsInMinusPiToPiAndAWholeNumberOfTurnsAway) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> wrapped(-M_PI, M_PI), wide(-1e6, 1e6);
  for (int i = 0; i < 100000; ++i) {
    const double a = i % 2 == 0 ? wrapped(rng) - wrapped(rng) : wide(rng) * 2.0 * M_PI;
    const double w = WrapAngle(a);
    ASSERT_LE(std::abs(w), M_PI) << a;
    const double turns = (a - w) / (2.0 * M_PI);
    ASSERT_NEAR(turns, std::round(turns), 1e-9 * std::max(1.0, std::abs(a))) << a;
    ASSERT_NEAR(std::abs(std::remainder(a, 2.0 * M_PI)), std::abs(w), 1e-9 * std::max(1.0, std::abs(a))) << a;
  }
  EXPECT_DOUBLE_EQ(WrapAngle(M_PI), M_PI);
  EXPECT_DOUBLE_EQ(WrapAngle(-M_PI), -M_PI);
  EXPECT_NEAR(WrapAngle(2.0 * M_PI + 0.25), 0.25, 1e-12);
  EXPECT_TRUE(std::isnan(WrapAngle(NAN)));
  EXPECT_TRUE(std::isnan(WrapAngle(INFINITY)));
}

TEST(RobotModel, FreeSphereIsARobotOfThreePrismaticJoints) {
  auto drone = RobotModel::FreeSphere(0.25, Eigen::Vector3d(-5, -4, 0), Eigen::Vector3d(5, 4, 3));
  ASSERT_EQ(drone->num_joints(), 3);
  Kinematics k(drone);
  const double q[3] = {1.5, -2.0, 0.75};
  k.Update(q);
  EXPECT_EQ(k.sphere(0), Eigen::Vector4f(1.5f, -2.0f, 0.75f, 0.25f));
  Eigen::Matrix<double, 3, Eigen::Dynamic> J(3, 3);
  k.SphereJacobian(0, J);
  EXPECT_TRUE(J.isApprox(Eigen::Matrix3d::Identity()));
}

// Revolute joints about x, y, z and a tilted axis, one continuous, with limits wide enough to wind
// many times; frames of every kind: identity, a tilt (general product), a signed axis permutation
// (moved columns).
constexpr const char* kWinder = R"(<?xml version="1.0"?>
<robot name="winder">
  <link name="l0"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/>
  <joint name="jx" type="revolute"><parent link="l0"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="1 0 0"/><limit lower="-60" upper="60" effort="1" velocity="1"/></joint>
  <joint name="jy" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.2 0 0" rpy="0.3 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-60" upper="60" effort="1" velocity="1"/></joint>
  <joint name="jz" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.3 0.05" rpy="-1.5707963267948966 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="jt" type="revolute"><parent link="l3"/><child link="l4"/><origin xyz="0 0 0.4"/>
    <axis xyz="0.6 0 0.8"/><limit lower="-60" upper="60" effort="1" velocity="1"/></joint>
</robot>)";

// The winder's link poses against products of Eigen's angle-axis rotations (std::sin and cos), to 1e-14 — the
// kinematics' own sine and cosine must be exact to a few ulp over every quadrant.
TEST(Kinematics, RotationsMatchAngleAxisProductsOverManyTurns) {
  auto model = RobotModel::FromUrdf(kWinder);
  ASSERT_TRUE(model.has_value()) << model.error().ToString();
  const RobotModel& m = **model;
  ASSERT_EQ(m.num_joints(), 4);
  Kinematics k(*model);
  const Eigen::Vector3d axes[4] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(),
                                   Eigen::Vector3d(0.6, 0, 0.8)};
  std::mt19937 rng(5);
  for (int trial = 0; trial < 4000; ++trial) {
    double q[4];
    for (int j = 0; j < 4; ++j) {
      const Joint& joint = m.joints()[j];
      // Quadrant boundaries exactly, and random values over the whole range.
      q[j] = trial < 64 ? (trial - 32) * M_PI / 4 * (j == 2 ? 0.125 : 1.0)
                        : std::uniform_real_distribution<double>(joint.lower, joint.upper)(rng);
    }
    k.Update(q);
    Eigen::Isometry3d expected = Eigen::Isometry3d::Identity();
    for (int j = 0; j < 4; ++j) {
      const Link& child = m.links()[m.joints()[j].child_link];
      expected = expected * child.T_parent_joint * Eigen::AngleAxisd(q[j], axes[j]);
      const Eigen::Isometry3d& actual = k.link_pose(m.joints()[j].child_link);
      ASSERT_LT((actual.linear() - expected.linear()).cwiseAbs().maxCoeff(), 1e-14) << "joint " << j << " q " << q[j];
      ASSERT_LT((actual.translation() - expected.translation()).cwiseAbs().maxCoeff(), 1e-14);
    }
  }
}

// The winder with runs of 1, 3, 4, 5 and 9 spheres on its five links.
std::shared_ptr<RobotModel> WinderWithSphereRuns() {
  const int runs[5] = {1, 3, 4, 5, 9};
  std::string yaml = "collision_spheres:\n";
  for (int l = 0; l < 5; ++l) {
    yaml += "  l" + std::to_string(l) + ":\n";
    for (int i = 0; i < runs[l]; ++i) {
      yaml += "    - {center: [" + std::to_string(0.01 * i) + ", " + std::to_string(-0.02 * l) + ", " +
              std::to_string(0.03 * (i % 3)) + "], radius: " + std::to_string(0.01 + 0.001 * i) + "}\n";
    }
  }
  auto urdf = RobotModel::FromUrdf(kWinder);
  EXPECT_TRUE(urdf.has_value()) << urdf.error().ToString();
  auto model = (*urdf)->WithSphereYaml(yaml);
  EXPECT_TRUE(model.has_value()) << model.error().ToString();
  return *model;
}

// World spheres are their link's pose applied to their centres, whatever the run of spheres on one
// link (the vectorised pass takes four at a time).
TEST(Kinematics, SpheresFollowTheirLinksInRunsOfAnyLength) {
  auto model = WinderWithSphereRuns();
  ASSERT_EQ(model->spheres().size(), 22u);
  Kinematics k(model);
  std::mt19937 rng(8);
  for (int trial = 0; trial < 200; ++trial) {
    double q[4];
    for (int j = 0; j < 4; ++j) {
      q[j] = std::uniform_real_distribution<double>(model->joints()[j].lower, model->joints()[j].upper)(rng);
    }
    k.Update(q);
    for (size_t i = 0; i < model->spheres().size(); ++i) {
      const LinkSphere& s = model->spheres()[i];
      const Eigen::Vector3d want = k.link_pose(s.link) * s.center_L;
      ASSERT_LT((k.sphere(static_cast<int>(i)).head<3>().cast<double>() - want).norm(), 1e-6) << "sphere " << i;
      ASSERT_EQ(k.sphere(static_cast<int>(i)).w(), static_cast<float>(s.radius)) << "sphere " << i;
    }
    // Each link's bounding sphere holds its spheres.
    for (size_t i = 0; i < model->spheres().size(); ++i) {
      const Eigen::Vector4f& sphere = k.sphere(static_cast<int>(i));
      const Eigen::Vector4f& bound = k.link_bound(model->spheres()[i].link);
      ASSERT_LE((sphere.head<3>() - bound.head<3>()).norm() + sphere.w(), bound.w()) << "sphere " << i;
    }
  }
}

// KinematicsBatch gives each lane the very floats Kinematics gives its state, for every count of
// states: the winder (a general axis, a general and a permuted fixed frame, runs of every length),
// the free sphere (prismatic joints) and, when present, the Panda.
void ExpectBatchMatchesKinematics(const std::shared_ptr<const RobotModel>& model, uint32_t seed) {
  Kinematics k(model);
  KinematicsBatch batch(model);
  const int n = model->num_joints();
  std::mt19937 rng(seed);
  for (int count = 1; count <= KinematicsBatch::kLanes; ++count) {
    for (int trial = 0; trial < 25; ++trial) {
      std::vector<double> q(size_t(count) * n);
      for (size_t v = 0; v < q.size(); ++v) {
        const Joint& joint = model->joints()[v % n];
        q[v] = std::uniform_real_distribution<double>(joint.lower, joint.upper)(rng);
      }
      batch.Update(q.data(), count);
      for (int lane = 0; lane < count; ++lane) {
        k.Update(&q[size_t(lane) * n]);
        for (size_t i = 0; i < model->spheres().size(); ++i) {
          ASSERT_TRUE((batch.spheres(lane)[i].array() == k.sphere(static_cast<int>(i)).array()).all())
              << model->name() << " count " << count << " lane " << lane << " sphere " << i << ": "
              << batch.spheres(lane)[i].transpose() << " vs " << k.sphere(static_cast<int>(i)).transpose();
        }
        for (size_t l = 0; l < model->links().size(); ++l) {
          ASSERT_TRUE((batch.link_bounds(lane)[l].array() == k.link_bound(static_cast<int>(l)).array()).all())
              << model->name() << " count " << count << " lane " << lane << " link " << l;
        }
        // And lane by lane (x lanes, y lanes, z lanes), as the self-collision test reads them.
        constexpr int L = KinematicsBatch::kLanes;
        for (size_t i = 0; i < model->spheres().size(); ++i) {
          const float* c = batch.sphere_lanes(static_cast<int>(i));
          const Eigen::Vector4f& want = k.sphere(static_cast<int>(i));
          ASSERT_TRUE(c[lane] == want.x() && c[L + lane] == want.y() && c[2 * L + lane] == want.z()) << "sphere " << i;
        }
        for (size_t l = 0; l < model->links().size(); ++l) {
          const float* c = batch.link_bound_lanes(static_cast<int>(l));
          const Eigen::Vector4f& want = k.link_bound(static_cast<int>(l));
          ASSERT_TRUE(c[lane] == want.x() && c[L + lane] == want.y() && c[2 * L + lane] == want.z()) << "link " << l;
        }
      }
    }
  }
}

TEST(KinematicsBatch, GivesEachStateTheSpheresOfKinematics) {
  ExpectBatchMatchesKinematics(WinderWithSphereRuns(), 3);
  ExpectBatchMatchesKinematics(RobotModel::FreeSphere(0.2, Eigen::Vector3d(-2, -1, 0), Eigen::Vector3d(2, 1, 3)), 4);
  CLEARANCE_REQUIRE_SHARED("robots/franka_panda/vamp/panda_spherized.urdf");
  auto panda = RobotModel::FromUrdfFile(testing::SharedDir() + "/robots/franka_panda/vamp/panda_spherized.urdf");
  ASSERT_TRUE(panda.has_value()) << panda.error().ToString();
  ExpectBatchMatchesKinematics(*panda, 5);
}

// The Panda's link8 (flange) pose against Craig's modified Denavit–Hartenberg parameters from
// Franka's documentation, computed here independently of the URDF.
Eigen::Isometry3d PandaFlangeByDh(const double* q) {
  const double a[7] = {0, 0, 0, 0.0825, -0.0825, 0, 0.088};
  const double d[7] = {0.333, 0, 0.316, 0, 0.384, 0, 0};
  const double alpha[7] = {0, -M_PI / 2, M_PI / 2, M_PI / 2, -M_PI / 2, M_PI / 2, M_PI / 2};
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 7; ++i) {
    T = T * Eigen::AngleAxisd(alpha[i], Eigen::Vector3d::UnitX()) * Eigen::Translation3d(a[i], 0, 0) *
        Eigen::AngleAxisd(q[i], Eigen::Vector3d::UnitZ()) * Eigen::Translation3d(0, 0, d[i]);
  }
  return T * Eigen::Translation3d(0, 0, 0.107);
}

TEST(RobotModel, PandaMatchesItsDenavitHartenbergParameters) {
  CLEARANCE_REQUIRE_SHARED("robots/franka_panda/vamp/panda_spherized.urdf");
  const std::string dir = testing::SharedDir() + "/robots/franka_panda/";
  auto panda = RobotModel::FromUrdfFile(dir + "vamp/panda_spherized.urdf");
  ASSERT_TRUE(panda.has_value()) << panda.error().ToString();
  ASSERT_EQ((*panda)->num_joints(), 7);
  EXPECT_EQ((*panda)->spheres().size(), 59u);
  Kinematics k(*panda);
  const double poses[3][7] = {
      {0, 0, 0, 0, 0, 0, 0}, {0, -0.785, 0, -2.356, 0, 1.571, 0.785}, {0.5, 0.3, -0.4, -1.2, 0.7, 2.0, -1.0}};
  for (const auto& q : poses) {
    k.Update(q);
    const Eigen::Isometry3d expected = PandaFlangeByDh(q);
    const Eigen::Isometry3d actual = k.link_pose((*panda)->FindLink("panda_link8"));
    EXPECT_LT((actual.translation() - expected.translation()).norm(), 1e-9);
    EXPECT_LT((actual.linear() - expected.linear()).norm(), 1e-9);
  }
  // q = 0: the flange straight above the base at 0.333 + 0.316 + 0.384 − 0.107 = 0.926 m, 0.088 m out.
  const double zero[7] = {0, 0, 0, 0, 0, 0, 0};
  k.Update(zero);
  EXPECT_TRUE(
      k.link_pose((*panda)->FindLink("panda_link8")).translation().isApprox(Eigen::Vector3d(0.088, 0, 0.926), 1e-9));

  // Sphere Jacobians of all 59 spheres against central differences at a random state.
  Kinematics probe(*panda);
  double q[7] = {0.3, -0.5, 0.2, -1.8, 0.4, 1.2, -0.6};
  k.Update(q);
  Eigen::Matrix<double, 3, Eigen::Dynamic> J(3, 7);
  for (int i = 0; i < 59; ++i) {
    k.SphereJacobian(i, J);
    for (int j = 0; j < 7; ++j) {
      double qp[7], qm[7];
      std::copy(q, q + 7, qp);
      std::copy(q, q + 7, qm);
      qp[j] += 1e-6;
      qm[j] -= 1e-6;
      probe.Update(qp);
      const Eigen::Vector3d plus = probe.sphere_center(i);
      probe.Update(qm);
      EXPECT_LT(((plus - probe.sphere_center(i)) / 2e-6 - J.col(j)).norm(), 1e-8) << "sphere " << i << " joint " << j;
    }
  }

  auto curobo = (*panda)->WithSphereYaml(testing::ReadFile(dir + "franka.yml"));
  ASSERT_TRUE(curobo.has_value()) << curobo.error().ToString();
  EXPECT_EQ((*curobo)->spheres().size(), 61u);
}

}  // namespace
}  // namespace clearance::planning
