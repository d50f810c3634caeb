#include "clearance/mapping/surface_returns.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

namespace clearance {

SurfaceReturns::SurfaceReturns(float voxel_size_m)
    : voxel_size_m_(voxel_size_m), inv_voxel_size_(1.0f / voxel_size_m) {}

// Diagonal k is (±1, ±1, ±1) with bit a of k giving the sign along axis a (set: negative). The
// comparisons need no normalisation.
inline SurfaceReturns::Projections SurfaceReturns::AlongDiagonals(const Vec3f& p) {
  const float a = p.x() + p.y(), b = p.x() - p.y(), z = p.z();
  return Projections{a + z, -b + z, b + z, -a + z, a - z, -b - z, b - z, -a - z};
}

inline bool SurfaceReturns::Keep(Points* kept, Projections* extent, const Vec3f& p_W) {
  const Projections along = AlongDiagonals(p_W);
  using Mask = int32_t __attribute__((vector_size(32)));
  const Mask farther = along > *extent;
  uint64_t lanes[4];
  std::memcpy(lanes, &farther, sizeof(lanes));
  if ((lanes[0] | lanes[1] | lanes[2] | lanes[3]) == 0) return false;  // the common case
  for (int k = 0; k < kKept; ++k) {
    if (farther[k] == 0) continue;
    (*kept)[k] = p_W;
    (*extent)[k] = along[k];
  }
  return true;
}

void SurfaceReturns::MarkChanged(const BlockIndex& b) {
  if (b == last_changed_) return;
  changed_.insert(b);
  last_changed_ = b;
}

void SurfaceReturns::Add(const Vec3f& p_W) {
  const GlobalVoxelIndex g = GlobalVoxelFromPoint(p_W, inv_voxel_size_);
  // Neighbouring pixels mostly fall in one voxel: the last one's points (and how far they reach
  // along each diagonal) are kept at hand; the pointer is renewed by every insertion, which
  // alone can move the table's slots.
  if (last_points_ == nullptr || !(g == last_voxel_)) {
    auto [it, created] = voxels_.try_emplace(g);
    Points& kept = it->second.points;
    last_voxel_ = g;
    last_points_ = &kept;
    if (created) {
      kept.fill(p_W);
      last_extent_ = AlongDiagonals(p_W);
      blocks_[BlockFromGlobalVoxel(g)].push_back(g);
      MarkChanged(BlockFromGlobalVoxel(g));
      return;
    }
    for (int k = 0; k < kKept; ++k) last_extent_[k] = AlongDiagonals(kept[k])[k];
  }
  if (Keep(last_points_, &last_extent_, p_W)) MarkChanged(BlockFromGlobalVoxel(g));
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
  // In 8×8 tiles: neighbouring pixels mostly fall in one voxel, which Add then finds at hand
  // (row by row, each row would look every voxel up again).
  constexpr int kTile = 8;
  for (int v0 = 0; v0 < depth.height; v0 += kTile) {
    for (int u0 = 0; u0 < depth.width; u0 += kTile) {
      for (int v = v0; v < std::min(v0 + kTile, depth.height); ++v) {
        for (int u = u0; u < std::min(u0 + kTile, depth.width); ++u) {
          const float z = depth.at(u, v);
          // As the projective integrator: the depth along the optical axis is the range.
          if (!std::isfinite(z) || z <= 0.0f || z < min_range_m || z > max_range_m) continue;
          Add(T_W_S * (camera.RayThroughPixel(static_cast<float>(u), static_cast<float>(v)) * z));
          ++added;
        }
      }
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

void SurfaceReturns::Forget(const BlockIndex& b, const GlobalVoxelIndex& g) {
  voxels_.erase(g);
  EraseFromBlock(b, g);
  changed_.insert(b);
}

size_t SurfaceReturns::SeeThrough(const DepthImage& depth, const PinholeCamera& camera, const Transform& T_W_S,
                                  const BlockSet& blocks, float margin_m, int max_misses) {
  last_points_ = nullptr;
  const Transform T_S_W = T_W_S.inverse();
  size_t forgotten = 0;
  std::vector<GlobalVoxelIndex> stale;
  for (const BlockIndex& b : blocks) {
    auto list = blocks_.find(b);
    if (list == blocks_.end()) continue;
    stale.clear();
    for (const GlobalVoxelIndex& g : list->second) {
      Kept& kept = voxels_.find(g)->second;
      int seen = 0, through = 0;
      Vec3f points[kKept];
      const int n = Distinct(kept.points, points);
      for (int k = 0; k < n; ++k) {
        const Vec3f p = T_S_W * points[k];
        if (!(p.z() > 0.0f)) continue;
        const float u = std::round(camera.fx * p.x() / p.z() + camera.cx);
        const float v = std::round(camera.fy * p.y() / p.z() + camera.cy);
        if (!(u >= 0.0f && v >= 0.0f && u < static_cast<float>(depth.width) && v < static_cast<float>(depth.height)))
          continue;
        const float d = depth.at(static_cast<int>(u), static_cast<int>(v));
        if (!std::isfinite(d) || d <= 0.0f) continue;  // no return: no evidence either way
        if (d > p.z() + margin_m) {
          ++through;
        } else if (d > p.z() - margin_m) {
          ++seen;
        }
      }
      if (seen > 0) {
        kept.misses = 0;
      } else if (through > 0 && ++kept.misses >= max_misses) {
        stale.push_back(g);
      }
    }
    for (const GlobalVoxelIndex& g : stale) Forget(b, g);
    forgotten += stale.size();
  }
  return forgotten;
}

size_t SurfaceReturns::ForgetBlocks(const BlockSet& blocks) {
  last_points_ = nullptr;
  size_t forgotten = 0;
  for (const BlockIndex& b : blocks) {
    auto list = blocks_.find(b);
    if (list == blocks_.end()) continue;
    for (const GlobalVoxelIndex& g : list->second) voxels_.erase(g);
    forgotten += list->second.size();
    blocks_.erase(list);
    changed_.insert(b);
  }
  return forgotten;
}

size_t SurfaceReturns::ForgetRegion(const Region& region) {
  last_points_ = nullptr;
  // Block by block: each block's list is filtered in one pass (erasing voxel by voxel would search
  // the list once per voxel), and a block the region leaves as it was is not marked changed.
  size_t forgotten = 0;
  std::vector<BlockIndex> emptied;
  for (auto& [b, list] : blocks_) {
    const size_t before = list.size();
    if (region.ContainsBlock(b, voxel_size_m_)) {
      for (const GlobalVoxelIndex& g : list) voxels_.erase(g);
      list.clear();
    } else {
      std::erase_if(list, [&](const GlobalVoxelIndex& g) {
        if (!region.Contains(VoxelCenter(g, voxel_size_m_))) return false;
        voxels_.erase(g);
        return true;
      });
    }
    if (list.size() == before) continue;
    forgotten += before - list.size();
    changed_.insert(b);
    if (list.empty()) emptied.push_back(b);
  }
  for (const BlockIndex& b : emptied) blocks_.erase(b);
  return forgotten;
}

}  // namespace clearance
