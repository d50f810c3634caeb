#include "clearance/mapping/region.h"

#include <gtest/gtest.h>

namespace clearance {
namespace {

constexpr float kVoxel = 0.1f;
constexpr float kTruncation = 0.3f;

// A layer whose every voxel in [-1, 1]³ is observed with distance −0.1 (inside something).
TsdfLayer ObservedCube() {
  TsdfLayer layer(kVoxel);
  for (int bz = -2; bz < 2; ++bz)
    for (int by = -2; by < 2; ++by)
      for (int bx = -2; bx < 2; ++bx) {
        TsdfBlock* b = layer.AllocateBlock({bx, by, bz});
        for (TsdfVoxel& v : b->voxels) v = {-0.1f, 5.0f};
      }
  return layer;
}

TEST(ClearRegion, SphereToUnknownForgetsExactlyTheVoxelsInside) {
  TsdfLayer layer = ObservedCube();
  const Region sphere = Region::Sphere({0.05f, 0.05f, 0.05f}, 0.35f);
  auto report = ClearTsdfRegion(sphere, ClearTo::kUnknown, kTruncation, 1.0f, 1 << 20, &layer);
  ASSERT_TRUE(report.has_value()) << report.error().ToString();
  size_t inside = 0;
  layer.ForEachBlock([&](const BlockIndex& b, const TsdfBlock& block) {
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      const Vec3f c = VoxelCenter(GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i)), kVoxel);
      const bool in = (c - sphere.center_m).norm() <= sphere.radius_m;
      inside += in;
      EXPECT_EQ(block.voxels[i].weight, in ? 0.0f : 5.0f) << c.transpose();
    }
  });
  EXPECT_EQ(report->voxels_changed, inside);
  EXPECT_GT(inside, 100u);
  EXPECT_TRUE(report->removed_blocks.empty());
  EXPECT_EQ(report->touched_blocks.size(), 8u);  // the sphere spans the 8 blocks around the origin
}

TEST(ClearRegion, BoxToFreeAllocatesAndMarksFreeSpaceAndEmptiedBlocksAreRemoved) {
  TsdfLayer layer(kVoxel);
  auto report = ClearTsdfRegion(Region::Box({2.0f, 2.0f, 2.0f}, {2.4f, 2.4f, 2.4f}), ClearTo::kFree, kTruncation, 1.0f,
                                1 << 20, &layer);
  ASSERT_TRUE(report.has_value());
  EXPECT_EQ(report->voxels_changed, 4u * 4u * 4u);
  const TsdfVoxel* v = layer.GetVoxel(GlobalVoxelFromPoint({2.25f, 2.25f, 2.25f}, 1.0f / kVoxel));
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->distance_m, kTruncation);
  EXPECT_EQ(v->weight, 1.0f);

  // Clearing all of it to unknown leaves no observed voxel: the blocks go.
  auto back = ClearTsdfRegion(Region::Box({1.0f, 1.0f, 1.0f}, {3.0f, 3.0f, 3.0f}), ClearTo::kUnknown, kTruncation, 1.0f,
                              1 << 20, &layer);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(layer.num_blocks(), 0u);
  EXPECT_FALSE(back->removed_blocks.empty());
}

TEST(ClearRegion, BadRegionsAndOversizedRegionsChangeNothing) {
  TsdfLayer layer = ObservedCube();
  auto inverted =
      ClearTsdfRegion(Region::Box({1, 0, 0}, {0, 1, 1}), ClearTo::kUnknown, kTruncation, 1.0f, 1 << 20, &layer);
  ASSERT_FALSE(inverted.has_value());
  EXPECT_NE(inverted.error().message().find("box.min_m"), std::string::npos);
  auto nan = ClearTsdfRegion(Region::Sphere({0, 0, NAN}, 1.0f), ClearTo::kUnknown, kTruncation, 1.0f, 1 << 20, &layer);
  ASSERT_FALSE(nan.has_value());
  EXPECT_NE(nan.error().message().find("sphere.center_m"), std::string::npos);
  auto huge = ClearTsdfRegion(Region::Box({-100, -100, -100}, {100, 100, 100}), ClearTo::kFree, kTruncation, 1.0f,
                              1 << 20, &layer);
  ASSERT_FALSE(huge.has_value());
  EXPECT_EQ(huge.error().code(), StatusCode::kResourceExhausted);
  size_t observed = 0;
  layer.ForEachBlock([&](const BlockIndex&, const TsdfBlock& b) {
    for (const TsdfVoxel& v : b.voxels) observed += v.weight == 5.0f && v.distance_m == -0.1f;
  });
  EXPECT_EQ(observed, 64u * kVoxelsPerBlock);
}

}  // namespace
}  // namespace clearance
