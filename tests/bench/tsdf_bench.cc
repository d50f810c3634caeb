// clearance-bench tsdf: TSDF integration (or OctoMap insertion) of a dataset's frames: time per
// frame, memory, and mesh accuracy/completion against the dataset's ground truth.

#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>

#include "bench_common.h"
#include "clearance/mapping/io/dataset.h"
#include "clearance/mapping/io/ply.h"
#include "clearance/mapping/mesher.h"
#include "clearance/mapping/occupancy/occupancy_map.h"
#include "clearance/mapping/tsdf_integrator.h"

namespace clearance::bench {
namespace {

constexpr float kSeenDepthTolerance_m = 0.05f;  // a GT vertex is seen when within 5 cm of the frame's depth
constexpr float kMeshSearchRadius_m = 1.0f;     // distances to a mesh are capped here

struct TsdfOptions {
  DatasetFlags data;
  double voxel_m{0.05};
  double truncation_m{0.0};  // 0: 3 voxels
  std::string integrator{"projective"};
  std::string weighting{"inverse_square"};
  std::string carving{"on"};
  bool anti_grazing{false};
  double max_range_m{5.0};
  int threads{1};
  int repeat{5};
  std::string mesh_out;
  bool no_mesh_metrics{false};
  bool octomap_discretize{false};
  bool json{false};
};

struct Loaded {
  std::vector<io::Frame> frames;
  io::GroundTruth gt;
  std::string name;
};

Expected<Loaded> LoadAll(const std::string& spec, const io::DatasetOptions& options) {
  CLEARANCE_ASSIGN_OR_RETURN(std::unique_ptr<io::Dataset> ds, io::OpenDataset(spec, options));
  Loaded out;
  out.name = ds->name();
  for (int i = 0; i < ds->num_frames(); ++i) {
    Expected<io::Frame> f = ds->LoadFrame(i);
    if (!f) {
      std::cerr << "clearance-bench: skipping frame " << i << ": " << f.error().ToString() << "\n";
      continue;
    }
    out.frames.push_back(std::move(*f));
  }
  CLEARANCE_ASSIGN_OR_RETURN(out.gt, ds->LoadGroundTruth());
  return out;
}

// Ground-truth surface points seen by at least one frame: the GT mesh's vertices that some
// frame sees (depth test within 5 cm), or, for analytic scenes, every 4th pixel's surface point.
std::vector<Vec3f> SeenGroundTruthPoints(const Loaded& data) {
  std::vector<Vec3f> seen;
  if (data.gt.mesh) {
    std::vector<char> is_seen(data.gt.mesh->vertices.size(), 0);
    for (const io::Frame& f : data.frames) {
      if (!f.has_depth) continue;
      const Transform T_S_W = f.T_W_S.inverse();
      for (size_t i = 0; i < is_seen.size(); ++i) {
        if (is_seen[i]) continue;
        const Vec3f p = T_S_W * data.gt.mesh->vertices[i];
        if (p.z() <= 1e-3f) continue;
        const int u = static_cast<int>(std::lround(f.camera.fx * p.x() / p.z() + f.camera.cx));
        const int v = static_cast<int>(std::lround(f.camera.fy * p.y() / p.z() + f.camera.cy));
        if (u < 0 || v < 0 || u >= f.depth.width || v >= f.depth.height) continue;
        const float d = f.depth.at(u, v);
        if (d > 0 && std::abs(d - p.z()) < kSeenDepthTolerance_m) is_seen[i] = 1;
      }
    }
    for (size_t i = 0; i < is_seen.size(); ++i) {
      if (is_seen[i]) seen.push_back(data.gt.mesh->vertices[i]);
    }
  } else if (data.gt.scene) {
    for (const io::Frame& f : data.frames) {
      for (int v = 0; v < f.depth.height; v += 4) {
        for (int u = 0; u < f.depth.width; u += 4) {
          const float d = f.depth.at(u, v);
          if (d > 0) seen.push_back(f.T_W_S * (f.camera.RayThroughPixel(u, v) * d));
        }
      }
    }
  }
  return seen;
}

}  // namespace

int RunTsdf(const TsdfOptions& o) {
  auto fail = [](const Status& s) { return Fail("tsdf", s); };
  const std::string& integrator_name = o.integrator;
  const double voxel = o.voxel_m, max_range = o.max_range_m;
  const double truncation = o.truncation_m > 0.0 ? o.truncation_m : 3.0 * voxel;
  const int threads = o.threads, repeat = o.repeat;

  TsdfConfig config;
  config.truncation_m = static_cast<float>(truncation);
  config.dropoff_epsilon_m = static_cast<float>(voxel);
  config.threads = threads;
  config.max_ray_length_m = static_cast<float>(max_range);
  config.raycast.anti_grazing = o.anti_grazing;
  config.voxel_carving = o.carving == "on";
  Expected<WeightFunction> weighting = ParseWeightFunction(o.weighting);
  if (!weighting) return fail(weighting.error());
  config.weight_function = *weighting;
  const bool octomap = integrator_name == "octomap";
  Expected<TsdfIntegratorType> type = TsdfIntegratorType::kProjective;
  if (!octomap) {
    type = ParseTsdfIntegratorType(integrator_name);
    if (!type) return fail(InvalidArgument(type.error().message() + " or octomap"));
    if (Status s = config.Validate(); !s.ok()) return fail(s);
  }

  io::DatasetOptions options;
  options.max_frames = o.data.frames;
  options.frame_stride = o.data.frame_stride;
  options.render_threads = o.data.render_threads;
  Expected<Loaded> data = LoadAll(o.data.dataset, options);
  if (!data) return fail(data.error());
  if (data->frames.empty()) return fail(FailedPrecondition("the dataset has no usable frames"));

  std::vector<double> repeat_means;
  std::vector<double> all_frame_ms;
  size_t points = 0, skipped = 0, blocks = 0, bytes = 0, leaves = 0;
  std::unique_ptr<TsdfLayer> layer;
  for (int r = 0; r < repeat; ++r) {
    std::vector<double> frame_ms;
    points = skipped = 0;
    if (octomap) {
      occupancy::OccupancyConfig oc;
      oc.resolution_m = static_cast<float>(voxel);
      oc.max_range_m = static_cast<float>(max_range);
      oc.discretize = o.octomap_discretize;
      Expected<std::unique_ptr<occupancy::OccupancyMap>> map = occupancy::OccupancyMap::Create(oc);
      if (!map) return fail(map.error());
      for (const io::Frame& f : data->frames) {
        Expected<occupancy::OccupancyInsertReport> rep =
            f.has_depth ? (*map)->InsertDepth(f.depth, f.camera, f.T_W_S) : (*map)->InsertPoints(f.cloud, f.T_W_S);
        if (!rep) return fail(rep.error());
        frame_ms.push_back(rep->insert_ms);
        points += rep->points_inserted;
        skipped += rep->skipped_invalid;
      }
      bytes = (*map)->memory_bytes();
      leaves = (*map)->num_leaves();
    } else {
      Expected<std::unique_ptr<TsdfIntegrator>> integrator = TsdfIntegrator::Create(*type, config);
      if (!integrator) return fail(integrator.error());
      layer = std::make_unique<TsdfLayer>(static_cast<float>(voxel));
      for (const io::Frame& f : data->frames) {
        Expected<IntegrationReport> rep = f.has_depth
                                              ? (*integrator)->IntegrateDepth(f.depth, f.camera, f.T_W_S, layer.get())
                                              : (*integrator)->IntegratePoints(f.cloud, f.T_W_S, layer.get());
        if (!rep) return fail(rep.error());
        frame_ms.push_back(rep->integrate_ms);
        points += rep->points_integrated;
        skipped += rep->skipped_points();
      }
      blocks = layer->num_blocks();
      bytes = layer->voxel_bytes();
    }
    repeat_means.push_back(Mean(frame_ms));
    all_frame_ms.insert(all_frame_ms.end(), frame_ms.begin(), frame_ms.end());
  }

  JsonObject out;
  out.Add("benchmark", "tsdf");
  out.Add("dataset", data->name);
  out.Add("frames", data->frames.size());
  out.Add("voxel_size_m", voxel);
  out.Add("truncation_m", truncation);
  out.Add("integrator", integrator_name);
  out.Add("threads", threads);
  out.Add("repeat", repeat);
  const double ms = Median(repeat_means);
  const double points_per_frame = static_cast<double>(points) / static_cast<double>(data->frames.size());
  if (octomap) {
    out.Add("octomap_discretize", o.octomap_discretize);
    out.Add("octomap_ms_per_frame", ms);
    out.Add("octomap_ms_per_frame_p95", Percentile(all_frame_ms, 95));
    out.Add("points_per_s", points_per_frame / (ms * 1e-3));
    out.Add("octomap_leaves", leaves);
    out.Add("octomap_bytes", bytes);
    out.Add("skipped_points", skipped);
  } else {
    out.Add("weighting", std::string(WeightFunctionName(config.weight_function)));
    out.Add("voxel_carving", config.voxel_carving);
    out.Add("anti_grazing", config.raycast.anti_grazing);
    out.Add("tsdf_ms_per_frame", ms);
    out.Add("tsdf_ms_per_frame_p95", Percentile(all_frame_ms, 95));
    out.Add("points_per_s", points_per_frame / (ms * 1e-3));
    out.Add("allocated_blocks", blocks);
    out.Add("tsdf_bytes", bytes);
    out.Add("skipped_points", skipped);
    const bool want_mesh = !o.no_mesh_metrics || !o.mesh_out.empty();
    if (want_mesh) {
      const auto t0 = std::chrono::steady_clock::now();
      MesherConfig mc;
      mc.threads = std::max(1, threads);
      TsdfMesher mesher(mc);
      if (Status s = mesher.Rebuild(*layer); !s.ok()) return fail(s);
      TriangleMesh mesh = mesher.Extract();
      out.Add("mesh_ms", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      out.Add("mesh_vertices", mesh.vertices.size());
      out.Add("mesh_triangles", mesh.triangles.size());
      if (!o.mesh_out.empty()) {
        if (Status s = io::WritePly(o.mesh_out, mesh); !s.ok()) return fail(s);
      }
      if (!o.no_mesh_metrics && (data->gt.mesh || data->gt.scene) && !mesh.vertices.empty()) {
        std::vector<double> accuracy;
        accuracy.reserve(mesh.vertices.size());
        if (data->gt.mesh) {
          const MeshBvh gt_bvh(*data->gt.mesh);
          for (const Vec3f& v : mesh.vertices) accuracy.push_back(gt_bvh.Distance(v, kMeshSearchRadius_m));
        } else {
          for (const Vec3f& v : mesh.vertices) accuracy.push_back(std::abs(data->gt.scene->SignedDistance(v)));
        }
        const MeshBvh ours(mesh);
        std::vector<double> completion;
        for (const Vec3f& p : SeenGroundTruthPoints(*data)) completion.push_back(ours.Distance(p, kMeshSearchRadius_m));
        out.Add("mesh_accuracy_cm", 100.0 * Mean(accuracy));
        out.Add("mesh_completion_cm", 100.0 * Mean(completion));
        out.Add("mesh_completion_points", completion.size());
      }
    }
  }
  std::cout << (o.json ? out.ToJson() + "\n" : out.ToTable());
  return 0;
}

Run AddTsdf(CLI::App* app) {
  auto o = std::make_shared<TsdfOptions>();
  CLI::App* c = app->add_subcommand("tsdf", "TSDF fusion (or OctoMap insertion) of a dataset, timed per frame.");
  AddDatasetFlags(c, &o->data);
  c->add_option("--voxel-size", o->voxel_m, "voxel size, metres")->check(Positive())->capture_default_str();
  c->add_option("--truncation", o->truncation_m, "truncation distance, metres (default 3 voxels)")->check(Positive());
  c->add_option("--integrator", o->integrator, "the TSDF integrator, or OctoMap")
      ->check(CLI::IsMember({"projective", "simple", "merged", "fast", "octomap"}))
      ->capture_default_str();
  c->add_option("--weighting", o->weighting, "measurement weights")
      ->check(CLI::IsMember({"constant", "inverse_square", "projected_area"}))
      ->capture_default_str();
  c->add_option("--carving", o->carving, "voxel carving")->check(CLI::IsMember({"on", "off"}))->capture_default_str();
  c->add_flag("--anti-grazing", o->anti_grazing, "raycasting integrators: anti-grazing on");
  c->add_option("--max-range", o->max_range_m, "maximum ray length, metres")->check(Positive())->capture_default_str();
  c->add_option("--threads", o->threads, "worker threads")->check(Count())->capture_default_str();
  c->add_option("--repeat", o->repeat, "repeats, each on a fresh map")->check(Count())->capture_default_str();
  c->add_option("--mesh-out", o->mesh_out, "write the extracted mesh to FILE.ply");
  c->add_flag("--no-mesh-metrics", o->no_mesh_metrics, "skip mesh accuracy and completion");
  c->add_flag("--octomap-discretize", o->octomap_discretize,
              "octomap: OctoMap's discretised insertion (one ray per end voxel)");
  AddJsonFlag(c, &o->json);
  return [o] { return RunTsdf(*o); };
}

}  // namespace clearance::bench
