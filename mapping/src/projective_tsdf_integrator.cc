// Voxel-centric ("projective") TSDF integration for depth images.
//
// Blocks are chosen conservatively from a tile pyramid of the image (min/max depth per 16×16
// tile) against the projected hull of each block's voxel centres, tested hierarchically (4³ super-blocks, then blocks) so the cost follows the observed
// volume, not the frustum; blocks that received no update are dropped again, so the layer holds
// only observed blocks. Each voxel of a kept block is projected into the image and fused from the
// pixel it lands on: positions step incrementally in the camera frame, no hashing or allocation
// happens per voxel, and blocks are split over threads (each block belongs to one thread, so no
// locks are needed).

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "internal/tsdf_integrators.h"
#include "internal/tsdf_update.h"

namespace clearance::internal {
namespace {

constexpr int kTile = 16;                                     // pixels per tile side in the depth pyramid
constexpr int kSuperBlock = 4;                                // blocks per super-block side in the hierarchical test
constexpr float kMinVoxelDepth = 1e-3f;                       // voxels closer to the image plane are not projected
using F16 = float __attribute__((vector_size(4 * kTile)));    // one tile row of depths
using I16 = int32_t __attribute__((vector_size(4 * kTile)));  // its lane masks (−1 true, 0 false)
using Row = Eigen::Array<float, kVoxelsPerSide, 1>;           // one x-row of a block, in SIMD registers
using RowI = Eigen::Array<int32_t, kVoxelsPerSide, 1>;

class ProjectiveTsdfIntegrator final : public TsdfIntegrator {
 public:
  explicit ProjectiveTsdfIntegrator(const TsdfConfig& config) : TsdfIntegrator(config) {}

  TsdfIntegratorType type() const override { return TsdfIntegratorType::kProjective; }

  Expected<IntegrationReport> IntegratePoints(const PointCloud&, const Transform&, TsdfLayer*) override {
    return FailedPrecondition(
        "the projective integrator fuses depth images; use simple, merged or fast for point clouds");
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
    CLEARANCE_RETURN_IF_ERROR(
        CheckScanBudget(EstimateDepthScanBlocks(depth, camera, config_, layer->voxel_size_m()), config_));

    IntegrationReport report;
    // The image and the blocks it reaches first, without touching the layer: the blocks are
    // counted exactly here, and a scan over the budget is refused before anything changes (the
    // estimate above is only an estimate: a far-off principal point or a grazing frustum can
    // reach more).
    PrepareImage(depth, camera, &report);
    const bool fuse = report.points_integrated > 0 || report.clearing_rays > 0;
    if (fuse) {
      SelectBlocks(camera, T_W_S, *layer);
      if (static_cast<int64_t>(selected_.size()) > config_.max_blocks_per_scan) {
        return ResourceExhausted(
            "the scan reaches more than tsdf.max_blocks_per_scan = " + std::to_string(config_.max_blocks_per_scan) +
            " blocks (counted in its frustum, out to its farthest return plus the truncation)");
      }
    }
    ApplyDecay(layer, &report);
    if (fuse) {
      TakeBlocks(layer);
      FuseBlocks(camera, T_W_S, layer, &report);
    }
    report.integrate_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return report;
  }

 private:
  struct Candidate {
    BlockIndex index;
    TsdfBlock* block;
    std::shared_ptr<TsdfBlock> spare;  // set when the block is new: not in the layer yet
    bool updated;
    size_t voxels_updated;
  };

  // Classifies every pixel into the fusion image: depth > 0 for a valid return, −distance for a
  // clearing pixel (free space up to that distance), 0 to skip. Builds the tile pyramid.
  void PrepareImage(const DepthImage& depth, const PinholeCamera& camera, IntegrationReport* report) {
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
    const bool clear = config_.clear_invalid_returns;
    // A tile row of 16 pixels at a time in GCC vector types (lowered to AVX-512, AVX2 or SSE as
    // the target allows): classification, the fusion image, and the tile's min and max depth.
    const F16 kInf = F16{} + std::numeric_limits<float>::infinity();
    const I16 clear_mask = I16{} - static_cast<int32_t>(clear);
    // Lane-wise accumulators: per tile column the min/max over its rows, per image the counts;
    // they are reduced across lanes once per tile (min/max) and once per image (counts).
    acc_lo_.assign(tiles_x_, kInf);
    acc_hi_.assign(tiles_x_, -kInf);
    I16 n_invalid{}, n_close{}, n_far{}, n_clear{};
    for (int v = 0; v < height_; ++v) {
      const float* row_in = &depth.depth_m[static_cast<size_t>(v) * width_];
      float* row_out = &fused_[static_cast<size_t>(v) * width_];
      for (int t = 0; t < tiles_x_; ++t) {
        const int u0 = t * kTile;
        const int n = std::min(kTile, width_ - u0);
        F16 d{};  // lanes past the image edge read as 0 and are masked out of the counts
        if (n == kTile) {
          std::memcpy(&d, row_in + u0, sizeof(F16));
        } else {
          for (int k = 0; k < n; ++k) d[k] = row_in[u0 + k];
        }
        I16 in_image = I16{} - 1;
        if (n < kTile) {
          for (int k = n; k < kTile; ++k) in_image[k] = 0;
        }
        const I16 returned = (d > 0.0f) & (d < kInf);  // false for NaN, ±Inf, ≤ 0
        const I16 close = returned & (d < min_range);
        const I16 far = returned & (d > max_range);
        const I16 ok = returned & ~close & ~far;
        const I16 clears = clear_mask & (~returned | far) & in_image;
        const F16 out = ok ? d : (clears ? F16{} + clear_to : F16{});
        if (n == kTile) {
          std::memcpy(row_out + u0, &out, sizeof(F16));
        } else {
          for (int k = 0; k < n; ++k) row_out[u0 + k] = out[k];
        }
        const F16 lo = ok ? d : (clears ? F16{} : kInf);
        const F16 hi = ok ? d : (clears ? F16{} - clear_to : -kInf);
        acc_lo_[t] = lo < acc_lo_[t] ? lo : acc_lo_[t];
        acc_hi_[t] = hi > acc_hi_[t] ? hi : acc_hi_[t];
        n_invalid -= ~returned & in_image;
        n_close -= close;
        n_far -= far;
        n_clear -= clears;
      }
      if (v % kTile == kTile - 1 || v == height_ - 1) {
        float* tmin = &tile_min_[static_cast<size_t>(v / kTile) * tiles_x_];
        float* tmax = &tile_max_[static_cast<size_t>(v / kTile) * tiles_x_];
        for (int t = 0; t < tiles_x_; ++t) {
          float lo = std::numeric_limits<float>::infinity(), hi = -lo;
          for (int k = 0; k < kTile; ++k) {
            lo = std::min(lo, acc_lo_[t][k]);
            hi = std::max(hi, acc_hi_[t][k]);
          }
          tmin[t] = lo;
          tmax[t] = hi;
          max_depth_ = std::max(max_depth_, hi);
        }
        acc_lo_.assign(tiles_x_, kInf);
        acc_hi_.assign(tiles_x_, -kInf);
      }
    }
    size_t invalid = 0, too_close = 0, too_far = 0, clearing = 0;
    for (int k = 0; k < kTile; ++k) {
      invalid += n_invalid[k];
      too_close += n_close[k];
      too_far += n_far[k];
      clearing += n_clear[k];
    }
    report->points_total = depth.depth_m.size();
    report->skipped_invalid = invalid;
    report->skipped_too_close = too_close;
    report->skipped_too_far = too_far;
    report->clearing_rays = clearing;
    report->points_integrated = report->points_total - invalid - too_close - too_far;
  }

  // Whether a world-axis-aligned box of voxel centres (centre c_S in the sensor frame, half size
  // `half` along each world axis) can hold a voxel that this image updates: its pixel footprint
  // (the hull of its projected corners) must see a return within τ of its depth range (or, with
  // carving, any return beyond its near side).
  bool BoxNeedsUpdate(const PinholeCamera& camera, const Mat3f& R_S_W, const Vec3f& c_S, float half) const {
    const float tau = config_.truncation_m;
    const float z_reach = half * (std::abs(R_S_W(2, 0)) + std::abs(R_S_W(2, 1)) + std::abs(R_S_W(2, 2)));
    const float z_near = c_S.z() - z_reach;
    const float z_far = c_S.z() + z_reach;
    if (z_far < kMinVoxelDepth || z_near > max_depth_ + tau) return false;
    int u0 = 0, u1 = width_ - 1, v0 = 0, v1 = height_ - 1;
    if (z_near > kMinVoxelDepth) {
      float u_lo = std::numeric_limits<float>::infinity(), u_hi = -u_lo, v_lo = u_lo, v_hi = -u_lo;
      for (int c = 0; c < 8; ++c) {
        const Vec3f corner_W((c & 1) ? half : -half, (c & 2) ? half : -half, (c & 4) ? half : -half);
        const Vec3f p = c_S + R_S_W * corner_W;
        const float u = camera.fx * p.x() / p.z() + camera.cx, v = camera.fy * p.y() / p.z() + camera.cy;
        u_lo = std::min(u_lo, u);
        u_hi = std::max(u_hi, u);
        v_lo = std::min(v_lo, v);
        v_hi = std::max(v_hi, v);
      }
      // A voxel lands on pixel floor(u + 0.5); the footprint rounds the same way.
      // (Clamped as floats first: near the image plane the corners project far outside the int range.)
      auto pixel = [](float x, int limit) {
        return static_cast<int>(std::clamp(std::floor(x + 0.5f), -1.0f, float(limit)));
      };
      u0 = std::max(u0, pixel(u_lo, width_));
      u1 = std::min(u1, pixel(u_hi, width_));
      v0 = std::max(v0, pixel(v_lo, height_));
      v1 = std::min(v1, pixel(v_hi, height_));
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
    if (z_near > hi + tau) return false;                           // entirely behind every band
    if (!config_.voxel_carving && z_far < lo - tau) return false;  // entirely in front of every band
    return true;
  }

  // The blocks the frustum (out to the farthest return + τ) reaches whose voxels may change, into
  // selected_; reads the layer's geometry only.
  void SelectBlocks(const PinholeCamera& camera, const Transform& T_W_S, const TsdfLayer& layer) {
    selected_.clear();
    const Transform T_S_W = T_W_S.inverse();
    const float block = layer.block_size_m();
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
    const BlockIndex b_lo = BlockFromPoint(lo, layer.inv_block_size());
    const BlockIndex b_hi = BlockFromPoint(hi, layer.inv_block_size());
    const Mat3f R_S_W = T_S_W.linear();
    const float voxel = layer.voxel_size_m();
    const float block_half = 0.5f * (block - voxel);  // the box of voxel centres, not of the block
    const float super_half = 0.5f * (block * kSuperBlock - voxel);
    for (int sz = b_lo.z; sz <= b_hi.z; sz += kSuperBlock) {
      for (int sy = b_lo.y; sy <= b_hi.y; sy += kSuperBlock) {
        for (int sx = b_lo.x; sx <= b_hi.x; sx += kSuperBlock) {
          const Vec3f super_center_W = BlockOrigin({sx, sy, sz}, block) + Vec3f::Constant(0.5f * block * kSuperBlock);
          if (!BoxNeedsUpdate(camera, R_S_W, T_S_W * super_center_W, super_half)) continue;
          for (int bz = sz; bz < std::min(sz + kSuperBlock, b_hi.z + 1); ++bz) {
            for (int by = sy; by < std::min(sy + kSuperBlock, b_hi.y + 1); ++by) {
              for (int bx = sx; bx < std::min(sx + kSuperBlock, b_hi.x + 1); ++bx) {
                const BlockIndex b{bx, by, bz};
                const Vec3f center_W = BlockOrigin(b, block) + Vec3f::Constant(0.5f * block);
                if (!BoxNeedsUpdate(camera, R_S_W, T_S_W * center_W, block_half)) continue;
                selected_.push_back(b);
                if (static_cast<int64_t>(selected_.size()) > config_.max_blocks_per_scan) return;  // refused
              }
            }
          }
        }
      }
    }
  }

  // The selected blocks as candidates: an existing block is edited in place (copied first if a
  // snapshot shares it); a new one is fused into a spare block and enters the layer only if it
  // changed.
  void TakeBlocks(TsdfLayer* layer) {
    candidates_.clear();
    for (const BlockIndex& b : selected_) {
      TsdfBlock* ptr = layer->GetMutableBlock(b);
      std::shared_ptr<TsdfBlock> spare;
      if (ptr == nullptr) {
        if (spares_.empty()) {
          spare = layer->NewBlock();
        } else {
          spare = std::move(spares_.back());
          spares_.pop_back();
        }
        ptr = spare.get();
      }
      candidates_.push_back({b, ptr, std::move(spare), false, 0});
    }
  }

  void FuseBlocks(const PinholeCamera& camera, const Transform& T_W_S, TsdfLayer* layer, IntegrationReport* report) {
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
        // Pass 1 (vectorised): every voxel's pixel, depth and ray scale ‖p‖/z.
        alignas(64) int32_t pixel[kVoxelsPerBlock];
        alignas(64) float depth_z[kVoxelsPerBlock];
        alignas(64) float ray_scale[kVoxelsPerBlock];
        const Row x_steps = Row::LinSpaced(kVoxelsPerSide, 0.0f, kVoxelsPerSide - 1.0f);
        const Row sx = x_steps * step_x.x(), sy = x_steps * step_x.y(), sz = x_steps * step_x.z();
        for (int zy = 0; zy < kVoxelsPerSide * kVoxelsPerSide; ++zy) {
          const int y = zy % kVoxelsPerSide, z = zy / kVoxelsPerSide;
          const Vec3f row = origin_S + step_y * static_cast<float>(y) + step_z * static_cast<float>(z);
          const Row px = sx + row.x(), py = sy + row.y(), pz = sz + row.z();
          const Row inv_z = pz.inverse();
          const Row fu = fx * px * inv_z + cx;  // cx, cy carry +0.5: truncation rounds
          const Row fv = fy * py * inv_z + cy;
          const auto inside = (pz >= kMinVoxelDepth) && (fu >= 0.0f) && (fu < fw) && (fv >= 0.0f) && (fv < fh);
          // Lanes outside the image are set to 0 before the cast: their values (huge or NaN) would
          // overflow the int conversion and the index product.
          const RowI index =
              inside.select(fv, Row::Zero()).cast<int32_t>() * width + inside.select(fu, Row::Zero()).cast<int32_t>();
          const int i = zy * kVoxelsPerSide;
          Eigen::Map<RowI>(pixel + i) = inside.select(index, RowI::Constant(-1));
          Eigen::Map<Row>(depth_z + i) = pz;
          Eigen::Map<Row>(ray_scale + i) = (px.square() + py.square() + pz.square()).sqrt() * inv_z;
        }
        // Pass 2: fuse from the pixel each voxel landed on.
        size_t updated = 0;
        for (int i = 0; i < kVoxelsPerBlock; ++i) {
          if (pixel[i] < 0) continue;
          const float measured = image[pixel[i]];
          const float pz = depth_z[i];
          float sdf;
          float w;
          if (measured > 0.0f) {
            // Distance along the viewing ray: (depth − z) scaled by ‖p‖/z.
            sdf = (measured - pz) * ray_scale[i];
            if (sdf < -tau) continue;
            if (sdf > tau) {
              if (!carving) continue;
              sdf = tau;
            }
            w = weights.WithDropoff(weights.OfDepth(measured), sdf);
          } else if (measured < 0.0f) {
            // Clearing: free space up to the clearing distance.
            if (pz > -measured) continue;
            sdf = tau;
            w = weights.OfDepth(-measured);
          } else {
            continue;
          }
          if (w <= 0.0f) continue;
          FuseVoxel(&voxels[i], sdf, w, tau, max_weight);
          ++updated;
        }
        cand.updated = updated > 0;
        cand.voxels_updated = updated;
      }
    });

    for (Candidate& cand : candidates_) {
      report->voxels_updated += cand.voxels_updated;
      if (cand.updated) {
        report->touched_blocks.insert(cand.index);
        if (cand.spare) {
          layer->InsertBlock(cand.index, std::move(cand.spare));
          ++report->blocks_allocated;
        }
      } else if (cand.spare) {
        spares_.push_back(std::move(cand.spare));  // untouched, so still all default voxels
      }
    }
  }

  std::vector<float> fused_;
  std::vector<float> tile_min_;
  std::vector<float> tile_max_;
  std::vector<BlockIndex> selected_;  // SelectBlocks
  std::vector<Candidate> candidates_;
  std::vector<std::shared_ptr<TsdfBlock>> spares_;  // default blocks kept for the next new candidates
  std::vector<F16> acc_lo_;                         // per tile column: lane-wise min depth over the tile's rows so far
  std::vector<F16> acc_hi_;                         // ... and max
  int width_{0};
  int height_{0};
  int tiles_x_{0};
  int tiles_y_{0};
  float max_depth_{0.0f};
};

}  // namespace

TsdfIntegrator* MakeProjectiveIntegrator(const TsdfConfig& config) { return new ProjectiveTsdfIntegrator(config); }

}  // namespace clearance::internal
