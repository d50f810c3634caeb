#include "map_service.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <thread>
#include <vector>

#include "clearance/mapping/grid_sample.h"
#include "clearance/mapping/io/map_file.h"
#include "clearance/mapping/mesher.h"
#include "clearance/planning/batch_checks.h"
#include "convert.h"

namespace clearance::server {
namespace fs = std::filesystem;

bool SecretsEqual(const std::string& a, const std::string& b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  const std::string& longer = a.size() >= b.size() ? a : b;
  for (size_t i = 0; i < longer.size(); ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= x ^ y;
  }
  return diff == 0;
}

Status Authorize(const grpc::ServerContext& context, const std::string& auth_token) {
  if (auth_token.empty()) return Status::Ok();
  const auto& metadata = context.client_metadata();
  const auto it = metadata.find("authorization");
  if (it == metadata.end()) {
    return Status(StatusCode::kUnauthenticated, "missing 'authorization: Bearer <token>' metadata");
  }
  const std::string value(it->second.data(), it->second.size());
  constexpr std::string_view kBearer = "Bearer ";
  if (value.size() < kBearer.size() || value.compare(0, kBearer.size(), kBearer) != 0 ||
      !SecretsEqual(value.substr(kBearer.size()), auth_token)) {
    return Status(StatusCode::kUnauthenticated, "invalid bearer token");
  }
  return Status::Ok();
}

Deadline CallDeadline(grpc::ServerContext* context) {
  // gRPC's deadline is on the system clock; the Deadline runs on the steady one.
  const auto system_left = context->deadline() - std::chrono::system_clock::now();
  Deadline::Clock::time_point at = Deadline::Clock::time_point::max();
  if (context->deadline() < std::chrono::system_clock::time_point::max() - std::chrono::hours(24 * 365)) {
    at = Deadline::Clock::now() + std::chrono::duration_cast<Deadline::Clock::duration>(system_left);
  }
  struct Poll {
    std::mutex mutex;
    Deadline::Clock::time_point next{};
    bool cancelled{false};
  };
  auto poll = std::make_shared<Poll>();
  return Deadline::At(at, [context, poll] {
    std::lock_guard<std::mutex> lock(poll->mutex);
    if (poll->cancelled) return true;
    const auto now = Deadline::Clock::now();
    if (now < poll->next) return false;
    poll->next = now + std::chrono::milliseconds(10);
    poll->cancelled = context->IsCancelled();
    return poll->cancelled;
  });
}

Expected<std::string> ResolveMapPath(const std::string& directory, const std::string& relative) {
  if (relative.empty()) return InvalidArgument("path is empty");
  if (relative.find('\0') != std::string::npos) return InvalidArgument("path contains a NUL byte");
  const fs::path rel(relative);
  if (rel.is_absolute() || rel.has_root_name() || rel.has_root_directory()) {
    return InvalidArgument("path '" + relative + "' must be relative to the map directory, not absolute");
  }
  for (const fs::path& part : rel) {
    if (part == "..") return InvalidArgument("path '" + relative + "' must not contain '..'");
  }
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(fs::path(directory), ec);
  if (ec) return FailedPrecondition("map directory " + directory + " is not usable: " + ec.message());
  const fs::path full = fs::weakly_canonical(base / rel, ec);
  if (ec) return InvalidArgument("path '" + relative + "' cannot be resolved: " + ec.message());
  auto inside = [&base](const fs::path& p) {
    return std::mismatch(base.begin(), base.end(), p.begin(), p.end()).first == base.end();
  };
  if (!inside(full)) return InvalidArgument("path '" + relative + "' leads outside the map directory");
  // weakly_canonical resolves the links that lead somewhere; a dangling one it leaves as a name,
  // and opening it would create its target wherever it points. So every link on the way (and the
  // journal files SQLite writes beside the map) must lead to something inside the directory.
  fs::path walk = base;
  std::vector<fs::path> checks;
  for (const fs::path& part : rel) checks.push_back(walk /= part);
  for (const char* suffix : {"-journal", "-wal", "-shm"}) checks.push_back(fs::path(walk.string() + suffix));
  for (const fs::path& p : checks) {
    if (!fs::is_symlink(fs::symlink_status(p, ec))) continue;
    const fs::path target = fs::canonical(p, ec);
    if (ec || !inside(target)) {
      return InvalidArgument("path '" + relative + "': " + p.lexically_relative(base).string() +
                             " is a symbolic link that leads outside the map directory or nowhere");
    }
  }
  return full.string();
}

MapServiceImpl::MapServiceImpl(MapCore* core, const ServiceConfig& config, std::string auth_token)
    : core_(core), config_(config), auth_token_(std::move(auth_token)) {}

template <typename F>
grpc::Status MapServiceImpl::Serve(grpc::ServerContext* context, const char* rpc, F&& body) {
  return ServeRequest(context, auth_token_, rpc, std::forward<F>(body));
}

namespace {
// The bytes a reply carries per item, as the proto packs them (map_service.proto).
constexpr int64_t kDistanceReplyBytes = 4 + 1;   // distances_f32 + observed
constexpr int64_t kGradientReplyBytes = 3 * 4;   // gradients_xyz_f32
constexpr int64_t kSliceCellReplyBytes = 4 + 1;  // distances_f32 + observed
}  // namespace

Status MapServiceImpl::ReplyFits(int64_t bytes, const std::string& what, const char* remedy) const {
  constexpr int64_t kEnvelope = 256;  // the reply's other fields and protobuf's framing
  if (bytes + kEnvelope <= config_.max_message_bytes) return Status::Ok();
  return ResourceExhausted(what + " would be " + std::to_string(bytes + kEnvelope) +
                           " bytes, over service.max_message_bytes (" + std::to_string(config_.max_message_bytes) +
                           "): " + remedy);
}

Expected<std::shared_ptr<const MapSnapshot>> MapServiceImpl::Pin(uint64_t min_map_version) const {
  std::shared_ptr<const MapSnapshot> snapshot = core_->Latest();
  if (snapshot->version < min_map_version) {
    return FailedPrecondition("min_map_version " + std::to_string(min_map_version) + " is not reached: the map is at " +
                              std::to_string(snapshot->version));
  }
  return snapshot;
}

Status MapServiceImpl::Submit(grpc::ServerContext* context, Scan scan, bool wait, v1::IntegrateReply* reply) {
  CLEARANCE_ASSIGN_OR_RETURN(ScanTicket ticket, core_->SubmitScan(std::move(scan)));
  reply->set_scan_id(ticket.scan_id);
  reply->set_queued_scans(static_cast<uint32_t>(ticket.queued_after));
  if (!wait) return Status::Ok();
  if (ticket.result.wait_until(context->deadline()) != std::future_status::ready) {
    return Status(StatusCode::kDeadlineExceeded,
                  "scan " + std::to_string(ticket.scan_id) + " is queued but was not integrated within the deadline");
  }
  const Expected<ScanResult>& result = ticket.result.get();
  CLEARANCE_RETURN_IF_ERROR(result.status());
  reply->set_map_version(result->map_version);
  reply->set_points_integrated(result->points_integrated);
  reply->set_points_skipped(result->points_skipped);
  return Status::Ok();
}

grpc::Status MapServiceImpl::IntegrateDepth(grpc::ServerContext* context, const v1::IntegrateDepthRequest* request,
                                            v1::IntegrateReply* reply) {
  return Serve(context, "IntegrateDepth", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(Scan scan, ScanFromProto(*request, config_.max_points_per_scan, max_coordinate_m()));
    return Submit(context, std::move(scan), request->wait_until_integrated(), reply);
  });
}

grpc::Status MapServiceImpl::IntegratePointCloud(grpc::ServerContext* context,
                                                 const v1::IntegratePointCloudRequest* request,
                                                 v1::IntegrateReply* reply) {
  return Serve(context, "IntegratePointCloud", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(Scan scan, ScanFromProto(*request, config_.max_points_per_scan, max_coordinate_m()));
    return Submit(context, std::move(scan), request->wait_until_integrated(), reply);
  });
}

// A stream is slowed down rather than refused when the queue is full: the handler waits for
// room (gRPC's flow control then holds the client back), so a replay loses no frame. With the
// drop_oldest policy the queue never refuses and nothing waits.
grpc::Status MapServiceImpl::StreamScans(grpc::ServerContext* context, grpc::ServerReader<v1::ScanMessage>* reader,
                                         v1::StreamScansReply* reply) {
  // Reading, parsing and converting the scans (a 3 MB message each at 816 k pixels) runs below
  // the query threads, as the mapping does (background.h).
  return Serve(context, "StreamScans", [&]() -> Status {
    return RunInBackground([&]() -> Status {
      const Deadline deadline = CallDeadline(context);
      v1::ScanMessage message;
      std::deque<std::shared_future<Expected<ScanResult>>> pending;
      uint64_t received = 0, accepted = 0, rejected = 0;
      std::string first_error;
      auto reject = [&](const Status& s) {
        ++rejected;
        if (first_error.empty()) first_error = "scan " + std::to_string(received - 1) + ": " + s.ToString();
      };
      while (reader->Read(&message)) {
        ++received;
        Expected<Scan> scan = InvalidArgument("scan is empty: set depth or point_cloud");
        if (message.has_depth()) scan = ScanFromProto(message.depth(), config_.max_points_per_scan, max_coordinate_m());
        if (message.has_point_cloud()) {
          scan = ScanFromProto(message.point_cloud(), config_.max_points_per_scan, max_coordinate_m());
        }
        if (!scan.has_value()) {
          reject(scan.error());
          continue;
        }
        // A full queue is waited on (it has room as soon as the mapping thread takes the next scans,
        // so the stream keeps it fed); a scan over its work budget is refused at once.
        Expected<ScanTicket> ticket = core_->SubmitScan(std::move(*scan), deadline);
        if (ticket.has_value()) {
          ++accepted;
          pending.push_back(ticket->result);
        } else if (ticket.error().code() == StatusCode::kDeadlineExceeded ||
                   ticket.error().code() == StatusCode::kCancelled) {
          return ticket.error();  // the caller is gone or out of time: stop reading
        } else {
          reject(ticket.error());
        }
        while (!pending.empty() && pending.front().wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
          if (!pending.front().get().has_value()) {
            --accepted;
            reject(pending.front().get().error());
          }
          pending.pop_front();
        }
      }
      for (auto& p : pending) {
        if (p.wait_until(context->deadline()) != std::future_status::ready) break;
        if (!p.get().has_value()) {
          --accepted;
          reject(p.get().error());
        }
      }
      reply->set_scans_received(received);
      reply->set_scans_accepted(accepted);
      reply->set_scans_rejected(rejected);
      reply->set_first_error(first_error);
      reply->set_map_version(core_->Latest()->version);
      return Status::Ok();
    });
  });
}

grpc::Status MapServiceImpl::SetObstacles(grpc::ServerContext* context, const v1::SetObstaclesRequest* request,
                                          v1::ObstaclesReply* reply) {
  return Serve(context, "SetObstacles", [&]() -> Status {
    if (request->obstacles().empty()) return InvalidArgument("obstacles is empty");
    std::vector<std::pair<std::string, Primitive>> obstacles;
    for (int i = 0; i < request->obstacles_size(); ++i) {
      CLEARANCE_ASSIGN_OR_RETURN(
          auto o, ObstacleFromProto(request->obstacles(i), "obstacles[" + std::to_string(i) + "]", max_coordinate_m()));
      obstacles.push_back(std::move(o));
    }
    CLEARANCE_ASSIGN_OR_RETURN(uint64_t version, core_->SetObstacles(std::move(obstacles), CallDeadline(context)));
    reply->set_map_version(version);
    reply->set_obstacle_count(static_cast<uint32_t>(core_->Latest()->obstacles->size()));
    return Status::Ok();
  });
}

grpc::Status MapServiceImpl::RemoveObstacles(grpc::ServerContext* context, const v1::RemoveObstaclesRequest* request,
                                             v1::ObstaclesReply* reply) {
  return Serve(context, "RemoveObstacles", [&]() -> Status {
    if (request->ids().empty()) return InvalidArgument("ids is empty");
    std::vector<std::string> ids(request->ids().begin(), request->ids().end());
    for (size_t i = 0; i < ids.size(); ++i) {
      if (ids[i].empty()) return InvalidArgument("ids[" + std::to_string(i) + "] is empty");
    }
    CLEARANCE_ASSIGN_OR_RETURN(uint64_t version, core_->RemoveObstacles(std::move(ids), CallDeadline(context)));
    reply->set_map_version(version);
    reply->set_obstacle_count(static_cast<uint32_t>(core_->Latest()->obstacles->size()));
    return Status::Ok();
  });
}

grpc::Status MapServiceImpl::GetMapInfo(grpc::ServerContext* context, const v1::GetMapInfoRequest* request,
                                        v1::MapInfo* reply) {
  return Serve(context, "GetMapInfo", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(auto snapshot, Pin(request->min_map_version()));
    const MapCoreConfig& c = core_->config();
    const CoreStats stats = core_->stats();
    reply->set_map_version(snapshot->version);
    reply->set_voxel_size_m(snapshot->tsdf->voxel_size_m());
    reply->set_voxels_per_block_side(kVoxelsPerSide);
    reply->set_truncation_m(c.tsdf.truncation_m);
    reply->set_max_distance_m(c.esdf.max_distance_m);
    reply->set_tsdf_integrator(std::string(TsdfIntegratorTypeName(c.depth_integrator)));
    reply->set_esdf_updater(std::string(EsdfUpdaterTypeName(c.esdf_updater)));
    reply->mutable_tsdf()->set_blocks(snapshot->tsdf->num_blocks());
    reply->mutable_tsdf()->set_bytes(snapshot->tsdf->voxel_bytes());
    reply->mutable_tsdf()->set_bytes_per_voxel(sizeof(TsdfVoxel));
    reply->mutable_esdf()->set_blocks(snapshot->esdf->num_blocks());
    reply->mutable_esdf()->set_bytes(snapshot->esdf->voxel_bytes());
    reply->mutable_esdf()->set_bytes_per_voxel(sizeof(EsdfVoxel));
    if (Vec3f lo, hi; LayerBounds(*snapshot->tsdf, &lo, &hi)) {
      Vec3ToProto(lo, reply->mutable_bounds_min_m());
      Vec3ToProto(hi, reply->mutable_bounds_max_m());
    }
    reply->set_obstacle_count(static_cast<uint32_t>(snapshot->obstacles->size()));
    if (request->include_obstacles()) {
      for (const auto& [id, primitive] : snapshot->obstacles->entries()) {
        ObstacleToProto(id, primitive, reply->add_obstacles());
      }
    }
    reply->set_scans_integrated(stats.scans_integrated);
    reply->set_scans_dropped(stats.scans_dropped);
    reply->set_queued_scans(static_cast<uint32_t>(stats.queued_scans));
    reply->set_last_integrate_ms(stats.last_integrate_ms);
    reply->set_last_esdf_update_ms(stats.last_esdf_update_ms);
    reply->set_surface_sites(stats.surface_sites);
    return Status::Ok();
  });
}

grpc::Status MapServiceImpl::QueryDistance(grpc::ServerContext* context, const v1::QueryDistanceRequest* request,
                                           v1::QueryDistanceReply* reply) {
  return Serve(context, "QueryDistance", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(std::vector<Vec3f> points,
                               PointsFromBytes(request->points_xyz_f32(), "points_xyz_f32",
                                               config_.max_queries_per_batch, max_coordinate_m()));
    CLEARANCE_ASSIGN_OR_RETURN(Interpolation interpolation,
                               InterpolationFromProto(request->interpolation(), "interpolation"));
    CLEARANCE_ASSIGN_OR_RETURN(UnknownPolicy unknown,
                               UnknownPolicyFromProto(request->unknown_policy(), "unknown_policy"));
    // With gradients the reply is larger than the request.
    const size_t n = points.size();
    CLEARANCE_RETURN_IF_ERROR(ReplyFits(
        static_cast<int64_t>(n) * (kDistanceReplyBytes + (request->want_gradients() ? kGradientReplyBytes : 0)),
        "the reply to " + std::to_string(n) + " points" + (request->want_gradients() ? " with gradients" : ""),
        "split the batch"));
    CLEARANCE_ASSIGN_OR_RETURN(auto snapshot, Pin(request->min_map_version()));
    const float cap = core_->config().esdf.max_distance_m;
    std::string* distances = reply->mutable_distances_f32();
    std::string* observed = reply->mutable_observed();
    distances->resize(n * sizeof(float));
    observed->resize(n);
    std::string* gradients = request->want_gradients() ? reply->mutable_gradients_xyz_f32() : nullptr;
    if (gradients != nullptr) gradients->resize(n * 3 * sizeof(float));
    CLEARANCE_RETURN_IF_ERROR(SampleBatchInChunks(
        *snapshot->field, points, interpolation, config_.query_threads, CallDeadline(context), "QueryDistance",
        [&](size_t first, Span<const DistanceSample> samples) {
          for (size_t k = 0; k < samples.size(); ++k) {
            const size_t i = first + k;
            float d = samples[k].distance_m;
            if (samples[k].state == Observation::kUnknown)
              d = unknown == UnknownPolicy::kOccupied ? 0.0f : std::min(d, cap);
            std::memcpy(distances->data() + i * sizeof(float), &d, sizeof(float));
            (*observed)[i] = samples[k].state == Observation::kObserved ? 1 : 0;
            if (gradients != nullptr) {
              std::memcpy(gradients->data() + i * 3 * sizeof(float), samples[k].gradient_W.data(), 3 * sizeof(float));
            }
          }
        }));
    reply->set_map_version(snapshot->version);
    return Status::Ok();
  });
}

grpc::Status MapServiceImpl::CheckSpheres(grpc::ServerContext* context, const v1::CheckSpheresRequest* request,
                                          v1::CheckSpheresReply* reply) {
  return Serve(context, "CheckSpheres", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(std::vector<Sphere> spheres,
                               SpheresFromBytes(request->spheres_xyzr_f32(), "spheres_xyzr_f32",
                                                config_.max_queries_per_batch, max_coordinate_m()));
    if (!std::isfinite(request->margin_m())) return InvalidArgument("margin_m is not finite");
    CLEARANCE_ASSIGN_OR_RETURN(UnknownPolicy unknown,
                               UnknownPolicyFromProto(request->unknown_policy(), "unknown_policy"));
    CLEARANCE_ASSIGN_OR_RETURN(Interpolation interpolation,
                               InterpolationFromProto(request->interpolation(), "interpolation"));
    CLEARANCE_ASSIGN_OR_RETURN(auto snapshot, Pin(request->min_map_version()));
    const size_t n = spheres.size();
    std::string* free = reply->mutable_free();
    std::string* clearances = reply->mutable_clearances_f32();
    std::string* observed = reply->mutable_observed();
    free->resize(n);
    observed->resize(n);
    clearances->resize(n * sizeof(float));
    std::atomic<uint32_t> free_count{0};
    const float margin = static_cast<float>(request->margin_m());
    CLEARANCE_RETURN_IF_ERROR(CheckSpheresInChunks(
        *snapshot->field, spheres, margin, unknown, interpolation, config_.query_threads, CallDeadline(context),
        "CheckSpheres", [&](size_t first, Span<const SphereCheck> checks) {
          uint32_t count = 0;
          for (size_t k = 0; k < checks.size(); ++k) {
            const size_t i = first + k;
            (*free)[i] = checks[k].free ? 1 : 0;
            count += checks[k].free ? 1 : 0;
            (*observed)[i] = checks[k].state == Observation::kObserved ? 1 : 0;
            std::memcpy(clearances->data() + i * sizeof(float), &checks[k].clearance_m, sizeof(float));
          }
          free_count += count;
        }));
    reply->set_free_count(free_count.load());
    reply->set_map_version(snapshot->version);
    return Status::Ok();
  });
}

grpc::Status MapServiceImpl::GetEsdfGrid(grpc::ServerContext* context, const v1::GetEsdfGridRequest* request,
                                         grpc::ServerWriter<v1::EsdfGridChunk>* writer) {
  return Serve(context, "GetEsdfGrid", [&]() -> Status {
    if (!request->has_box()) return InvalidArgument("box is missing");
    CLEARANCE_ASSIGN_OR_RETURN(Region box, BoxFromProto(request->box(), "box", max_coordinate_m()));
    CLEARANCE_ASSIGN_OR_RETURN(auto snapshot, Pin(request->min_map_version()));
    CLEARANCE_ASSIGN_OR_RETURN(VoxelGrid grid, GridInBox(box, snapshot->esdf->voxel_size_m(), config_.max_grid_values,
                                                         "service.max_grid_values"));
    const Deadline deadline = CallDeadline(context);
    const int64_t per_chunk = request->max_values_per_chunk() == 0 ? (1 << 20) : request->max_values_per_chunk();
    const int64_t slices_per_chunk = std::max<int64_t>(1, per_chunk / (grid.nx * grid.ny));
    for (int64_t z0 = 0; z0 < grid.nz; z0 += slices_per_chunk) {
      const int64_t z1 = std::min(grid.nz, z0 + slices_per_chunk);
      v1::EsdfGridChunk chunk;
      chunk.set_map_version(snapshot->version);
      Vec3ToProto(grid.origin_m(), chunk.mutable_origin_m());
      chunk.set_voxel_size_m(grid.voxel_size_m);
      chunk.set_size_x(grid.nx);
      chunk.set_size_y(grid.ny);
      chunk.set_size_z(grid.nz);
      chunk.set_z_begin(z0);
      chunk.set_z_end(z1);
      const size_t cells = static_cast<size_t>((z1 - z0) * grid.nx * grid.ny);
      std::string* d = chunk.mutable_distances_f32();
      std::string* o = chunk.mutable_observed();
      d->resize(cells * sizeof(float));
      o->resize(cells);
      CLEARANCE_RETURN_IF_ERROR(SampleGrid(*snapshot->field, grid, z0, z1, deadline, d->data(), o->data()));
      if (!writer->Write(chunk)) return Status(StatusCode::kCancelled, "the client stopped reading");
    }
    return Status::Ok();
  });
}

grpc::Status MapServiceImpl::GetEsdfSlice(grpc::ServerContext* context, const v1::GetEsdfSliceRequest* request,
                                          v1::EsdfSlice* reply) {
  return Serve(context, "GetEsdfSlice", [&]() -> Status {
    if (!std::isfinite(request->z_m())) return InvalidArgument("z_m is not finite");
    // Checked as the float32 it is used as: 1e-300 is 0 there, 1e39 infinite.
    const float resolution = static_cast<float>(request->resolution_m());
    if (!std::isfinite(resolution) || resolution < 0.0f || (request->resolution_m() > 0.0 && resolution < 1e-4f)) {
      return InvalidArgument("resolution_m must be 0 (the voxel size) or in [1e-4, 3.4e38] m, got " +
                             std::to_string(request->resolution_m()));
    }
    if (!(std::abs(static_cast<float>(request->z_m())) <= max_coordinate_m())) {
      return InvalidArgument("z_m = " + std::to_string(request->z_m()) + " is outside the map's range ±" +
                             std::to_string(max_coordinate_m()) + " m");
    }
    CLEARANCE_ASSIGN_OR_RETURN(Interpolation interpolation,
                               InterpolationFromProto(request->interpolation(), "interpolation"));
    CLEARANCE_ASSIGN_OR_RETURN(auto snapshot, Pin(request->min_map_version()));
    Vec3f lo, hi;
    if (request->has_bounds()) {
      v1::Box b = request->bounds();
      b.mutable_min_m()->set_z(0.0);
      b.mutable_max_m()->set_z(1.0);
      CLEARANCE_ASSIGN_OR_RETURN(Region r, BoxFromProto(b, "bounds", max_coordinate_m()));
      lo = r.min_m;
      hi = r.max_m;
    } else if (!LayerBounds(*snapshot->tsdf, &lo, &hi)) {
      return FailedPrecondition("the map is empty: give bounds for the slice");
    }
    CLEARANCE_ASSIGN_OR_RETURN(const SliceGrid slice,
                               SliceInBounds(lo, hi, static_cast<float>(request->z_m()),
                                             resolution > 0.0f ? resolution : snapshot->tsdf->voxel_size_m(),
                                             config_.max_grid_values, "service.max_grid_values"));
    const size_t cells = static_cast<size_t>(slice.width * slice.height);
    CLEARANCE_RETURN_IF_ERROR(
        ReplyFits(static_cast<int64_t>(cells) * kSliceCellReplyBytes,
                  "a slice of " + std::to_string(slice.width) + " x " + std::to_string(slice.height) + " cells",
                  "coarsen resolution_m or narrow the bounds"));
    reply->set_map_version(snapshot->version);
    Vec3ToProto(slice.origin_m, reply->mutable_origin_m());
    reply->set_resolution_m(slice.resolution_m);
    reply->set_width(slice.width);
    reply->set_height(slice.height);
    std::string* d = reply->mutable_distances_f32();
    std::string* o = reply->mutable_observed();
    d->resize(cells * sizeof(float));
    o->resize(cells);
    CLEARANCE_RETURN_IF_ERROR(
        SampleSlice(*snapshot->field, slice, interpolation, CallDeadline(context), d->data(), o->data()));
    return Status::Ok();
  });
}

grpc::Status MapServiceImpl::GetMesh(grpc::ServerContext* context, const v1::GetMeshRequest* request,
                                     grpc::ServerWriter<v1::MeshChunk>* writer) {
  return Serve(context, "GetMesh", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(auto snapshot, Pin(request->min_map_version()));
    const Deadline deadline = CallDeadline(context);
    TriangleMesh mesh;
    CLEARANCE_RETURN_IF_ERROR(RunInBackground([&]() -> Status {
      TsdfMesher mesher(core_->config().mesher);
      CLEARANCE_RETURN_IF_ERROR(mesher.Rebuild(*snapshot->tsdf, deadline));
      CLEARANCE_RETURN_IF_ERROR(deadline.Check("GetMesh"));
      mesh = mesher.Extract();
      return Status::Ok();
    }));
    const size_t per_chunk = request->max_vertices_per_chunk() == 0 ? 65536 : request->max_vertices_per_chunk();
    const size_t nv = mesh.vertices.size(), nt = mesh.triangles.size();
    size_t v = 0, t = 0;
    do {
      v1::MeshChunk chunk;
      chunk.set_map_version(snapshot->version);
      chunk.set_total_vertices(nv);
      chunk.set_total_triangles(nt);
      const size_t vend = std::min(nv, v + per_chunk);
      for (; v < vend; ++v) {
        AppendFloats(mesh.vertices[v].data(), 3, chunk.mutable_vertices_xyz_f32());
        if (mesh.normals.size() == nv) AppendFloats(mesh.normals[v].data(), 3, chunk.mutable_normals_xyz_f32());
      }
      if (v == nv) {
        const size_t tend = std::min(nt, t + per_chunk);
        std::string* tri = chunk.mutable_triangles_u32();
        tri->resize((tend - t) * 3 * sizeof(uint32_t));
        for (size_t i = 0; t < tend; ++t, ++i) {
          const uint32_t idx[3] = {static_cast<uint32_t>(mesh.triangles[t][0]),
                                   static_cast<uint32_t>(mesh.triangles[t][1]),
                                   static_cast<uint32_t>(mesh.triangles[t][2])};
          std::memcpy(tri->data() + i * sizeof(idx), idx, sizeof(idx));
        }
      }
      CLEARANCE_RETURN_IF_ERROR(deadline.Check("GetMesh"));
      if (!writer->Write(chunk)) return Status(StatusCode::kCancelled, "the client stopped reading");
    } while (v < nv || t < nt);
    return Status::Ok();
  });
}

grpc::Status MapServiceImpl::SaveMap(grpc::ServerContext* context, const v1::SaveMapRequest* request,
                                     v1::SaveMapReply* reply) {
  return Serve(context, "SaveMap", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(std::string path, ResolveMapPath(config_.map_directory, request->path()));
    std::error_code ec;
    fs::create_directories(fs::path(path).parent_path(), ec);
    CLEARANCE_ASSIGN_OR_RETURN(io::MapSaveReport report, RunInBackground([&] { return core_->Save(path); }));
    reply->set_map_version(report.map_version);
    reply->set_blocks_written(report.blocks_written);
    reply->set_blocks_deleted(report.blocks_deleted);
    reply->set_save_ms(report.save_ms);
    return Status::Ok();
  });
}

grpc::Status MapServiceImpl::LoadMap(grpc::ServerContext* context, const v1::LoadMapRequest* request,
                                     v1::LoadMapReply* reply) {
  return Serve(context, "LoadMap", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(std::string path, ResolveMapPath(config_.map_directory, request->path()));
    CLEARANCE_ASSIGN_OR_RETURN(io::LoadedMap map, io::LoadMapFile(path));
    const size_t blocks = map.tsdf->num_blocks();
    CLEARANCE_ASSIGN_OR_RETURN(uint64_t version, core_->Replace(std::move(map), CallDeadline(context)));
    reply->set_map_version(version);
    reply->set_blocks(blocks);
    return Status::Ok();
  });
}

grpc::Status MapServiceImpl::ClearMap(grpc::ServerContext* context, const v1::ClearMapRequest*,
                                      v1::ClearMapReply* reply) {
  return Serve(context, "ClearMap", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(uint64_t version, core_->ClearMap(CallDeadline(context)));
    reply->set_map_version(version);
    return Status::Ok();
  });
}

grpc::Status MapServiceImpl::ClearRegion(grpc::ServerContext* context, const v1::ClearRegionRequest* request,
                                         v1::ClearRegionReply* reply) {
  return Serve(context, "ClearRegion", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(Region region, RegionFromProto(*request, max_coordinate_m()));
    CLEARANCE_ASSIGN_OR_RETURN(ClearTo to, ClearToFromProto(request->clear_to(), "clear_to"));
    CLEARANCE_ASSIGN_OR_RETURN(auto result, core_->ClearRegion(region, to, CallDeadline(context)));
    reply->set_map_version(result.first);
    reply->set_voxels_changed(result.second);
    return Status::Ok();
  });
}

}  // namespace clearance::server
