// Every unary RPC's validation and conversion, in process: the first byte picks the RPC, the rest
// is its request in protobuf wire format, handed to the handler as gRPC would. A crash, a hang or
// an INTERNAL status is a finding (bad input must get a status naming what is wrong).
#include <grpcpp/grpcpp.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <vector>

#include "convert.h"
#include "map_core.h"
#include "map_service.h"
#include "planning_service.h"

namespace {

using namespace clearance;
using namespace clearance::server;

struct Daemon {
  std::unique_ptr<MapCore> core;
  std::unique_ptr<MapServiceImpl> map;
  std::unique_ptr<PlanningServiceImpl> planning;
  std::vector<std::function<grpc::Status(const std::string&)>> rpcs;
};

// A request of type Request parsed from the bytes and passed to `handler`; unparsable bytes are no call.
template <typename Request, typename Reply, typename Service>
std::function<grpc::Status(const std::string&)> Rpc(Service* service,
                                                    grpc::Status (Service::*handler)(grpc::ServerContext*,
                                                                                     const Request*, Reply*)) {
  return [service, handler](const std::string& bytes) {
    Request request;
    if (!request.ParseFromString(bytes)) return grpc::Status::OK;
    grpc::ServerContext context;
    Reply reply;
    return (service->*handler)(&context, &request, &reply);
  };
}

Daemon& Instance() {
  static Daemon* d = [] {
    auto* daemon = new Daemon;
    MapCoreConfig map;
    map.voxel_size_m = 0.1f;
    map.tsdf.truncation_m = 0.3f;
    // Small enough that the largest scan a fuzzed request may make stays well under the
    // fuzzer's timeout under ASan: 20,000 blocks (82 MB zeroed, then fused) took 1.6 s in Release
    // and over 13 s under ASan (the 10-minute run's timeout input). The budget's own check is
    // what is fuzzed, not the integrator's speed.
    map.tsdf.max_blocks_per_scan = 2000;
    // The same for ClearRegion to free: the default 64 M voxels let a 15 m box on the empty map
    // allocate and fuse ~7,000 blocks, 30 s under ASan (a 10-minute run's timeout input).
    map.max_clear_voxels = int64_t{1} << 18;
    map.occupancy_enabled = true;
    ServiceConfig service;
    service.max_points_per_scan = 4096;
    service.max_queries_per_batch = 4096;
    service.max_grid_values = 65536;
    service.max_motion_samples = 20000;
    service.max_waypoints = 64;
    service.max_planning_time_s = 0.05;
    service.max_robot_links = 32;
    service.max_robot_spheres = 256;
    service.map_directory = "/tmp/clearance-fuzz-maps-" + std::to_string(getpid());
    std::filesystem::create_directories(service.map_directory);
    daemon->core = std::move(*MapCore::Create(map));
    daemon->map = std::make_unique<MapServiceImpl>(daemon->core.get(), service, "");
    daemon->planning = std::make_unique<PlanningServiceImpl>(daemon->core.get(), service, "");
    MapServiceImpl* m = daemon->map.get();
    PlanningServiceImpl* p = daemon->planning.get();
    daemon->rpcs = {
        Rpc(m, &MapServiceImpl::IntegrateDepth),
        Rpc(m, &MapServiceImpl::IntegratePointCloud),
        Rpc(m, &MapServiceImpl::SetObstacles),
        Rpc(m, &MapServiceImpl::RemoveObstacles),
        Rpc(m, &MapServiceImpl::GetMapInfo),
        Rpc(m, &MapServiceImpl::QueryDistance),
        Rpc(m, &MapServiceImpl::CheckSpheres),
        Rpc(m, &MapServiceImpl::GetEsdfSlice),
        Rpc(m, &MapServiceImpl::SaveMap),
        Rpc(m, &MapServiceImpl::LoadMap),
        Rpc(m, &MapServiceImpl::ClearMap),
        Rpc(m, &MapServiceImpl::ClearRegion),
        Rpc(p, &PlanningServiceImpl::LoadRobot),
        Rpc(p, &PlanningServiceImpl::GetRobotSpheres),
        Rpc(p, &PlanningServiceImpl::CheckStates),
        Rpc(p, &PlanningServiceImpl::CheckMotions),
        Rpc(p, &PlanningServiceImpl::CheckTrajectory),
        Rpc(p, &PlanningServiceImpl::Plan),
        Rpc(p, &PlanningServiceImpl::Optimize),
        // GetLastPlan is not here: its request has no fields to decode. Appending an RPC would also
        // shift the regression inputs' first bytes to other handlers.
    };
    // A robot the planning calls can name: the flying sphere "s".
    v1::LoadRobotRequest load;
    load.set_robot_id("s");
    load.mutable_free_sphere()->set_radius_m(0.1);
    Vec3ToProto(Vec3f::Constant(-2), load.mutable_free_sphere()->mutable_lower_m());
    Vec3ToProto(Vec3f::Constant(2), load.mutable_free_sphere()->mutable_upper_m());
    daemon->rpcs[12](load.SerializeAsString());
    return daemon;
  }();
  return *d;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  Daemon& d = Instance();
  const size_t rpc = data[0] % d.rpcs.size();
  const grpc::Status s = d.rpcs[rpc](std::string(reinterpret_cast<const char*>(data) + 1, size - 1));
  if (s.error_code() == grpc::StatusCode::INTERNAL || s.error_code() == grpc::StatusCode::UNKNOWN) {
    std::fprintf(stderr, "rpc %zu answered %d: %s\n", rpc, static_cast<int>(s.error_code()), s.error_message().c_str());
    std::abort();
  }
  return 0;
}
