// Marching cubes whose case table is derived at start-up rather than typed in: for each of the
// 256 corner sign patterns, the iso-contour on each cube face is a set of segments between the
// crossed edges (on an ambiguous face the two inside corners are kept apart, a choice that depends
// on the face alone, so neighbouring cubes agree and the surface is closed); the segments chain
// into loops, and each loop is fanned into triangles. Triangles are oriented at run time so that
// their normal follows the TSDF gradient (outward, toward free space).

#include "clearance/mapping/mesher.h"

#include <array>
#include <atomic>
#include <cmath>
#include <string>

#include "clearance/mapping/parallel.h"

namespace clearance {
namespace {

// Corner i of a cube is at offset (i & 1, (i >> 1) & 1, (i >> 2) & 1).
struct Edge {
  int c0, c1, axis;  // c0 is the lower corner
};

struct CaseTable {
  std::array<Edge, 12> edges;
  // For each case, triangles as triples of edge ids (at most 5 triangles, 15 entries), −1 ends.
  std::array<std::array<int8_t, 16>, 256> triangles;

  CaseTable() {
    int n = 0;
    for (int axis = 0; axis < 3; ++axis) {
      for (int c = 0; c < 8; ++c) {
        if (c & (1 << axis)) continue;
        edges[n++] = {c, c | (1 << axis), axis};
      }
    }
    auto edge_of = [&](int a, int b) {
      if (a > b) std::swap(a, b);
      for (int e = 0; e < 12; ++e) {
        if (edges[e].c0 == a && edges[e].c1 == b) return e;
      }
      return -1;
    };
    // The six faces, corners in cyclic order.
    const int faces[6][4] = {{0, 2, 6, 4}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 5, 7, 6}};
    for (int cube = 0; cube < 256; ++cube) {
      auto inside = [&](int c) { return (cube >> c) & 1; };
      std::vector<std::pair<int, int>> segments;
      for (const auto& f : faces) {
        int crossed[4];
        for (int k = 0; k < 4; ++k)
          crossed[k] = inside(f[k]) != inside(f[(k + 1) % 4]) ? edge_of(f[k], f[(k + 1) % 4]) : -1;
        const int count = (crossed[0] >= 0) + (crossed[1] >= 0) + (crossed[2] >= 0) + (crossed[3] >= 0);
        if (count == 2) {
          int a = -1, b = -1;
          for (int k = 0; k < 4; ++k) {
            if (crossed[k] < 0) continue;
            (a < 0 ? a : b) = crossed[k];
          }
          segments.push_back({a, b});
        } else if (count == 4) {
          // Cut off each inside corner k: it lies between edges k−1 and k.
          for (int k = 0; k < 4; ++k) {
            if (inside(f[k])) segments.push_back({crossed[(k + 3) % 4], crossed[k]});
          }
        }
      }
      std::vector<int8_t> tris;
      std::vector<bool> used(segments.size(), false);
      for (size_t s = 0; s < segments.size(); ++s) {
        if (used[s]) continue;
        used[s] = true;
        std::vector<int> loop = {segments[s].first};
        int next = segments[s].second;
        while (next != loop.front()) {
          loop.push_back(next);
          for (size_t t = 0; t < segments.size(); ++t) {
            if (used[t]) continue;
            if (segments[t].first == next || segments[t].second == next) {
              used[t] = true;
              next = segments[t].first == next ? segments[t].second : segments[t].first;
              break;
            }
          }
        }
        for (size_t k = 1; k + 1 < loop.size(); ++k) {
          tris.push_back(static_cast<int8_t>(loop[0]));
          tris.push_back(static_cast<int8_t>(loop[k]));
          tris.push_back(static_cast<int8_t>(loop[k + 1]));
        }
      }
      CLEARANCE_CHECK(tris.size() <= 15);
      triangles[cube].fill(-1);
      for (size_t k = 0; k < tris.size() && k < 15; ++k) triangles[cube][k] = tris[k];
    }
  }
};

const CaseTable& Table() {
  static const CaseTable table;
  return table;
}

// Reads voxels around one block: the block itself directly, its neighbours through the layer.
class VoxelReader {
 public:
  VoxelReader(const TsdfLayer& layer, const BlockIndex& index)
      : layer_(layer), index_(index), block_(layer.GetBlock(index)) {}

  const TsdfVoxel* At(const GlobalVoxelIndex& g) const {
    if (BlockFromGlobalVoxel(g) == index_) return &block_->at(VoxelFromGlobalVoxel(g));
    return layer_.GetVoxel(g);
  }

 private:
  const TsdfLayer& layer_;
  BlockIndex index_;
  const TsdfBlock* block_;
};

}  // namespace

Status MesherConfig::Validate() const {
  if (!(min_weight > 0)) return InvalidArgument("mesher min_weight must be > 0, got " + std::to_string(min_weight));
  if (threads < 1) return InvalidArgument("mesher threads must be >= 1, got " + std::to_string(threads));
  return Status::Ok();
}

TsdfMesher::TsdfMesher(const MesherConfig& config) : config_(config) {}

TsdfMesher::BlockMesh TsdfMesher::MeshBlock(const TsdfLayer& layer, const BlockIndex& index) const {
  const CaseTable& table = Table();
  const VoxelReader reader(layer, index);
  const float voxel = layer.voxel_size_m();
  const float min_weight = config_.min_weight;
  BlockMesh mesh;
  absl::flat_hash_map<EdgeKey, int32_t> local;

  // Central-difference TSDF gradient at a voxel (one-sided where a neighbour is unobserved).
  auto gradient = [&](const GlobalVoxelIndex& g) {
    Vec3f grad = Vec3f::Zero();
    const TsdfVoxel* c = reader.At(g);
    for (int a = 0; a < 3; ++a) {
      GlobalVoxelIndex lo = g, hi = g;
      (a == 0 ? lo.x : a == 1 ? lo.y : lo.z) -= 1;
      (a == 0 ? hi.x : a == 1 ? hi.y : hi.z) += 1;
      const TsdfVoxel* l = reader.At(lo);
      const TsdfVoxel* h = reader.At(hi);
      const bool lo_ok = l != nullptr && l->weight >= min_weight;
      const bool hi_ok = h != nullptr && h->weight >= min_weight;
      if (lo_ok && hi_ok) {
        grad[a] = (h->distance_m - l->distance_m) * 0.5f;
      } else if (hi_ok) {
        grad[a] = h->distance_m - c->distance_m;
      } else if (lo_ok) {
        grad[a] = c->distance_m - l->distance_m;
      }
    }
    return grad;
  };

  const GlobalVoxelIndex base = GlobalVoxelFromBlockAndVoxel(index, {0, 0, 0});
  for (int z = 0; z < kVoxelsPerSide; ++z) {
    for (int y = 0; y < kVoxelsPerSide; ++y) {
      for (int x = 0; x < kVoxelsPerSide; ++x) {
        const GlobalVoxelIndex g0{base.x + x, base.y + y, base.z + z};
        float sdf[8];
        int cube = 0;
        bool observed = true;
        for (int c = 0; c < 8 && observed; ++c) {
          const TsdfVoxel* v = reader.At({g0.x + (c & 1), g0.y + ((c >> 1) & 1), g0.z + ((c >> 2) & 1)});
          if (v == nullptr || v->weight < min_weight) {
            observed = false;
            break;
          }
          sdf[c] = v->distance_m;
          if (sdf[c] < 0.0f) cube |= 1 << c;
        }
        if (!observed || cube == 0 || cube == 255) continue;
        const auto& tris = table.triangles[cube];
        int32_t ids[12];
        for (int e = 0; e < 12; ++e) ids[e] = -1;
        for (int k = 0; k < 15 && tris[k] >= 0; k += 3) {
          int32_t tri[3];
          Vec3f normal_sum = Vec3f::Zero();
          for (int j = 0; j < 3; ++j) {
            const int e = tris[k + j];
            if (ids[e] < 0) {
              const Edge& edge = table.edges[e];
              const GlobalVoxelIndex a{g0.x + (edge.c0 & 1), g0.y + ((edge.c0 >> 1) & 1), g0.z + ((edge.c0 >> 2) & 1)};
              const EdgeKey key{a, edge.axis};
              auto [it, inserted] = local.try_emplace(key, static_cast<int32_t>(mesh.keys.size()));
              if (inserted) {
                const float t = sdf[edge.c0] / (sdf[edge.c0] - sdf[edge.c1]);
                GlobalVoxelIndex b = a;
                (edge.axis == 0 ? b.x : edge.axis == 1 ? b.y : b.z) += 1;
                Vec3f p = VoxelCenter(a, voxel);
                p[edge.axis] += t * voxel;
                Vec3f n = gradient(a) * (1.0f - t) + gradient(b) * t;
                const float len = n.norm();
                mesh.keys.push_back(key);
                mesh.positions.push_back(p);
                mesh.normals.push_back(len > 0 ? Vec3f(n / len) : Vec3f::UnitZ());
              }
              ids[e] = it->second;
            }
            tri[j] = ids[e];
            normal_sum += mesh.normals[ids[e]];
          }
          const Vec3f& p0 = mesh.positions[tri[0]];
          const Vec3f face = (mesh.positions[tri[1]] - p0).cross(mesh.positions[tri[2]] - p0);
          if (face.dot(normal_sum) < 0.0f) std::swap(tri[1], tri[2]);
          mesh.triangles.emplace_back(tri[0], tri[1], tri[2]);
        }
      }
    }
  }
  return mesh;
}

void TsdfMesher::Update(const TsdfLayer& layer, const BlockSet& touched, const BlockSet& removed) {
  BlockSet dirty;
  // A cube with its lower corner in block B reads B + {0, 1}³, so a change to block T dirties
  // T − {0, 1}³.
  auto add = [&](const BlockIndex& t) {
    for (int c = 0; c < 8; ++c) dirty.insert({t.x - (c & 1), t.y - ((c >> 1) & 1), t.z - ((c >> 2) & 1)});
  };
  for (const BlockIndex& t : touched) add(t);
  for (const BlockIndex& r : removed) {
    meshes_.erase(r);
    add(r);
  }
  std::vector<BlockIndex> work;
  for (const BlockIndex& b : dirty) {
    if (layer.GetBlock(b) == nullptr) {
      meshes_.erase(b);
    } else {
      work.push_back(b);
    }
  }
  std::vector<BlockMesh> results(work.size());
  ParallelFor(work.size(), config_.threads, [&](size_t begin, size_t end, int) {
    for (size_t i = begin; i < end; ++i) results[i] = MeshBlock(layer, work[i]);
  });
  for (size_t i = 0; i < work.size(); ++i) {
    if (results[i].triangles.empty()) {
      meshes_.erase(work[i]);
    } else {
      meshes_[work[i]] = std::move(results[i]);
    }
  }
}

Status TsdfMesher::Rebuild(const TsdfLayer& layer, const Deadline& deadline) {
  meshes_.clear();
  const std::vector<BlockIndex> work = layer.BlockIndices();
  std::vector<BlockMesh> results(work.size());
  std::atomic<bool> stopped{false};
  ParallelFor(work.size(), config_.threads, [&](size_t begin, size_t end, int) {
    for (size_t i = begin; i < end && !stopped.load(std::memory_order_relaxed); ++i) {
      if (i % 16 == 0 && deadline.Expired()) stopped = true;
      results[i] = MeshBlock(layer, work[i]);
    }
  });
  if (stopped) return deadline.Check("meshing");
  for (size_t i = 0; i < work.size(); ++i) {
    if (!results[i].triangles.empty()) meshes_[work[i]] = std::move(results[i]);
  }
  return Status::Ok();
}

TriangleMesh TsdfMesher::Extract() const {
  TriangleMesh out;
  absl::flat_hash_map<EdgeKey, int32_t> global;
  for (const auto& [index, mesh] : meshes_) {
    std::vector<int32_t> remap(mesh.keys.size());
    for (size_t i = 0; i < mesh.keys.size(); ++i) {
      auto [it, inserted] = global.try_emplace(mesh.keys[i], static_cast<int32_t>(out.vertices.size()));
      if (inserted) {
        out.vertices.push_back(mesh.positions[i]);
        out.normals.push_back(mesh.normals[i]);
      }
      remap[i] = it->second;
    }
    for (const Eigen::Vector3i& t : mesh.triangles) out.triangles.emplace_back(remap[t[0]], remap[t[1]], remap[t[2]]);
  }
  return out;
}

}  // namespace clearance
