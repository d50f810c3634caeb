#include "clearance/mapping/sensor.h"

#include <cmath>
#include <string>

namespace clearance {
namespace {

constexpr double kOrthonormalTolerance = 1e-3;  // the tolerance the API promises

std::string Num(double v) { return std::to_string(v); }

}  // namespace

Status PinholeCamera::Validate() const {
  if (width <= 0) return InvalidArgument("camera width must be > 0, got " + std::to_string(width));
  if (height <= 0) return InvalidArgument("camera height must be > 0, got " + std::to_string(height));
  if (!(std::isfinite(fx) && fx > 0)) return InvalidArgument("camera fx must be finite and > 0, got " + Num(fx));
  if (!(std::isfinite(fy) && fy > 0)) return InvalidArgument("camera fy must be finite and > 0, got " + Num(fy));
  if (!std::isfinite(cx)) return InvalidArgument("camera cx must be finite, got " + Num(cx));
  if (!std::isfinite(cy)) return InvalidArgument("camera cy must be finite, got " + Num(cy));
  return Status::Ok();
}

Status DepthImage::Validate() const {
  if (width <= 0 || height <= 0) {
    return InvalidArgument("depth image size must be positive, got " + std::to_string(width) + "x" +
                           std::to_string(height));
  }
  if (depth_m.size() != static_cast<size_t>(width) * static_cast<size_t>(height)) {
    return InvalidArgument("depth image holds " + std::to_string(depth_m.size()) + " values but is " +
                           std::to_string(width) + "x" + std::to_string(height));
  }
  return Status::Ok();
}

Status PointCloud::Validate() const {
  if (!confidence.empty() && confidence.size() != points_S.size()) {
    return InvalidArgument("point cloud has " + std::to_string(points_S.size()) + " points but " +
                           std::to_string(confidence.size()) + " confidences");
  }
  for (size_t i = 0; i < confidence.size(); ++i) {
    if (!(confidence[i] >= 0.0f && confidence[i] <= 1.0f)) {
      return InvalidArgument("confidence[" + std::to_string(i) + "] must be in [0, 1], got " + Num(confidence[i]));
    }
  }
  return Status::Ok();
}

Status ValidatePose(const Transform& T_W_S) {
  const Eigen::Matrix4f& m = T_W_S.matrix();
  if (!m.allFinite()) return InvalidArgument("pose T_W_S is not finite");
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>().cast<double>();
  const double err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (err > kOrthonormalTolerance) {
    return InvalidArgument("pose T_W_S rotation is not orthonormal (max |RᵀR − I| = " + Num(err) + ")");
  }
  if (R.determinant() < 0) return InvalidArgument("pose T_W_S rotation is a reflection (det < 0)");
  return Status::Ok();
}

Expected<Transform> PoseFromMatrix(const Mat4d& T_W_S) {
  if (!T_W_S.allFinite()) return InvalidArgument("pose T_W_S is not finite");
  const Eigen::RowVector4d last = T_W_S.row(3);
  if ((last - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > kOrthonormalTolerance) {
    return InvalidArgument("pose T_W_S last row must be 0 0 0 1");
  }
  const Eigen::Matrix3d R = T_W_S.topLeftCorner<3, 3>();
  const double err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (err > kOrthonormalTolerance) {
    return InvalidArgument("pose T_W_S rotation is not orthonormal (max |RᵀR − I| = " + Num(err) + ")");
  }
  if (R.determinant() < 0) return InvalidArgument("pose T_W_S rotation is a reflection (det < 0)");
  Transform T = Transform::Identity();
  T.matrix() = T_W_S.cast<float>();
  T.matrix().row(3) << 0, 0, 0, 1;
  return T;
}

PointCloud DepthToPointCloud(const DepthImage& depth, const PinholeCamera& camera) {
  PointCloud cloud;
  cloud.points_S.reserve(depth.depth_m.size());
  for (int v = 0; v < depth.height; ++v) {
    for (int u = 0; u < depth.width; ++u) {
      const float d = depth.at(u, v);
      if (!(std::isfinite(d) && d > 0.0f)) continue;
      cloud.points_S.push_back(camera.RayThroughPixel(static_cast<float>(u), static_cast<float>(v)) * d);
    }
  }
  return cloud;
}

}  // namespace clearance
