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

/// A real number as people read it in a message ("%g": 6 significant digits, no trailing zeros).
std::string Num(double v);

/// The one mapping from our codes to gRPC's.
grpc::Status ToGrpcStatus(const Status& status);

// Coordinates are validated as the float32 they become: every one within max_coordinate_m
// (MaxCoordinateM of the map's voxel size), so nothing wraps to another place or to infinity.

/// A pose with a unit quaternion (|q| within 1e-3 of 1; not renormalised) and its translation
/// within max_coordinate_m.
Expected<Transform> PoseFromProto(const v1::Pose& pose, const std::string& field, float max_coordinate_m);
void PoseToProto(const Transform& T, v1::Pose* pose);

Expected<Scan> ScanFromProto(const v1::IntegrateDepthRequest& request, int64_t max_points, float max_coordinate_m);
Expected<Scan> ScanFromProto(const v1::IntegratePointCloudRequest& request, int64_t max_points, float max_coordinate_m);

Expected<std::pair<std::string, Primitive>> ObstacleFromProto(const v1::Obstacle& obstacle, const std::string& field,
                                                              float max_coordinate_m);
void ObstacleToProto(const std::string& id, const Primitive& primitive, v1::Obstacle* obstacle);

/// Packed little-endian float32 triples / quadruples; empty arrays are errors; every coordinate
/// (and radius) within max_coordinate_m.
Expected<std::vector<Vec3f>> PointsFromBytes(const std::string& bytes, const std::string& field, int64_t max_count,
                                             float max_coordinate_m);
Expected<std::vector<Sphere>> SpheresFromBytes(const std::string& bytes, const std::string& field, int64_t max_count,
                                               float max_coordinate_m);

Expected<Interpolation> InterpolationFromProto(int value, const std::string& field);
Expected<UnknownPolicy> UnknownPolicyFromProto(int value, const std::string& field);
Expected<Region> RegionFromProto(const v1::ClearRegionRequest& request, float max_coordinate_m);
Expected<ClearTo> ClearToFromProto(int value, const std::string& field);
/// An axis-aligned box with min < max on every axis, its corners within max_coordinate_m.
Expected<Region> BoxFromProto(const v1::Box& box, const std::string& field, float max_coordinate_m);
/// Ok when every coordinate of v, as float32, lies within ±max_coordinate_m; else names the field.
Status CheckCoordinates(const Vec3f& v, const std::string& field, float max_coordinate_m);

Vec3f Vec3FromProto(const v1::Vec3& v);
void Vec3ToProto(const Vec3f& v, v1::Vec3* out);

/// Appends raw little-endian bytes of a float array.
void AppendFloats(const float* values, size_t count, std::string* bytes);

}  // namespace clearance::server
