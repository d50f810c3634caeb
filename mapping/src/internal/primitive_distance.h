#pragma once

// The primitives' signed distances as plain float formulas, one definition for the one-point path
// (Primitive::SignedDistance) and the lane path (KnownObstacles::SignedDistancesAbove, which
// evaluates one obstacle for a group of points in a loop the compiler vectorises): a lane's answer
// is the one-point answer to the bit, so a threshold decides the same either way.

#include <algorithm>
#include <cmath>
#include <limits>

#include "clearance/mapping/scene.h"

namespace clearance::internal {

// p ↦ Rᵀ(p − t) for a rigid T_W_P = (R, t), from its coefficients (no Eigen expression, so every
// caller rounds in the same order).
struct PrimitiveFrame {
  float r00, r01, r02, r10, r11, r12, r20, r21, r22;  // R(i, j) = rij
  float tx, ty, tz;

  static PrimitiveFrame Of(const Transform& T_W_P) {
    const auto& R = T_W_P.linear();
    const auto& t = T_W_P.translation();
    return {R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2), t.x(), t.y(), t.z()};
  }
  void Apply(float x, float y, float z, float* px, float* py, float* pz) const {
    const float dx = x - tx, dy = y - ty, dz = z - tz;
    *px = r00 * dx + r10 * dy + r20 * dz;  // Rᵀ's rows are R's columns
    *py = r01 * dx + r11 * dy + r21 * dz;
    *pz = r02 * dx + r12 * dy + r22 * dz;
  }
};

// In the primitive frame (see Primitive): the box about the origin with half extents h.
inline float BoxDistance(float px, float py, float pz, float hx, float hy, float hz) {
  const float qx = std::abs(px) - hx, qy = std::abs(py) - hy, qz = std::abs(pz) - hz;
  const float ox = std::max(qx, 0.0f), oy = std::max(qy, 0.0f), oz = std::max(qz, 0.0f);
  return std::sqrt(ox * ox + oy * oy + oz * oz) + std::min(std::max(qx, std::max(qy, qz)), 0.0f);
}

inline float SphereDistance(float px, float py, float pz, float radius) {
  return std::sqrt(px * px + py * py + pz * pz) - radius;
}

// The cylinder along z through the origin, from −half_height to +half_height.
inline float CylinderDistance(float px, float py, float pz, float radius, float half_height) {
  const float qr = std::sqrt(px * px + py * py) - radius, qz = std::abs(pz) - half_height;
  const float orr = std::max(qr, 0.0f), oz = std::max(qz, 0.0f);
  return std::sqrt(orr * orr + oz * oz) + std::min(std::max(qr, qz), 0.0f);
}

// The solid's distance at a point already in its frame.
inline float LocalDistance(const Primitive& p, float px, float py, float pz) {
  switch (p.type) {
    case PrimitiveType::kBox:
      return BoxDistance(px, py, pz, p.half_extents_m.x(), p.half_extents_m.y(), p.half_extents_m.z());
    case PrimitiveType::kSphere:
      return SphereDistance(px, py, pz, p.radius_m);
    case PrimitiveType::kCylinder:
      return CylinderDistance(px, py, pz, p.radius_m, p.half_height_m);
    case PrimitiveType::kPlane:
      return pz;
  }
  return std::numeric_limits<float>::infinity();
}

}  // namespace clearance::internal
