#include "clearance/mapping/tsdf_integrator.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "internal/tsdf_integrators.h"

namespace clearance {
namespace {

std::string Num(float v) { return std::to_string(v); }

}  // namespace

Expected<TsdfIntegratorType> ParseTsdfIntegratorType(std::string_view name) {
  if (name == "projective") return TsdfIntegratorType::kProjective;
  if (name == "simple") return TsdfIntegratorType::kSimple;
  if (name == "merged") return TsdfIntegratorType::kMerged;
  if (name == "fast") return TsdfIntegratorType::kFast;
  return InvalidArgument("unknown TSDF integrator '" + std::string(name) +
                         "' (expected projective, simple, merged or fast)");
}

std::string_view TsdfIntegratorTypeName(TsdfIntegratorType type) {
  switch (type) {
    case TsdfIntegratorType::kProjective:
      return "projective";
    case TsdfIntegratorType::kSimple:
      return "simple";
    case TsdfIntegratorType::kMerged:
      return "merged";
    case TsdfIntegratorType::kFast:
      return "fast";
  }
  return "unknown";
}

Expected<WeightFunction> ParseWeightFunction(std::string_view name) {
  if (name == "constant") return WeightFunction::kConstant;
  if (name == "inverse_square") return WeightFunction::kInverseSquare;
  if (name == "projected_area") return WeightFunction::kProjectedArea;
  return InvalidArgument("unknown weight function '" + std::string(name) +
                         "' (expected constant, inverse_square or projected_area)");
}

std::string_view WeightFunctionName(WeightFunction function) {
  switch (function) {
    case WeightFunction::kConstant:
      return "constant";
    case WeightFunction::kInverseSquare:
      return "inverse_square";
    case WeightFunction::kProjectedArea:
      return "projected_area";
  }
  return "unknown";
}

Status TsdfConfig::Validate() const {
  if (!(std::isfinite(truncation_m) && truncation_m > 0)) {
    return InvalidArgument("truncation_m must be finite and > 0, got " + Num(truncation_m));
  }
  if (!(std::isfinite(max_weight) && max_weight > 0)) {
    return InvalidArgument("max_weight must be finite and > 0, got " + Num(max_weight));
  }
  if (weight_dropoff && !(dropoff_epsilon_m > 0 && dropoff_epsilon_m < truncation_m)) {
    return InvalidArgument("dropoff_epsilon_m must be in (0, truncation_m), got " + Num(dropoff_epsilon_m));
  }
  if (!(std::isfinite(min_ray_length_m) && min_ray_length_m >= 0)) {
    return InvalidArgument("min_ray_length_m must be finite and >= 0, got " + Num(min_ray_length_m));
  }
  if (!(std::isfinite(max_ray_length_m) && max_ray_length_m > min_ray_length_m)) {
    return InvalidArgument("max_ray_length_m must be finite and > min_ray_length_m, got " + Num(max_ray_length_m));
  }
  if (!(std::isfinite(clearing_distance_m) && clearing_distance_m > 0)) {
    return InvalidArgument("clearing_distance_m must be finite and > 0, got " + Num(clearing_distance_m));
  }
  if (!(decay_factor > 0 && decay_factor <= 1)) {
    return InvalidArgument("decay_factor must be in (0, 1], got " + Num(decay_factor));
  }
  if (!(std::isfinite(min_weight) && min_weight >= 0)) {
    return InvalidArgument("min_weight must be finite and >= 0, got " + Num(min_weight));
  }
  if (raycast.start_voxel_subsampling < 1) {
    return InvalidArgument("start_voxel_subsampling must be >= 1, got " +
                           std::to_string(raycast.start_voxel_subsampling));
  }
  if (threads < 1) return InvalidArgument("threads must be >= 1, got " + std::to_string(threads));
  if (max_blocks_per_scan < 1) {
    return InvalidArgument("max_blocks_per_scan must be >= 1, got " + std::to_string(max_blocks_per_scan));
  }
  return Status::Ok();
}

namespace {
// How far a ray of range `range_m` (depth, or distance for clouds) reaches into the layer: to its
// return plus τ when fused, to the clearing distance when it clears, nowhere when skipped.
float Reach(float range_m, const TsdfConfig& c) {
  const bool valid = std::isfinite(range_m) && range_m > 0.0f;
  if (valid && range_m >= c.min_ray_length_m && range_m <= c.max_ray_length_m) return range_m + c.truncation_m;
  if (c.clear_invalid_returns && !(valid && range_m < c.min_ray_length_m)) return c.clearing_distance_m;
  return 0.0f;
}
}  // namespace

double EstimateDepthScanBlocks(const DepthImage& depth, const PinholeCamera& camera, const TsdfConfig& config,
                               float voxel_size_m) {
  float reach = 0.0f;
  for (float d : depth.depth_m) reach = std::max(reach, Reach(d, config));
  if (!(reach > 0.0f)) return 0.0;
  const double block = static_cast<double>(voxel_size_m) * kVoxelsPerSide;
  // Slabs one block thick; each holds the image rectangle at its far depth, plus a block on every
  // side for the grid's misalignment.
  const double slabs = std::ceil(reach / block) + 1.0;
  const double wx = camera.width / static_cast<double>(camera.fx), wy = camera.height / static_cast<double>(camera.fy);
  double blocks = 0.0;
  for (double k = 1.0; k <= slabs && blocks < 1e30; k += 1.0) blocks += (wx * k + 2.0) * (wy * k + 2.0);
  return blocks;
}

double EstimateCloudScanBlocks(const PointCloud& cloud, const TsdfConfig& config, float voxel_size_m) {
  const double block = static_cast<double>(voxel_size_m) * kVoxelsPerSide;
  double rays = 0.0;
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = lo;  // the sensor, at the origin of the cloud's frame
  for (const Vec3f& p : cloud.points_S) {
    const float range = p.norm();
    const float reach = Reach(range, config);
    if (!(reach > 0.0f)) continue;
    // A segment of length L crosses each grid plane once: at most 1 + Σ_axis (|Δ_axis| / b + 1)
    // <= 4 + √3 L / b blocks.
    rays += 4.0 + std::sqrt(3.0) * reach / block;
    // The ray's far end (any direction when the point gives none), and τ around it.
    const bool direction = std::isfinite(range) && range > 0.0f;
    const Eigen::Vector3d end =
        direction ? Eigen::Vector3d(p.cast<double>() * (reach / range)) : Eigen::Vector3d::Zero();
    const double pad = direction ? config.truncation_m : reach;
    lo = lo.cwiseMin(end - Eigen::Vector3d::Constant(pad));
    hi = hi.cwiseMax(end + Eigen::Vector3d::Constant(pad));
  }
  if (rays == 0.0) return 0.0;
  const Eigen::Vector3d extent = ((hi - lo) / block).array().ceil() + 1.0;
  return std::min(rays, extent.prod());
}

Status CheckScanBudget(double estimated_blocks, const TsdfConfig& config) {
  if (estimated_blocks <= static_cast<double>(config.max_blocks_per_scan)) return Status::Ok();
  char estimate[32];
  std::snprintf(estimate, sizeof(estimate), "%.3g", estimated_blocks);
  return Status(StatusCode::kResourceExhausted,
                std::string("the scan could touch ") + estimate + " blocks (its frustum out to its farthest return + " +
                    "truncation, at this focal length, range and voxel size), more than tsdf.max_blocks_per_scan = " +
                    std::to_string(config.max_blocks_per_scan));
}

Expected<std::unique_ptr<TsdfIntegrator>> TsdfIntegrator::Create(TsdfIntegratorType type, const TsdfConfig& config) {
  CLEARANCE_RETURN_IF_ERROR(config.Validate());
  if (type == TsdfIntegratorType::kProjective) {
    return std::unique_ptr<TsdfIntegrator>(internal::MakeProjectiveIntegrator(config));
  }
  return std::unique_ptr<TsdfIntegrator>(internal::MakeRaycastIntegrator(type, config));
}

void TsdfIntegrator::ApplyDecay(TsdfLayer* layer, IntegrationReport* report) const {
  if (config_.decay_factor >= 1.0f) return;
  std::vector<BlockIndex> empty;
  for (const BlockIndex& index : layer->BlockIndices()) {
    TsdfBlock* block = layer->GetMutableBlock(index);
    bool any_observed = false;
    bool any_unobserved = false;
    for (TsdfVoxel& voxel : block->voxels) {
      if (voxel.weight <= 0.0f) continue;
      voxel.weight *= config_.decay_factor;
      if (voxel.weight < config_.min_weight) {
        voxel = TsdfVoxel{};
        any_unobserved = true;
      } else {
        any_observed = true;
      }
    }
    // Weights alone do not change what consumers read (distances, observed state): a block
    // counts as touched only when one of its voxels became unobserved.
    if (!any_observed) {
      empty.push_back(index);
    } else if (any_unobserved) {
      report->touched_blocks.insert(index);
    }
  }
  for (const BlockIndex& index : empty) {
    layer->RemoveBlock(index);
    report->removed_blocks.insert(index);
  }
}

}  // namespace clearance
