#pragma once

#include "clearance/mapping/layer.h"
#include "clearance/mapping/status.h"
#include "clearance/mapping/types.h"

namespace clearance {

/// An axis-aligned box or a sphere in the world frame; a voxel belongs to it when its centre does.
struct Region {
  enum class Shape { kBox, kSphere };
  Shape shape{Shape::kBox};
  Vec3f min_m{Vec3f::Zero()};     // box: lower corner; < max_m on every axis
  Vec3f max_m{Vec3f::Zero()};     // box: upper corner
  Vec3f center_m{Vec3f::Zero()};  // sphere: centre
  float radius_m{0.0f};           // sphere: radius; > 0

  static Region Box(const Vec3f& min_m, const Vec3f& max_m) { return {Shape::kBox, min_m, max_m, {}, 0.0f}; }
  static Region Sphere(const Vec3f& center_m, float radius_m) { return {Shape::kSphere, {}, {}, center_m, radius_m}; }
  /// Ok when finite and non-empty; names the field.
  Status Validate() const;
  bool Contains(const Vec3f& p_W) const;
  /// Whether every voxel centre of block `b` (voxels of `voxel_size_m`) lies in the region.
  bool ContainsBlock(const BlockIndex& b, float voxel_size_m) const;
  Vec3f lower() const { return shape == Shape::kBox ? min_m : (center_m.array() - radius_m).matrix(); }
  Vec3f upper() const { return shape == Shape::kBox ? max_m : (center_m.array() + radius_m).matrix(); }
};

/// What clearing a region makes of its voxels.
enum class ClearTo {
  kUnknown,  // forget them: weight 0 (blocks left with no observed voxel are removed)
  kFree,     // observed free space: distance +truncation, weight at least free_weight
};

struct ClearRegionReport {
  BlockSet touched_blocks;  // blocks whose voxels changed (feed them to the ESDF updater)
  BlockSet removed_blocks;  // blocks removed because nothing observed was left in them
  size_t voxels_changed{0};
};

/// Clears the voxels of `region` in a TSDF layer. kFree allocates the blocks it needs, up to
/// max_voxels voxel centres in the region's bounding box (RESOURCE_EXHAUSTED beyond, nothing
/// changed). Owned by the writer thread.
Expected<ClearRegionReport> ClearTsdfRegion(const Region& region, ClearTo clear_to, float truncation_m,
                                            float free_weight, size_t max_voxels, TsdfLayer* layer);

}  // namespace clearance
