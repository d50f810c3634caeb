#pragma once

// The C++ client of clearanced. Depends only on the generated API (clearance.v1) and gRPC.
// Every call takes a timeout (the RPC deadline) and returns the gRPC status; reads that fail with
// UNAVAILABLE (daemon restarting, connection lost) are retried with backoff, so a planner keeps
// working across a daemon restart. Thread-safe: one Client may serve many threads.

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "clearance/v1/map_service.grpc.pb.h"
#include "clearance/v1/planning_service.grpc.pb.h"

namespace clearance::client {

struct ClientOptions {
  std::string address{"127.0.0.1:50051"};  // host:port of clearanced
  std::string token;                       // bearer token; empty = none
  std::string tls_ca_pem;                  // PEM root certificate(s); non-empty = TLS
  std::string tls_server_name;             // TLS: name to check the certificate against (default: host)
  double timeout_s{30.0};                  // deadline of each call; > 0
  int max_message_bytes{64 << 20};         // largest message either way
  int read_retries{3};                     // UNAVAILABLE reads are retried this often; >= 0
  double connect_timeout_s{2.0};           // a daemon that does not answer this soon fails the call; > 0
};

/// "INVALID_ARGUMENT", "UNAVAILABLE", ...: a status code as gRPC names it.
const char* StatusCodeName(grpc::StatusCode code);
/// "UNAVAILABLE: no clearanced listening at ...": the code by name, then the message.
std::string StatusText(const grpc::Status& status);

/// Reads a file whole (token files, certificates). False with *error set when it cannot.
bool ReadTextFile(const std::string& path, std::string* text, std::string* error);

/// Packed little-endian float32 arrays, as the API carries them.
std::string PackFloats(std::span<const float> values);
std::vector<float> UnpackFloats(const std::string& bytes);
/// Packed little-endian float64 arrays (joint states, state after state).
std::string PackDoubles(std::span<const double> values);
std::vector<double> UnpackDoubles(const std::string& bytes);

/// Distances (and gradients) for a batch of points.
struct DistanceResult {
  uint64_t map_version{0};
  std::vector<float> distances_m;  // one per point
  std::vector<float> gradients;    // three per point when asked for
  std::vector<uint8_t> observed;   // one per point: 1 observed, 0 unknown
};

/// Sphere checks for a batch.
struct SphereResult {
  uint64_t map_version{0};
  std::vector<uint8_t> free;        // one per sphere
  std::vector<float> clearances_m;  // distance − radius
  std::vector<uint8_t> observed;
  uint32_t free_count{0};
};

/// A mesh as GetMesh streams it.
struct Mesh {
  uint64_t map_version{0};
  std::vector<float> vertices;      // x, y, z per vertex
  std::vector<float> normals;       // x, y, z per vertex
  std::vector<uint32_t> triangles;  // three indices per triangle
};

/// A dense ESDF box as GetEsdfGrid streams it.
struct Grid {
  uint64_t map_version{0};
  float origin_m[3]{0, 0, 0};  // centre of voxel (0, 0, 0)
  float voxel_size_m{0};
  uint32_t size[3]{0, 0, 0};
  std::vector<float> distances_m;  // x fastest, then y, then z
  std::vector<uint8_t> observed;
};

class Client {
 public:
  /// Connects lazily (the first call connects); fails only on bad options.
  static std::unique_ptr<Client> Create(const ClientOptions& options, std::string* error);

  // Scans.
  grpc::Status IntegrateDepth(const v1::IntegrateDepthRequest& request, v1::IntegrateReply* reply);
  grpc::Status IntegratePointCloud(const v1::IntegratePointCloudRequest& request, v1::IntegrateReply* reply);
  /// Streams scans produced by `next` (which returns false when there are no more).
  grpc::Status StreamScans(const std::function<bool(v1::ScanMessage*)>& next, v1::StreamScansReply* reply,
                           double timeout_s = 0);

  // Obstacles and map management.
  grpc::Status SetObstacles(const v1::SetObstaclesRequest& request, v1::ObstaclesReply* reply);
  grpc::Status RemoveObstacles(const std::vector<std::string>& ids, v1::ObstaclesReply* reply);
  /// `include_obstacles`: info->obstacles lists the known obstacles.
  grpc::Status GetMapInfo(v1::MapInfo* info, uint64_t min_map_version = 0, bool include_obstacles = false);
  grpc::Status SaveMap(const std::string& path, v1::SaveMapReply* reply);
  grpc::Status LoadMap(const std::string& path, v1::LoadMapReply* reply);
  grpc::Status ClearMap(v1::ClearMapReply* reply);
  grpc::Status ClearRegion(const v1::ClearRegionRequest& request, v1::ClearRegionReply* reply);

  // Queries over packed arrays.
  /// Where the map is unknown the distance is 0 (unknown = OCCUPIED) or the distance to the
  /// nearest known obstacle capped at the max distance (FREE); `observed` tells which points.
  grpc::Status QueryDistance(std::span<const float> points_xyz, DistanceResult* result, bool gradients = true,
                             v1::Interpolation interpolation = v1::INTERPOLATION_TRILINEAR,
                             uint64_t min_map_version = 0, v1::UnknownPolicy unknown = v1::UNKNOWN_POLICY_OCCUPIED);
  grpc::Status CheckSpheres(std::span<const float> spheres_xyzr, float margin_m, SphereResult* result,
                            v1::UnknownPolicy unknown = v1::UNKNOWN_POLICY_OCCUPIED, uint64_t min_map_version = 0);
  grpc::Status GetEsdfSlice(const v1::GetEsdfSliceRequest& request, v1::EsdfSlice* slice);
  grpc::Status GetEsdfGrid(const v1::GetEsdfGridRequest& request, Grid* grid);
  grpc::Status GetMesh(Mesh* mesh, uint64_t min_map_version = 0);

  // Planning (PlanningService). All are safe to repeat (LoadRobot under the same id replaces the
  // robot), so UNAVAILABLE is retried like a read.
  grpc::Status LoadRobot(const v1::LoadRobotRequest& request, v1::LoadRobotReply* reply);
  grpc::Status GetRobotSpheres(const v1::GetRobotSpheresRequest& request, v1::GetRobotSpheresReply* reply);
  grpc::Status CheckStates(const v1::CheckStatesRequest& request, v1::CheckStatesReply* reply);
  grpc::Status CheckMotions(const v1::CheckMotionsRequest& request, v1::CheckMotionsReply* reply);
  grpc::Status CheckTrajectory(const v1::CheckTrajectoryRequest& request, v1::CheckTrajectoryReply* reply);
  /// The deadline is the planning budget plus the client's timeout.
  grpc::Status Plan(const v1::MotionPlanRequest& request, v1::MotionPlanResponse* response);
  grpc::Status Optimize(const v1::OptimizeRequest& request, v1::OptimizeReply* reply);
  /// The last Plan that succeeded on the daemon (plan->sequence() == 0: none yet).
  grpc::Status GetLastPlan(v1::LastPlan* plan);
  /// The raw stubs, for calls this class does not wrap.
  v1::MapService::Stub& stub() { return *stub_; }
  v1::PlanningService::Stub& planning_stub() { return *planning_stub_; }
  const ClientOptions& options() const { return options_; }

 private:
  explicit Client(const ClientOptions& options);
  void Prepare(grpc::ClientContext* context, double timeout_s = 0) const;
  /// Runs `call` with a fresh context, retrying UNAVAILABLE when `retry` (reads).
  grpc::Status Call(bool retry, const std::function<grpc::Status(grpc::ClientContext*)>& call, double timeout_s = 0);
  /// OK when the channel is (or within connect_timeout_s becomes) connected; else UNAVAILABLE
  /// naming the address and the likely cause.
  grpc::Status Connect();

  ClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::MapService::Stub> stub_;
  std::unique_ptr<v1::PlanningService::Stub> planning_stub_;
};

}  // namespace clearance::client
