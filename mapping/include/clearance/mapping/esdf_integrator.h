#pragma once

#include <memory>
#include <string_view>
#include <vector>

#include "clearance/mapping/layer.h"
#include "clearance/mapping/status.h"

namespace clearance {

class SurfaceReturns;

/// How the ESDF is kept up to date.
enum class EsdfUpdaterType {
  kIncremental,  // wavefronts from the touched blocks, tracking each voxel's nearest site
  kBatch,        // exact: recomputed from all sites by a separable Euclidean distance transform
  kQuasi,        // Voxblox's 26-neighbour distance propagation (up to ~8 % long), for comparison only
};

/// Parses "incremental", "batch", "quasi".
Expected<EsdfUpdaterType> ParseEsdfUpdaterType(std::string_view name);
std::string_view EsdfUpdaterTypeName(EsdfUpdaterType type);

/// Which voxels are surface sites, beyond the TSDF's zero crossings (see FindSurfaceSite).
struct SiteRule {
  bool edges{false};     // EsdfConfig::edge_sites
  bool frontier{false};  // EsdfConfig::frontier_sites
};

/// Every parameter of the ESDF, with its default and its range.
struct EsdfConfig {
  float max_distance_m{2.0f};  // distances saturate at ±this; > 0
  float min_weight{1e-4f};     // TSDF voxels lighter than this are unobserved; > 0
  int threads{1};              // workers (batch: transform; incremental: sites, distances); >= 1
  /// What only the batch updater reads.
  struct Batch {
    size_t max_dense_voxels{size_t{1} << 28};  // the largest grid it will allocate (12 B each); > 0
  } batch;
  /// What only the incremental updater reads.
  struct Incremental {
    // A site whose voxel stays observed but is no longer a site (a frontier the camera has seen
    // past, a surface that moved a voxel) stays a site until the next sweep, every this many
    // updates, which removes all of them together: each removal clears the voxels that measured to
    // the site, and as a camera moves a frontier recedes a voxel or so every frame. Until then the
    // field holds a superset of the batch's sites, so its distances may understate the batch's
    // (the stale site is observed free space), never overstate them. 1: every update (the field
    // equals the batch's after each). >= 1.
    int sweep_updates{10};
  } incremental;
  // Sites at edges and corners hold the point where their faces' crossings meet (see
  // FindSurfaceSite), and each such point is offered to every voxel within 3 voxels of its site:
  // past a box's convex edges its distances overstate the truth by half as much. Every updater.
  bool edge_sites{false};
  // Unobserved space counts as surface too: an observed voxel on the free side with an unobserved
  // 6-neighbour is a site, its point on the face they share. Distances are then to the nearest
  // observed surface or unobserved space, so a sphere clear by the field is clear of both — what
  // "unknown is occupied" means for a sphere, not only for its centre (a face seen only at grazing
  // angles, an underside no camera sees, leave observed free space beside unobserved solid). Such a
  // field bounds unobserved space for every query, whatever its unknown policy. Every updater.
  bool frontier_sites{false};
  // Batch and incremental: the measured returns kept per voxel (SurfaceReturns, handed over by
  // EsdfUpdater::set_returns) are sites too — each is offered to every observed free voxel within
  // 3 voxels of it, which takes its distance where that is nearer than its own (inside voxels keep
  // theirs: shortening them would raise the blend of cells across the surface). Past a turned box's
  // corners and a cylinder's rims the grid's crossings lie up to a voxel from the corner or rim;
  // the returns the cameras measured there do not. A return is on a surface, so the field stays
  // at or above the truth (noise aside): thin objects keep their width, unlike with the TSDF.
  // Where the TSDF lost the surface — a board thinner than a voxel, seen at grazing angles, leaves
  // no zero crossing — an observed free voxel holding returns, with no observed inside voxel
  // among its 26 neighbours, is a site itself, its point the return nearest its centre: the board
  // blocks however far the field reaches. Returns are forgotten once the sensor sees through them (SurfaceReturns::SeeThrough).
  bool return_sites{false};

  SiteRule site_rule() const { return {edge_sites, frontier_sites}; }
  Status Validate() const;
  /// Validate, and whether `type` supports every field (return_sites: not the quasi updater).
  Status ValidateFor(EsdfUpdaterType type) const;
};

/// A surface site: an observed TSDF voxel with an observed 6-neighbour of the other sign. Its
/// point is the zero crossing, on the voxel's edges, nearest its centre (sub-voxel).
struct SurfaceSite {
  GlobalVoxelIndex voxel;  // the site voxel
  Vec3f point_W;  // the interpolated zero crossing nearest the voxel centre (edge, frontier sites: FindSurfaceSite)
};

/// Whether voxel g of `tsdf` is a site; if so, *point_W receives its crossing: the nearest one,
/// or with rule.edges (EsdfConfig::edge_sites), where g has crossings along two or three axes
/// whose faces go on past it in the rows beside it (a box's edge or corner along the grid), the
/// point where those crossings meet. With rule.frontier (EsdfConfig::frontier_sites), an observed
/// voxel on the free side with an unobserved 6-neighbour is a site too, its point the centre of
/// the face they share (or nearer, where the voxel's own distance is less than half a voxel)
/// where that is nearer than any crossing.
bool FindSurfaceSite(const TsdfLayer& tsdf, const GlobalVoxelIndex& g, float min_weight, Vec3f* point_W,
                     SiteRule rule = {});
/// Every site of the layer, in unspecified order.
std::vector<SurfaceSite> ExtractSurfaceSites(const TsdfLayer& tsdf, float min_weight, SiteRule rule = {});

/// What one ESDF update did.
struct EsdfUpdateReport {
  BlockSet updated_blocks;   // ESDF blocks whose voxels were (re)computed
  BlockSet removed_blocks;   // ESDF blocks removed with their TSDF blocks
  size_t sites{0};           // surface sites the field was computed from
  size_t return_voxels{0};   // voxels whose returns were offered (EsdfConfig::return_sites)
  size_t voxels_updated{0};  // voxels written
  double update_ms{0.0};     // wall time
  // The incremental updater's phases (for profiles; 0 from the others): site refresh of the
  // changed blocks, the raise and lower wavefronts, and the distances written from the sites.
  double refresh_ms{0.0}, propagate_ms{0.0}, write_ms{0.0};
  size_t lowered{0}, raised{0};  // voxels the wavefronts handed a site on from / cleared
  bool swept{false};             // incremental: this update removed the sites put off until a sweep
};

/// Computes an ESDF layer from a TSDF layer. The ESDF has a block wherever the TSDF has one;
/// voxels whose TSDF voxel is unobserved are flagged so and hold a positive distance. Distances
/// are Euclidean: from the voxel centre to the crossing point of its nearest site, where the
/// nearest site is the one whose voxel centre is nearest (exactly, by the transform); the sign
/// is the TSDF's (negative inside). The quasi updater stores distances only (no site offsets).
/// Owned by the writer thread.
class EsdfUpdater {
 public:
  virtual ~EsdfUpdater() = default;
  static Expected<std::unique_ptr<EsdfUpdater>> Create(EsdfUpdaterType type, const EsdfConfig& config);

  /// Brings `esdf` up to date after an integration touched `touched` and removed `removed`.
  virtual Expected<EsdfUpdateReport> Update(const TsdfLayer& tsdf, const BlockSet& touched, const BlockSet& removed,
                                            EsdfLayer* esdf) = 0;
  /// Recomputes `esdf` from scratch.
  virtual Expected<EsdfUpdateReport> Rebuild(const TsdfLayer& tsdf, EsdfLayer* esdf) = 0;

  /// Takes `esdf` (computed earlier, e.g. read from a map file) as the state the next Update
  /// starts from.
  virtual void Adopt(const EsdfLayer& esdf) {}

  /// Whether sites wait to be removed at a sweep (the incremental updater, with
  /// EsdfConfig::Incremental::sweep_updates above 1).
  virtual bool removals_put_off() const { return false; }
  /// Makes the next Update a sweep, whatever the count of updates since the last one (e.g. when
  /// no scan waits: the field is then the batch's again).
  virtual void SweepAtNextUpdate() {}

  /// The returns EsdfConfig::return_sites reads in every later Update and Rebuild (not owned;
  /// must outlive those calls; nullptr: none). Ignored without return_sites. An update takes the
  /// returns' changed blocks (SurfaceReturns::TakeChanged): the incremental updater re-derives
  /// and re-offers around them.
  void set_returns(SurfaceReturns* returns) { returns_ = returns; }

  virtual EsdfUpdaterType type() const = 0;
  const EsdfConfig& config() const { return config_; }

 protected:
  explicit EsdfUpdater(const EsdfConfig& config) : config_(config) {}
  EsdfConfig config_;
  SurfaceReturns* returns_{nullptr};
};

}  // namespace clearance
