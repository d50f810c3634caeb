#pragma once

#include <algorithm>
#include <array>
#include <cmath>

#include "clearance/mapping/esdf_integrator.h"

namespace clearance::internal {

/// Where a site's surface lies, relative to the site voxel's centre, in voxels.
struct Crossing {
  Vec3f offset_vox{Vec3f::Zero()};
};

/// The site rule, shared by every updater and the reference search so that they agree exactly:
/// voxel v is a site when it is observed and an observed 6-neighbour has the other sign. Along
/// each axis with such a neighbour, the surface crosses at the nearest zero of the linear
/// interpolation toward it. The site's point is the nearest of those crossings. With rule.edges
/// (EsdfConfig::edge_sites), a voxel with crossings along two or three axes whose faces go on
/// past it — the voxel behind it, away from each other crossing, crosses the same way — is at a
/// box's edge or corner, and its point takes every axis's crossing: the edge or corner where those
/// faces meet, not a face point up to a voxel short of it. (Where a face is oblique to the grid
/// the rows do not line up, and the point stays the nearest crossing: combined, it would stand
/// off the face.) With rule.frontier (EsdfConfig::frontier_sites), a voxel on the free side
/// (distance ≥ 0) with an unobserved 6-neighbour is a site too: unobserved space begins at the
/// face they share, half a voxel away — or nearer, where the voxel's own distance says a surface
/// is nearer — and that point, toward the neighbour, is the site's where it is nearer than every
/// crossing. voxel_m is the layer's voxel size.
/// neighbour(dx, dy, dz), each in {−1, 0, 1}, returns that neighbour or null (unobserved).
template <typename Neighbour>
bool NearestCrossing(const TsdfVoxel* v, float min_weight, float voxel_m, SiteRule rule, Neighbour&& neighbour,
                     Crossing* out) {
  if (v == nullptr || v->weight < min_weight) return false;
  const bool edges = rule.edges;
  const bool inside = v->distance_m < 0.0f;
  auto observed = [&](const TsdfVoxel* n) { return n != nullptr && n->weight >= min_weight; };
  auto at = [&](int axis, int dir, int axis2 = 0, int dir2 = 0) {
    int d[3] = {0, 0, 0};
    d[axis] += dir;
    d[axis2] += dir2;
    return neighbour(d[0], d[1], d[2]);
  };
  Vec3f offset = Vec3f::Zero();
  int dirs[3] = {0, 0, 0};
  int nearest_axis = -1, crossing_axes = 0;
  float nearest_t = 2.0f;
  int frontier_axis = -1, frontier_dir = 0;  // the first unobserved 6-neighbour of a free voxel
  for (int axis = 0; axis < 3; ++axis) {
    float best = 2.0f;
    for (int dir = -1; dir <= 1; dir += 2) {
      const TsdfVoxel* n = at(axis, dir);
      if (rule.frontier && !inside && frontier_axis < 0 && !observed(n)) {
        frontier_axis = axis;
        frontier_dir = dir;
      }
      if (!observed(n) || (n->distance_m < 0.0f) == inside) continue;
      const float t = v->distance_m / (v->distance_m - n->distance_m);
      if (t < best) {
        best = t;
        offset[axis] = static_cast<float>(dir) * t;
        dirs[axis] = dir;
      }
    }
    if (best < 2.0f) ++crossing_axes;
    if (best < nearest_t) {
      nearest_t = best;
      nearest_axis = axis;
    }
  }
  const float frontier_t = std::min(0.5f, v->distance_m / voxel_m);
  if (frontier_axis >= 0 && frontier_t < nearest_t) {
    out->offset_vox = Vec3f::Zero();
    out->offset_vox[frontier_axis] = frontier_t * static_cast<float>(frontier_dir);
    return true;
  }
  if (nearest_axis < 0) return false;
  bool corner = edges && crossing_axes >= 2;
  for (int a = 0; a < 3 && corner; ++a) {
    for (int b = 0; b < 3 && corner && dirs[a] != 0; ++b) {
      if (b == a || dirs[b] == 0) continue;
      // The voxel behind v along b, and its neighbour along a's crossing.
      const TsdfVoxel* u = at(b, -dirs[b]);
      const TsdfVoxel* w = at(b, -dirs[b], a, dirs[a]);
      corner = observed(u) && observed(w) && (u->distance_m < 0.0f) == inside && (w->distance_m < 0.0f) != inside;
    }
  }
  out->offset_vox = Vec3f::Zero();
  if (corner) {
    out->offset_vox = offset;
  } else {
    out->offset_vox[nearest_axis] = offset[nearest_axis];
  }
  return true;
}

/// Edge points and returns are offered to the voxels within this many voxels (per axis) of their
/// site voxel: their points lie up to √3 voxels from their site's centre, so they are often no
/// neighbour's nearest site by centre; farther out the mismatch costs little (δ²/2d).
inline constexpr int kOfferReach = 3;

// How far (voxels) a point anywhere in a voxel may lie from the centre of the voxel (dx, dy, dz)
// away, at least: the centres' distance less the half diagonal, 0 when negative. Offers skip a
// voxel that already holds less. A table over the reach, one square root each, computed once.
inline float OfferGapVoxels(int dx, int dy, int dz) {
  constexpr int kSide = 2 * kOfferReach + 1;
  static const std::array<float, kSide* kSide* kSide> table = [] {
    std::array<float, kSide * kSide * kSide> t{};
    for (int z = -kOfferReach; z <= kOfferReach; ++z) {
      for (int y = -kOfferReach; y <= kOfferReach; ++y) {
        for (int x = -kOfferReach; x <= kOfferReach; ++x) {
          t[(x + kOfferReach) + kSide * ((y + kOfferReach) + kSide * (z + kOfferReach))] =
              std::max(0.0f, std::sqrt(static_cast<float>(x * x + y * y + z * z)) - 0.8661f);
        }
      }
    }
    return t;
  }();
  return table[(dx + kOfferReach) + kSide * ((dy + kOfferReach) + kSide * (dz + kOfferReach))];
}

/// EsdfConfig::return_sites: whether observed voxel t, holding returns and no other site, lies
/// where the TSDF lost the surface — on the free side with no observed inside voxel among its 26
/// neighbours (a board thinner than a voxel). Where the TSDF has a crossing near, its sites and
/// the offers serve; a return site there would only move nearest sites by centre.
/// neighbour(dx, dy, dz) returns that TSDF voxel or null.
template <typename Neighbour>
bool LostSurface(const TsdfVoxel* t, float min_weight, Neighbour&& neighbour) {
  if (t == nullptr || t->weight < min_weight || t->distance_m < 0.0f) return false;
  for (int d = 0; d < 27; ++d) {
    if (d == 13) continue;
    const TsdfVoxel* n = neighbour(d % 3 - 1, (d / 3) % 3 - 1, d / 9 - 1);
    if (n != nullptr && n->weight >= min_weight && n->distance_m < 0.0f) return false;
  }
  return true;
}

/// INVALID_ARGUMENT unless the two layers have the same voxel size.
Status CheckSameVoxelSize(const TsdfLayer& tsdf, const EsdfLayer& esdf);
/// Removes the ESDF blocks whose TSDF block is gone, recording them in report->removed_blocks.
void RemoveOrphanBlocks(const TsdfLayer& tsdf, EsdfLayer* esdf, EsdfUpdateReport* report);

/// An updater that recomputes the whole field on every update (batch, quasi): Update and Rebuild
/// check the layers, drop orphaned ESDF blocks, time the call and leave the rest to Compute.
class FullRecomputeEsdfUpdater : public EsdfUpdater {
 public:
  Expected<EsdfUpdateReport> Update(const TsdfLayer& tsdf, const BlockSet&, const BlockSet&, EsdfLayer* esdf) final;
  Expected<EsdfUpdateReport> Rebuild(const TsdfLayer& tsdf, EsdfLayer* esdf) final;

 protected:
  explicit FullRecomputeEsdfUpdater(const EsdfConfig& config) : EsdfUpdater(config) {}
  /// Writes every ESDF block of `tsdf`'s blocks and fills the report's other fields.
  virtual Status Compute(const TsdfLayer& tsdf, EsdfLayer* esdf, EsdfUpdateReport* report) = 0;
};

/// The exact batch updater (esdf_batch.cc).
EsdfUpdater* MakeBatchEsdfUpdater(const EsdfConfig& config);
/// The exact incremental updater (esdf_incremental.cc).
EsdfUpdater* MakeIncrementalEsdfUpdater(const EsdfConfig& config);
/// The quasi-Euclidean updater, for comparison (esdf_quasi.cc).
EsdfUpdater* MakeQuasiEsdfUpdater(const EsdfConfig& config);

}  // namespace clearance::internal
