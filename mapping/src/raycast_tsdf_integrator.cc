// Point-centric TSDF integration by raycasting: Voxblox's simple, merged and fast integrators.
//
// Every scan runs in two phases. Phase 1 walks each ray at block resolution and allocates the
// blocks it crosses (one writer touches the hash map). Phase 2 walks each ray at voxel
// resolution and fuses; with threads, each worker walks all rays but fuses only the blocks it
// owns (an earlier design split rays over threads behind striped spin locks and ran slower on
// two cores than on one: the locks' cache lines bounced between the cores). The rare voxel
// whose block phase 1 missed (float rounding at block faces) is fused afterwards.

#include <algorithm>
#include <chrono>
#include <deque>
#include <cmath>
#include <vector>

#include "internal/tsdf_integrators.h"
#include "internal/tsdf_update.h"

namespace clearance::internal {
namespace {

constexpr int kMaxConsecutiveRayCollisions = 2;  // fast: stop a ray after this many seen voxels

using VoxelSet = absl::flat_hash_set<GlobalVoxelIndex, IndexHash>;

struct Ray {
  Vec3f point_W;  // measured point (or, for clearing rays, the end of the clearing)
  float weight;   // measurement weight before drop-off
  bool clearing;  // free-space only
};

struct DeferredUpdate {
  GlobalVoxelIndex voxel;
  float sdf;
  float weight;
};

class RaycastTsdfIntegrator final : public TsdfIntegrator {
 public:
  RaycastTsdfIntegrator(TsdfIntegratorType type, const TsdfConfig& config) : TsdfIntegrator(config), type_(type) {}

  TsdfIntegratorType type() const override { return type_; }

  Expected<IntegrationReport> IntegrateDepth(const DepthImage& depth, const PinholeCamera& camera,
                                             const Transform& T_W_S, TsdfLayer* layer) override {
    const auto t0 = std::chrono::steady_clock::now();
    CLEARANCE_RETURN_IF_ERROR(camera.Validate());
    CLEARANCE_RETURN_IF_ERROR(depth.Validate());
    if (depth.width != camera.width || depth.height != camera.height) {
      return InvalidArgument("depth image is " + std::to_string(depth.width) + "x" + std::to_string(depth.height) +
                             " but the camera is " + std::to_string(camera.width) + "x" +
                             std::to_string(camera.height));
    }
    CLEARANCE_RETURN_IF_ERROR(ValidatePose(T_W_S));
    CLEARANCE_RETURN_IF_ERROR(
        CheckScanBudget(EstimateDepthScanBlocks(depth, camera, config_, layer->voxel_size_m()), config_));
    IntegrationReport report;
    report.points_total = depth.depth_m.size();
    weights_ = WeightModel::From(config_, layer->voxel_size_m(), camera.fx, camera.fy);
    BeginScan(*layer);
    for (int v = 0; v < depth.height; ++v) {
      for (int u = 0; u < depth.width; ++u) {
        const float d = depth.at(u, v);
        const Vec3f ray_S = camera.RayThroughPixel(static_cast<float>(u), static_cast<float>(v));
        AddReturn(T_W_S, ray_S * (std::isfinite(d) && d > 0 ? d : 1.0f), std::isfinite(d) && d > 0 ? d : -1.0f, d, 1.0f,
                  &report);
      }
    }
    return Integrate(T_W_S, layer, t0, &report);
  }

  Expected<IntegrationReport> IntegratePoints(const PointCloud& cloud, const Transform& T_W_S,
                                              TsdfLayer* layer) override {
    const auto t0 = std::chrono::steady_clock::now();
    CLEARANCE_RETURN_IF_ERROR(ValidatePose(T_W_S));
    CLEARANCE_RETURN_IF_ERROR(cloud.Validate());
    CLEARANCE_RETURN_IF_ERROR(CheckScanBudget(EstimateCloudScanBlocks(cloud, config_, layer->voxel_size_m()), config_));
    IntegrationReport report;
    report.points_total = cloud.points_S.size();
    // Without intrinsics, projected-area weighting reduces to 1/z² (area_scale 1).
    const float v = layer->voxel_size_m();
    weights_ = WeightModel::From(config_, v, 1.0f / v, 1.0f / v);
    BeginScan(*layer);
    for (size_t i = 0; i < cloud.points_S.size(); ++i) {
      const Vec3f& p = cloud.points_S[i];
      const bool finite = p.allFinite();
      const float range = finite ? p.norm() : -1.0f;
      AddReturn(T_W_S, p, range > 0 ? range : -1.0f, range, cloud.confidence.empty() ? 1.0f : cloud.confidence[i],
                &report);
    }
    return Integrate(T_W_S, layer, t0, &report);
  }

 private:
  struct Slot {
    TsdfBlock* block;
    BlockIndex index;
    bool created;
    bool updated{false};  // written only by the worker that owns the slot
  };

  // Classifies one return. `range` is the depth (images) or distance (clouds) used for the range
  // tests and the weight; it is < 0 when the return is invalid. p_S has the return's direction.
  void AddReturn(const Transform& T_W_S, const Vec3f& p_S, float range, float raw, float confidence,
                 IntegrationReport* report) {
    const WeightModel& weights = weights_;
    const bool clear = config_.clear_invalid_returns;
    const float clear_to = config_.clearing_distance_m;
    if (!(range > 0.0f) || !std::isfinite(raw) || !p_S.allFinite()) {
      ++report->skipped_invalid;
      // A pixel's direction is known even without a return; a NaN point's is not.
      if (clear && p_S.allFinite() && p_S.squaredNorm() > 0.0f) {
        rays_.push_back({T_W_S * (p_S.normalized() * clear_to), 0.0f, true});
        ++report->clearing_rays;
      }
      return;
    }
    if (range < config_.min_ray_length_m) {
      ++report->skipped_too_close;
      return;
    }
    if (range > config_.max_ray_length_m) {
      ++report->skipped_too_far;
      if (clear) {
        const float length = std::min(clear_to, config_.max_ray_length_m);
        rays_.push_back({T_W_S * (p_S.normalized() * length), weights.OfDepth(length), true});
        ++report->clearing_rays;
      }
      return;
    }
    ++report->points_integrated;
    float w = weights.OfDepth(range);
    if (config_.use_confidence) w *= confidence;
    EmitReturn(T_W_S * p_S, w);
  }

  // Takes one valid return. Simple and fast keep it as a ray (fast only if its coarse start voxel
  // is new); merged adds it to the bundle of its voxel. Consecutive returns of an image mostly
  // fall in the voxel of the previous one, so that voxel is checked before any hashing.
  void EmitReturn(const Vec3f& p_W, float w) {
    const GlobalVoxelIndex voxel = GlobalVoxelFromPoint(p_W, inv_voxel_);
    if (type_ == TsdfIntegratorType::kMerged) {
      if (!(voxel == last_voxel_) || last_bundle_ < 0) {
        auto [it, inserted] = bundle_of_.try_emplace(voxel, static_cast<int32_t>(bundles_.size()));
        if (inserted) bundles_.emplace_back();
        last_voxel_ = voxel;
        last_bundle_ = it->second;
      }
      Bundle& b = bundles_[last_bundle_];
      const float wb = std::max(w, 1e-12f);
      b.weighted_sum += p_W * wb;
      b.weight_sum += wb;
      ++b.count;
      return;
    }
    if (config_.raycast.anti_grazing && !(voxel == last_voxel_ && has_last_)) surface_.insert(voxel);
    last_voxel_ = voxel;
    has_last_ = true;
    if (type_ == TsdfIntegratorType::kFast) {
      const GlobalVoxelIndex start = GlobalVoxelFromPoint(p_W, inv_coarse_);
      if (start == last_start_ && has_last_start_) return;
      last_start_ = start;
      has_last_start_ = true;
      if (!starts_.insert(start).second) return;
    }
    rays_.push_back({p_W, w, false});
  }

  // Clears the per-scan scratch and sets the voxel grids of this layer.
  void BeginScan(const TsdfLayer& layer) {
    rays_.clear();
    inv_voxel_ = layer.inv_voxel_size();
    inv_coarse_ = inv_voxel_ / static_cast<float>(config_.raycast.start_voxel_subsampling);
    surface_.clear();
    starts_.clear();
    bundle_of_.clear();
    bundles_.clear();
    last_bundle_ = -1;
    has_last_ = false;
    has_last_start_ = false;
  }

  Expected<IntegrationReport> Integrate(const Transform& T_W_S, TsdfLayer* layer,
                                        std::chrono::steady_clock::time_point t0, IntegrationReport* report) {
    // A pixel without a return has no measured depth for its weight: use the clearing distance.
    const WeightModel& weights = weights_;
    for (Ray& ray : rays_) {
      if (ray.clearing && ray.weight <= 0.0f) ray.weight = weights.OfDepth(config_.clearing_distance_m);
    }
    const Vec3f origin = T_W_S.translation();

    // Merged: one ray per voxel holding points, to their weighted mean, with their summed weight
    // (or, with confidences, their mean weight: a bundle of doubtful points stays doubtful).
    for (const Bundle& b : bundles_) {
      const float w = config_.use_confidence ? b.weight_sum / static_cast<float>(b.count) : b.weight_sum;
      rays_.push_back({b.weighted_sum / b.weight_sum, w, false});
    }
    report->rays_cast = rays_.size();

    // The blocks the rays cross, counted before anything changes: a scan over the budget is
    // refused with the layer as it was (the estimate is only an estimate).
    if (!SelectBlocks(origin, *layer)) {
      return ResourceExhausted("the scan's rays cross more than tsdf.max_blocks_per_scan = " +
                               std::to_string(config_.max_blocks_per_scan) + " blocks");
    }
    ApplyDecay(layer, report);
    TakeBlocks(layer);
    FuseRays(origin, layer, weights, report);

    for (const Slot& slot : slots_) {
      if (slot.updated) {
        report->touched_blocks.insert(slot.index);
        if (slot.created) ++report->blocks_allocated;
      } else if (slot.created) {
        layer->RemoveBlock(slot.index);
      }
    }
    report->integrate_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return std::move(*report);
  }

  // The segment a ray updates: from the sensor (carving) or the band start, to τ past the point.
  void Segment(const Vec3f& origin, const Ray& ray, Vec3f* start, Vec3f* end) const {
    const Vec3f delta = ray.point_W - origin;
    const float length = delta.norm();
    const Vec3f dir = length > 0 ? Vec3f(delta / length) : Vec3f::UnitZ();
    if (ray.clearing) {
      *start = origin;
      *end = ray.point_W;
      return;
    }
    const float tau = config_.truncation_m;
    *start = config_.voxel_carving || length <= tau ? origin : Vec3f(ray.point_W - dir * tau);
    *end = ray.point_W + dir * tau;
  }

  // The blocks the rays' segments cross, by index (the layer is only read); false as soon as they
  // are more than the budget.
  bool SelectBlocks(const Vec3f& origin, const TsdfLayer& layer) {
    slots_.clear();
    slot_of_.clear();
    const float inv_block = layer.inv_block_size();
    const size_t budget = static_cast<size_t>(config_.max_blocks_per_scan);
    bool within = true;
    for (const Ray& ray : rays_) {
      Vec3f start, end;
      Segment(origin, ray, &start, &end);
      CastRay(start, end, inv_block, [&](const GlobalVoxelIndex& g) {
        const BlockIndex b{g.x, g.y, g.z};
        if (slot_of_.contains(b)) return true;
        if (slots_.size() == budget) return within = false;
        slot_of_.emplace(b, slots_.size());
        slots_.push_back({nullptr, b, false});
        return true;
      });
      if (!within) return false;
    }
    return true;
  }

  void TakeBlocks(TsdfLayer* layer) {
    for (Slot& slot : slots_) slot.block = layer->AllocateBlock(slot.index, &slot.created);
  }

  void FuseRays(const Vec3f& origin, TsdfLayer* layer, const WeightModel& weights, IntegrationReport* report) {
    const float inv_voxel = layer->inv_voxel_size();
    const float voxel = layer->voxel_size_m();
    const float tau = config_.truncation_m;
    const float max_weight = config_.max_weight;
    const bool anti_grazing = config_.raycast.anti_grazing;
    const bool fast = type_ == TsdfIntegratorType::kFast;
    const int workers = std::max(1, config_.threads);
    std::vector<std::vector<DeferredUpdate>> deferred(workers);
    std::vector<size_t> updates(workers, 0);

    // Every worker walks every ray, in the same order, but fuses only the voxels of the blocks it
    // owns (slot index mod workers): no locks, no shared cache lines, and each voxel sees its
    // updates in the same order as with one thread, so the map does not depend on `threads`.
    ParallelFor(static_cast<size_t>(workers), workers, [&](size_t worker_begin, size_t, int) {
      const int worker = static_cast<int>(worker_begin);
      BlockIndex cached_index{INT32_MIN, INT32_MIN, INT32_MIN};
      Slot* cached = nullptr;
      bool owned = false;
      VoxelSet observed;  // fast: voxels the rays of this scan already reached
      size_t local_updates = 0;
      for (const Ray& ray : rays_) {
        Vec3f start, end;
        Segment(origin, ray, &start, &end);
        const GlobalVoxelIndex point_voxel = GlobalVoxelFromPoint(ray.point_W, inv_voxel);
        const Vec3f to_point = ray.point_W - origin;
        int collisions = 0;
        auto visit = [&](const GlobalVoxelIndex& g) {
          if (fast) {
            collisions = observed.insert(g).second ? 0 : collisions + 1;
            if (collisions > kMaxConsecutiveRayCollisions) return false;
          }
          const BlockIndex b = BlockFromGlobalVoxel(g);
          if (!(b == cached_index)) {
            auto it = slot_of_.find(b);
            cached = it == slot_of_.end() ? nullptr : &slots_[it->second];
            owned = cached != nullptr ? static_cast<int>(it->second % workers) == worker : worker == 0;
            cached_index = b;
          }
          if (!owned) return true;
          float sdf;
          float w;
          if (ray.clearing) {
            sdf = tau;
            w = ray.weight;
          } else {
            // d = ‖p − x‖ · sign((p − x)·(p − s)), truncated to ±τ.
            const Vec3f x = VoxelCenter(g, voxel);
            const Vec3f p_minus_x = ray.point_W - x;
            sdf = p_minus_x.norm();
            if (p_minus_x.dot(to_point) < 0.0f) sdf = -sdf;
            if (sdf < -tau) return true;
            sdf = std::min(sdf, tau);
            w = weights.WithDropoff(ray.weight, sdf);
          }
          if (w <= 0.0f) return true;
          if (anti_grazing && sdf > 0.0f && !(g == point_voxel && !ray.clearing) && IsSurface(g)) return true;
          if (cached == nullptr) {
            deferred[worker].push_back({g, sdf, w});
            return true;
          }
          FuseVoxel(&cached->block->voxels[LinearFromVoxel(VoxelFromGlobalVoxel(g))], sdf, w, tau, max_weight);
          cached->updated = true;
          ++local_updates;
          return true;
        };
        if (fast) {
          CastRay(end, start, inv_voxel, visit);  // from behind the surface toward the sensor
        } else {
          CastRay(start, end, inv_voxel, visit);
        }
      }
      updates[worker] = local_updates;
    });

    for (size_t u : updates) report->voxels_updated += u;
    for (const auto& list : deferred) {
      for (const DeferredUpdate& d : list) {
        const BlockIndex b = BlockFromGlobalVoxel(d.voxel);
        bool created = false;
        TsdfBlock* block = layer->AllocateBlock(b, &created);
        if (!slot_of_.contains(b)) {
          slot_of_.emplace(b, slots_.size());
          slots_.emplace_back();
          slots_.back().block = block;
          slots_.back().index = b;
          slots_.back().created = created;
        }
        slots_[slot_of_[b]].updated = true;
        FuseVoxel(&block->voxels[LinearFromVoxel(VoxelFromGlobalVoxel(d.voxel))], d.sdf, d.weight, tau, max_weight);
        ++report->voxels_updated;
      }
    }
  }

  // Voxels holding a return of this scan (merged: its bundles).
  bool IsSurface(const GlobalVoxelIndex& g) const {
    return type_ == TsdfIntegratorType::kMerged ? bundle_of_.contains(g) : surface_.contains(g);
  }

  struct Bundle {
    Vec3f weighted_sum{Vec3f::Zero()};  // Σ w·p
    float weight_sum{0.0f};             // Σ w
    int count{0};                       // returns bundled
  };

  TsdfIntegratorType type_;
  WeightModel weights_;
  // Per-scan scratch, kept between scans so that its memory is reused.
  std::vector<Ray> rays_;
  VoxelSet surface_;  // anti-grazing (simple, fast): voxels holding a return
  VoxelSet starts_;   // fast: coarse start voxels already cast
  absl::flat_hash_map<GlobalVoxelIndex, int32_t, IndexHash> bundle_of_;  // merged: voxel → bundle
  std::vector<Bundle> bundles_;
  float inv_voxel_{1.0f};
  float inv_coarse_{1.0f};
  GlobalVoxelIndex last_voxel_;
  GlobalVoxelIndex last_start_;
  int32_t last_bundle_{-1};
  bool has_last_{false};
  bool has_last_start_{false};
  std::deque<Slot> slots_;  // a deque keeps slot addresses stable while the deferred pass appends
  absl::flat_hash_map<BlockIndex, size_t, IndexHash> slot_of_;
};

}  // namespace

TsdfIntegrator* MakeRaycastIntegrator(TsdfIntegratorType type, const TsdfConfig& config) {
  return new RaycastTsdfIntegrator(type, config);
}

}  // namespace clearance::internal
