// clearance-bench soak: the daemon under a mixed load for minutes. One client streams scans at
// 2 cm (and now and then hangs up mid-stream), N clients check 1,000 spheres at a time, one plans,
// one saves, one sends calls whose deadline passes at once. Reports the daemon's RSS over time,
// p50/p99 per RPC and status codes per RPC; fails on a crash, an unexpected code, or a map that
// does not reload to the same answers.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <iostream>
#include <map>
#include <mutex>
#include <random>
#include <thread>

#include "bench_common.h"
#include "clearance/client/client.h"
#include "clearance/mapping/io/dataset.h"
#include "daemon_process.h"
#include "frame_message.h"

namespace clearance::bench {
namespace {

struct SoakOptions {
  double minutes{10.0};
  std::string dataset{"synthetic:room"};
  double voxel_m{0.02};
  int clients{4};
  std::string daemon{DaemonBesideThisProgram()};
  bool json{false};
};

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// Latencies and status codes per RPC, from every thread.
class Record {
 public:
  void Add(const std::string& rpc, double ms, grpc::StatusCode code, std::initializer_list<grpc::StatusCode> expected) {
    std::lock_guard<std::mutex> lock(mutex_);
    latencies_[rpc].push_back(ms);
    ++codes_[rpc][client::StatusCodeName(code)];
    bool ok = false;
    for (grpc::StatusCode e : expected) ok |= code == e;
    if (!ok) {
      ++unexpected_;
      if (first_unexpected_.empty()) first_unexpected_ = rpc + ": " + client::StatusCodeName(code);
    }
  }
  void Report(JsonObject* json) const {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [rpc, ms] : latencies_) {
      json->Add(rpc + "_calls", ms.size());
      json->Add(rpc + "_p50_ms", Median(ms));
      json->Add(rpc + "_p99_ms", Percentile(ms, 99.0));
      std::string codes;
      for (const auto& [name, n] : codes_.at(rpc))
        codes += (codes.empty() ? "" : ", ") + name + " " + std::to_string(n);
      json->Add(rpc + "_codes", codes);
    }
    json->Add("unexpected_codes", unexpected_);
    json->Add("first_unexpected", first_unexpected_);
  }
  size_t unexpected() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return unexpected_;
  }

 private:
  mutable std::mutex mutex_;
  std::map<std::string, std::vector<double>> latencies_;
  std::map<std::string, std::map<std::string, size_t>> codes_;
  size_t unexpected_{0};
  std::string first_unexpected_;
};

std::unique_ptr<client::Client> Connect(int port) {
  client::ClientOptions options;
  options.address = "127.0.0.1:" + std::to_string(port);
  options.timeout_s = 120;
  std::string error;
  return client::Client::Create(options, &error);
}

}  // namespace

int RunSoak(const SoakOptions& o) {
  auto fail = [](const Status& s) { return Fail("soak", s); };
  const double minutes = o.minutes, voxel = o.voxel_m;
  const int clients = o.clients;
  const std::string& dataset_spec = o.dataset;
  const std::string& daemon_path = o.daemon;

  auto dataset = io::OpenDataset(dataset_spec, io::DatasetOptions{});
  if (!dataset) return fail(dataset.error());
  std::vector<v1::ScanMessage> scans;
  for (int i = 0; i < (*dataset)->num_frames(); ++i) {
    auto frame = (*dataset)->LoadFrame(i);
    if (!frame) continue;
    scans.emplace_back();
    cli::FrameToScanMessage(*frame, "soak", &scans.back());
  }
  if (scans.empty()) return fail(InvalidArgument("the dataset has no usable frame"));

  DaemonProcess daemon;
  char voxel_text[32];
  std::snprintf(voxel_text, sizeof(voxel_text), "%g", voxel);
  if (Status s = daemon.Start(daemon_path, {"--voxel-size", voxel_text}); !s.ok()) return fail(s);
  auto control = Connect(daemon.port());
  v1::MapInfo info;
  // The first pass of the stream makes the map the checkers and the planner work on.
  {
    size_t next = 0;
    v1::StreamScansReply reply;
    grpc::Status s = control->StreamScans(
        [&](v1::ScanMessage* m) {
          if (next == scans.size()) return false;
          *m = scans[next++];
          return true;
        },
        &reply);
    if (!s.ok()) return fail(Internal("StreamScans: " + s.error_message()));
    if (!control->GetMapInfo(&info).ok()) return fail(Internal("GetMapInfo failed"));
  }
  v1::LoadRobotRequest load;
  load.set_robot_id("soak_sphere");
  load.mutable_free_sphere()->set_radius_m(0.1);
  auto set3 = [](v1::Vec3* v, const v1::Vec3& from) { *v = from; };
  set3(load.mutable_free_sphere()->mutable_lower_m(), info.bounds_min_m());
  set3(load.mutable_free_sphere()->mutable_upper_m(), info.bounds_max_m());
  v1::LoadRobotReply loaded;
  if (grpc::Status s = control->LoadRobot(load, &loaded); !s.ok())
    return fail(Internal("LoadRobot: " + s.error_message()));

  Record record;
  std::atomic<bool> stop{false};
  const auto t0 = Clock::now();
  const double run_s = minutes * 60.0;
  using Code = grpc::StatusCode;
  std::vector<std::thread> threads;

  // Scans, in streams of 20; every fourth stream is abandoned after 5 scans (the client goes away).
  threads.emplace_back([&] {
    auto c = Connect(daemon.port());
    size_t next = 0;
    for (int stream = 0; !stop; ++stream) {
      const bool abandon = stream % 4 == 3;
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
      v1::StreamScansReply reply;
      const auto t = Clock::now();
      auto writer = c->stub().StreamScans(&context, &reply);
      for (int k = 0; k < (abandon ? 5 : 20) && !stop; ++k) {
        if (!writer->Write(scans[next++ % scans.size()])) break;
      }
      if (abandon) context.TryCancel();
      writer->WritesDone();
      const grpc::Status s = writer->Finish();
      record.Add(
          abandon ? "StreamScans_abandoned" : "StreamScans", Ms(t), s.error_code(),
          abandon ? std::initializer_list<Code>{Code::OK, Code::CANCELLED} : std::initializer_list<Code>{Code::OK});
    }
  });
  // Sphere checkers: 1,000 spheres uniform in the map's bounds per call.
  for (int i = 0; i < clients; ++i) {
    threads.emplace_back([&, i] {
      auto c = Connect(daemon.port());
      std::mt19937 rng(100 + i);
      std::uniform_real_distribution<float> ux(info.bounds_min_m().x(), info.bounds_max_m().x()),
          uy(info.bounds_min_m().y(), info.bounds_max_m().y()), uz(info.bounds_min_m().z(), info.bounds_max_m().z()),
          ur(0.05f, 0.3f);
      std::vector<float> spheres;
      client::SphereResult result;
      while (!stop) {
        spheres.clear();
        for (int k = 0; k < 1000; ++k) spheres.insert(spheres.end(), {ux(rng), uy(rng), uz(rng), ur(rng)});
        const auto t = Clock::now();
        const grpc::Status s = c->CheckSpheres(spheres, 0.0f, &result);
        record.Add("CheckSpheres_1000", Ms(t), s.error_code(), {Code::OK});
      }
    });
  }
  // A planner: the flying sphere between random states, 0.2 s budgets.
  threads.emplace_back([&] {
    auto c = Connect(daemon.port());
    std::mt19937 rng(5);
    auto state = [&](v1::JointState* js) {
      const v1::Vec3 &lo = info.bounds_min_m(), &hi = info.bounds_max_m();
      for (auto [a, b] : {std::pair{lo.x(), hi.x()}, std::pair{lo.y(), hi.y()}, std::pair{lo.z(), hi.z()}}) {
        js->add_position(std::uniform_real_distribution<double>(a, b)(rng));
      }
    };
    while (!stop) {
      v1::MotionPlanRequest plan;
      plan.set_robot_id(loaded.robot_id());
      state(plan.mutable_start_state());
      state(plan.mutable_goal_state());
      plan.set_allowed_planning_time_s(0.2);
      v1::MotionPlanResponse response;
      const auto t = Clock::now();
      const grpc::Status s = c->Plan(plan, &response);
      record.Add("Plan", Ms(t), s.error_code(), {Code::OK});
    }
  });
  // A saver, every 10 s.
  threads.emplace_back([&] {
    auto c = Connect(daemon.port());
    while (!stop) {
      v1::SaveMapReply reply;
      const auto t = Clock::now();
      const grpc::Status s = c->SaveMap("soak.db", &reply);
      record.Add("SaveMap", Ms(t), s.error_code(), {Code::OK});
      for (int k = 0; k < 100 && !stop; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  // Impatient callers: large checks whose deadline passes at once, and they hang up.
  threads.emplace_back([&] {
    auto c = Connect(daemon.port());
    std::vector<float> spheres;
    for (int k = 0; k < 100000; ++k) spheres.insert(spheres.end(), {0.1f * (k % 50), 0.1f * (k % 37), 1.0f, 0.1f});
    v1::CheckSpheresRequest request;
    request.set_spheres_xyzr_f32(client::PackFloats(spheres));
    while (!stop) {
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(2));
      v1::CheckSpheresReply reply;
      const auto t = Clock::now();
      const grpc::Status s = c->stub().CheckSpheres(&context, request, &reply);
      record.Add("CheckSpheres_impatient", Ms(t), s.error_code(), {Code::OK, Code::DEADLINE_EXCEEDED});
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });

  // RSS every 5 s, and the map's own voxel data (TSDF + ESDF) beside it, so that the heap's growth
  // can be told from the map's; a crash ends the run.
  constexpr int kSampleSeconds = 5;
  constexpr size_t kPerMinute = 60 / kSampleSeconds;
  std::vector<double> rss, map_mib;
  double rss_after_1min = 0.0;
  bool crashed = false;
  auto monitor = Connect(daemon.port());
  while (Ms(t0) / 1000.0 < run_s) {
    std::this_thread::sleep_for(std::chrono::seconds(kSampleSeconds));
    if (!daemon.Alive()) {
      crashed = true;
      break;
    }
    rss.push_back(daemon.RssMiB());
    v1::MapInfo now;
    map_mib.push_back(monitor->GetMapInfo(&now).ok() ? (now.tsdf().bytes() + now.esdf().bytes()) / 1048576.0 : 0.0);
    if (rss_after_1min == 0.0 && Ms(t0) >= 60000.0) rss_after_1min = rss.back();
  }
  stop = true;
  for (auto& t : threads) t.join();

  // The map survives a save and a load: the same answers at a lattice of points before and after.
  bool map_same = false;
  if (!crashed) {
    // Abandoned streams' scans may still be queued: wait until the map stops changing.
    for (uint64_t last = 0; control->GetMapInfo(&info).ok();) {
      if (info.queued_scans() == 0 && info.map_version() == last) break;
      last = info.map_version();
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    std::vector<float> points;
    for (float z = info.bounds_min_m().z(); z < info.bounds_max_m().z(); z += 0.1f)
      for (float y = info.bounds_min_m().y(); y < info.bounds_max_m().y(); y += 0.1f)
        for (float x = info.bounds_min_m().x(); x < info.bounds_max_m().x(); x += 0.1f)
          points.insert(points.end(), {x, y, z});
    client::DistanceResult before, after;
    v1::SaveMapReply saved;
    v1::LoadMapReply reloaded;
    map_same = control->QueryDistance(points, &before, false).ok() && control->SaveMap("soak_final.db", &saved).ok() &&
               control->LoadMap("soak_final.db", &reloaded).ok() &&
               control->QueryDistance(points, &after, false).ok() && before.distances_m == after.distances_m &&
               before.observed == after.observed;
  }
  const double rss_end = rss.empty() ? 0.0 : rss.back();
  const int exit_code = crashed ? -1 : daemon.Stop();

  JsonObject json;
  json.Add("benchmark", "soak");
  json.Add("dataset", dataset_spec);
  json.Add("voxel_size_m", voxel);
  json.Add("minutes", Ms(t0) / 60000.0);
  json.Add("sphere_clients", clients);
  json.Add("crashed", crashed);
  json.Add("daemon_exit_code", exit_code);
  json.Add("rss_after_1min_mib", rss_after_1min);
  json.Add("rss_end_mib", rss_end);
  json.Add("rss_end_over_1min", rss_after_1min > 0.0 ? rss_end / rss_after_1min : 0.0);
  // The same comparison free of the save cycle's phase (a save pins a snapshot for tens of
  // seconds at 2 cm, and the RSS swings by hundreds of MiB with it): the largest RSS of the
  // second minute against the largest of the last minute. A leak grows both the peaks and the troughs.
  if (rss.size() >= 3 * kPerMinute) {
    const double second = *std::max_element(rss.begin() + kPerMinute, rss.begin() + 2 * kPerMinute);
    const double last = *std::max_element(rss.end() - kPerMinute, rss.end());
    json.Add("rss_peak_minute_2_mib", second);
    json.Add("rss_peak_last_minute_mib", last);
    json.Add("rss_peak_last_over_minute_2", last / second);
  }
  auto every_minute = [&](const std::vector<double>& v) {
    std::string series;
    for (size_t i = 0; i < v.size(); i += kPerMinute)
      series += (series.empty() ? "" : " ") + std::to_string(static_cast<int>(v[i]));
    return series;
  };
  json.Add("rss_mib_every_minute", every_minute(rss));
  json.Add("map_voxel_data_mib_every_minute", every_minute(map_mib));
  record.Report(&json);
  json.Add("map_reloads_the_same", map_same);
  std::cout << (o.json ? json.ToJson() : json.ToTable()) << std::endl;
  return !crashed && exit_code == 0 && record.unexpected() == 0 && map_same ? 0 : 1;
}

Run AddSoak(CLI::App* app) {
  auto o = std::make_shared<SoakOptions>();
  CLI::App* c = app->add_subcommand("soak", "clearanced under a mixed load for minutes.");
  c->add_option("--minutes", o->minutes, "how long")->check(Positive())->capture_default_str();
  c->add_option("--dataset", o->dataset, "the scan stream, replayed in a loop")->capture_default_str();
  c->add_option("--voxel-size", o->voxel_m, "the daemon's voxel size, metres")
      ->check(Positive())
      ->capture_default_str();
  c->add_option("--clients", o->clients, "concurrent CheckSpheres clients of 1,000 spheres")
      ->check(Count())
      ->capture_default_str();
  c->add_option("--daemon", o->daemon, "the clearanced to start")->check(CLI::ExistingFile)->capture_default_str();
  AddJsonFlag(c, &o->json);
  return [o] { return RunSoak(*o); };
}

}  // namespace clearance::bench
