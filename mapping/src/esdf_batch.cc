// The exact batch ESDF (the cuRoboV2 pipeline on a CPU): surface sites at the TSDF zero crossings
// seed a separable exact Euclidean distance transform over the dense box of allocated blocks —
// three passes of the 1-D lower envelope of parabolas (Felzenszwalb & Huttenlocher 2012), along
// x, then y, then z — each pass carrying the index of the site that achieves the minimum, so every
// voxel learns its nearest site (by voxel centre, exactly; squared distances are integers). The
// distance written is then to that site's sub-voxel crossing point, signed by the TSDF.

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "clearance/mapping/surface_returns.h"
#include "internal/esdf_updaters.h"
#include "clearance/mapping/parallel.h"

namespace clearance::internal {
namespace {

constexpr int32_t kNoSite = -1;
constexpr int64_t kFar = std::numeric_limits<int64_t>::max() / 4;  // squared distance of "no site"
constexpr int kEdgeReach = kOfferReach;

// Scratch of one worker for one line of the transform.
struct LineScratch {
  std::vector<int64_t> f;     // squared distance so far, per cell of the line
  std::vector<int32_t> site;  // site achieving it
  std::vector<int32_t> v;     // envelope: cells whose parabolas form it
  std::vector<double> z;      // envelope: boundaries between them
  std::vector<int64_t> f_out;
  std::vector<int32_t> site_out;

  void Resize(int n) {
    f.resize(n);
    site.resize(n);
    v.resize(n);
    z.resize(n + 1);
    f_out.resize(n);
    site_out.resize(n);
  }
};

// d(q) = min_p (q − p)² + f(p) over the cells with a site, with the argmin's site carried along.
void LowerEnvelope(int n, LineScratch* s) {
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (s->f[q] >= kFar) continue;
    if (k < 0) {
      k = 0;
      s->v[0] = q;
      s->z[0] = -std::numeric_limits<double>::infinity();
      s->z[1] = std::numeric_limits<double>::infinity();
      continue;
    }
    // Pop the parabolas the new one hides; z[0] = −∞ keeps the first.
    double inter;
    while (true) {
      const int p = s->v[k];
      inter = (static_cast<double>(s->f[q] + static_cast<int64_t>(q) * q) -
               static_cast<double>(s->f[p] + static_cast<int64_t>(p) * p)) /
              (2.0 * (q - p));
      if (inter > s->z[k]) break;
      --k;
    }
    ++k;
    s->v[k] = q;
    s->z[k] = inter;
    s->z[k + 1] = std::numeric_limits<double>::infinity();
  }
  if (k < 0) {
    std::fill(s->f_out.begin(), s->f_out.begin() + n, kFar);
    std::fill(s->site_out.begin(), s->site_out.begin() + n, kNoSite);
    return;
  }
  int j = 0;
  for (int q = 0; q < n; ++q) {
    while (s->z[j + 1] < q) ++j;
    const int p = s->v[j];
    s->f_out[q] = static_cast<int64_t>(q - p) * (q - p) + s->f[p];
    s->site_out[q] = s->site[p];
  }
}

class BatchEsdfUpdater final : public FullRecomputeEsdfUpdater {
 public:
  explicit BatchEsdfUpdater(const EsdfConfig& config) : FullRecomputeEsdfUpdater(config) {}
  EsdfUpdaterType type() const override { return EsdfUpdaterType::kBatch; }

 private:
  Status Compute(const TsdfLayer& tsdf, EsdfLayer* esdf, EsdfUpdateReport* report) override {
    // The dense box of allocated blocks, in voxels.
    BlockIndex lo{INT32_MAX, INT32_MAX, INT32_MAX}, hi{INT32_MIN, INT32_MIN, INT32_MIN};
    tsdf.ForEachBlock([&](const BlockIndex& b, const TsdfBlock&) {
      lo = {std::min(lo.x, b.x), std::min(lo.y, b.y), std::min(lo.z, b.z)};
      hi = {std::max(hi.x, b.x), std::max(hi.y, b.y), std::max(hi.z, b.z)};
    });
    origin_ = GlobalVoxelFromBlockAndVoxel(lo, {0, 0, 0});
    dims_[0] = (hi.x - lo.x + 1) * kVoxelsPerSide;
    dims_[1] = (hi.y - lo.y + 1) * kVoxelsPerSide;
    dims_[2] = (hi.z - lo.z + 1) * kVoxelsPerSide;
    const size_t total = static_cast<size_t>(dims_[0]) * dims_[1] * dims_[2];
    if (total > config_.batch.max_dense_voxels) {
      return ResourceExhausted("the batch ESDF would need a " + std::to_string(dims_[0]) + "x" +
                               std::to_string(dims_[1]) + "x" + std::to_string(dims_[2]) +
                               " grid, above max_dense_voxels = " + std::to_string(config_.batch.max_dense_voxels));
    }
    sites_ = ExtractSurfaceSites(tsdf, config_.min_weight, config_.site_rule());
    f_.assign(total, kFar);
    site_.assign(total, kNoSite);
    for (size_t s = 0; s < sites_.size(); ++s) {
      const size_t i = Dense(sites_[s].voxel);
      f_[i] = 0;
      site_[i] = static_cast<int32_t>(s);
    }
    if (config_.return_sites && returns_ != nullptr) AddThinSites(tsdf);
    report->sites = sites_.size();
    for (int axis = 0; axis < 3; ++axis) Pass(axis);
    WriteBlocks(tsdf, esdf, report);
    if (config_.edge_sites) OfferEdgePoints(esdf);
    if (config_.return_sites && returns_ != nullptr) report->return_voxels = OfferReturns(tsdf, esdf);
    if (returns_ != nullptr) returns_->TakeChanged();  // a full recompute needs no change list
    return Status::Ok();
  }

  // EsdfConfig::return_sites: voxels with returns where the TSDF lost the surface (LostSurface)
  // are sites too.
  void AddThinSites(const TsdfLayer& tsdf) {
    const float voxel = tsdf.voxel_size_m();
    returns_->ForEachVoxel([&](const GlobalVoxelIndex& g, const SurfaceReturns::Points& kept) {
      if (g.x < origin_.x || g.y < origin_.y || g.z < origin_.z || g.x >= origin_.x + dims_[0] ||
          g.y >= origin_.y + dims_[1] || g.z >= origin_.z + dims_[2]) {
        return;
      }
      const size_t i = Dense(g);
      if (f_[i] == 0 || !LostSurface(tsdf.GetVoxel(g), config_.min_weight, [&](int dx, int dy, int dz) {
            return tsdf.GetVoxel({g.x + dx, g.y + dy, g.z + dz});
          })) {
        return;
      }
      const Vec3f c = VoxelCenter(g, voxel);
      // As the incremental updater stores it: the offset from the centre, quantised.
      const Vec3f offset = (SurfaceReturns::NearestPoint(kept, c) - c) / voxel;
      EsdfVoxel q;
      for (int a = 0; a < 3; ++a) q.set_crossing_vox(a, offset[a]);
      f_[i] = 0;
      site_[i] = static_cast<int32_t>(sites_.size());
      sites_.push_back({g, c + Vec3f(q.crossing_vox(0), q.crossing_vox(1), q.crossing_vox(2)) * voxel});
    });
  }

  size_t Dense(const GlobalVoxelIndex& g) const {
    return static_cast<size_t>(g.x - origin_.x) +
           static_cast<size_t>(dims_[0]) * (static_cast<size_t>(g.y - origin_.y) +
                                            static_cast<size_t>(dims_[1]) * static_cast<size_t>(g.z - origin_.z));
  }

  // One 1-D transform along `axis` of every line of the box, lines split over the workers.
  void Pass(int axis) {
    const int n = dims_[axis];
    const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    const size_t stride[3] = {1, static_cast<size_t>(dims_[0]), static_cast<size_t>(dims_[0]) * dims_[1]};
    const size_t lines = static_cast<size_t>(dims_[a1]) * dims_[a2];
    const int workers = std::max(1, config_.threads);
    scratch_.resize(workers);
    ParallelFor(lines, workers, [&](size_t begin, size_t end, int worker) {
      LineScratch& s = scratch_[worker];
      s.Resize(n);
      for (size_t line = begin; line < end; ++line) {
        const size_t c1 = line % dims_[a1], c2 = line / dims_[a1];
        const size_t base = c1 * stride[a1] + c2 * stride[a2];
        bool any = false;
        for (int q = 0; q < n; ++q) {
          const size_t i = base + q * stride[axis];
          s.f[q] = f_[i];
          s.site[q] = site_[i];
          any |= s.f[q] < kFar;
        }
        if (!any) continue;
        LowerEnvelope(n, &s);
        for (int q = 0; q < n; ++q) {
          const size_t i = base + q * stride[axis];
          f_[i] = s.f_out[q];
          site_[i] = s.site_out[q];
        }
      }
    });
  }

  void WriteBlocks(const TsdfLayer& tsdf, EsdfLayer* esdf, EsdfUpdateReport* report) {
    const float voxel = tsdf.voxel_size_m();
    const float max_d = config_.max_distance_m;
    const float min_weight = config_.min_weight;
    std::vector<BlockIndex> blocks = tsdf.BlockIndices();
    std::vector<EsdfBlock*> targets(blocks.size());
    for (size_t k = 0; k < blocks.size(); ++k) targets[k] = esdf->AllocateBlock(blocks[k]);
    ParallelFor(blocks.size(), config_.threads, [&](size_t begin, size_t end, int) {
      for (size_t k = begin; k < end; ++k) {
        const TsdfBlock& in = *tsdf.GetBlock(blocks[k]);
        EsdfBlock& out = *targets[k];
        for (int i = 0; i < kVoxelsPerBlock; ++i) {
          const GlobalVoxelIndex g = GlobalVoxelFromBlockAndVoxel(blocks[k], VoxelFromLinear(i));
          const TsdfVoxel& t = in.voxels[i];
          const size_t d = Dense(g);
          EsdfVoxel e;
          const bool observed = t.weight >= min_weight;
          if (observed) e.flags |= esdf_flags::kObserved;
          const int32_t s = site_[d];
          float dist = max_d;
          if (s != kNoSite && std::sqrt(static_cast<double>(f_[d])) * voxel <= max_d + voxel) {
            const SurfaceSite& site = sites_[s];
            const Vec3f c = VoxelCenter(g, voxel);
            e.flags |= esdf_flags::kHasSite;
            if (f_[d] == 0) {
              e.flags |= esdf_flags::kSite;
              for (int a = 0; a < 3; ++a) e.set_crossing_vox(a, (site.point_W[a] - c[a]) / voxel);
            } else {
              e.site_offset[0] = static_cast<int16_t>(site.voxel.x - g.x);
              e.site_offset[1] = static_cast<int16_t>(site.voxel.y - g.y);
              e.site_offset[2] = static_cast<int16_t>(site.voxel.z - g.z);
            }
            dist = std::min(max_d, NearestCrossing(g, c, site));
          }
          e.distance_m = observed && t.distance_m < 0.0f ? -dist : dist;
          out.voxels[i] = e;
        }
      }
    });
    for (const BlockIndex& b : blocks) report->updated_blocks.insert(b);
    report->voxels_updated = blocks.size() * kVoxelsPerBlock;
  }

  // The distance from c to the nearest crossing point among the nearest sites (by centre) of g
  // and its 26 neighbours: the site nearest by centre need not own the nearest crossing, but the
  // one that does is almost always the nearest site of a neighbour.
  float NearestCrossing(const GlobalVoxelIndex& g, const Vec3f& c, const SurfaceSite& own) const {
    float best = (c - own.point_W).norm();
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const GlobalVoxelIndex n{g.x + dx, g.y + dy, g.z + dz};
          if (n.x < origin_.x || n.y < origin_.y || n.z < origin_.z || n.x >= origin_.x + dims_[0] ||
              n.y >= origin_.y + dims_[1] || n.z >= origin_.z + dims_[2]) {
            continue;
          }
          const int32_t s = site_[Dense(n)];
          if (s != kNoSite) best = std::min(best, (c - sites_[s].point_W).norm());
        }
      }
    }
    return best;
  }

  // Edge sites (their point is offset from the site's centre along two or three axes): every
  // allocated voxel within kEdgeReach of the site takes the point's distance where it is nearer
  // than its own.
  // One thread: such sites are few (a box's edges), and voxels near two of them are written once
  // each in turn.
  void OfferEdgePoints(EsdfLayer* esdf) const {
    const float voxel = esdf->voxel_size_m();
    const float max_d = config_.max_distance_m;
    BlockIndex cached{INT32_MIN, INT32_MIN, INT32_MIN};
    EsdfBlock* block = nullptr;
    for (const SurfaceSite& site : sites_) {
      const Vec3f offset = site.point_W - VoxelCenter(site.voxel, voxel);
      if ((offset.array() != 0.0f).count() < 2) continue;
      for (int dz = -kEdgeReach; dz <= kEdgeReach; ++dz) {
        for (int dy = -kEdgeReach; dy <= kEdgeReach; ++dy) {
          for (int dx = -kEdgeReach; dx <= kEdgeReach; ++dx) {
            const GlobalVoxelIndex g{site.voxel.x + dx, site.voxel.y + dy, site.voxel.z + dz};
            const BlockIndex b = BlockFromGlobalVoxel(g);
            if (!(b == cached)) {
              block = esdf->GetMutableBlock(b);
              cached = b;
            }
            if (block == nullptr) continue;
            EsdfVoxel& e = block->at(VoxelFromGlobalVoxel(g));
            const float dist = std::min(max_d, (VoxelCenter(g, voxel) - site.point_W).norm());
            if (dist < std::abs(e.distance_m)) e.distance_m = std::signbit(e.distance_m) ? -dist : dist;
          }
        }
      }
    }
  }

  // EsdfConfig::return_sites: the returns of every voxel where the TSDF still sees a surface are
  // offered to each observed free voxel within kEdgeReach of it, which takes the nearest one's
  // distance where it is below its own. One thread, as OfferEdgePoints; returns how many voxels offered.
  size_t OfferReturns(const TsdfLayer& tsdf, EsdfLayer* esdf) const {
    const float voxel = esdf->voxel_size_m();
    const float max_d = config_.max_distance_m;
    size_t offered = 0;
    returns_->ForEachVoxel([&](const GlobalVoxelIndex& v, const SurfaceReturns::Points& kept) {
      ++offered;
      // The distinct points (the 8 often repeat).
      Vec3f points[SurfaceReturns::kKept];
      const int n = SurfaceReturns::Distinct(kept, points);
      // The reach spans at most two blocks per axis: look them up once.
      const GlobalVoxelIndex lo{v.x - kEdgeReach, v.y - kEdgeReach, v.z - kEdgeReach};
      const BlockIndex b0 = BlockFromGlobalVoxel(lo);
      EsdfBlock* blocks[2][2][2];
      for (int k = 0; k < 8; ++k) {
        blocks[k >> 2][(k >> 1) & 1][k & 1] =
            esdf->GetMutableBlock({b0.x + (k & 1), b0.y + ((k >> 1) & 1), b0.z + (k >> 2)});
      }
      for (int dz = -kEdgeReach; dz <= kEdgeReach; ++dz) {
        for (int dy = -kEdgeReach; dy <= kEdgeReach; ++dy) {
          for (int dx = -kEdgeReach; dx <= kEdgeReach; ++dx) {
            const GlobalVoxelIndex g{v.x + dx, v.y + dy, v.z + dz};
            const BlockIndex b = BlockFromGlobalVoxel(g);
            EsdfBlock* block = blocks[b.z - b0.z][b.y - b0.y][b.x - b0.x];
            if (block == nullptr) continue;
            EsdfVoxel& e = block->at(VoxelFromGlobalVoxel(g));
            // Free voxels only: a shorter distance inside would raise the blend of the cells
            // that straddle the surface, outside it too.
            if (!e.observed() || !(e.distance_m > 0.0f)) continue;
            // Every point lies in v, so none is nearer g's centre than v's cube: skip voxels
            // that already hold that little.
            const float gap = OfferGapVoxels(dx, dy, dz) * voxel;
            if (gap >= e.distance_m) continue;
            const Vec3f c = VoxelCenter(g, voxel);
            float best = (c - points[0]).squaredNorm();
            for (int j = 1; j < n; ++j) best = std::min(best, (c - points[j]).squaredNorm());
            const float dist = std::min(max_d, std::sqrt(best));
            e.distance_m = std::min(e.distance_m, dist);
          }
        }
      }
    });
    return offered;
  }

  GlobalVoxelIndex origin_;
  int dims_[3] = {0, 0, 0};
  std::vector<SurfaceSite> sites_;
  std::vector<int64_t> f_;     // squared distance (voxels²) to the nearest site, per dense voxel
  std::vector<int32_t> site_;  // that site, an index into sites_
  std::vector<LineScratch> scratch_;
};

}  // namespace

EsdfUpdater* MakeBatchEsdfUpdater(const EsdfConfig& config) { return new BatchEsdfUpdater(config); }

}  // namespace clearance::internal
