// SurfaceReturns: which measured points a voxel keeps, which returns of a scan it takes, and
// when it forgets them.

#include "clearance/mapping/surface_returns.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace clearance {
namespace {

constexpr float kVoxel = 0.02f;

// Diagonal k of SurfaceReturns: bit a of k set means negative along axis a.
Vec3f Diagonal(int k) { return Vec3f((k & 1) ? -1 : 1, (k & 2) ? -1 : 1, (k & 4) ? -1 : 1); }

// Points on the three faces of a box corner that lies inside voxel (0, 0, 0), and the corner:
// each diagonal keeps the brute-force farthest point along it, the (+, +, +) one the corner.
TEST(SurfaceReturns, KeepsTheReturnsFarthestAlongEachDiagonal) {
  const Vec3f corner(0.015f, 0.013f, 0.017f);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<Vec3f> points;
  for (int i = 0; i < 300; ++i) {
    Vec3f p(u(rng) * corner.x(), u(rng) * corner.y(), u(rng) * corner.z());
    p[i % 3] = corner[i % 3];  // on the face x, y or z = the corner's
    points.push_back(p);
  }
  points.insert(points.begin() + 150, corner);
  SurfaceReturns returns(kVoxel);
  for (const Vec3f& p : points) returns.Add(p);
  returns.Add({0.03f, 0.001f, 0.001f});  // the next voxel along x
  ASSERT_EQ(returns.num_voxels(), 2u);
  bool found = false;
  returns.ForEachVoxel([&](const GlobalVoxelIndex& g, const SurfaceReturns::Points& kept) {
    if (g != GlobalVoxelIndex{0, 0, 0}) {
      EXPECT_EQ(g, (GlobalVoxelIndex{1, 0, 0}));
      for (const Vec3f& p : kept) EXPECT_EQ(p, Vec3f(0.03f, 0.001f, 0.001f));
      return;
    }
    found = true;
    for (int k = 0; k < SurfaceReturns::kKept; ++k) {
      float best = -std::numeric_limits<float>::infinity();
      for (const Vec3f& p : points) best = std::max(best, Diagonal(k).dot(p));
      EXPECT_FLOAT_EQ(Diagonal(k).dot(kept[k]), best) << "diagonal " << k;
      bool added = false;
      for (const Vec3f& p : points) added |= p == kept[k];
      EXPECT_TRUE(added) << "diagonal " << k << " keeps a point never added";
    }
    EXPECT_EQ(kept[0], corner);
  });
  EXPECT_TRUE(found);
}

// The returns a TSDF integrator fuses: finite depths within [min, max] along the optical axis
// (depth images) or in range from the sensor (point clouds), put in the world by the pose.
TEST(SurfaceReturns, AddsTheReturnsAnIntegratorFuses) {
  const PinholeCamera camera{4, 2, 2.0f, 2.0f, 1.5f, 0.5f};
  DepthImage depth{4,
                   2,
                   {std::numeric_limits<float>::quiet_NaN(), 0.0f, -1.0f, std::numeric_limits<float>::infinity(), 0.05f,
                    6.0f, 1.0f, 2.0f}};
  Transform T = Transform::Identity();
  T.translate(Vec3f(1.0f, 0.0f, 0.0f));
  T.rotate(Eigen::AngleAxisf(0.5f, Vec3f::UnitZ()));
  SurfaceReturns returns(kVoxel);
  EXPECT_EQ(returns.AddDepth(depth, camera, T, 0.1f, 5.0f), 2u);  // pixels (2, 1) and (3, 1)
  ASSERT_EQ(returns.num_voxels(), 2u);
  std::vector<Vec3f> expected = {T * (camera.RayThroughPixel(2, 1) * 1.0f), T * (camera.RayThroughPixel(3, 1) * 2.0f)};
  returns.ForEachVoxel([&](const GlobalVoxelIndex& g, const SurfaceReturns::Points& kept) {
    const bool first = g == GlobalVoxelFromPoint(expected[0], 1.0f / kVoxel);
    EXPECT_TRUE(first || g == GlobalVoxelFromPoint(expected[1], 1.0f / kVoxel));
    for (const Vec3f& p : kept) EXPECT_TRUE(p.isApprox(expected[first ? 0 : 1], 1e-6f));
  });

  PointCloud cloud;
  cloud.points_S = {{0.0f, 0.0f, 0.05f},
                    {0.0f, 3.0f, 4.5f},
                    {std::numeric_limits<float>::quiet_NaN(), 0.0f, 1.0f},
                    {0.0f, 0.0f, 1.0f}};
  SurfaceReturns from_cloud(kVoxel);
  EXPECT_EQ(from_cloud.AddPoints(cloud, T, 0.1f, 5.0f), 1u);  // too close, 5.4 m too far, NaN
  EXPECT_EQ(from_cloud.num_voxels(), 1u);
  cloud.points_S.push_back({0.0f, 0.5f, 1.0f});
  cloud.confidence = {1.0f, 1.0f, 1.0f, 1.0f, 0.0f};  // the new point: no confidence, no return
  EXPECT_EQ(from_cloud.AddPoints(cloud, T, 0.1f, 5.0f), 1u);
  EXPECT_EQ(from_cloud.num_voxels(), 1u);
}

// A voxel's returns stay until the sensor sees through them: a camera looking down the z axis
// at returns 1 m away forgets those its image measures more than the margin beyond (after the
// second such image: one miss is forgiven), keeps those it sees (which clears their misses) and
// those it has no return for; removed blocks and cleared regions forget theirs.
TEST(SurfaceReturns, ForgetsWhatTheSensorSeesThroughRemovedBlocksAndClearedRegions) {
  const PinholeCamera camera{64, 48, 50.0f, 50.0f, 31.5f, 23.5f};
  const Transform T = Transform::Identity();  // looking along +z
  SurfaceReturns returns(kVoxel);
  const Vec3f seen(0.0f, 0.0f, 1.0f), through(0.2f, 0.0f, 1.0f), unmeasured(-0.2f, 0.0f, 1.0f);
  for (const Vec3f& p : {seen, through, unmeasured}) returns.Add(p);
  DepthImage depth;
  depth.width = camera.width;
  depth.height = camera.height;
  depth.depth_m.assign(static_cast<size_t>(depth.width) * depth.height, 1.0f);  // a wall at 1 m ...
  for (int v = 0; v < depth.height; ++v) {
    for (int u = 40; u < depth.width; ++u)
      depth.depth_m[static_cast<size_t>(v) * depth.width + u] = 1.5f;  // ... but here 1.5 m
    for (int u = 0; u < 24; ++u)
      depth.depth_m[static_cast<size_t>(v) * depth.width + u] = 0.0f;  // ... and no return here
  }
  BlockSet all;
  returns.ForEachVoxel(
      [&](const GlobalVoxelIndex& g, const SurfaceReturns::Points&) { all.insert(BlockFromGlobalVoxel(g)); });
  returns.TakeChanged();
  EXPECT_EQ(returns.SeeThrough(depth, camera, T, all, 0.15f), 0u);  // one miss is forgiven
  EXPECT_EQ(returns.num_voxels(), 3u);
  EXPECT_EQ(returns.SeeThrough(depth, camera, T, all, 0.15f), 1u);
  EXPECT_EQ(returns.num_voxels(), 2u);
  EXPECT_EQ(returns.Find(GlobalVoxelFromPoint(through, 1.0f / kVoxel)), nullptr);
  EXPECT_FALSE(returns.TakeChanged().empty());
  // Blocks the scan did not touch are not looked at.
  returns.Add(through);
  returns.SeeThrough(depth, camera, T, {}, 0.15f);
  returns.SeeThrough(depth, camera, T, {}, 0.15f);
  EXPECT_EQ(returns.num_voxels(), 3u);
  // A wall nearer than the margin does not see through: the returns are kept.
  std::fill(depth.depth_m.begin(), depth.depth_m.end(), 1.1f);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(returns.SeeThrough(depth, camera, T, all, 0.15f), 0u);
  EXPECT_EQ(returns.ForgetRegion(Region::Sphere(unmeasured, 0.05f)), 1u);
  EXPECT_EQ(returns.ForgetBlocks({BlockFromGlobalVoxel(GlobalVoxelFromPoint(seen, 1.0f / kVoxel))}), 1u);
  EXPECT_EQ(returns.num_voxels(), 1u);
}

}  // namespace
}  // namespace clearance
