#include "map_core.h"

#include <octomap/OcTree.h>

#include <algorithm>
#include <chrono>
#include <string>

#include "background.h"
#include "clearance/mapping/occupancy/octree_checkers.h"

namespace clearance::server {

Expected<QueueFullPolicy> ParseQueueFullPolicy(std::string_view name) {
  if (name == "reject") return QueueFullPolicy::kReject;
  if (name == "drop_oldest") return QueueFullPolicy::kDropOldest;
  return InvalidArgument("unknown queue_full_policy '" + std::string(name) + "' (expected reject or drop_oldest)");
}

std::string_view QueueFullPolicyName(QueueFullPolicy policy) {
  return policy == QueueFullPolicy::kReject ? "reject" : "drop_oldest";
}

Status MapCoreConfig::Validate() const {
  CLEARANCE_RETURN_IF_ERROR(MapperConfig::Validate());
  if (Status s = mesher.Validate(); !s.ok()) return InvalidArgument("mesher." + s.message());
  if (scan_queue_capacity < 1) {
    return InvalidArgument("map.scan_queue_capacity must be >= 1, got " + std::to_string(scan_queue_capacity));
  }
  if (max_scans_per_update < 1) {
    return InvalidArgument("map.max_scans_per_update must be >= 1, got " + std::to_string(max_scans_per_update));
  }
  occupancy::OccupancyConfig o = occupancy;
  if (o.resolution_m == 0.0f) o.resolution_m = voxel_size_m;
  if (Status s = o.Validate(); !s.ok()) return InvalidArgument("occupancy." + s.message());
  return Status::Ok();
}

MapCore::MapCore(const MapCoreConfig& config) : config_(config) {}

Expected<std::unique_ptr<MapCore>> MapCore::Create(const MapCoreConfig& config) {
  CLEARANCE_RETURN_IF_ERROR(config.Validate());
  std::unique_ptr<MapCore> core(new MapCore(config));
  CLEARANCE_ASSIGN_OR_RETURN(core->mapper_, Mapper::Create(config.mapper()));
  CLEARANCE_RETURN_IF_ERROR(core->ResetOccupancy());
  core->PublishLocked();  // version 1: the empty map
  core->occupancy_version_ = 1;
  core->thread_ = std::thread([c = core.get()] { c->Loop(); });
  return core;
}

MapCore::~MapCore() { Shutdown(); }

void MapCore::Shutdown() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  room_.notify_all();
  if (thread_.joinable()) thread_.join();
}

Expected<ScanTicket> MapCore::SubmitScan(Scan scan) { return Submit(std::move(scan), nullptr); }

Expected<ScanTicket> MapCore::SubmitScan(Scan scan, const Deadline& wait_for_room) {
  return Submit(std::move(scan), &wait_for_room);
}

Expected<ScanTicket> MapCore::Submit(Scan scan, const Deadline* wait_for_room) {
  // The scan's work is bounded before it is queued, so that a caller that does not wait hears of it.
  CLEARANCE_RETURN_IF_ERROR(mapper_->CheckBudget(scan));
  ScanTicket ticket;
  std::shared_ptr<std::promise<Expected<ScanResult>>> dropped;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    const auto full = [&] { return queued_scans_ >= static_cast<size_t>(config_.scan_queue_capacity); };
    if (wait_for_room != nullptr && config_.queue_full_policy == QueueFullPolicy::kReject) {
      // In slices, so that a cancelled caller stops waiting too.
      while (!stopping_ && full()) {
        if (wait_for_room->Expired()) return wait_for_room->Check("waiting for room in the scan queue");
        room_.wait_until(lock, std::min(wait_for_room->at(), Deadline::Clock::now() + std::chrono::milliseconds(20)));
      }
    }
    if (stopping_) return Status(StatusCode::kUnavailable, "the daemon is shutting down; scan refused");
    if (full()) {
      if (config_.queue_full_policy == QueueFullPolicy::kReject) {
        return ResourceExhausted("scan queue is full (" + std::to_string(config_.scan_queue_capacity) +
                                 " scans waiting; map.scan_queue_capacity); retry later");
      }
      for (auto it = queue_.begin(); it != queue_.end(); ++it) {
        if (auto* s = std::get_if<ScanCommand>(&*it)) {
          dropped = std::move(s->done);
          queue_.erase(it);
          --queued_scans_;
          ++stats_.scans_dropped;
          break;
        }
      }
    }
    ScanCommand command{std::move(scan), next_scan_id_++, std::make_shared<std::promise<Expected<ScanResult>>>()};
    ticket.scan_id = command.id;
    ticket.result = command.done->get_future().share();
    queue_.push_back(std::move(command));
    ++queued_scans_;
    ticket.queued_after = queued_scans_;
  }
  if (dropped) dropped->set_value(Status(StatusCode::kAborted, "scan dropped from a full queue (drop_oldest policy)"));
  wake_.notify_one();
  return ticket;
}

Expected<std::pair<uint64_t, size_t>> MapCore::RunControl(std::function<Status(uint64_t*)> apply,
                                                          const Deadline& deadline) {
  auto done = std::make_shared<std::promise<Expected<std::pair<uint64_t, size_t>>>>();
  auto future = done->get_future();
  auto abandoned = std::make_shared<std::atomic<bool>>(false);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return Status(StatusCode::kUnavailable, "the daemon is shutting down");
    queue_.push_back(Control{std::move(apply), std::move(done), deadline.TimeOnly(), abandoned});
  }
  wake_.notify_one();
  // Wait in slices so that a cancelled call stops waiting too; a command that has not started by
  // then is dropped by the mapping thread.
  while (future.wait_for(std::chrono::milliseconds(20)) != std::future_status::ready) {
    if (deadline.Expired()) {
      abandoned->store(true);
      return deadline.Check("the map command (it is dropped unless the mapping thread had started it)");
    }
  }
  return future.get();
}

Expected<uint64_t> MapCore::SetObstacles(std::vector<std::pair<std::string, Primitive>> obstacles,
                                         const Deadline& deadline) {
  CLEARANCE_ASSIGN_OR_RETURN(auto result, RunControl(
                                              [this, obstacles = std::move(obstacles)](uint64_t*) -> Status {
                                                KnownObstacles next = obstacles_;  // all or nothing
                                                for (const auto& [id, primitive] : obstacles)
                                                  CLEARANCE_RETURN_IF_ERROR(next.Set(id, primitive));
                                                obstacles_ = std::move(next);
                                                return Status::Ok();
                                              },
                                              deadline));
  return result.first;
}

Expected<uint64_t> MapCore::RemoveObstacles(std::vector<std::string> ids, const Deadline& deadline) {
  CLEARANCE_ASSIGN_OR_RETURN(auto result, RunControl(
                                              [this, ids = std::move(ids)](uint64_t*) -> Status {
                                                KnownObstacles next = obstacles_;
                                                for (size_t i = 0; i < ids.size(); ++i) {
                                                  if (Status s = next.Remove(ids[i]); !s.ok())
                                                    return NotFound("ids[" + std::to_string(i) + "]: " + s.message());
                                                }
                                                obstacles_ = std::move(next);
                                                return Status::Ok();
                                              },
                                              deadline));
  return result.first;
}

Expected<uint64_t> MapCore::ClearMap(const Deadline& deadline) {
  CLEARANCE_ASSIGN_OR_RETURN(auto result, RunControl(
                                              [this](uint64_t*) -> Status {
                                                CLEARANCE_RETURN_IF_ERROR(mapper_->Clear());
                                                CLEARANCE_RETURN_IF_ERROR(ResetOccupancy());
                                                std::lock_guard<std::mutex> lock(mutex_);
                                                stats_.surface_sites = 0;
                                                return Status::Ok();
                                              },
                                              deadline));
  return result.first;
}

Expected<std::pair<uint64_t, size_t>> MapCore::ClearRegion(const Region& region, ClearTo clear_to,
                                                           const Deadline& deadline) {
  CLEARANCE_RETURN_IF_ERROR(region.Validate());
  return RunControl(
      [this, region, clear_to](uint64_t* changed) -> Status {
        CLEARANCE_ASSIGN_OR_RETURN(ClearRegionReport report, mapper_->ClearRegion(region, clear_to));
        *changed = report.voxels_changed;
        return UpdateEsdf(/*sweep=*/true);  // what was cleared goes now
      },
      deadline);
}

Expected<uint64_t> MapCore::Replace(io::LoadedMap map, const Deadline& deadline) {
  if (map.tsdf == nullptr || map.esdf == nullptr) return InvalidArgument("loaded map has no layers");
  if (map.tsdf->voxel_size_m() != config_.voxel_size_m || map.esdf->voxel_size_m() != config_.voxel_size_m) {
    return FailedPrecondition("the map file's voxel size " + std::to_string(map.tsdf->voxel_size_m()) +
                              " m is not the daemon's map.voxel_size_m " + std::to_string(config_.voxel_size_m) + " m");
  }
  auto shared = std::make_shared<io::LoadedMap>(std::move(map));
  CLEARANCE_ASSIGN_OR_RETURN(auto result,
                             RunControl(
                                 [this, shared](uint64_t*) -> Status {
                                   CLEARANCE_RETURN_IF_ERROR(mapper_->Replace(
                                       std::move(shared->tsdf), std::move(shared->esdf), shared->max_distance_m));
                                   obstacles_ = std::move(shared->obstacles);
                                   return ResetOccupancy();  // map files hold no occupancy map
                                 },
                                 deadline));
  return result.first;
}

Expected<io::MapSaveReport> MapCore::Save(const std::string& path) {
  std::lock_guard<std::mutex> lock(save_mutex_);
  return writer_.Save(path, Latest(), config_.esdf.max_distance_m);
}

Status MapCore::ResetOccupancy() {
  std::lock_guard<std::mutex> lock(occupancy_mutex_);
  if (!config_.occupancy_enabled) return Status::Ok();
  occupancy::OccupancyConfig c = config_.occupancy;
  if (c.resolution_m == 0.0f) c.resolution_m = config_.voxel_size_m;
  CLEARANCE_ASSIGN_OR_RETURN(occupancy_, occupancy::OccupancyMap::Create(c));
  occupancy_version_ = version_ + 1;  // the publication that follows this change
  return Status::Ok();
}

Expected<std::shared_ptr<const OccupancyView>> MapCore::LatestOccupancy() const {
  std::lock_guard<std::mutex> lock(occupancy_mutex_);
  if (occupancy_ == nullptr) {
    return FailedPrecondition("the daemon keeps no occupancy map: start it with map.occupancy_enabled: true");
  }
  if (occupancy_view_ == nullptr || occupancy_view_->map_version != occupancy_version_) {
    auto view = std::make_shared<OccupancyView>();
    view->map_version = occupancy_version_;
    auto tree = std::make_shared<octomap::OcTree>(occupancy_->tree());
    view->tree = tree;
    view->checker = std::make_shared<occupancy::FclOctreeSphereChecker>(tree);
    view->num_leaves = tree->getNumLeafNodes();
    occupancy_view_ = std::move(view);
  }
  return occupancy_view_;
}

CoreStats MapCore::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  CoreStats s = stats_;
  s.queued_scans = queued_scans_;
  return s;
}

uint64_t MapCore::PublishLocked() {
  ++version_;
  Status s = snapshots_.Publish(mapper_->Snapshot(version_, obstacles_));
  CLEARANCE_CHECK(s.ok());  // versions only grow: the writer is the only publisher
  return version_;
}

Status MapCore::UpdateEsdf(bool sweep) {
  if (!mapper_->pending() && !(sweep && mapper_->stale())) return Status::Ok();
  CLEARANCE_ASSIGN_OR_RETURN(EsdfUpdateReport report, sweep ? mapper_->SweepEsdf() : mapper_->UpdateEsdf());
  std::lock_guard<std::mutex> lock(mutex_);
  stats_.last_esdf_update_ms = report.update_ms;
  stats_.surface_sites = report.sites;
  return Status::Ok();
}

void MapCore::IntegrateScans(std::vector<ScanCommand> scans, bool kept_up) {
  std::vector<Expected<ScanResult>> results;
  results.reserve(scans.size());
  double integrate_ms = 0.0;
  for (ScanCommand& command : scans) {
    Expected<IntegrationReport> report = mapper_->Integrate(command.scan);
    if (!report.has_value()) {
      results.push_back(report.error());
      continue;
    }
    integrate_ms += report->integrate_ms;
    results.push_back(ScanResult{0, report->points_integrated, report->skipped_points()});
  }
  // Scans that were waited for (the mapping keeps up) are swept in. While scans queue up behind
  // the updates, the incremental updater may put removals off (EsdfConfig::Incremental); the
  // update after which none waits sweeps before it publishes, so the version these scans' callers
  // hear of once the mapping has caught up is the batch's.
  Status esdf = UpdateEsdf(kept_up);
  if (esdf.ok() && mapper_->stale()) {
    bool caught_up = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      caught_up = queue_.empty();
    }
    if (caught_up) esdf = UpdateEsdf(/*sweep=*/true);
  }
  uint64_t version = 0;
  {
    // The OctoMap gets the same scans; published under its lock so that a copy names its version.
    std::lock_guard<std::mutex> lock(occupancy_mutex_);
    if (occupancy_ != nullptr) {
      for (size_t i = 0; i < scans.size(); ++i) {
        if (!results[i].has_value()) continue;
        const Scan& scan = scans[i].scan;
        Expected<occupancy::OccupancyInsertReport> r =
            scan.is_depth ? occupancy_->InsertDepth(scan.depth, scan.camera, scan.T_W_S)
                          : occupancy_->InsertPoints(scan.cloud, scan.T_W_S);
        if (!r.has_value()) results[i] = r.error();
      }
    }
    version = PublishLocked();
    occupancy_version_ = version;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& r : results) (r.has_value() ? stats_.scans_integrated : stats_.scans_failed)++;
    stats_.last_integrate_ms = integrate_ms / static_cast<double>(scans.size());
  }
  for (size_t i = 0; i < scans.size(); ++i) {
    if (results[i].has_value() && !esdf.ok()) results[i] = esdf;
    if (results[i].has_value()) results[i]->map_version = version;
    scans[i].done->set_value(std::move(results[i]));
  }
}

void MapCore::Loop() {
  BecomeBackgroundThread("clr-map");  // the queries come first (background.h)
  size_t held = 0;                    // replaced map versions queries still held when last looked at (SnapshotStore)
  while (true) {
    std::vector<ScanCommand> scans;
    std::optional<Control> control;
    bool kept_up = false;  // the queue was empty when the last work ended: these scans were waited for
    {
      std::unique_lock<std::mutex> lock(mutex_);
      const auto woken = [&] { return stopping_ || !queue_.empty(); };
      kept_up = queue_.empty();
      // Idle: once a second while queries hold replaced versions, free those they let go of.
      if (held == 0) {
        wake_.wait(lock, woken);
      } else if (!wake_.wait_for(lock, std::chrono::seconds(1), woken)) {
        lock.unlock();
        held = snapshots_.Reclaim();
        continue;
      }
      held = 1;                    // the work below may publish: look again once idle
      if (queue_.empty()) return;  // stopping and drained
      // Consecutive scans are fused before one ESDF update; a control command runs alone.
      while (!queue_.empty() && std::holds_alternative<ScanCommand>(queue_.front()) &&
             scans.size() < static_cast<size_t>(config_.max_scans_per_update)) {
        scans.push_back(std::move(std::get<ScanCommand>(queue_.front())));
        queue_.pop_front();
        --queued_scans_;
      }
      if (scans.empty()) {
        control = std::move(std::get<Control>(queue_.front()));
        queue_.pop_front();
      }
    }
    if (!scans.empty()) {
      room_.notify_all();
      IntegrateScans(std::move(scans), kept_up);
      continue;
    }
    uint64_t changed = 0;
    if (control->abandoned->load() || control->deadline.Expired()) {
      control->done->set_value(Status(StatusCode::kDeadlineExceeded,
                                      "the map command was dropped: it waited in the queue until its caller gave up"));
      continue;
    }
    Status s = control->apply(&changed);
    if (!s.ok()) {
      control->done->set_value(s);
      continue;
    }
    control->done->set_value(std::make_pair(PublishLocked(), static_cast<size_t>(changed)));
  }
}

}  // namespace clearance::server
