#pragma once

#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include "background.h"
#include "clearance/mapping/deadline.h"
#include "clearance/v1/map_service.grpc.pb.h"
#include "config.h"
#include "convert.h"
#include "map_core.h"

namespace clearance::server {

/// The clearance.v1.MapService handlers: each validates and converts its request, calls the
/// MapCore or reads a pinned snapshot, and converts the answer. Thread-safe.
class MapServiceImpl final : public v1::MapService::Service {
 public:
  /// `auth_token` empty = no authentication.
  MapServiceImpl(MapCore* core, const ServiceConfig& config, std::string auth_token);

  grpc::Status IntegrateDepth(grpc::ServerContext*, const v1::IntegrateDepthRequest*, v1::IntegrateReply*) override;
  grpc::Status IntegratePointCloud(grpc::ServerContext*, const v1::IntegratePointCloudRequest*,
                                   v1::IntegrateReply*) override;
  grpc::Status StreamScans(grpc::ServerContext*, grpc::ServerReader<v1::ScanMessage>*, v1::StreamScansReply*) override;
  grpc::Status SetObstacles(grpc::ServerContext*, const v1::SetObstaclesRequest*, v1::ObstaclesReply*) override;
  grpc::Status RemoveObstacles(grpc::ServerContext*, const v1::RemoveObstaclesRequest*, v1::ObstaclesReply*) override;
  grpc::Status GetMapInfo(grpc::ServerContext*, const v1::GetMapInfoRequest*, v1::MapInfo*) override;
  grpc::Status QueryDistance(grpc::ServerContext*, const v1::QueryDistanceRequest*, v1::QueryDistanceReply*) override;
  grpc::Status CheckSpheres(grpc::ServerContext*, const v1::CheckSpheresRequest*, v1::CheckSpheresReply*) override;
  grpc::Status GetEsdfGrid(grpc::ServerContext*, const v1::GetEsdfGridRequest*,
                           grpc::ServerWriter<v1::EsdfGridChunk>*) override;
  grpc::Status GetEsdfSlice(grpc::ServerContext*, const v1::GetEsdfSliceRequest*, v1::EsdfSlice*) override;
  grpc::Status GetMesh(grpc::ServerContext*, const v1::GetMeshRequest*, grpc::ServerWriter<v1::MeshChunk>*) override;
  grpc::Status SaveMap(grpc::ServerContext*, const v1::SaveMapRequest*, v1::SaveMapReply*) override;
  grpc::Status LoadMap(grpc::ServerContext*, const v1::LoadMapRequest*, v1::LoadMapReply*) override;
  grpc::Status ClearMap(grpc::ServerContext*, const v1::ClearMapRequest*, v1::ClearMapReply*) override;
  grpc::Status ClearRegion(grpc::ServerContext*, const v1::ClearRegionRequest*, v1::ClearRegionReply*) override;

 private:
  template <typename F>
  grpc::Status Serve(grpc::ServerContext* context, const char* rpc, F&& body);
  Expected<std::shared_ptr<const MapSnapshot>> Pin(uint64_t min_map_version) const;
  Status Submit(grpc::ServerContext* context, Scan scan, bool wait, v1::IntegrateReply* reply);
  // Every coordinate a request gives lies within this (MaxCoordinateM of the map's voxel size).
  float max_coordinate_m() const { return MaxCoordinateM(core_->config().voxel_size_m); }
  /// RESOURCE_EXHAUSTED naming service.max_message_bytes when a reply of `bytes` could not be
  /// sent: checked before the work, so that no reply is computed only for gRPC to drop it.
  Status ReplyFits(int64_t bytes, const std::string& what, const char* remedy) const;

  MapCore* core_;
  ServiceConfig config_;
  std::string auth_token_;
};

/// `relative` resolved inside `directory`: refused (INVALID_ARGUMENT) when empty, absolute, or
/// when it climbs out of the directory ("..", or a symbolic link leading outside).
Expected<std::string> ResolveMapPath(const std::string& directory, const std::string& relative);

/// The call's deadline and cancellation as a Deadline. Cancellation is polled at most every
/// 10 ms, under a lock, so that the worker threads a handler splits work over may all ask.
Deadline CallDeadline(grpc::ServerContext* context);

/// Checks the call's "authorization: Bearer <token>" metadata (`auth_token` empty = no auth).
Status Authorize(const grpc::ServerContext& context, const std::string& auth_token);

/// The scaffolding every handler shares: authentication, the catch-all, the status mapping and
/// one log line for failures other than the caller's own mistakes.
template <typename F>
grpc::Status ServeRequest(grpc::ServerContext* context, const std::string& auth_token, const char* rpc, F&& body) {
  Status status;
  try {
    status = Authorize(*context, auth_token);
    // A call whose deadline passed while it was being received (a large request) does nothing.
    if (status.ok() && std::chrono::system_clock::now() >= context->deadline()) {
      status = Status(StatusCode::kDeadlineExceeded,
                      std::string(rpc) + " arrived after the caller's deadline: nothing was done");
    }
    if (status.ok()) status = body();
  } catch (const std::bad_alloc&) {
    status = ResourceExhausted("out of memory while serving the request");
  } catch (const std::exception& e) {
    status = Internal(std::string("unexpected error: ") + e.what());
  }
  if (!status.ok() && (status.code() == StatusCode::kInternal || status.code() == StatusCode::kDataLoss)) {
    std::fprintf(stderr, "clearanced: %s failed: %s\n", rpc, status.ToString().c_str());
  }
  return ToGrpcStatus(status);
}

/// ServeRequest for handlers whose work takes milliseconds to seconds (planning, optimisation):
/// the body runs at the background priority (RunInBackground), so that it yields the cores to
/// the queries.
template <typename F>
grpc::Status ServeHeavyRequest(grpc::ServerContext* context, const std::string& auth_token, const char* rpc, F&& body) {
  return ServeRequest(context, auth_token, rpc, [&]() -> Status { return RunInBackground(body); });
}

/// Constant-time comparison of two secrets (time depends on the lengths only).
bool SecretsEqual(const std::string& a, const std::string& b);

}  // namespace clearance::server
