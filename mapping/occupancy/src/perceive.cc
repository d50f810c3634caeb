#include "clearance/mapping/occupancy/perceive.h"

#include <chrono>
#include <cmath>
#include <string>

#include <limits>

#include "clearance/mapping/mapper.h"

namespace clearance::occupancy {

Expected<PerceivedMap> PerceiveScene(const RayCastable& world, const std::vector<Transform>& views,
                                     const PerceiveConfig& config) {
  if (!(config.voxel_size_m > 0.0f)) return InvalidArgument("voxel_size_m must be > 0");
  if (!(config.dropoff_voxels > 0.0f && config.truncation_voxels > config.dropoff_voxels) ||
      !std::isfinite(config.truncation_voxels)) {
    return InvalidArgument("truncation_voxels must be finite and > dropoff_voxels > 0, got " +
                           std::to_string(config.truncation_voxels) + " and " + std::to_string(config.dropoff_voxels));
  }
  const float voxel = config.voxel_size_m;
  // The daemon's pipeline (Mapper), with the exact batch ESDF once all views are fused.
  MapperConfig mc;
  mc.voxel_size_m = voxel;
  TsdfConfig& tc = mc.tsdf;
  tc.truncation_m = config.truncation_voxels * voxel;
  tc.dropoff_epsilon_m = config.dropoff_voxels * voxel;
  tc.max_ray_length_m = config.max_range_m;
  tc.clear_invalid_returns = config.clear_no_return_m > 0.0f;
  if (tc.clear_invalid_returns) tc.clearing_distance_m = config.clear_no_return_m;
  // No budget: the views are the caller's own renderings.
  tc.max_blocks_per_scan = std::numeric_limits<int64_t>::max();
  mc.esdf_updater = EsdfUpdaterType::kBatch;
  mc.esdf.max_distance_m = config.max_distance_m;
  mc.esdf.edge_sites = config.edge_sites;
  mc.esdf.frontier_sites = config.frontier_sites;
  mc.esdf.return_sites = config.return_sites;
  std::unique_ptr<Mapper> mapper;
  if (config.esdf) {
    CLEARANCE_ASSIGN_OR_RETURN(mapper, Mapper::Create(mc));
  }
  PerceivedMap out;
  if (config.occupancy) {
    OccupancyConfig oc;
    oc.resolution_m = voxel;
    oc.discretize = config.occupancy_discretize;
    oc.max_range_m = config.max_range_m;
    oc.clear_invalid_returns = config.clear_no_return_m > 0.0f;
    if (oc.clear_invalid_returns) oc.clearing_distance_m = config.clear_no_return_m;
    CLEARANCE_ASSIGN_OR_RETURN(out.occupancy, OccupancyMap::Create(oc));
  }
  SensorScan scan;
  scan.camera = config.camera;
  for (const Transform& T : views) {
    scan.depth = RenderDepth(world, config.camera, T);
    scan.T_W_S = T;
    if (mapper != nullptr) {
      const auto t0 = std::chrono::steady_clock::now();
      CLEARANCE_ASSIGN_OR_RETURN(IntegrationReport r, mapper->Integrate(scan));
      (void)r;
      out.integrate_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    }
    if (out.occupancy != nullptr) {
      CLEARANCE_ASSIGN_OR_RETURN(OccupancyInsertReport o, out.occupancy->InsertDepth(scan.depth, config.camera, T));
      out.occupancy_ms += o.insert_ms;
    }
  }
  if (mapper == nullptr) return out;
  const auto t0 = std::chrono::steady_clock::now();
  CLEARANCE_ASSIGN_OR_RETURN(EsdfUpdateReport report, mapper->UpdateEsdf());
  (void)report;
  out.integrate_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  out.tsdf = std::make_shared<TsdfLayer>(mapper->tsdf().ShareBlocks());
  out.esdf = std::make_shared<EsdfLayer>(mapper->esdf().ShareBlocks());
  return out;
}

std::vector<Transform> ViewsAround(const Vec3f& target_W, float radius_m, const std::vector<float>& heights_m,
                                   int per_ring) {
  std::vector<Transform> views;
  for (size_t h = 0; h < heights_m.size(); ++h) {
    for (int i = 0; i < per_ring; ++i) {
      // Rings are staggered so that their cameras do not stand above one another.
      const float a = 2.0f * static_cast<float>(M_PI) * (static_cast<float>(i) + 0.5f * static_cast<float>(h % 2)) /
                      static_cast<float>(per_ring);
      const Vec3f eye(target_W.x() + radius_m * std::cos(a), target_W.y() + radius_m * std::sin(a), heights_m[h]);
      views.push_back(LookAt(eye, target_W));
    }
  }
  // From above: "up" in the image is +x so that the view direction is not parallel to it.
  views.push_back(LookAt(target_W + Vec3f(0.0f, 0.0f, radius_m), target_W, Vec3f::UnitX()));
  return views;
}

}  // namespace clearance::occupancy
