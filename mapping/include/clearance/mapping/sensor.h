#pragma once

#include <vector>

#include "clearance/mapping/status.h"
#include "clearance/mapping/types.h"

namespace clearance {

/// A pinhole depth camera, computer-vision convention: x right, y down, z forward (= depth).
/// Pixel (u, v) has its centre at u = fx·x/z + cx, v = fy·y/z + cy.
struct PinholeCamera {
  int width{0};    // image width in pixels; > 0
  int height{0};   // image height in pixels; > 0
  float fx{0.0f};  // focal length along x in pixels; > 0
  float fy{0.0f};  // focal length along y in pixels; > 0
  float cx{0.0f};  // principal point x in pixels; finite
  float cy{0.0f};  // principal point y in pixels; finite

  /// Ok when every field is in range; otherwise names the field.
  Status Validate() const;
  /// Direction of pixel (u, v) in the sensor frame, scaled so that its z is 1.
  Vec3f RayThroughPixel(float u, float v) const { return {(u - cx) / fx, (v - cy) / fy, 1.0f}; }
};

/// A depth image in metres, row-major. Values that are not finite or ≤ 0 mean "no return".
struct DepthImage {
  int width{0};                // pixels per row
  int height{0};               // rows
  std::vector<float> depth_m;  // width × height depths along the optical axis, in metres

  float at(int u, int v) const { return depth_m[static_cast<size_t>(v) * width + u]; }
  /// Ok when depth_m has width × height entries.
  Status Validate() const;
};

/// Points measured by one sensor, in the sensor frame S; the sensor origin is S's origin.
struct PointCloud {
  std::vector<Vec3f> points_S;    // measured surface points in the sensor frame, metres
  std::vector<float> confidence;  // empty, or one value in [0, 1] per point

  /// Ok when confidence is empty or matches points_S and lies in [0, 1].
  Status Validate() const;
};

/// Ok when T is finite and its rotation is orthonormal with det +1 (each entry of RᵀR − I
/// within 1e-3); real trajectories contain poses that are neither, and they must not be fused.
Status ValidatePose(const Transform& T_W_S);

/// A 4×4 homogeneous matrix as a pose, after the same checks and a last row of (0, 0, 0, 1).
Expected<Transform> PoseFromMatrix(const Mat4d& T_W_S);

/// Back-projects every pixel of a depth image to a point in the sensor frame. Pixels whose depth
/// is not finite or ≤ 0 are left out.
PointCloud DepthToPointCloud(const DepthImage& depth, const PinholeCamera& camera);

}  // namespace clearance
