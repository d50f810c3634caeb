#include "clearance/client/client.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

namespace clearance::client {

bool ReadTextFile(const std::string& path, std::string* text, std::string* error) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    *error = "cannot read " + path;
    return false;
  }
  std::stringstream s;
  s << in.rdbuf();
  *text = s.str();
  return true;
}

namespace {
// Values as their native little-endian bytes, and back (a trailing partial value is dropped).
template <typename T>
std::string Pack(std::span<const T> values) {
  std::string bytes(values.size() * sizeof(T), '\0');
  if (!values.empty()) std::memcpy(bytes.data(), values.data(), bytes.size());
  return bytes;
}
template <typename T>
std::vector<T> Unpack(const std::string& bytes) {
  std::vector<T> values(bytes.size() / sizeof(T));
  if (!values.empty()) std::memcpy(values.data(), bytes.data(), values.size() * sizeof(T));
  return values;
}
}  // namespace

std::string PackFloats(std::span<const float> values) { return Pack(values); }
std::vector<float> UnpackFloats(const std::string& bytes) { return Unpack<float>(bytes); }
std::string PackDoubles(std::span<const double> values) { return Pack(values); }
std::vector<double> UnpackDoubles(const std::string& bytes) { return Unpack<double>(bytes); }

namespace {
std::vector<uint8_t> Bytes(const std::string& s) { return std::vector<uint8_t>(s.begin(), s.end()); }
}  // namespace

const char* StatusCodeName(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK:
      return "OK";
    case grpc::StatusCode::CANCELLED:
      return "CANCELLED";
    case grpc::StatusCode::UNKNOWN:
      return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT:
      return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND:
      return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS:
      return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED:
      return "PERMISSION_DENIED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION:
      return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED:
      return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE:
      return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED:
      return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL:
      return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE:
      return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS:
      return "DATA_LOSS";
    case grpc::StatusCode::UNAUTHENTICATED:
      return "UNAUTHENTICATED";
    default:
      break;
  }
  return "UNKNOWN";
}

std::string StatusText(const grpc::Status& status) {
  return std::string(StatusCodeName(status.error_code())) + ": " + status.error_message();
}

std::unique_ptr<Client> Client::Create(const ClientOptions& options, std::string* error) {
  if (options.address.empty()) {
    *error = "server address is empty";
    return nullptr;
  }
  if (!(options.timeout_s > 0)) {
    *error = "timeout_s must be > 0";
    return nullptr;
  }
  if (!(options.connect_timeout_s > 0) || !std::isfinite(options.connect_timeout_s)) {
    *error = "connect_timeout_s must be finite and > 0";
    return nullptr;
  }
  if (options.read_retries < 0) {
    *error = "read_retries must be >= 0";
    return nullptr;
  }
  return std::unique_ptr<Client>(new Client(options));
}

Client::Client(const ClientOptions& options) : options_(options) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(options.max_message_bytes);
  args.SetMaxSendMessageSize(options.max_message_bytes);
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (!options.tls_ca_pem.empty()) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = options.tls_ca_pem;
    credentials = grpc::SslCredentials(ssl);
    if (!options.tls_server_name.empty()) args.SetSslTargetNameOverride(options.tls_server_name);
  } else {
    credentials = grpc::InsecureChannelCredentials();
  }
  channel_ = grpc::CreateCustomChannel(options.address, credentials, args);
  stub_ = v1::MapService::NewStub(channel_);
  planning_stub_ = v1::PlanningService::NewStub(channel_);
}

void Client::Prepare(grpc::ClientContext* context, double timeout_s) const {
  const double t = timeout_s > 0 ? timeout_s : options_.timeout_s;
  context->set_deadline(
      std::chrono::system_clock::now() +
      std::chrono::duration_cast<std::chrono::system_clock::duration>(std::chrono::duration<double>(t)));
  // Wait for a (re)connection within the deadline instead of failing at once.
  context->set_wait_for_ready(true);
  if (!options_.token.empty()) context->AddMetadata("authorization", "Bearer " + options_.token);
}

grpc::Status Client::Connect() {
  if (channel_->GetState(/*try_to_connect=*/true) == GRPC_CHANNEL_READY) return grpc::Status::OK;
  const auto until = std::chrono::system_clock::now() + std::chrono::duration_cast<std::chrono::system_clock::duration>(
                                                            std::chrono::duration<double>(options_.connect_timeout_s));
  if (channel_->WaitForConnected(until)) return grpc::Status::OK;
  char seconds[32];
  std::snprintf(seconds, sizeof(seconds), "%g", options_.connect_timeout_s);
  std::string cause = "no clearanced listening at " + options_.address + " (nothing answered within " + seconds +
                      " s: is the daemon running, and is the address right?)";
  if (!options_.tls_ca_pem.empty()) {
    cause +=
        "; with TLS, also: does --tls-ca hold the authority that signed the daemon's certificate, and does "
        "--tls-server-name match it?";
  }
  return grpc::Status(grpc::StatusCode::UNAVAILABLE, cause);
}

grpc::Status Client::Call(bool retry, const std::function<grpc::Status(grpc::ClientContext*)>& call, double timeout_s) {
  grpc::Status status = Connect();
  if (!status.ok()) return status;
  for (int attempt = 0;; ++attempt) {
    grpc::ClientContext context;
    Prepare(&context, timeout_s);
    status = call(&context);
    if (status.error_code() != grpc::StatusCode::UNAVAILABLE || !retry || attempt >= options_.read_retries) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50 << attempt));
  }
  return status;
}

grpc::Status Client::IntegrateDepth(const v1::IntegrateDepthRequest& request, v1::IntegrateReply* reply) {
  return Call(false, [&](grpc::ClientContext* c) { return stub_->IntegrateDepth(c, request, reply); });
}

grpc::Status Client::IntegratePointCloud(const v1::IntegratePointCloudRequest& request, v1::IntegrateReply* reply) {
  return Call(false, [&](grpc::ClientContext* c) { return stub_->IntegratePointCloud(c, request, reply); });
}

grpc::Status Client::StreamScans(const std::function<bool(v1::ScanMessage*)>& next, v1::StreamScansReply* reply,
                                 double timeout_s) {
  if (grpc::Status connected = Connect(); !connected.ok()) return connected;
  grpc::ClientContext context;
  Prepare(&context, timeout_s);
  std::unique_ptr<grpc::ClientWriter<v1::ScanMessage>> writer = stub_->StreamScans(&context, reply);
  v1::ScanMessage message;
  while (true) {
    message.Clear();
    if (!next(&message)) break;
    if (!writer->Write(message)) break;  // the stream broke: Finish says why
  }
  writer->WritesDone();
  return writer->Finish();
}

grpc::Status Client::SetObstacles(const v1::SetObstaclesRequest& request, v1::ObstaclesReply* reply) {
  return Call(false, [&](grpc::ClientContext* c) { return stub_->SetObstacles(c, request, reply); });
}

grpc::Status Client::RemoveObstacles(const std::vector<std::string>& ids, v1::ObstaclesReply* reply) {
  v1::RemoveObstaclesRequest request;
  for (const std::string& id : ids) request.add_ids(id);
  return Call(false, [&](grpc::ClientContext* c) { return stub_->RemoveObstacles(c, request, reply); });
}

grpc::Status Client::GetMapInfo(v1::MapInfo* info, uint64_t min_map_version, bool include_obstacles) {
  v1::GetMapInfoRequest request;
  request.set_min_map_version(min_map_version);
  request.set_include_obstacles(include_obstacles);
  return Call(true, [&](grpc::ClientContext* c) { return stub_->GetMapInfo(c, request, info); });
}

grpc::Status Client::SaveMap(const std::string& path, v1::SaveMapReply* reply) {
  v1::SaveMapRequest request;
  request.set_path(path);
  return Call(false, [&](grpc::ClientContext* c) { return stub_->SaveMap(c, request, reply); });
}

grpc::Status Client::LoadMap(const std::string& path, v1::LoadMapReply* reply) {
  v1::LoadMapRequest request;
  request.set_path(path);
  return Call(false, [&](grpc::ClientContext* c) { return stub_->LoadMap(c, request, reply); });
}

grpc::Status Client::ClearMap(v1::ClearMapReply* reply) {
  v1::ClearMapRequest request;
  return Call(false, [&](grpc::ClientContext* c) { return stub_->ClearMap(c, request, reply); });
}

grpc::Status Client::ClearRegion(const v1::ClearRegionRequest& request, v1::ClearRegionReply* reply) {
  return Call(false, [&](grpc::ClientContext* c) { return stub_->ClearRegion(c, request, reply); });
}

grpc::Status Client::QueryDistance(std::span<const float> points_xyz, DistanceResult* result, bool gradients,
                                   v1::Interpolation interpolation, uint64_t min_map_version,
                                   v1::UnknownPolicy unknown) {
  v1::QueryDistanceRequest request;
  request.set_unknown_policy(unknown);
  *request.mutable_points_xyz_f32() = PackFloats(points_xyz);
  request.set_interpolation(interpolation);
  request.set_want_gradients(gradients);
  request.set_min_map_version(min_map_version);
  v1::QueryDistanceReply reply;
  grpc::Status status = Call(true, [&](grpc::ClientContext* c) { return stub_->QueryDistance(c, request, &reply); });
  if (!status.ok()) return status;
  result->map_version = reply.map_version();
  result->distances_m = UnpackFloats(reply.distances_f32());
  result->gradients = UnpackFloats(reply.gradients_xyz_f32());
  result->observed = Bytes(reply.observed());
  return status;
}

grpc::Status Client::CheckSpheres(std::span<const float> spheres_xyzr, float margin_m, SphereResult* result,
                                  v1::UnknownPolicy unknown, uint64_t min_map_version) {
  v1::CheckSpheresRequest request;
  *request.mutable_spheres_xyzr_f32() = PackFloats(spheres_xyzr);
  request.set_margin_m(margin_m);
  request.set_unknown_policy(unknown);
  request.set_min_map_version(min_map_version);
  v1::CheckSpheresReply reply;
  grpc::Status status = Call(true, [&](grpc::ClientContext* c) { return stub_->CheckSpheres(c, request, &reply); });
  if (!status.ok()) return status;
  result->map_version = reply.map_version();
  result->free = Bytes(reply.free());
  result->clearances_m = UnpackFloats(reply.clearances_f32());
  result->observed = Bytes(reply.observed());
  result->free_count = reply.free_count();
  return status;
}

grpc::Status Client::GetEsdfSlice(const v1::GetEsdfSliceRequest& request, v1::EsdfSlice* slice) {
  return Call(true, [&](grpc::ClientContext* c) { return stub_->GetEsdfSlice(c, request, slice); });
}

grpc::Status Client::GetEsdfGrid(const v1::GetEsdfGridRequest& request, Grid* grid) {
  return Call(true, [&](grpc::ClientContext* c) {
    *grid = Grid{};
    std::unique_ptr<grpc::ClientReader<v1::EsdfGridChunk>> reader = stub_->GetEsdfGrid(c, request);
    v1::EsdfGridChunk chunk;
    while (reader->Read(&chunk)) {
      grid->map_version = chunk.map_version();
      grid->origin_m[0] = chunk.origin_m().x();
      grid->origin_m[1] = chunk.origin_m().y();
      grid->origin_m[2] = chunk.origin_m().z();
      grid->voxel_size_m = chunk.voxel_size_m();
      grid->size[0] = chunk.size_x();
      grid->size[1] = chunk.size_y();
      grid->size[2] = chunk.size_z();
      const std::vector<float> d = UnpackFloats(chunk.distances_f32());
      grid->distances_m.insert(grid->distances_m.end(), d.begin(), d.end());
      grid->observed.insert(grid->observed.end(), chunk.observed().begin(), chunk.observed().end());
    }
    return reader->Finish();
  });
}

grpc::Status Client::GetMesh(Mesh* mesh, uint64_t min_map_version) {
  v1::GetMeshRequest request;
  request.set_min_map_version(min_map_version);
  return Call(true, [&](grpc::ClientContext* c) {
    *mesh = Mesh{};
    std::unique_ptr<grpc::ClientReader<v1::MeshChunk>> reader = stub_->GetMesh(c, request);
    v1::MeshChunk chunk;
    while (reader->Read(&chunk)) {
      mesh->map_version = chunk.map_version();
      const std::vector<float> v = UnpackFloats(chunk.vertices_xyz_f32());
      const std::vector<float> n = UnpackFloats(chunk.normals_xyz_f32());
      mesh->vertices.insert(mesh->vertices.end(), v.begin(), v.end());
      mesh->normals.insert(mesh->normals.end(), n.begin(), n.end());
      const std::string& t = chunk.triangles_u32();
      const size_t old = mesh->triangles.size();
      mesh->triangles.resize(old + t.size() / sizeof(uint32_t));
      if (!t.empty())
        std::memcpy(mesh->triangles.data() + old, t.data(), t.size() / sizeof(uint32_t) * sizeof(uint32_t));
    }
    return reader->Finish();
  });
}

grpc::Status Client::LoadRobot(const v1::LoadRobotRequest& request, v1::LoadRobotReply* reply) {
  return Call(true, [&](grpc::ClientContext* c) { return planning_stub_->LoadRobot(c, request, reply); });
}

grpc::Status Client::GetRobotSpheres(const v1::GetRobotSpheresRequest& request, v1::GetRobotSpheresReply* reply) {
  return Call(true, [&](grpc::ClientContext* c) { return planning_stub_->GetRobotSpheres(c, request, reply); });
}

grpc::Status Client::GetLastPlan(v1::LastPlan* plan) {
  const v1::GetLastPlanRequest request;
  return Call(true, [&](grpc::ClientContext* c) { return planning_stub_->GetLastPlan(c, request, plan); });
}

grpc::Status Client::CheckStates(const v1::CheckStatesRequest& request, v1::CheckStatesReply* reply) {
  return Call(true, [&](grpc::ClientContext* c) { return planning_stub_->CheckStates(c, request, reply); });
}

grpc::Status Client::CheckMotions(const v1::CheckMotionsRequest& request, v1::CheckMotionsReply* reply) {
  return Call(true, [&](grpc::ClientContext* c) { return planning_stub_->CheckMotions(c, request, reply); });
}

grpc::Status Client::CheckTrajectory(const v1::CheckTrajectoryRequest& request, v1::CheckTrajectoryReply* reply) {
  return Call(true, [&](grpc::ClientContext* c) { return planning_stub_->CheckTrajectory(c, request, reply); });
}

grpc::Status Client::Plan(const v1::MotionPlanRequest& request, v1::MotionPlanResponse* response) {
  const double budget = request.allowed_planning_time_s() > 0 ? request.allowed_planning_time_s() : 1.0;
  return Call(
      true, [&](grpc::ClientContext* c) { return planning_stub_->Plan(c, request, response); },
      budget + options_.timeout_s);
}

grpc::Status Client::Optimize(const v1::OptimizeRequest& request, v1::OptimizeReply* reply) {
  const double budget = request.optimizer().time_limit_s() > 0 ? request.optimizer().time_limit_s() : 1.0;
  return Call(
      true, [&](grpc::ClientContext* c) { return planning_stub_->Optimize(c, request, reply); },
      budget + options_.timeout_s);
}

}  // namespace clearance::client
