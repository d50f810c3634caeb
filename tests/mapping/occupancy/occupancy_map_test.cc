#include "clearance/mapping/occupancy/occupancy_map.h"

#include <gtest/gtest.h>
#include <octomap/OcTree.h>

#include "clearance/mapping/scene.h"
#include "support/test_support.h"

namespace clearance {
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

}  // namespace
}  // namespace clearance
