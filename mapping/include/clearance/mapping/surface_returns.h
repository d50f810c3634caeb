#pragma once

#include <array>
#include <cstddef>

#include "clearance/mapping/layer.h"
#include "clearance/mapping/sensor.h"

namespace clearance {

/// Measured surface points, kept per voxel, for EsdfConfig::return_sites. Of the returns that
/// fell in a voxel it keeps, for each of the 8 diagonal directions (±1, ±1, ±1), the one farthest
/// along it: where a convex corner or edge of an object lies inside the voxel those are the corner
/// and points on the edge — what the grid's zero crossings, on the voxels' axis edges, miss — and
/// on a flat face any of them is on the face. So a voxel holds 8 points (some may repeat) however
/// many returns it saw; ~130 bytes per surface voxel. A return is a point measured on a surface,
/// so the distance from anywhere to it bounds the distance to the surface from above: a field that
/// takes it where it is nearer than its own is never pulled under the truth by it (noise aside).
/// Owned by the writer thread.
class SurfaceReturns {
 public:
  static constexpr int kKept = 8;
  using Points = std::array<Vec3f, kKept>;

  explicit SurfaceReturns(float voxel_size_m);

  float voxel_size_m() const { return voxel_size_m_; }
  /// Keeps p_W in its voxel where it is farther along one of the diagonals than what is kept.
  void Add(const Vec3f& p_W);
  /// Adds the returns of a depth image taken from T_W_S whose depth is finite and within
  /// [min_range_m, max_range_m] — the ones a TSDF integrator fuses; returns how many.
  size_t AddDepth(const DepthImage& depth, const PinholeCamera& camera, const Transform& T_W_S, float min_range_m,
                  float max_range_m);
  /// The same for points measured from T_W_S (range: distance from the sensor origin); points
  /// whose confidence is 0 are no returns.
  size_t AddPoints(const PointCloud& cloud, const Transform& T_W_S, float min_range_m, float max_range_m);

  /// Whether the TSDF still sees a surface at g: its 3×3×3 neighbourhood holds observed voxels on
  /// both sides (a zero crossing within a voxel of g). Where it does not, g's returns are stale:
  /// the surface moved, was cleared, decayed or its block was removed.
  static bool SurfaceNear(const TsdfLayer& tsdf, const GlobalVoxelIndex& g, float min_weight);
  /// Forgets every voxel where SurfaceNear fails; returns how many.
  size_t Prune(const TsdfLayer& tsdf, float min_weight);
  void Clear() { voxels_.clear(); }

  size_t num_voxels() const { return voxels_.size(); }
  /// Memory held, bytes (the table's slots).
  size_t bytes() const { return voxels_.capacity() * (sizeof(GlobalVoxelIndex) + sizeof(Points) + 1); }
  /// Calls f(const GlobalVoxelIndex&, const Points&) for every voxel, in unspecified order.
  template <typename F>
  void ForEachVoxel(F&& f) const {
    for (const auto& [g, points] : voxels_) f(g, points);
  }

 private:
  float voxel_size_m_;
  float inv_voxel_size_;
  absl::flat_hash_map<GlobalVoxelIndex, Points, IndexHash> voxels_;
};

}  // namespace clearance
