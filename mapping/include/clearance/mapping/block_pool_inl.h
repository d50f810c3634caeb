#pragma once

#include <sys/mman.h>

#include <cstdlib>

namespace clearance {
namespace internal {
inline constexpr size_t kSlabBytes = size_t{2} << 20;  // one x86-64 huge page
}  // namespace internal

template <typename BlockT>
BlockPool<BlockT>::~BlockPool() {
  for (BlockT* b : free_) b->~BlockT();
  for (void* slab : slabs_) std::free(slab);
}

template <typename BlockT>
BlockT* BlockPool<BlockT>::Take() {
  std::lock_guard<std::mutex> lock(mutex_);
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
}

template <typename BlockT>
size_t BlockPool<BlockT>::blocks_in_use() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return in_use_;
}

}  // namespace clearance
