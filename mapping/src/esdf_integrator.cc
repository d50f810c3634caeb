#include "clearance/mapping/esdf_integrator.h"

#include <chrono>
#include <cmath>
#include <string>

#include "internal/esdf_updaters.h"

namespace clearance {

Expected<EsdfUpdaterType> ParseEsdfUpdaterType(std::string_view name) {
  if (name == "incremental") return EsdfUpdaterType::kIncremental;
  if (name == "batch") return EsdfUpdaterType::kBatch;
  if (name == "quasi") return EsdfUpdaterType::kQuasi;
  return InvalidArgument("unknown ESDF updater '" + std::string(name) + "' (expected incremental, batch or quasi)");
}

std::string_view EsdfUpdaterTypeName(EsdfUpdaterType type) {
  switch (type) {
    case EsdfUpdaterType::kIncremental:
      return "incremental";
    case EsdfUpdaterType::kBatch:
      return "batch";
    case EsdfUpdaterType::kQuasi:
      return "quasi";
  }
  return "unknown";
}

Status EsdfConfig::Validate() const {
  if (!(std::isfinite(max_distance_m) && max_distance_m > 0)) {
    return InvalidArgument("max_distance_m must be finite and > 0, got " + std::to_string(max_distance_m));
  }
  if (!(std::isfinite(min_weight) && min_weight > 0)) {
    return InvalidArgument("min_weight must be finite and > 0, got " + std::to_string(min_weight));
  }
  if (threads < 1) return InvalidArgument("threads must be >= 1, got " + std::to_string(threads));
  if (batch.max_dense_voxels == 0) return InvalidArgument("max_dense_voxels must be > 0");
  if (incremental.sweep_updates < 1) {
    return InvalidArgument("sweep_updates must be >= 1, got " + std::to_string(incremental.sweep_updates));
  }
  return Status::Ok();
}

Status EsdfConfig::ValidateFor(EsdfUpdaterType type) const {
  CLEARANCE_RETURN_IF_ERROR(Validate());
  if (return_sites && type == EsdfUpdaterType::kQuasi) {
    return InvalidArgument("return_sites needs the batch or incremental updater");
  }
  return Status::Ok();
}

bool FindSurfaceSite(const TsdfLayer& tsdf, const GlobalVoxelIndex& g, float min_weight, Vec3f* point_W,
                     SiteRule rule) {
  internal::Crossing c;
  const bool site = internal::NearestCrossing(
      tsdf.GetVoxel(g), min_weight, tsdf.voxel_size_m(), rule,
      [&](int dx, int dy, int dz) {
        return tsdf.GetVoxel({g.x + dx, g.y + dy, g.z + dz});
      },
      &c);
  if (!site) return false;
  if (point_W != nullptr) *point_W = VoxelCenter(g, tsdf.voxel_size_m()) + c.offset_vox * tsdf.voxel_size_m();
  return true;
}

std::vector<SurfaceSite> ExtractSurfaceSites(const TsdfLayer& tsdf, float min_weight, SiteRule rule) {
  std::vector<SurfaceSite> sites;
  tsdf.ForEachBlock([&](const BlockIndex& b, const TsdfBlock& block) {
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      if (block.voxels[i].weight < min_weight) continue;
      const GlobalVoxelIndex g = GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i));
      Vec3f p;
      if (FindSurfaceSite(tsdf, g, min_weight, &p, rule)) sites.push_back({g, p});
    }
  });
  return sites;
}

namespace internal {

Status CheckSameVoxelSize(const TsdfLayer& tsdf, const EsdfLayer& esdf) {
  if (std::abs(tsdf.voxel_size_m() - esdf.voxel_size_m()) > 1e-7f) {
    return InvalidArgument("ESDF voxel size " + std::to_string(esdf.voxel_size_m()) + " differs from the TSDF's " +
                           std::to_string(tsdf.voxel_size_m()));
  }
  return Status::Ok();
}

void RemoveOrphanBlocks(const TsdfLayer& tsdf, EsdfLayer* esdf, EsdfUpdateReport* report) {
  for (const BlockIndex& b : esdf->BlockIndices()) {
    if (tsdf.GetBlock(b) == nullptr) {
      esdf->RemoveBlock(b);
      report->removed_blocks.insert(b);
    }
  }
}

Expected<EsdfUpdateReport> FullRecomputeEsdfUpdater::Update(const TsdfLayer& tsdf, const BlockSet&, const BlockSet&,
                                                            EsdfLayer* esdf) {
  return Rebuild(tsdf, esdf);
}

Expected<EsdfUpdateReport> FullRecomputeEsdfUpdater::Rebuild(const TsdfLayer& tsdf, EsdfLayer* esdf) {
  const auto t0 = std::chrono::steady_clock::now();
  CLEARANCE_RETURN_IF_ERROR(CheckSameVoxelSize(tsdf, *esdf));
  EsdfUpdateReport report;
  RemoveOrphanBlocks(tsdf, esdf, &report);
  if (tsdf.num_blocks() > 0) CLEARANCE_RETURN_IF_ERROR(Compute(tsdf, esdf, &report));
  report.update_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

}  // namespace internal

Expected<std::unique_ptr<EsdfUpdater>> EsdfUpdater::Create(EsdfUpdaterType type, const EsdfConfig& config) {
  CLEARANCE_RETURN_IF_ERROR(config.ValidateFor(type));
  switch (type) {
    case EsdfUpdaterType::kIncremental:
      return std::unique_ptr<EsdfUpdater>(internal::MakeIncrementalEsdfUpdater(config));
    case EsdfUpdaterType::kBatch:
      return std::unique_ptr<EsdfUpdater>(internal::MakeBatchEsdfUpdater(config));
    case EsdfUpdaterType::kQuasi:
      return std::unique_ptr<EsdfUpdater>(internal::MakeQuasiEsdfUpdater(config));
  }
  return InvalidArgument("unknown ESDF updater type");
}

}  // namespace clearance
