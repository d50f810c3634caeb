#pragma once

#include <memory>
#include <vector>

#include <absl/container/flat_hash_map.h>
#include <absl/container/flat_hash_set.h>

#include "clearance/mapping/block.h"
#include "clearance/mapping/block_pool.h"
#include "clearance/mapping/voxel.h"

namespace clearance {

/// A set of block indices: what an integrator touched, what a consumer must revisit.
using BlockSet = absl::flat_hash_set<BlockIndex, IndexHash>;

/// A block-hashed voxel layer: block index → block, allocated on demand, plus a voxel size.
/// Blocks are held by shared_ptr so that an immutable copy (`ShareBlocks`) can keep reading
/// them; the first mutable access to a block still shared with such a copy copies it first.
/// Owned by the writer thread; const methods are safe to call concurrently when no writer runs.
template <typename Voxel>
class Layer {
 public:
  using BlockType = Block<Voxel>;

  /// voxel_size_m must be > 0 (checked by the callers that build layers from input).
  explicit Layer(float voxel_size_m);
  Layer(const Layer&) = delete;
  Layer& operator=(const Layer&) = delete;
  Layer(Layer&&) noexcept = default;
  Layer& operator=(Layer&&) noexcept = default;

  /// A deep copy: no block is shared.
  Layer Clone() const;
  /// A copy that shares every block (copy-on-write on either side's next mutation).
  Layer ShareBlocks() const;

  float voxel_size_m() const { return voxel_size_m_; }
  float inv_voxel_size() const { return inv_voxel_size_; }
  float block_size_m() const { return block_size_m_; }
  float inv_block_size() const { return inv_block_size_; }
  size_t num_blocks() const { return blocks_.size(); }
  /// Bytes held by voxel data (blocks × voxels × sizeof(Voxel)); hash-map overhead excluded.
  size_t voxel_bytes() const { return blocks_.size() * sizeof(BlockType); }

  /// The block at b, or nullptr when it is not allocated.
  const BlockType* GetBlock(const BlockIndex& b) const;
  /// The block at b for writing (copied first if a snapshot shares it), or nullptr.
  BlockType* GetMutableBlock(const BlockIndex& b);
  /// The block at b for writing, allocated (all voxels default) when absent.
  BlockType* AllocateBlock(const BlockIndex& b, bool* created = nullptr);
  /// A detached block from this layer's pool, default voxels, for InsertBlock later.
  std::shared_ptr<BlockType> NewBlock() const { return pool_->Allocate(); }
  /// Puts `block` at b, replacing any block there. The caller gives up its ownership.
  void InsertBlock(const BlockIndex& b, std::shared_ptr<BlockType> block) { blocks_[b] = std::move(block); }
  /// Removes block b; returns whether it existed.
  bool RemoveBlock(const BlockIndex& b);
  void Clear() { blocks_.clear(); }

  /// The voxel at global index g, or nullptr when its block is not allocated.
  const Voxel* GetVoxel(const GlobalVoxelIndex& g) const;

  /// Indices of all allocated blocks, in unspecified order.
  std::vector<BlockIndex> BlockIndices() const;

  /// Calls f(const BlockIndex&, const BlockType&) for every block.
  template <typename F>
  void ForEachBlock(F&& f) const {
    for (const auto& [index, block] : blocks_) f(index, *block);
  }

 private:
  float voxel_size_m_;
  float inv_voxel_size_;
  float block_size_m_;
  float inv_block_size_;
  std::shared_ptr<BlockPool<BlockType>> pool_;  // shared with copies made by ShareBlocks and Clone
  absl::flat_hash_map<BlockIndex, std::shared_ptr<BlockType>, IndexHash> blocks_;
};

using TsdfLayer = Layer<TsdfVoxel>;
using TsdfBlock = Block<TsdfVoxel>;

using EsdfLayer = Layer<EsdfVoxel>;
using EsdfBlock = Block<EsdfVoxel>;

extern template class Layer<TsdfVoxel>;
extern template class Layer<EsdfVoxel>;

}  // namespace clearance

#include "clearance/mapping/layer_inl.h"
