#pragma once

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include "clearance/mapping/deadline.h"
#include "clearance/mapping/esdf_integrator.h"
#include "clearance/mapping/io/map_file.h"
#include "clearance/mapping/known_obstacles.h"
#include "clearance/mapping/map_snapshot.h"
#include "clearance/mapping/mapper.h"
#include "clearance/mapping/mesher.h"
#include "clearance/mapping/occupancy/occupancy_map.h"
#include "clearance/mapping/sphere_check.h"
#include "clearance/mapping/region.h"
#include "clearance/mapping/tsdf_integrator.h"

namespace clearance::server {

/// What happens to a scan that arrives while the queue is full.
enum class QueueFullPolicy {
  kReject,      // refuse it (RESOURCE_EXHAUSTED)
  kDropOldest,  // drop the oldest queued scan (counted) and queue this one
};
Expected<QueueFullPolicy> ParseQueueFullPolicy(std::string_view name);
std::string_view QueueFullPolicyName(QueueFullPolicy policy);

/// Every parameter of the map the daemon keeps: the Mapper's (map, tsdf, esdf) and the queue's,
/// mesher's and occupancy map's around it.
struct MapCoreConfig : MapperConfig {
  MesherConfig mesher;                                          // GetMesh extraction
  int scan_queue_capacity{8};                                   // scans waiting at most; >= 1
  QueueFullPolicy queue_full_policy{QueueFullPolicy::kReject};  // a scan beyond capacity
  int max_scans_per_update{8};                 // queued scans fused before one ESDF update and publication; >= 1
  bool occupancy_enabled{false};               // also keep an OctoMap of the same scans (the occupancy checker)
  occupancy::OccupancyConfig occupancy{0.0f};  // its parameters; resolution_m 0 = voxel_size_m

  Status Validate() const;
  const MapperConfig& mapper() const { return *this; }
};

/// One scan as the service received it, already validated and converted.
struct Scan : SensorScan {
  std::string sensor_id;
  int64_t stamp_ns{0};
};

/// The outcome of one integrated scan.
struct ScanResult {
  uint64_t map_version{0};  // first published version that contains it
  size_t points_integrated{0};
  size_t points_skipped{0};
};

/// A queued scan's receipt: its sequence number and its eventual result.
struct ScanTicket {
  uint64_t scan_id{0};
  size_t queued_after{0};  // scans waiting after this one was queued
  std::shared_future<Expected<ScanResult>> result;
};

/// Counters for GetMapInfo.
struct CoreStats {
  uint64_t scans_integrated{0};
  uint64_t scans_failed{0};
  uint64_t scans_dropped{0};
  size_t queued_scans{0};
  double last_integrate_ms{0.0};
  double last_esdf_update_ms{0.0};
  uint64_t surface_sites{0};
};

/// The occupancy map at one version, for the occupancy checker: a copy of the OctoMap and FCL's
/// view of it. Immutable; thread-safe.
struct OccupancyView {
  uint64_t map_version{0};  // the published map version whose scans it holds
  std::shared_ptr<const octomap::OcTree> tree;
  std::shared_ptr<const SphereChecker> checker;  // FclOctreeSphereChecker over `tree`
  size_t num_leaves{0};
};

/// The map the daemon owns: one mapping thread takes commands from a queue (scans, obstacle
/// changes, clears, loads), applies them in order, updates the ESDF and publishes a snapshot;
/// readers use Latest() and never wait for the writer. Thread-safe.
class MapCore {
 public:
  static Expected<std::unique_ptr<MapCore>> Create(const MapCoreConfig& config);
  ~MapCore();  // drains the queue, then stops the mapping thread
  MapCore(const MapCore&) = delete;
  MapCore& operator=(const MapCore&) = delete;

  /// Queues a scan. RESOURCE_EXHAUSTED when the queue is full (policy kReject) or when the scan
  /// could touch more than tsdf.max_blocks_per_scan blocks; UNAVAILABLE after Shutdown.
  Expected<ScanTicket> SubmitScan(Scan scan);
  /// The same, but while the queue is full (policy kReject) waits for room until `wait_for_room`
  /// expires (DEADLINE_EXCEEDED or CANCELLED then, naming the queue). A stream fed this way keeps
  /// the queue full while the mapping thread works, so that its scans are fused in batches.
  Expected<ScanTicket> SubmitScan(Scan scan, const Deadline& wait_for_room);
  /// These wait until the mapping thread has applied them and return the version that holds
  /// the change. Nothing changes when they fail. A command still queued when `deadline` passes
  /// is dropped, not run (DEADLINE_EXCEEDED or CANCELLED), and the caller stops waiting then.
  Expected<uint64_t> SetObstacles(std::vector<std::pair<std::string, Primitive>> obstacles,
                                  const Deadline& deadline = Deadline::Never());
  Expected<uint64_t> RemoveObstacles(std::vector<std::string> ids, const Deadline& deadline = Deadline::Never());
  Expected<uint64_t> ClearMap(const Deadline& deadline = Deadline::Never());
  Expected<std::pair<uint64_t, size_t>> ClearRegion(const Region& region, ClearTo clear_to,
                                                    const Deadline& deadline = Deadline::Never());
  /// Replaces the map with a loaded one (read by the caller, not the mapping thread). Its voxel
  /// size must be the daemon's (FAILED_PRECONDITION otherwise).
  Expected<uint64_t> Replace(io::LoadedMap map, const Deadline& deadline = Deadline::Never());

  /// Saves the latest snapshot. One save at a time; concurrent callers wait their turn.
  Expected<io::MapSaveReport> Save(const std::string& path);

  /// The latest published snapshot (never null after Create).
  std::shared_ptr<const MapSnapshot> Latest() const { return snapshots_.Latest(); }
  /// The occupancy map of the latest scans (copied once per version, when first asked for).
  /// FAILED_PRECONDITION when occupancy_enabled is off. Known obstacles are not part of it.
  Expected<std::shared_ptr<const OccupancyView>> LatestOccupancy() const;
  CoreStats stats() const;
  const MapCoreConfig& config() const { return config_; }

  /// Refuses new commands, applies those queued, stops the mapping thread. Idempotent.
  void Shutdown();

 private:
  struct ScanCommand {
    Scan scan;
    uint64_t id{0};
    std::shared_ptr<std::promise<Expected<ScanResult>>> done;
  };
  struct Control {
    std::function<Status(uint64_t* changed_voxels)> apply;  // runs on the mapping thread
    std::shared_ptr<std::promise<Expected<std::pair<uint64_t, size_t>>>> done;
    // Past the caller's deadline (its time only: the caller's RPC context may be gone by then),
    // or once the caller stopped waiting, the command is dropped.
    Deadline deadline;
    std::shared_ptr<std::atomic<bool>> abandoned;
  };
  using Command = std::variant<ScanCommand, Control>;

  explicit MapCore(const MapCoreConfig& config);
  // wait_for_room: null for SubmitScan(Scan).
  Expected<ScanTicket> Submit(Scan scan, const Deadline* wait_for_room);
  Expected<std::pair<uint64_t, size_t>> RunControl(std::function<Status(uint64_t*)> apply, const Deadline& deadline);
  void Loop();
  // Mapping thread only.
  // kept_up: the queue was empty when these came (the ESDF update then sweeps).
  void IntegrateScans(std::vector<ScanCommand> scans, bool kept_up);
  // sweep: Mapper::SweepEsdf, else Mapper::UpdateEsdf.
  Status UpdateEsdf(bool sweep = false);
  uint64_t PublishLocked();
  Status ResetOccupancy();  // a new, empty OctoMap (when enabled)

  MapCoreConfig config_;
  // Owned by the mapping thread after Create.
  std::unique_ptr<Mapper> mapper_;
  KnownObstacles obstacles_;
  uint64_t version_{0};

  SnapshotStore snapshots_;

  // The OctoMap: written by the mapping thread, copied by LatestOccupancy, both under the mutex.
  mutable std::mutex occupancy_mutex_;
  std::unique_ptr<occupancy::OccupancyMap> occupancy_;           // null when occupancy is off
  uint64_t occupancy_version_{0};                                // map version the tree corresponds to
  mutable std::shared_ptr<const OccupancyView> occupancy_view_;  // the last copy

  mutable std::mutex mutex_;      // guards queue_, scan count, stopping_, stats_
  std::condition_variable wake_;  // the mapping thread: a command was queued, or stopping
  std::condition_variable room_;  // SubmitScan's waiters: scans left the queue, or stopping
  std::deque<Command> queue_;
  size_t queued_scans_{0};
  uint64_t next_scan_id_{1};
  bool stopping_{false};
  CoreStats stats_;

  std::mutex save_mutex_;  // one save at a time
  io::MapWriter writer_;

  std::thread thread_;
};

}  // namespace clearance::server
