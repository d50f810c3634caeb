#include "clearance/mapping/triangle_mesh.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace clearance {
namespace {

constexpr int kLeafSize = 4;

// Slab test of a ray against a box; the entry t, or +inf when missed within [t_min, t_max].
float RayBox(const Eigen::AlignedBox3f& box, const Vec3f& o, const Vec3f& inv_d, float t_min, float t_max) {
  for (int a = 0; a < 3; ++a) {
    float t0 = (box.min()[a] - o[a]) * inv_d[a];
    float t1 = (box.max()[a] - o[a]) * inv_d[a];
    if (t0 > t1) std::swap(t0, t1);
    t_min = std::max(t_min, t0);
    t_max = std::min(t_max, t1);
    if (t_min > t_max) return std::numeric_limits<float>::infinity();
  }
  return t_min;
}

}  // namespace

Vec3f ClosestPointOnTriangle(const Vec3f& p, const Vec3f& a, const Vec3f& b, const Vec3f& c) {
  const Vec3f ab = b - a, ac = c - a, ap = p - a;
  const float d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3f bp = p - b;
  const float d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const Vec3f cp = p - c;
  const float d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const float denom = 1.0f / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

MeshBvh::MeshBvh(const TriangleMesh& mesh) {
  tris_.reserve(mesh.triangles.size());
  std::vector<Vec3f> centroids;
  centroids.reserve(mesh.triangles.size());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    tris_.push_back({mesh.vertices[t[0]], mesh.vertices[t[1]], mesh.vertices[t[2]]});
    centroids.push_back((tris_.back().a + tris_.back().b + tris_.back().c) / 3.0f);
  }
  nodes_.reserve(2 * tris_.size() / kLeafSize + 2);
  if (!tris_.empty()) Build(0, static_cast<int32_t>(tris_.size()), &centroids);
}

int32_t MeshBvh::Build(int32_t first, int32_t count, std::vector<Vec3f>* centroids) {
  const int32_t index = static_cast<int32_t>(nodes_.size());
  nodes_.emplace_back();
  Eigen::AlignedBox3f box, centroid_box;
  for (int32_t i = first; i < first + count; ++i) {
    box.extend(tris_[i].a).extend(tris_[i].b).extend(tris_[i].c);
    centroid_box.extend((*centroids)[i]);
  }
  nodes_[index].box = box;
  if (count <= kLeafSize) {
    nodes_[index].first = first;
    nodes_[index].count = count;
    return index;
  }
  int axis;
  centroid_box.sizes().maxCoeff(&axis);
  // Sort the range by centroid along the axis (via an index permutation) and split at the median.
  std::vector<int32_t> order(count);
  std::iota(order.begin(), order.end(), first);
  const int32_t half = count / 2;
  std::nth_element(order.begin(), order.begin() + half, order.end(),
                   [&](int32_t l, int32_t r) { return (*centroids)[l][axis] < (*centroids)[r][axis]; });
  std::vector<Tri> tris(count);
  std::vector<Vec3f> cents(count);
  for (int32_t i = 0; i < count; ++i) {
    tris[i] = tris_[order[i]];
    cents[i] = (*centroids)[order[i]];
  }
  std::copy(tris.begin(), tris.end(), tris_.begin() + first);
  std::copy(cents.begin(), cents.end(), centroids->begin() + first);
  const int32_t left = Build(first, half, centroids);
  const int32_t right = Build(first + half, count - half, centroids);
  nodes_[index].left = left;
  nodes_[index].right = right;
  return index;
}

float MeshBvh::CastRay(const Vec3f& o, const Vec3f& d, float t_min, float t_max) const {
  if (nodes_.empty()) return -1.0f;
  const Vec3f inv_d(1.0f / d.x(), 1.0f / d.y(), 1.0f / d.z());
  float best = t_max;
  bool hit = false;
  int32_t stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if (RayBox(node.box, o, inv_d, t_min, best) > best) continue;
    if (node.left < 0) {
      for (int32_t i = node.first; i < node.first + node.count; ++i) {
        const Tri& t = tris_[i];
        const Vec3f e1 = t.b - t.a, e2 = t.c - t.a;
        const Vec3f pv = d.cross(e2);
        const float det = e1.dot(pv);
        if (std::abs(det) < 1e-12f) continue;
        const float inv_det = 1.0f / det;
        const Vec3f tv = o - t.a;
        const float u = tv.dot(pv) * inv_det;
        if (u < 0.0f || u > 1.0f) continue;
        const Vec3f qv = tv.cross(e1);
        const float v = d.dot(qv) * inv_det;
        if (v < 0.0f || u + v > 1.0f) continue;
        const float tt = e2.dot(qv) * inv_det;
        if (tt >= t_min && tt <= best) {
          best = tt;
          hit = true;
        }
      }
      continue;
    }
    // Visit the nearer child first so that `best` shrinks early.
    const float tl = RayBox(nodes_[node.left].box, o, inv_d, t_min, best);
    const float tr = RayBox(nodes_[node.right].box, o, inv_d, t_min, best);
    if (tl < tr) {
      if (tr <= best) stack[top++] = node.right;
      if (tl <= best) stack[top++] = node.left;
    } else {
      if (tl <= best) stack[top++] = node.left;
      if (tr <= best) stack[top++] = node.right;
    }
  }
  return hit ? best : -1.0f;
}

float MeshBvh::Distance(const Vec3f& p, float max_distance_m) const {
  if (nodes_.empty()) return max_distance_m;
  float best_sq = max_distance_m * max_distance_m;
  int32_t stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if (node.box.squaredExteriorDistance(p) > best_sq) continue;
    if (node.left < 0) {
      for (int32_t i = node.first; i < node.first + node.count; ++i) {
        const Tri& t = tris_[i];
        best_sq = std::min(best_sq, (ClosestPointOnTriangle(p, t.a, t.b, t.c) - p).squaredNorm());
      }
      continue;
    }
    const float dl = nodes_[node.left].box.squaredExteriorDistance(p);
    const float dr = nodes_[node.right].box.squaredExteriorDistance(p);
    if (dl < dr) {
      stack[top++] = node.right;
      stack[top++] = node.left;
    } else {
      stack[top++] = node.left;
      stack[top++] = node.right;
    }
  }
  return std::sqrt(best_sq);
}

}  // namespace clearance
