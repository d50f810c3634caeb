// clearance-bench query: sphere-check throughput of the ESDF (single and batch, 1 and 2 threads)
// and of the occupancy baselines on the same scans; agreement; false free/occupied rates against
// the ground truth; occupancy precision/recall/F1.

#include <octomap/OcTree.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <random>
#include <thread>

#include "bench_common.h"
#include "clearance/mapping/compact_esdf_field.h"
#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/esdf_integrator.h"
#include "clearance/mapping/io/dataset.h"
#include "clearance/mapping/occupancy/octree_checkers.h"
#include "clearance/mapping/tsdf_integrator.h"

namespace clearance::bench {
namespace {

struct QueryOptions {
  DatasetFlags data;
  double voxel_m{0.05};
  int spheres{1000000};
  int baseline_spheres{100000};
  bool json{false};
};

double Seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int RunQuery(const QueryOptions& o) {
  auto fail = [](const Status& s) { return Fail("query", s); };
  const float voxel = static_cast<float>(o.voxel_m);
  const size_t n = static_cast<size_t>(o.spheres);
  const size_t nb = std::min(n, static_cast<size_t>(o.baseline_spheres));

  // The same scans into a TSDF (then an exact ESDF) and into OctoMap.
  io::DatasetOptions options;
  options.max_frames = o.data.frames;
  options.frame_stride = o.data.frame_stride;
  options.render_threads = o.data.render_threads;
  auto ds = io::OpenDataset(o.data.dataset, options);
  if (!ds) return fail(ds.error());
  auto gt = (*ds)->LoadGroundTruth();
  if (!gt) return fail(gt.error());
  TsdfConfig tc;
  tc.truncation_m = 3 * voxel;
  tc.dropoff_epsilon_m = voxel;
  auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, tc));
  occupancy::OccupancyConfig oc;
  oc.resolution_m = voxel;
  oc.max_range_m = tc.max_ray_length_m;
  auto octomap = std::move(*occupancy::OccupancyMap::Create(oc));
  TsdfLayer tsdf(voxel);
  for (int i = 0; i < (*ds)->num_frames(); ++i) {
    Expected<io::Frame> f = (*ds)->LoadFrame(i);
    if (!f) continue;
    if (!integrator->IntegrateDepth(f->depth, f->camera, f->T_W_S, &tsdf).has_value()) continue;
    if (!octomap->InsertDepth(f->depth, f->camera, f->T_W_S).has_value()) continue;
  }
  EsdfConfig ec;
  auto esdf = std::make_shared<EsdfLayer>(voxel);
  auto rebuilt = (*EsdfUpdater::Create(EsdfUpdaterType::kBatch, ec))->Rebuild(tsdf, esdf.get());
  if (!rebuilt) return fail(rebuilt.error());
  // What the daemon's snapshots read: the ESDF's compact copy (the same answers as EsdfField).
  auto field = std::make_shared<const CompactEsdfField>(*esdf, ec.max_distance_m);
  const DistanceFieldSphereChecker esdf_checker(field);
  const occupancy::OctreeSphereChecker octree_checker(octomap->shared_tree());
  const occupancy::FclOctreeSphereChecker fcl_checker(octomap->shared_tree());

  // Seeded spheres, centres uniform in the observed bounding box.
  Eigen::AlignedBox3f box;
  esdf->ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
    for (const EsdfVoxel& v : block.voxels) {
      if (v.observed()) {
        box.extend(BlockOrigin(b, esdf->block_size_m()));
        box.extend(BlockOrigin(b, esdf->block_size_m()) + Vec3f::Constant(esdf->block_size_m()));
        break;
      }
    }
  });
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<float> ux(box.min().x(), box.max().x()), uy(box.min().y(), box.max().y()),
      uz(box.min().z(), box.max().z()), ur(0.05f, 0.3f);
  std::vector<Sphere> spheres(n);
  for (Sphere& s : spheres) s = Sphere(ux(rng), uy(rng), uz(rng), ur(rng));
  const float margin = 0.0f;
  const UnknownPolicy policy = UnknownPolicy::kOccupied;

  JsonObject out;
  out.Add("benchmark", "query");
  out.Add("dataset", (*ds)->name());
  out.Add("voxel_size_m", voxel);
  out.Add("spheres", n);
  out.Add("baseline_spheres", nb);

  // ESDF: one at a time (the virtual single-sphere call), then the batch API on 1 and 2 threads.
  std::vector<SphereCheck> esdf_results(n);
  auto t0 = std::chrono::steady_clock::now();
  for (size_t i = 0; i < n; ++i) esdf_results[i] = esdf_checker.Check(spheres[i], margin, policy);
  out.Add("esdf_queries_per_s", static_cast<double>(n) / Seconds(t0));
  for (int threads : {1, 2}) {
    std::vector<SphereCheck> batch(n);
    double best = 1e30;
    for (int rep = 0; rep < 3; ++rep) {
      t0 = std::chrono::steady_clock::now();
      std::vector<std::thread> pool;
      const size_t chunk = (n + threads - 1) / threads;
      for (int t = 1; t < threads; ++t) {
        pool.emplace_back([&, t] {
          const size_t b = t * chunk, e = std::min(n, b + chunk);
          esdf_checker.CheckBatch(Span<const Sphere>(spheres.data() + b, e - b), margin, policy,
                                  Span<SphereCheck>(batch.data() + b, e - b));
        });
      }
      esdf_checker.CheckBatch(Span<const Sphere>(spheres.data(), std::min(n, chunk)), margin, policy,
                              Span<SphereCheck>(batch.data(), std::min(n, chunk)));
      for (std::thread& p : pool) p.join();
      best = std::min(best, Seconds(t0));
    }
    out.Add(threads == 1 ? "esdf_batch_queries_per_s" : "esdf_batch_queries_per_s_2threads",
            static_cast<double>(n) / best);
  }
  // EsdfField, the field straight over the layer's blocks (what the copy is built from), batch on one thread.
  {
    const DistanceFieldSphereChecker layer_checker(std::make_shared<const EsdfField>(esdf, ec.max_distance_m));
    std::vector<SphereCheck> batch(n);
    double best = 1e30;
    for (int rep = 0; rep < 3; ++rep) {
      t0 = std::chrono::steady_clock::now();
      layer_checker.CheckBatch(spheres, margin, policy, batch);
      best = std::min(best, Seconds(t0));
    }
    out.Add("esdf_layer_batch_queries_per_s", static_cast<double>(n) / best);
  }
  // Baselines on the first nb spheres.
  std::vector<SphereCheck> octree_results(nb), fcl_results(nb);
  t0 = std::chrono::steady_clock::now();
  for (size_t i = 0; i < nb; ++i) octree_results[i] = octree_checker.Check(spheres[i], margin, policy);
  out.Add("octomap_queries_per_s", static_cast<double>(nb) / Seconds(t0));
  t0 = std::chrono::steady_clock::now();
  for (size_t i = 0; i < nb; ++i) fcl_results[i] = fcl_checker.Check(spheres[i], margin, policy);
  out.Add("fcl_octree_queries_per_s", static_cast<double>(nb) / Seconds(t0));
  size_t agree = 0;
  for (size_t i = 0; i < nb; ++i) agree += esdf_results[i].free == octree_results[i].free;
  out.Add("agreement_esdf_octomap", static_cast<double>(agree) / static_cast<double>(nb));

  // Against ground truth: distance from the centre to the true surface.
  if (gt->mesh || gt->scene) {
    std::unique_ptr<MeshBvh> bvh = gt->mesh ? std::make_unique<MeshBvh>(*gt->mesh) : nullptr;
    auto truth_clearance = [&](const Sphere& s) {
      const float d = bvh ? bvh->Distance(s.head<3>(), 5.0f) : gt->scene->SignedDistance(s.head<3>());
      return d - s.w();
    };
    struct Rates {
      size_t colliding = 0, free_reported = 0, deep = 0, deep_free = 0, clear = 0, occupied_reported = 0;
    };
    Rates esdf_r, octo_r, fcl_r;
    auto tally = [&](Rates* r, bool free, bool observed, float truth) {
      if (truth < 0) {
        ++r->colliding;
        r->free_reported += free;
        if (truth < -voxel) {
          ++r->deep;
          r->deep_free += free;
        }
      } else if (observed) {
        ++r->clear;
        r->occupied_reported += !free;
      }
    };
    for (size_t i = 0; i < nb; ++i) {
      const float truth = truth_clearance(spheres[i]);
      tally(&esdf_r, esdf_results[i].free, esdf_results[i].state == Observation::kObserved, truth);
      tally(&octo_r, octree_results[i].free, octree_results[i].state == Observation::kObserved, truth);
      tally(&fcl_r, fcl_results[i].free, fcl_results[i].state == Observation::kObserved, truth);
    }
    auto rate = [](size_t a, size_t b) { return b ? static_cast<double>(a) / static_cast<double>(b) : 0.0; };
    for (auto [name, r] :
         {std::pair<const char*, Rates*>{"esdf", &esdf_r}, {"octomap", &octo_r}, {"fcl_octree", &fcl_r}}) {
      out.Add(std::string("false_free_rate_") + name, rate(r->free_reported, r->colliding));
      out.Add(std::string("false_free_rate_beyond_voxel_") + name, rate(r->deep_free, r->deep));
      out.Add(std::string("false_occupied_rate_") + name, rate(r->occupied_reported, r->clear));
    }
    out.Add("truly_colliding_spheres", esdf_r.colliding);

    // Occupancy detection over observed voxels: a voxel is truly occupied when the surface passes
    // within half a voxel diagonal of its centre (or, for analytic scenes, the centre is inside).
    const float half_diag = 0.5f * std::sqrt(3.0f) * voxel;
    const float thresholds[3] = {0.0f, 0.5f * voxel, voxel};
    size_t tp[4] = {}, fp[4] = {}, fn[4] = {};
    const octomap::OcTree& tree = octomap->tree();
    esdf->ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
      for (int i = 0; i < kVoxelsPerBlock; ++i) {
        const EsdfVoxel& v = block.voxels[i];
        if (!v.observed()) continue;
        const Vec3f c = VoxelCenter(GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i)), voxel);
        const float d = bvh ? bvh->Distance(c, 1.0f) : gt->scene->SignedDistance(c);
        const bool truly = bvh ? d <= half_diag : d <= half_diag;
        for (int k = 0; k < 3; ++k) {
          const bool said = v.distance_m <= thresholds[k];
          tp[k] += said && truly;
          fp[k] += said && !truly;
          fn[k] += !said && truly;
        }
        const octomap::OcTreeNode* node = tree.search(c.x(), c.y(), c.z());
        const bool said = node != nullptr && tree.isNodeOccupied(node);
        tp[3] += said && truly;
        fp[3] += said && !truly;
        fn[3] += !said && truly;
      }
    });
    const char* names[4] = {"esdf_0", "esdf_half_voxel", "esdf_voxel", "octomap"};
    for (int k = 0; k < 4; ++k) {
      const double p = rate(tp[k], tp[k] + fp[k]), r = rate(tp[k], tp[k] + fn[k]);
      out.Add(std::string("occupancy_precision_") + names[k], p);
      out.Add(std::string("occupancy_recall_") + names[k], r);
      out.Add(std::string("occupancy_f1_") + names[k], p + r > 0 ? 2 * p * r / (p + r) : 0.0);
    }
  }
  std::cout << (o.json ? out.ToJson() + "\n" : out.ToTable());
  return 0;
}

Run AddQuery(CLI::App* app) {
  auto o = std::make_shared<QueryOptions>();
  CLI::App* c = app->add_subcommand("query", "Sphere checks on the ESDF and on OctoMap/FCL built from the same scans.");
  AddDatasetFlags(c, &o->data);
  c->add_option("--voxel-size", o->voxel_m, "voxel size and octree resolution, metres")
      ->check(Positive())
      ->capture_default_str();
  c->add_option("--spheres", o->spheres, "seeded random spheres")->check(Count())->capture_default_str();
  c->add_option("--baseline-spheres", o->baseline_spheres, "of those, how many the (slower) octree checkers run")
      ->check(Count())
      ->capture_default_str();
  AddJsonFlag(c, &o->json);
  return [o] { return RunQuery(*o); };
}

}  // namespace clearance::bench
