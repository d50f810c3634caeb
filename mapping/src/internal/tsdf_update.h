#pragma once

#include <algorithm>
#include <cmath>

#include "clearance/mapping/tsdf_integrator.h"
#include "clearance/mapping/voxel.h"

namespace clearance::internal {

/// The per-measurement weight terms shared by every integrator, resolved once per scan so the
/// inner loops only multiply.
struct WeightModel {
  WeightFunction function{WeightFunction::kInverseSquare};
  float area_scale{1.0f};  // fx·fy·v² for kProjectedArea (pixels one voxel face covers at 1 m)
  bool dropoff{true};
  float epsilon_m{0.05f};
  float truncation_m{0.15f};
  float inv_dropoff_span{1.0f};  // 1 / (τ − ε)

  static WeightModel From(const TsdfConfig& c, float voxel_size_m, float fx, float fy) {
    WeightModel m;
    m.function = c.weight_function;
    m.area_scale = fx * fy * voxel_size_m * voxel_size_m;
    m.dropoff = c.weight_dropoff;
    m.epsilon_m = c.dropoff_epsilon_m;
    m.truncation_m = c.truncation_m;
    m.inv_dropoff_span = 1.0f / (c.truncation_m - c.dropoff_epsilon_m);
    return m;
  }

  /// Weight of a measurement whose point lies at depth z > 0 from the sensor.
  float OfDepth(float z) const {
    switch (function) {
      case WeightFunction::kConstant:
        return 1.0f;
      case WeightFunction::kInverseSquare:
        return 1.0f / (z * z);
      case WeightFunction::kProjectedArea:
        return std::min(area_scale / (z * z), 1e4f);
    }
    return 1.0f;
  }

  /// Applies the linear drop-off behind the surface: full weight down to −ε, zero at −τ.
  float WithDropoff(float w, float sdf) const {
    if (dropoff && sdf < -epsilon_m) w *= std::max(0.0f, (truncation_m + sdf) * inv_dropoff_span);
    return w;
  }
};

/// The weighted running average D ← (W·D + w·d)/(W + w), W ← min(W + w, W_max).
inline void FuseVoxel(TsdfVoxel* voxel, float sdf, float w, float truncation_m, float max_weight) {
  const float total = voxel->weight + w;
  float d = (voxel->weight * voxel->distance_m + w * sdf) / total;
  d = std::clamp(d, -truncation_m, truncation_m);
  voxel->distance_m = d;
  voxel->weight = std::min(total, max_weight);
}

/// Visits, in order, every cell of a grid of cell size 1/inv_cell crossed by the segment
/// start→end (Amanatides & Woo 1987). visit(GlobalVoxelIndex) returns false to stop early.
template <typename F>
void CastRay(const Vec3f& start, const Vec3f& end, float inv_cell, F&& visit) {
  const Vec3f s = start * inv_cell;
  const Vec3f e = end * inv_cell;
  int cur[3] = {static_cast<int>(std::floor(s.x())), static_cast<int>(std::floor(s.y())),
                static_cast<int>(std::floor(s.z()))};
  const int last[3] = {static_cast<int>(std::floor(e.x())), static_cast<int>(std::floor(e.y())),
                       static_cast<int>(std::floor(e.z()))};
  const Vec3f dir = e - s;
  int step[3];
  float t_max[3];
  float t_delta[3];
  for (int a = 0; a < 3; ++a) {
    if (dir[a] > 0.0f) {
      step[a] = 1;
      t_delta[a] = 1.0f / dir[a];
      t_max[a] = (static_cast<float>(cur[a]) + 1.0f - s[a]) * t_delta[a];
    } else if (dir[a] < 0.0f) {
      step[a] = -1;
      t_delta[a] = -1.0f / dir[a];
      t_max[a] = (s[a] - static_cast<float>(cur[a])) * t_delta[a];
    } else {
      step[a] = 0;
      t_delta[a] = 0.0f;
      t_max[a] = 2.0f;  // never the smallest: this axis does not move
    }
  }
  // The walk ends on the cell of `end`; the step count bounds it against rounding.
  int remaining = std::abs(last[0] - cur[0]) + std::abs(last[1] - cur[1]) + std::abs(last[2] - cur[2]);
  while (true) {
    if (!visit(GlobalVoxelIndex{cur[0], cur[1], cur[2]})) return;
    if (remaining-- <= 0) return;
    int a = t_max[0] < t_max[1] ? (t_max[0] < t_max[2] ? 0 : 2) : (t_max[1] < t_max[2] ? 1 : 2);
    // Rounding can pick an axis that already reached its last cell; take another one then.
    if (step[a] == 0 || cur[a] == last[a]) {
      for (int b = 0; b < 3; ++b) {
        if (cur[b] != last[b]) {
          a = b;
          break;
        }
      }
    }
    cur[a] += step[a];
    t_max[a] += t_delta[a];
  }
}

}  // namespace clearance::internal
