#include "clearance/mapping/layer.h"

#include <gtest/gtest.h>
#include <sys/mman.h>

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

namespace clearance {
namespace {

TEST(Layer, SharedBlocksOutliveTheLayerThatMadeThem) {
  auto layer = std::make_unique<TsdfLayer>(0.1f);
  layer->AllocateBlock({2, 0, 0})->voxels[7].distance_m = 0.5f;
  const TsdfLayer snapshot = layer->ShareBlocks();
  layer.reset();  // the pool must live on while the snapshot holds its blocks
  ASSERT_NE(snapshot.GetBlock({2, 0, 0}), nullptr);
  EXPECT_FLOAT_EQ(snapshot.GetBlock({2, 0, 0})->voxels[7].distance_m, 0.5f);
}

TEST(BlockPool, ReleasedBlocksComeBackResetToDefaults) {
  auto pool = BlockPool<TsdfBlock>::Create();
  {
    auto a = pool->Allocate();
    a->voxels[0].weight = 3.0f;
    EXPECT_EQ(pool->blocks_in_use(), 1u);
  }
  EXPECT_EQ(pool->blocks_in_use(), 0u);
  auto b = pool->Allocate();
  EXPECT_FLOAT_EQ(b->voxels[0].weight, 0.0f);
  TsdfBlock source;
  source.voxels[9].distance_m = -0.2f;
  auto c = pool->Copy(source);
  EXPECT_FLOAT_EQ(c->voxels[9].distance_m, -0.2f);
  EXPECT_EQ(pool->blocks_in_use(), 2u);
  // Many blocks span several slabs.
  std::vector<std::shared_ptr<TsdfBlock>> many;
  for (int i = 0; i < 1500; ++i) many.push_back(pool->Allocate());
  EXPECT_EQ(pool->blocks_in_use(), 1502u);
}

// A pool left with many free blocks gives their pages back to the system (they are no longer
// resident), and blocks taken from them again come back as defaults or exact copies.
TEST(BlockPool, ManyFreeBlocksReturnTheirPagesToTheSystem) {
  auto pool = BlockPool<TsdfBlock>::Create();
  std::vector<std::shared_ptr<TsdfBlock>> blocks;
  for (int i = 0; i < 4000; ++i) {
    blocks.push_back(pool->Allocate());
    blocks.back()->voxels[i % kVoxelsPerBlock].weight = 1.0f + static_cast<float>(i);  // touch every page
  }
  std::vector<TsdfBlock*> raw;
  for (const auto& b : blocks) raw.push_back(b.get());
  blocks.resize(100);  // 3,900 released; 100 in use keep 512 (a slab's worth) free
  EXPECT_EQ(pool->blocks_in_use(), 100u);
  EXPECT_GT(pool->blocks_returned(), 3000u);
  // A block counts as resident when the first whole page inside it is.
  static_assert(sizeof(TsdfBlock) >= 2 * 4096 - 1 || sizeof(TsdfBlock) % 4096 == 0, "a whole page inside each block");
  size_t resident = 0;
  for (size_t i = 100; i < raw.size(); ++i) {
    const uintptr_t page = (reinterpret_cast<uintptr_t>(raw[i]) + 4095) & ~uintptr_t{4095};
    unsigned char in_core = 0;
    ASSERT_EQ(mincore(reinterpret_cast<void*>(page), 4096, &in_core), 0);
    resident += in_core & 1;
  }
  EXPECT_LE(resident, 3900u - pool->blocks_returned());
  // Taken again: defaults, and copies, whatever the pages held.
  TsdfBlock source;
  source.voxels[3].distance_m = -0.25f;
  for (int i = 0; i < 3900; ++i) {
    blocks.push_back(i % 2 == 0 ? pool->Allocate() : pool->Copy(source));
    const TsdfBlock& b = *blocks.back();
    for (int v = 0; v < kVoxelsPerBlock; ++v) {
      ASSERT_EQ(b.voxels[v].weight, 0.0f) << "block " << i << " voxel " << v;
      ASSERT_EQ(b.voxels[v].distance_m, i % 2 == 0 ? 0.0f : source.voxels[v].distance_m);
    }
  }
  EXPECT_EQ(pool->blocks_in_use(), 4000u);
}

}  // namespace
}  // namespace clearance
