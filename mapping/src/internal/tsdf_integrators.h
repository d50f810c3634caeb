#pragma once

#include "clearance/mapping/tsdf_integrator.h"
#include "clearance/mapping/parallel.h"

namespace clearance::internal {

/// The voxel-centric integrator for depth images (projective_tsdf_integrator.cc).
TsdfIntegrator* MakeProjectiveIntegrator(const TsdfConfig& config);
/// The simple, merged and fast raycasting integrators (raycast_tsdf_integrator.cc).
TsdfIntegrator* MakeRaycastIntegrator(TsdfIntegratorType type, const TsdfConfig& config);

}  // namespace clearance::internal
