#pragma once

#include <cstdint>
#include <vector>

#include "clearance/mapping/deadline.h"
#include "clearance/mapping/layer.h"
#include "clearance/mapping/status.h"
#include "clearance/mapping/triangle_mesh.h"

namespace clearance {

/// Parameters of surface extraction.
struct MesherConfig {
  float min_weight{1e-4f};  // a cube is meshed only when all 8 corner voxels weigh at least this; > 0
  int threads{1};           // blocks meshed in parallel; >= 1

  Status Validate() const;
};

/// Marching cubes over a TSDF layer, kept per block and updated incrementally from the blocks an
/// integration touched. A vertex sits on a voxel edge and is identified by that edge, so the
/// blocks on both sides of a seam produce the same vertex and `Extract` stores it once.
/// Owned by the writer thread.
class TsdfMesher {
 public:
  explicit TsdfMesher(const MesherConfig& config = {});

  /// Re-meshes every block whose cubes read a touched block, and drops removed blocks' meshes.
  void Update(const TsdfLayer& layer, const BlockSet& touched, const BlockSet& removed = {});
  /// Re-meshes the whole layer from scratch; stops with the deadline's status (no mesh kept) when
  /// it passes first, looking every 16 blocks.
  Status Rebuild(const TsdfLayer& layer, const Deadline& deadline = Deadline::Never());
  /// The whole mesh: seam vertices shared, per-vertex normals (unit TSDF gradient).
  TriangleMesh Extract() const;

  size_t num_mesh_blocks() const { return meshes_.size(); }
  void Clear() { meshes_.clear(); }

 private:
  struct EdgeKey {
    GlobalVoxelIndex start;  // the edge's lower corner voxel
    int32_t axis;            // 0, 1, 2 for x, y, z

    friend bool operator==(const EdgeKey&, const EdgeKey&) = default;
    template <typename H>
    friend H AbslHashValue(H h, const EdgeKey& k) {
      return H::combine(std::move(h), k.start.x, k.start.y, k.start.z, k.axis);
    }
  };
  struct BlockMesh {
    std::vector<EdgeKey> keys;               // one per local vertex
    std::vector<Vec3f> positions;            // metres
    std::vector<Vec3f> normals;              // unit
    std::vector<Eigen::Vector3i> triangles;  // local vertex indices
  };
  BlockMesh MeshBlock(const TsdfLayer& layer, const BlockIndex& index) const;

  MesherConfig config_;
  absl::flat_hash_map<BlockIndex, BlockMesh, IndexHash> meshes_;
};

}  // namespace clearance
