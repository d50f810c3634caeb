#include "clearance/mapping/layer.h"

#include <gtest/gtest.h>

namespace clearance {
namespace {

TEST(Layer, AllocatesOnDemandAndRemoves) {
  TsdfLayer layer(0.05f);
  EXPECT_FLOAT_EQ(layer.block_size_m(), 0.4f);
  EXPECT_EQ(layer.GetBlock({0, 0, 0}), nullptr);
  bool created = false;
  TsdfBlock* b = layer.AllocateBlock({-1, 2, 3}, &created);
  ASSERT_NE(b, nullptr);
  EXPECT_TRUE(created);
  EXPECT_EQ(layer.AllocateBlock({-1, 2, 3}, &created), b);
  EXPECT_FALSE(created);
  EXPECT_EQ(layer.num_blocks(), 1u);
  EXPECT_EQ(layer.voxel_bytes(), sizeof(TsdfBlock));
  EXPECT_EQ(sizeof(TsdfBlock), kVoxelsPerBlock * sizeof(TsdfVoxel));
  EXPECT_TRUE(layer.RemoveBlock({-1, 2, 3}));
  EXPECT_FALSE(layer.RemoveBlock({-1, 2, 3}));
  EXPECT_EQ(layer.num_blocks(), 0u);
}

TEST(Layer, GetVoxelAddressesTheRightBlockAndVoxel) {
  TsdfLayer layer(0.1f);
  layer.AllocateBlock({-1, 0, 0})->at({7, 3, 0}).distance_m = 0.25f;
  const TsdfVoxel* v = layer.GetVoxel({-1, 3, 0});
  ASSERT_NE(v, nullptr);
  EXPECT_FLOAT_EQ(v->distance_m, 0.25f);
  EXPECT_EQ(layer.GetVoxel({0, 3, 0}), nullptr);
}

TEST(Layer, SharedBlocksAreCopiedBeforeTheWriterChangesThem) {
  TsdfLayer layer(0.1f);
  layer.AllocateBlock({0, 0, 0})->voxels[5].distance_m = 1.0f;
  const TsdfLayer snapshot = layer.ShareBlocks();
  EXPECT_EQ(snapshot.GetBlock({0, 0, 0}), layer.GetBlock({0, 0, 0}));  // shared, not copied
  layer.GetMutableBlock({0, 0, 0})->voxels[5].distance_m = 2.0f;
  EXPECT_FLOAT_EQ(snapshot.GetBlock({0, 0, 0})->voxels[5].distance_m, 1.0f);
  EXPECT_FLOAT_EQ(layer.GetBlock({0, 0, 0})->voxels[5].distance_m, 2.0f);
  layer.AllocateBlock({0, 0, 0})->voxels[5].distance_m = 3.0f;  // no longer shared: edited in place
  EXPECT_FLOAT_EQ(snapshot.GetBlock({0, 0, 0})->voxels[5].distance_m, 1.0f);
}

TEST(Layer, CloneIsDeep) {
  TsdfLayer layer(0.1f);
  layer.AllocateBlock({1, 1, 1})->voxels[0].weight = 4.0f;
  TsdfLayer copy = layer.Clone();
  EXPECT_NE(copy.GetBlock({1, 1, 1}), layer.GetBlock({1, 1, 1}));
  copy.GetMutableBlock({1, 1, 1})->voxels[0].weight = 1.0f;
  EXPECT_FLOAT_EQ(layer.GetBlock({1, 1, 1})->voxels[0].weight, 4.0f);
}

}  // namespace
}  // namespace clearance
