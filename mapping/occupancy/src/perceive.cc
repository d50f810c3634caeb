#include "clearance/mapping/occupancy/perceive.h"

#include <chrono>
#include <cmath>
#include <string>

#include "clearance/mapping/esdf_integrator.h"
#include "clearance/mapping/surface_returns.h"
#include "clearance/mapping/tsdf_integrator.h"

namespace clearance {

Expected<PerceivedMap> PerceiveScene(const RayCastable& world, const std::vector<Transform>& views,
                                     const PerceiveConfig& config) {
  if (!(config.voxel_size_m > 0.0f)) return InvalidArgument("voxel_size_m must be > 0");
  if (!(config.dropoff_voxels > 0.0f && config.truncation_voxels > config.dropoff_voxels) ||
      !std::isfinite(config.truncation_voxels)) {
    return InvalidArgument("truncation_voxels must be finite and > dropoff_voxels > 0, got " +
                           std::to_string(config.truncation_voxels) + " and " + std::to_string(config.dropoff_voxels));
  }
  const float voxel = config.voxel_size_m;
  TsdfConfig tc;
  tc.truncation_m = config.truncation_voxels * voxel;
  tc.dropoff_epsilon_m = config.dropoff_voxels * voxel;
  tc.max_ray_length_m = config.max_range_m;
  tc.depth_edge_m = config.depth_edge_m;
  tc.depth_edge_px = config.depth_edge_px;
  tc.depth_edge_nearest_return = config.depth_edge_nearest_return;
  tc.clear_invalid_returns = config.clear_no_return_m > 0.0f;
  if (tc.clear_invalid_returns) tc.clearing_distance_m = config.clear_no_return_m;
  CLEARANCE_ASSIGN_OR_RETURN(std::unique_ptr<TsdfIntegrator> integrator,
                             TsdfIntegrator::Create(TsdfIntegratorType::kProjective, tc));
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
  auto tsdf = std::make_shared<TsdfLayer>(voxel);
  SurfaceReturns returns(voxel);
  for (const Transform& T : views) {
    const DepthImage depth = RenderDepth(world, config.camera, T);
    if (config.esdf) {
      const auto t0 = std::chrono::steady_clock::now();
      CLEARANCE_ASSIGN_OR_RETURN(IntegrationReport r, integrator->IntegrateDepth(depth, config.camera, T, tsdf.get()));
      (void)r;
      if (config.return_sites) returns.AddDepth(depth, config.camera, T, tc.min_ray_length_m, tc.max_ray_length_m);
      out.integrate_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    }
    if (out.occupancy != nullptr) {
      CLEARANCE_ASSIGN_OR_RETURN(OccupancyInsertReport o, out.occupancy->InsertDepth(depth, config.camera, T));
      out.occupancy_ms += o.insert_ms;
    }
  }
  if (!config.esdf) return out;
  EsdfConfig ec;
  ec.max_distance_m = config.max_distance_m;
  ec.edge_sites = config.edge_sites;
  ec.frontier_sites = config.frontier_sites;
  ec.tsdf_bound_m = config.tsdf_bound ? tc.truncation_m : 0.0f;
  ec.return_sites = config.return_sites;
  auto esdf = std::make_shared<EsdfLayer>(voxel);
  const auto t0 = std::chrono::steady_clock::now();
  CLEARANCE_ASSIGN_OR_RETURN(std::unique_ptr<EsdfUpdater> updater, EsdfUpdater::Create(EsdfUpdaterType::kBatch, ec));
  updater->set_returns(&returns);
  CLEARANCE_ASSIGN_OR_RETURN(EsdfUpdateReport report, updater->Rebuild(*tsdf, esdf.get()));
  (void)report;
  out.integrate_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  out.tsdf = std::move(tsdf);
  out.esdf = std::move(esdf);
  return out;
}

std::vector<Transform> ViewsAround(const Vec3f& target_W, float radius_m, const std::vector<float>& heights_m, int per_ring) {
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

}  // namespace clearance
