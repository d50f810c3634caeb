#pragma once

#include "clearance/mapping/esdf_integrator.h"

namespace clearance::internal {

/// The exact batch updater (esdf_batch.cc).
EsdfUpdater* MakeBatchEsdfUpdater(const EsdfConfig& config);
/// The exact incremental updater (esdf_incremental.cc).
EsdfUpdater* MakeIncrementalEsdfUpdater(const EsdfConfig& config);
/// The quasi-Euclidean updater, for comparison (esdf_quasi.cc).
EsdfUpdater* MakeQuasiEsdfUpdater(const EsdfConfig& config);

}  // namespace clearance::internal
