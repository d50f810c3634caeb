#pragma once

// Conversions between the wire API (clearance.v1) and the mapping types. Every FromProto
// validates: a bad field gives INVALID_ARGUMENT naming it (with its path in the request).

#include <string>
#include <utility>
#include <vector>

#include <grpcpp/support/status.h>

#include "clearance/mapping/distance_field.h"
#include "clearance/mapping/region.h"
#include "clearance/mapping/scene.h"
#include "clearance/mapping/sphere_check.h"
#include "clearance/v1/map_service.pb.h"
#include "map_core.h"

namespace clearance::server {

/// The one mapping from our codes to gRPC's.
grpc::Status ToGrpcStatus(const Status& status);

/// A pose with finite values and a unit quaternion (|q| within 1e-3 of 1; not renormalised).
Expected<Transform> PoseFromProto(const v1::Pose& pose, const std::string& field);
void PoseToProto(const Transform& T, v1::Pose* pose);

Expected<Scan> ScanFromProto(const v1::IntegrateDepthRequest& request, int64_t max_points);
Expected<Scan> ScanFromProto(const v1::IntegratePointCloudRequest& request, int64_t max_points);

Expected<std::pair<std::string, Primitive>> ObstacleFromProto(const v1::Obstacle& obstacle, const std::string& field);
void ObstacleToProto(const std::string& id, const Primitive& primitive, v1::Obstacle* obstacle);

/// Packed little-endian float32 triples / quadruples; empty arrays are errors.
Expected<std::vector<Vec3f>> PointsFromBytes(const std::string& bytes, const std::string& field, int64_t max_count);
Expected<std::vector<Sphere>> SpheresFromBytes(const std::string& bytes, const std::string& field, int64_t max_count);

Expected<Interpolation> InterpolationFromProto(int value, const std::string& field);
Expected<UnknownPolicy> UnknownPolicyFromProto(int value, const std::string& field);
Expected<Region> RegionFromProto(const v1::ClearRegionRequest& request);
Expected<ClearTo> ClearToFromProto(int value, const std::string& field);
/// An axis-aligned box with finite corners and min < max on every axis.
Expected<Region> BoxFromProto(const v1::Box& box, const std::string& field);

Vec3f Vec3FromProto(const v1::Vec3& v);
void Vec3ToProto(const Vec3f& v, v1::Vec3* out);

/// Appends raw little-endian bytes of a float array.
void AppendFloats(const float* values, size_t count, std::string* bytes);

}  // namespace clearance::server
