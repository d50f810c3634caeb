#pragma once

#include <memory>
#include <vector>

#include "clearance/mapping/layer.h"
#include "clearance/mapping/mapper.h"
#include "clearance/mapping/occupancy/occupancy_map.h"
#include "clearance/mapping/scene.h"

namespace clearance::occupancy {

/// Parameters of a simulated perception pass.
struct PerceiveConfig {
  float voxel_size_m{0.02f};      // TSDF/ESDF voxel and OctoMap leaf; > 0
  float truncation_voxels{3.0f};  // TSDF truncation τ, in voxels; > dropoff_voxels
  float dropoff_voxels{1.0f};     // TSDF weight drop-off ε behind surfaces, in voxels; > 0
  float max_distance_m{2.0f};     // ESDF saturation; > 0
  // ESDF sites: the daemon's default (SafeEsdfConfig) has edge, frontier and return sites.
  bool edge_sites{SafeEsdfConfig().edge_sites};  // ESDF sites at box edges and corners (EsdfConfig::edge_sites)
  bool frontier_sites{
      SafeEsdfConfig().frontier_sites};  // unobserved space as ESDF surface (EsdfConfig::frontier_sites)
  bool return_sites{
      SafeEsdfConfig().return_sites};  // the measured returns are ESDF sites too (EsdfConfig::return_sites)
  PinholeCamera camera{320, 240, 277.0f, 277.0f, 160.0f, 120.0f};
  bool esdf{true};                   // fuse the TSDF and compute the ESDF
  bool occupancy{true};              // also fill an OctoMap with the same depth images
  bool occupancy_discretize{false};  // OctoMap's discretised insertion (faster, approximate)
  float max_range_m{4.0f};           // both maps: returns beyond are cut
  float clear_no_return_m{1.2f};     // both maps: pixels without a return clear free space this far; 0 = off
};

/// What the sensors made of a scene: the TSDF fused from every view, its exact batch ESDF, and
/// (when asked) the OctoMap fed the same depth images.
struct PerceivedMap {
  std::shared_ptr<const TsdfLayer> tsdf;    // null unless PerceiveConfig::esdf
  std::shared_ptr<const EsdfLayer> esdf;    // null unless PerceiveConfig::esdf
  std::unique_ptr<OccupancyMap> occupancy;  // null unless PerceiveConfig::occupancy
  double integrate_ms{0.0};                 // TSDF fusion + ESDF
  double occupancy_ms{0.0};                 // OctoMap insertion
};

/// Renders exact depth images of `world` from every pose in `views` and fuses them (projective
/// TSDF, truncation and drop-off as configured; batch ESDF). The same images go into the OctoMap.
Expected<PerceivedMap> PerceiveScene(const RayCastable& world, const std::vector<Transform>& views,
                                     const PerceiveConfig& config);

/// Cameras around a workspace: `per_ring` looking at `target_W` from each of the given heights
/// on a circle of `radius_m`, plus one from straight above.
std::vector<Transform> ViewsAround(const Vec3f& target_W, float radius_m, const std::vector<float>& heights_m,
                                   int per_ring);

}  // namespace clearance::occupancy
