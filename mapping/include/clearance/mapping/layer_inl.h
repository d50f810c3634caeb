#pragma once

// Bodies of Layer's hot accessors, visible so that integrators inline them.

namespace clearance {

template <typename Voxel>
Layer<Voxel>::Layer(float voxel_size_m)
    : voxel_size_m_(voxel_size_m),
      inv_voxel_size_(1.0f / voxel_size_m),
      block_size_m_(voxel_size_m * kVoxelsPerSide),
      inv_block_size_(1.0f / (voxel_size_m * kVoxelsPerSide)),
      pool_(BlockPool<BlockType>::Create()) {}

template <typename Voxel>
const typename Layer<Voxel>::BlockType* Layer<Voxel>::GetBlock(const BlockIndex& b) const {
  auto it = blocks_.find(b);
  return it == blocks_.end() ? nullptr : it->second.get();
}

template <typename Voxel>
typename Layer<Voxel>::BlockType* Layer<Voxel>::GetMutableBlock(const BlockIndex& b) {
  auto it = blocks_.find(b);
  if (it == blocks_.end()) return nullptr;
  if (it->second.use_count() > 1) it->second = pool_->Copy(*it->second);
  return it->second.get();
}

template <typename Voxel>
typename Layer<Voxel>::BlockType* Layer<Voxel>::AllocateBlock(const BlockIndex& b, bool* created) {
  auto [it, inserted] = blocks_.try_emplace(b);
  if (inserted) {
    it->second = pool_->Allocate();
  } else if (it->second.use_count() > 1) {
    it->second = pool_->Copy(*it->second);
  }
  if (created != nullptr) *created = inserted;
  return it->second.get();
}

template <typename Voxel>
const Voxel* Layer<Voxel>::GetVoxel(const GlobalVoxelIndex& g) const {
  const BlockType* block = GetBlock(BlockFromGlobalVoxel(g));
  return block == nullptr ? nullptr : &block->at(VoxelFromGlobalVoxel(g));
}

}  // namespace clearance
