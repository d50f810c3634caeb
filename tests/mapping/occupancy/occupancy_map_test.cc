#include "clearance/mapping/occupancy/occupancy_map.h"

#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include <random>

#include "clearance/mapping/scene.h"
#include "support/test_support.h"

namespace clearance::occupancy {
namespace {

TEST(OccupancyMap, WallIsOccupiedAndSpaceInFrontIsFree) {
  OccupancyConfig config;
  config.resolution_m = 0.05f;
  auto map = OccupancyMap::Create(config);
  ASSERT_TRUE(map.has_value());
  const Scene wall({Primitive::Plane({0, 0, -1}, -2.02f)});
  const PinholeCamera camera = testing::SmallCamera();
  const DepthImage depth = RenderDepth(SceneRayCaster(wall), camera, Transform::Identity());
  auto r = (*map)->InsertDepth(depth, camera, Transform::Identity());
  ASSERT_TRUE(r.has_value()) << r.error().ToString();
  EXPECT_EQ(r->points_inserted, depth.depth_m.size());
  const octomap::OcTree& tree = (*map)->tree();
  const octomap::OcTreeNode* hit = tree.search(0.01, 0.01, 2.02);
  ASSERT_NE(hit, nullptr);
  EXPECT_TRUE(tree.isNodeOccupied(hit));
  const octomap::OcTreeNode* free = tree.search(0.01, 0.01, 1.0);
  ASSERT_NE(free, nullptr);
  EXPECT_FALSE(tree.isNodeOccupied(free));
  EXPECT_EQ(tree.search(0.01, 0.01, -1.0), nullptr);  // behind the camera: unknown
}

TEST(OccupancyMap, RejectsBadConfigAndPoses) {
  OccupancyConfig bad;
  bad.prob_hit = 0.3f;
  auto map = OccupancyMap::Create(bad);
  ASSERT_FALSE(map.has_value());
  EXPECT_NE(map.error().message().find("prob_hit"), std::string::npos);
  auto ok = OccupancyMap::Create(OccupancyConfig{});
  Transform scaled = Transform::Identity();
  scaled.linear() *= 2.0f;
  EXPECT_FALSE((*ok)->InsertPoints(PointCloud{{Vec3f(0, 0, 1)}, {}}, scaled).has_value());
  EXPECT_EQ((*ok)->num_leaves(), 0u);
}

TEST(OccupancyMap, SolidsCoverEveryLeafTheyTouch) {
  OccupancyConfig config;
  config.resolution_m = 0.05f;
  auto map = std::move(*OccupancyMap::Create(config));
  const Primitive box = Primitive::Box({0.3f, -0.2f, 0.5f}, {0.2f, 0.1f, 0.15f},
                                       Eigen::Quaternionf(Eigen::AngleAxisf(0.4f, Vec3f::UnitZ())));
  Expected<size_t> marked = map->InsertSolid(box);
  ASSERT_TRUE(marked.has_value()) << marked.error().ToString();
  EXPECT_GT(*marked, 0u);
  const octomap::OcTree& tree = map->tree();
  // Every point of the box lies in an occupied leaf; leaves farther than a leaf diagonal are not.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int i = 0; i < 2000; ++i) {
    const Vec3f p = box.T_W_P * Vec3f(0.2f * u(rng), 0.1f * u(rng), 0.15f * u(rng));
    const octomap::OcTreeNode* n = tree.search(p.x(), p.y(), p.z());
    ASSERT_NE(n, nullptr) << p.transpose();
    EXPECT_TRUE(tree.isNodeOccupied(n)) << p.transpose();
  }
  for (int i = 0; i < 2000; ++i) {
    const Vec3f p(0.3f + u(rng), -0.2f + u(rng), 0.5f + u(rng));
    if (box.SignedDistance(p) < 0.1f) continue;  // a leaf diagonal (0.087 m) and then some
    const octomap::OcTreeNode* n = tree.search(p.x(), p.y(), p.z());
    EXPECT_TRUE(n == nullptr || !tree.isNodeOccupied(n)) << p.transpose();
  }
  Expected<size_t> plane = map->InsertSolid(Primitive::Plane(Vec3f::UnitZ(), 0.0f));
  ASSERT_FALSE(plane.has_value());
  EXPECT_NE(plane.error().message().find("bounded"), std::string::npos);
}

TEST(OccupancyMap, PixelsWithoutReturnClearFreeSpaceWhenAsked) {
  const PinholeCamera camera = testing::SmallCamera();
  DepthImage nothing;
  nothing.width = camera.width;
  nothing.height = camera.height;
  nothing.depth_m.assign(static_cast<size_t>(camera.width) * camera.height, 0.0f);
  for (bool clear : {false, true}) {
    OccupancyConfig config;
    config.resolution_m = 0.05f;
    config.clear_invalid_returns = clear;
    config.clearing_distance_m = 1.5f;
    auto map = std::move(*OccupancyMap::Create(config));
    ASSERT_TRUE(map->InsertDepth(nothing, camera, Transform::Identity()).has_value());
    const octomap::OcTree& tree = map->tree();
    const octomap::OcTreeNode* near = tree.search(0.01, 0.01, 1.0);
    if (!clear) {
      EXPECT_EQ(near, nullptr);  // nothing seen, nothing known
      continue;
    }
    ASSERT_NE(near, nullptr);
    EXPECT_FALSE(tree.isNodeOccupied(near));
    EXPECT_EQ(tree.search(0.01, 0.01, 2.0), nullptr);  // beyond the clearing distance
    for (auto it = tree.begin_leafs(); it != tree.end_leafs(); ++it) ASSERT_FALSE(tree.isNodeOccupied(*it));
  }
}

}  // namespace
}  // namespace clearance::occupancy
