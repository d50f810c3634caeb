// The incremental ESDF (Voxblox's design, made exact in the way of FIESTA and of Lau et al.'s
// dynamic Euclidean distance maps): every voxel keeps the offset to its nearest surface site.
// After an integration, only the voxels of the touched blocks and their one-voxel shell can change
// site status. A removed site starts a raise wavefront that clears exactly the voxels whose
// nearest site it was (found by following their offsets); the cleared region's border and every
// new site start a lower wavefront that hands nearest sites on to the 26 neighbours while that
// shortens their distance. The wavefronts are ordered by distance (a bucket queue) and stop at
// the maximum distance. Handing sites on through neighbours is exact except in rare
// configurations where a voxel's nearest site reaches none of its neighbours first; the tests
// measure how often and by how much.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "internal/esdf_updaters.h"

namespace clearance::internal {
namespace {

using VoxelMap = absl::flat_hash_map<GlobalVoxelIndex, Vec3f, IndexHash>;

int64_t SquaredNorm(const int16_t o[3]) {
  return int64_t{o[0]} * o[0] + int64_t{o[1]} * o[1] + int64_t{o[2]} * o[2];
}

// Voxels ordered by floor(distance in voxels); pushes below the current bucket join it.
class BucketQueue {
 public:
  void Push(const GlobalVoxelIndex& g, int64_t squared) {
    size_t bucket = static_cast<size_t>(std::sqrt(static_cast<double>(squared)));
    bucket = std::max(bucket, current_);
    if (bucket >= buckets_.size()) buckets_.resize(bucket + 1);
    buckets_[bucket].push_back(g);
    ++size_;
  }
  bool Pop(GlobalVoxelIndex* g) {
    while (current_ < buckets_.size() && buckets_[current_].empty()) ++current_;
    if (current_ >= buckets_.size()) return false;
    *g = buckets_[current_].back();
    buckets_[current_].pop_back();
    --size_;
    return true;
  }
  void Reset() {
    for (auto& b : buckets_) b.clear();
    current_ = 0;
    size_ = 0;
  }
  size_t size() const { return size_; }

 private:
  std::vector<std::vector<GlobalVoxelIndex>> buckets_;
  size_t current_{0};
  size_t size_{0};
};

class IncrementalEsdfUpdater final : public EsdfUpdater {
 public:
  explicit IncrementalEsdfUpdater(const EsdfConfig& config) : EsdfUpdater(config) {}
  EsdfUpdaterType type() const override { return EsdfUpdaterType::kIncremental; }

  Expected<EsdfUpdateReport> Rebuild(const TsdfLayer& tsdf, EsdfLayer* esdf) override {
    esdf->Clear();
    crossings_.clear();
    BlockSet all;
    for (const BlockIndex& b : tsdf.BlockIndices()) all.insert(b);
    return Update(tsdf, all, {}, esdf);
  }

  Expected<EsdfUpdateReport> Update(const TsdfLayer& tsdf, const BlockSet& touched, const BlockSet& removed,
                                    EsdfLayer* esdf) override {
    const auto t0 = std::chrono::steady_clock::now();
    if (std::abs(tsdf.voxel_size_m() - esdf->voxel_size_m()) > 1e-7f) {
      return InvalidArgument("ESDF voxel size " + std::to_string(esdf->voxel_size_m()) + " differs from the TSDF's " +
                             std::to_string(tsdf.voxel_size_m()));
    }
    EsdfUpdateReport report;
    tsdf_ = &tsdf;
    esdf_ = esdf;
    voxel_ = tsdf.voxel_size_m();
    const double cap_vox = config_.max_distance_m / voxel_ + 1.0;
    cap_sq_ = static_cast<int64_t>(cap_vox * cap_vox);
    raise_.Reset();
    lower_.Reset();
    dirty_.clear();
    cached_index_ = {INT32_MIN, INT32_MIN, INT32_MIN};
    cached_block_ = nullptr;

    // 1. Blocks whose TSDF block is gone: their sites are removed (raise), the blocks go last.
    std::vector<BlockIndex> dying;
    for (const BlockIndex& b : removed) {
      if (tsdf.GetBlock(b) != nullptr || esdf->GetBlock(b) == nullptr) continue;
      dying.push_back(b);
      EsdfBlock* block = MutableBlock(b);
      for (int i = 0; i < kVoxelsPerBlock; ++i) {
        EsdfVoxel& v = block->voxels[i];
        const GlobalVoxelIndex g = GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i));
        v.flags &= static_cast<uint8_t>(~esdf_flags::kObserved);
        if (v.is_site()) RemoveSite(g, &v);
      }
    }
    // 2. New TSDF blocks get ESDF blocks, seeded from their allocated neighbours.
    std::vector<BlockIndex> fresh;
    for (const BlockIndex& b : touched) {
      if (tsdf.GetBlock(b) == nullptr || esdf->GetBlock(b) != nullptr) continue;
      EsdfBlock* block = esdf->AllocateBlock(b);
      for (EsdfVoxel& v : block->voxels) v.distance_m = config_.max_distance_m;
      fresh.push_back(b);
    }
    cached_index_ = {INT32_MIN, INT32_MIN, INT32_MIN};
    for (const BlockIndex& b : fresh) SeedFromNeighbours(b);
    // 3. Site changes in the touched blocks and their one-voxel shell.
    for (const BlockIndex& b : touched) {
      if (tsdf.GetBlock(b) == nullptr) continue;
      const GlobalVoxelIndex base = GlobalVoxelFromBlockAndVoxel(b, {0, 0, 0});
      for (int z = -1; z <= kVoxelsPerSide; ++z) {
        for (int y = -1; y <= kVoxelsPerSide; ++y) {
          for (int x = -1; x <= kVoxelsPerSide; ++x) {
            const bool shell = x < 0 || y < 0 || z < 0 || x == kVoxelsPerSide || y == kVoxelsPerSide || z == kVoxelsPerSide;
            RefreshSite({base.x + x, base.y + y, base.z + z}, !shell);
          }
        }
      }
    }
    report.sites = crossings_.size();
    // 4. Raise, then 5. lower.
    Propagate();
    // 6. Distances of every voxel whose site or crossing may have changed.
    for (const BlockIndex& b : touched) {
      if (esdf->GetBlock(b) == nullptr) continue;
      for (int i = 0; i < kVoxelsPerBlock; ++i) dirty_.insert(GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i)));
    }
    for (const GlobalVoxelIndex& d : dirty_) {
      EsdfVoxel* v = MutableVoxel(d);
      if (v == nullptr) continue;
      WriteDistance(d, v);
      report.updated_blocks.insert(BlockFromGlobalVoxel(d));
    }
    report.voxels_updated = dirty_.size();
    for (const BlockIndex& b : dying) {
      esdf->RemoveBlock(b);
      report.updated_blocks.erase(b);
      report.removed_blocks.insert(b);
    }
    report.update_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return report;
  }

 private:
  EsdfBlock* MutableBlock(const BlockIndex& b) {
    if (!(b == cached_index_)) {
      cached_block_ = esdf_->GetMutableBlock(b);
      cached_index_ = b;
    }
    return cached_block_;
  }
  EsdfVoxel* MutableVoxel(const GlobalVoxelIndex& g) {
    EsdfBlock* block = MutableBlock(BlockFromGlobalVoxel(g));
    return block == nullptr ? nullptr : &block->at(VoxelFromGlobalVoxel(g));
  }
  bool IsSite(const GlobalVoxelIndex& g) {
    const EsdfVoxel* v = MutableVoxel(g);
    return v != nullptr && v->is_site();
  }

  void RemoveSite(const GlobalVoxelIndex& g, EsdfVoxel* v) {
    crossings_.erase(g);
    v->flags &= static_cast<uint8_t>(~(esdf_flags::kSite | esdf_flags::kHasSite));
    raise_.Push(g, 0);
    dirty_.insert(g);
  }

  // Re-derives whether voxel g is a site (and, inside a touched block, its observed flag).
  void RefreshSite(const GlobalVoxelIndex& g, bool in_block) {
    EsdfVoxel* v = MutableVoxel(g);
    if (v == nullptr) return;
    if (in_block) {
      const TsdfVoxel* t = tsdf_->GetVoxel(g);
      const bool observed = t != nullptr && t->weight >= config_.min_weight;
      const uint8_t before = v->flags;
      v->flags = observed ? (v->flags | esdf_flags::kObserved) : (v->flags & ~esdf_flags::kObserved);
      if (v->flags != before) dirty_.insert(g);
    }
    Vec3f crossing;
    const bool now = FindSurfaceSite(*tsdf_, g, config_.min_weight, &crossing);
    const bool was = v->is_site();
    if (was && !now) {
      RemoveSite(g, v);
    } else if (now) {
      crossings_[g] = crossing;
      dirty_.insert(g);
      if (!was) {
        v->flags |= esdf_flags::kSite | esdf_flags::kHasSite;
        v->site_offset[0] = v->site_offset[1] = v->site_offset[2] = 0;
        lower_.Push(g, 0);
      }
    }
  }

  // A new block learns of the sites around it from the voxels of its allocated neighbours that
  // face it.
  void SeedFromNeighbours(const BlockIndex& b) {
    const GlobalVoxelIndex base = GlobalVoxelFromBlockAndVoxel(b, {0, 0, 0});
    for (int z = -1; z <= kVoxelsPerSide; ++z) {
      for (int y = -1; y <= kVoxelsPerSide; ++y) {
        for (int x = -1; x <= kVoxelsPerSide; ++x) {
          if (!(x < 0 || y < 0 || z < 0 || x == kVoxelsPerSide || y == kVoxelsPerSide || z == kVoxelsPerSide)) continue;
          const GlobalVoxelIndex g{base.x + x, base.y + y, base.z + z};
          const EsdfVoxel* v = MutableVoxel(g);
          if (v != nullptr && v->has_site()) lower_.Push(g, SquaredNorm(v->site_offset));
        }
      }
    }
  }

  // Raise runs to completion before each lower step, so that no stale site is handed on.
  void Propagate() {
    GlobalVoxelIndex g;
    while (true) {
      if (raise_.Pop(&g)) {
        Raise(g);
      } else if (lower_.Pop(&g)) {
        Lower(g);
      } else {
        break;
      }
    }
  }

  // Raise: g lost its site. Neighbours whose site is gone are cleared in turn; neighbours with a
  // valid site border the cleared region and will re-propagate into it.
  void Raise(const GlobalVoxelIndex& g) {
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          if (dx == 0 && dy == 0 && dz == 0) continue;
          const GlobalVoxelIndex n{g.x + dx, g.y + dy, g.z + dz};
          EsdfVoxel* v = MutableVoxel(n);
          if (v == nullptr || !v->has_site()) continue;
          const GlobalVoxelIndex s{n.x + v->site_offset[0], n.y + v->site_offset[1], n.z + v->site_offset[2]};
          if (IsSite(s)) {
            lower_.Push(n, SquaredNorm(v->site_offset));
          } else {
            v->flags &= static_cast<uint8_t>(~esdf_flags::kHasSite);
            raise_.Push(n, 0);
            dirty_.insert(n);
          }
        }
      }
    }
  }

  // Lower: g hands its site to each neighbour that it brings closer.
  void Lower(const GlobalVoxelIndex& g) {
    EsdfVoxel* gv = MutableVoxel(g);
    if (gv == nullptr || !gv->has_site()) return;
    const GlobalVoxelIndex s{g.x + gv->site_offset[0], g.y + gv->site_offset[1], g.z + gv->site_offset[2]};
    if (!IsSite(s)) {
      // Queued before its site was removed and not reached by that raise: clear it now.
      gv->flags &= static_cast<uint8_t>(~esdf_flags::kHasSite);
      dirty_.insert(g);
      raise_.Push(g, 0);
      return;
    }
    gv = MutableVoxel(g);  // IsSite may have moved the block cache
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          if (dx == 0 && dy == 0 && dz == 0) continue;
          const GlobalVoxelIndex n{g.x + dx, g.y + dy, g.z + dz};
          EsdfVoxel* v = MutableVoxel(n);
          if (v == nullptr) continue;
          const int16_t offset[3] = {static_cast<int16_t>(s.x - n.x), static_cast<int16_t>(s.y - n.y),
                                     static_cast<int16_t>(s.z - n.z)};
          const int64_t d = SquaredNorm(offset);
          if (d > cap_sq_) continue;
          if (v->has_site() && SquaredNorm(v->site_offset) <= d) continue;
          v->site_offset[0] = offset[0];
          v->site_offset[1] = offset[1];
          v->site_offset[2] = offset[2];
          v->flags |= esdf_flags::kHasSite;
          lower_.Push(n, d);
          dirty_.insert(n);
        }
      }
    }
  }

  void WriteDistance(const GlobalVoxelIndex& g, EsdfVoxel* v) {
    float dist = config_.max_distance_m;
    if (v->has_site()) {
      const GlobalVoxelIndex s{g.x + v->site_offset[0], g.y + v->site_offset[1], g.z + v->site_offset[2]};
      auto it = crossings_.find(s);
      if (it != crossings_.end()) dist = std::min(dist, (VoxelCenter(g, voxel_) - it->second).norm());
    }
    const TsdfVoxel* t = tsdf_->GetVoxel(g);
    const bool inside = v->observed() && t != nullptr && t->distance_m < 0.0f;
    v->distance_m = inside ? -dist : dist;
  }

  const TsdfLayer* tsdf_{nullptr};
  EsdfLayer* esdf_{nullptr};
  float voxel_{1.0f};
  int64_t cap_sq_{0};
  VoxelMap crossings_;  // every current site → its crossing point
  BucketQueue raise_;
  BucketQueue lower_;
  absl::flat_hash_set<GlobalVoxelIndex, IndexHash> dirty_;
  BlockIndex cached_index_;
  EsdfBlock* cached_block_{nullptr};
};

}  // namespace

EsdfUpdater* MakeIncrementalEsdfUpdater(const EsdfConfig& config) { return new IncrementalEsdfUpdater(config); }

}  // namespace clearance::internal
