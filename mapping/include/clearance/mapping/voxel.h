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
/// A site's offset to itself would be zero, so a site voxel stores its sub-voxel zero crossing
/// there instead (relative to its centre, in 1/kCrossingScale voxels): read both through the
/// accessors.
struct EsdfVoxel {
  static constexpr float kCrossingScale = 16384.0f;  // site voxels: crossing units per voxel

  float distance_m{0.0f};    // signed distance to the nearest surface site; < 0 inside; |d| ≤ max distance
  int16_t site_offset[3]{};  // non-site: nearest site minus this voxel, voxels; site: its crossing
  uint8_t flags{0};          // esdf_flags bits
  uint8_t reserved{0};       // padding, always 0

  bool observed() const { return flags & esdf_flags::kObserved; }
  bool is_site() const { return flags & esdf_flags::kSite; }
  bool has_site() const { return flags & esdf_flags::kHasSite; }
  /// Voxels from this voxel to its nearest site along axis a (0 for a site itself).
  int nearest_site_offset(int a) const { return is_site() ? 0 : site_offset[a]; }
  /// Squared voxel distance to the nearest site.
  int64_t nearest_site_squared() const {
    if (is_site()) return 0;
    return int64_t{site_offset[0]} * site_offset[0] + int64_t{site_offset[1]} * site_offset[1] +
           int64_t{site_offset[2]} * site_offset[2];
  }
  /// Site voxels: the crossing relative to the voxel centre along axis a, in voxels.
  float crossing_vox(int a) const { return static_cast<float>(site_offset[a]) / kCrossingScale; }
  void set_crossing_vox(int a, float offset) {
    site_offset[a] = static_cast<int16_t>(offset * kCrossingScale + (offset >= 0 ? 0.5f : -0.5f));
  }
};
static_assert(sizeof(EsdfVoxel) == 12, "EsdfVoxel must stay 12 bytes");

}  // namespace clearance
