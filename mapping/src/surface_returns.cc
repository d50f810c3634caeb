#include "clearance/mapping/surface_returns.h"

#include <cmath>

namespace clearance {
namespace {

// Diagonal k is (±1, ±1, ±1) with bit a of k giving the sign along axis a (set: negative). The
// comparisons need no normalisation.
inline float AlongDiagonal(int k, const Vec3f& p) {
  return ((k & 1) ? -p.x() : p.x()) + ((k & 2) ? -p.y() : p.y()) + ((k & 4) ? -p.z() : p.z());
}

}  // namespace

SurfaceReturns::SurfaceReturns(float voxel_size_m)
    : voxel_size_m_(voxel_size_m), inv_voxel_size_(1.0f / voxel_size_m) {}

void SurfaceReturns::Add(const Vec3f& p_W) {
  const GlobalVoxelIndex g = GlobalVoxelFromPoint(p_W, inv_voxel_size_);
  auto [it, created] = voxels_.try_emplace(g);
  Points& kept = it->second;
  if (created) {
    kept.fill(p_W);
    return;
  }
  for (int k = 0; k < kKept; ++k) {
    if (AlongDiagonal(k, p_W) > AlongDiagonal(k, kept[k])) kept[k] = p_W;
  }
}

size_t SurfaceReturns::AddDepth(const DepthImage& depth, const PinholeCamera& camera, const Transform& T_W_S,
                                float min_range_m, float max_range_m) {
  size_t added = 0;
  for (int v = 0; v < depth.height; ++v) {
    for (int u = 0; u < depth.width; ++u) {
      const float z = depth.at(u, v);
      // As the projective integrator: the depth along the optical axis is the range.
      if (!std::isfinite(z) || z <= 0.0f || z < min_range_m || z > max_range_m) continue;
      Add(T_W_S * (camera.RayThroughPixel(static_cast<float>(u), static_cast<float>(v)) * z));
      ++added;
    }
  }
  return added;
}

size_t SurfaceReturns::AddPoints(const PointCloud& cloud, const Transform& T_W_S, float min_range_m,
                                 float max_range_m) {
  size_t added = 0;
  for (size_t i = 0; i < cloud.points_S.size(); ++i) {
    const Vec3f& p_S = cloud.points_S[i];
    if (!p_S.allFinite()) continue;
    if (!cloud.confidence.empty() && !(cloud.confidence[i] > 0.0f)) continue;  // the sensor vouches nothing
    const float range = p_S.norm();
    if (range < min_range_m || range > max_range_m) continue;
    Add(T_W_S * p_S);
    ++added;
  }
  return added;
}

bool SurfaceReturns::SurfaceNear(const TsdfLayer& tsdf, const GlobalVoxelIndex& g, float min_weight) {
  bool inside = false, outside = false;
  for (int dz = -1; dz <= 1; ++dz) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const TsdfVoxel* t = tsdf.GetVoxel({g.x + dx, g.y + dy, g.z + dz});
        if (t == nullptr || t->weight < min_weight) continue;
        (t->distance_m < 0.0f ? inside : outside) = true;
        if (inside && outside) return true;
      }
    }
  }
  return false;
}

size_t SurfaceReturns::Prune(const TsdfLayer& tsdf, float min_weight) {
  const size_t before = voxels_.size();
  absl::erase_if(voxels_, [&](const auto& entry) { return !SurfaceNear(tsdf, entry.first, min_weight); });
  return before - voxels_.size();
}

}  // namespace clearance
