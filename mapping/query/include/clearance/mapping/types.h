#pragma once

#include <span>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace clearance {

using Vec3f = Eigen::Vector3f;
using Vec3d = Eigen::Vector3d;
using Vec3i = Eigen::Vector3i;
using Vec4f = Eigen::Vector4f;
using Mat3f = Eigen::Matrix3f;
using Mat4d = Eigen::Matrix4d;
/// A rigid transform. `T_A_B` maps coordinates in frame B into frame A: p_A = T_A_B * p_B.
using Transform = Eigen::Isometry3f;

template <typename T>
using Span = std::span<T>;

}  // namespace clearance
