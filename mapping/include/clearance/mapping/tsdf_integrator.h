#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "clearance/mapping/layer.h"
#include "clearance/mapping/sensor.h"
#include "clearance/mapping/status.h"

namespace clearance {

/// How a TSDF is fused from a scan.
enum class TsdfIntegratorType {
  kProjective,  // voxel-centric: project each voxel of the band blocks into a depth image
  kSimple,      // one ray per point (Voxblox "simple")
  kMerged,      // points falling in one voxel are bundled into one ray (Voxblox "merged")
  kFast,        // skips rays whose start voxel, and ray parts whose voxels, this scan updated
};

/// Weight of one measurement before drop-off and confidence.
enum class WeightFunction {
  kConstant,       // w = 1
  kInverseSquare,  // w = 1 / z², z = depth of the measured point in the sensor frame
  kProjectedArea,  // w = pixels a voxel face covers at depth z: fx·fy·v²/z², ≤ 1e4 (clouds: 1/z²)
};

/// Parses "projective", "simple", "merged", "fast".
Expected<TsdfIntegratorType> ParseTsdfIntegratorType(std::string_view name);
std::string_view TsdfIntegratorTypeName(TsdfIntegratorType type);
/// Parses "constant", "inverse_square", "projected_area".
Expected<WeightFunction> ParseWeightFunction(std::string_view name);
std::string_view WeightFunctionName(WeightFunction function);

/// Every parameter of TSDF fusion, with its default and its range.
struct TsdfConfig {
  float truncation_m{0.15f};                                       // τ: distances are clamped to ±τ; > 0
  float max_weight{10000.0f};                                      // W_max: the running weight is capped here; > 0
  WeightFunction weight_function{WeightFunction::kInverseSquare};  // measurement weight
  bool weight_dropoff{true};          // weights fall linearly from −ε to 0 at −τ behind surfaces
  float dropoff_epsilon_m{0.05f};     // ε of the drop-off; in (0, τ)
  bool use_confidence{false};         // multiply each point's weight by its confidence in [0, 1]
  float min_ray_length_m{0.1f};       // returns closer than this are skipped; >= 0
  float max_ray_length_m{5.0f};       // returns farther than this are skipped (or clear); > min
  bool voxel_carving{true};           // also update free space between sensor and band with +τ
  bool clear_invalid_returns{false};  // invalid and beyond-range returns clear free space ...
  float clearing_distance_m{2.0f};    // ... up to this distance from the sensor; > 0
  float decay_factor{1.0f};           // every weight is multiplied by this per scan; (0, 1]; 1 = off
  float min_weight{1e-4f};            // a voxel whose weight falls below this becomes unobserved; >= 0
  int threads{1};                     // worker threads; >= 1
  // A scan that could touch more blocks than this is refused before any work (RESOURCE_EXHAUSTED;
  // see EstimateScanBlocks); 200,000 TSDF blocks are 0.8 GB. >= 1.
  int64_t max_blocks_per_scan{200'000};
  /// What only the raycasting integrators (simple, merged, fast) read.
  struct Raycast {
    bool anti_grazing{false};        // free-space updates skip this scan's surface voxels
    int start_voxel_subsampling{2};  // fast: start voxels are compared on a grid this much coarser; >= 1
  } raycast;

  /// Ok when every field is in range; otherwise names the field.
  Status Validate() const;
};

/// The blocks (of side 8 voxels of voxel_size_m) a scan can touch, estimated before any work from
/// what bounds it: for a depth image, its frustum out to the farthest return it fuses or clears
/// plus τ, slab by slab along the optical axis (each slab the blocks of the image rectangle at its
/// depth: focal lengths, image size, range and voxel size); for a point cloud, the rays to its
/// fused or clearing points, at most the blocks of the box that holds them and the sensor. Grows
/// with the work and memory the scan takes; not below the blocks it really touches.
double EstimateDepthScanBlocks(const DepthImage& depth, const PinholeCamera& camera, const TsdfConfig& config,
                               float voxel_size_m);
double EstimateCloudScanBlocks(const PointCloud& cloud, const TsdfConfig& config, float voxel_size_m);
/// RESOURCE_EXHAUSTED naming tsdf.max_blocks_per_scan when the estimate is above it.
Status CheckScanBudget(double estimated_blocks, const TsdfConfig& config);

/// What one integration did. Every input point lands in exactly one of the counters
/// points_integrated, skipped_invalid, skipped_too_close, skipped_too_far.
struct IntegrationReport {
  BlockSet touched_blocks;      // blocks whose distances or observed state changed
  BlockSet removed_blocks;      // blocks removed because decay left them unobserved
  size_t points_total{0};       // pixels or points in the scan
  size_t points_integrated{0};  // valid returns fused
  size_t skipped_invalid{0};    // NaN, Inf, zero or negative depth
  size_t skipped_too_close{0};  // closer than min_ray_length_m
  size_t skipped_too_far{0};    // farther than max_ray_length_m (cleared if clearing is on)
  size_t clearing_rays{0};      // free-space-only rays cast for invalid or far returns
  size_t rays_cast{0};          // rays traversed (raycasting integrators)
  size_t voxels_updated{0};     // voxel updates applied
  size_t blocks_allocated{0};   // blocks newly allocated and kept
  double integrate_ms{0.0};     // wall time of the call

  size_t skipped_points() const { return skipped_invalid + skipped_too_close + skipped_too_far; }
};

/// Fuses scans into a TSDF layer. Owned by the writer thread; an instance holds scratch
/// buffers reused between calls, so one instance must not be called from two threads at once.
class TsdfIntegrator {
 public:
  virtual ~TsdfIntegrator() = default;

  /// Builds the integrator of that type; the config is validated first.
  static Expected<std::unique_ptr<TsdfIntegrator>> Create(TsdfIntegratorType type, const TsdfConfig& config);

  /// Fuses a depth image taken from pose T_W_S. Errors (nothing fused): invalid camera, image
  /// size not matching the camera, pose not finite or not a rotation.
  virtual Expected<IntegrationReport> IntegrateDepth(const DepthImage& depth, const PinholeCamera& camera,
                                                     const Transform& T_W_S, TsdfLayer* layer) = 0;
  /// Fuses points measured from pose T_W_S (the sensor origin is T_W_S's translation). Errors:
  /// bad pose or confidences; the projective integrator needs an image (FAILED_PRECONDITION).
  virtual Expected<IntegrationReport> IntegratePoints(const PointCloud& cloud, const Transform& T_W_S,
                                                      TsdfLayer* layer) = 0;

  virtual TsdfIntegratorType type() const = 0;
  const TsdfConfig& config() const { return config_; }

 protected:
  explicit TsdfIntegrator(const TsdfConfig& config) : config_(config) {}
  /// Multiplies every weight by decay_factor, unobserves voxels below min_weight and removes
  /// blocks left empty. A no-op when decay_factor is 1.
  void ApplyDecay(TsdfLayer* layer, IntegrationReport* report) const;

  TsdfConfig config_;
};

}  // namespace clearance
