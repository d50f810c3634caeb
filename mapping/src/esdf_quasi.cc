// The quasi-Euclidean ESDF, Voxblox's default, kept only for comparison: distance values (not
// nearest sites) spread from the sites to their 26 neighbours with step lengths 1, √2 and √3
// voxels, in distance order (Dijkstra on the voxel graph). A path along grid steps is longer than
// the straight line by up to about 8 %, which is what the exact updaters remove. Recomputed from
// scratch on every update.

#include <cmath>
#include <queue>
#include <vector>

#include "internal/esdf_updaters.h"

namespace clearance::internal {
namespace {

class QuasiEsdfUpdater final : public FullRecomputeEsdfUpdater {
 public:
  explicit QuasiEsdfUpdater(const EsdfConfig& config) : FullRecomputeEsdfUpdater(config) {}
  EsdfUpdaterType type() const override { return EsdfUpdaterType::kQuasi; }

 private:
  Status Compute(const TsdfLayer& tsdf, EsdfLayer* esdf, EsdfUpdateReport* out) override {
    EsdfUpdateReport& report = *out;
    const float voxel = tsdf.voxel_size_m();
    const float max_d = config_.max_distance_m;
    tsdf.ForEachBlock([&](const BlockIndex& b, const TsdfBlock& in) {
      EsdfBlock* out = esdf->AllocateBlock(b);
      for (int i = 0; i < kVoxelsPerBlock; ++i) {
        EsdfVoxel e;
        e.distance_m = max_d;
        if (in.voxels[i].weight >= config_.min_weight) e.flags |= esdf_flags::kObserved;
        out->voxels[i] = e;
      }
      report.updated_blocks.insert(b);
    });
    using Entry = std::pair<float, GlobalVoxelIndex>;
    auto later = [](const Entry& a, const Entry& b) { return a.first > b.first; };
    std::priority_queue<Entry, std::vector<Entry>, decltype(later)> queue(later);
    const std::vector<SurfaceSite> sites = ExtractSurfaceSites(tsdf, config_.min_weight, config_.site_rule());
    report.sites = sites.size();
    for (const SurfaceSite& s : sites) {
      EsdfVoxel* v = Voxel(esdf, s.voxel);
      v->flags |= esdf_flags::kSite;
      v->distance_m = std::min(max_d, (VoxelCenter(s.voxel, voxel) - s.point_W).norm());
      queue.push({v->distance_m, s.voxel});
    }
    const float steps[4] = {0.0f, voxel, std::sqrt(2.0f) * voxel, std::sqrt(3.0f) * voxel};
    while (!queue.empty()) {
      const auto [d, g] = queue.top();
      queue.pop();
      const EsdfVoxel* gv = Voxel(esdf, g);
      if (d > gv->distance_m) continue;  // a shorter path reached it first
      for (int k = 0; k < 27; ++k) {
        if (k == 13) continue;
        const int dx = k % 3 - 1, dy = (k / 3) % 3 - 1, dz = k / 9 - 1;
        const GlobalVoxelIndex n{g.x + dx, g.y + dy, g.z + dz};
        EsdfVoxel* nv = Voxel(esdf, n);
        if (nv == nullptr) continue;
        const float nd = d + steps[std::abs(dx) + std::abs(dy) + std::abs(dz)];
        if (nd >= nv->distance_m || nd > max_d) continue;
        nv->distance_m = nd;
        queue.push({nd, n});
      }
    }
    esdf->ForEachBlock([&](const BlockIndex& b, const EsdfBlock&) {
      EsdfBlock* out = esdf->GetMutableBlock(b);
      const TsdfBlock* in = tsdf.GetBlock(b);
      for (int i = 0; i < kVoxelsPerBlock; ++i) {
        EsdfVoxel& e = out->voxels[i];
        if (e.observed() && in->voxels[i].distance_m < 0.0f) e.distance_m = -e.distance_m;
      }
    });
    report.voxels_updated = report.updated_blocks.size() * kVoxelsPerBlock;
    return Status::Ok();
  }

  static EsdfVoxel* Voxel(EsdfLayer* esdf, const GlobalVoxelIndex& g) {
    EsdfBlock* b = esdf->GetMutableBlock(BlockFromGlobalVoxel(g));
    return b == nullptr ? nullptr : &b->at(VoxelFromGlobalVoxel(g));
  }
};

}  // namespace

EsdfUpdater* MakeQuasiEsdfUpdater(const EsdfConfig& config) { return new QuasiEsdfUpdater(config); }

}  // namespace clearance::internal
