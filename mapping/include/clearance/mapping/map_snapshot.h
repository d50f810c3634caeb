#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include "clearance/mapping/compact_esdf_field.h"
#include "clearance/mapping/distance_field.h"
#include "clearance/mapping/known_obstacles.h"
#include "clearance/mapping/layer.h"
#include "clearance/mapping/status.h"

namespace clearance {

/// An immutable view of the map at one version: layers that share their unchanged blocks with
/// the writer's (the writer copies a block before editing it while a snapshot holds it), the known
/// obstacles, and the distance field over them. Thread-safe (immutable).
struct MapSnapshot {
  uint64_t version{0};  // grows with every publication
  std::shared_ptr<const TsdfLayer> tsdf;
  std::shared_ptr<const EsdfLayer> esdf;
  std::shared_ptr<const KnownObstacles> obstacles;
  std::shared_ptr<const CompactEsdfField> copy;  // the ESDF's read-optimised copy (same answers)
  std::shared_ptr<const DistanceField> field;    // the copy combined with the known obstacles
};

/// A snapshot of the writer's current layers at `version`: O(blocks) to build, no TSDF or ESDF
/// voxel copied; the ESDF's read copy shares every brick of `previous_copy` (the copy of an
/// earlier snapshot of the same map, or null) whose blocks did not change since, and builds the
/// rest (CompactEsdfField::Update).
std::shared_ptr<const MapSnapshot> MakeSnapshot(uint64_t version, const TsdfLayer& tsdf, const EsdfLayer& esdf,
                                                const KnownObstacles& obstacles, float max_distance_m,
                                                const CompactEsdfField* previous_copy = nullptr);

/// Hands the writer's snapshots to any number of readers. A reader pins one with Latest() and
/// uses it throughout a request, so its answers agree. A replaced snapshot is retired, not
/// released: the store keeps it until no reader holds it and Publish or Reclaim (the writer's
/// thread) frees it, so that a reader never pays for freeing a map version (tens of thousands of
/// block references and the blocks the writer has replaced since) inside a query. Thread-safe.
class SnapshotStore {
 public:
  /// Publishes `snapshot`, retires the one it replaces and reclaims the retired ones no reader
  /// holds. FAILED_PRECONDITION when its version does not exceed the latest one's.
  Status Publish(std::shared_ptr<const MapSnapshot> snapshot);
  /// Frees the retired snapshots no reader holds any more; returns how many are still held.
  size_t Reclaim();
  /// The latest snapshot, or null before the first publication.
  std::shared_ptr<const MapSnapshot> Latest() const;
  /// The latest version, 0 before the first publication.
  uint64_t version() const;

 private:
  mutable std::mutex mutex_;  // guards latest_; held only to copy or swap the pointer
  std::shared_ptr<const MapSnapshot> latest_;
  std::mutex retired_mutex_;  // guards retired_
  std::vector<std::shared_ptr<const MapSnapshot>> retired_;
};

}  // namespace clearance
