#pragma once

// The trilinear blend both ESDF fields use, so that they answer alike by construction.

#include <cmath>

#include "clearance/mapping/distance_field.h"

namespace clearance::internal {

/// p_W in voxel units − ½, the frame of trilinear cells (voxel centres at integers): one rounding
/// per component, an explicit fma, so that every reader — vectorised or not, whatever the
/// compiler contracts — puts a point in the same cell.
inline Vec3f CellFrame(const Vec3f& p_W, float inv_voxel) {
  return {std::fma(p_W.x(), inv_voxel, -0.5f), std::fma(p_W.y(), inv_voxel, -0.5f),
          std::fma(p_W.z(), inv_voxel, -0.5f)};
}

/// Interpolates the 8 corner distances d (corner c at x = c & 1, y = (c >> 1) & 1, z = c >> 2) at
/// fractions t within the cell: along x, then y, then z; with kGradient, the unit gradient of the
/// trilinear field too (the partial derivatives fall out of the same terms). A NaN corner makes the
/// distance NaN.
template <bool kGradient>
DistanceSample TrilinearBlend(const float d[8], const Vec3f& t, float inv_voxel) {
  DistanceSample s;
  const float tx = t.x(), ty = t.y(), tz = t.z();
  const float sx = 1 - tx, sy = 1 - ty, sz = 1 - tz;
  const float d00 = d[0] * sx + d[1] * tx, d10 = d[2] * sx + d[3] * tx;
  const float d01 = d[4] * sx + d[5] * tx, d11 = d[6] * sx + d[7] * tx;
  const float d0 = d00 * sy + d10 * ty, d1 = d01 * sy + d11 * ty;
  s.distance_m = d0 * sz + d1 * tz;
  s.state = Observation::kObserved;
  if constexpr (!kGradient) return s;
  const float gx =
      ((d[1] - d[0]) * sy * sz + (d[3] - d[2]) * ty * sz + (d[5] - d[4]) * sy * tz + (d[7] - d[6]) * ty * tz);
  const float gy = (d10 - d00) * sz + (d11 - d01) * tz;
  const float gz = d1 - d0;
  const Vec3f grad = Vec3f(gx, gy, gz) * inv_voxel;
  const float len = grad.norm();
  s.gradient_W = len > 1e-6f ? Vec3f(grad / len) : Vec3f::Zero();
  return s;
}

}  // namespace clearance::internal
