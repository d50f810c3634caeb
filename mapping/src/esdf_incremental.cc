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
// Conservative sites (EsdfConfig): frontier and edge sites are site rules like the crossings, so
// they follow the same refresh (the rule reads a voxel's 3×3×3 TSDF neighbourhood, which a touched
// or removed block changes only in itself and its one-voxel shell). The offers — edge points and
// returns — are local: after the wavefronts, every block within their reach of a
// change is rewritten from its sites and the offers around it, as the batch computes them.
//
// Speed: site detection reads the 27 blocks around a touched block through pointers fetched once
// per block (no hashing per voxel); a site voxel keeps its own sub-voxel crossing, so distances
// are written without a side table; changes are tracked per block.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "clearance/mapping/surface_returns.h"
#include "internal/esdf_updaters.h"
#include "clearance/mapping/parallel.h"

namespace clearance::internal {
namespace {

// The 26 neighbour offsets (x fastest).
constexpr int kNeighbour[26][3] = {
    {-1, -1, -1}, {0, -1, -1}, {1, -1, -1}, {-1, 0, -1}, {0, 0, -1}, {1, 0, -1}, {-1, 1, -1}, {0, 1, -1}, {1, 1, -1},
    {-1, -1, 0},  {0, -1, 0},  {1, -1, 0},  {-1, 0, 0},  {1, 0, 0},  {-1, 1, 0}, {0, 1, 0},   {1, 1, 0},  {-1, -1, 1},
    {0, -1, 1},   {1, -1, 1},  {-1, 0, 1},  {0, 0, 1},   {1, 0, 1},  {-1, 1, 1}, {0, 1, 1},   {1, 1, 1}};

constexpr int kNeighbourSquared[26] = {3, 2, 3, 2, 1, 2, 3, 2, 3, 2, 1, 2, 1, 1, 2, 1, 2, 3, 2, 3, 2, 1, 2, 3, 2, 3};
// ... and their linear offsets within a block.
constexpr int kNeighbourStride(int d) {
  return kNeighbour[d][0] + kVoxelsPerSide * (kNeighbour[d][1] + kVoxelsPerSide * kNeighbour[d][2]);
}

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
    for (int i = 0; i < 27; ++i)
      blocks_[i] = fetch(BlockIndex{center.x + i % 3 - 1, center.y + (i / 3) % 3 - 1, center.z + i / 9 - 1});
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
    stale_blocks_.clear();
    updates_since_sweep_ = 0;
    BlockSet all;
    for (const BlockIndex& b : tsdf.BlockIndices()) all.insert(b);
    return Update(tsdf, all, {}, esdf);
  }

  bool removals_put_off() const override { return !stale_blocks_.empty(); }
  void SweepAtNextUpdate() override { sweep_next_ = true; }

  void Adopt(const EsdfLayer& esdf) override {
    sites_ = 0;
    stale_blocks_.clear();
    updates_since_sweep_ = 0;
    esdf.ForEachBlock([&](const BlockIndex&, const EsdfBlock& block) {
      for (const EsdfVoxel& v : block.voxels) sites_ += v.is_site() ? 1 : 0;
    });
  }

  Expected<EsdfUpdateReport> Update(const TsdfLayer& tsdf, const BlockSet& touched, const BlockSet& removed,
                                    EsdfLayer* esdf) override {
    const auto t0 = std::chrono::steady_clock::now();
    CLEARANCE_RETURN_IF_ERROR(CheckSameVoxelSize(tsdf, *esdf));
    // Half the field or more forgotten at once (a region cleared to unknown, a big decay): the
    // wavefronts would refresh and lower every forgotten voxel before its block goes, while a
    // rebuild costs what is left. The answer is the same (the rebuild is exact).
    BlockSet gone;
    for (const BlockIndex& b : removed) {
      if (tsdf.GetBlock(b) == nullptr && esdf->GetBlock(b) != nullptr) gone.insert(b);
    }
    if (!gone.empty() && 2 * gone.size() >= esdf->num_blocks()) {
      CLEARANCE_ASSIGN_OR_RETURN(EsdfUpdateReport report, Rebuild(tsdf, esdf));
      report.removed_blocks = std::move(gone);
      report.update_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      return report;
    }
    EsdfUpdateReport report;
    // Every sweep_updates-th update removes the sites whose removal the others put off.
    sweeping_ = sweep_next_ || ++updates_since_sweep_ >= config_.incremental.sweep_updates;
    if (sweeping_) updates_since_sweep_ = 0;
    sweep_next_ = false;
    report.swept = sweeping_;
    tsdf_ = &tsdf;
    esdf_ = esdf;
    voxel_ = tsdf.voxel_size_m();
    const double cap_vox = config_.max_distance_m / voxel_ + 1.0;
    cap_sq_ = static_cast<int64_t>(cap_vox * cap_vox);
    raise_.Reset();
    lowered_bits_.clear();
    bits_block_ = {INT32_MIN, INT32_MIN, INT32_MIN};
    bits_ = nullptr;
    lower_.Reset();
    dirty_.clear();
    offer_blocks_.clear();
    edge_cache_.clear();
    return_cache_.clear();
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
    // 3. Site changes in the touched blocks and their one-voxel shell; a removed block's shell
    // may lose crossings and gain frontier sites.
    // Voxels whose returns changed may become or stop being thin sites. Each voxel is refreshed
    // once: a shell voxel whose own block is refreshed is left to it.
    refreshing_.clear();
    for (const BlockIndex& b : touched) {
      if (tsdf.GetBlock(b) != nullptr) refreshing_.insert(b);
    }
    for (const BlockIndex& b : dying) refreshing_.insert(b);
    if (sweeping_) {
      for (const BlockIndex& b : stale_blocks_) {
        if (tsdf.GetBlock(b) != nullptr && esdf->GetBlock(b) != nullptr) refreshing_.insert(b);
      }
      stale_blocks_.clear();
    }
    returns_changed_.clear();
    if (config_.return_sites && returns_ != nullptr) {
      returns_changed_ = returns_->TakeChanged();
      for (const BlockIndex& b : returns_changed_) {
        if (tsdf.GetBlock(b) != nullptr && esdf->GetBlock(b) != nullptr) refreshing_.insert(b);
      }
    }
    RefreshBlocks();
    // Offers that may change: returns near a TSDF change or changed themselves.
    if (config_.return_sites && returns_ != nullptr) MarkReturns();
    // 4. Wavefronts.
    const auto t1 = std::chrono::steady_clock::now();
    report.refresh_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
    lowered_ = raised_ = 0;
    Propagate();
    report.lowered = lowered_;
    report.raised = raised_;
    const auto t2 = std::chrono::steady_clock::now();
    report.propagate_ms = std::chrono::duration<double, std::milli>(t2 - t1).count();
    // 5. Distances of the blocks that changed or whose crossings, signs or offers may have moved.
    BlockSet candidates = dirty_;
    for (const BlockSet* set : {&touched, static_cast<const BlockSet*>(&offer_blocks_)}) {
      for (const BlockIndex& b : *set) {
        if (esdf->GetBlock(b) != nullptr) candidates.insert(b);
      }
    }
    for (const BlockIndex& b : dying) candidates.erase(b);
    WriteDistances(candidates, &report.updated_blocks);
    report.write_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t2).count();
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
  // Every write changes a voxel's site, crossing or observed state: the first write through a
  // cache entry marks its block dirty.
  EsdfBlock* WritableBlock(CacheEntry& entry) {
    if (entry.write == nullptr) {
      entry.write = esdf_->GetMutableBlock(entry.index);
      entry.read = entry.write;
      dirty_.insert(entry.index);
    }
    return entry.write;
  }
  EsdfVoxel* WriteVoxel(const GlobalVoxelIndex& g) {
    CacheEntry& entry = Entry(BlockFromGlobalVoxel(g));
    if (entry.read == nullptr) return nullptr;
    return &WritableBlock(entry)->at(VoxelFromGlobalVoxel(g));
  }
  static bool SiteBefore(const GlobalVoxelIndex& a, const GlobalVoxelIndex& b) {
    if (a.z != b.z) return a.z < b.z;
    if (a.y != b.y) return a.y < b.y;
    return a.x < b.x;
  }
  static GlobalVoxelIndex SiteOf(const GlobalVoxelIndex& g, const EsdfVoxel& v) {
    return {g.x + v.nearest_site_offset(0), g.y + v.nearest_site_offset(1), g.z + v.nearest_site_offset(2)};
  }

  // A site voxel whose point is an edge or corner point (EsdfConfig::edge_sites): its crossing is
  // off its centre along two or three axes.
  static bool EdgePoint(const EsdfVoxel& v) {
    return v.is_site() && (v.site_offset[0] != 0) + (v.site_offset[1] != 0) + (v.site_offset[2] != 0) >= 2;
  }

  // The blocks within kOfferReach of the voxels in [lo, hi] are rewritten after the wavefronts.
  void MarkReach(const GlobalVoxelIndex& lo, const GlobalVoxelIndex& hi) {
    const BlockIndex a = BlockFromGlobalVoxel({lo.x - kOfferReach, lo.y - kOfferReach, lo.z - kOfferReach});
    const BlockIndex b = BlockFromGlobalVoxel({hi.x + kOfferReach, hi.y + kOfferReach, hi.z + kOfferReach});
    for (int z = a.z; z <= b.z; ++z) {
      for (int y = a.y; y <= b.y; ++y) {
        for (int x = a.x; x <= b.x; ++x) offer_blocks_.insert({x, y, z});
      }
    }
  }

  // Returns whose offers may differ from the last update's: those that changed (added, moved,
  // forgotten). Where they are offered changes with the TSDF only in touched blocks.
  void MarkReturns() {
    for (const BlockIndex& c : returns_changed_) {
      const GlobalVoxelIndex lo = GlobalVoxelFromBlockAndVoxel(c, {0, 0, 0});
      MarkReach(lo, {lo.x + kVoxelsPerSide - 1, lo.y + kVoxelsPerSide - 1, lo.z + kVoxelsPerSide - 1});
    }
  }

  void RemoveSite(const GlobalVoxelIndex& g) {
    EsdfVoxel* v = WriteVoxel(g);
    if (config_.edge_sites && EdgePoint(*v)) MarkReach(g, g);
    v->flags &= static_cast<uint8_t>(~(esdf_flags::kSite | esdf_flags::kHasSite));
    v->site_offset[0] = v->site_offset[1] = v->site_offset[2] = 0;
    --sites_;
    raise_.Push(g, 0);
  }

  // Most blocks a scan touches are free space carved again: when every voxel of b and its shell
  // is observed, on the free side and no site, and b's voxels are flagged observed, no rule can
  // make one a site (a crossing needs a 6-neighbour of the other sign, a frontier an unobserved
  // one, an edge point crossings; a shell voxel that is a site for its neighbours outside is no
  // longer quiet), and nothing changes. Returns in the neighbourhood may make thin sites.
  bool Quiet(const BlockIndex& b, const Neighbourhood<const TsdfBlock>& tsdf,
             const Neighbourhood<const EsdfBlock>& esdf, bool thin) const {
    const float min_weight = config_.min_weight;
    for (int z = -1; z <= kVoxelsPerSide; ++z) {
      for (int y = -1; y <= kVoxelsPerSide; ++y) {
        for (int x = -1; x <= kVoxelsPerSide; ++x) {
          const TsdfVoxel* t = tsdf.At(x, y, z);
          if (t == nullptr || t->weight < min_weight || t->distance_m < 0.0f) return false;
          const EsdfVoxel* e = esdf.At(x, y, z);
          if (e == nullptr || e->is_site() || !e->observed()) return false;
        }
      }
    }
    // Only then the returns' blocks (most blocks fail the scan early).
    if (thin) {
      for (int n = 0; n < 27; ++n) {
        if (returns_->HasBlock({b.x + n % 3 - 1, b.y + (n / 3) % 3 - 1, b.z + n / 9 - 1})) return false;
      }
    }
    return true;
  }

  // Blocks in (z, y, x) order: each block reads the 26 around it, and a block's neighbours are
  // then the blocks just read (a hash set's order scatters them over the map).
  static void SortSpatially(std::vector<BlockIndex>* blocks) {
    std::sort(blocks->begin(), blocks->end(), [](const BlockIndex& a, const BlockIndex& b) {
      if (a.z != b.z) return a.z < b.z;
      if (a.y != b.y) return a.y < b.y;
      return a.x < b.x;
    });
  }

  // A site status that a refresh found different from the field's: the observed flag of a voxel
  // of the refreshed block, a site gone, or a site new or with a moved crossing.
  struct SiteChange {
    enum Kind : uint8_t { kObserved, kNotObserved, kRemove, kSet };
    GlobalVoxelIndex g;
    Kind kind;
    Crossing crossing;  // kSet
  };

  // Re-derives site status for the refreshed blocks and their shells. What each voxel should be
  // is read from the TSDF (and the returns) alone, so the blocks are read in parallel; the
  // changes are then made in the blocks' order, each checked against the field as it is by then
  // (a shell voxel two refreshed blocks share is found by both).
  void RefreshBlocks() {
    refresh_order_.assign(refreshing_.begin(), refreshing_.end());
    SortSpatially(&refresh_order_);
    const size_t n = refresh_order_.size();
    constexpr size_t kGrain = 8;
    refresh_changes_.resize((n + kGrain - 1) / kGrain);
    for (std::vector<SiteChange>& c : refresh_changes_) c.clear();
    ParallelForDynamic(n, config_.threads, kGrain, [&](size_t begin, size_t end, int) {
      std::vector<SiteChange>& out = refresh_changes_[begin / kGrain];
      for (size_t k = begin; k < end; ++k) FindSiteChanges(refresh_order_[k], &out);
    });
    InvalidateCache();
    for (const std::vector<SiteChange>& changes : refresh_changes_) {
      for (const SiteChange& c : changes) ApplySiteChange(c);
    }
  }

  // What block b and its shell (less the voxels of other refreshed blocks) should be, where that
  // differs from the field now, reading both layers through 27-block neighbourhoods. Reads only.
  void FindSiteChanges(const BlockIndex& b, std::vector<SiteChange>* out) const {
    const Neighbourhood<const TsdfBlock> tsdf(b, [&](const BlockIndex& i) { return tsdf_->GetBlock(i); });
    const Neighbourhood<const EsdfBlock> esdf(b, [&](const BlockIndex& i) { return esdf_->GetBlock(i); });
    const float min_weight = config_.min_weight;
    const SiteRule rule = config_.site_rule();
    const bool thin = config_.return_sites && returns_ != nullptr;  // voxels with returns may be sites
    if (Quiet(b, tsdf, esdf, thin)) return;
    const GlobalVoxelIndex base = GlobalVoxelFromBlockAndVoxel(b, {0, 0, 0});
    bool skip[27];     // neighbour blocks refreshed themselves
    bool returns[27];  // neighbour blocks holding returns (thin sites need them in their voxel)
    for (int n = 0; n < 27; ++n) {
      const BlockIndex i{b.x + n % 3 - 1, b.y + (n / 3) % 3 - 1, b.z + n / 9 - 1};
      skip[n] = n != 13 && refreshing_.contains(i);
      returns[n] = thin && returns_->HasBlock(i);
    }
    const auto side = [](int c) { return c < 0 ? 0 : c < kVoxelsPerSide ? 1 : 2; };
    for (int z = -1; z <= kVoxelsPerSide; ++z) {
      for (int y = -1; y <= kVoxelsPerSide; ++y) {
        for (int x = -1; x <= kVoxelsPerSide; ++x) {
          const int n = side(x) + 3 * side(y) + 9 * side(z);
          if (skip[n]) continue;
          const EsdfVoxel* e = esdf.At(x, y, z);
          if (e == nullptr) continue;
          const GlobalVoxelIndex g{base.x + x, base.y + y, base.z + z};
          const TsdfVoxel* t = tsdf.At(x, y, z);
          const bool observed = t != nullptr && t->weight >= min_weight;
          const bool in_block = n == 13;
          if (in_block && observed != e->observed()) {
            out->push_back({g, observed ? SiteChange::kObserved : SiteChange::kNotObserved, {}});
          }
          const auto neighbour = [&](int dx, int dy, int dz) { return tsdf.At(x + dx, y + dy, z + dz); };
          Crossing c;
          bool now = observed && NearestCrossing(t, min_weight, voxel_, rule, neighbour, &c);
          // A thin site needs returns in its voxel: the block's are looked up first (most blocks
          // hold none), the neighbourhood's TSDF only then.
          if (!now && returns[n] && LostSurface(t, min_weight, neighbour)) now = ThinSite(g, &c);
          if (!now) {
            if (e->is_site()) out->push_back({g, SiteChange::kRemove, {}});
            continue;
          }
          if (!e->is_site() || Moved(*e, c)) out->push_back({g, SiteChange::kSet, c});
        }
      }
    }
  }

  // v as a site at crossing c.
  static EsdfVoxel AsSite(const EsdfVoxel& v, const Crossing& c) {
    EsdfVoxel updated = v;
    updated.flags |= esdf_flags::kSite | esdf_flags::kHasSite;
    for (int a = 0; a < 3; ++a) updated.set_crossing_vox(a, c.offset_vox[a]);
    return updated;
  }
  static bool SameOffsets(const EsdfVoxel& a, const EsdfVoxel& b) {
    return a.site_offset[0] == b.site_offset[0] && a.site_offset[1] == b.site_offset[1] &&
           a.site_offset[2] == b.site_offset[2];
  }
  // Whether v as a site at c holds another crossing than v does.
  static bool Moved(const EsdfVoxel& v, const Crossing& c) { return !SameOffsets(AsSite(v, c), v); }

  void ApplySiteChange(const SiteChange& c) {
    const GlobalVoxelIndex& g = c.g;
    switch (c.kind) {
      case SiteChange::kObserved:
      case SiteChange::kNotObserved: {
        const bool observed = c.kind == SiteChange::kObserved;
        if (ReadVoxel(g)->observed() != observed) WriteVoxel(g)->flags ^= esdf_flags::kObserved;
        return;
      }
      case SiteChange::kRemove: {
        const EsdfVoxel* e = ReadVoxel(g);
        if (!e->is_site()) return;
        // Still observed: kept until the sweep (EsdfConfig::Incremental::sweep_updates).
        if (!sweeping_ && e->observed()) {
          stale_blocks_.insert(BlockFromGlobalVoxel(g));
          return;
        }
        RemoveSite(g);
        return;
      }
      case SiteChange::kSet:
        break;
    }
    const EsdfVoxel* e = ReadVoxel(g);
    const EsdfVoxel updated = AsSite(*e, c.crossing);
    const bool moved = !SameOffsets(updated, *e);
    if (e->is_site() && !moved) return;  // the other refreshed block that shares g made it so
    if (config_.edge_sites && (EdgePoint(*e) || EdgePoint(updated))) MarkReach(g, g);
    if (!e->is_site()) {
      ++sites_;
      *WriteVoxel(g) = updated;
      lower_.Push(g, 0);
    } else {
      *WriteVoxel(g) = updated;  // the crossing moved within the voxel
    }
  }

  // EsdfConfig::return_sites where the TSDF lost the surface (LostSurface): g is a site when it
  // holds returns, its point the one nearest its centre.
  bool ThinSite(const GlobalVoxelIndex& g, Crossing* c) const {
    const SurfaceReturns::Points* kept = returns_->Find(g);
    if (kept == nullptr) return false;
    const Vec3f centre = VoxelCenter(g, voxel_);
    c->offset_vox = (SurfaceReturns::NearestPoint(*kept, centre) - centre) / voxel_;
    return true;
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
        ++raised_;
        Raise(e.voxel);
      } else if (lower_.Pop(&e)) {
        const EsdfVoxel* v = ReadVoxel(e.voxel);
        // Improved since it was queued: the newer entry propagates it.
        if (v == nullptr || !v->has_site() || v->nearest_site_squared() != e.squared) continue;
        if (TestAndSetLowered(e.voxel)) continue;  // queued again without a change
        ++lowered_;
        Lower(e.voxel, v);
      } else {
        break;
      }
    }
  }

  bool IsSite(const GlobalVoxelIndex& g) {
    const EsdfVoxel* v = ReadVoxel(g);
    return v != nullptr && v->is_site();
  }

  // Voxels lowered in this update at their current site, by block. A voxel queued again without
  // a change (a raise's border is queued once per cleared neighbour) is not lowered twice; a new
  // site (Lower's write) or a raise beside it makes it due again.
  uint64_t* LoweredBits(const BlockIndex& b, bool insert) {
    if (!(b == bits_block_)) {
      if (insert) {
        bits_ = lowered_bits_[b].data();
      } else {
        auto it = lowered_bits_.find(b);
        if (it == lowered_bits_.end()) return nullptr;
        bits_ = it->second.data();
      }
      bits_block_ = b;
    }
    return bits_;
  }
  bool TestAndSetLowered(const GlobalVoxelIndex& g) {
    uint64_t* bits = LoweredBits(BlockFromGlobalVoxel(g), true);
    const int i = LinearFromVoxel(VoxelFromGlobalVoxel(g));
    const uint64_t mask = uint64_t{1} << (i & 63);
    if (bits[i >> 6] & mask) return true;
    bits[i >> 6] |= mask;
    return false;
  }
  void ClearLowered(const GlobalVoxelIndex& g) {
    uint64_t* bits = LoweredBits(BlockFromGlobalVoxel(g), false);
    if (bits == nullptr) return;
    const int i = LinearFromVoxel(VoxelFromGlobalVoxel(g));
    bits[i >> 6] &= ~(uint64_t{1} << (i & 63));
  }

  // Raise: g lost its site. Neighbours whose site is gone are cleared in turn; neighbours with a
  // valid site border the cleared region and will re-propagate into it.
  void Raise(const GlobalVoxelIndex& g) {
    for (int d = 0; d < 26; ++d) {
      const GlobalVoxelIndex n{g.x + kNeighbour[d][0], g.y + kNeighbour[d][1], g.z + kNeighbour[d][2]};
      const EsdfVoxel* v = ReadVoxel(n);
      if (v == nullptr || !v->has_site()) continue;
      if (v->is_site() || IsSite(SiteOf(n, *v))) {
        ClearLowered(n);  // it borders the cleared region: due to hand its site on again
        lower_.Push(n, v->nearest_site_squared());
      } else {
        WriteVoxel(n)->flags &= static_cast<uint8_t>(~esdf_flags::kHasSite);
        raise_.Push(n, 0);
      }
    }
  }

  // Lower: g (whose voxel is gv) hands its site to each neighbour that it brings closer. The
  // neighbours lie in g's block and, where g is on a face of it, in the blocks across: those are
  // fetched once per call (at most 8), and each neighbour is read at a fixed offset.
  void Lower(const GlobalVoxelIndex& g, const EsdfVoxel* gv) {
    const GlobalVoxelIndex s = SiteOf(g, *gv);
    if (!gv->is_site() && !IsSite(s)) {
      // Queued before its site was removed and not reached by that raise: clear it now.
      WriteVoxel(g)->flags &= static_cast<uint8_t>(~esdf_flags::kHasSite);
      raise_.Push(g, 0);
      return;
    }
    const BlockIndex gb = BlockFromGlobalVoxel(g);
    const VoxelIndex local = VoxelFromGlobalVoxel(g);
    constexpr int kLast = kVoxelsPerSide - 1;
    const int ax = g.x - s.x, ay = g.y - s.y, az = g.z - s.z;  // from the site to g
    const int64_t g_squared = SquaredNorm(ax, ay, az);
    // n = g + d: |n − s|² = |a|² + 2 a·d + |d|².
    const auto offer = [&](int d, const EsdfVoxel* v, CacheEntry* entry, int vi, int dot) {
      if (v->is_site()) return;
      const int64_t dist = g_squared + 2 * dot + kNeighbourSquared[d];
      if (dist > cap_sq_) return;
      const int dx = kNeighbour[d][0], dy = kNeighbour[d][1], dz = kNeighbour[d][2];
      const GlobalVoxelIndex n{g.x + dx, g.y + dy, g.z + dz};
      if (v->has_site()) {
        const int64_t current = v->nearest_site_squared();
        // Equidistant sites: the one with the smaller (z, y, x) index wins, so that the field
        // does not depend on the order in which blocks and wavefronts are visited.
        if (current < dist || (current == dist && !SiteBefore(s, SiteOf(n, *v)))) return;
      }
      if (entry == nullptr) {
        entry = &Entry({gb.x + ((local.x + dx + kVoxelsPerSide) >> kVoxelsPerSideLog2) - 1,
                        gb.y + ((local.y + dy + kVoxelsPerSide) >> kVoxelsPerSideLog2) - 1,
                        gb.z + ((local.z + dz + kVoxelsPerSide) >> kVoxelsPerSideLog2) - 1});
      }
      // The read may have been of the block before a write in this call copied it; only the
      // voxels this call wrote differ, and each neighbour is visited once.
      EsdfVoxel* w = &WritableBlock(*entry)->voxels[vi];
      w->site_offset[0] = static_cast<int16_t>(-ax - dx);
      w->site_offset[1] = static_cast<int16_t>(-ay - dy);
      w->site_offset[2] = static_cast<int16_t>(-az - dz);
      w->flags |= esdf_flags::kHasSite;
      ClearLowered(n);
      lower_.Push(n, dist);
    };
    const int own = LinearFromVoxel(local);
    if (local.x > 0 && local.y > 0 && local.z > 0 && local.x < kLast && local.y < kLast && local.z < kLast) {
      // All 26 neighbours in g's block, at fixed strides.
      CacheEntry& entry = Entry(gb);
      const EsdfVoxel* center = entry.read->voxels.data() + own;
      for (int d = 0; d < 26; ++d) {
        // A neighbour that lies toward the site is nearer to it than g and was reached before g.
        const int dot = kNeighbour[d][0] * ax + kNeighbour[d][1] * ay + kNeighbour[d][2] * az;
        if (dot >= 0) offer(d, center + kNeighbourStride(d), &entry, own + kNeighbourStride(d), dot);
      }
      return;
    }
    // On a face of g's block: the blocks across it too (at most 8 blocks, fetched once).
    const int lo[3] = {local.x == 0 ? -1 : 0, local.y == 0 ? -1 : 0, local.z == 0 ? -1 : 0};
    const int hi[3] = {local.x == kLast ? 1 : 0, local.y == kLast ? 1 : 0, local.z == kLast ? 1 : 0};
    const EsdfVoxel* blocks[27];  // [bx + 3 by + 9 bz] for block offsets in {−1, 0, 1}
    for (int bz = lo[2]; bz <= hi[2]; ++bz) {
      for (int by = lo[1]; by <= hi[1]; ++by) {
        for (int bx = lo[0]; bx <= hi[0]; ++bx) {
          const CacheEntry& entry = Entry({gb.x + bx, gb.y + by, gb.z + bz});
          blocks[(bx + 1) + 3 * (by + 1) + 9 * (bz + 1)] = entry.read == nullptr ? nullptr : entry.read->voxels.data();
        }
      }
    }
    for (int d = 0; d < 26; ++d) {
      const int dx = kNeighbour[d][0], dy = kNeighbour[d][1], dz = kNeighbour[d][2];
      const int dot = dx * ax + dy * ay + dz * az;
      if (dot < 0) continue;
      const int x = local.x + dx, y = local.y + dy, z = local.z + dz;
      const EsdfVoxel* block =
          blocks[((x + kVoxelsPerSide) >> kVoxelsPerSideLog2) + 3 * ((y + kVoxelsPerSide) >> kVoxelsPerSideLog2) +
                 9 * ((z + kVoxelsPerSide) >> kVoxelsPerSideLog2)];
      if (block == nullptr) continue;
      const int vi = (x & kLast) + kVoxelsPerSide * ((y & kLast) + kVoxelsPerSide * (z & kLast));
      offer(d, block + vi, nullptr, vi, dot);
    }
  }

  // Per worker: the nearest sites' points around a block (BlockDistances) and the blocks of
  // far sites it read last.
  struct WriteScratch {
    static constexpr int kShellVoxels = (kVoxelsPerSide + 2) * (kVoxelsPerSide + 2) * (kVoxelsPerSide + 2);
    std::array<float, kShellVoxels> x, y, z;
    static constexpr size_t kFarBlocks = 64;
    std::array<std::pair<BlockIndex, const EsdfBlock*>, kFarBlocks> far;
    void Reset() { far.fill({BlockIndex{INT32_MIN, INT32_MIN, INT32_MIN}, nullptr}); }
  };
  // A block's new distances, where any differ from the field's.
  struct NewDistances {
    BlockIndex block;
    std::array<float, kVoxelsPerBlock> value;
  };

  // Writes the distances of the candidate blocks (see BlockDistances) and adds to `updated`
  // those whose distances changed or whose voxels the wavefronts changed. The distances are
  // computed in parallel from the field as the wavefronts left it; the blocks whose distances
  // differ are then copied (if a snapshot shares them) and written, in one thread.
  void WriteDistances(const BlockSet& candidate_set, BlockSet* updated) {
    write_order_.assign(candidate_set.begin(), candidate_set.end());
    SortSpatially(&write_order_);
    BuildOfferCaches();
    const size_t n = write_order_.size();
    constexpr size_t kGrain = 8;
    write_changes_.resize((n + kGrain - 1) / kGrain);
    for (std::vector<NewDistances>& c : write_changes_) c.clear();
    const int workers = std::max(1, config_.threads);
    write_scratch_.resize(static_cast<size_t>(workers));
    for (WriteScratch& w : write_scratch_) w.Reset();
    ParallelForDynamic(n, workers, kGrain, [&](size_t begin, size_t end, int worker) {
      std::vector<NewDistances>& out = write_changes_[begin / kGrain];
      WriteScratch& scratch = write_scratch_[static_cast<size_t>(worker)];
      for (size_t k = begin; k < end; ++k) {
        const BlockIndex& b = write_order_[k];
        const EsdfBlock* block = esdf_->GetBlock(b);
        if (block == nullptr) continue;
        out.push_back({b, {}});
        if (!BlockDistances(b, *block, &scratch, &out.back().value)) out.pop_back();
      }
    });
    for (const BlockIndex& b : write_order_) {
      if (dirty_.contains(b)) updated->insert(b);
    }
    for (const std::vector<NewDistances>& changes : write_changes_) {
      for (const NewDistances& c : changes) {
        EsdfBlock* target = esdf_->GetMutableBlock(c.block);
        for (int i = 0; i < kVoxelsPerBlock; ++i) target->voxels[i].distance_m = c.value[i];
        updated->insert(c.block);
      }
    }
  }

  // The voxel g of the field, for a worker: blocks outside the 27 around the one being written are
  // looked up through a small cache of its own.
  const EsdfVoxel* FarVoxel(const GlobalVoxelIndex& g, WriteScratch* scratch) const {
    const BlockIndex b = BlockFromGlobalVoxel(g);
    auto& slot = scratch->far[(static_cast<uint32_t>(b.x) * 73856093u ^ static_cast<uint32_t>(b.y) * 19349669u ^
                               static_cast<uint32_t>(b.z) * 83492791u) &
                              (WriteScratch::kFarBlocks - 1)];
    if (!(slot.first == b)) slot = {b, esdf_->GetBlock(b)};
    return slot.second == nullptr ? nullptr : &slot.second->at(VoxelFromGlobalVoxel(g));
  }

  // Distance from each voxel centre of block b to its nearest site's crossing, signed by the TSDF,
  // then the offers around it (as the batch makes them), into *value; whether any differs from
  // the block's. Reads only (any thread, while nothing writes the layers).
  bool BlockDistances(const BlockIndex& b, const EsdfBlock& block, WriteScratch* scratch,
                      std::array<float, kVoxelsPerBlock>* value_out) const {
    const TsdfBlock* tsdf = tsdf_->GetBlock(b);
    const float max_d = config_.max_distance_m;
    const GlobalVoxelIndex base = GlobalVoxelFromBlockAndVoxel(b, {0, 0, 0});
    // The crossing points of the nearest sites of b's voxels and of their one-voxel shell,
    // relative to b's first voxel centre, in voxels: as the batch, a voxel measures to the
    // nearest of its own and its 26 neighbours' (the site nearest by centre need not own the
    // nearest crossing, but the one that does is almost always a neighbour's nearest site).
    constexpr int kSide = kVoxelsPerSide + 2;
    const Neighbourhood<const EsdfBlock> esdf(b, [&](const BlockIndex& i) { return esdf_->GetBlock(i); });
    float* points_x = scratch->x.data();
    float* points_y = scratch->y.data();
    float* points_z = scratch->z.data();
    // Points as three coordinate arrays (so that the minimum below runs over eight voxels at a
    // time); a voxel without one gets a point far beyond any distance.
    constexpr float kNoPoint = 1.0e4f;
    for (int z = -1; z <= kVoxelsPerSide; ++z) {
      for (int y = -1; y <= kVoxelsPerSide; ++y) {
        for (int x = -1; x <= kVoxelsPerSide; ++x) {
          const int k = (x + 1) + kSide * ((y + 1) + kSide * (z + 1));
          points_x[k] = points_y[k] = points_z[k] = kNoPoint;
          const EsdfVoxel* e = esdf.At(x, y, z);
          if (e == nullptr || !e->has_site()) continue;
          const int sx = x + e->nearest_site_offset(0), sy = y + e->nearest_site_offset(1),
                    sz = z + e->nearest_site_offset(2);
          const EsdfVoxel* site = nullptr;
          if (sx >= -kVoxelsPerSide && sy >= -kVoxelsPerSide && sz >= -kVoxelsPerSide && sx < 2 * kVoxelsPerSide &&
              sy < 2 * kVoxelsPerSide && sz < 2 * kVoxelsPerSide) {
            site = esdf.At(sx, sy, sz);
          } else {
            site = FarVoxel({base.x + sx, base.y + sy, base.z + sz}, scratch);
          }
          if (site == nullptr) continue;
          points_x[k] = static_cast<float>(sx) + site->crossing_vox(0);
          points_y[k] = static_cast<float>(sy) + site->crossing_vox(1);
          points_z[k] = static_cast<float>(sz) + site->crossing_vox(2);
        }
      }
    }
    // Squared distance from each voxel centre to the nearest point among its own and its 26
    // neighbours', a row of eight voxels (one vector) at a time.
    static_assert(kVoxelsPerSide == 8, "one row of voxels is one vector of eight floats");
    using Row = float __attribute__((vector_size(32)));
    const auto load = [](const float* p) {
      Row r;
      std::memcpy(&r, p, sizeof(r));
      return r;
    };
    const Row xs = {0, 1, 2, 3, 4, 5, 6, 7};
    std::array<float, kVoxelsPerBlock> best;
    for (int z = 0; z < kVoxelsPerSide; ++z) {
      for (int y = 0; y < kVoxelsPerSide; ++y) {
        const float fy = static_cast<float>(y), fz = static_cast<float>(z);
        Row row = Row{} + std::numeric_limits<float>::infinity();
        for (int d = 0; d < 27; ++d) {
          const int from = (d % 3) + kSide * ((y + (d / 3) % 3) + kSide * (z + d / 9));
          const Row dx = load(&points_x[from]) - xs, dy = load(&points_y[from]) - fy, dz = load(&points_z[from]) - fz;
          const Row squared = dx * dx + dy * dy + dz * dz;
          row = squared < row ? squared : row;
        }
        std::memcpy(&best[kVoxelsPerSide * (y + kVoxelsPerSide * z)], &row, sizeof(row));
      }
    }
    std::array<float, kVoxelsPerBlock>& value = *value_out;
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      const EsdfVoxel& v = block.voxels[i];
      float dist = max_d;
      const VoxelIndex local = VoxelFromLinear(i);
      const int own = (local.x + 1) + kSide * ((local.y + 1) + kSide * (local.z + 1));
      if (v.has_site() && points_x[own] != kNoPoint) dist = std::min(max_d, std::sqrt(best[i]) * voxel_);
      const bool inside = v.observed() && tsdf != nullptr && tsdf->voxels[i].distance_m < 0.0f;
      value[i] = inside ? -dist : dist;
    }
    if (config_.edge_sites) OfferEdgePoints(b, &value);
    if (config_.return_sites && returns_ != nullptr) OfferReturns(b, block, &value);
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      if (value[i] != block.voxels[i].distance_m) return true;
    }
    return false;
  }

  // A site voxel whose point is offered (an edge point, or a return's), relative to the first
  // voxel centre of its block, in voxels: its voxel (x, y, z) and the point(s).
  struct Offer {
    int8_t x, y, z;
    uint8_t count;  // points used
    Vec3f points[SurfaceReturns::kKept];
  };
  using OfferCache = absl::flat_hash_map<BlockIndex, std::vector<Offer>, IndexHash>;

  // The edge points and returns (their distinct points) of every block within one block of a
  // candidate, computed once per update (sites and returns do not change while distances are
  // written), in parallel.
  void BuildOfferCaches() {
    const bool edges = config_.edge_sites, returns = config_.return_sites && returns_ != nullptr;
    if (!edges && !returns) return;
    BlockSet edge_blocks, return_blocks;
    for (const BlockIndex& b : write_order_) {
      for (int n = 0; n < 27; ++n) {
        const BlockIndex e{b.x + n % 3 - 1, b.y + (n / 3) % 3 - 1, b.z + n / 9 - 1};
        if (edges && esdf_->GetBlock(e) != nullptr) edge_blocks.insert(e);
        if (returns && returns_->HasBlock(e)) return_blocks.insert(e);
      }
    }
    const auto build = [&](const BlockSet& blocks, auto&& points, OfferCache* cache) {
      std::vector<BlockIndex> order(blocks.begin(), blocks.end());
      std::vector<std::vector<Offer>> lists(order.size());
      ParallelForDynamic(order.size(), config_.threads, 32, [&](size_t begin, size_t end, int) {
        for (size_t k = begin; k < end; ++k) lists[k] = points(order[k]);
      });
      cache->reserve(order.size());
      for (size_t k = 0; k < order.size(); ++k) cache->emplace(order[k], std::move(lists[k]));
    };
    if (edges)
      build(
          edge_blocks, [&](const BlockIndex& e) { return EdgePoints(e); }, &edge_cache_);
    if (returns)
      build(
          return_blocks, [&](const BlockIndex& r) { return ReturnPoints(r); }, &return_cache_);
  }
  static const std::vector<Offer>& Offers(const OfferCache& cache, const BlockIndex& b) {
    static const std::vector<Offer> kNone;
    const auto it = cache.find(b);
    return it == cache.end() ? kNone : it->second;
  }

  // The edge points of block e.
  std::vector<Offer> EdgePoints(const BlockIndex& e) const {
    std::vector<Offer> list;
    const EsdfBlock* block = esdf_->GetBlock(e);
    if (block == nullptr) return list;
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      const EsdfVoxel& v = block->voxels[i];
      if (!EdgePoint(v)) continue;
      const VoxelIndex l = VoxelFromLinear(i);
      Offer o{static_cast<int8_t>(l.x), static_cast<int8_t>(l.y), static_cast<int8_t>(l.z), 1, {}};
      o.points[0] = Vec3f(static_cast<float>(l.x) + v.crossing_vox(0), static_cast<float>(l.y) + v.crossing_vox(1),
                          static_cast<float>(l.z) + v.crossing_vox(2));
      list.push_back(o);
    }
    return list;
  }

  // The returns of block r (their distinct points).
  std::vector<Offer> ReturnPoints(const BlockIndex& r) const {
    std::vector<Offer> list;
    const GlobalVoxelIndex base = GlobalVoxelFromBlockAndVoxel(r, {0, 0, 0});
    const Vec3f origin = VoxelCenter(base, voxel_);
    returns_->ForEachVoxelInBlock(r, [&](const GlobalVoxelIndex& g, const SurfaceReturns::Points& kept) {
      Offer o{static_cast<int8_t>(g.x - base.x),
              static_cast<int8_t>(g.y - base.y),
              static_cast<int8_t>(g.z - base.z),
              0,
              {}};
      o.count = static_cast<uint8_t>(SurfaceReturns::Distinct(kept, o.points));
      for (int j = 0; j < o.count; ++j) o.points[j] = (o.points[j] - origin) / voxel_;
      list.push_back(o);
    });
    return list;
  }

  // Every edge point within kOfferReach of block b's voxels is offered to them (EsdfConfig::edge_sites).
  void OfferEdgePoints(const BlockIndex& b, std::array<float, kVoxelsPerBlock>* value) const {
    const float max_d = config_.max_distance_m;
    constexpr int R = kOfferReach;
    for (int n = 0; n < 27; ++n) {
      const int ox = (n % 3 - 1) * kVoxelsPerSide, oy = ((n / 3) % 3 - 1) * kVoxelsPerSide,
                oz = (n / 9 - 1) * kVoxelsPerSide;
      const BlockIndex e{b.x + n % 3 - 1, b.y + (n / 3) % 3 - 1, b.z + n / 9 - 1};
      for (const Offer& o : Offers(edge_cache_, e)) {
        const int x = o.x + ox, y = o.y + oy, z = o.z + oz;  // relative to b
        if (x < -R || y < -R || z < -R || x >= kVoxelsPerSide + R || y >= kVoxelsPerSide + R ||
            z >= kVoxelsPerSide + R) {
          continue;
        }
        const Vec3f point = o.points[0] + Vec3f(static_cast<float>(ox), static_cast<float>(oy), static_cast<float>(oz));
        for (int vz = std::max(0, z - R); vz <= std::min(kVoxelsPerSide - 1, z + R); ++vz) {
          for (int vy = std::max(0, y - R); vy <= std::min(kVoxelsPerSide - 1, y + R); ++vy) {
            for (int vx = std::max(0, x - R); vx <= std::min(kVoxelsPerSide - 1, x + R); ++vx) {
              float& d = (*value)[vx + kVoxelsPerSide * (vy + kVoxelsPerSide * vz)];
              const float dist = std::min(
                  max_d,
                  (Vec3f(static_cast<float>(vx), static_cast<float>(vy), static_cast<float>(vz)) - point).norm() *
                      voxel_);
              if (dist < std::abs(d)) d = std::signbit(d) ? -dist : dist;
            }
          }
        }
      }
    }
  }

  // Every return within kOfferReach of block b is offered to b's observed free voxels
  // (EsdfConfig::return_sites), as the batch offers it: each voxel takes the distance to the
  // offer's nearest point where it is below its own. A row of eight voxels is one vector; rows
  // whose voxels all hold no more than the least distance an offer's voxel can be away (its
  // cube's gap) are skipped.
  void OfferReturns(const BlockIndex& b, const EsdfBlock& block, std::array<float, kVoxelsPerBlock>* value) const {
    using Row = float __attribute__((vector_size(32)));
    using Mask = int32_t __attribute__((vector_size(32)));
    static_assert(kVoxelsPerSide == 8, "one row of voxels is one vector of eight floats");
    const float max_d = config_.max_distance_m;
    constexpr int R = kOfferReach;
    const Row xs = {0, 1, 2, 3, 4, 5, 6, 7};
    // Free observed voxels take offers; the others hold +inf in `free` and are left alone.
    alignas(32) float free[kVoxelsPerBlock];
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      const float d = (*value)[i];
      free[i] = block.voxels[i].observed() && d > 0.0f ? d : std::numeric_limits<float>::infinity();
    }
    bool any_free = false;
    for (int i = 0; i < kVoxelsPerBlock && !any_free; ++i) any_free = free[i] != std::numeric_limits<float>::infinity();
    if (!any_free) return;
    // Each row's largest free distance: an offer cannot lower a row whose voxels it is no nearer to.
    float row_max[kVoxelsPerSide * kVoxelsPerSide];
    const auto refresh_row_max = [&](int row) {
      float m = 0.0f;
      for (int x = 0; x < kVoxelsPerSide; ++x) {
        const float d = free[kVoxelsPerSide * row + x];
        if (d != std::numeric_limits<float>::infinity()) m = std::max(m, d);
      }
      row_max[row] = m;
    };
    for (int row = 0; row < kVoxelsPerSide * kVoxelsPerSide; ++row) refresh_row_max(row);
    const float inv_voxel = 1.0f / voxel_;
    for (int n = 0; n < 27; ++n) {
      const BlockIndex r{b.x + n % 3 - 1, b.y + (n / 3) % 3 - 1, b.z + n / 9 - 1};
      if (!returns_->HasBlock(r)) continue;
      const int ox = (n % 3 - 1) * kVoxelsPerSide, oy = ((n / 3) % 3 - 1) * kVoxelsPerSide,
                oz = (n / 9 - 1) * kVoxelsPerSide;
      const Vec3f shift(static_cast<float>(ox), static_cast<float>(oy), static_cast<float>(oz));
      for (const Offer& o : Offers(return_cache_, r)) {
        const int x = o.x + ox, y = o.y + oy, z = o.z + oz;  // relative to b
        if (x < -R || y < -R || z < -R || x >= kVoxelsPerSide + R || y >= kVoxelsPerSide + R ||
            z >= kVoxelsPerSide + R) {
          continue;
        }
        Vec3f q[SurfaceReturns::kKept];  // the points relative to b's first voxel centre
        for (int j = 0; j < o.count; ++j) q[j] = o.points[j] + shift;
        const int x0 = std::max(0, x - R), x1 = std::min(kVoxelsPerSide - 1, x + R);
        Mask in_reach;
        for (int l = 0; l < kVoxelsPerSide; ++l) in_reach[l] = l >= x0 && l <= x1 ? -1 : 0;
        const int nearest_dx = x < 0 ? -x : x >= kVoxelsPerSide ? kVoxelsPerSide - 1 - x : 0;
        for (int vz = std::max(0, z - R); vz <= std::min(kVoxelsPerSide - 1, z + R); ++vz) {
          for (int vy = std::max(0, y - R); vy <= std::min(kVoxelsPerSide - 1, y + R); ++vy) {
            const int row = vy + kVoxelsPerSide * vz;
            // The row's voxel nearest the offer's cube.
            if (OfferGapVoxels(nearest_dx, vy - y, vz - z) * voxel_ >= row_max[row]) continue;
            const float fy = static_cast<float>(vy), fz = static_cast<float>(vz);
            Row best = Row{} + std::numeric_limits<float>::infinity();
            for (int j = 0; j < o.count; ++j) {
              const float dy = fy - q[j].y(), dz = fz - q[j].z();
              const Row dx = xs - q[j].x();
              const Row squared = dx * dx + (dy * dy + dz * dz);
              best = squared < best ? squared : best;
            }
            Row current;
            std::memcpy(&current, &free[kVoxelsPerSide * row], sizeof(current));
            // Compared squared, in voxels, first: most rows gain nothing.
            const Row current_vox = current * inv_voxel;
            const Mask eligible = (current < std::numeric_limits<float>::infinity()) & in_reach;
            const Mask nearer = (best < current_vox * current_vox) & eligible;
            bool any = false;
            for (int l = 0; l < kVoxelsPerSide; ++l) any |= nearer[l] != 0;
            if (!any) continue;
            for (int l = 0; l < kVoxelsPerSide; ++l) {
              if (eligible[l] == 0) continue;
              current[l] = std::min(current[l], std::min(max_d, std::sqrt(best[l]) * voxel_));
            }
            std::memcpy(&free[kVoxelsPerSide * row], &current, sizeof(current));
            refresh_row_max(row);
          }
        }
      }
    }
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      if (free[i] != std::numeric_limits<float>::infinity()) (*value)[i] = free[i];
    }
  }

  const TsdfLayer* tsdf_{nullptr};
  EsdfLayer* esdf_{nullptr};
  float voxel_{1.0f};
  int64_t cap_sq_{0};
  size_t sites_{0};  // current site count
  // Blocks holding a site whose removal waits for the next sweep; updates since the last sweep;
  // whether this update sweeps.
  BlockSet stale_blocks_;
  int updates_since_sweep_{0};
  bool sweeping_{true};
  bool sweep_next_{false};  // SweepAtNextUpdate
  BucketQueue raise_;
  BucketQueue lower_;
  BlockSet dirty_;                 // blocks whose voxels changed site, crossing or observed state
  BlockSet offer_blocks_;          // blocks whose offers may have changed
  BlockSet returns_changed_;       // blocks whose returns changed since the last update
  BlockSet refreshing_;            // blocks whose voxels this update refreshes
  size_t lowered_{0}, raised_{0};  // this update's wavefront steps
  absl::flat_hash_map<BlockIndex, std::array<uint64_t, kVoxelsPerBlock / 64>, IndexHash> lowered_bits_;
  BlockIndex bits_block_{INT32_MIN, INT32_MIN, INT32_MIN};  // LoweredBits' last block ...
  uint64_t* bits_{nullptr};                                 // ... and its bits (null: none)
  OfferCache edge_cache_;                                   // EdgePoints, this update
  OfferCache return_cache_;                                 // ReturnPoints, this update
  std::vector<BlockIndex> write_order_;                     // WriteDistances
  std::vector<std::vector<NewDistances>> write_changes_;    // ... per chunk of blocks
  std::vector<WriteScratch> write_scratch_;                 // ... per worker
  std::vector<BlockIndex> refresh_order_;                   // RefreshBlocks
  std::vector<std::vector<SiteChange>> refresh_changes_;    // ... per chunk of blocks
  std::array<CacheEntry, kCacheSize> cache_{};
};

}  // namespace

EsdfUpdater* MakeIncrementalEsdfUpdater(const EsdfConfig& config) { return new IncrementalEsdfUpdater(config); }

}  // namespace clearance::internal
