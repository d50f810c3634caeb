// One contract, every SphereChecker: the ESDF checker and the two occupancy baselines (OctoMap's
// own leaf search and FCL's OcTree) built from the same scans of one analytic scene.

#include <gtest/gtest.h>

#include <functional>
#include <random>

#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/esdf_integrator.h"
#include "clearance/mapping/occupancy/octree_checkers.h"
#include "support/perceived_room.h"
#include "support/test_support.h"

namespace clearance::occupancy {
namespace {

constexpr float kVoxel = 0.05f;

struct World {
  Scene scene;
  std::shared_ptr<const SphereChecker> esdf, octree, fcl;
  World() {
    scene.Add(Primitive::Sphere({0, 0, 0}, 0.35f));
    scene.Add(Primitive::Box({0.7f, 0.3f, 0}, {0.15f, 0.2f, 0.3f}));
    testing::AddClosedRoom(&scene, 2.3f);
    Expected<PerceivedMap> seen =
        testing::PerceiveClosedRoom(scene, {0.3f, 0, 0}, 1.6f, 16, kVoxel, /*surfaces_only=*/true);
    EXPECT_TRUE(seen.has_value()) << seen.error().ToString();
    std::unique_ptr<OccupancyMap> octomap = std::move(seen->occupancy);
    const std::shared_ptr<const EsdfLayer>& esdf_layer = seen->esdf;
    esdf = std::make_shared<DistanceFieldSphereChecker>(std::make_shared<EsdfField>(esdf_layer, 2.0f));
    octree = std::make_shared<OctreeSphereChecker>(octomap->shared_tree());
    fcl = std::make_shared<FclOctreeSphereChecker>(octomap->shared_tree());
    keep_map = std::move(octomap);
  }
  std::unique_ptr<OccupancyMap> keep_map;
};

const World& TheWorld() {
  static const World* w = new World();
  return *w;
}

using CheckerOf = std::function<const SphereChecker&(const World&)>;

class SphereCheckerContract : public ::testing::TestWithParam<std::pair<const char*, CheckerOf>> {};

// Away from surfaces (true clearance beyond one voxel diagonal of the margin), every checker
// agrees with the exact geometry; unknown centres follow the policy.
TEST_P(SphereCheckerContract, AgreesWithExactGeometryAwayFromSurfaces) {
  const World& w = TheWorld();
  const SphereChecker& checker = GetParam().second(w);
  std::mt19937 rng(21);
  std::uniform_real_distribution<float> u(-1.0f, 1.4f), r(0.03f, 0.3f);
  const float slack = std::sqrt(3.0f) * kVoxel;  // an occupancy cell or a voxel diagonal
  int agreed = 0;
  for (int i = 0; i < 3000; ++i) {
    const Sphere sphere(u(rng), u(rng) * 0.8f, u(rng) * 0.8f, r(rng));
    const float margin = 0.02f;
    const float truth = w.scene.SignedDistance(sphere.head<3>()) - sphere.w();
    const SphereCheck c = checker.Check(sphere, margin, UnknownPolicy::kOccupied);
    if (c.state == Observation::kUnknown) {
      ASSERT_FALSE(c.free);
      ASSERT_TRUE(checker.Check(sphere, margin, UnknownPolicy::kFree).free || truth < margin + slack);
      continue;
    }
    if (std::abs(truth - margin) < slack) continue;
    ASSERT_EQ(c.free, truth > margin) << GetParam().first << " sphere " << sphere.transpose() << " clearance " << truth;
    if (checker.capabilities().clearance && truth < 1.5f) {
      ASSERT_NEAR(c.clearance_m, truth, slack);
    }
    ++agreed;
  }
  EXPECT_GT(agreed, 2000);
}

TEST_P(SphereCheckerContract, BatchEqualsSingle) {
  const World& w = TheWorld();
  const SphereChecker& checker = GetParam().second(w);
  std::vector<Sphere> spheres = {Sphere(0, 0, 0.6f, 0.1f), Sphere(0, 0, 0, 0.1f), Sphere(9, 9, 9, 0.1f)};
  std::vector<SphereCheck> out(spheres.size());
  checker.CheckBatch(spheres, 0.0f, UnknownPolicy::kOccupied, out);
  for (size_t i = 0; i < spheres.size(); ++i) {
    EXPECT_EQ(out[i].free, checker.Check(spheres[i], 0.0f, UnknownPolicy::kOccupied).free);
  }
  EXPECT_TRUE(out[0].free);
  EXPECT_FALSE(out[1].free);
  EXPECT_EQ(out[2].state, Observation::kUnknown);
}

// The validity and full-report queries answer what a scan of CheckBatch finds: the first sphere
// not free, and the least clearance (where the checker reports clearances) with every verdict.
TEST_P(SphereCheckerContract, FirstNotFreeAndLeastClearanceAsABatchScan) {
  const World& w = TheWorld();
  const SphereChecker& checker = GetParam().second(w);
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> u(-1.0f, 1.4f), r(0.02f, 0.12f);
  int blocked = 0, clear = 0;
  for (int set = 0; set < 200; ++set) {
    std::vector<Sphere> spheres;
    for (int k = 0; k < 12; ++k) spheres.emplace_back(u(rng), u(rng) * 0.8f, u(rng) * 0.8f, r(rng));
    for (const UnknownPolicy policy : {UnknownPolicy::kOccupied, UnknownPolicy::kFree}) {
      std::vector<SphereCheck> out(spheres.size());
      checker.CheckBatch(spheres, 0.01f, policy, out);
      int first = -1;
      SphereSetClearance want;
      for (size_t i = 0; i < out.size(); ++i) {
        if (first < 0 && !out[i].free) first = static_cast<int>(i);
        want.all_clear &= out[i].free;
        want.unobserved_clear |= out[i].free && out[i].state != Observation::kObserved;
        if (out[i].clearance_m < want.least_m) {
          want.least_m = out[i].clearance_m;
          want.least = static_cast<int>(i);
        }
      }
      ASSERT_EQ(checker.FirstNotFree(spheres, 0.01f, policy), first) << GetParam().first << " set " << set;
      const SphereSetClearance got = checker.LeastClearance(spheres, 0.01f, policy);
      ASSERT_EQ(got.all_clear, want.all_clear) << GetParam().first << " set " << set;
      ASSERT_EQ(got.unobserved_clear, want.unobserved_clear);
      if (checker.capabilities().clearance) {
        ASSERT_EQ(got.least_m, want.least_m);
        ASSERT_EQ(got.least, want.least);
      }
      (first < 0 ? clear : blocked) += 1;
    }
  }
  EXPECT_GT(blocked, 20);
  EXPECT_GT(clear, 20);
}

INSTANTIATE_TEST_SUITE_P(
    Checkers, SphereCheckerContract,
    ::testing::Values(std::make_pair("esdf", CheckerOf([](const World& w) -> const SphereChecker& { return *w.esdf; })),
                      std::make_pair("octree",
                                     CheckerOf([](const World& w) -> const SphereChecker& { return *w.octree; })),
                      std::make_pair("fcl", CheckerOf([](const World& w) -> const SphereChecker& { return *w.fcl; }))),
    [](const auto& info) { return std::string(info.param.first); });

// The daemon's default map (edge, frontier and return sites) of the same scans: a sphere it calls
// free is free by the exact geometry beyond the stated tolerance (one voxel), and a clearance it
// reports never exceeds the true one by more. Where unobserved pockets lie nearer than the
// surfaces it says less, so it does not agree both ways (the contract above uses the plain map).
TEST(DistanceFieldSphereChecker, TheDefaultMapNeverClaimsMoreClearanceThanTheGeometry) {
  const World& w = TheWorld();
  Expected<PerceivedMap> seen = testing::PerceiveClosedRoom(w.scene, {0.3f, 0, 0}, 1.6f, 16, kVoxel);
  ASSERT_TRUE(seen.has_value()) << seen.error().ToString();
  const DistanceFieldSphereChecker checker(std::make_shared<EsdfField>(seen->esdf, 2.0f));
  std::mt19937 rng(34);
  std::uniform_real_distribution<float> u(-1.0f, 1.4f), r(0.03f, 0.3f);
  int observed = 0, less = 0;
  float worst = -1.0f;
  for (int i = 0; i < 3000; ++i) {
    const Sphere sphere(u(rng), u(rng) * 0.8f, u(rng) * 0.8f, r(rng));
    const float truth = w.scene.SignedDistance(sphere.head<3>()) - sphere.w();
    const SphereCheck c = checker.Check(sphere, 0.0f, UnknownPolicy::kOccupied);
    if (c.state != Observation::kObserved) continue;
    ++observed;
    if (c.clearance_m < 1.9f) worst = std::max(worst, c.clearance_m - truth);
    if (c.clearance_m < 1.9f) ASSERT_LE(c.clearance_m, truth + kVoxel) << "sphere " << sphere.transpose();
    if (c.free) ASSERT_GT(truth, -kVoxel) << "sphere " << sphere.transpose();
    less += c.clearance_m < truth - kVoxel;
  }
  std::printf("observed %d, worst overstatement %.1f mm, %d understate by over a voxel\n", observed, 1000 * worst,
              less);
  EXPECT_GT(observed, 2000);
  EXPECT_GT(less, 0);  // the unobserved pockets count: the frontier sites are on
}

TEST(FclOctreeSphereChecker, ClearanceMatchesTheGeometryWithinACell) {
  const World& w = TheWorld();
  const auto& fcl = static_cast<const FclOctreeSphereChecker&>(*w.fcl);
  const Sphere sphere(0.0f, 0.0f, 0.75f, 0.1f);  // 0.4 m above the ball's top, 0.3 m clearance
  EXPECT_NEAR(fcl.Clearance(sphere), w.scene.SignedDistance(sphere.head<3>()) - 0.1f, std::sqrt(3.0f) * kVoxel);
}

}  // namespace
}  // namespace clearance::occupancy

namespace std {
// Names the checker in test listings.
inline void PrintTo(const pair<const char*, clearance::occupancy::CheckerOf>& p, ostream* os) { *os << p.first; }
}  // namespace std
