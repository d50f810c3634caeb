// clearance-bench deadlines: how long clearanced keeps working after a caller's deadline, and how
// well Plan and Optimize keep their budgets. Each runaway request (work that would take seconds
// or minutes) is sent with a short deadline; the daemon's CPU time (all its threads, from
// /proc/PID/task/*/schedstat) is sampled every 2 ms, and the work is taken to have ended at the
// end of the last 10 ms window in which the daemon used more than half a core. The overshoot is
// that end minus the deadline. Budgeted requests (planners that use their whole budget, chomp and
// the optimiser over many waypoints) are sent with a long deadline and timed against their budget.

#include <dirent.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>
#include <thread>
#include <vector>

#include "bench_common.h"
#include "clearance/client/client.h"
#include "clearance/mapping/io/dataset.h"
#include "daemon_process.h"
#include "frame_message.h"

namespace clearance::bench {
namespace {

struct DeadlineOptions {
  std::string dataset{"synthetic:room"};
  double voxel_m{0.02};
  double deadline_ms{200.0};
  double budget_s{1.0};
  int repeat{3};
  std::string daemon{DaemonBesideThisProgram()};
  std::vector<std::string> cases;  // empty: every case
  int cpu_hogs{0};
  bool json{false};
};

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// The CPU time of every thread of `pid`, in seconds (threads that ended are not counted, so the
// samples are compared as windows, and a thread's exit can only hide work, never invent it).
double CpuSeconds(pid_t pid) {
  const std::string dir = "/proc/" + std::to_string(pid) + "/task";
  DIR* d = opendir(dir.c_str());
  if (d == nullptr) return 0.0;
  double total = 0.0;
  while (dirent* e = readdir(d)) {
    if (e->d_name[0] == '.') continue;
    std::ifstream in(dir + "/" + e->d_name + "/schedstat");
    double ns = 0.0;
    if (in >> ns) total += ns * 1e-9;
  }
  closedir(d);
  return total;
}

// Samples the daemon's CPU while `call` runs and afterwards until it has been quiet for `quiet_s`
// (or `max_s` passed); returns the end of its last busy window, seconds after `t0`.
struct Busy {
  double reply_s = 0.0;     // when the call returned
  double work_end_s = 0.0;  // end of the last busy window
  grpc::StatusCode code = grpc::StatusCode::OK;
  std::string message;
};
Busy Measure(pid_t pid, Clock::time_point t0, const std::function<grpc::Status()>& call, double quiet_s = 0.4,
             double max_s = 120.0) {
  Busy busy;
  std::atomic<bool> done{false};
  std::thread caller([&] {
    const grpc::Status s = call();
    busy.reply_s = Seconds(t0, Clock::now());
    busy.code = s.error_code();
    busy.message = s.error_message();
    done = true;
  });
  constexpr double kWindow = 0.010;
  double window_start = 0.0, window_cpu = CpuSeconds(pid);
  double last_busy_end = 0.0;
  for (;;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    const double now = Seconds(t0, Clock::now());
    if (now - window_start < kWindow) continue;
    const double cpu = CpuSeconds(pid);
    if ((cpu - window_cpu) > 0.5 * (now - window_start)) last_busy_end = now;
    window_start = now;
    window_cpu = cpu;
    if (done && now - std::max(last_busy_end, busy.reply_s) > quiet_s) break;
    if (now > max_s) break;
  }
  caller.join();
  busy.work_end_s = last_busy_end;
  return busy;
}

std::string Num(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.1f", v);
  return text;
}

// A URDF chain of `links` links, each a 0.1 m rod with one collision sphere, joined by revolute
// joints about alternating axes: many sphere pairs for LoadRobot's self-collision sampling.
std::string ChainUrdf(int links) {
  std::ostringstream u;
  u << "<robot name=\"chain\">\n<link name=\"l0\"/>\n";
  for (int i = 1; i <= links; ++i) {
    u << "<link name=\"l" << i << "\"><collision><origin xyz=\"0 0 0.05\"/><geometry><sphere radius=\"0.03\"/>"
      << "</geometry></collision></link>\n"
      << "<joint name=\"j" << i << "\" type=\"revolute\"><parent link=\"l" << i - 1 << "\"/><child link=\"l" << i
      << "\"/><origin xyz=\"0 0 " << (i == 1 ? 0.0 : 0.1) << "\"/><axis xyz=\"" << (i % 2) << " " << (1 - i % 2)
      << " 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n";
  }
  u << "</robot>\n";
  return u.str();
}

}  // namespace

int RunDeadlines(const DeadlineOptions& o) {
  auto fail = [](const Status& s) { return Fail("deadlines", s); };
  const double voxel = o.voxel_m, deadline_ms = o.deadline_ms, budget_s = o.budget_s;
  const int repeat = o.repeat, hogs = o.cpu_hogs;
  const std::string& dataset_spec = o.dataset;
  const std::string& daemon_path = o.daemon;

  auto dataset = io::OpenDataset(dataset_spec, io::DatasetOptions{});
  if (!dataset) return fail(dataset.error());
  DaemonProcess daemon;
  char voxel_text[32];
  std::snprintf(voxel_text, sizeof(voxel_text), "%g", voxel);
  if (Status s = daemon.Start(daemon_path, {"--voxel-size", voxel_text}); !s.ok()) return fail(s);
  client::ClientOptions options;
  options.address = "127.0.0.1:" + std::to_string(daemon.port());
  options.timeout_s = 600;
  std::string error;
  auto c = client::Client::Create(options, &error);
  if (!c) return fail(Internal(error));

  // The map.
  int next = 0;
  v1::StreamScansReply streamed;
  grpc::Status st = c->StreamScans(
      [&](v1::ScanMessage* m) {
        while (next < (*dataset)->num_frames()) {
          auto frame = (*dataset)->LoadFrame(next++);
          if (!frame) continue;
          cli::FrameToScanMessage(*frame, "deadlines", m);
          return true;
        }
        return false;
      },
      &streamed);
  if (!st.ok()) return fail(Internal("StreamScans: " + st.error_message()));
  v1::MapInfo info;
  // Every scan fused and published, and the daemon idle (no update in flight).
  for (double cpu = CpuSeconds(daemon.pid());;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    const double now = CpuSeconds(daemon.pid());
    if (!c->GetMapInfo(&info).ok()) return fail(Internal("GetMapInfo failed"));
    if (info.queued_scans() == 0 && now - cpu < 0.01) break;
    cpu = now;
  }
  std::cerr << "deadlines: map version " << info.map_version() << " ready (" << info.tsdf().blocks() << " blocks)\n";
  v1::LoadRobotRequest load;
  load.set_robot_id("sphere");
  load.mutable_free_sphere()->set_radius_m(0.1);
  *load.mutable_free_sphere()->mutable_lower_m() = info.bounds_min_m();
  *load.mutable_free_sphere()->mutable_upper_m() = info.bounds_max_m();
  v1::LoadRobotReply loaded;
  if (grpc::Status s = c->LoadRobot(load, &loaded); !s.ok()) return fail(Internal("LoadRobot: " + s.error_message()));
  const v1::Vec3 &lo = info.bounds_min_m(), &hi = info.bounds_max_m();
  const double mid[3] = {0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()), 0.5 * (lo.z() + hi.z())};
  // The planning problems' ends: the two observed points 0.4 m clear of everything that lie
  // farthest apart on a 0.25 m lattice.
  std::vector<float> lattice;
  for (double z = lo.z(); z < hi.z(); z += 0.25)
    for (double y = lo.y(); y < hi.y(); y += 0.25)
      for (double x = lo.x(); x < hi.x(); x += 0.25) lattice.insert(lattice.end(), {float(x), float(y), float(z)});
  client::DistanceResult clear_of;
  if (grpc::Status s = c->QueryDistance(lattice, &clear_of, false); !s.ok())
    return fail(Internal("QueryDistance: " + s.error_message()));
  std::vector<size_t> open;
  for (size_t i = 0; i < clear_of.distances_m.size(); ++i)
    if (clear_of.observed[i] && clear_of.distances_m[i] > 0.4f) open.push_back(i);
  if (open.size() < 2) return fail(FailedPrecondition("the map has no two points 0.4 m clear of everything"));
  double ends[2][3] = {}, farthest = -1.0;
  for (size_t a : open)
    for (size_t b : open) {
      const float* p = &lattice[3 * a];
      const float* q = &lattice[3 * b];
      const double d = std::hypot(p[0] - q[0], p[1] - q[1], p[2] - q[2]);
      if (d > farthest) {
        farthest = d;
        for (int k = 0; k < 3; ++k) ends[0][k] = p[k], ends[1][k] = q[k];
      }
    }

  JsonObject json;
  json.Add("benchmark", "deadlines");
  json.Add("dataset", dataset_spec);
  json.Add("voxel_size_m", voxel);
  json.Add("deadline_ms", deadline_ms);
  json.Add("budget_s", budget_s);
  json.Add("cpu_hogs", hogs);
  json.Add("map_version", static_cast<long long>(info.map_version()));
  json.Add("map_blocks", static_cast<long long>(info.tsdf().blocks()));
  // Other work on the machine, for the cases' whole run.
  std::atomic<bool> hogs_stop{false};
  std::vector<std::thread> hog_threads;
  for (int i = 0; i < hogs; ++i) {
    hog_threads.emplace_back([&hogs_stop] {
      for (volatile uint64_t spin = 0; !hogs_stop.load(std::memory_order_relaxed);) spin = spin + 1;
    });
  }
  struct StopHogs {
    std::atomic<bool>& stop;
    std::vector<std::thread>& threads;
    ~StopHogs() {
      stop = true;
      for (std::thread& t : threads) t.join();
    }
  } stop_hogs{hogs_stop, hog_threads};
  double worst_overshoot_ms = 0.0, worst_budget_ratio = 0.0;
  auto selected = [&](const std::string& name) {
    if (o.cases.empty()) return true;
    for (const std::string& item : o.cases)
      if (!item.empty() && name.find(item) != std::string::npos) return true;
    return false;
  };
  bool all_ok = true;

  using v1::CheckMotionsReply;
  auto& planning = c->planning_stub();
  auto& mapping = c->stub();

  // Budgets: the reply's time over the budget asked for.
  std::string plan_result;    // the last Plan's error_code_name
  double plan_length = -1.0;  // the last Plan's path length (-1: none)
  auto budgeted = [&](const std::string& name, const std::function<grpc::Status(grpc::ClientContext*)>& rpc) {
    if (!selected(name)) return;
    double worst = 0.0;
    std::string code, runs, lengths;
    for (int r = 0; r < repeat; ++r) {
      plan_result.clear();
      plan_length = -1.0;
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
      const auto t0 = Clock::now();
      const grpc::Status s = rpc(&context);
      const double ratio = Seconds(t0, Clock::now()) / budget_s;
      char text[16];
      std::snprintf(text, sizeof text, "%.3f", ratio);
      runs += (runs.empty() ? "" : " ") + std::string(text);
      if (plan_length >= 0.0) {
        std::snprintf(text, sizeof text, "%.3f", plan_length);
        lengths += (lengths.empty() ? "" : " ") + std::string(text);
      }
      if (ratio >= worst) {  // the worst run's code and stages
        worst = ratio;
        code = client::StatusCodeName(s.error_code());
        if (!plan_result.empty()) code += " " + plan_result;
      }
      if (s.error_code() == grpc::StatusCode::INTERNAL || s.error_code() == grpc::StatusCode::UNKNOWN) {
        all_ok = false;
        std::cerr << name << ": " << code << ": " << s.error_message() << "\n";
      }
    }
    json.Add(name + "_code", code);
    json.Add(name + "_time_over_budget", worst);
    json.Add(name + "_time_over_budget_runs", runs);
    if (!lengths.empty()) json.Add(name + "_path_lengths", lengths);  // what the budget bought
    worst_budget_ratio = std::max(worst_budget_ratio, worst);
  };
  // Corner to corner through the room, unknown space free (so no endpoint is refused).
  auto plan = [&](const std::string& planner, int waypoints) {
    return [&, planner, waypoints](grpc::ClientContext* ctx) {
      v1::MotionPlanRequest r;
      r.set_robot_id(loaded.robot_id());
      r.set_planner_id(planner);
      r.set_allowed_planning_time_s(budget_s);
      r.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
      for (double v : ends[0]) r.mutable_start_state()->add_position(v);
      for (double v : ends[1]) r.mutable_goal_state()->add_position(v);
      if (waypoints > 0) r.mutable_optimizer()->set_waypoints(waypoints);
      v1::MotionPlanResponse response;
      const grpc::Status s = planning.Plan(ctx, r, &response);
      plan_result = response.error_code_name();
      for (const v1::StageTiming& t : response.stages()) plan_result += " " + t.stage() + " " + Num(t.ms()) + " ms";
      plan_result += ", in all " + Num(response.planning_time_s() * 1000.0) + " ms";
      if (response.error_code_name() == "SUCCESS") plan_length = response.path_length();
      return s;
    };
  };
  budgeted("plan_rrtstar", plan("RRTstar", 0));
  budgeted("plan_bitstar", plan("BITstar", 0));
  budgeted("plan_prm", plan("PRM", 0));
  budgeted("plan_chomp_10000_waypoints", plan("chomp", 10000));
  budgeted("plan_rrtconnect_chomp_10000_waypoints", plan("RRTConnect+chomp", 10000));
  budgeted("optimize_10000_waypoints", [&](grpc::ClientContext* ctx) {
    v1::OptimizeRequest r;
    r.set_robot_id(loaded.robot_id());
    r.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
    const double seed[6] = {ends[0][0], ends[0][1], ends[0][2], ends[1][0], ends[1][1], ends[1][2]};
    r.set_seed_f64(client::PackDoubles(seed));
    r.mutable_optimizer()->set_waypoints(10000);
    r.mutable_optimizer()->set_max_iterations(100000);
    r.mutable_optimizer()->set_time_limit_s(budget_s);
    v1::OptimizeReply reply;
    return planning.Optimize(ctx, r, &reply);
  });

  // Runaway requests: each must be refused or stopped; the daemon's work must end soon after.
  auto runaway = [&](const std::string& name, const std::function<grpc::Status(grpc::ClientContext*)>& rpc,
                     const std::function<grpc::Status()>& prepare = {}) {
    if (!selected(name)) return;
    double worst = -1e9, reply_worst = 0.0;
    std::string codes;
    for (int r = 0; r < repeat; ++r) {
      if (prepare) {
        if (grpc::Status s = prepare(); !s.ok()) {
          all_ok = false;
          std::cerr << name << ": preparing: " << s.error_message() << "\n";
        }
      }
      const auto t0 = Clock::now();
      const Busy b = Measure(daemon.pid(), t0, [&] {
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() +
                             std::chrono::microseconds(static_cast<int64_t>(deadline_ms * 1000)));
        return rpc(&context);
      });
      const double overshoot_ms = (b.work_end_s - deadline_ms / 1000.0) * 1000.0;
      worst = std::max(worst, overshoot_ms);
      reply_worst = std::max(reply_worst, b.reply_s * 1000.0);
      codes = client::StatusCodeName(b.code);
      if (b.code != grpc::StatusCode::OK && b.code != grpc::StatusCode::DEADLINE_EXCEEDED)
        json.Add(name + "_message", b.message);
      if (b.code == grpc::StatusCode::INTERNAL || b.code == grpc::StatusCode::UNKNOWN ||
          b.code == grpc::StatusCode::UNAVAILABLE) {
        all_ok = false;
        std::cerr << name << ": " << codes << ": " << b.message << "\n";
      }
      if (!daemon.Alive()) {
        all_ok = false;
        break;
      }
    }
    json.Add(name + "_code", codes);
    json.Add(name + "_reply_ms", reply_worst);
    json.Add(name + "_work_past_deadline_ms", std::max(0.0, worst));
    worst_overshoot_ms = std::max(worst_overshoot_ms, worst);
  };

  runaway("check_motions", [&](grpc::ClientContext* ctx) {
    v1::CheckMotionsRequest r;
    r.set_robot_id(loaded.robot_id());
    r.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
    r.mutable_options()->set_motion_check(v1::MOTION_CHECK_DISCRETE);
    r.mutable_options()->set_motion_resolution(1e-5);
    std::vector<double> from, to;
    for (int i = 0; i < 100; ++i) {  // 9.9 M samples: within service.max_motion_samples
      from.insert(from.end(), {mid[0] - 0.5, mid[1], mid[2]});
      to.insert(to.end(), {mid[0] + 0.49, mid[1], mid[2]});
    }
    r.set_from_states_f64(client::PackDoubles(from));
    r.set_to_states_f64(client::PackDoubles(to));
    CheckMotionsReply reply;
    return planning.CheckMotions(ctx, r, &reply);
  });
  runaway("check_motions_certified", [&](grpc::ClientContext* ctx) {
    v1::CheckMotionsRequest r;
    r.set_robot_id(loaded.robot_id());
    r.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
    r.mutable_options()->set_motion_resolution(1e-3);
    std::vector<double> from, to;
    for (int i = 0; i < 3000; ++i) {  // ~6 M samples
      const double s = 0.5 * std::sin(0.37 * i), t = 0.5 * std::cos(0.23 * i);
      from.insert(from.end(), {mid[0] + s, mid[1] + t, lo.z() + 0.2});
      to.insert(to.end(), {mid[0] - t, mid[1] - s, hi.z() - 0.2});
    }
    r.set_from_states_f64(client::PackDoubles(from));
    r.set_to_states_f64(client::PackDoubles(to));
    CheckMotionsReply reply;
    return planning.CheckMotions(ctx, r, &reply);
  });
  runaway("check_trajectory", [&](grpc::ClientContext* ctx) {
    v1::CheckTrajectoryRequest r;
    r.set_robot_id(loaded.robot_id());
    r.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
    r.mutable_options()->set_motion_check(v1::MOTION_CHECK_DISCRETE);
    r.mutable_options()->set_motion_resolution(1e-5);
    std::vector<double> w;
    for (int i = 0; i < 30; ++i) w.insert(w.end(), {mid[0] + (i % 2 ? 0.5 : -0.5), mid[1], mid[2]});
    r.set_waypoints_f64(client::PackDoubles(w));
    v1::CheckTrajectoryReply reply;
    return planning.CheckTrajectory(ctx, r, &reply);
  });
  const std::string chain = ChainUrdf(1000);
  runaway("load_robot_1000_links", [&](grpc::ClientContext* ctx) {
    v1::LoadRobotRequest r;
    r.set_robot_id("chain");
    r.set_urdf_xml(chain);
    v1::LoadRobotReply reply;
    return planning.LoadRobot(ctx, r, &reply);
  });
  v1::CheckSpheresRequest spheres_1m;  // built before the clock starts
  {
    // The largest request the default service.max_message_bytes (16 MiB) takes: 1 M spheres.
    std::vector<float> s;
    s.reserve(4 * 1'000'000);
    for (int i = 0; i < 1'000'000; ++i) {
      s.insert(s.end(), {static_cast<float>(lo.x() + (hi.x() - lo.x()) * ((i % 997) / 997.0)),
                         static_cast<float>(lo.y() + (hi.y() - lo.y()) * ((i % 991) / 991.0)),
                         static_cast<float>(lo.z() + (hi.z() - lo.z()) * ((i % 983) / 983.0)), 0.1f});
    }
    spheres_1m.set_spheres_xyzr_f32(client::PackFloats(s));
  }
  runaway("check_spheres_1m", [&](grpc::ClientContext* ctx) {
    v1::CheckSpheresReply reply;
    return mapping.CheckSpheres(ctx, spheres_1m, &reply);
  });
  runaway("esdf_grid", [&](grpc::ClientContext* ctx) {
    v1::GetEsdfGridRequest r;
    *r.mutable_box()->mutable_min_m() = lo;
    *r.mutable_box()->mutable_max_m() = hi;
    auto reader = mapping.GetEsdfGrid(ctx, r);
    v1::EsdfGridChunk chunk;
    while (reader->Read(&chunk)) {
    }
    return reader->Finish();
  });
  // A new map version before each, so the mesh is rebuilt (a cached mesh is no work).
  uint64_t mesh_version = 0;
  runaway(
      "mesh",
      [&](grpc::ClientContext* ctx) {
        v1::GetMeshRequest r;
        r.set_min_map_version(mesh_version);
        auto reader = mapping.GetMesh(ctx, r);
        v1::MeshChunk chunk;
        while (reader->Read(&chunk)) {
        }
        return reader->Finish();
      },
      [&] {
        v1::ClearRegionRequest clear;
        v1::Vec3 *a = clear.mutable_box()->mutable_min_m(), *b = clear.mutable_box()->mutable_max_m();
        a->set_x(mid[0]), a->set_y(mid[1]), a->set_z(mid[2]);
        b->set_x(mid[0] + 0.1), b->set_y(mid[1] + 0.1), b->set_z(mid[2] + 0.1);
        clear.set_clear_to(v1::CLEAR_TO_FREE);
        v1::ClearRegionReply cleared;
        const grpc::Status s = c->ClearRegion(clear, &cleared);
        mesh_version = cleared.map_version();
        return s;
      });
  runaway("clear_region_unknown_everything", [&](grpc::ClientContext* ctx) {
    v1::ClearRegionRequest clear;
    clear.mutable_box()->mutable_min_m()->set_x(-1e4);
    clear.mutable_box()->mutable_min_m()->set_y(-1e4);
    clear.mutable_box()->mutable_min_m()->set_z(-1e4);
    clear.mutable_box()->mutable_max_m()->set_x(1e4);
    clear.mutable_box()->mutable_max_m()->set_y(1e4);
    clear.mutable_box()->mutable_max_m()->set_z(1e4);
    clear.set_clear_to(v1::CLEAR_TO_UNKNOWN);
    v1::ClearRegionReply reply;
    return mapping.ClearRegion(ctx, clear, &reply);
  });

  json.Add("work_past_deadline_ms_max", std::max(0.0, worst_overshoot_ms));
  json.Add("time_over_budget_max", worst_budget_ratio);
  const bool alive = daemon.Alive();
  json.Add("daemon_alive", alive);
  json.Add("daemon_exit_code", daemon.Stop());
  std::cout << (o.json ? json.ToJson() : json.ToTable()) << std::endl;
  return alive && all_ok ? 0 : 1;
}

Run AddDeadlines(CLI::App* app) {
  auto o = std::make_shared<DeadlineOptions>();
  CLI::App* c =
      app->add_subcommand("deadlines", "Work past a caller's deadline, and Plan/Optimize budgets, on clearanced.");
  c->add_option("--dataset", o->dataset, "the scans the map is built from")->capture_default_str();
  c->add_option("--voxel-size", o->voxel_m, "the daemon's voxel size, metres")
      ->check(Positive())
      ->capture_default_str();
  c->add_option("--deadline-ms", o->deadline_ms, "the runaway requests' deadline")
      ->check(Positive())
      ->capture_default_str();
  c->add_option("--budget-s", o->budget_s, "Plan and Optimize budgets")->check(Positive())->capture_default_str();
  c->add_option("--repeat", o->repeat, "runs of each case; the worst is reported")
      ->check(Count())
      ->capture_default_str();
  c->add_option("--daemon", o->daemon, "the clearanced to start")->check(CLI::ExistingFile)->capture_default_str();
  c->add_option("--cases", o->cases, "only the cases whose names contain one of these (default: every case)")
      ->delimiter(',');
  c->add_option("--cpu-hogs", o->cpu_hogs,
                "threads of this program that spin at the daemon's priority during the cases, as other work on a "
                "shared machine would")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  AddJsonFlag(c, &o->json);
  return [o] { return RunDeadlines(*o); };
}

}  // namespace clearance::bench
