#pragma once

#include <cstdint>
#include <memory>

#include "clearance/mapping/esdf_integrator.h"
#include "clearance/mapping/known_obstacles.h"
#include "clearance/mapping/map_snapshot.h"
#include "clearance/mapping/region.h"
#include "clearance/mapping/surface_returns.h"
#include "clearance/mapping/tsdf_integrator.h"

namespace clearance {

/// The worker threads a map's fusion and ESDF updates use unless told otherwise: one per core
/// of this machine, at most 4 (beyond that the updates' serial parts dominate).
int DefaultMapThreads();

/// The TSDF fusion the daemon runs by default: TsdfConfig's defaults on DefaultMapThreads().
inline TsdfConfig DefaultTsdfConfig() {
  TsdfConfig c;
  c.threads = DefaultMapThreads();
  return c;
}

/// The ESDF the daemon keeps by default: edge, frontier and return sites on (EsdfConfig), so that
/// unobserved space, box edges and surfaces the TSDF loses bound its distances; updated on
/// DefaultMapThreads().
inline EsdfConfig SafeEsdfConfig() {
  EsdfConfig c;
  c.edge_sites = true;
  c.frontier_sites = true;
  c.return_sites = true;
  c.threads = DefaultMapThreads();
  return c;
}

/// Every parameter of the map a Mapper keeps: its TSDF fusion and how its ESDF follows. The
/// defaults are the daemon's.
struct MapperConfig {
  float voxel_size_m{0.05f};                                               // > 0
  TsdfIntegratorType depth_integrator{TsdfIntegratorType::kProjective};    // for depth images
  TsdfIntegratorType point_cloud_integrator{TsdfIntegratorType::kMerged};  // for clouds; not projective
  TsdfConfig tsdf = DefaultTsdfConfig();                                   // TSDF fusion
  EsdfUpdaterType esdf_updater{EsdfUpdaterType::kIncremental};             // how the ESDF follows
  EsdfConfig esdf = SafeEsdfConfig();                                      // ESDF parameters
  int64_t max_clear_voxels{int64_t{1} << 26};  // ClearRegion to free: largest region, voxels; > 0

  /// Each field's range and the cross-checks between them (the updater supports the ESDF
  /// options; the TSDF bound is within the truncation); errors name the daemon's config field.
  Status Validate() const;
};

/// One scan: a depth image with its camera, or a point cloud, and the sensor's pose.
struct SensorScan {
  bool is_depth{true};
  DepthImage depth;      // is_depth
  PinholeCamera camera;  // is_depth
  PointCloud cloud;      // !is_depth
  Transform T_W_S{Transform::Identity()};
};

/// The one mapping pipeline, for the daemon, PerceiveScene, the benchmarks and the tests: scans
/// are fused into the TSDF (and, with esdf.return_sites, their returns kept); UpdateEsdf brings
/// the ESDF up to date with every change since the last call; Snapshot publishes both. Owned by
/// one thread (the writer); snapshots are immutable and may be read anywhere.
class Mapper {
 public:
  static Expected<std::unique_ptr<Mapper>> Create(const MapperConfig& config);

  /// RESOURCE_EXHAUSTED when the scan could touch more than tsdf.max_blocks_per_scan blocks:
  /// checked before any work (Integrate checks it too).
  Status CheckBudget(const SensorScan& scan) const;
  /// Fuses a scan into the TSDF; the ESDF follows at the next UpdateEsdf. With esdf.return_sites
  /// its returns are kept, and a depth image forgets the returns it sees through
  /// (SurfaceReturns::SeeThrough). Nothing changes when it fails.
  Expected<IntegrationReport> Integrate(const SensorScan& scan);
  /// Clears a region of the TSDF (to free: at most max_clear_voxels); the ESDF follows at the
  /// next UpdateEsdf.
  Expected<ClearRegionReport> ClearRegion(const Region& region, ClearTo clear_to);
  /// Brings the ESDF up to date with every change since the last call (an empty report when
  /// nothing changed).
  Expected<EsdfUpdateReport> UpdateEsdf();
  /// Computes the ESDF of the TSDF now from scratch into `out`, with a fresh updater of this
  /// config (the map's own field is untouched): what a full recompute costs, and its reference.
  Expected<EsdfUpdateReport> RecomputeEsdf(EsdfLayer* out);
  /// Whether a change waits for UpdateEsdf.
  bool pending() const { return !touched_.empty() || !removed_.empty(); }
  /// Whether the ESDF keeps sites whose removal waits for a sweep
  /// (EsdfConfig::Incremental::sweep_updates): its distances may understate the batch's there.
  bool stale() const { return esdf_updater_->removals_put_off(); }
  /// UpdateEsdf as a sweep: the sites put off go, and the field is the batch's again. The
  /// daemon sweeps when no scan waits.
  Expected<EsdfUpdateReport> SweepEsdf();

  /// Forgets the whole map.
  Status Clear();
  /// Replaces the map with layers of this voxel size (e.g. read from a map file whose ESDF was
  /// computed with saved_max_distance_m): the field is adopted as it is when that is this
  /// config's, else recomputed. Returns are forgotten (map files hold none); nothing else
  /// changes when it fails.
  Status Replace(std::unique_ptr<TsdfLayer> tsdf, std::unique_ptr<EsdfLayer> esdf, float saved_max_distance_m);

  /// An immutable snapshot of the layers now (with the known obstacles given). Its read copy of
  /// the ESDF shares the bricks of the last snapshot's that did not change since.
  std::shared_ptr<const MapSnapshot> Snapshot(uint64_t version, const KnownObstacles& obstacles);

  const TsdfLayer& tsdf() const { return *tsdf_; }
  const EsdfLayer& esdf() const { return *esdf_; }
  const MapperConfig& config() const { return config_; }
  /// Voxels holding returns (esdf.return_sites), else 0.
  size_t return_voxels() const { return returns_ == nullptr ? 0 : returns_->num_voxels(); }

 private:
  explicit Mapper(const MapperConfig& config) : config_(config) {}
  Expected<std::unique_ptr<EsdfUpdater>> MakeEsdfUpdater();
  Expected<EsdfUpdateReport> UpdateEsdfNow();  // UpdateEsdf, pending or not
  void Note(const BlockSet& touched, const BlockSet& removed);

  MapperConfig config_;
  std::unique_ptr<TsdfIntegrator> depth_integrator_;
  std::unique_ptr<TsdfIntegrator> cloud_integrator_;
  std::unique_ptr<EsdfUpdater> esdf_updater_;
  std::unique_ptr<SurfaceReturns> returns_;  // esdf.return_sites, else null
  std::unique_ptr<TsdfLayer> tsdf_;
  std::unique_ptr<EsdfLayer> esdf_;
  BlockSet touched_;  // since the last UpdateEsdf
  BlockSet removed_;
  std::shared_ptr<const CompactEsdfField> last_copy_;  // the last snapshot's, which the next one shares
};

}  // namespace clearance
