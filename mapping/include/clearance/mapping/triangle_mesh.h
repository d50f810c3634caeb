#pragma once

#include <cstdint>
#include <vector>

#include "clearance/mapping/scene.h"
#include "clearance/mapping/types.h"

namespace clearance {

/// An indexed triangle mesh in the world frame.
struct TriangleMesh {
  std::vector<Vec3f> vertices;             // positions, metres
  std::vector<Vec3f> normals;              // empty, or one unit normal per vertex
  std::vector<Eigen::Vector3i> triangles;  // vertex indices, counter-clockwise seen from outside

  bool empty() const { return triangles.empty(); }
};

/// A bounding-volume hierarchy over a triangle mesh's triangles: ray casts (to render depth from
/// a mesh) and nearest-point queries (to measure distances to a ground-truth mesh).
/// Immutable after construction; const methods are thread-safe.
class MeshBvh final : public RayCastable {
 public:
  /// Builds the tree (median splits along the longest axis). The mesh is copied in.
  explicit MeshBvh(const TriangleMesh& mesh);

  /// First hit along origin + t·dir (dir unit) in [t_min, t_max], or −1 (Möller–Trumbore).
  float CastRay(const Vec3f& origin_W, const Vec3f& dir_W, float t_min, float t_max) const override;
  /// Unsigned distance from p_W to the nearest point of the mesh, searched within max_distance_m
  /// (returns max_distance_m when nothing is closer).
  float Distance(const Vec3f& p_W, float max_distance_m = 1e30f) const;

  size_t num_triangles() const { return tris_.size(); }

 private:
  struct Node {
    Eigen::AlignedBox3f box;
    int32_t left{-1};  // child index, or −1 for a leaf
    int32_t right{-1};
    int32_t first{0};  // leaf: first triangle in tris_
    int32_t count{0};  // leaf: number of triangles
  };
  struct Tri {
    Vec3f a, b, c;
  };
  int32_t Build(int32_t first, int32_t count, std::vector<Vec3f>* centroids);

  std::vector<Tri> tris_;
  std::vector<Node> nodes_;
};

/// Closest point to p on triangle (a, b, c) (Ericson, Real-Time Collision Detection §5.1.5).
Vec3f ClosestPointOnTriangle(const Vec3f& p, const Vec3f& a, const Vec3f& b, const Vec3f& c);

}  // namespace clearance
