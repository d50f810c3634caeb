// The robot checker against both environments (ESDF and FCL's octree, built from the same scans),
// certified motions against dense sampling with exact distances, and self-collision from an SRDF.

#include "clearance/planning/robot_checker.h"

#include <gtest/gtest.h>

#include <functional>
#include <random>

#include "clearance/mapping/compact_esdf_field.h"
#include "clearance/planning/batch_checks.h"
#include "clearance/planning/planner.h"
#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/esdf_integrator.h"
#include "clearance/mapping/known_obstacles.h"
#include "clearance/mapping/occupancy/octree_checkers.h"
#include "support/gantry.h"
#include "support/analytic_world.h"
#include "support/perceived_room.h"
#include "support/scene_sphere_checker.h"
#include "support/test_support.h"

namespace clearance::planning {
namespace {

constexpr float kVoxel = 0.05f;

using testing::SceneSphereChecker;

// A wall x ∈ [0.9, 1.1] in a closed room, seen from 16 views: the ESDF and the octree.
struct WallWorld {
  Scene scene;
  std::shared_ptr<const SphereChecker> esdf, fcl;
  std::shared_ptr<const EsdfLayer> layer;
  std::unique_ptr<occupancy::OccupancyMap> octomap;
  WallWorld() {
    scene.Add(Primitive::Box({1.0f, 0.0f, 0.0f}, {0.1f, 0.8f, 0.8f}));
    testing::AddClosedRoom(&scene, 2.3f);
    Expected<occupancy::PerceivedMap> seen =
        testing::PerceiveClosedRoom(scene, {0.0f, 0, 0}, 1.5f, 16, kVoxel, /*surfaces_only=*/true);
    EXPECT_TRUE(seen.has_value()) << seen.error().ToString();
    octomap = std::move(seen->occupancy);
    layer = seen->esdf;
    esdf = std::make_shared<DistanceFieldSphereChecker>(std::make_shared<EsdfField>(layer, 2.0f));
    fcl = std::make_shared<occupancy::FclOctreeSphereChecker>(octomap->shared_tree());
  }
};
const WallWorld& World() {
  static const WallWorld* w = new WallWorld();
  return *w;
}

class CheckerContract : public ::testing::TestWithParam<const char*> {
 protected:
  std::shared_ptr<const SphereChecker> Environment() const {
    return std::string(GetParam()) == "esdf" ? World().esdf : World().fcl;
  }
};

// A free sphere of radius 0.15 m: states whose exact clearance exceeds one voxel diagonal are
// valid, states whose sphere reaches a voxel diagonal into the wall are not, for both maps.
TEST_P(CheckerContract, FreeSphereStatesAgreeWithTheGeometryAwayFromSurfaces) {
  auto drone = RobotModel::FreeSphere(0.15, Eigen::Vector3d(-1.5, -1.5, -1.5), Eigen::Vector3d(1.5, 1.5, 1.5));
  auto checker = RobotChecker::Create(drone, nullptr, Environment(), CheckerConfig{});
  ASSERT_TRUE(checker.has_value()) << checker.error().ToString();
  auto scratch = (*checker)->NewScratch();
  const float kBand = std::sqrt(3.0f) * kVoxel;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.2, 1.2);
  int decided = 0;
  for (int i = 0; i < 3000; ++i) {
    const double q[3] = {u(rng), u(rng), u(rng)};
    const float truth = World().scene.SignedDistance(Eigen::Vector3d(q[0], q[1], q[2]).cast<float>()) - 0.15f;
    const StateReport r = (*checker)->CheckState(q, scratch.get());
    if (truth > kBand) {
      ++decided;
      EXPECT_TRUE(r.valid()) << GetParam() << " at " << q[0] << " " << q[1] << " " << q[2] << " clearance " << truth;
    } else if (truth < -kBand) {
      ++decided;
      EXPECT_FALSE(r.valid()) << GetParam() << " at " << q[0] << " " << q[1] << " " << q[2];
    }
  }
  EXPECT_GT(decided, 2000);
  // The early-exit check gives the same answers as the full report.
  for (int i = 0; i < 2000; ++i) {
    const double q[3] = {u(rng), u(rng), u(rng)};
    ASSERT_EQ((*checker)->IsValid(q, scratch.get()), (*checker)->CheckState(q, scratch.get()).valid());
  }
  const double outside[3] = {2.0, 0.0, 0.0};
  EXPECT_EQ((*checker)->CheckState(outside, scratch.get()).verdict, Verdict::kOutOfBounds);
  const double nan[3] = {NAN, 0.0, 0.0};
  EXPECT_EQ((*checker)->CheckState(nan, scratch.get()).verdict, Verdict::kOutOfBounds);
}

TEST_P(CheckerContract, DiscreteMotionsThroughTheWallAreRefused) {
  auto drone = RobotModel::FreeSphere(0.15, Eigen::Vector3d(-1.5, -1.5, -1.5), Eigen::Vector3d(1.5, 1.5, 1.5));
  auto checker = *RobotChecker::Create(drone, nullptr, Environment(), CheckerConfig{});
  auto scratch = checker->NewScratch();
  const double a[3] = {0.3, 0, 0}, through[3] = {1.4, 0, 0}, beside[3] = {0.3, 0.6, 0.3};
  const MotionReport blocked = checker->CheckMotionDiscrete(a, through, scratch.get());
  EXPECT_FALSE(blocked.valid);
  // The sphere first touches the wall at x = 0.75: the last valid state is just before.
  EXPECT_NEAR(0.3 + 1.1 * blocked.last_valid_fraction, 0.75, 0.02 + std::sqrt(3.0) * kVoxel);
  EXPECT_TRUE(checker->CheckMotionDiscrete(a, beside, scratch.get()).valid);
}

// The batches the planning service answers with: a trajectory's first invalid waypoint and why,
// motions each as the single check (a motion from an invalid start is invalid), the deadline.
TEST_P(CheckerContract, TrajectoriesAndMotionBatchesAreTheSingleChecks) {
  auto drone = RobotModel::FreeSphere(0.15, Eigen::Vector3d(-1.5, -1.5, -1.5), Eigen::Vector3d(1.5, 1.5, 1.5));
  auto checker = *RobotChecker::Create(drone, nullptr, Environment(), CheckerConfig{});
  auto scratch = checker->NewScratch();
  const std::vector<double> a = {0.3, 0, 0}, beside = {0.3, 0.6, 0.3}, through = {1.4, 0, 0}, inside = {1.0, 0, 0};
  auto pack = [](std::initializer_list<std::vector<double>> states) {
    std::vector<double> q;
    for (const auto& s : states) q.insert(q.end(), s.begin(), s.end());
    return q;
  };
  // The octree has no clearance: it certifies no motion and measures none.
  const bool clearance = Environment()->capabilities().clearance;
  for (bool certified : {false, true}) {
    if (certified && !clearance) continue;
    SCOPED_TRACE(certified ? "certified" : "discrete");
    const std::vector<double> ok = pack({a, beside});
    Expected<TrajectoryReport> good = CheckTrajectory(*checker, ok.data(), 2, certified, Deadline::Never(), "t");
    ASSERT_TRUE(good.has_value()) << good.error().ToString();
    EXPECT_TRUE(good->valid);
    EXPECT_EQ(good->first_invalid, -1);
    EXPECT_EQ(good->verdict, Verdict::kValid);
    EXPECT_EQ(good->min_clearance_m, MinClearanceAlongPath(*checker, {a, beside}, checker->config().motion_resolution));
    if (clearance) {
      EXPECT_GT(good->min_clearance_m, 0.0f);
    }
    const std::vector<double> bad = pack({a, beside, through});
    Expected<TrajectoryReport> crossing = CheckTrajectory(*checker, bad.data(), 3, certified, Deadline::Never(), "t");
    ASSERT_TRUE(crossing.has_value());
    EXPECT_FALSE(crossing->valid);
    EXPECT_EQ(crossing->first_invalid, 2);
    EXPECT_EQ(crossing->verdict, Verdict::kEnvironment);
    if (clearance) {
      EXPECT_LT(crossing->min_clearance_m, 0.0f);
    }
    const std::vector<double> starts_inside = pack({inside, a});
    Expected<TrajectoryReport> from_inside =
        CheckTrajectory(*checker, starts_inside.data(), 2, certified, Deadline::Never(), "t");
    ASSERT_TRUE(from_inside.has_value());
    EXPECT_EQ(from_inside->first_invalid, 0);
    EXPECT_EQ(from_inside->verdict, Verdict::kEnvironment);
    Expected<TrajectoryReport> late = CheckTrajectory(*checker, bad.data(), 3, certified, Deadline::In(0.0), "late");
    ASSERT_FALSE(late.has_value());
    EXPECT_EQ(late.error().code(), StatusCode::kDeadlineExceeded);

    const std::vector<double> from = pack({a, a, inside, a}), to = pack({through, beside, beside, beside});
    Expected<std::vector<MotionReport>> batch =
        CheckMotionBatch(*checker, from.data(), to.data(), 4, certified, 2, Deadline::Never(), "m");
    ASSERT_TRUE(batch.has_value()) << batch.error().ToString();
    ASSERT_EQ(batch->size(), 4u);
    for (size_t i : {size_t{0}, size_t{1}, size_t{3}}) {
      const MotionReport single = certified ? checker->CheckMotionCertified(&from[3 * i], &to[3 * i], scratch.get())
                                            : checker->CheckMotionDiscrete(&from[3 * i], &to[3 * i], scratch.get());
      EXPECT_EQ((*batch)[i].valid, single.valid) << i;
      EXPECT_EQ((*batch)[i].last_valid_fraction, single.last_valid_fraction) << i;
      EXPECT_EQ((*batch)[i].states_checked, single.states_checked + 1) << i;  // and its start
    }
    EXPECT_FALSE((*batch)[0].valid);
    EXPECT_TRUE((*batch)[1].valid);
    EXPECT_FALSE((*batch)[2].valid);  // its start is in the wall
    EXPECT_EQ((*batch)[2].states_checked, 1u);
    EXPECT_FALSE(CheckMotionBatch(*checker, from.data(), to.data(), 4, certified, 2, Deadline::In(0.0), "m"));
    if (certified) {
      EXPECT_TRUE(MotionsCertified(*checker, {a, beside}, Deadline::Never()));
    }
  }
  EXPECT_FALSE(MotionsCertified(*checker, {a, beside, through}, Deadline::Never()));
  // The spheres at states: the free sphere's centre is its state.
  const std::vector<double> q = pack({a, beside});
  const std::vector<float> spheres = SpheresAtStates(drone, q.data(), 2);
  ASSERT_EQ(spheres.size(), 8u);
  EXPECT_FLOAT_EQ(spheres[4], 0.3f);
  EXPECT_FLOAT_EQ(spheres[5], 0.6f);
  EXPECT_FLOAT_EQ(spheres[6], 0.3f);
  EXPECT_FLOAT_EQ(spheres[7], 0.15f);
  EXPECT_EQ(SpheresAtStates(drone, {a, beside}), spheres);  // the same from waypoints
}

// A three-joint arm reaching the wall (defined below).
std::shared_ptr<RobotModel> ReachingArm();

// The batch call (kinematics eight states at a time) reports each state as CheckState does, over
// a count that is no multiple of eight, with states outside the limits and NaNs among them; the
// arm reaches the wall and folds onto its turret.
TEST_P(CheckerContract, BatchReportsAreEachStatesReport) {
  auto arm = ReachingArm();
  auto self = SelfCollision::FromSampling(*arm, 2000, 3);
  auto checker = *RobotChecker::Create(arm, self, Environment(), CheckerConfig{});
  auto scratch = checker->NewScratch();
  std::mt19937 rng(23);
  constexpr size_t kStates = 1003;
  std::vector<double> q(kStates * 3);
  for (size_t s = 0; s < kStates; ++s) {
    for (int j = 0; j < 3; ++j) {
      const Joint& joint = arm->joints()[j];
      q[s * 3 + j] = std::uniform_real_distribution<double>(joint.lower, joint.upper)(rng);
    }
  }
  q[5 * 3 + 1] = 2.0;   // beyond the shoulder's limit
  q[17 * 3 + 2] = NAN;  // not a number
  std::vector<StateReport> batch(kStates);
  checker->CheckStates(q.data(), kStates, scratch.get(), batch.data());
  int verdicts[4] = {0, 0, 0, 0};
  for (size_t s = 0; s < kStates; ++s) {
    const StateReport one = checker->CheckState(&q[s * 3], scratch.get());
    ASSERT_EQ(batch[s].verdict, one.verdict) << GetParam() << " state " << s;
    ASSERT_EQ(batch[s].worst_sphere, one.worst_sphere) << GetParam() << " state " << s;
    ASSERT_EQ(batch[s].unbounded, one.unbounded) << GetParam() << " state " << s;
    if (std::isnan(one.min_clearance_m)) {
      ASSERT_TRUE(std::isnan(batch[s].min_clearance_m)) << GetParam() << " state " << s;
    } else {
      ASSERT_EQ(batch[s].min_clearance_m, one.min_clearance_m) << GetParam() << " state " << s;
    }
    ++verdicts[static_cast<int>(one.verdict)];
  }
  EXPECT_EQ(verdicts[static_cast<int>(Verdict::kOutOfBounds)], 2);
  EXPECT_GT(verdicts[static_cast<int>(Verdict::kValid)], 100);
  EXPECT_GT(verdicts[static_cast<int>(Verdict::kSelfCollision)], 10);
  EXPECT_GT(verdicts[static_cast<int>(Verdict::kEnvironment)], 10);
}

// Discrete motions (eight steps per kinematics batch) stop where IsValid, step by step, first
// refuses a state, with the same counts; some motions leave the joint limits on the way.
TEST_P(CheckerContract, DiscreteMotionsAreStepByStepValidity) {
  auto arm = ReachingArm();
  auto self = SelfCollision::FromSampling(*arm, 2000, 3);
  CheckerConfig config;
  config.motion_resolution = 0.013;
  auto checker = *RobotChecker::Create(arm, self, Environment(), config);
  auto scratch = checker->NewScratch();
  auto reference = checker->NewScratch();
  std::mt19937 rng(31);
  int refused = 0, free = 0;
  for (int m = 0; m < 300; ++m) {
    double a[3], b[3];
    for (int j = 0; j < 3; ++j) {
      const Joint& joint = arm->joints()[j];
      a[j] = std::uniform_real_distribution<double>(joint.lower, joint.upper)(rng);
      b[j] = a[j] + std::uniform_real_distribution<double>(-0.8, 0.8)(rng);  // may leave the limits
    }
    const MotionReport r = checker->CheckMotionDiscrete(a, b, scratch.get());
    double longest = 0.0;
    for (int j = 0; j < 3; ++j) longest = std::max(longest, std::abs(b[j] - a[j]));
    const int steps = std::max(1, static_cast<int>(std::ceil(longest / config.motion_resolution)));
    int k = 1;
    for (; k <= steps; ++k) {
      double q[3];
      for (int j = 0; j < 3; ++j) q[j] = a[j] + static_cast<double>(k) / steps * (b[j] - a[j]);
      if (!checker->IsValid(q, reference.get())) break;
    }
    ASSERT_EQ(r.valid, k > steps) << GetParam() << " motion " << m;
    ASSERT_EQ(r.states_checked, static_cast<size_t>(std::min(k, steps))) << GetParam() << " motion " << m;
    ASSERT_EQ(r.last_valid_fraction, r.valid ? 1.0 : static_cast<double>(k - 1) / steps)
        << GetParam() << " motion " << m;
    refused += !r.valid;
    free += r.valid;
  }
  EXPECT_GT(refused, 30);
  EXPECT_GT(free, 30);
}

INSTANTIATE_TEST_SUITE_P(BothMaps, CheckerContract, ::testing::Values("esdf", "fcl_octree"));

// A three-joint arm (yaw, shoulder, elbow) on a 0.4 m turret, with a 0.35 m upper arm and a 0.7 m
// forearm that folds back across the turret.
constexpr const char* kReachingArm = R"(<?xml version="1.0"?>
<robot name="reacher">
  <link name="base"/>
  <link name="turret"><collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.08" length="0.4"/></geometry></collision></link>
  <link name="upper"><collision><origin xyz="0.175 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.06" length="0.35"/></geometry></collision></link>
  <link name="fore"><collision><origin xyz="0.35 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.7"/></geometry></collision></link>
  <joint name="yaw" type="revolute"><parent link="base"/><child link="turret"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="1" velocity="1"/></joint>
  <joint name="shoulder" type="revolute"><parent link="turret"/><child link="upper"/><origin xyz="0 0 0.4"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0.35 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3.0" upper="3.0" effort="1" velocity="1"/></joint>
</robot>)";

std::shared_ptr<RobotModel> ReachingArm() {
  auto arm = RobotModel::FromUrdf(kReachingArm);
  EXPECT_TRUE(arm.has_value()) << arm.error().ToString();
  auto fitted = (*arm)->WithFittedSpheres(6, nullptr);
  EXPECT_TRUE(fitted.has_value());
  return *fitted;
}

// Certified checks never accept a segment that dense sampling (1 mm joint steps) finds in
// collision, with exact distances; and they accept most segments that are free. Segments step at
// most max_step per joint from a random state, or join two random states of `box` (per joint).
void ExpectCertifiedIsSound(std::shared_ptr<RobotModel> robot, std::shared_ptr<const SelfCollision> self,
                            const Scene& scene, double max_step, int segments, int min_colliding = 0,
                            const std::vector<std::pair<double, double>>& box = {}) {
  auto exact = std::make_shared<SceneSphereChecker>(scene);
  CheckerConfig config;
  config.motion_resolution = 1e-3;
  auto checker = *RobotChecker::Create(robot, self, exact, config);
  auto scratch = checker->NewScratch();
  std::mt19937 rng(17);
  const int n = robot->num_joints();
  int free_segments = 0, certified = 0, tested = 0;
  std::vector<double> a(n), b(n);
  for (int attempt = 0; tested < segments; ++attempt) {
    ASSERT_LT(attempt, 100 * segments) << "too few valid states to test with";
    for (int j = 0; j < n; ++j) {
      const Joint& joint = robot->joints()[j];
      if (!box.empty()) {
        a[j] = std::uniform_real_distribution<double>(box[j].first, box[j].second)(rng);
        b[j] = std::uniform_real_distribution<double>(box[j].first, box[j].second)(rng);
        continue;
      }
      a[j] = std::uniform_real_distribution<double>(joint.lower, joint.upper)(rng);
      b[j] =
          std::clamp(a[j] + std::uniform_real_distribution<double>(-max_step, max_step)(rng), joint.lower, joint.upper);
    }
    if (!checker->CheckState(a.data(), scratch.get()).valid() ||
        !checker->CheckState(b.data(), scratch.get()).valid()) {
      continue;
    }
    ++tested;
    const bool dense = checker->CheckMotionDiscrete(a.data(), b.data(), scratch.get()).valid;
    const MotionReport report = checker->CheckMotionCertified(a.data(), b.data(), scratch.get());
    const bool cert = report.valid;
    // What earlier motions left in the scratch changes nothing: a fresh one gives the same report.
    const MotionReport fresh = checker->CheckMotionCertified(a.data(), b.data(), checker->NewScratch().get());
    ASSERT_EQ(fresh.valid, cert) << "segment " << tested;
    ASSERT_EQ(fresh.states_checked, report.states_checked) << "segment " << tested;
    ASSERT_EQ(fresh.last_valid_fraction, report.last_valid_fraction) << "segment " << tested;
    if (cert) {
      ASSERT_TRUE(dense) << "a certified segment collides (segment " << tested << ")";
      ++certified;
    }
    free_segments += dense;
  }
  EXPECT_GT(certified, free_segments * 8 / 10) << certified << " of " << free_segments << " free segments certified";
  EXPECT_GE(tested - free_segments, min_colliding) << "too few colliding segments to test with";
}

TEST(CertifiedMotion, NeverAcceptsACollidingSegmentForTheFreeSphere) {
  Scene scene;
  scene.Add(Primitive::Box({0.0f, 0.0f, 0.0f}, {0.2f, 0.6f, 0.6f}));
  scene.Add(Primitive::Sphere({0.6f, 0.5f, 0.2f}, 0.25f));
  auto drone = RobotModel::FreeSphere(0.1, Eigen::Vector3d(-1, -1, -1), Eigen::Vector3d(1, 1, 1));
  ExpectCertifiedIsSound(drone, nullptr, scene, 0.8, 400);
}

TEST(CertifiedMotion, NeverAcceptsACollidingSegmentForAThreeJointArm) {
  auto arm = RobotModel::FromUrdf(kReachingArm);
  ASSERT_TRUE(arm.has_value()) << arm.error().ToString();
  auto fitted = (*arm)->WithFittedSpheres(6, nullptr);
  ASSERT_TRUE(fitted.has_value());
  Scene scene;
  scene.Add(Primitive::Box({0.7f, 0.0f, 0.3f}, {0.05f, 0.5f, 0.3f}));
  auto self = SelfCollision::FromSampling(**fitted, 2000, 3);  // the turret against the forearm
  ASSERT_FALSE(self->sphere_pairs().empty());
  ExpectCertifiedIsSound(*fitted, self, scene, 1.0, 400);
}

// The sphere travel bounds certified motions rest on (from the joints' axis distances at both
// ends and the lever arms of the joints beyond) are never below the path a sphere really takes.
// How far each sphere's centre travels along the straight joint-space line a → b (in `steps`
// pieces: a lower bound of the true length that converges to it).
std::vector<double> SpherePathLengths(Kinematics* k, const std::vector<double>& a, const std::vector<double>& b,
                                      int steps) {
  const size_t n = a.size(), count = k->model().spheres().size();
  std::vector<double> path(count, 0.0), q(n);
  std::vector<Eigen::Vector3d> last(count);
  for (int t = 0; t <= steps; ++t) {
    for (size_t j = 0; j < n; ++j) q[j] = a[j] + (b[j] - a[j]) * t / steps;
    k->Update(q.data());
    for (size_t i = 0; i < count; ++i) {
      const Eigen::Vector3d p = k->sphere_center(static_cast<int>(i));
      if (t > 0) path[i] += (p - last[i]).norm();
      last[i] = p;
    }
  }
  return path;
}

void ExpectTravelBoundsHold(std::shared_ptr<RobotModel> robot, int motions) {
  Scene far;  // nothing to collide with: every motion is certified, its bounds computed
  far.Add(Primitive::Box({50.0f, 0.0f, 0.0f}, {0.1f, 0.1f, 0.1f}));
  auto checker = *RobotChecker::Create(robot, nullptr, std::make_shared<SceneSphereChecker>(far), CheckerConfig{});
  auto s = checker->NewScratch();
  Kinematics k(robot);
  std::mt19937 rng(29);
  const int n = robot->num_joints();
  std::vector<double> a(n), b(n), q(n);
  double tightest = 0.0;
  for (int m = 0; m < motions; ++m) {
    for (int j = 0; j < n; ++j) {
      a[j] = std::uniform_real_distribution<double>(robot->joints()[j].lower, robot->joints()[j].upper)(rng);
      b[j] = std::uniform_real_distribution<double>(robot->joints()[j].lower, robot->joints()[j].upper)(rng);
    }
    ASSERT_TRUE(checker->CheckMotionCertified(a.data(), b.data(), s.get()).valid);
    const std::vector<double> path = SpherePathLengths(&k, a, b, 2000);
    for (size_t i = 0; i < path.size(); ++i) {
      ASSERT_LE(path[i], s->travel[i] * (1 + 1e-9) + 1e-9) << "motion " << m << " sphere " << i;
      if (s->travel[i] > 0) tightest = std::max(tightest, path[i] / s->travel[i]);
    }
  }
  EXPECT_GT(tightest, 0.5);  // and they are not loose everywhere
}

TEST(CertifiedMotion, TravelBoundsAreNeverBelowTheSpheresPaths) {
  auto arm = RobotModel::FromUrdf(kReachingArm);
  ASSERT_TRUE(arm.has_value());
  ExpectTravelBoundsHold(*(*arm)->WithFittedSpheres(6, nullptr), 300);
  CLEARANCE_REQUIRE_SHARED("robots/franka_panda/vamp/panda_spherized.urdf");  // the Panda part
  ExpectTravelBoundsHold(
      *RobotModel::FromUrdfFile(testing::SharedDir() + "/robots/franka_panda/vamp/panda_spherized.urdf"), 100);
}

// The default planner range: along a joint-space step of JointLengthForTravel(d) in any direction,
// from any state, no sphere's path is longer than d.
void ExpectJointLengthBoundsTravel(std::shared_ptr<RobotModel> robot, double travel_m, int steps) {
  Scene far;
  far.Add(Primitive::Box({50.0f, 0.0f, 0.0f}, {0.1f, 0.1f, 0.1f}));
  auto checker = *RobotChecker::Create(robot, nullptr, std::make_shared<SceneSphereChecker>(far), CheckerConfig{});
  const double length = checker->JointLengthForTravel(travel_m);
  ASSERT_TRUE(std::isfinite(length) && length > 0.0);
  Kinematics k(robot);
  std::mt19937 rng(31);
  std::normal_distribution<double> normal;
  const int n = robot->num_joints();
  std::vector<double> a(n), dir(n), q(n);
  double longest = 0.0;
  for (int m = 0; m < steps; ++m) {
    double norm = 0.0;
    for (int j = 0; j < n; ++j) {
      a[j] = std::uniform_real_distribution<double>(robot->joints()[j].lower, robot->joints()[j].upper)(rng);
      dir[j] = normal(rng);
      norm += dir[j] * dir[j];
    }
    // Mostly random directions; every fifth one along a single joint, the worst case for the bound.
    if (m % 5 == 4) {
      std::fill(dir.begin(), dir.end(), 0.0);
      dir[m / 5 % n] = 1.0;
      norm = 1.0;
    }
    norm = std::sqrt(norm);
    for (int j = 0; j < n; ++j) q[j] = a[j] + dir[j] / norm * length;
    const std::vector<double> path = SpherePathLengths(&k, a, q, 400);
    for (size_t i = 0; i < path.size(); ++i) {
      ASSERT_LE(path[i], travel_m * (1 + 1e-9)) << "step " << m << " sphere " << i;
      longest = std::max(longest, path[i]);
    }
  }
  EXPECT_GT(longest, 0.25 * travel_m) << "the range is far shorter than the travel needs";
}

TEST(RobotChecker, TheDefaultRangeMovesNoSphereFartherThanItsTravel) {
  auto arm = RobotModel::FromUrdf(kReachingArm);
  ASSERT_TRUE(arm.has_value());
  ExpectJointLengthBoundsTravel(*(*arm)->WithFittedSpheres(6, nullptr), 0.5, 200);
  auto drone = RobotModel::FreeSphere(0.1, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  ExpectJointLengthBoundsTravel(drone, 0.5, 50);
  for (const char* urdf : {"robots/franka_panda/vamp/panda_spherized.urdf", "robots/fetch/fetch_spherized.urdf",
                           "robots/baxter/baxter_spherized.urdf"}) {
    CLEARANCE_REQUIRE_SHARED(urdf);
    SCOPED_TRACE(urdf);
    ExpectJointLengthBoundsTravel(*RobotModel::FromUrdfFile(testing::SharedDir() + "/" + urdf), 0.5, 60);
  }
}

// A probe on an x-y gantry over a post at the origin: the probe's sphere against the post's
// (links two joints apart) is the only self-collision pair, and straight motions across the
// gantry pass through the post from states where the two are far apart.
TEST(CertifiedMotion, NeverAcceptsASelfCollidingSegment) {
  auto gantry = RobotModel::FromUrdf(testing::kGantryUrdf);
  ASSERT_TRUE(gantry.has_value()) << gantry.error().ToString();
  auto self = SelfCollision::AllPairs(**gantry);
  ASSERT_EQ(self->sphere_pairs().size(), 2u);
  Scene far;  // nothing else to collide with
  far.Add(Primitive::Box({5.0f, 0.0f, 0.0f}, {0.1f, 0.1f, 0.1f}));
  ExpectCertifiedIsSound(*gantry, self, far, 2.0, 400, 40);
}

TEST(CertifiedMotion, NeverAcceptsACollidingSegmentForThePanda) {
  CLEARANCE_REQUIRE_SHARED("robots/franka_panda/vamp/panda_spherized.urdf");
  const std::string dir = testing::SharedDir() + "/robots/franka_panda/vamp/";
  auto panda = *RobotModel::FromUrdfFile(dir + "panda_spherized.urdf");
  auto srdf = SrdfModel::Parse(*panda, testing::ReadFile(dir + "panda.srdf"));
  ASSERT_TRUE(srdf.has_value()) << srdf.error().ToString();
  auto self = SelfCollision::FromSrdf(*panda, *srdf);
  Scene scene;
  scene.Add(Primitive::Box({0.5f, 0.0f, 0.3f}, {0.05f, 0.4f, 0.3f}));   // a wall in front
  scene.Add(Primitive::Box({0.0f, 0.0f, -0.1f}, {1.0f, 1.0f, 0.04f}));  // a table 6 cm under the base
  ExpectCertifiedIsSound(panda, self, scene, 0.3, 150);
}

// Under "unknown is free", a state inside the wall's unobserved interior is valid, but its
// unknown distance bounds no perceived obstacle: a motion from it out through the wall's observed
// face must be refused (checked discretely), not certified; motions in observed space still are.
TEST(CertifiedMotion, UnobservedEndsUnderUnknownFreeAreCheckedDiscretely) {
  auto drone = RobotModel::FreeSphere(0.05, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  CheckerConfig config;
  config.unknown = UnknownPolicy::kFree;
  auto checker = RobotChecker::Create(drone, nullptr, World().esdf, config);
  ASSERT_TRUE(checker.has_value()) << checker.error().ToString();
  auto s = (*checker)->NewScratch();
  const double inside[3] = {1.08, 0.0, 0.0}, outside[3] = {0.6, 0.0, 0.0};
  const StateReport in = (*checker)->CheckState(inside, s.get());
  ASSERT_TRUE(in.valid());
  EXPECT_TRUE(in.unbounded);
  EXPECT_FALSE((*checker)->CheckState(outside, s.get()).unbounded);
  EXPECT_FALSE((*checker)->CheckMotionCertified(outside, inside, s.get()).valid);
  EXPECT_FALSE((*checker)->CheckMotionCertified(inside, outside, s.get()).valid);
  EXPECT_FALSE((*checker)->CheckMotionDiscrete(outside, inside, s.get()).valid);
  const double a[3] = {0.0, -0.5, 0.0}, b[3] = {0.0, 0.5, 0.0};
  const MotionReport free = (*checker)->CheckMotionCertified(a, b, s.get());
  EXPECT_TRUE(free.valid);
  EXPECT_LT(free.states_checked, 20u);  // certified in a few bisections, not sampled every 1 cm
  // A map that perceives nothing: the known obstacles' distance bounds everything, so motions
  // through unknown space are certified, and the one through the known wall is refused.
  auto obstacles = std::make_shared<KnownObstacles>();
  ASSERT_TRUE(obstacles->Set("wall", Primitive::Box({1.0f, 0.0f, 0.0f}, {0.1f, 0.8f, 0.8f})).ok());
  auto known = std::make_shared<CombinedField>(
      std::make_shared<EsdfField>(std::make_shared<const EsdfLayer>(kVoxel), 2.0f), obstacles);
  auto known_checker =
      RobotChecker::Create(drone, nullptr, std::make_shared<DistanceFieldSphereChecker>(known), config);
  ASSERT_TRUE(known_checker.has_value());
  EXPECT_FALSE((*known_checker)->CheckState(a, s.get()).unbounded);
  const MotionReport known_free = (*known_checker)->CheckMotionCertified(a, b, s.get());
  EXPECT_TRUE(known_free.valid);
  EXPECT_LT(known_free.states_checked, 20u);
  const double before[3] = {0.6, 0.0, 0.0}, behind[3] = {1.4, 0.0, 0.0};
  EXPECT_FALSE((*known_checker)->CheckMotionCertified(before, behind, s.get()).valid);
}

// An object whose inside no view saw, seen as a rind thinner than a motion step: under "unknown
// is free" the ball's unobserved inside (|p| < 0.3) is free, its observed rind (0.3 to 0.302 for
// the 5 mm drone) is not. Exact clearances, unbounded inside.
class UnobservedBall final : public SphereChecker {
 public:
  SphereCheck Check(const Sphere& s, float margin_m, UnknownPolicy unknown) const override {
    SphereCheck c;
    const float d = s.head<3>().norm();
    if (d < 0.3f) {
      c.clearance_m = std::numeric_limits<float>::infinity();
      c.free = unknown == UnknownPolicy::kFree;
      return c;
    }
    c.state = Observation::kObserved;
    c.clearance_m = d - 0.297f - s.w();
    c.free = c.clearance_m > margin_m;
    return c;
  }
  SphereCheckerCapabilities capabilities() const override { return {true, false, false}; }
};

// Where certification cannot bound (a sub-segment with an unobserved end) it samples the states
// the discrete check of the whole motion samples: a certified motion is never one the discrete
// check refuses (the planner re-checks its path discretely). Chords
// through the ball, whose midpoint falls inside it, sample sub-segments that start at observed
// states and cross the thin rind.
TEST(CertifiedMotion, RefusesWhatTheDiscreteCheckRefusesUnderUnknownFree) {
  auto drone = RobotModel::FreeSphere(0.005, Eigen::Vector3d(-1, -1, -1), Eigen::Vector3d(1, 1, 1));
  CheckerConfig config;
  config.unknown = UnknownPolicy::kFree;
  auto checker = *RobotChecker::Create(drone, nullptr, std::make_shared<UnobservedBall>(), config);
  auto s = checker->NewScratch();
  std::mt19937 rng(5);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> u(0.32, 0.7);
  int certified = 0, refused = 0, grazing = 0;
  for (int m = 0; m < 4000; ++m) {
    Eigen::Vector3d da(g(rng), g(rng), g(rng)), db(g(rng), g(rng), g(rng));
    const Eigen::Vector3d pa = da.normalized() * u(rng), pb = db.normalized() * u(rng);
    const double a[3] = {pa.x(), pa.y(), pa.z()}, b[3] = {pb.x(), pb.y(), pb.z()};
    ASSERT_TRUE(checker->IsValid(a, s.get()) && checker->IsValid(b, s.get()));
    const bool cert = checker->CheckMotionCertified(a, b, s.get()).valid;
    const bool discrete = checker->CheckMotionDiscrete(a, b, s.get()).valid;
    if (cert) {
      ASSERT_TRUE(discrete) << "certified, refused discretely: " << pa.transpose() << " -> " << pb.transpose();
    }
    certified += cert;
    refused += !discrete;
    grazing += !cert && discrete;  // certification refuses a rind the steps jump over: allowed
  }
  EXPECT_GT(certified, 400);
  EXPECT_GT(refused, 400);
  EXPECT_LT(grazing, refused) << certified << " certified, " << refused << " refused";
}

// The compact copy bounds clearances by regions where a caller needs no exact value (validity,
// clearances beyond what a certified segment needs); every answer must stay the one exact
// clearances give: reports, validity, and certified motions to the number of states checked.
// Every sphere of every state along `path` (each segment sampled finely), against the exact field:
// its clearance never falls below min(margin, its clearance at path[0]) by more than half the
// escape step; no state self-collides; the last state is valid.
void ExpectEscapeHolds(const testing::AnalyticWorld& world, const std::vector<std::vector<double>>& path,
                       const RobotChecker::EscapeOptions& options, const std::string& what) {
  const RobotChecker& checker = *world.checker;
  const RobotModel& robot = checker.model();
  const size_t spheres = robot.spheres().size();
  const float margin = checker.config().margin_m;
  Kinematics k(checker.shared_model());
  std::vector<SphereCheck> checks(spheres);
  auto clearances = [&](const std::vector<double>& q) {
    k.Update(q.data());
    CheckSpheres(*world.field, k.spheres(), margin, UnknownPolicy::kFree, Interpolation::kTrilinear, checks, false);
    std::vector<float> c(spheres);
    for (size_t i = 0; i < spheres; ++i) c[i] = checks[i].clearance_m;
    return c;
  };
  ASSERT_FALSE(path.empty()) << what;
  const std::vector<float> start = clearances(path.front());
  auto scratch = checker.NewScratch();
  ASSERT_TRUE(checker.CheckState(path.back().data(), scratch.get()).valid()) << what << ": ends at an invalid state";
  const int n = robot.num_joints();
  std::vector<double> q(n);
  for (size_t s = 1; s < path.size(); ++s) {
    constexpr int kSamples = 400;
    for (int t = 0; t <= kSamples; ++t) {
      for (int j = 0; j < n; ++j) q[j] = path[s - 1][j] + (path[s][j] - path[s - 1][j]) * t / kSamples;
      const std::vector<float> c = clearances(q);
      for (size_t i = 0; i < spheres; ++i) {
        ASSERT_GE(c[i], std::min(margin, start[i]) - 0.5f * options.step_m - 1e-5f)
            << what << ": sphere " << i << " comes closer, segment " << s << " at " << t << "/" << kSamples;
      }
      ASSERT_NE(checker.CheckState(q.data(), scratch.get()).verdict, Verdict::kSelfCollision) << what;
    }
  }
}

TEST(Escape, FreeSphereLeavesTheMarginAndShallowPenetrationsOnly) {
  auto drone = RobotModel::FreeSphere(0.1, Eigen::Vector3d(-2, -2, -2), Eigen::Vector3d(2, 2, 2));
  // A box and a ball close enough that escaping the box's face near the ball must not approach it.
  const testing::AnalyticWorld world(
      drone, {Primitive::Box({0.0f, 0.0f, 0.0f}, {0.2f, 0.2f, 0.2f}), Primitive::Sphere({0.62f, 0.2f, 0.0f}, 0.1f)},
      0.05f);
  auto scratch = world.checker->NewScratch();
  const RobotChecker::EscapeOptions options;
  // Within the margin of a face, of an edge, 1 cm and 1.9 cm inside, and between box and ball.
  const std::vector<std::vector<double>> refused = {
      {0.32, 0.0, 0.0}, {0.29, 0.29, 0.0}, {0.29, -0.1, 0.05}, {0.0, 0.281, 0.0}, {0.34, 0.2, 0.0}};
  for (const auto& q : refused) {
    const std::string what =
        "from (" + std::to_string(q[0]) + ", " + std::to_string(q[1]) + ", " + std::to_string(q[2]) + ")";
    ASSERT_EQ(world.checker->CheckState(q.data(), scratch.get()).verdict, Verdict::kEnvironment) << what;
    std::vector<std::vector<double>> path;
    const Status s = world.checker->Escape(q.data(), options, scratch.get(), &path);
    ASSERT_TRUE(s.ok()) << what << ": " << s.ToString();
    ASSERT_GE(path.size(), 2u) << what;
    EXPECT_EQ(path.front(), q) << what;
    ExpectEscapeHolds(world, path, options, what);
    EXPECT_LT(
        (Eigen::Map<const Eigen::Vector3d>(path.back().data()) - Eigen::Map<const Eigen::Vector3d>(q.data())).norm(),
        0.1)
        << what << ": a short way out";
  }
  // In a 40° wedge between two planes, just off its bisector: up one plane's gradient is towards
  // the other plane, so only short steps, alternating between the planes, keep both clear.
  {
    // The planes' normals 140° apart; the first along x, so that a step up its gradient moves the
    // sphere as far as the step allows (the lever-arm bound of a free sphere is the 1-norm).
    const float turn = 140.0f * static_cast<float>(M_PI) / 180.0f;
    const Vec3f n1(1.0f, 0.0f, 0.0f), n2(std::cos(turn), std::sin(turn), 0.0f);
    const testing::AnalyticWorld wedge(drone, {Primitive::Plane(n1, 0.0f), Primitive::Plane(n2, 0.0f)}, 0.05f);
    // Centre distances 0.13 and 0.13005 from the planes: clearances 3 cm and 3.005 cm.
    const double x = 0.13, y = (0.13005 - std::cos(turn) * x) / std::sin(turn);
    const std::vector<double> q = {x, y, 0.0};
    RobotChecker::EscapeOptions coarse = options;
    coarse.step_m = 0.002f;
    for (const bool straighten : {true, false}) {
      coarse.straighten = straighten;
      std::vector<std::vector<double>> path;
      const Status s = wedge.checker->Escape(q.data(), coarse, scratch.get(), &path);
      ASSERT_TRUE(s.ok()) << s.ToString();
      ExpectEscapeHolds(wedge, path, coarse, straighten ? "out of the wedge" : "out of the wedge, step by step");
      if (!straighten) {
        EXPECT_GT(path.size(), 10u);
      }
    }
  }
  // Deeper than max_depth_m: refused, naming the sphere and the depth; allowed with more depth.
  const std::vector<double> deep = {0.27, 0.0, 0.0};  // 3 cm inside
  std::vector<std::vector<double>> path;
  const Status s = world.checker->Escape(deep.data(), options, scratch.get(), &path);
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("sphere 0"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("inside an obstacle"), std::string::npos) << s.message();
  RobotChecker::EscapeOptions deeper = options;
  deeper.max_depth_m = 0.05f;
  ASSERT_TRUE(world.checker->Escape(deep.data(), deeper, scratch.get(), &path).ok());
  ExpectEscapeHolds(world, path, deeper, "from 3 cm inside");
  // A valid state is its own escape; bad options are named.
  const std::vector<double> free_q = {1.0, 1.0, 1.0};
  ASSERT_TRUE(world.checker->Escape(free_q.data(), options, scratch.get(), &path).ok());
  EXPECT_EQ(path, std::vector<std::vector<double>>{free_q});
  RobotChecker::EscapeOptions bad = options;
  bad.step_m = 0.0f;
  EXPECT_EQ(world.checker->Escape(refused[0].data(), bad, scratch.get(), &path).code(), StatusCode::kInvalidArgument);
  // Without gradients there is no way out to follow.
  auto exact = *RobotChecker::Create(drone, nullptr, std::make_shared<SceneSphereChecker>(Scene{}), CheckerConfig{});
  const Status none = exact->Escape(refused[0].data(), options, scratch.get(), &path);
  EXPECT_EQ(none.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(none.message().find("gradients"), std::string::npos) << none.message();
}

TEST(Escape, ArmStatesGrazingAWallAreLeftWithoutAnySphereComingCloser) {
  auto arm = ReachingArm();
  auto self = SelfCollision::FromSampling(*arm, 2000, 3);
  const testing::AnalyticWorld world(
      arm, {Primitive::Box({0.55f, 0.0f, 0.3f}, {0.05f, 0.5f, 0.3f}), Primitive::Sphere({0.3f, 0.35f, 0.6f}, 0.1f)},
      0.03f, self);
  auto scratch = world.checker->NewScratch();
  const RobotChecker::EscapeOptions options;
  std::mt19937 rng(5);
  int tried = 0, escaped = 0;
  std::vector<double> q(arm->num_joints());
  std::vector<std::vector<double>> path;
  for (int attempt = 0; tried < 40; ++attempt) {
    ASSERT_LT(attempt, 200000) << "too few grazing states";
    for (int j = 0; j < arm->num_joints(); ++j) {
      q[j] = std::uniform_real_distribution<double>(arm->joints()[j].lower, arm->joints()[j].upper)(rng);
    }
    const StateReport r = world.checker->CheckState(q.data(), scratch.get());
    if (r.verdict != Verdict::kEnvironment || r.min_clearance_m < -0.015f) continue;
    ++tried;
    const Status s = world.checker->Escape(q.data(), options, scratch.get(), &path);
    if (!s.ok()) {
      EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition) << s.ToString();
      continue;
    }
    ++escaped;
    EXPECT_EQ(path.front(), q);
    ExpectEscapeHolds(world, path, options, "state " + std::to_string(tried));
  }
  EXPECT_GE(escaped, 30) << "of " << tried;
}

TEST(RobotChecker, RegionBoundsChangeNoAnswer) {
  auto arm = RobotModel::FromUrdf(kReachingArm);
  ASSERT_TRUE(arm.has_value()) << arm.error().ToString();
  auto fitted = (*arm)->WithFittedSpheres(6, nullptr);
  ASSERT_TRUE(fitted.has_value()) << fitted.error().ToString();
  ASSERT_GE((*fitted)->spheres().size(), 8u);
  CheckerConfig config;
  config.margin_m = 0.02f;
  const auto exact_field =
      std::make_shared<DistanceFieldSphereChecker>(std::make_shared<EsdfField>(World().layer, 2.0f));
  const auto compact_field =
      std::make_shared<DistanceFieldSphereChecker>(std::make_shared<CompactEsdfField>(*World().layer, 2.0f));
  auto exact = *RobotChecker::Create(*fitted, nullptr, exact_field, config);
  auto compact = *RobotChecker::Create(*fitted, nullptr, compact_field, config);
  auto es = exact->NewScratch(), cs = compact->NewScratch();
  std::mt19937 rng(23);
  const int n = (*fitted)->num_joints();
  std::vector<double> a(n), b(n);
  size_t valid = 0, certified = 0, bisected = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    for (int j = 0; j < n; ++j) {
      const Joint& joint = (*fitted)->joints()[j];
      a[j] = std::uniform_real_distribution<double>(joint.lower, joint.upper)(rng);
      b[j] = std::clamp(a[j] + std::uniform_real_distribution<double>(-0.6, 0.6)(rng), joint.lower, joint.upper);
    }
    const StateReport want = exact->CheckState(a.data(), es.get());
    const StateReport got = compact->CheckState(a.data(), cs.get());
    ASSERT_EQ(got.verdict, want.verdict);
    ASSERT_EQ(got.min_clearance_m, want.min_clearance_m) << "trial " << trial;
    ASSERT_EQ(got.worst_sphere, want.worst_sphere);
    ASSERT_EQ(compact->IsValid(a.data(), cs.get()), want.valid());
    valid += want.valid();
    const MotionReport mw = exact->CheckMotionCertified(a.data(), b.data(), es.get());
    const MotionReport mg = compact->CheckMotionCertified(a.data(), b.data(), cs.get());
    ASSERT_EQ(mg.valid, mw.valid) << "trial " << trial;
    ASSERT_EQ(mg.states_checked, mw.states_checked) << "trial " << trial;
    ASSERT_EQ(mg.last_valid_fraction, mw.last_valid_fraction);
    certified += mw.valid;
    bisected += mw.states_checked > 3;
  }
  EXPECT_GT(valid, 600u);
  EXPECT_GT(certified, 300u);
  EXPECT_GT(bisected, 100u);
}

TEST(SelfCollision, SrdfDisablesItsPairsAndWarnsOfUnknownLinks) {
  CLEARANCE_REQUIRE_SHARED("robots/franka_panda/vamp/panda.srdf");
  const std::string dir = testing::SharedDir() + "/robots/franka_panda/vamp/";
  auto panda = *RobotModel::FromUrdfFile(dir + "panda_spherized.urdf");
  auto srdf = SrdfModel::Parse(*panda, testing::ReadFile(dir + "panda.srdf"));
  ASSERT_TRUE(srdf.has_value()) << srdf.error().ToString();
  auto self = SelfCollision::FromSrdf(*panda, *srdf);
  EXPECT_GT(self->disabled_link_pairs(), 10u);
  auto all = SelfCollision::AllPairs(*panda);
  EXPECT_LT(self->sphere_pairs().size(), all->sphere_pairs().size());
  // The "ready" pose is free of self-collision; folding the elbow fully back is not.
  Kinematics k(panda);
  const double ready[7] = {0, -0.785, 0, -2.356, 0, 1.571, 0.785};
  k.Update(ready);
  EXPECT_FALSE(self->InCollision(k));
  EXPECT_GT(self->MinDistance(k), 0.0);
  // A pair naming a link the model lacks is named in a warning and ignored (MoveIt's way): the
  // known pair beside it still counts.
  auto bad = SrdfModel::Parse(*panda,
                              "<robot name='panda'><disable_collisions link1='panda_link1' "
                              "link2='panda_elbow'/><disable_collisions link1='panda_link1' "
                              "link2='panda_link3'/></robot>");
  ASSERT_TRUE(bad.has_value()) << bad.error().ToString();
  ASSERT_EQ(bad->warnings.size(), 1u);
  EXPECT_NE(bad->warnings[0].find("'panda_elbow'"), std::string::npos) << bad->warnings[0];
  ASSERT_EQ(bad->disabled_link_pairs.size(), 1u);
  EXPECT_EQ(bad->disabled_link_pairs[0],
            std::make_pair(panda->FindLink("panda_link1"), panda->FindLink("panda_link3")));
  EXPECT_EQ(SelfCollision::FromSrdf(*panda, *bad)->disabled_link_pairs(),
            SelfCollision::FromSrdf(*panda, SrdfModel{})->disabled_link_pairs() + 1);
  auto malformed = SrdfModel::Parse(*panda, "<robot><disable_collisions link1='a'</robot>");
  ASSERT_FALSE(malformed.has_value());
  EXPECT_NE(malformed.error().message().find("line"), std::string::npos);
  // The culled test (link bounding spheres first) answers what every enabled pair answers, on
  // random states of which many are in self-collision, for the SRDF's pairs and for all pairs;
  // and each link pair's bound is below all its sphere pairs' distances (certified motions skip
  // the pairs of link pairs whose bound covers their travel).
  std::mt19937_64 rng(5);
  std::vector<double> q(panda->num_joints());
  for (const auto& pairs : {self, all}) {
    int colliding = 0, apart = 0;
    size_t covered = 0;
    for (const auto& lp : pairs->link_pairs()) covered += lp.pair_end - lp.pair_begin;
    ASSERT_EQ(covered, pairs->sphere_pairs().size());
    std::vector<float> bounds(pairs->link_pairs().size());
    for (int s = 0; s < 3000; ++s) {
      for (int j = 0; j < panda->num_joints(); ++j) {
        q[j] = std::uniform_real_distribution<double>(panda->joints()[j].lower, panda->joints()[j].upper)(rng);
      }
      k.Update(q.data());
      bool brute = false;
      for (const auto& [a, b] : pairs->sphere_pairs()) {
        const float r = k.sphere(a).w() + k.sphere(b).w();
        brute |= (k.sphere(a).head<3>() - k.sphere(b).head<3>()).squaredNorm() < r * r;
      }
      ASSERT_EQ(pairs->InCollision(k), brute) << s;
      colliding += brute;
      pairs->LinkPairBounds(k, bounds);
      for (size_t l = 0; l < bounds.size(); ++l) {
        const auto& lp = pairs->link_pairs()[l];
        ASSERT_GE(bounds[l], 0.0f);
        apart += bounds[l] > 0.0f;
        for (size_t p = lp.pair_begin; p < lp.pair_end; ++p) {
          const auto [a, b] = pairs->sphere_pairs()[p];
          ASSERT_EQ(panda->spheres()[a].link == lp.link_a ? panda->spheres()[b].link : panda->spheres()[a].link,
                    panda->spheres()[a].link == lp.link_a ? lp.link_b : lp.link_a);
          const float d = (k.sphere(a).head<3>() - k.sphere(b).head<3>()).norm() - k.sphere(a).w() - k.sphere(b).w();
          if (bounds[l] > 0.0f) {
            ASSERT_LE(bounds[l], d) << "link pair " << l << " state " << s;
          }
        }
      }
    }
    EXPECT_GT(colliding, 200);
    EXPECT_GT(apart, 3000);  // most link pairs are apart in most states
    // Eight lanes at a time (and a last batch of three), the same answers state by state.
    KinematicsBatch batch(panda);
    const int n = panda->num_joints();
    std::vector<double> states(KinematicsBatch::kLanes * size_t(n));
    int batch_hits = 0;
    for (int first = 0; first < 803; first += KinematicsBatch::kLanes) {
      const int lanes = std::min(KinematicsBatch::kLanes, 803 - first);
      for (int v = 0; v < lanes * n; ++v) {
        states[v] =
            std::uniform_real_distribution<double>(panda->joints()[v % n].lower, panda->joints()[v % n].upper)(rng);
      }
      batch.Update(states.data(), lanes);
      const uint32_t hits = pairs->CollidingLanes(batch, lanes);
      ASSERT_EQ(hits >> lanes, 0u);
      for (int lane = 0; lane < lanes; ++lane) {
        k.Update(&states[size_t(lane) * n]);
        ASSERT_EQ((hits >> lane) & 1, uint32_t{pairs->InCollision(k)}) << "state " << first + lane;
        batch_hits += (hits >> lane) & 1;
      }
    }
    EXPECT_GT(batch_hits, 50);
  }
  // Without an SRDF, sampling disables adjacent links and pairs never or always in contact.
  auto sampled = SelfCollision::FromSampling(*panda, 2000, 1);
  EXPECT_LT(sampled->sphere_pairs().size(), all->sphere_pairs().size());
  EXPECT_FALSE(sampled->InCollision(k));
}

}  // namespace
}  // namespace clearance::planning
