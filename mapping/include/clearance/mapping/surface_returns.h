#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "clearance/mapping/layer.h"
#include "clearance/mapping/region.h"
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
/// Returns stay until the sensor sees through them (SeeThrough), their TSDF block is removed or
/// their region cleared: a board thinner than a voxel, which leaves the TSDF no zero crossing,
/// keeps its returns. Owned by the writer thread.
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

  /// Stale returns: the sensor sees through them. For each voxel of `blocks` (those the scan's
  /// TSDF update touched), its points are projected into the image; a point whose pixel measured
  /// a depth more than margin_m beyond it was seen through, one within margin_m of it was seen. A
  /// voxel whose points were seen through and none seen counts a miss; one seen clears its misses;
  /// at max_misses it is forgotten (its surface moved, was removed, or was a flying pixel). The
  /// margin is the TSDF's truncation: what the TSDF itself carves free. Returns how many voxels it
  /// forgot.
  size_t SeeThrough(const DepthImage& depth, const PinholeCamera& camera, const Transform& T_W_S,
                    const BlockSet& blocks, float margin_m, int max_misses = 2);
  /// Forgets the voxels of `blocks` (TSDF blocks removed); returns how many.
  size_t ForgetBlocks(const BlockSet& blocks);
  /// Forgets the voxels whose centre lies in `region` (a region cleared); returns how many.
  size_t ForgetRegion(const Region& region);
  /// The distinct points of `kept` (the eight often repeat), in order, into out; returns how many.
  static int Distinct(const Points& kept, Vec3f* out) {
    int n = 0;
    for (const Vec3f& p : kept) {
      bool seen = false;
      for (int j = 0; j < n && !seen; ++j) seen = out[j] == p;
      if (!seen) out[n++] = p;
    }
    return n;
  }
  /// Of the points kept at a voxel, the one nearest c_W.
  static Vec3f NearestPoint(const Points& kept, const Vec3f& c_W) {
    Vec3f best = kept[0];
    for (const Vec3f& p : kept) {
      if ((p - c_W).squaredNorm() < (best - c_W).squaredNorm()) best = p;
    }
    return best;
  }
  /// The points kept at g, or null.
  const Points* Find(const GlobalVoxelIndex& g) const {
    auto it = voxels_.find(g);
    return it == voxels_.end() ? nullptr : &it->second.points;
  }
  void Clear();

  /// The blocks holding a voxel whose points changed since the last call (a voxel added, or a
  /// point replaced), and forgets them: an incremental ESDF re-offers their returns.
  BlockSet TakeChanged();

  size_t num_voxels() const { return voxels_.size(); }
  /// Memory held, bytes (the table's slots).
  size_t bytes() const {
    return voxels_.capacity() * (sizeof(GlobalVoxelIndex) * 2 + sizeof(Kept) + 1) +
           blocks_.capacity() * (sizeof(BlockIndex) + sizeof(std::vector<GlobalVoxelIndex>) + 1);
  }
  /// Calls f(const GlobalVoxelIndex&, const Points&) for every voxel, in unspecified order.
  template <typename F>
  void ForEachVoxel(F&& f) const {
    for (const auto& [g, kept] : voxels_) f(g, kept.points);
  }
  /// The same for the voxels of block b only.
  template <typename F>
  void ForEachVoxelInBlock(const BlockIndex& b, F&& f) const {
    auto it = blocks_.find(b);
    if (it == blocks_.end()) return;
    for (const GlobalVoxelIndex& g : it->second) f(g, voxels_.find(g)->second.points);
  }
  bool HasBlock(const BlockIndex& b) const { return blocks_.contains(b); }

 private:
  float voxel_size_m_;
  float inv_voxel_size_;
  struct Kept {
    Points points;
    int8_t misses{0};  // SeeThrough
  };
  // A point's projections on the eight diagonals (see Add), one vector.
  using Projections = float __attribute__((vector_size(32)));
  static_assert(kKept == 8, "one projection per diagonal, eight to a vector");
  static Projections AlongDiagonals(const Vec3f& p);
  // Keeps p where it reaches farther along a diagonal than the kept point (extent: how far they
  // reach); returns whether it was kept anywhere.
  static bool Keep(Points* kept, Projections* extent, const Vec3f& p);
  // Notes that block b's returns changed.
  void MarkChanged(const BlockIndex& b);
  // Erases voxel g of the list of its block b (dropping an empty list).
  void EraseFromBlock(const BlockIndex& b, const GlobalVoxelIndex& g);
  // Forgets voxel g (its block b), noting the change.
  void Forget(const BlockIndex& b, const GlobalVoxelIndex& g);

  absl::flat_hash_map<GlobalVoxelIndex, Kept, IndexHash> voxels_;
  absl::flat_hash_map<BlockIndex, std::vector<GlobalVoxelIndex>, IndexHash> blocks_;  // voxels_ by block
  BlockSet changed_;                                                                  // since TakeChanged
  BlockIndex last_changed_{INT32_MIN, INT32_MIN, INT32_MIN};                          // its last insert
  GlobalVoxelIndex last_voxel_{INT32_MIN, INT32_MIN, INT32_MIN};                      // the voxel Add saw last ...
  Points* last_points_{nullptr};                                                      // ... and its points (null: none)
  Projections last_extent_{};                                                         // ... and how far they reach
};

}  // namespace clearance
