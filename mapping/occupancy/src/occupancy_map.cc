#include "clearance/mapping/occupancy/occupancy_map.h"

#include <octomap/OcTree.h>

#include <chrono>
#include <cmath>

namespace clearance::occupancy {

Status OccupancyConfig::Validate() const {
  if (!(std::isfinite(resolution_m) && resolution_m > 0)) {
    return InvalidArgument("occupancy resolution_m must be finite and > 0, got " + std::to_string(resolution_m));
  }
  if (!(std::isfinite(max_range_m) && max_range_m > 0)) {
    return InvalidArgument("occupancy max_range_m must be finite and > 0, got " + std::to_string(max_range_m));
  }
  if (!(std::isfinite(clearing_distance_m) && clearing_distance_m > 0)) {
    return InvalidArgument("occupancy clearing_distance_m must be finite and > 0, got " +
                           std::to_string(clearing_distance_m));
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
  const size_t returns = cloud.points_S.size();
  CLEARANCE_ASSIGN_OR_RETURN(OccupancyInsertReport report, InsertPoints(cloud, T_W_S));
  if (config_.clear_invalid_returns) {
    // A pixel that saw nothing saw free space along its ray: a point just beyond the clearing
    // distance, inserted with that as the maximum range, is free space only.
    const auto t0 = std::chrono::steady_clock::now();
    const float reach = config_.clearing_distance_m + static_cast<float>(tree_->getResolution());
    octomap::Pointcloud misses;
    for (int v = 0; v < depth.height; ++v) {
      for (int u = 0; u < depth.width; ++u) {
        const float d = depth.depth_m[static_cast<size_t>(v) * depth.width + u];
        if (std::isfinite(d) && d > 0.0f) continue;
        const Vec3f ray((static_cast<float>(u) - camera.cx) / camera.fx,
                        (static_cast<float>(v) - camera.cy) / camera.fy, 1.0f);
        const Vec3f p_W = T_W_S * (ray.normalized() * reach);
        misses.push_back(p_W.x(), p_W.y(), p_W.z());
      }
    }
    const Vec3f o = T_W_S.translation();
    tree_->insertPointCloud(misses, octomap::point3d(o.x(), o.y(), o.z()), config_.clearing_distance_m, false,
                            config_.discretize);
    report.insert_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  }
  report.skipped_invalid += depth.depth_m.size() - returns;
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

Expected<size_t> OccupancyMap::InsertSolid(const Primitive& solid) {
  CLEARANCE_RETURN_IF_ERROR(solid.Validate());
  float reach = 0.0f;  // radius of a ball around the primitive's origin that holds it
  switch (solid.type) {
    case PrimitiveType::kBox:
      reach = solid.half_extents_m.norm();
      break;
    case PrimitiveType::kSphere:
      reach = solid.radius_m;
      break;
    case PrimitiveType::kCylinder:
      reach = std::hypot(solid.radius_m, solid.half_height_m);
      break;
    default:
      return InvalidArgument("only bounded solids (box, sphere, cylinder) can be voxelised");
  }
  const double res = tree_->getResolution();
  const float half_diagonal = static_cast<float>(0.5 * std::sqrt(3.0) * res);
  const Vec3f c = solid.T_W_P.translation();
  octomap::OcTreeKey lo, hi;
  if (!tree_->coordToKeyChecked(c.x() - reach, c.y() - reach, c.z() - reach, lo) ||
      !tree_->coordToKeyChecked(c.x() + reach, c.y() + reach, c.z() + reach, hi)) {
    return InvalidArgument("solid lies outside the octree's range");
  }
  size_t marked = 0;
  const float occupied = tree_->getClampingThresMaxLog();
  octomap::OcTreeKey k;
  for (k[2] = lo[2]; k[2] <= hi[2]; ++k[2]) {
    for (k[1] = lo[1]; k[1] <= hi[1]; ++k[1]) {
      for (k[0] = lo[0]; k[0] <= hi[0]; ++k[0]) {
        const octomap::point3d p = tree_->keyToCoord(k);
        // Conservative: every leaf cube the solid may touch.
        if (solid.SignedDistance(Vec3f(p.x(), p.y(), p.z())) > half_diagonal) continue;
        tree_->setNodeValue(k, occupied, true);
        ++marked;
      }
    }
  }
  tree_->updateInnerOccupancy();
  return marked;
}

size_t OccupancyMap::memory_bytes() const { return tree_->memoryUsage(); }
size_t OccupancyMap::num_leaves() const { return tree_->getNumLeafNodes(); }

}  // namespace clearance::occupancy
