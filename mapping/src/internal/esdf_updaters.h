#pragma once

#include "clearance/mapping/esdf_integrator.h"

namespace clearance::internal {

/// INVALID_ARGUMENT unless the two layers have the same voxel size.
Status CheckSameVoxelSize(const TsdfLayer& tsdf, const EsdfLayer& esdf);
/// Removes the ESDF blocks whose TSDF block is gone, recording them in report->removed_blocks.
void RemoveOrphanBlocks(const TsdfLayer& tsdf, EsdfLayer* esdf, EsdfUpdateReport* report);

/// The exact batch updater (esdf_batch.cc).
EsdfUpdater* MakeBatchEsdfUpdater(const EsdfConfig& config);
/// The exact incremental updater (esdf_incremental.cc).
EsdfUpdater* MakeIncrementalEsdfUpdater(const EsdfConfig& config);
/// The quasi-Euclidean updater, for comparison (esdf_quasi.cc).
EsdfUpdater* MakeQuasiEsdfUpdater(const EsdfConfig& config);

}  // namespace clearance::internal
