#include "clearance/mapping/layer.h"

namespace clearance {

template <typename Voxel>
Layer<Voxel> Layer<Voxel>::Clone() const {
  Layer copy(voxel_size_m_);
  copy.blocks_.reserve(blocks_.size());
  for (const auto& [index, block] : blocks_) copy.blocks_.emplace(index, copy.pool_->Copy(*block));
  return copy;
}

template <typename Voxel>
Layer<Voxel> Layer<Voxel>::ShareBlocks() const {
  Layer copy(voxel_size_m_);
  copy.pool_ = pool_;
  copy.blocks_ = blocks_;
  return copy;
}

template <typename Voxel>
bool Layer<Voxel>::RemoveBlock(const BlockIndex& b) {
  return blocks_.erase(b) > 0;
}

template <typename Voxel>
std::vector<BlockIndex> Layer<Voxel>::BlockIndices() const {
  std::vector<BlockIndex> out;
  out.reserve(blocks_.size());
  for (const auto& [index, block] : blocks_) out.push_back(index);
  return out;
}

template class Layer<TsdfVoxel>;
template class Layer<EsdfVoxel>;

}  // namespace clearance
