#include "clearance/mapping/region.h"

#include <cmath>
#include <string>
#include <vector>

namespace clearance {

Status Region::Validate() const {
  if (shape == Shape::kBox) {
    if (!min_m.allFinite()) return InvalidArgument("box.min_m is not finite");
    if (!max_m.allFinite()) return InvalidArgument("box.max_m is not finite");
    for (int a = 0; a < 3; ++a) {
      if (!(min_m[a] < max_m[a])) {
        return InvalidArgument("box.min_m must be below box.max_m on every axis (axis " + std::to_string(a) + ": " +
                               std::to_string(min_m[a]) + " >= " + std::to_string(max_m[a]) + ")");
      }
    }
    return Status::Ok();
  }
  if (!center_m.allFinite()) return InvalidArgument("sphere.center_m is not finite");
  if (!std::isfinite(radius_m) || radius_m <= 0.0f) {
    return InvalidArgument("sphere.radius_m must be finite and > 0, got " + std::to_string(radius_m));
  }
  return Status::Ok();
}

bool Region::Contains(const Vec3f& p) const {
  if (shape == Shape::kBox) return (p.array() >= min_m.array()).all() && (p.array() <= max_m.array()).all();
  return (p - center_m).squaredNorm() <= radius_m * radius_m;
}

bool Region::ContainsBlock(const BlockIndex& b, float voxel_size_m) const {
  // The region is convex: it holds the block's voxel centres when it holds the corners of their box.
  const GlobalVoxelIndex first = GlobalVoxelFromBlockAndVoxel(b, {0, 0, 0});
  const GlobalVoxelIndex last =
      GlobalVoxelFromBlockAndVoxel(b, {kVoxelsPerSide - 1, kVoxelsPerSide - 1, kVoxelsPerSide - 1});
  const Vec3f lo = VoxelCenter(first, voxel_size_m), hi = VoxelCenter(last, voxel_size_m);
  for (int c = 0; c < 8; ++c) {
    if (!Contains({c & 1 ? hi.x() : lo.x(), c & 2 ? hi.y() : lo.y(), c & 4 ? hi.z() : lo.z()})) return false;
  }
  return true;
}

Expected<ClearRegionReport> ClearTsdfRegion(const Region& region, ClearTo clear_to, float truncation_m,
                                            float free_weight, size_t max_voxels, TsdfLayer* layer) {
  CLEARANCE_RETURN_IF_ERROR(region.Validate());
  if (!(truncation_m > 0.0f)) return InvalidArgument("truncation_m must be > 0");
  if (!(free_weight > 0.0f)) return InvalidArgument("free_weight must be > 0");
  const float v = layer->voxel_size_m();
  if (!WithinMapRange(region.lower(), v) || !WithinMapRange(region.upper(), v)) {
    return InvalidArgument("region reaches beyond the map's range ±" + std::to_string(MaxCoordinateM(v)) + " m");
  }
  const GlobalVoxelIndex lo = GlobalVoxelFromPoint(region.lower(), layer->inv_voxel_size());
  const GlobalVoxelIndex hi = GlobalVoxelFromPoint(region.upper(), layer->inv_voxel_size());
  const double count = double(hi.x - lo.x + 1) * double(hi.y - lo.y + 1) * double(hi.z - lo.z + 1);
  if (clear_to == ClearTo::kFree && count > static_cast<double>(max_voxels)) {
    return Status(StatusCode::kResourceExhausted, "region spans " + std::to_string(static_cast<uint64_t>(count)) +
                                                      " voxels, more than the limit of " + std::to_string(max_voxels));
  }
  ClearRegionReport report;
  const BlockIndex blo = BlockFromGlobalVoxel(lo), bhi = BlockFromGlobalVoxel(hi);
  // Forgetting visits only blocks that exist: over a region wider than the map, the map's own
  // blocks (the work is then bounded by the map, not by the region).
  const double region_blocks = double(bhi.x - blo.x + 1) * double(bhi.y - blo.y + 1) * double(bhi.z - blo.z + 1);
  std::vector<BlockIndex> blocks;
  if (clear_to == ClearTo::kUnknown && region_blocks > static_cast<double>(layer->num_blocks())) {
    layer->ForEachBlock([&](const BlockIndex& b, const TsdfBlock&) {
      if (b.x >= blo.x && b.x <= bhi.x && b.y >= blo.y && b.y <= bhi.y && b.z >= blo.z && b.z <= bhi.z) {
        blocks.push_back(b);
      }
    });
  } else {
    blocks.reserve(static_cast<size_t>(region_blocks));
    for (int bz = blo.z; bz <= bhi.z; ++bz)
      for (int by = blo.y; by <= bhi.y; ++by)
        for (int bx = blo.x; bx <= bhi.x; ++bx) blocks.push_back({bx, by, bz});
  }
  {
    {
      for (const BlockIndex& b : blocks) {
        const TsdfBlock* existing = layer->GetBlock(b);
        if (existing == nullptr && clear_to == ClearTo::kUnknown) continue;
        if (clear_to == ClearTo::kUnknown && region.ContainsBlock(b, v)) {
          // Forgotten whole: the block goes without being copied or visited voxel by voxel.
          for (const TsdfVoxel& voxel : existing->voxels) {
            report.voxels_changed += voxel.distance_m != TsdfVoxel{}.distance_m || voxel.weight != TsdfVoxel{}.weight;
          }
          layer->RemoveBlock(b);
          report.removed_blocks.insert(b);
          continue;
        }
        // Find the voxels that change before touching the block, so that a block a snapshot
        // shares is copied only when it really changes.
        TsdfBlock* block = nullptr;
        bool created = false;
        for (int i = 0; i < kVoxelsPerBlock; ++i) {
          const GlobalVoxelIndex g = GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i));
          if (!region.Contains(VoxelCenter(g, v))) continue;
          const TsdfVoxel current = existing != nullptr ? existing->voxels[i] : TsdfVoxel{};
          TsdfVoxel next = current;
          if (clear_to == ClearTo::kUnknown) {
            next = TsdfVoxel{};
          } else {
            next.distance_m = truncation_m;
            next.weight = std::max(current.weight, free_weight);
          }
          if (next.distance_m == current.distance_m && next.weight == current.weight) continue;
          if (block == nullptr) {
            block = existing != nullptr ? layer->GetMutableBlock(b) : layer->AllocateBlock(b, &created);
          }
          block->voxels[i] = next;
          ++report.voxels_changed;
        }
        if (block == nullptr) continue;
        bool any_observed = false;
        for (const TsdfVoxel& voxel : block->voxels) any_observed |= voxel.weight > 0.0f;
        if (!any_observed) {
          layer->RemoveBlock(b);
          report.removed_blocks.insert(b);
        } else {
          report.touched_blocks.insert(b);
        }
      }
    }
  }
  return report;
}

}  // namespace clearance
