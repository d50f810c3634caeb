#include "clearance/mapping/map_snapshot.h"

#include <string>

namespace clearance {

std::shared_ptr<const MapSnapshot> MakeSnapshot(uint64_t version, const TsdfLayer& tsdf, const EsdfLayer& esdf,
                                                const KnownObstacles& obstacles, float max_distance_m,
                                                const CompactEsdfField* previous_copy) {
  auto snapshot = std::make_shared<MapSnapshot>();
  snapshot->version = version;
  snapshot->tsdf = std::make_shared<const TsdfLayer>(tsdf.ShareBlocks());
  snapshot->esdf = std::make_shared<const EsdfLayer>(esdf.ShareBlocks());
  snapshot->obstacles = std::make_shared<const KnownObstacles>(obstacles);
  snapshot->copy = CompactEsdfField::Update(snapshot->esdf, max_distance_m, previous_copy);
  snapshot->field = std::make_shared<const CombinedField>(snapshot->copy, snapshot->obstacles);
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
  if (previous != nullptr) {
    std::lock_guard<std::mutex> lock(retired_mutex_);
    retired_.push_back(std::move(previous));
  }
  Reclaim();
  return Status::Ok();
}

size_t SnapshotStore::Reclaim() {
  std::vector<std::shared_ptr<const MapSnapshot>> unheld;  // freed here, outside the lock
  size_t held = 0;
  {
    std::lock_guard<std::mutex> lock(retired_mutex_);
    // A retired snapshot is no longer handed out, so a count of 1 (this list's) stays 1.
    for (std::shared_ptr<const MapSnapshot>& s : retired_) {
      if (s.use_count() == 1) {
        unheld.push_back(std::move(s));
      } else {
        retired_[held++] = std::move(s);
      }
    }
    retired_.resize(held);
  }
  return held;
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
