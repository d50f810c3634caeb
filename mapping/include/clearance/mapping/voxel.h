#pragma once

namespace clearance {

/// One TSDF voxel: 8 bytes. A voxel with weight 0 has never been observed.
struct TsdfVoxel {
  float distance_m{0.0f};  // truncated signed distance; positive in front of surfaces (free side)
  float weight{0.0f};      // accumulated measurement weight in [0, max_weight]; 0 = unobserved
};
static_assert(sizeof(TsdfVoxel) == 8, "TsdfVoxel must stay 8 bytes");

}  // namespace clearance
