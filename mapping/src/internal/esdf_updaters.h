#pragma once

#include "clearance/mapping/esdf_integrator.h"

namespace clearance::internal {

/// The exact batch updater (esdf_batch.cc).
EsdfUpdater* MakeBatchEsdfUpdater(const EsdfConfig& config);

}  // namespace clearance::internal
