#pragma once

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "clearance/mapping/deadline.h"
#include "clearance/mapping/distance_field.h"
#include "clearance/mapping/layer.h"

namespace clearance {

namespace internal {
struct EightCells;
}

/// A read-optimised copy of an ESDF layer, for checkers that read one map millions of times
/// (planning). Distances are floats, NaN where unobserved, in bricks of 9³ voxels: a block plus the
/// first voxel layer of its +x, +y and +z neighbours, so that the 8 corners of every trilinear read
/// lie in one brick — one brick lookup and eight loads, no branch per corner (an unobserved corner
/// makes the interpolated value NaN) — and a brick is 2.9 KB where EsdfField reads 6 KB blocks
/// plus up to 7 neighbours at block borders. The answers are EsdfField's over the same layer
/// (same floats, same arithmetic, same unknown rule). Built in one pass over the layer
/// (O(voxels)); immutable and thread-safe; never allocates per call.
///
/// Each brick also keeps the least distance over each of its regions of kRegionCells³ trilinear
/// cells (NaN when any value there is unobserved): every trilinear or nearest read in a region is
/// at least that, so SampleDistancesAbove, FirstNotClear and LeastClearance decide most "is this
/// point farther than t" questions without touching the brick. With the dense brick index, the
/// bounds are also laid out as one grid over the index's box (one load per point, eight points
/// per AVX2 gather).
class CompactEsdfField final : public DistanceField {
 public:
  CompactEsdfField(const EsdfLayer& layer, float max_distance_m);
  /// The same copy, or null when `stop` expires before it is built (a copy of a large map takes
  /// a second of a loaded core: a caller with a budget reads the layer's own field instead).
  /// `bricks_built`, when given, receives how many of the layer's blocks were copied.
  static std::shared_ptr<const CompactEsdfField> Build(const EsdfLayer& layer, float max_distance_m,
                                                       const Deadline& stop, size_t* bricks_built = nullptr);

  DistanceSample Sample(const Vec3f& p_W, Interpolation interpolation) const override;
  void SampleBatch(Span<const Vec3f> points_W, Interpolation interpolation, Span<DistanceSample> out) const override;
  void SampleDistances(Span<const Vec3f> points_W, Interpolation interpolation,
                       Span<DistanceSample> out) const override;
  void SampleDistancesAbove(Span<const Vec3f> points_W, Span<const float> thresholds, Interpolation interpolation,
                            Span<DistanceSample> out) const override;
  int FirstNotClear(Span<const Vec4f> spheres, float margin_m, UnknownPolicy unknown,
                    Interpolation interpolation) const override;
  SphereSetClearance LeastClearance(Span<const Vec4f> spheres, float margin_m, UnknownPolicy unknown,
                                    Interpolation interpolation) const override;
  FieldCapabilities capabilities() const override;

  /// Cells per side of a bounded region (a brick's 8³ cells are split into (8 / kRegionCells)³).
  static constexpr int kRegionCells = 2;

  size_t num_bricks() const { return num_bricks_; }
  /// Memory held by the copy (bricks and index), bytes.
  size_t bytes() const;

 private:
  // Builds the copy; when `stop` (may be null) expires first, leaves stopped_ set and the copy unusable.
  CompactEsdfField(const EsdfLayer& layer, float max_distance_m, const Deadline* stop);

  static constexpr int kSide = kVoxelsPerSide + 1;
  static constexpr int kBrickSize = kSide * kSide * kSide;

  static constexpr int kRegionsPerSide = kVoxelsPerSide / kRegionCells;
  static constexpr int kRegionsPerBrick = kRegionsPerSide * kRegionsPerSide * kRegionsPerSide;
  static constexpr int kRegionShift = std::countr_zero(static_cast<unsigned>(kRegionCells));
  static_assert(1 << kRegionShift == kRegionCells && kVoxelsPerSide % kRegionCells == 0);
  // A bound's margin over a threshold that covers the rounding of the trilinear blend.
  static constexpr float kBoundSlack = 1e-5f;

  // The number of block b's brick, -1 when the layer has no such block.
  int32_t BrickNumber(const BlockIndex& b) const;
  // The brick of block b (its first voxel), nullptr when the layer has no such block.
  const float* Brick(const BlockIndex& b) const {
    const int32_t n = BrickNumber(b);
    return n < 0 ? nullptr : values_.data() + size_t(n) * kBrickSize;
  }
  // The distance bound of the region holding the cell whose first corner is v, in brick n.
  float RegionBound(int32_t n, const VoxelIndex& v) const {
    constexpr int k = kRegionCells;
    return bounds_[size_t(n) * kRegionsPerBrick + v.x / k + kRegionsPerSide * (v.y / k + kRegionsPerSide * (v.z / k))];
  }
  // The bound of the region holding the cell whose first corner is global voxel g0: NaN where no
  // brick (or something unobserved) is there. One load from the region grid when the index is
  // dense, else the brick's bounds.
  float CellBound(const GlobalVoxelIndex& g0) const {
    if (region_grid_.empty()) {
      const int32_t brick = BrickNumber(BlockFromGlobalVoxel(g0));
      return brick < 0 ? std::numeric_limits<float>::quiet_NaN() : RegionBound(brick, VoxelFromGlobalVoxel(g0));
    }
    // Regions tile the global voxel grid (kRegionCells divides a block side): g0's is g0 / k.
    const uint32_t x = static_cast<uint32_t>((g0.x >> kRegionShift) - region_origin_.x),
                   y = static_cast<uint32_t>((g0.y >> kRegionShift) - region_origin_.y),
                   z = static_cast<uint32_t>((g0.z >> kRegionShift) - region_origin_.z);
    if (x >= region_dims_[0] || y >= region_dims_[1] || z >= region_dims_[2]) {
      return std::numeric_limits<float>::quiet_NaN();
    }
    return region_grid_[x + size_t(region_dims_[0]) * (y + size_t(region_dims_[1]) * z)];
  }
  // The trilinear cell of p_W: its first corner, with *u = p_W in voxel units − ½ (the blend's frame).
  GlobalVoxelIndex CellOf(const Vec3f& p_W, Vec3f* u) const;
  // lower[k] = CellBound(cell of sphere k's centre) − its radius, for the m spheres (NaN where
  // no region bounds the centre); eight at a time with AVX2 over the region grid.
  void LowerBounds(const Vec4f* spheres, size_t m, float* lower) const;
  // The distance at p_W (cell g0, u as CellOf gives them) as SampleDistances reads it, bounds aside.
  DistanceSample Exact(int32_t brick, const Vec3f& p_W, const Vec3f& u, const GlobalVoxelIndex& g0,
                       Interpolation interpolation) const;
  template <bool kGradient>
  DistanceSample TrilinearIn(const float* brick, const VoxelIndex& v0, const Vec3f& u,
                             const GlobalVoxelIndex& g0) const;
  template <bool kGradient>
  DistanceSample Trilinear(const Vec3f& p_W) const;
  // Trilinear reads of many points, eight at a time (internal/trilinear.h): the same answers.
  template <bool kGradient>
  void TrilinearReads(Span<const Vec3f> points_W, Span<DistanceSample> out) const;
  // With AVX2 and the dense index: TrilinearReads' fetch of lanes [0, m) by gathers.
  void GatherCorners(internal::EightCells* c, size_t m) const;
  DistanceSample NearestDistance(const Vec3f& p_W) const;

  // A vector whose resize leaves floats uninitialised: the bricks' 100 MB of a 2 cm room are all
  // written once by the build, which then pays each page's fault as it goes (and can stop).
  struct UninitialisedFloats : std::allocator<float> {
    template <typename U>
    struct rebind {
      using other = UninitialisedFloats;
    };
    void construct(float* p) noexcept { ::new (static_cast<void*>(p)) float; }
  };
  std::vector<float, UninitialisedFloats> values_;  // bricks one after another, x fastest
  std::vector<float> bounds_;  // kRegionsPerBrick region bounds per brick, x fastest (sparse index only)
  bool stopped_{false};
  bool gather_ready_{false};  // the dense index is there and every value has a 32-bit index
  size_t bricks_built_{0};    // all of them unless stopped_
  size_t num_bricks_{0};
  // Brick number per block over the layer's block bounding box (-1: none) when that box is at
  // most kMaxDenseFactor times the block count; else a hash map.
  std::vector<int32_t> dense_;
  BlockIndex dense_origin_;
  uint32_t dense_dims_[3] = {0, 0, 0};
  absl::flat_hash_map<BlockIndex, int32_t, IndexHash> sparse_;
  // With the dense index: every region's bound over the same box, in region units, x fastest.
  std::vector<float> region_grid_;
  GlobalVoxelIndex region_origin_;
  uint32_t region_dims_[3] = {0, 0, 0};
  float max_distance_m_;
  float voxel_m_;
  float inv_voxel_;
};

}  // namespace clearance
