// The incremental ESDF (Voxblox's design, made exact in the way of FIESTA and of Lau et al.'s
// dynamic Euclidean distance maps): every voxel keeps the offset to its nearest surface site.
// After an integration, only the voxels of the touched blocks and their one-voxel shell can change
// site status. A removed site starts a raise wavefront that clears exactly the voxels whose
// nearest site it was (found by following their offsets); the cleared region's border and every
// new site start a lower wavefront that hands nearest sites on to the 26 neighbours while that
// shortens their distance. The wavefronts are ordered by distance (a bucket queue) and stop at
// the maximum distance. Handing sites on through neighbours is exact except in rare
// configurations where a voxel's nearest site reaches none of its neighbours first; the tests
// and `clearance-bench esdf` measure how often and by how much.
//
// Speed: site detection reads the 27 blocks around a touched block through pointers fetched once
// per block (no hashing per voxel); a site voxel keeps its own sub-voxel crossing, so distances
// are written without a side table; changes are tracked per block.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <vector>

#include "internal/esdf_updaters.h"

namespace clearance::internal {
namespace {

int64_t SquaredNorm(int x, int y, int z) { return int64_t{x} * x + int64_t{y} * y + int64_t{z} * z; }

// Voxels ordered exactly by squared distance (voxels², an integer: one bucket each), with the
// distance they were queued at, so that an entry made stale by a later improvement is skipped
// instead of propagated twice. Pushes below the current bucket join it.
class BucketQueue {
 public:
  struct Entry {
    GlobalVoxelIndex voxel;
    int64_t squared;
  };
  void Push(const GlobalVoxelIndex& g, int64_t squared) {
    const size_t bucket = std::max(static_cast<size_t>(squared), current_);
    if (bucket >= buckets_.size()) buckets_.resize(bucket + 1);
    buckets_[bucket].push_back({g, squared});
  }
  bool Pop(Entry* e) {
    while (current_ < buckets_.size() && buckets_[current_].empty()) ++current_;
    if (current_ >= buckets_.size()) return false;
    *e = buckets_[current_].back();
    buckets_[current_].pop_back();
    return true;
  }
  void Reset() {
    for (auto& b : buckets_) b.clear();
    current_ = 0;
  }

 private:
  std::vector<std::vector<Entry>> buckets_;
  size_t current_{0};
};

// The 3×3×3 blocks around a centre block, addressed by voxel coordinates relative to the centre
// block's first voxel, each in [−kVoxelsPerSide, 2·kVoxelsPerSide).
template <typename BlockT>
class Neighbourhood {
 public:
  template <typename Fetch>
  Neighbourhood(const BlockIndex& center, Fetch&& fetch) {
    for (int i = 0; i < 27; ++i) blocks_[i] = fetch(BlockIndex{center.x + i % 3 - 1, center.y + (i / 3) % 3 - 1, center.z + i / 9 - 1});
  }
  auto* At(int x, int y, int z) const {
    const int bx = (x + kVoxelsPerSide) >> kVoxelsPerSideLog2, by = (y + kVoxelsPerSide) >> kVoxelsPerSideLog2,
              bz = (z + kVoxelsPerSide) >> kVoxelsPerSideLog2;
    BlockT* b = blocks_[bx + 3 * by + 9 * bz];
    using VoxelPtr = decltype(&b->voxels[0]);
    if (b == nullptr) return static_cast<VoxelPtr>(nullptr);
    constexpr int kMask = kVoxelsPerSide - 1;
    return &b->voxels[(x & kMask) + kVoxelsPerSide * ((y & kMask) + kVoxelsPerSide * (z & kMask))];
  }

 private:
  BlockT* blocks_[27];
};

class IncrementalEsdfUpdater final : public EsdfUpdater {
 public:
  explicit IncrementalEsdfUpdater(const EsdfConfig& config) : EsdfUpdater(config) {}
  EsdfUpdaterType type() const override { return EsdfUpdaterType::kIncremental; }

  Expected<EsdfUpdateReport> Rebuild(const TsdfLayer& tsdf, EsdfLayer* esdf) override {
    esdf->Clear();
    sites_ = 0;
    BlockSet all;
    for (const BlockIndex& b : tsdf.BlockIndices()) all.insert(b);
    return Update(tsdf, all, {}, esdf);
  }

  void Adopt(const EsdfLayer& esdf) override {
    sites_ = 0;
    esdf.ForEachBlock([&](const BlockIndex&, const EsdfBlock& block) {
      for (const EsdfVoxel& v : block.voxels) sites_ += v.is_site() ? 1 : 0;
    });
  }

  Expected<EsdfUpdateReport> Update(const TsdfLayer& tsdf, const BlockSet& touched, const BlockSet& removed,
                                    EsdfLayer* esdf) override {
    const auto t0 = std::chrono::steady_clock::now();
    CLEARANCE_RETURN_IF_ERROR(CheckSameVoxelSize(tsdf, *esdf));
    EsdfUpdateReport report;
    tsdf_ = &tsdf;
    esdf_ = esdf;
    voxel_ = tsdf.voxel_size_m();
    const double cap_vox = config_.max_distance_m / voxel_ + 1.0;
    cap_sq_ = static_cast<int64_t>(cap_vox * cap_vox);
    raise_.Reset();
    lower_.Reset();
    dirty_.clear();
    InvalidateCache();

    // 1. Blocks whose TSDF block is gone: their sites are removed (raise); the blocks go last.
    std::vector<BlockIndex> dying;
    for (const BlockIndex& b : removed) {
      if (tsdf.GetBlock(b) != nullptr || esdf->GetBlock(b) == nullptr) continue;
      dying.push_back(b);
      EsdfBlock* block = esdf->GetMutableBlock(b);
      for (int i = 0; i < kVoxelsPerBlock; ++i) {
        EsdfVoxel& v = block->voxels[i];
        v.flags &= static_cast<uint8_t>(~esdf_flags::kObserved);
        if (v.is_site()) RemoveSite(GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i)));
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
    InvalidateCache();  // allocation may have moved the hash map's slots, not the blocks
    for (const BlockIndex& b : fresh) SeedFromNeighbours(b);
    // 3. Site changes in the touched blocks and their one-voxel shell.
    for (const BlockIndex& b : touched) {
      if (tsdf.GetBlock(b) != nullptr) RefreshBlock(b);
    }
    // 4. Wavefronts.
    Propagate();
    // 5. Distances of the blocks that changed or whose crossings or signs may have moved.
    BlockSet candidates = dirty_;
    for (const BlockIndex& b : touched) {
      if (esdf->GetBlock(b) != nullptr) candidates.insert(b);
    }
    for (const BlockIndex& b : dying) candidates.erase(b);
    for (const BlockIndex& b : candidates) {
      if (WriteDistances(b) || dirty_.contains(b)) report.updated_blocks.insert(b);
    }
    report.voxels_updated = report.updated_blocks.size() * kVoxelsPerBlock;
    for (const BlockIndex& b : dying) {
      esdf->RemoveBlock(b);
      report.removed_blocks.insert(b);
    }
    report.sites = sites_;
    report.update_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return report;
  }

 private:
  static constexpr size_t kCacheSize = 256;
  struct CacheEntry {
    BlockIndex index;
    const EsdfBlock* read{nullptr};  // the block as the layer holds it now
    EsdfBlock* write{nullptr};       // set once written: the writer's own copy (copy-on-write)
    bool valid{false};
  };

  void InvalidateCache() {
    for (CacheEntry& e : cache_) e = CacheEntry{};
    last_dirty_ = {INT32_MIN, INT32_MIN, INT32_MIN};
  }
  // Wavefronts jump between a handful of blocks (the voxel's, its neighbours', its site's): a
  // direct-mapped cache of block pointers answers most lookups without touching the hash map.
  // Valid while no block is allocated or removed (both happen outside the wavefronts). Reads do
  // not copy a block that a snapshot shares; the first write to it does.
  CacheEntry& Entry(const BlockIndex& b) {
    CacheEntry& entry = cache_[(static_cast<uint32_t>(b.x) * 73856093u ^ static_cast<uint32_t>(b.y) * 19349669u ^
                                static_cast<uint32_t>(b.z) * 83492791u) &
                               (kCacheSize - 1)];
    if (!entry.valid || !(entry.index == b)) {
      entry.index = b;
      entry.read = esdf_->GetBlock(b);
      entry.write = nullptr;
      entry.valid = true;
    }
    return entry;
  }
  const EsdfVoxel* ReadVoxel(const GlobalVoxelIndex& g) {
    const CacheEntry& entry = Entry(BlockFromGlobalVoxel(g));
    return entry.read == nullptr ? nullptr : &entry.read->at(VoxelFromGlobalVoxel(g));
  }
  EsdfVoxel* WriteVoxel(const GlobalVoxelIndex& g) {
    CacheEntry& entry = Entry(BlockFromGlobalVoxel(g));
    if (entry.read == nullptr) return nullptr;
    if (entry.write == nullptr) {
      entry.write = esdf_->GetMutableBlock(entry.index);
      entry.read = entry.write;
    }
    return &entry.write->at(VoxelFromGlobalVoxel(g));
  }
  void MarkDirty(const GlobalVoxelIndex& g) {
    const BlockIndex b = BlockFromGlobalVoxel(g);
    if (b == last_dirty_) return;
    dirty_.insert(b);
    last_dirty_ = b;
  }
  static bool SiteBefore(const GlobalVoxelIndex& a, const GlobalVoxelIndex& b) {
    if (a.z != b.z) return a.z < b.z;
    if (a.y != b.y) return a.y < b.y;
    return a.x < b.x;
  }
  static GlobalVoxelIndex SiteOf(const GlobalVoxelIndex& g, const EsdfVoxel& v) {
    return {g.x + v.nearest_site_offset(0), g.y + v.nearest_site_offset(1), g.z + v.nearest_site_offset(2)};
  }

  void RemoveSite(const GlobalVoxelIndex& g) {
    EsdfVoxel* v = WriteVoxel(g);
    v->flags &= static_cast<uint8_t>(~(esdf_flags::kSite | esdf_flags::kHasSite));
    v->site_offset[0] = v->site_offset[1] = v->site_offset[2] = 0;
    --sites_;
    raise_.Push(g, 0);
    MarkDirty(g);
  }

  // Re-derives site status for block b and its shell (and the observed flags inside b), reading
  // both layers through 27-block neighbourhoods.
  void RefreshBlock(const BlockIndex& b) {
    const Neighbourhood<const TsdfBlock> tsdf(b, [&](const BlockIndex& i) { return tsdf_->GetBlock(i); });
    const Neighbourhood<const EsdfBlock> esdf(b, [&](const BlockIndex& i) { return esdf_->GetBlock(i); });
    InvalidateCache();
    const float min_weight = config_.min_weight;
    const GlobalVoxelIndex base = GlobalVoxelFromBlockAndVoxel(b, {0, 0, 0});
    for (int z = -1; z <= kVoxelsPerSide; ++z) {
      for (int y = -1; y <= kVoxelsPerSide; ++y) {
        for (int x = -1; x <= kVoxelsPerSide; ++x) {
          const EsdfVoxel* e = esdf.At(x, y, z);
          if (e == nullptr) continue;
          const GlobalVoxelIndex g{base.x + x, base.y + y, base.z + z};
          const TsdfVoxel* t = tsdf.At(x, y, z);
          const bool observed = t != nullptr && t->weight >= min_weight;
          const bool in_block = x >= 0 && y >= 0 && z >= 0 && x < kVoxelsPerSide && y < kVoxelsPerSide && z < kVoxelsPerSide;
          if (in_block && observed != e->observed()) {
            WriteVoxel(g)->flags ^= esdf_flags::kObserved;
            MarkDirty(g);
          }
          Crossing c;
          const bool now = observed && NearestCrossing(t, min_weight, voxel_, SiteRule{}, [&](int dx, int dy, int dz) {
            return tsdf.At(x + dx, y + dy, z + dz);
          }, &c);
          if (!now) {
            if (ReadVoxel(g)->is_site()) RemoveSite(g);
            continue;
          }
          e = ReadVoxel(g);  // the current copy, should a write above have copied the block
          EsdfVoxel updated = *e;
          updated.flags |= esdf_flags::kSite | esdf_flags::kHasSite;
          for (int a = 0; a < 3; ++a) updated.set_crossing_vox(a, c.offset_vox[a]);
          if (!e->is_site()) {
            ++sites_;
            *WriteVoxel(g) = updated;
            lower_.Push(g, 0);
            MarkDirty(g);
          } else if (updated.site_offset[0] != e->site_offset[0] || updated.site_offset[1] != e->site_offset[1] ||
                     updated.site_offset[2] != e->site_offset[2]) {
            *WriteVoxel(g) = updated;  // the crossing moved within the voxel
            MarkDirty(g);
          }
        }
      }
    }
  }

  // A new block learns of the sites around it from the voxels of its allocated neighbours.
  void SeedFromNeighbours(const BlockIndex& b) {
    const GlobalVoxelIndex base = GlobalVoxelFromBlockAndVoxel(b, {0, 0, 0});
    for (int z = -1; z <= kVoxelsPerSide; ++z) {
      for (int y = -1; y <= kVoxelsPerSide; ++y) {
        for (int x = -1; x <= kVoxelsPerSide; ++x) {
          if (!(x < 0 || y < 0 || z < 0 || x == kVoxelsPerSide || y == kVoxelsPerSide || z == kVoxelsPerSide)) continue;
          const GlobalVoxelIndex g{base.x + x, base.y + y, base.z + z};
          const EsdfVoxel* v = ReadVoxel(g);
          if (v != nullptr && v->has_site()) lower_.Push(g, v->nearest_site_squared());
        }
      }
    }
  }

  // Raise runs to completion before each lower step, so that no stale site is handed on.
  void Propagate() {
    BucketQueue::Entry e;
    while (true) {
      if (raise_.Pop(&e)) {
        Raise(e.voxel);
      } else if (lower_.Pop(&e)) {
        const EsdfVoxel* v = ReadVoxel(e.voxel);
        // Improved since it was queued: the newer entry propagates it.
        if (v == nullptr || !v->has_site() || v->nearest_site_squared() != e.squared) continue;
        Lower(e.voxel);
      } else {
        break;
      }
    }
  }

  bool IsSite(const GlobalVoxelIndex& g) {
    const EsdfVoxel* v = ReadVoxel(g);
    return v != nullptr && v->is_site();
  }

  // Raise: g lost its site. Neighbours whose site is gone are cleared in turn; neighbours with a
  // valid site border the cleared region and will re-propagate into it.
  void Raise(const GlobalVoxelIndex& g) {
    for (int d = 0; d < 27; ++d) {
      if (d == 13) continue;
      const GlobalVoxelIndex n{g.x + d % 3 - 1, g.y + (d / 3) % 3 - 1, g.z + d / 9 - 1};
      const EsdfVoxel* v = ReadVoxel(n);
      if (v == nullptr || !v->has_site()) continue;
      if (v->is_site() || IsSite(SiteOf(n, *v))) {
        lower_.Push(n, v->nearest_site_squared());
      } else {
        WriteVoxel(n)->flags &= static_cast<uint8_t>(~esdf_flags::kHasSite);
        raise_.Push(n, 0);
        MarkDirty(n);
      }
    }
  }

  // Lower: g hands its site to each neighbour that it brings closer.
  void Lower(const GlobalVoxelIndex& g) {
    const EsdfVoxel* gv = ReadVoxel(g);
    if (gv == nullptr || !gv->has_site()) return;
    const GlobalVoxelIndex s = SiteOf(g, *gv);
    if (!gv->is_site() && !IsSite(s)) {
      // Queued before its site was removed and not reached by that raise: clear it now.
      WriteVoxel(g)->flags &= static_cast<uint8_t>(~esdf_flags::kHasSite);
      MarkDirty(g);
      raise_.Push(g, 0);
      return;
    }
    // Most voxels lie inside their block: then all 26 neighbours are in it too, at fixed strides.
    const VoxelIndex local = VoxelFromGlobalVoxel(g);
    const bool interior = local.x > 0 && local.y > 0 && local.z > 0 && local.x < kVoxelsPerSide - 1 &&
                          local.y < kVoxelsPerSide - 1 && local.z < kVoxelsPerSide - 1;
    const EsdfVoxel* center = ReadVoxel(g);  // IsSite may have evicted g's cache entry
    const int away_x = g.x - s.x, away_y = g.y - s.y, away_z = g.z - s.z;
    for (int d = 0; d < 27; ++d) {
      if (d == 13) continue;
      const int dx = d % 3 - 1, dy = (d / 3) % 3 - 1, dz = d / 9 - 1;
      // A neighbour that lies toward the site is nearer to it than g and was reached before g.
      if (dx * away_x + dy * away_y + dz * away_z < 0) continue;
      const GlobalVoxelIndex n{g.x + dx, g.y + dy, g.z + dz};
      // Reads may see the block as it was before this call copied it; only voxels this call has
      // already written differ, and each neighbour is visited once.
      const EsdfVoxel* v = interior ? center + dx + kVoxelsPerSide * (dy + kVoxelsPerSide * dz) : ReadVoxel(n);
      if (v == nullptr || v->is_site()) continue;
      const int ox = s.x - n.x, oy = s.y - n.y, oz = s.z - n.z;
      const int64_t dist = SquaredNorm(ox, oy, oz);
      if (dist > cap_sq_) continue;
      if (v->has_site()) {
        const int64_t current = v->nearest_site_squared();
        // Equidistant sites: the one with the smaller (z, y, x) index wins, so that the field
        // does not depend on the order in which blocks and wavefronts are visited.
        if (current < dist || (current == dist && !SiteBefore(s, SiteOf(n, *v)))) continue;
      }
      EsdfVoxel* w = WriteVoxel(n);
      w->site_offset[0] = static_cast<int16_t>(ox);
      w->site_offset[1] = static_cast<int16_t>(oy);
      w->site_offset[2] = static_cast<int16_t>(oz);
      w->flags |= esdf_flags::kHasSite;
      lower_.Push(n, dist);
      MarkDirty(n);
    }
  }

  // Distance from each voxel centre of block b to its nearest site's crossing, signed by the TSDF.
  // The block is copied (if a snapshot shares it) only when a distance actually changes; returns
  // whether one did.
  bool WriteDistances(const BlockIndex& b) {
    const EsdfBlock* block = esdf_->GetBlock(b);
    const TsdfBlock* tsdf = tsdf_->GetBlock(b);
    if (block == nullptr) return false;
    EsdfBlock* target = nullptr;
    const float max_d = config_.max_distance_m;
    const GlobalVoxelIndex base = GlobalVoxelFromBlockAndVoxel(b, {0, 0, 0});
    BlockIndex site_block_index{INT32_MIN, INT32_MIN, INT32_MIN};
    const EsdfBlock* site_block = nullptr;
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      const EsdfVoxel& v = block->voxels[i];
      float dist = max_d;
      if (v.has_site()) {
        const VoxelIndex local = VoxelFromLinear(i);
        const GlobalVoxelIndex g{base.x + local.x, base.y + local.y, base.z + local.z};
        const GlobalVoxelIndex s = SiteOf(g, v);
        const BlockIndex sb = BlockFromGlobalVoxel(s);
        if (!(sb == site_block_index)) {
          site_block = sb == b && target != nullptr ? target : esdf_->GetBlock(sb);
          site_block_index = sb;
        }
        if (site_block != nullptr) {
          const EsdfVoxel& site = site_block->at(VoxelFromGlobalVoxel(s));
          const Vec3f to_crossing(static_cast<float>(s.x - g.x) + site.crossing_vox(0),
                                  static_cast<float>(s.y - g.y) + site.crossing_vox(1),
                                  static_cast<float>(s.z - g.z) + site.crossing_vox(2));
          dist = std::min(max_d, to_crossing.norm() * voxel_);
        }
      }
      const bool inside = v.observed() && tsdf != nullptr && tsdf->voxels[i].distance_m < 0.0f;
      const float value = inside ? -dist : dist;
      if (value == v.distance_m) continue;
      if (target == nullptr) {
        target = esdf_->GetMutableBlock(b);
        block = target;  // a copy has the same contents; keep reading from the one written
        if (site_block_index == b) site_block = target;
      }
      target->voxels[i].distance_m = value;
    }
    return target != nullptr;
  }

  const TsdfLayer* tsdf_{nullptr};
  EsdfLayer* esdf_{nullptr};
  float voxel_{1.0f};
  int64_t cap_sq_{0};
  size_t sites_{0};  // current site count
  BucketQueue raise_;
  BucketQueue lower_;
  BlockSet dirty_;  // blocks whose voxels changed site, crossing or observed state
  BlockIndex last_dirty_;
  std::array<CacheEntry, kCacheSize> cache_{};
};

}  // namespace

EsdfUpdater* MakeIncrementalEsdfUpdater(const EsdfConfig& config) { return new IncrementalEsdfUpdater(config); }

}  // namespace clearance::internal
