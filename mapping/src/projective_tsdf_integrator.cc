// Voxel-centric ("projective") TSDF integration for depth images.
//
// Blocks are chosen conservatively from a tile pyramid of the image (min/max depth per 16×16
// tile), tested hierarchically (4³ super-blocks, then blocks) so the cost follows the observed
// volume, not the frustum; blocks that received no update are dropped again, so the layer holds
// only observed blocks. Each voxel of a kept block is projected into the image and fused from the
// pixel it lands on: positions step incrementally in the camera frame, no hashing or allocation
// happens per voxel, and blocks are split over threads (each block belongs to one thread, so no
// locks are needed).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include "internal/tsdf_integrators.h"
#include "internal/tsdf_update.h"

namespace clearance::internal {
namespace {

constexpr int kTile = 16;              // pixels per tile side in the depth pyramid
constexpr int kSuperBlock = 4;         // blocks per super-block side in the hierarchical test
constexpr float kMinVoxelDepth = 1e-3f;  // voxels closer to the image plane are not projected

class ProjectiveTsdfIntegrator final : public TsdfIntegrator {
 public:
  explicit ProjectiveTsdfIntegrator(const TsdfConfig& config) : TsdfIntegrator(config) {}

  TsdfIntegratorType type() const override { return TsdfIntegratorType::kProjective; }

  Expected<IntegrationReport> IntegratePoints(const PointCloud&, const Transform&, TsdfLayer*) override {
    return FailedPrecondition("the projective integrator fuses depth images; use simple, merged or fast for point clouds");
  }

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

    IntegrationReport report;
    ApplyDecay(layer, &report);
    PrepareImage(depth, &report);
    if (report.points_integrated > 0 || report.clearing_rays > 0) {
      SelectBlocks(camera, T_W_S, layer);
      FuseBlocks(camera, T_W_S, layer, &report);
    }
    report.integrate_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return report;
  }

 private:
  struct Candidate {
    BlockIndex index;
    TsdfBlock* block;
    bool created;
    bool updated;
    size_t voxels_updated;
  };

  // Classifies every pixel into the fusion image: depth > 0 for a valid return, −distance for a
  // clearing pixel (free space up to that distance), 0 to skip. Builds the tile pyramid.
  void PrepareImage(const DepthImage& depth, IntegrationReport* report) {
    width_ = depth.width;
    height_ = depth.height;
    fused_.resize(depth.depth_m.size());
    tiles_x_ = (width_ + kTile - 1) / kTile;
    tiles_y_ = (height_ + kTile - 1) / kTile;
    tile_min_.assign(static_cast<size_t>(tiles_x_) * tiles_y_, std::numeric_limits<float>::infinity());
    tile_max_.assign(static_cast<size_t>(tiles_x_) * tiles_y_, -std::numeric_limits<float>::infinity());
    max_depth_ = 0.0f;
    const float min_range = config_.min_ray_length_m;
    const float max_range = config_.max_ray_length_m;
    const float clear_to = -std::min(config_.clearing_distance_m, max_range);
    size_t invalid = 0, too_close = 0, too_far = 0, clearing = 0;
    for (int v = 0; v < height_; ++v) {
      const float* row_in = &depth.depth_m[static_cast<size_t>(v) * width_];
      float* row_out = &fused_[static_cast<size_t>(v) * width_];
      float* tmin = &tile_min_[static_cast<size_t>(v / kTile) * tiles_x_];
      float* tmax = &tile_max_[static_cast<size_t>(v / kTile) * tiles_x_];
      for (int u = 0; u < width_; ++u) {
        const float d = row_in[u];
        float out = 0.0f;
        if (!(std::isfinite(d) && d > 0.0f)) {
          ++invalid;
          if (config_.clear_invalid_returns) out = clear_to;
        } else if (d < min_range) {
          ++too_close;
        } else if (d > max_range) {
          ++too_far;
          if (config_.clear_invalid_returns) out = clear_to;
        } else {
          out = d;
        }
        row_out[u] = out;
        if (out == 0.0f) continue;
        const float reach = out > 0.0f ? out : -out;
        const int t = u / kTile;
        tmin[t] = std::min(tmin[t], out > 0.0f ? out : 0.0f);
        tmax[t] = std::max(tmax[t], reach);
        max_depth_ = std::max(max_depth_, reach);
        if (out < 0.0f) ++clearing;
      }
    }
    report->points_total = depth.depth_m.size();
    report->skipped_invalid = invalid;
    report->skipped_too_close = too_close;
    report->skipped_too_far = too_far;
    report->clearing_rays = clearing;
    report->points_integrated = report->points_total - invalid - too_close - too_far;
  }

  // Whether a sphere (centre c_S in the sensor frame, radius r) can hold a voxel that this image
  // updates: its pixel footprint must see a return within τ of its depth range (or, with carving,
  // any return beyond its near side).
  bool SphereNeedsUpdate(const PinholeCamera& camera, const Vec3f& c_S, float r) const {
    const float tau = config_.truncation_m;
    const float z_near = c_S.z() - r;
    const float z_far = c_S.z() + r;
    if (z_far < kMinVoxelDepth || z_near > max_depth_ + tau) return false;
    int u0 = 0, u1 = width_ - 1, v0 = 0, v1 = height_ - 1;
    if (z_near > kMinVoxelDepth) {
      // x/z over the sphere's bounding box is extreme at its near or far face, by the sign of x.
      const float xl = c_S.x() - r, xh = c_S.x() + r, yl = c_S.y() - r, yh = c_S.y() + r;
      const float x_lo = xl / (xl < 0 ? z_near : z_far), x_hi = xh / (xh > 0 ? z_near : z_far);
      const float y_lo = yl / (yl < 0 ? z_near : z_far), y_hi = yh / (yh > 0 ? z_near : z_far);
      u0 = std::max(u0, static_cast<int>(std::floor(camera.fx * x_lo + camera.cx + 0.5f)));
      u1 = std::min(u1, static_cast<int>(std::floor(camera.fx * x_hi + camera.cx + 0.5f)));
      v0 = std::max(v0, static_cast<int>(std::floor(camera.fy * y_lo + camera.cy + 0.5f)));
      v1 = std::min(v1, static_cast<int>(std::floor(camera.fy * y_hi + camera.cy + 0.5f)));
      if (u0 > u1 || v0 > v1) return false;
    }
    float lo = std::numeric_limits<float>::infinity(), hi = -std::numeric_limits<float>::infinity();
    for (int ty = v0 / kTile; ty <= v1 / kTile; ++ty) {
      for (int tx = u0 / kTile; tx <= u1 / kTile; ++tx) {
        const size_t t = static_cast<size_t>(ty) * tiles_x_ + tx;
        lo = std::min(lo, tile_min_[t]);
        hi = std::max(hi, tile_max_[t]);
      }
    }
    if (z_near > hi + tau) return false;                              // entirely behind every band
    if (!config_.voxel_carving && z_far < lo - tau) return false;     // entirely in front of every band
    return true;
  }

  void SelectBlocks(const PinholeCamera& camera, const Transform& T_W_S, TsdfLayer* layer) {
    candidates_.clear();
    const Transform T_S_W = T_W_S.inverse();
    const float block = layer->block_size_m();
    // The frustum out to the farthest return + τ, as a block-index box.
    const float z = max_depth_ + config_.truncation_m;
    Vec3f lo = T_W_S.translation(), hi = lo;
    const float us[2] = {-0.5f, static_cast<float>(camera.width) - 0.5f};
    const float vs[2] = {-0.5f, static_cast<float>(camera.height) - 0.5f};
    for (float u : us) {
      for (float v : vs) {
        const Vec3f corner_W = T_W_S * (camera.RayThroughPixel(u, v) * z);
        lo = lo.cwiseMin(corner_W);
        hi = hi.cwiseMax(corner_W);
      }
    }
    const BlockIndex b_lo = BlockFromPoint(lo, layer->inv_block_size());
    const BlockIndex b_hi = BlockFromPoint(hi, layer->inv_block_size());
    const float block_radius = 0.5f * std::sqrt(3.0f) * block;
    const float super_radius = block_radius * kSuperBlock;
    for (int sz = b_lo.z; sz <= b_hi.z; sz += kSuperBlock) {
      for (int sy = b_lo.y; sy <= b_hi.y; sy += kSuperBlock) {
        for (int sx = b_lo.x; sx <= b_hi.x; sx += kSuperBlock) {
          const Vec3f super_center_W = BlockOrigin({sx, sy, sz}, block) + Vec3f::Constant(0.5f * block * kSuperBlock);
          if (!SphereNeedsUpdate(camera, T_S_W * super_center_W, super_radius)) continue;
          for (int bz = sz; bz < std::min(sz + kSuperBlock, b_hi.z + 1); ++bz) {
            for (int by = sy; by < std::min(sy + kSuperBlock, b_hi.y + 1); ++by) {
              for (int bx = sx; bx < std::min(sx + kSuperBlock, b_hi.x + 1); ++bx) {
                const BlockIndex b{bx, by, bz};
                const Vec3f center_W = BlockOrigin(b, block) + Vec3f::Constant(0.5f * block);
                if (!SphereNeedsUpdate(camera, T_S_W * center_W, block_radius)) continue;
                bool created = false;
                TsdfBlock* ptr = layer->AllocateBlock(b, &created);
                candidates_.push_back({b, ptr, created, false, 0});
              }
            }
          }
        }
      }
    }
  }

  void FuseBlocks(const PinholeCamera& camera, const Transform& T_W_S, TsdfLayer* layer,
                  IntegrationReport* report) {
    const Transform T_S_W = T_W_S.inverse();
    const float voxel = layer->voxel_size_m();
    const Mat3f R_S_W = T_S_W.linear();
    const Vec3f step_x = R_S_W.col(0) * voxel, step_y = R_S_W.col(1) * voxel, step_z = R_S_W.col(2) * voxel;
    const WeightModel weights = WeightModel::From(config_, voxel, camera.fx, camera.fy);
    const float tau = config_.truncation_m;
    const float max_weight = config_.max_weight;
    const bool carving = config_.voxel_carving;
    const float fx = camera.fx, fy = camera.fy, cx = camera.cx + 0.5f, cy = camera.cy + 0.5f;
    const int width = width_;
    const float fw = static_cast<float>(width_), fh = static_cast<float>(height_);
    const float* image = fused_.data();

    ParallelFor(candidates_.size(), config_.threads, [&](size_t begin, size_t end, int) {
      for (size_t c = begin; c < end; ++c) {
        Candidate& cand = candidates_[c];
        const Vec3f origin_W = BlockOrigin(cand.index, layer->block_size_m()) + Vec3f::Constant(0.5f * voxel);
        const Vec3f origin_S = T_S_W * origin_W;
        TsdfVoxel* voxels = cand.block->voxels.data();
        size_t updated = 0;
        for (int z = 0; z < kVoxelsPerSide; ++z) {
          for (int y = 0; y < kVoxelsPerSide; ++y) {
            Vec3f p = origin_S + step_y * static_cast<float>(y) + step_z * static_cast<float>(z);
            TsdfVoxel* row = voxels + kVoxelsPerSide * (y + kVoxelsPerSide * z);
            for (int x = 0; x < kVoxelsPerSide; ++x, p += step_x) {
              const float pz = p.z();
              if (pz < kMinVoxelDepth) continue;
              const float inv_z = 1.0f / pz;
              const float fu = fx * p.x() * inv_z + cx;  // cx, cy carry +0.5: truncation rounds
              const float fv = fy * p.y() * inv_z + cy;
              if (!(fu >= 0.0f && fu < fw && fv >= 0.0f && fv < fh)) continue;
              const int u = static_cast<int>(fu);
              const int v = static_cast<int>(fv);
              const float measured = image[static_cast<size_t>(v) * width + u];
              float sdf;
              float w;
              if (measured > 0.0f) {
                // Distance along the viewing ray: (depth − z) scaled by ‖p‖/z.
                sdf = (measured - pz) * p.norm() * inv_z;
                if (sdf < -tau) continue;
                if (sdf > tau) {
                  if (!carving) continue;
                  sdf = tau;
                }
                w = weights.WithDropoff(weights.OfDepth(measured), sdf);
              } else if (measured < 0.0f) {
                if (pz > -measured) continue;  // clearing: free space up to the clearing distance
                sdf = tau;
                w = weights.OfDepth(-measured);
              } else {
                continue;
              }
              if (w <= 0.0f) continue;
              FuseVoxel(&row[x], sdf, w, tau, max_weight);
              ++updated;
            }
          }
        }
        cand.updated = updated > 0;
        cand.voxels_updated = updated;
      }
    });

    for (const Candidate& cand : candidates_) {
      report->voxels_updated += cand.voxels_updated;
      if (cand.updated) {
        report->touched_blocks.insert(cand.index);
        if (cand.created) ++report->blocks_allocated;
      } else if (cand.created) {
        layer->RemoveBlock(cand.index);
      }
    }
  }

  std::vector<float> fused_;
  std::vector<float> tile_min_;
  std::vector<float> tile_max_;
  std::vector<Candidate> candidates_;
  int width_{0};
  int height_{0};
  int tiles_x_{0};
  int tiles_y_{0};
  float max_depth_{0.0f};
};

}  // namespace

TsdfIntegrator* MakeProjectiveIntegrator(const TsdfConfig& config) { return new ProjectiveTsdfIntegrator(config); }

}  // namespace clearance::internal
