#pragma once

#include "clearance/mapping/esdf_integrator.h"

namespace clearance::internal {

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
