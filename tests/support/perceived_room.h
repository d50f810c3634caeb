#pragma once

// A scene inside a closed room, perceived as the tests need it: small depth images from a sphere
// of views fused into a TSDF, an exact batch ESDF and an OctoMap (clearance_occupancy).

#include "clearance/mapping/occupancy/perceive.h"
#include "support/test_support.h"

namespace clearance::testing {

/// `views` cameras on a sphere of `radius_m` around `centre` looking in, at `voxel_m`; every ray
/// returns (the room is closed), so pixels without a return clear nothing. The ESDF has the
/// daemon's default sites, or with `surfaces_only` the TSDF's crossings alone: then its distances
/// are to the scene's surfaces, not to the nearer unobserved pockets behind them, and a contract
/// against the exact geometry holds both ways.
inline Expected<occupancy::PerceivedMap> PerceiveClosedRoom(const Scene& scene, const Vec3f& centre, float radius_m,
                                                            int views, float voxel_m, bool surfaces_only = false) {
  occupancy::PerceiveConfig config;
  if (surfaces_only) config.edge_sites = config.frontier_sites = config.return_sites = false;
  config.voxel_size_m = voxel_m;
  config.camera = SmallCamera();
  config.max_range_m = 5.0f;
  config.clear_no_return_m = 0.0f;
  return occupancy::PerceiveScene(SceneRayCaster(scene), SphereOfViews(centre, radius_m, views), config);
}

}  // namespace clearance::testing
