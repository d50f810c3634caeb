// clearance-bench esdf: ESDF update time after each frame, from-scratch time, memory, accuracy
// against the dataset's ground truth, and exactness against a brute-force nearest-site search.

#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <random>

#include "bench_common.h"
#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/esdf_integrator.h"
#include "clearance/mapping/map_snapshot.h"
#include "clearance/mapping/mapper.h"
#include "clearance/mapping/io/dataset.h"
#include "clearance/mapping/tsdf_integrator.h"

namespace clearance::bench {
namespace {

constexpr int kSamplePoints = 10000;
constexpr uint64_t kSampleSeed = 7;

struct EsdfOptions {
  DatasetFlags data;
  double voxel_m{0.05};
  std::string esdf{"incremental"};
  double max_distance_m{2.0};
  int threads{DefaultMapThreads()};
  SiteFlags sites;
  bool no_exactness{false};
  bool json{false};
};

// Exact nearest site by voxel centre, from a hash grid of cells of 8 voxels searched in growing
// shells until no unsearched cell can hold a nearer site: the brute-force reference, made fast.
class SiteGrid {
 public:
  explicit SiteGrid(const std::vector<SurfaceSite>& sites) {
    for (const SurfaceSite& s : sites) cells_[Cell(s.voxel)].push_back(s.voxel);
  }
  // Squared centre distance (voxels²) to the nearest site, or −1 when none within max_vox.
  int64_t NearestSquared(const GlobalVoxelIndex& g, int max_vox) const {
    const GlobalVoxelIndex c = Cell(g);
    int64_t best = -1;
    const int max_ring = max_vox / kCell + 2;
    for (int ring = 0; ring <= max_ring; ++ring) {
      // Every site in ring r is at least (r − 1)·kCell voxels away.
      const int64_t reach = static_cast<int64_t>(std::max(0, ring - 1)) * kCell;
      if (best >= 0 && reach * reach > best) break;
      for (int dz = -ring; dz <= ring; ++dz) {
        for (int dy = -ring; dy <= ring; ++dy) {
          for (int dx = -ring; dx <= ring; ++dx) {
            if (std::max({std::abs(dx), std::abs(dy), std::abs(dz)}) != ring) continue;
            auto it = cells_.find(GlobalVoxelIndex{c.x + dx, c.y + dy, c.z + dz});
            if (it == cells_.end()) continue;
            for (const GlobalVoxelIndex& s : it->second) {
              const int64_t d = int64_t{s.x - g.x} * (s.x - g.x) + int64_t{s.y - g.y} * (s.y - g.y) +
                                int64_t{s.z - g.z} * (s.z - g.z);
              if (best < 0 || d < best) best = d;
            }
          }
        }
      }
    }
    return best;
  }

 private:
  static constexpr int kCell = 8;
  static GlobalVoxelIndex Cell(const GlobalVoxelIndex& g) {
    return {g.x >= 0 ? g.x / kCell : -((-g.x - 1) / kCell) - 1, g.y >= 0 ? g.y / kCell : -((-g.y - 1) / kCell) - 1,
            g.z >= 0 ? g.z / kCell : -((-g.z - 1) / kCell) - 1};
  }
  absl::flat_hash_map<GlobalVoxelIndex, std::vector<GlobalVoxelIndex>, IndexHash> cells_;
};

}  // namespace

int RunEsdf(const EsdfOptions& o) {
  auto fail = [](const Status& s) { return Fail("esdf", s); };
  const double voxel = o.voxel_m, max_distance = o.max_distance_m;
  const int threads = o.threads;
  Expected<EsdfUpdaterType> parsed_type = ParseEsdfUpdaterType(o.esdf);
  if (!parsed_type) return fail(parsed_type.error());
  const EsdfUpdaterType type = *parsed_type;

  // The daemon's pipeline and defaults; truncation and drop-off keep their size in voxels (the
  // defaults' 3 and 1 at 5 cm) at another voxel size.
  MapperConfig mc;
  const float scale = static_cast<float>(voxel) / mc.voxel_size_m;
  mc.voxel_size_m = static_cast<float>(voxel);
  mc.tsdf.truncation_m *= scale;
  mc.tsdf.dropoff_epsilon_m *= scale;
  mc.tsdf.threads = threads;
  mc.esdf_updater = type;
  mc.esdf.max_distance_m = static_cast<float>(max_distance);
  mc.esdf.threads = threads;
  ApplySiteFlags(o.sites, &mc.esdf.edge_sites, &mc.esdf.frontier_sites, &mc.esdf.return_sites);
  if (mc.esdf_updater == EsdfUpdaterType::kQuasi) {
    mc.esdf.return_sites = false;  // the quasi updater takes none
  }
  const EsdfConfig& esdf_config = mc.esdf;
  auto mapper = Mapper::Create(mc);
  if (!mapper) return fail(mapper.error());

  io::DatasetOptions options;
  options.max_frames = o.data.frames;
  options.frame_stride = o.data.frame_stride;
  options.render_threads = o.data.render_threads;
  auto ds = io::OpenDataset(o.data.dataset, options);
  if (!ds) return fail(ds.error());
  auto gt = (*ds)->LoadGroundTruth();
  if (!gt) return fail(gt.error());

  std::vector<double> update_ms, frame_ms, integrate_ms, refresh_ms, propagate_ms, write_ms, lowered, raised,
      publish_ms, sweep_ms;
  size_t used_frames = 0;
  const KnownObstacles no_obstacles;
  std::shared_ptr<const MapSnapshot> published;  // held as the daemon's store holds its latest
  for (int i = 0; i < (*ds)->num_frames(); ++i) {
    Expected<io::Frame> f = (*ds)->LoadFrame(i);
    if (!f) {
      std::cerr << "clearance-bench: skipping frame " << i << ": " << f.error().ToString() << "\n";
      continue;
    }
    SensorScan scan;
    scan.is_depth = f->has_depth;
    scan.depth = std::move(f->depth);
    scan.camera = f->camera;
    scan.cloud = std::move(f->cloud);
    scan.T_W_S = f->T_W_S;
    const auto t0 = std::chrono::steady_clock::now();
    auto r = (*mapper)->Integrate(scan);
    if (!r) return fail(r.error());
    const auto t1 = std::chrono::steady_clock::now();
    auto u = (*mapper)->UpdateEsdf();
    if (!u) return fail(u.error());
    const auto t2 = std::chrono::steady_clock::now();
    // What the daemon does next: a snapshot for readers (its compact copy follows what changed).
    published = (*mapper)->Snapshot(static_cast<uint64_t>(i) + 1, no_obstacles);
    publish_ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t2).count());
    update_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
    frame_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t0).count());
    integrate_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    refresh_ms.push_back(u->refresh_ms);
    propagate_ms.push_back(u->propagate_ms);
    write_ms.push_back(u->write_ms);
    lowered.push_back(static_cast<double>(u->lowered));
    raised.push_back(static_cast<double>(u->raised));
    if (u->swept && i > 0) sweep_ms.push_back(update_ms.back());  // the first update builds the field
    ++used_frames;
  }
  auto esdf = std::make_shared<EsdfLayer>((*mapper)->esdf().ShareBlocks());
  if (used_frames == 0) return fail(FailedPrecondition("no usable frames"));
  // From scratch, on a fresh updater and layer.
  EsdfLayer scratch(static_cast<float>(voxel));
  auto full = (*mapper)->RecomputeEsdf(&scratch);
  if (!full) return fail(full.error());

  JsonObject out;
  out.Add("benchmark", "esdf");
  out.Add("dataset", (*ds)->name());
  out.Add("frames", used_frames);
  out.Add("voxel_size_m", voxel);
  out.Add("esdf", std::string(EsdfUpdaterTypeName(type)));
  out.Add("max_distance_m", max_distance);
  out.Add("threads", threads);
  out.Add("edge_sites", esdf_config.edge_sites);
  out.Add("frontier_sites", esdf_config.frontier_sites);
  out.Add("return_sites", esdf_config.return_sites);
  out.Add("esdf_ms_per_update", Median(update_ms));
  out.Add("esdf_ms_per_update_mean", Mean(update_ms));
  out.Add("frame_ms_p50", Median(frame_ms));
  out.Add("frame_ms_p95", Percentile(frame_ms, 95));
  // The snapshot after each frame (not in frame_ms): layers shared, the read copy's changed bricks built.
  out.Add("publish_ms_p50", Median(publish_ms));
  out.Add("publish_ms_p95", Percentile(publish_ms, 95));
  out.Add("esdf_ms_first_update", update_ms.front());
  // Where a frame's time goes (medians): fusion (TSDF and returns), and the incremental
  // updater's phases with the voxels its lower wavefront visited.
  out.Add("integrate_ms_p50", Median(integrate_ms));
  if (type == EsdfUpdaterType::kIncremental) {
    out.Add("esdf_refresh_ms_p50", Median(refresh_ms));
    out.Add("esdf_propagate_ms_p50", Median(propagate_ms));
    out.Add("esdf_write_ms_p50", Median(write_ms));
    out.Add("esdf_lowered_voxels_p50", Median(lowered));
    out.Add("esdf_raised_voxels_p50", Median(raised));
    // The updates that removed the sites put off since the last sweep (EsdfConfig::Incremental).
    out.Add("esdf_sweeps", sweep_ms.size());
    out.Add("esdf_sweep_ms_p50", sweep_ms.empty() ? 0.0 : Median(sweep_ms));
  }
  out.Add("esdf_ms_full", full->update_ms);
  out.Add("esdf_blocks", esdf->num_blocks());
  out.Add("esdf_bytes", esdf->voxel_bytes());
  out.Add("esdf_bytes_per_voxel", sizeof(EsdfVoxel));
  out.Add("sites", full->sites);

  // Accuracy at seeded points in observed free space within the cap.
  if (gt->mesh || gt->scene) {
    const EsdfField field(esdf, esdf_config.max_distance_m);
    Eigen::AlignedBox3f box;
    esdf->ForEachBlock([&](const BlockIndex& b, const EsdfBlock&) {
      box.extend(BlockOrigin(b, esdf->block_size_m()));
      box.extend(BlockOrigin(b, esdf->block_size_m()) + Vec3f::Constant(esdf->block_size_m()));
    });
    std::unique_ptr<MeshBvh> bvh = gt->mesh ? std::make_unique<MeshBvh>(*gt->mesh) : nullptr;
    std::mt19937_64 rng(kSampleSeed);
    std::uniform_real_distribution<float> ux(box.min().x(), box.max().x()), uy(box.min().y(), box.max().y()),
        uz(box.min().z(), box.max().z());
    std::vector<double> errors, overstatement;
    for (int tries = 0; tries < 2000 * kSamplePoints && static_cast<int>(errors.size()) < kSamplePoints; ++tries) {
      const Vec3f p(ux(rng), uy(rng), uz(rng));
      const DistanceSample s = field.Sample(p, Interpolation::kTrilinear);
      if (s.state != Observation::kObserved || s.distance_m <= 0 || s.distance_m >= esdf_config.max_distance_m)
        continue;
      const float truth = bvh ? bvh->Distance(p, esdf_config.max_distance_m + 1.0f) : gt->scene->SignedDistance(p);
      errors.push_back(std::abs(s.distance_m - truth));
      overstatement.push_back(s.distance_m - truth);  // > 0: the map claims more clearance than there is
    }
    out.Add("sdf_samples", errors.size());
    out.Add("sdf_error_cm", 100 * Mean(errors));
    out.Add("sdf_error_p95_cm", 100 * Percentile(errors, 95));
    out.Add("sdf_error_max_cm", 100 * Percentile(errors, 100));
    out.Add("sdf_overstatement_p999_cm", 100 * Percentile(overstatement, 99.9));
    out.Add("sdf_overstatement_max_cm", 100 * Percentile(overstatement, 100));
    // The signed error (map − truth) as a histogram of 1 cm bins from the lowest bin edge: counts
    // only, for plots (scripts/plot-bench.py).
    if (!overstatement.empty()) {
      const double lo = std::floor(100 * *std::min_element(overstatement.begin(), overstatement.end()));
      std::vector<double> counts;
      for (const double e : overstatement) {
        const size_t bin = static_cast<size_t>(std::max(0.0, std::floor(100 * e - lo)));
        if (bin >= counts.size()) counts.resize(bin + 1, 0.0);
        counts[bin] += 1;
      }
      out.Add("sdf_signed_error_hist_lo_cm", lo);
      out.Add("sdf_signed_error_hist_counts", counts);
    }
  }
  // Exactness: every observed voxel's nearest-site centre distance against the exact search.
  if (!o.no_exactness && type != EsdfUpdaterType::kQuasi) {  // quasi keeps no sites
    // The sites the updater holds: returns where the TSDF lost the surface are sites too (only
    // the map keeps them), and between sweeps the sites whose removal waits
    // (EsdfConfig::Incremental) — what the wavefronts must be exact to.
    std::vector<SurfaceSite> sites;
    esdf->ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
      for (int i = 0; i < kVoxelsPerBlock; ++i) {
        if (block.voxels[i].is_site()) sites.push_back({GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i)), {}});
      }
    });
    const SiteGrid grid(sites);
    const int cap_vox = static_cast<int>(std::ceil(esdf_config.max_distance_m / voxel));
    double max_error = 0;
    size_t off = 0, checked = 0;
    esdf->ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
      for (int i = 0; i < kVoxelsPerBlock; ++i) {
        const EsdfVoxel& v = block.voxels[i];
        if (!v.observed()) continue;
        const GlobalVoxelIndex g = GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i));
        const int64_t best = grid.NearestSquared(g, cap_vox);
        if (best < 0 || std::sqrt(static_cast<double>(best)) > cap_vox - 1) continue;  // saturated
        const double truth = std::sqrt(static_cast<double>(best)) * voxel;
        const double ours = v.has_site() ? std::sqrt(static_cast<double>(v.nearest_site_squared())) * voxel
                                         : esdf_config.max_distance_m;
        const double err = std::abs(ours - truth);
        max_error = std::max(max_error, err);
        off += err > 1e-4;
        ++checked;
      }
    });
    out.Add("exactness_voxels", checked);
    out.Add("exactness_error_cm", 100 * max_error);
    out.Add("exactness_off_fraction", checked ? static_cast<double>(off) / checked : 0.0);
  }
  std::cout << (o.json ? out.ToJson() + "\n" : out.ToTable());
  return 0;
}

Run AddEsdf(CLI::App* app) {
  auto o = std::make_shared<EsdfOptions>();
  CLI::App* c = app->add_subcommand("esdf", "ESDF updates after each TSDF frame, timed; accuracy and exactness.");
  AddDatasetFlags(c, &o->data);
  c->add_option("--voxel-size", o->voxel_m, "voxel size, metres")->check(Positive())->capture_default_str();
  c->add_option("--esdf", o->esdf, "the updater")
      ->check(CLI::IsMember({"incremental", "batch", "quasi"}))
      ->capture_default_str();
  c->add_option("--max-distance", o->max_distance_m, "ESDF distance cap, metres")
      ->check(Positive())
      ->capture_default_str();
  c->add_option("--threads", o->threads, "threads for TSDF and ESDF (default: the daemon's, one per core up to 4)")
      ->check(Count());
  AddSiteFlags(c, &o->sites);
  c->add_flag("--no-exactness", o->no_exactness, "skip the brute-force exactness check");
  AddJsonFlag(c, &o->json);
  return [o] { return RunEsdf(*o); };
}

}  // namespace clearance::bench
