#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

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
  SurfaceReturns(const SurfaceReturns&) = delete;  // Add's cached pointer is into its own table
  SurfaceReturns& operator=(const SurfaceReturns&) = delete;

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
  /// The same, only for the voxels where SurfaceNear can have changed after the TSDF blocks
  /// `blocks` changed (those in the blocks and their one-voxel shell): its cost follows the change,
  /// not the map. Returns how many it forgot.
  size_t PruneNear(const TsdfLayer& tsdf, const BlockSet& blocks, float min_weight);
  void Clear();

  /// The blocks holding a voxel whose points changed since the last call (a voxel added, or a
  /// point replaced), and forgets them: an incremental ESDF re-offers their returns.
  BlockSet TakeChanged();

  size_t num_voxels() const { return voxels_.size(); }
  /// Memory held, bytes (the table's slots).
  size_t bytes() const {
    return voxels_.capacity() * (sizeof(GlobalVoxelIndex) * 2 + sizeof(Points) + 1) +
           blocks_.capacity() * (sizeof(BlockIndex) + sizeof(std::vector<GlobalVoxelIndex>) + 1);
  }
  /// Calls f(const GlobalVoxelIndex&, const Points&) for every voxel, in unspecified order.
  template <typename F>
  void ForEachVoxel(F&& f) const {
    for (const auto& [g, points] : voxels_) f(g, points);
  }
  /// The same for the voxels of block b only.
  template <typename F>
  void ForEachVoxelInBlock(const BlockIndex& b, F&& f) const {
    auto it = blocks_.find(b);
    if (it == blocks_.end()) return;
    for (const GlobalVoxelIndex& g : it->second) f(g, voxels_.find(g)->second);
  }
  bool HasBlock(const BlockIndex& b) const { return blocks_.contains(b); }

 private:
  float voxel_size_m_;
  float inv_voxel_size_;
  // Erases voxel g of the list of its block b (dropping an empty list).
  void EraseFromBlock(const BlockIndex& b, const GlobalVoxelIndex& g);

  absl::flat_hash_map<GlobalVoxelIndex, Points, IndexHash> voxels_;
  absl::flat_hash_map<BlockIndex, std::vector<GlobalVoxelIndex>, IndexHash> blocks_;  // voxels_ by block
  BlockSet changed_;                                                                   // since TakeChanged
  BlockIndex last_changed_{INT32_MIN, INT32_MIN, INT32_MIN};                           // its last insert
  GlobalVoxelIndex last_voxel_{INT32_MIN, INT32_MIN, INT32_MIN};  // the voxel Add saw last ...
  Points* last_points_{nullptr};                                  // ... and its points (null: none)
};

}  // namespace clearance
