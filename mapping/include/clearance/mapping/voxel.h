#pragma once

#include <cstdint>

namespace clearance {

/// One TSDF voxel: 8 bytes. A voxel with weight 0 has never been observed.
struct TsdfVoxel {
  float distance_m{0.0f};  // truncated signed distance; positive in front of surfaces (free side)
  float weight{0.0f};      // accumulated measurement weight in [0, max_weight]; 0 = unobserved
};
static_assert(sizeof(TsdfVoxel) == 8, "TsdfVoxel must stay 8 bytes");

/// Bits of EsdfVoxel::flags.
namespace esdf_flags {
inline constexpr uint8_t kObserved = 1;  // the TSDF voxel here is observed
inline constexpr uint8_t kSite = 2;      // this voxel is a surface site (next to a zero crossing)
inline constexpr uint8_t kHasSite = 4;   // site_offset names this voxel's nearest site
}  // namespace esdf_flags

/// One ESDF voxel: 12 bytes. The offset to the nearest site is what makes the field Euclidean and
/// exactly updatable: a raise wavefront finds the voxels that depended on a removed site by it.
struct EsdfVoxel {
  float distance_m{0.0f};      // signed distance to the nearest surface site; < 0 inside; |d| ≤ max distance
  int16_t site_offset[3]{};    // nearest site minus this voxel, in voxels (valid with kHasSite)
  uint8_t flags{0};            // esdf_flags bits
  uint8_t reserved{0};         // padding, always 0

  bool observed() const { return flags & esdf_flags::kObserved; }
  bool is_site() const { return flags & esdf_flags::kSite; }
  bool has_site() const { return flags & esdf_flags::kHasSite; }
};
static_assert(sizeof(EsdfVoxel) == 12, "EsdfVoxel must stay 12 bytes");

}  // namespace clearance
