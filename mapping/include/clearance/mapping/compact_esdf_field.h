#pragma once

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "clearance/mapping/distance_field.h"
#include "clearance/mapping/layer.h"

namespace clearance {

namespace internal {
struct EightCells;
}

/// A read-optimised copy of an ESDF layer: what every reader of a published map reads (the
/// snapshot's field), and what planning reads millions of times. Distances are floats, NaN where
/// unobserved, in bricks of 9³ voxels: a block plus the first voxel layer of its +x, +y and +z
/// neighbours, so that the 8 corners of every trilinear read lie in one brick — one brick lookup
/// and eight loads, no branch per corner (an unobserved corner makes the interpolated value NaN),
/// eight reads at a time by gathers where the CPU has them — and a brick is 3.1 KB where
/// EsdfField reads 6 KB blocks plus up to 7 neighbours at block borders. The answers are
/// EsdfField's over the same layer (same floats, same arithmetic, same unknown rule).
/// Immutable and thread-safe; never allocates per call.
///
/// Each brick also keeps the least distance over each of its regions of kRegionCells³ trilinear
/// cells (NaN when any value there is unobserved): every trilinear or nearest read in a region is
/// at least that, so SampleDistancesAbove, FirstNotClear and LeastClearance decide most "is this
/// point farther than t" questions without touching the brick's values.
///
/// Bricks are shared between the copies of successive versions of one map (Update): a new
/// version's copy rebuilds only the bricks whose blocks changed, so its cost follows what changed.
class CompactEsdfField final : public DistanceField {
 public:
  /// A whole copy of `layer` (which it does not keep).
  CompactEsdfField(const EsdfLayer& layer, float max_distance_m);
  /// The copy of `layer` (kept: the next version's Update compares its blocks with it). Bricks
  /// whose blocks are the same objects in `previous`'s layer — a copy of an earlier version of the
  /// same map, or null — are shared with it, the rest built. `bricks_built`, when given, receives
  /// how many were built.
  static std::shared_ptr<const CompactEsdfField> Update(std::shared_ptr<const EsdfLayer> layer, float max_distance_m,
                                                        const CompactEsdfField* previous,
                                                        size_t* bricks_built = nullptr);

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

  size_t num_bricks() const { return bricks_.size(); }
  /// Memory held by the copy (bricks, shared ones included, and index), bytes.
  size_t bytes() const;

 private:
  // No bricks yet: the voxel size of `layer`.
  CompactEsdfField(float max_distance_m, const EsdfLayer& layer);

  static constexpr int kSide = kVoxelsPerSide + 1;
  static constexpr int kBrickSize = kSide * kSide * kSide;

  static constexpr int kRegionsPerSide = kVoxelsPerSide / kRegionCells;
  static constexpr int kRegionsPerBrick = kRegionsPerSide * kRegionsPerSide * kRegionsPerSide;
  static constexpr int kRegionShift = std::countr_zero(static_cast<unsigned>(kRegionCells));
  static_assert(1 << kRegionShift == kRegionCells && kVoxelsPerSide % kRegionCells == 0);
  // A bound's margin over a threshold that covers the rounding of the trilinear blend.
  static constexpr float kBoundSlack = 1e-5f;

  // A block's values (x fastest) and the bounds of its regions (x fastest).
  struct Brick {
    float values[kBrickSize];
    float bounds[kRegionsPerBrick];
  };

  // Fills `brick` from block b of `layer` and its +x/+y/+z neighbours.
  static void BuildBrick(const EsdfLayer& layer, const BlockIndex& b, Brick* brick);
  // The dense index over the bricks' block box, when that box is small enough.
  void BuildIndex();

  // Block b's brick, nullptr when the layer has no such block.
  const Brick* BrickAt(const BlockIndex& b) const {
    if (!dense_.empty()) {
      const uint32_t x = static_cast<uint32_t>(b.x - dense_origin_.x), y = static_cast<uint32_t>(b.y - dense_origin_.y),
                     z = static_cast<uint32_t>(b.z - dense_origin_.z);
      if (x >= dense_dims_[0] || y >= dense_dims_[1] || z >= dense_dims_[2]) return nullptr;
      return dense_[x + size_t(dense_dims_[0]) * (y + size_t(dense_dims_[1]) * z)];
    }
    const auto it = bricks_.find(b);
    return it == bricks_.end() ? nullptr : it->second.get();
  }
  // The distance bound of the region holding the cell whose first corner is v, in `brick`.
  static float RegionBound(const Brick& brick, const VoxelIndex& v) {
    constexpr int k = kRegionCells;
    return brick.bounds[v.x / k + kRegionsPerSide * (v.y / k + kRegionsPerSide * (v.z / k))];
  }
  // The bound of the region holding the cell whose first corner is global voxel g0: NaN where no
  // brick (or something unobserved) is there.
  float CellBound(const GlobalVoxelIndex& g0) const {
    const Brick* brick = BrickAt(BlockFromGlobalVoxel(g0));
    return brick == nullptr ? std::numeric_limits<float>::quiet_NaN() : RegionBound(*brick, VoxelFromGlobalVoxel(g0));
  }
  // The trilinear cell of p_W: its first corner, with *u = p_W in voxel units − ½ (the blend's frame).
  GlobalVoxelIndex CellOf(const Vec3f& p_W, Vec3f* u) const;
  // lower[k] = CellBound(cell of sphere k's centre) − its radius, for the m spheres (NaN where
  // no region bounds the centre); eight at a time with AVX2 over the dense index.
  void LowerBounds(const Vec4f* spheres, size_t m, float* lower) const;
  // The distance at p_W (cell g0, u as CellOf gives them) as SampleDistances reads it, bounds aside.
  DistanceSample Exact(const Brick* brick, const Vec3f& p_W, const Vec3f& u, const GlobalVoxelIndex& g0,
                       Interpolation interpolation) const;
  template <bool kGradient>
  DistanceSample TrilinearIn(const float* values, const VoxelIndex& v0, const Vec3f& u,
                             const GlobalVoxelIndex& g0) const;
  template <bool kGradient>
  DistanceSample Trilinear(const Vec3f& p_W) const;
  // Trilinear reads of many points, eight at a time (internal/trilinear.h): the same answers.
  template <bool kGradient>
  void TrilinearReads(Span<const Vec3f> points_W, Span<DistanceSample> out) const;
  // With AVX2 and the dense index: TrilinearReads' fetch of lanes [0, m) by gathers.
  void GatherCorners(internal::EightCells* c, size_t m) const;
  DistanceSample NearestDistance(const Vec3f& p_W) const;

  // Every block's brick (shared with other versions' copies).
  absl::flat_hash_map<BlockIndex, std::shared_ptr<const Brick>, IndexHash> bricks_;
  // Brick per block over the bricks' block bounding box (null: none) when that box is at most
  // kMaxDenseFactor times the brick count; else lookups go to bricks_.
  std::vector<const Brick*> dense_;
  BlockIndex dense_origin_;
  uint32_t dense_dims_[3] = {0, 0, 0};
  std::shared_ptr<BlockPool<Brick>> pool_;   // where the bricks come from (shared by Update's copies)
  std::shared_ptr<const EsdfLayer> source_;  // the layer copied (Update only): what the next Update compares with
  float max_distance_m_;
  float voxel_m_;
  float inv_voxel_;
};

}  // namespace clearance
