#include "clearance/mapping/index.h"

#include <gtest/gtest.h>

namespace clearance {
namespace {

TEST(Index, GlobalVoxelOfPointFloorsNegativeCoordinates) {
  const float inv = 1.0f / 0.1f;
  EXPECT_EQ(GlobalVoxelFromPoint({0.05f, 0.0f, -0.05f}, inv), (GlobalVoxelIndex{0, 0, -1}));
  EXPECT_EQ(GlobalVoxelFromPoint({-0.0001f, -0.1999f, 0.2999f}, inv), (GlobalVoxelIndex{-1, -2, 2}));
}

TEST(Index, BlockOfGlobalVoxelAtBordersAndNegatives) {
  EXPECT_EQ(BlockFromGlobalVoxel({0, 7, 8}), (BlockIndex{0, 0, 1}));
  EXPECT_EQ(BlockFromGlobalVoxel({-1, -8, -9}), (BlockIndex{-1, -1, -2}));
  EXPECT_EQ(VoxelFromGlobalVoxel({-1, -8, -9}), (VoxelIndex{7, 0, 7}));
  EXPECT_EQ(VoxelFromGlobalVoxel({8, 15, 16}), (VoxelIndex{0, 7, 0}));
}

TEST(Index, BlockAndVoxelRoundTripOverARangeOfIndices) {
  for (int x = -20; x <= 20; ++x) {
    for (int y = -17; y <= 17; y += 3) {
      const GlobalVoxelIndex g{x, y, -x - y};
      const BlockIndex b = BlockFromGlobalVoxel(g);
      const VoxelIndex v = VoxelFromGlobalVoxel(g);
      ASSERT_GE(v.x, 0);
      ASSERT_LT(v.x, kVoxelsPerSide);
      ASSERT_EQ(GlobalVoxelFromBlockAndVoxel(b, v), g);
    }
  }
}

TEST(Index, PointsMapToTheBlockThatContainsTheirVoxel) {
  const float voxel = 0.05f;
  const float block = voxel * kVoxelsPerSide;
  for (float c : {-0.8125f, -0.4001f, -0.3999f, -0.0001f, 0.0f, 0.3999f, 0.4001f, 1.2f}) {
    const Vec3f p(c, -c, c * 0.5f);
    const BlockIndex from_point = BlockFromPoint(p, 1.0f / block);
    const BlockIndex from_voxel = BlockFromGlobalVoxel(GlobalVoxelFromPoint(p, 1.0f / voxel));
    EXPECT_EQ(from_point, from_voxel) << "point " << p.transpose();
  }
}

TEST(Index, VoxelCenterLiesInsideItsVoxel) {
  const float voxel = 0.02f;
  const GlobalVoxelIndex g{-3, 0, 5};
  const Vec3f c = VoxelCenter(g, voxel);
  EXPECT_FLOAT_EQ(c.x(), -0.05f);
  EXPECT_FLOAT_EQ(c.y(), 0.01f);
  EXPECT_FLOAT_EQ(c.z(), 0.11f);
  EXPECT_EQ(GlobalVoxelFromPoint(c, 1.0f / voxel), g);
  EXPECT_EQ(BlockOrigin({-1, 0, 2}, 0.16f), Vec3f(-0.16f, 0.0f, 0.32f));
}

TEST(Index, LinearIndexRoundTripsAndIsXFastest) {
  EXPECT_EQ(LinearFromVoxel({1, 0, 0}), 1);
  EXPECT_EQ(LinearFromVoxel({0, 1, 0}), kVoxelsPerSide);
  EXPECT_EQ(LinearFromVoxel({0, 0, 1}), kVoxelsPerSide * kVoxelsPerSide);
  for (int i = 0; i < kVoxelsPerBlock; ++i) ASSERT_EQ(LinearFromVoxel(VoxelFromLinear(i)), i);
}

}  // namespace
}  // namespace clearance
