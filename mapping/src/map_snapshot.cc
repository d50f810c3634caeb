#include "clearance/mapping/map_snapshot.h"

#include <string>

#include "clearance/mapping/esdf_field.h"

namespace clearance {

std::shared_ptr<const MapSnapshot> MakeSnapshot(uint64_t version, const TsdfLayer& tsdf, const EsdfLayer& esdf,
                                                const KnownObstacles& obstacles, float max_distance_m) {
  auto snapshot = std::make_shared<MapSnapshot>();
  snapshot->version = version;
  snapshot->tsdf = std::make_shared<const TsdfLayer>(tsdf.ShareBlocks());
  snapshot->esdf = std::make_shared<const EsdfLayer>(esdf.ShareBlocks());
  snapshot->obstacles = std::make_shared<const KnownObstacles>(obstacles);
  snapshot->field = std::make_shared<const CombinedField>(
      std::make_shared<const EsdfField>(snapshot->esdf, max_distance_m), snapshot->obstacles);
  return snapshot;
}

Status SnapshotStore::Publish(std::shared_ptr<const MapSnapshot> snapshot) {
  if (snapshot == nullptr) return InvalidArgument("cannot publish a null snapshot");
  std::shared_ptr<const MapSnapshot> previous;  // released outside the lock
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (latest_ != nullptr && snapshot->version <= latest_->version) {
      return FailedPrecondition("snapshot version " + std::to_string(snapshot->version) + " does not exceed " +
                                std::to_string(latest_->version));
    }
    previous = std::move(latest_);
    latest_ = std::move(snapshot);
  }
  return Status::Ok();
}

std::shared_ptr<const MapSnapshot> SnapshotStore::Latest() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return latest_;
}

uint64_t SnapshotStore::version() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return latest_ == nullptr ? 0 : latest_->version;
}

}  // namespace clearance
