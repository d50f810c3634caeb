#pragma once

#include <memory>

#include "clearance/mapping/scene.h"
#include "clearance/mapping/sensor.h"
#include "clearance/mapping/status.h"

namespace octomap {
class OcTree;
}

namespace clearance::occupancy {

/// Parameters of the occupancy baseline; defaults are OctoMap's own.
struct OccupancyConfig {
  float resolution_m{0.05f};          // leaf size; > 0 (use the TSDF voxel size for a fair comparison)
  float max_range_m{5.0f};            // rays are cut here (OctoMap's maxrange); > 0
  float prob_hit{0.7f};               // sensor model: P(occupied | hit); in (0.5, 1)
  float prob_miss{0.4f};              // sensor model: P(occupied | pass-through); in (0, 0.5)
  bool discretize{false};             // OctoMap's discretised insertion (faster, approximate)
  bool clear_invalid_returns{false};  // depth pixels without a return clear free space ...
  float clearing_distance_m{2.0f};    // ... up to this distance from the sensor; > 0

  Status Validate() const;
};

/// What one insertion did.
struct OccupancyInsertReport {
  size_t points_total{0};     // points in the scan
  size_t points_inserted{0};  // finite points handed to OctoMap
  size_t skipped_invalid{0};  // NaN, Inf, zero or negative depth
  double insert_ms{0.0};      // wall time of the call
};

/// An OctoMap octree fed scans with their sensor origins (insertPointCloud): the occupancy
/// map that users compare the ESDF against. Owned by the writer thread.
class OccupancyMap {
 public:
  static Expected<std::unique_ptr<OccupancyMap>> Create(const OccupancyConfig& config);
  ~OccupancyMap();

  /// Inserts a depth image (back-projected) taken from T_W_S. Errors: camera, image, pose.
  Expected<OccupancyInsertReport> InsertDepth(const DepthImage& depth, const PinholeCamera& camera,
                                              const Transform& T_W_S);
  /// Inserts points measured in the sensor frame from T_W_S.
  Expected<OccupancyInsertReport> InsertPoints(const PointCloud& cloud, const Transform& T_W_S);

  /// Marks every leaf the solid may touch (centre within half a leaf diagonal of it) occupied at
  /// the clamping maximum: a known obstacle in the occupancy map. Returns the leaves marked.
  /// Errors: planes (unbounded), invalid primitives, solids outside the octree's range.
  Expected<size_t> InsertSolid(const Primitive& solid);

  /// Bytes the octree uses (OctoMap's memoryUsage()).
  size_t memory_bytes() const;
  size_t num_leaves() const;
  const octomap::OcTree& tree() const { return *tree_; }
  /// The tree, shared (for checkers). Do not insert while a checker reads it.
  std::shared_ptr<const octomap::OcTree> shared_tree() const { return tree_; }
  const OccupancyConfig& config() const { return config_; }

 private:
  explicit OccupancyMap(const OccupancyConfig& config);
  OccupancyConfig config_;
  std::shared_ptr<octomap::OcTree> tree_;
};

}  // namespace clearance::occupancy
