#pragma once

#include <memory>
#include <vector>

#include "clearance/mapping/distance_field.h"
#include "clearance/mapping/layer.h"

namespace clearance {

/// A DistanceField over an immutable ESDF layer. Trilinear reads need all 8 surrounding voxel
/// centres observed (else the answer is kUnknown); the gradient is that of the trilinear field.
/// Thread-safe; never allocates per call.
class EsdfField final : public DistanceField {
 public:
  /// `layer` must not change while this field reads it (give it a snapshot).
  EsdfField(std::shared_ptr<const EsdfLayer> layer, float max_distance_m);

  DistanceSample Sample(const Vec3f& p_W, Interpolation interpolation) const override;
  void SampleBatch(Span<const Vec3f> points_W, Interpolation interpolation, Span<DistanceSample> out) const override;
  void SampleDistances(Span<const Vec3f> points_W, Interpolation interpolation,
                       Span<DistanceSample> out) const override;
  FieldCapabilities capabilities() const override;

  const EsdfLayer& layer() const { return *layer_; }

 private:
  template <bool kGradient>
  DistanceSample TrilinearImpl(const Vec3f& p_W) const;
  DistanceSample NearestDistance(const Vec3f& p_W) const;
  DistanceSample Nearest(const Vec3f& p_W) const;
  DistanceSample Trilinear(const Vec3f& p_W) const { return TrilinearImpl<true>(p_W); }
  // Trilinear reads of many points, eight at a time (internal/trilinear.h): the same answers.
  template <bool kGradient>
  void TrilinearReads(Span<const Vec3f> points_W, Span<DistanceSample> out) const;
  // The distances at the 8 corners of the trilinear cell whose first corner is g0, corner c at
  // d[c * stride]; false when one is missing or unobserved (d is then partly written).
  bool Corners(const GlobalVoxelIndex& g0, float* d, size_t stride) const;
  // Corners when all eight lie in `block` (v0.x, v0.y, v0.z < kVoxelsPerSide − 1).
  static bool CornersInBlock(const EsdfBlock& block, const VoxelIndex& v0, float* d, size_t stride);
  const EsdfBlock* Block(const BlockIndex& b) const;
  const EsdfVoxel* Voxel(const GlobalVoxelIndex& g) const;

  std::shared_ptr<const EsdfLayer> layer_;
  // A dense array of block pointers over the layer's block bounding box, when that box is at most
  // kMaxDenseFactor times the block count (else lookups go to the hash map): a query then costs
  // an index computation instead of a hash probe.
  std::vector<const EsdfBlock*> dense_;
  BlockIndex dense_origin_;
  int dense_dims_[3] = {0, 0, 0};
  float max_distance_m_;
  float voxel_m_;
  float inv_voxel_;
};

}  // namespace clearance
