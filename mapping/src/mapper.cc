#include "clearance/mapping/mapper.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <thread>

namespace clearance {

int DefaultMapThreads() {
  const unsigned cores = std::thread::hardware_concurrency();  // 0: unknown
  return static_cast<int>(std::clamp(cores, 1u, 4u));
}

Status MapperConfig::Validate() const {
  if (!(voxel_size_m > 0.0f) || !std::isfinite(voxel_size_m)) {
    return InvalidArgument("map.voxel_size_m must be finite and > 0, got " + std::to_string(voxel_size_m));
  }
  if (point_cloud_integrator == TsdfIntegratorType::kProjective) {
    return InvalidArgument(
        "map.point_cloud_integrator cannot be projective (point clouds have no image); use merged, "
        "simple or fast");
  }
  if (Status s = tsdf.Validate(); !s.ok()) return InvalidArgument("tsdf." + s.message());
  if (Status s = esdf.ValidateFor(esdf_updater); !s.ok()) return InvalidArgument("esdf." + s.message());
  if (max_clear_voxels < 1) {
    return InvalidArgument("map.max_clear_voxels must be >= 1, got " + std::to_string(max_clear_voxels));
  }
  return Status::Ok();
}

Expected<std::unique_ptr<Mapper>> Mapper::Create(const MapperConfig& config) {
  CLEARANCE_RETURN_IF_ERROR(config.Validate());
  std::unique_ptr<Mapper> m(new Mapper(config));
  CLEARANCE_ASSIGN_OR_RETURN(m->depth_integrator_, TsdfIntegrator::Create(config.depth_integrator, config.tsdf));
  CLEARANCE_ASSIGN_OR_RETURN(m->cloud_integrator_, TsdfIntegrator::Create(config.point_cloud_integrator, config.tsdf));
  if (config.esdf.return_sites) m->returns_ = std::make_unique<SurfaceReturns>(config.voxel_size_m);
  CLEARANCE_ASSIGN_OR_RETURN(m->esdf_updater_, m->MakeEsdfUpdater());
  m->tsdf_ = std::make_unique<TsdfLayer>(config.voxel_size_m);
  m->esdf_ = std::make_unique<EsdfLayer>(config.voxel_size_m);
  return m;
}

Expected<std::unique_ptr<EsdfUpdater>> Mapper::MakeEsdfUpdater() {
  CLEARANCE_ASSIGN_OR_RETURN(std::unique_ptr<EsdfUpdater> updater,
                             EsdfUpdater::Create(config_.esdf_updater, config_.esdf));
  updater->set_returns(returns_.get());
  return updater;
}

Status Mapper::CheckBudget(const SensorScan& scan) const {
  const TsdfConfig& tsdf = scan.is_depth ? depth_integrator_->config() : cloud_integrator_->config();
  return CheckScanBudget(scan.is_depth ? EstimateDepthScanBlocks(scan.depth, scan.camera, tsdf, config_.voxel_size_m)
                                       : EstimateCloudScanBlocks(scan.cloud, tsdf, config_.voxel_size_m),
                         tsdf);
}

void Mapper::Note(const BlockSet& touched, const BlockSet& removed) {
  for (const BlockIndex& b : touched) touched_.insert(b);
  for (const BlockIndex& b : removed) {
    touched_.erase(b);
    removed_.insert(b);
  }
}

Expected<IntegrationReport> Mapper::Integrate(const SensorScan& scan) {
  CLEARANCE_RETURN_IF_ERROR(CheckBudget(scan));
  CLEARANCE_ASSIGN_OR_RETURN(IntegrationReport report,
                             scan.is_depth
                                 ? depth_integrator_->IntegrateDepth(scan.depth, scan.camera, scan.T_W_S, tsdf_.get())
                                 : cloud_integrator_->IntegratePoints(scan.cloud, scan.T_W_S, tsdf_.get()));
  if (returns_ != nullptr) returns_->ForgetBlocks(report.removed_blocks);
  if (returns_ != nullptr && scan.is_depth) {
    // Returns the image sees through are stale; then its own are kept.
    returns_->SeeThrough(scan.depth, scan.camera, scan.T_W_S, report.touched_blocks, config_.tsdf.truncation_m);
    returns_->AddDepth(scan.depth, scan.camera, scan.T_W_S, config_.tsdf.min_ray_length_m,
                       config_.tsdf.max_ray_length_m);
  } else if (returns_ != nullptr) {
    returns_->AddPoints(scan.cloud, scan.T_W_S, config_.tsdf.min_ray_length_m, config_.tsdf.max_ray_length_m);
  }
  Note(report.touched_blocks, report.removed_blocks);
  return report;
}

Expected<ClearRegionReport> Mapper::ClearRegion(const Region& region, ClearTo clear_to) {
  CLEARANCE_ASSIGN_OR_RETURN(ClearRegionReport report,
                             ClearTsdfRegion(region, clear_to, config_.tsdf.truncation_m, 1.0f,
                                             static_cast<size_t>(config_.max_clear_voxels), tsdf_.get()));
  if (returns_ != nullptr) returns_->ForgetRegion(region);
  Note(report.touched_blocks, report.removed_blocks);
  return report;
}

Expected<EsdfUpdateReport> Mapper::UpdateEsdf() {
  if (!pending()) return EsdfUpdateReport{};
  return UpdateEsdfNow();
}

Expected<EsdfUpdateReport> Mapper::SweepEsdf() {
  esdf_updater_->SweepAtNextUpdate();
  return UpdateEsdfNow();
}

Expected<EsdfUpdateReport> Mapper::UpdateEsdfNow() {
  CLEARANCE_ASSIGN_OR_RETURN(EsdfUpdateReport report, esdf_updater_->Update(*tsdf_, touched_, removed_, esdf_.get()));
  touched_.clear();
  removed_.clear();
  return report;
}

Expected<EsdfUpdateReport> Mapper::RecomputeEsdf(EsdfLayer* out) {
  CLEARANCE_ASSIGN_OR_RETURN(std::unique_ptr<EsdfUpdater> updater, MakeEsdfUpdater());
  return updater->Rebuild(*tsdf_, out);
}

Status Mapper::Clear() {
  CLEARANCE_ASSIGN_OR_RETURN(std::unique_ptr<EsdfUpdater> updater, MakeEsdfUpdater());
  tsdf_->Clear();
  esdf_->Clear();
  last_copy_.reset();  // nothing of the old map is shared again
  if (returns_ != nullptr) returns_->Clear();
  esdf_updater_ = std::move(updater);
  touched_.clear();
  removed_.clear();
  return Status::Ok();
}

Status Mapper::Replace(std::unique_ptr<TsdfLayer> tsdf, std::unique_ptr<EsdfLayer> esdf, float saved_max_distance_m) {
  if (tsdf == nullptr || esdf == nullptr) return InvalidArgument("loaded map has no layers");
  if (tsdf->voxel_size_m() != config_.voxel_size_m || esdf->voxel_size_m() != config_.voxel_size_m) {
    return FailedPrecondition("the map file's voxel size " + std::to_string(tsdf->voxel_size_m()) +
                              " m is not the daemon's map.voxel_size_m " + std::to_string(config_.voxel_size_m) + " m");
  }
  CLEARANCE_ASSIGN_OR_RETURN(std::unique_ptr<EsdfUpdater> updater, MakeEsdfUpdater());
  // Map files hold no returns: the saved field already has what they gave.
  if (returns_ != nullptr) returns_->Clear();
  if (saved_max_distance_m == config_.esdf.max_distance_m) {
    updater->Adopt(*esdf);  // exactly what was saved
  } else {
    // Saved with another max distance: the stored field would be inconsistent with ours.
    CLEARANCE_ASSIGN_OR_RETURN(EsdfUpdateReport report, updater->Rebuild(*tsdf, esdf.get()));
    (void)report;
  }
  tsdf_ = std::move(tsdf);
  esdf_ = std::move(esdf);
  last_copy_.reset();  // another map: nothing to share
  esdf_updater_ = std::move(updater);
  touched_.clear();
  removed_.clear();
  return Status::Ok();
}

std::shared_ptr<const MapSnapshot> Mapper::Snapshot(uint64_t version, const KnownObstacles& obstacles) {
  std::shared_ptr<const MapSnapshot> snapshot =
      MakeSnapshot(version, *tsdf_, *esdf_, obstacles, config_.esdf.max_distance_m, last_copy_.get());
  last_copy_ = snapshot->copy;
  return snapshot;
}

}  // namespace clearance
