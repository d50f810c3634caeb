#include "clearance/mapping/surface_returns.h"

#include <algorithm>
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
  // Neighbouring pixels mostly fall in one voxel: the last one's points are kept at hand (the
  // pointer is renewed by every insertion, which alone can move the table's slots).
  if (last_points_ != nullptr && g == last_voxel_) {
    bool changed = false;
    for (int k = 0; k < kKept; ++k) {
      if (AlongDiagonal(k, p_W) > AlongDiagonal(k, (*last_points_)[k])) {
        (*last_points_)[k] = p_W;
        changed = true;
      }
    }
    if (changed && !(BlockFromGlobalVoxel(g) == last_changed_)) {
      changed_.insert(BlockFromGlobalVoxel(g));
      last_changed_ = BlockFromGlobalVoxel(g);
    }
    return;
  }
  auto [it, created] = voxels_.try_emplace(g);
  Points& kept = it->second;
  last_voxel_ = g;
  last_points_ = &kept;
  bool changed = created;
  if (created) {
    kept.fill(p_W);
    blocks_[BlockFromGlobalVoxel(g)].push_back(g);
  } else {
    for (int k = 0; k < kKept; ++k) {
      if (AlongDiagonal(k, p_W) > AlongDiagonal(k, kept[k])) {
        kept[k] = p_W;
        changed = true;
      }
    }
  }
  if (!changed) return;
  const BlockIndex b = BlockFromGlobalVoxel(g);
  if (b == last_changed_) return;
  changed_.insert(b);
  last_changed_ = b;
}

void SurfaceReturns::Clear() {
  voxels_.clear();
  last_points_ = nullptr;
  blocks_.clear();
  changed_.clear();
  last_changed_ = {INT32_MIN, INT32_MIN, INT32_MIN};
}

BlockSet SurfaceReturns::TakeChanged() {
  BlockSet out;
  out.swap(changed_);
  last_changed_ = {INT32_MIN, INT32_MIN, INT32_MIN};
  return out;
}

void SurfaceReturns::EraseFromBlock(const BlockIndex& b, const GlobalVoxelIndex& g) {
  auto it = blocks_.find(b);
  if (it == blocks_.end()) return;
  std::vector<GlobalVoxelIndex>& list = it->second;
  for (size_t i = 0; i < list.size(); ++i) {
    if (!(list[i] == g)) continue;
    list[i] = list.back();
    list.pop_back();
    break;
  }
  if (list.empty()) blocks_.erase(it);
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
  last_points_ = nullptr;
  const size_t before = voxels_.size();
  absl::erase_if(voxels_, [&](const auto& entry) { return !SurfaceNear(tsdf, entry.first, min_weight); });
  if (voxels_.size() == before) return 0;
  absl::erase_if(blocks_, [&](auto& entry) {
    std::vector<GlobalVoxelIndex>& list = entry.second;
    list.erase(std::remove_if(list.begin(), list.end(), [&](const GlobalVoxelIndex& g) { return !voxels_.contains(g); }),
               list.end());
    return list.empty();
  });
  return before - voxels_.size();
}

size_t SurfaceReturns::PruneNear(const TsdfLayer& tsdf, const BlockSet& blocks, float min_weight) {
  last_points_ = nullptr;
  size_t forgotten = 0;
  std::vector<GlobalVoxelIndex> stale;
  for (const BlockIndex& b : blocks) {
    const GlobalVoxelIndex lo = GlobalVoxelFromBlockAndVoxel(b, {0, 0, 0});
    for (int n = 0; n < 27; ++n) {
      const BlockIndex nb{b.x + n % 3 - 1, b.y + (n / 3) % 3 - 1, b.z + n / 9 - 1};
      auto it = blocks_.find(nb);
      if (it == blocks_.end()) continue;
      stale.clear();
      for (const GlobalVoxelIndex& g : it->second) {
        // Within b's voxels or their one-voxel shell.
        if (g.x < lo.x - 1 || g.y < lo.y - 1 || g.z < lo.z - 1 || g.x > lo.x + kVoxelsPerSide ||
            g.y > lo.y + kVoxelsPerSide || g.z > lo.z + kVoxelsPerSide) {
          continue;
        }
        if (!SurfaceNear(tsdf, g, min_weight)) stale.push_back(g);
      }
      for (const GlobalVoxelIndex& g : stale) {
        voxels_.erase(g);
        EraseFromBlock(nb, g);
        ++forgotten;
      }
    }
  }
  return forgotten;
}

}  // namespace clearance
