#pragma once

#include "clearance/mapping/esdf_integrator.h"

namespace clearance::internal {

/// Where a site's surface crosses: toward the 6-neighbour along `axis` in direction `dir` (±1),
/// at fraction `t` of the way between the two centres.
struct Crossing {
  int axis{-1};
  int dir{0};
  float t{2.0f};
};

/// The site rule, shared by every updater and the reference search so that they agree exactly:
/// voxel v is a site when it is observed and an observed 6-neighbour has the other sign; its
/// crossing is the nearest zero of the linear interpolation toward such neighbours.
/// neighbour(axis, dir) returns that neighbour or null.
template <typename Neighbour>
bool NearestCrossing(const TsdfVoxel* v, float min_weight, Neighbour&& neighbour, Crossing* out) {
  if (v == nullptr || v->weight < min_weight) return false;
  const bool inside = v->distance_m < 0.0f;
  Crossing best;
  for (int axis = 0; axis < 3; ++axis) {
    for (int dir = -1; dir <= 1; dir += 2) {
      const TsdfVoxel* n = neighbour(axis, dir);
      if (n == nullptr || n->weight < min_weight || (n->distance_m < 0.0f) == inside) continue;
      const float t = v->distance_m / (v->distance_m - n->distance_m);
      if (t < best.t) best = {axis, dir, t};
    }
  }
  if (best.axis < 0) return false;
  *out = best;
  return true;
}

/// INVALID_ARGUMENT unless the two layers have the same voxel size.
Status CheckSameVoxelSize(const TsdfLayer& tsdf, const EsdfLayer& esdf);
/// Removes the ESDF blocks whose TSDF block is gone, recording them in report->removed_blocks.
void RemoveOrphanBlocks(const TsdfLayer& tsdf, EsdfLayer* esdf, EsdfUpdateReport* report);

/// An updater that recomputes the whole field on every update (batch, quasi): Update and Rebuild
/// check the layers, drop orphaned ESDF blocks, time the call and leave the rest to Compute.
class FullRecomputeEsdfUpdater : public EsdfUpdater {
 public:
  Expected<EsdfUpdateReport> Update(const TsdfLayer& tsdf, const BlockSet&, const BlockSet&, EsdfLayer* esdf) final;
  Expected<EsdfUpdateReport> Rebuild(const TsdfLayer& tsdf, EsdfLayer* esdf) final;

 protected:
  explicit FullRecomputeEsdfUpdater(const EsdfConfig& config) : EsdfUpdater(config) {}
  /// Writes every ESDF block of `tsdf`'s blocks and fills the report's other fields.
  virtual Status Compute(const TsdfLayer& tsdf, EsdfLayer* esdf, EsdfUpdateReport* report) = 0;
};

/// The exact batch updater (esdf_batch.cc).
EsdfUpdater* MakeBatchEsdfUpdater(const EsdfConfig& config);
/// The exact incremental updater (esdf_incremental.cc).
EsdfUpdater* MakeIncrementalEsdfUpdater(const EsdfConfig& config);
/// The quasi-Euclidean updater, for comparison (esdf_quasi.cc).
EsdfUpdater* MakeQuasiEsdfUpdater(const EsdfConfig& config);

}  // namespace clearance::internal
