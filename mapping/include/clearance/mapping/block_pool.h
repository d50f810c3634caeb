#pragma once

#include <memory>
#include <mutex>
#include <new>
#include <type_traits>
#include <vector>

namespace clearance {

/// Hands out blocks carved from 2 MiB slabs (advised for transparent huge pages), so that a map
/// growing by thousands of blocks per frame costs a few page faults instead of one or two per
/// block, and no general-purpose malloc call. A released block returns to the pool (and, when the
/// pool holds many free blocks, its pages to the system); the pool lives until its last block is
/// released. Thread-safe (snapshots may release blocks on reader threads).
template <typename BlockT>
class BlockPool : public std::enable_shared_from_this<BlockPool<BlockT>> {
 public:
  static std::shared_ptr<BlockPool> Create() { return std::shared_ptr<BlockPool>(new BlockPool()); }
  ~BlockPool();
  BlockPool(const BlockPool&) = delete;
  BlockPool& operator=(const BlockPool&) = delete;

  /// A block holding default-initialised voxels.
  std::shared_ptr<BlockT> Allocate();
  /// A block holding a copy of `source`.
  std::shared_ptr<BlockT> Copy(const BlockT& source);

  /// Blocks currently handed out.
  size_t blocks_in_use() const;
  /// Free blocks whose pages went back to the system (MADV_DONTNEED): once the free blocks are
  /// more than twice max(a slab's worth, an eighth of those in use), down to that number.
  size_t blocks_returned() const;

 private:
  BlockPool() = default;
  BlockT* Take();
  void Release(BlockT* block);

  struct Deleter {
    std::shared_ptr<BlockPool> pool;
    void operator()(BlockT* block) const { pool->Release(block); }
  };

  mutable std::mutex mutex_;
  static_assert(std::is_trivially_copyable_v<BlockT>, "returned blocks come back as zeroed pages");
  std::vector<BlockT*> free_;      // constructed blocks waiting for reuse
  std::vector<BlockT*> returned_;  // free blocks whose whole pages were returned to the system
  std::vector<void*> slabs_;       // owned memory
  size_t in_use_{0};
};

}  // namespace clearance

#include "clearance/mapping/block_pool_inl.h"
