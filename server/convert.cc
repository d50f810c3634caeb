#include "convert.h"

#include <bit>
#include <cmath>
#include <cstring>

namespace clearance::server {
namespace {

static_assert(std::endian::native == std::endian::little, "packed arrays are little-endian as they lie in memory");

bool Finite(const v1::Vec3& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

}  // namespace

std::string Num(double v) {
  char b[48];
  std::snprintf(b, sizeof(b), "%g", v);
  return b;
}

grpc::Status ToGrpcStatus(const Status& status) {
  grpc::StatusCode code = grpc::StatusCode::UNKNOWN;
  switch (status.code()) {
    case StatusCode::kOk:
      return grpc::Status::OK;
    case StatusCode::kCancelled:
      code = grpc::StatusCode::CANCELLED;
      break;
    case StatusCode::kUnknown:
      code = grpc::StatusCode::UNKNOWN;
      break;
    case StatusCode::kInvalidArgument:
      code = grpc::StatusCode::INVALID_ARGUMENT;
      break;
    case StatusCode::kDeadlineExceeded:
      code = grpc::StatusCode::DEADLINE_EXCEEDED;
      break;
    case StatusCode::kNotFound:
      code = grpc::StatusCode::NOT_FOUND;
      break;
    case StatusCode::kAlreadyExists:
      code = grpc::StatusCode::ALREADY_EXISTS;
      break;
    case StatusCode::kPermissionDenied:
      code = grpc::StatusCode::PERMISSION_DENIED;
      break;
    case StatusCode::kResourceExhausted:
      code = grpc::StatusCode::RESOURCE_EXHAUSTED;
      break;
    case StatusCode::kFailedPrecondition:
      code = grpc::StatusCode::FAILED_PRECONDITION;
      break;
    case StatusCode::kAborted:
      code = grpc::StatusCode::ABORTED;
      break;
    case StatusCode::kOutOfRange:
      code = grpc::StatusCode::OUT_OF_RANGE;
      break;
    case StatusCode::kUnimplemented:
      code = grpc::StatusCode::UNIMPLEMENTED;
      break;
    case StatusCode::kInternal:
      code = grpc::StatusCode::INTERNAL;
      break;
    case StatusCode::kUnavailable:
      code = grpc::StatusCode::UNAVAILABLE;
      break;
    case StatusCode::kDataLoss:
      code = grpc::StatusCode::DATA_LOSS;
      break;
    case StatusCode::kUnauthenticated:
      code = grpc::StatusCode::UNAUTHENTICATED;
      break;
  }
  return grpc::Status(code, status.message());
}

Vec3f Vec3FromProto(const v1::Vec3& v) {
  return {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
}

void Vec3ToProto(const Vec3f& v, v1::Vec3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

namespace {
// Every coordinate finite and within ±max (NaN and ±∞ compare false).
bool WithinRange(const Vec3f& v, float max_coordinate_m) {
  return std::abs(v.x()) <= max_coordinate_m && std::abs(v.y()) <= max_coordinate_m &&
         std::abs(v.z()) <= max_coordinate_m;
}
}  // namespace

Status CheckCoordinates(const Vec3f& v, const std::string& field, float max_coordinate_m) {
  for (int a = 0; a < 3; ++a) {
    if (!(std::abs(v[a]) <= max_coordinate_m)) {
      return InvalidArgument(field + "." + "xyz"[a] + " = " + Num(v[a]) + " is outside the map's range ±" +
                             Num(max_coordinate_m) + " m (2^19 voxels; float32 values)");
    }
  }
  return Status::Ok();
}

Expected<Transform> PoseFromProto(const v1::Pose& pose, const std::string& field, float max_coordinate_m) {
  if (!pose.has_translation_m()) return InvalidArgument(field + ".translation_m is missing");
  if (!pose.has_rotation()) return InvalidArgument(field + ".rotation is missing");
  if (!Finite(pose.translation_m())) return InvalidArgument(field + ".translation_m is not finite");
  const v1::Quaternion& q = pose.rotation();
  if (!std::isfinite(q.w()) || !std::isfinite(q.x()) || !std::isfinite(q.y()) || !std::isfinite(q.z())) {
    return InvalidArgument(field + ".rotation is not finite");
  }
  const double norm = std::sqrt(q.w() * q.w() + q.x() * q.x() + q.y() * q.y() + q.z() * q.z());
  if (std::abs(norm - 1.0) > 1e-3) {
    return InvalidArgument(field + ".rotation is not a unit quaternion (|q| = " + Num(norm) + ")");
  }
  Transform T = Transform::Identity();
  T.linear() = Eigen::Quaternionf(static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
                                  static_cast<float>(q.z()))
                   .normalized()
                   .toRotationMatrix();
  T.translation() = Vec3FromProto(pose.translation_m());
  CLEARANCE_RETURN_IF_ERROR(CheckCoordinates(T.translation(), field + ".translation_m", max_coordinate_m));
  return T;
}

void PoseToProto(const Transform& T, v1::Pose* pose) {
  Vec3ToProto(T.translation(), pose->mutable_translation_m());
  const Eigen::Quaternionf q(T.rotation());
  pose->mutable_rotation()->set_w(q.w());
  pose->mutable_rotation()->set_x(q.x());
  pose->mutable_rotation()->set_y(q.y());
  pose->mutable_rotation()->set_z(q.z());
}

Expected<Scan> ScanFromProto(const v1::IntegrateDepthRequest& request, int64_t max_points, float max_coordinate_m) {
  Scan scan;
  scan.is_depth = true;
  scan.sensor_id = request.sensor_id();
  scan.stamp_ns = request.stamp_ns();
  if (!request.has_sensor_pose()) return InvalidArgument("sensor_pose is missing");
  CLEARANCE_ASSIGN_OR_RETURN(scan.T_W_S, PoseFromProto(request.sensor_pose(), "sensor_pose", max_coordinate_m));
  if (!request.has_depth()) return InvalidArgument("depth is missing");
  const v1::DepthImage& d = request.depth();
  if (d.width_px() == 0 || d.height_px() == 0) {
    return InvalidArgument("depth.width_px and depth.height_px must be > 0, got " + std::to_string(d.width_px()) + "x" +
                           std::to_string(d.height_px()));
  }
  const uint64_t pixels = uint64_t{d.width_px()} * d.height_px();
  if (pixels > static_cast<uint64_t>(max_points)) {
    return ResourceExhausted("depth has " + std::to_string(pixels) +
                             " pixels, more than service.max_points_per_scan = " + std::to_string(max_points));
  }
  if (!v1::DepthEncoding_IsValid(d.encoding()) || d.encoding() == v1::DEPTH_ENCODING_UNSPECIFIED) {
    return InvalidArgument("depth.encoding must be DEPTH_ENCODING_UINT16 or DEPTH_ENCODING_FLOAT32, got " +
                           std::to_string(d.encoding()));
  }
  const size_t bytes_per_pixel = d.encoding() == v1::DEPTH_ENCODING_UINT16 ? 2 : 4;
  if (d.data().size() != pixels * bytes_per_pixel) {
    return InvalidArgument("depth.data has " + std::to_string(d.data().size()) + " bytes; " +
                           std::to_string(d.width_px()) + "x" + std::to_string(d.height_px()) + " pixels of " +
                           std::to_string(bytes_per_pixel) + " bytes need " + std::to_string(pixels * bytes_per_pixel));
  }
  if (!std::isfinite(d.depth_scale_m()) || d.depth_scale_m() <= 0.0) {
    return InvalidArgument("depth.depth_scale_m must be finite and > 0, got " + Num(d.depth_scale_m()));
  }
  if (!d.has_intrinsics()) return InvalidArgument("depth.intrinsics is missing");
  const v1::CameraIntrinsics& k = d.intrinsics();
  if (!std::isfinite(k.fx_px()) || k.fx_px() <= 0.0)
    return InvalidArgument("depth.intrinsics.fx_px must be > 0, got " + Num(k.fx_px()));
  if (!std::isfinite(k.fy_px()) || k.fy_px() <= 0.0)
    return InvalidArgument("depth.intrinsics.fy_px must be > 0, got " + Num(k.fy_px()));
  // A principal point lies on (or near) the image: one far outside tilts every ray sideways, so
  // returns within the depth range lie kilometres away, past what the scan budget estimates
  // (a fuzzed cy = 196,608 px on a 6-pixel image made the integrator allocate gigabytes).
  const double w = static_cast<double>(d.width_px()), h = static_cast<double>(d.height_px());
  if (!std::isfinite(k.cx_px()) || k.cx_px() < -w || k.cx_px() > 2.0 * w) {
    return InvalidArgument("depth.intrinsics.cx_px must lie within a width of the image, in [" + Num(-w) + ", " +
                           Num(2.0 * w) + "], got " + Num(k.cx_px()));
  }
  if (!std::isfinite(k.cy_px()) || k.cy_px() < -h || k.cy_px() > 2.0 * h) {
    return InvalidArgument("depth.intrinsics.cy_px must lie within a height of the image, in [" + Num(-h) + ", " +
                           Num(2.0 * h) + "], got " + Num(k.cy_px()));
  }
  scan.camera =
      PinholeCamera{static_cast<int>(d.width_px()), static_cast<int>(d.height_px()), static_cast<float>(k.fx_px()),
                    static_cast<float>(k.fy_px()),  static_cast<float>(k.cx_px()),   static_cast<float>(k.cy_px())};
  scan.depth.width = scan.camera.width;
  scan.depth.height = scan.camera.height;
  scan.depth.depth_m.resize(pixels);
  const float scale = static_cast<float>(d.depth_scale_m());
  const char* data = d.data().data();
  if (bytes_per_pixel == 2) {
    for (size_t i = 0; i < pixels; ++i) {
      uint16_t v;
      std::memcpy(&v, data + 2 * i, 2);
      scan.depth.depth_m[i] = static_cast<float>(v) * scale;
    }
  } else {
    for (size_t i = 0; i < pixels; ++i) {
      float v;
      std::memcpy(&v, data + 4 * i, 4);
      scan.depth.depth_m[i] = v * scale;  // non-finite values mean "no return" and are counted
    }
  }
  return scan;
}

Expected<Scan> ScanFromProto(const v1::IntegratePointCloudRequest& request, int64_t max_points,
                             float max_coordinate_m) {
  Scan scan;
  scan.is_depth = false;
  scan.sensor_id = request.sensor_id();
  scan.stamp_ns = request.stamp_ns();
  if (!request.has_sensor_pose()) return InvalidArgument("sensor_pose is missing");
  CLEARANCE_ASSIGN_OR_RETURN(scan.T_W_S, PoseFromProto(request.sensor_pose(), "sensor_pose", max_coordinate_m));
  CLEARANCE_ASSIGN_OR_RETURN(scan.cloud.points_S,
                             PointsFromBytes(request.points_xyz_f32(), "points_xyz_f32", max_points, max_coordinate_m));
  const std::string& c = request.confidence_f32();
  if (!c.empty()) {
    if (c.size() != scan.cloud.points_S.size() * 4) {
      return InvalidArgument("confidence_f32 has " + std::to_string(c.size()) + " bytes; " +
                             std::to_string(scan.cloud.points_S.size()) + " points need " +
                             std::to_string(scan.cloud.points_S.size() * 4));
    }
    scan.cloud.confidence.resize(scan.cloud.points_S.size());
    std::memcpy(scan.cloud.confidence.data(), c.data(), c.size());
    for (size_t i = 0; i < scan.cloud.confidence.size(); ++i) {
      const float v = scan.cloud.confidence[i];
      if (!(v >= 0.0f && v <= 1.0f)) {
        return InvalidArgument("confidence_f32[" + std::to_string(i) + "] = " + Num(v) + " is outside [0, 1]");
      }
    }
  }
  return scan;
}

Expected<std::vector<Vec3f>> PointsFromBytes(const std::string& bytes, const std::string& field, int64_t max_count,
                                             float max_coordinate_m) {
  if (bytes.empty()) return InvalidArgument(field + " is empty");
  if (bytes.size() % 12 != 0) {
    return InvalidArgument(field + " has " + std::to_string(bytes.size()) +
                           " bytes, not a multiple of 12 (three float32 per point)");
  }
  const size_t n = bytes.size() / 12;
  if (n > static_cast<size_t>(max_count)) {
    return ResourceExhausted(field + " holds " + std::to_string(n) + " points, more than the limit of " +
                             std::to_string(max_count));
  }
  std::vector<Vec3f> points(n);
  std::memcpy(static_cast<void*>(points.data()), bytes.data(), bytes.size());
  for (size_t i = 0; i < n; ++i) {
    if (WithinRange(points[i], max_coordinate_m)) continue;  // the message is built only for a bad one
    if (!points[i].allFinite()) return InvalidArgument(field + ": point " + std::to_string(i) + " is not finite");
    return CheckCoordinates(points[i], field + ": point " + std::to_string(i), max_coordinate_m);
  }
  return points;
}

Expected<std::vector<Sphere>> SpheresFromBytes(const std::string& bytes, const std::string& field, int64_t max_count,
                                               float max_coordinate_m) {
  if (bytes.empty()) return InvalidArgument(field + " is empty");
  if (bytes.size() % 16 != 0) {
    return InvalidArgument(field + " has " + std::to_string(bytes.size()) +
                           " bytes, not a multiple of 16 (four float32 per sphere)");
  }
  const size_t n = bytes.size() / 16;
  if (n > static_cast<size_t>(max_count)) {
    return ResourceExhausted(field + " holds " + std::to_string(n) + " spheres, more than the limit of " +
                             std::to_string(max_count));
  }
  std::vector<Sphere> spheres(n);
  std::memcpy(static_cast<void*>(spheres.data()), bytes.data(), bytes.size());
  for (size_t i = 0; i < n; ++i) {
    const float r = spheres[i].w();
    if (WithinRange(spheres[i].head<3>(), max_coordinate_m) && r >= 0.0f && r <= max_coordinate_m) continue;
    if (!spheres[i].allFinite()) return InvalidArgument(field + ": sphere " + std::to_string(i) + " is not finite");
    if (spheres[i].w() < 0.0f) {
      return InvalidArgument(field + ": sphere " + std::to_string(i) + " has negative radius " + Num(spheres[i].w()));
    }
    CLEARANCE_RETURN_IF_ERROR(
        CheckCoordinates(spheres[i].head<3>(), field + ": sphere " + std::to_string(i), max_coordinate_m));
    if (!(spheres[i].w() <= max_coordinate_m)) {
      return InvalidArgument(field + ": sphere " + std::to_string(i) + " has radius " + Num(spheres[i].w()) +
                             ", more than the map's range " + Num(max_coordinate_m) + " m");
    }
  }
  return spheres;
}

Expected<Interpolation> InterpolationFromProto(int value, const std::string& field) {
  switch (value) {
    case v1::INTERPOLATION_UNSPECIFIED:
    case v1::INTERPOLATION_TRILINEAR:
      return Interpolation::kTrilinear;
    case v1::INTERPOLATION_NEAREST:
      return Interpolation::kNearest;
  }
  return InvalidArgument(field + ": unknown Interpolation value " + std::to_string(value));
}

Expected<UnknownPolicy> UnknownPolicyFromProto(int value, const std::string& field) {
  switch (value) {
    case v1::UNKNOWN_POLICY_UNSPECIFIED:
    case v1::UNKNOWN_POLICY_OCCUPIED:
      return UnknownPolicy::kOccupied;
    case v1::UNKNOWN_POLICY_FREE:
      return UnknownPolicy::kFree;
  }
  return InvalidArgument(field + ": unknown UnknownPolicy value " + std::to_string(value));
}

Expected<ClearTo> ClearToFromProto(int value, const std::string& field) {
  switch (value) {
    case v1::CLEAR_TO_UNKNOWN:
      return ClearTo::kUnknown;
    case v1::CLEAR_TO_FREE:
      return ClearTo::kFree;
  }
  return InvalidArgument(field + " must be CLEAR_TO_UNKNOWN or CLEAR_TO_FREE, got " + std::to_string(value));
}

Expected<Region> BoxFromProto(const v1::Box& box, const std::string& field, float max_coordinate_m) {
  if (!box.has_min_m() || !box.has_max_m()) return InvalidArgument(field + " needs min_m and max_m");
  if (!Finite(box.min_m()) || !Finite(box.max_m())) return InvalidArgument(field + " is not finite");
  Region region = Region::Box(Vec3FromProto(box.min_m()), Vec3FromProto(box.max_m()));
  CLEARANCE_RETURN_IF_ERROR(CheckCoordinates(region.min_m, field + ".min_m", max_coordinate_m));
  CLEARANCE_RETURN_IF_ERROR(CheckCoordinates(region.max_m, field + ".max_m", max_coordinate_m));
  if (Status s = region.Validate(); !s.ok()) return InvalidArgument(field + ": " + s.message());
  return region;
}

Expected<Region> RegionFromProto(const v1::ClearRegionRequest& request, float max_coordinate_m) {
  switch (request.region_case()) {
    case v1::ClearRegionRequest::kBox:
      return BoxFromProto(request.box(), "box", max_coordinate_m);
    case v1::ClearRegionRequest::kSphere: {
      const v1::SphereRegion& s = request.sphere();
      if (!s.has_center_m() || !Finite(s.center_m()))
        return InvalidArgument("sphere.center_m is missing or not finite");
      if (!std::isfinite(s.radius_m()) || s.radius_m() <= 0.0) {
        return InvalidArgument("sphere.radius_m must be finite and > 0, got " + Num(s.radius_m()));
      }
      const Region sphere = Region::Sphere(Vec3FromProto(s.center_m()), static_cast<float>(s.radius_m()));
      CLEARANCE_RETURN_IF_ERROR(CheckCoordinates(sphere.lower(), "sphere (centre − radius)", max_coordinate_m));
      CLEARANCE_RETURN_IF_ERROR(CheckCoordinates(sphere.upper(), "sphere (centre + radius)", max_coordinate_m));
      return sphere;
    }
    case v1::ClearRegionRequest::REGION_NOT_SET:
      break;
  }
  return InvalidArgument("region is missing: set box or sphere");
}

Expected<std::pair<std::string, Primitive>> ObstacleFromProto(const v1::Obstacle& o, const std::string& field,
                                                              float max_coordinate_m) {
  if (o.id().empty()) return InvalidArgument(field + ".id is empty");
  if (!o.has_pose()) return InvalidArgument(field + ".pose is missing");
  CLEARANCE_ASSIGN_OR_RETURN(Transform T, PoseFromProto(o.pose(), field + ".pose", max_coordinate_m));
  Primitive p;
  p.T_W_P = T;
  switch (o.type()) {
    case v1::PRIMITIVE_TYPE_BOX:
      p.type = PrimitiveType::kBox;
      if (!o.has_half_extents_m() || !Finite(o.half_extents_m())) {
        return InvalidArgument(field + ".half_extents_m is missing or not finite");
      }
      p.half_extents_m = Vec3FromProto(o.half_extents_m());
      CLEARANCE_RETURN_IF_ERROR(CheckCoordinates(p.half_extents_m, field + ".half_extents_m", max_coordinate_m));
      break;
    case v1::PRIMITIVE_TYPE_SPHERE:
      p.type = PrimitiveType::kSphere;
      p.radius_m = static_cast<float>(o.radius_m());
      break;
    case v1::PRIMITIVE_TYPE_CYLINDER:
      p.type = PrimitiveType::kCylinder;
      p.radius_m = static_cast<float>(o.radius_m());
      p.half_height_m = static_cast<float>(o.half_height_m());
      if (!(std::abs(p.half_height_m) <= max_coordinate_m)) {
        return InvalidArgument(field + ".half_height_m = " + Num(o.half_height_m()) + " is outside the map's range");
      }
      break;
    case v1::PRIMITIVE_TYPE_PLANE:
      p.type = PrimitiveType::kPlane;
      break;
    default:
      return InvalidArgument(field + ".type must be a PRIMITIVE_TYPE_* other than UNSPECIFIED, got " +
                             std::to_string(o.type()));
  }
  if (p.type != PrimitiveType::kPlane && !(std::abs(p.radius_m) <= max_coordinate_m)) {
    return InvalidArgument(field + ".radius_m = " + Num(o.radius_m()) + " is outside the map's range");
  }
  if (Status s = p.Validate(); !s.ok()) return InvalidArgument(field + ": " + s.message());
  return std::make_pair(o.id(), p);
}

void ObstacleToProto(const std::string& id, const Primitive& p, v1::Obstacle* o) {
  o->set_id(id);
  PoseToProto(p.T_W_P, o->mutable_pose());
  switch (p.type) {
    case PrimitiveType::kBox:
      o->set_type(v1::PRIMITIVE_TYPE_BOX);
      Vec3ToProto(p.half_extents_m, o->mutable_half_extents_m());
      break;
    case PrimitiveType::kSphere:
      o->set_type(v1::PRIMITIVE_TYPE_SPHERE);
      o->set_radius_m(p.radius_m);
      break;
    case PrimitiveType::kCylinder:
      o->set_type(v1::PRIMITIVE_TYPE_CYLINDER);
      o->set_radius_m(p.radius_m);
      o->set_half_height_m(p.half_height_m);
      break;
    case PrimitiveType::kPlane:
      o->set_type(v1::PRIMITIVE_TYPE_PLANE);
      break;
  }
}

void AppendFloats(const float* values, size_t count, std::string* bytes) {
  const size_t offset = bytes->size();
  bytes->resize(offset + count * sizeof(float));
  std::memcpy(bytes->data() + offset, values, count * sizeof(float));
}

}  // namespace clearance::server
