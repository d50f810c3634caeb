#pragma once

#include <sys/mman.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <type_traits>

namespace clearance {
namespace internal {
inline constexpr size_t kSlabBytes = size_t{2} << 20;  // one x86-64 huge page
inline constexpr uintptr_t kPageBytes = 4096;
}  // namespace internal

template <typename BlockT>
BlockPool<BlockT>::~BlockPool() {
  for (BlockT* b : free_) b->~BlockT();
  for (BlockT* b : returned_) b->~BlockT();
  for (void* slab : slabs_) std::free(slab);
}

template <typename BlockT>
BlockT* BlockPool<BlockT>::Take() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (free_.empty() && !returned_.empty()) {
    // Its pages come back zeroed on first touch; Allocate and Copy overwrite the whole block.
    free_.push_back(returned_.back());
    returned_.pop_back();
  }
  if (free_.empty()) {
    constexpr size_t kPerSlab = internal::kSlabBytes / sizeof(BlockT);
    static_assert(kPerSlab >= 1, "a block must fit in a slab");
    void* slab = std::aligned_alloc(internal::kSlabBytes, internal::kSlabBytes);
    if (slab == nullptr) throw std::bad_alloc();
    madvise(slab, internal::kSlabBytes, MADV_HUGEPAGE);  // advice only: failure is harmless
    slabs_.push_back(slab);
    free_.reserve(free_.size() + kPerSlab);
    // Pushed in reverse so that blocks are handed out in address order.
    for (size_t i = kPerSlab; i-- > 0;) free_.push_back(new (static_cast<BlockT*>(slab) + i) BlockT());
  }
  BlockT* b = free_.back();
  free_.pop_back();
  ++in_use_;
  return b;
}

template <typename BlockT>
std::shared_ptr<BlockT> BlockPool<BlockT>::Allocate() {
  BlockT* b = Take();
  *b = BlockT();
  return std::shared_ptr<BlockT>(b, Deleter{this->shared_from_this()});
}

template <typename BlockT>
std::shared_ptr<BlockT> BlockPool<BlockT>::Copy(const BlockT& source) {
  BlockT* b = Take();
  *b = source;
  return std::shared_ptr<BlockT>(b, Deleter{this->shared_from_this()});
}

template <typename BlockT>
void BlockPool<BlockT>::Release(BlockT* block) {
  std::lock_guard<std::mutex> lock(mutex_);
  free_.push_back(block);
  --in_use_;
  // When the free blocks are many more than the map may soon want back (a snapshot pinned through
  // a long save drops its copies at once), the whole pages inside the surplus go back to the
  // system, down to half the threshold: the daemon's memory follows its map, not its peak.
  const size_t keep = std::max(internal::kSlabBytes / sizeof(BlockT), in_use_ / 8);
  if (free_.size() <= 2 * keep) return;
  // In address order, neighbouring blocks go back as one range: one call (and one TLB flush) per
  // run of blocks instead of per block, and the pages two freed neighbours share go too.
  const size_t first_returned = returned_.size();
  returned_.insert(returned_.end(), free_.begin() + static_cast<std::ptrdiff_t>(keep), free_.end());
  free_.resize(keep);
  std::sort(returned_.begin() + static_cast<std::ptrdiff_t>(first_returned), returned_.end());
  auto give_back = [](uintptr_t begin, uintptr_t end) {
    const uintptr_t first = (begin + internal::kPageBytes - 1) & ~(internal::kPageBytes - 1);
    const uintptr_t last = end & ~(internal::kPageBytes - 1);  // pages shared with a kept block stay
    if (last > first) madvise(reinterpret_cast<void*>(first), last - first, MADV_DONTNEED);
  };
  uintptr_t run_begin = 0, run_end = 0;
  for (size_t i = first_returned; i < returned_.size(); ++i) {
    const uintptr_t begin = reinterpret_cast<uintptr_t>(returned_[i]);
    if (begin != run_end) {
      give_back(run_begin, run_end);
      run_begin = begin;
    }
    run_end = begin + sizeof(BlockT);
  }
  give_back(run_begin, run_end);
}

template <typename BlockT>
size_t BlockPool<BlockT>::blocks_returned() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return returned_.size();
}

template <typename BlockT>
size_t BlockPool<BlockT>::blocks_in_use() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return in_use_;
}

}  // namespace clearance
