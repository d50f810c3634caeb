#include "clearance/mapping/occupancy/occupancy_map.h"

#include <octomap/OcTree.h>

#include <chrono>
#include <cmath>

namespace clearance {

Status OccupancyConfig::Validate() const {
  if (!(std::isfinite(resolution_m) && resolution_m > 0)) {
    return InvalidArgument("occupancy resolution_m must be finite and > 0, got " + std::to_string(resolution_m));
  }
  if (!(std::isfinite(max_range_m) && max_range_m > 0)) {
    return InvalidArgument("occupancy max_range_m must be finite and > 0, got " + std::to_string(max_range_m));
  }
  if (!(prob_hit > 0.5f && prob_hit < 1.0f)) {
    return InvalidArgument("occupancy prob_hit must be in (0.5, 1), got " + std::to_string(prob_hit));
  }
  if (!(prob_miss > 0.0f && prob_miss < 0.5f)) {
    return InvalidArgument("occupancy prob_miss must be in (0, 0.5), got " + std::to_string(prob_miss));
  }
  return Status::Ok();
}

OccupancyMap::OccupancyMap(const OccupancyConfig& config)
    : config_(config), tree_(std::make_unique<octomap::OcTree>(config.resolution_m)) {
  tree_->setProbHit(config.prob_hit);
  tree_->setProbMiss(config.prob_miss);
}

OccupancyMap::~OccupancyMap() = default;

Expected<std::unique_ptr<OccupancyMap>> OccupancyMap::Create(const OccupancyConfig& config) {
  CLEARANCE_RETURN_IF_ERROR(config.Validate());
  return std::unique_ptr<OccupancyMap>(new OccupancyMap(config));
}

Expected<OccupancyInsertReport> OccupancyMap::InsertDepth(const DepthImage& depth, const PinholeCamera& camera,
                                                          const Transform& T_W_S) {
  CLEARANCE_RETURN_IF_ERROR(camera.Validate());
  CLEARANCE_RETURN_IF_ERROR(depth.Validate());
  if (depth.width != camera.width || depth.height != camera.height) {
    return InvalidArgument("depth image size does not match the camera");
  }
  PointCloud cloud = DepthToPointCloud(depth, camera);
  CLEARANCE_ASSIGN_OR_RETURN(OccupancyInsertReport report, InsertPoints(cloud, T_W_S));
  report.skipped_invalid += depth.depth_m.size() - cloud.points_S.size();
  report.points_total = depth.depth_m.size();
  return report;
}

Expected<OccupancyInsertReport> OccupancyMap::InsertPoints(const PointCloud& cloud, const Transform& T_W_S) {
  const auto t0 = std::chrono::steady_clock::now();
  CLEARANCE_RETURN_IF_ERROR(ValidatePose(T_W_S));
  OccupancyInsertReport report;
  report.points_total = cloud.points_S.size();
  octomap::Pointcloud points;
  points.reserve(cloud.points_S.size());
  for (const Vec3f& p_S : cloud.points_S) {
    if (!p_S.allFinite() || p_S.squaredNorm() <= 0.0f) {
      ++report.skipped_invalid;
      continue;
    }
    const Vec3f p_W = T_W_S * p_S;
    points.push_back(p_W.x(), p_W.y(), p_W.z());
  }
  report.points_inserted = points.size();
  const Vec3f o = T_W_S.translation();
  tree_->insertPointCloud(points, octomap::point3d(o.x(), o.y(), o.z()), config_.max_range_m, false,
                          config_.discretize);
  report.insert_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

size_t OccupancyMap::memory_bytes() const { return tree_->memoryUsage(); }
size_t OccupancyMap::num_leaves() const { return tree_->getNumLeafNodes(); }

}  // namespace clearance
