// clearance-bench service: the daemon as clients see it. Starts clearanced (the binary beside
// this one) on a loopback port, streams a dataset's scans into it, then times QueryDistance and
// CheckSpheres with 1, 1,000 and 100,000 spheres per call from 1 and 8 concurrent clients.

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <atomic>
#include <random>
#include <thread>

#include "bench_common.h"
#include "daemon_process.h"
#include "clearance/client/client.h"
#include "clearance/mapping/io/dataset.h"
#include "frame_message.h"

namespace clearance::bench {
namespace {

struct ServiceOptions {
  DatasetFlags data;
  double voxel_m{0.05};
  std::string esdf{"incremental"};
  std::string daemon{DaemonBesideThisProgram()};
  bool json{false};
};

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

struct LatencyResult {
  double p50_ms{0}, p99_ms{0}, spheres_per_s{0};
  bool ok{true};
};

// `clients` threads, each with its own channel, each making `calls` calls of `n` spheres.
LatencyResult TimeCalls(const client::ClientOptions& options, bool check_spheres, const std::vector<float>& spheres,
                        size_t n, int clients, int calls) {
  std::vector<std::vector<double>> latencies(clients);
  std::vector<std::unique_ptr<client::Client>> channels;
  std::string error;
  for (int c = 0; c < clients; ++c) channels.push_back(client::Client::Create(options, &error));
  std::atomic<bool> ok{true};
  // One warm-up call per client (connection set-up is not what is measured).
  for (auto& ch : channels) {
    client::SphereResult r;
    ch->CheckSpheres(std::span<const float>(spheres.data(), 4), 0.0f, &r);
  }
  const auto t0 = Clock::now();
  std::vector<std::thread> threads;
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&, c] {
      std::vector<float> points(3 * n);
      client::SphereResult sr;
      client::DistanceResult dr;
      for (int k = 0; k < calls; ++k) {
        const size_t offset = (static_cast<size_t>(c) * calls + k) * n % (spheres.size() / 4 - n + 1);
        const std::span<const float> batch(spheres.data() + 4 * offset, 4 * n);
        const auto t = Clock::now();
        grpc::Status s;
        if (check_spheres) {
          s = channels[c]->CheckSpheres(batch, 0.0f, &sr);
        } else {
          for (size_t i = 0; i < n; ++i) std::copy_n(&batch[4 * i], 3, &points[3 * i]);
          s = channels[c]->QueryDistance(points, &dr, true);
        }
        latencies[c].push_back(Ms(t));
        if (!s.ok()) ok = false;
      }
    });
  }
  for (auto& t : threads) t.join();
  const double seconds = Ms(t0) / 1000.0;
  std::vector<double> all;
  for (auto& l : latencies) all.insert(all.end(), l.begin(), l.end());
  LatencyResult r;
  r.p50_ms = Median(all);
  r.p99_ms = Percentile(all, 99.0);
  r.spheres_per_s = static_cast<double>(n) * clients * calls / seconds;
  r.ok = ok;
  return r;
}

}  // namespace

int RunService(const ServiceOptions& o) {
  auto fail = [](const Status& s) { return Fail("service", s); };
  const double voxel = o.voxel_m;
  const std::string& dataset_spec = o.data.dataset;
  const std::string& esdf = o.esdf;
  const std::string& daemon_path = o.daemon;

  // Scans are loaded (or rendered) and serialised before the clock starts.
  io::DatasetOptions options;
  options.max_frames = o.data.frames;
  options.render_threads = o.data.render_threads;
  options.frame_stride = o.data.frame_stride;
  auto dataset = io::OpenDataset(dataset_spec, options);
  if (!dataset) return fail(dataset.error());
  std::vector<v1::ScanMessage> scans;
  size_t pixels = 0;
  Eigen::AlignedBox3f sensors;  // where the sensor went
  for (int i = 0; i < (*dataset)->num_frames(); ++i) {
    auto frame = (*dataset)->LoadFrame(i);
    if (!frame) continue;  // bad poses are skipped, as replay does
    sensors.extend(frame->T_W_S.translation());
    pixels = frame->has_depth ? frame->depth.depth_m.size() : frame->cloud.points_S.size();
    scans.emplace_back();
    cli::FrameToScanMessage(*frame, "bench", &scans.back());
  }
  if (scans.empty()) return fail(InvalidArgument("the dataset has no usable frame"));

  DaemonProcess daemon;
  char voxel_text[32];
  std::snprintf(voxel_text, sizeof(voxel_text), "%g", voxel);
  if (Status s = daemon.Start(daemon_path, {"--voxel-size", voxel_text, "--set", "map.esdf_updater=" + esdf});
      !s.ok()) {
    return fail(s);
  }
  client::ClientOptions copts;
  copts.address = "127.0.0.1:" + std::to_string(daemon.port());
  copts.timeout_s = 600;
  std::string error;
  auto client = client::Client::Create(copts, &error);
  v1::MapInfo info;
  if (grpc::Status s = client->GetMapInfo(&info); !s.ok()) return fail(Internal("GetMapInfo: " + s.error_message()));

  // Ingestion: the stream's reply comes once every scan is fused and published. Meanwhile one
  // client checks 1,000 spheres per call (seeded, within 2 m of where the sensor went), as a
  // planner would while the map is built.
  std::vector<float> during;
  {
    std::mt19937 rng(11);
    const Vec3f lo = sensors.min() - Vec3f::Constant(2.0f), hi = sensors.max() + Vec3f::Constant(2.0f);
    std::uniform_real_distribution<float> ux(lo.x(), hi.x()), uy(lo.y(), hi.y()), uz(lo.z(), hi.z()), ur(0.05f, 0.3f);
    for (int i = 0; i < 1000; ++i) during.insert(during.end(), {ux(rng), uy(rng), uz(rng), ur(rng)});
  }
  std::atomic<bool> ingesting{true};
  std::vector<double> during_ms;
  bool during_ok = true;
  std::thread checker([&] {
    std::string e;
    auto c = client::Client::Create(copts, &e);
    client::SphereResult r;
    c->CheckSpheres(std::span<const float>(during.data(), 4), 0.0f, &r);  // connection set-up
    while (ingesting.load()) {
      const auto t = Clock::now();
      if (!c->CheckSpheres(during, 0.0f, &r).ok()) during_ok = false;
      during_ms.push_back(Ms(t));
    }
  });
  size_t next = 0;
  v1::StreamScansReply reply;
  const auto t0 = Clock::now();
  grpc::Status streamed = client->StreamScans(
      [&](v1::ScanMessage* m) {
        if (next == scans.size()) return false;
        *m = scans[next++];
        return true;
      },
      &reply);
  const double ingest_s = Ms(t0) / 1000.0;
  ingesting = false;
  checker.join();
  if (!streamed.ok()) return fail(Internal("StreamScans: " + streamed.error_message()));
  if (grpc::Status s = client->GetMapInfo(&info); !s.ok()) return fail(Internal("GetMapInfo: " + s.error_message()));

  JsonObject json;
  json.Add("benchmark", "service");
  json.Add("dataset", dataset_spec);
  json.Add("voxel_size_m", voxel);
  json.Add("esdf", esdf);
  json.Add("server", "clearanced on 127.0.0.1 (same machine as the clients)");
  json.Add("scans", scans.size());
  json.Add("pixels_per_scan", pixels);
  json.Add("scans_accepted", static_cast<size_t>(reply.scans_accepted()));
  json.Add("scan_ingest_per_s", static_cast<double>(scans.size()) / ingest_s);
  json.Add("scan_ingest_mpoints_per_s", static_cast<double>(scans.size() * pixels) / ingest_s / 1e6);
  json.Add("esdf_blocks", static_cast<size_t>(info.esdf().blocks()));
  json.Add("last_integrate_ms", info.last_integrate_ms());
  json.Add("last_esdf_update_ms", info.last_esdf_update_ms());
  json.Add("check_spheres_1000_during_ingest_calls", during_ms.size());
  json.Add("check_spheres_1000_during_ingest_p50_ms", during_ms.empty() ? 0.0 : Median(during_ms));
  json.Add("check_spheres_1000_during_ingest_p99_ms", during_ms.empty() ? 0.0 : Percentile(during_ms, 99.0));

  // Seeded spheres uniform in the map's bounds, radius 0.05–0.3 m.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> ux(info.bounds_min_m().x(), info.bounds_max_m().x()),
      uy(info.bounds_min_m().y(), info.bounds_max_m().y()), uz(info.bounds_min_m().z(), info.bounds_max_m().z()),
      ur(0.05f, 0.3f);
  std::vector<float> spheres;
  constexpr size_t kPool = 1'000'000;
  spheres.reserve(4 * kPool);
  for (size_t i = 0; i < kPool; ++i) spheres.insert(spheres.end(), {ux(rng), uy(rng), uz(rng), ur(rng)});
  bool all_ok = true;
  for (const bool check : {true, false}) {
    const std::string rpc = check ? "check_spheres" : "query_distance";
    for (const size_t n : {size_t{1}, size_t{1000}, size_t{100000}}) {
      for (const int clients : {1, 8}) {
        const int calls = n == 1      ? (clients == 1 ? 3000 : 1000)
                          : n == 1000 ? (clients == 1 ? 500 : 150)
                                      : (clients == 1 ? 40 : 10);
        const LatencyResult r = TimeCalls(copts, check, spheres, n, clients, calls);
        all_ok &= r.ok;
        const std::string key = rpc + "_" + std::to_string(n) + "_c" + std::to_string(clients);
        json.Add(key + "_p50_ms", r.p50_ms);
        json.Add(key + "_p99_ms", r.p99_ms);
        json.Add(key + "_spheres_per_s", r.spheres_per_s);
      }
    }
  }
  json.Add("all_calls_ok", all_ok && during_ok);
  client.reset();
  daemon.Stop();
  std::cout << (o.json ? json.ToJson() : json.ToTable()) << std::endl;
  return all_ok && during_ok ? 0 : 1;
}

Run AddService(CLI::App* app) {
  auto o = std::make_shared<ServiceOptions>();
  CLI::App* c = app->add_subcommand("service", "clearanced over gRPC on loopback: scan ingest and query latencies.");
  AddDatasetFlags(c, &o->data, "synthetic:room");
  c->add_option("--voxel-size", o->voxel_m, "the daemon's voxel size, metres")
      ->check(Positive())
      ->capture_default_str();
  c->add_option("--esdf", o->esdf, "the daemon's ESDF updater")
      ->check(CLI::IsMember({"incremental", "batch", "quasi"}))
      ->capture_default_str();
  c->add_option("--daemon", o->daemon, "the clearanced to start")->check(CLI::ExistingFile)->capture_default_str();
  AddJsonFlag(c, &o->json);
  return [o] { return RunService(*o); };
}

}  // namespace clearance::bench
