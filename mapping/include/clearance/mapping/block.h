#pragma once

#include <array>

#include "clearance/mapping/index.h"

namespace clearance {

/// A fixed kVoxelsPerSide³ array of voxels, x fastest (see LinearFromVoxel), and nothing more:
/// it holds no dirty bits, since it does not know who reads it. Plain data.
template <typename Voxel>
struct Block {
  std::array<Voxel, kVoxelsPerBlock> voxels{};  // indexed by LinearFromVoxel

  Voxel& at(const VoxelIndex& v) { return voxels[LinearFromVoxel(v)]; }
  const Voxel& at(const VoxelIndex& v) const { return voxels[LinearFromVoxel(v)]; }
};

}  // namespace clearance
