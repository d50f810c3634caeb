#include "plan_commands.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <vector>

#include "cli_common.h"
#include "cli_options.h"

namespace clearance::cli {
namespace {

namespace v1 = clearance::v1;

bool ReadFile(const std::string& path, std::string* text) {
  std::string error;
  return client::ReadTextFile(path, text, &error);
}

// Loads the robot the options describe: --urdf FILE [--spheres YAML] [--srdf FILE], or
// --free-sphere R --bounds X0,Y0,Z0,X1,Y1,Z1. Returns 0 and fills `reply`, or the exit code.
int LoadRobot(client::Client& client, const RobotOptions& o, v1::LoadRobotReply* reply) {
  v1::LoadRobotRequest request;
  request.set_robot_id(o.robot_id);
  if (o.free_sphere_m) {
    if (o.bounds_m.size() != 6) return Fail("--free-sphere needs --bounds X0,Y0,Z0,X1,Y1,Z1 (metres)");
    const std::vector<double>& b = o.bounds_m;
    v1::FreeSphereRobot* f = request.mutable_free_sphere();
    f->set_radius_m(*o.free_sphere_m);
    f->mutable_lower_m()->set_x(b[0]);
    f->mutable_lower_m()->set_y(b[1]);
    f->mutable_lower_m()->set_z(b[2]);
    f->mutable_upper_m()->set_x(b[3]);
    f->mutable_upper_m()->set_y(b[4]);
    f->mutable_upper_m()->set_z(b[5]);
    if (request.robot_id().empty()) request.set_robot_id("free_sphere");
  } else if (!o.urdf.empty()) {
    if (!ReadFile(o.urdf, request.mutable_urdf_xml())) return Fail("cannot read " + o.urdf);
    if (!o.spheres.empty() && !ReadFile(o.spheres, request.mutable_sphere_yaml())) {
      return Fail("cannot read " + o.spheres);
    }
    if (!o.srdf.empty() && !ReadFile(o.srdf, request.mutable_srdf_xml())) return Fail("cannot read " + o.srdf);
  } else {
    return Fail("give the robot: --urdf FILE [--spheres YAML] [--srdf FILE], or --free-sphere R --bounds ...");
  }
  grpc::Status s = client.LoadRobot(request, reply);
  if (!s.ok()) return FailRpc("LoadRobot", s);
  // Said when the robot is loaded, not again by every later call that finds it loaded.
  if (!reply->unchanged()) {
    for (const std::string& w : reply->warnings())
      std::fprintf(stderr, "clearance: robot %s: %s\n", reply->robot_id().c_str(), w.c_str());
  }
  if (!o.group.empty()) {
    bool known = false;
    std::string names;
    for (const v1::PlanningGroupInfo& g : reply->groups()) {
      known |= g.name() == o.group;
      names += (names.empty() ? "" : ", ") + g.name();
    }
    if (!known) {
      return Fail("--group " + o.group + ": robot " + reply->robot_id() + " has " +
                  (names.empty() ? std::string("no groups (give its --srdf)") : "groups " + names));
    }
  }
  return 0;
}

// --checker (or `checker` in its place), --unknown, --margin into CheckOptions. The values were
// checked when the command line was read.
void ToProto(const CheckerOptions& o, const std::string& checker, v1::CheckOptions* out) {
  out->set_checker(checker == "occupancy" ? v1::CHECKER_OCCUPANCY : v1::CHECKER_ESDF);
  out->set_unknown_policy(o.unknown == "free" ? v1::UNKNOWN_POLICY_FREE : v1::UNKNOWN_POLICY_OCCUPIED);
  if (o.margin_m) out->set_margin_m(*o.margin_m);
}

std::string JsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

// The trajectory as CSV (time_s, joints…) or JSON, by the file's extension.
bool WriteTrajectory(const std::string& path, const v1::MotionPlanResponse& r) {
  const v1::RobotTrajectory& t = r.trajectory();
  const std::vector<double> q = client::UnpackDoubles(t.positions_f64());
  const std::vector<double> times = client::UnpackDoubles(t.times_from_start_s_f64());
  const size_t n = static_cast<size_t>(t.joint_names_size());
  std::ofstream out(path);
  if (!out) return false;
  char b[64];
  auto num = [&](double v) {
    std::snprintf(b, sizeof(b), "%.9g", v);
    return std::string(b);
  };
  const bool json = path.size() > 5 && path.compare(path.size() - 5, 5, ".json") == 0;
  if (json) {
    out << "{\"planner\": " << JsonString(r.planner_id()) << ", \"error_code\": " << JsonString(r.error_code_name())
        << ", \"planning_time_s\": " << num(r.planning_time_s()) << ", \"path_length\": " << num(r.path_length())
        << ", \"min_clearance_m\": " << num(r.min_clearance_m()) << ", \"map_version\": " << r.map_version()
        << ",\n \"joint_names\": [";
    for (size_t j = 0; j < n; ++j) out << (j ? ", " : "") << JsonString(t.joint_names(static_cast<int>(j)));
    out << "],\n \"waypoints\": [\n";
    for (size_t i = 0; i < t.num_waypoints(); ++i) {
      out << "  {\"time_s\": " << num(times[i]) << ", \"positions\": [";
      for (size_t j = 0; j < n; ++j) out << (j ? ", " : "") << num(q[i * n + j]);
      out << "]}" << (i + 1 < t.num_waypoints() ? "," : "") << "\n";
    }
    out << " ]}\n";
  } else {
    out << "time_s";
    for (size_t j = 0; j < n; ++j) out << "," << t.joint_names(static_cast<int>(j));
    out << "\n";
    for (size_t i = 0; i < t.num_waypoints(); ++i) {
      out << num(times[i]);
      for (size_t j = 0; j < n; ++j) out << "," << num(q[i * n + j]);
      out << "\n";
    }
  }
  return static_cast<bool>(out);
}

// States from --states "q,q,…;q,q,…", --states-file (CSV, one state per line, '#' comments and a
// header line of names are skipped; after a "time_s,..." header the first column is the time; or
// FILE.json, the trajectory `plan --out FILE.json` writes),
// or --random N (uniform within the limits, seed 1).
int States(const CheckOptions& o, const v1::LoadRobotReply& robot, std::vector<double>* states) {
  const size_t n = static_cast<size_t>(robot.joints_size());
  std::vector<std::string> lines;
  if (!o.states.empty()) {
    std::stringstream in(o.states);
    for (std::string line; std::getline(in, line, ';');) lines.push_back(line);
  } else if (!o.states_file.empty()) {
    const std::string& path = o.states_file;
    std::ifstream in(path);
    if (!in) return Fail("cannot read " + path);
    const bool json_file = path.size() > 5 && path.compare(path.size() - 5, 5, ".json") == 0;
    if (json_file) {
      // The trajectory JSON `clearance plan --out FILE.json` writes: every "positions": [...] array.
      std::stringstream text;
      text << in.rdbuf();
      const std::string json = text.str();
      for (size_t at = json.find("\"positions\""); at != std::string::npos; at = json.find("\"positions\"", at + 1)) {
        const size_t open = json.find('[', at), close = json.find(']', at);
        if (open == std::string::npos || close == std::string::npos || close < open) {
          return Fail(path + ": a \"positions\" entry has no [...] array");
        }
        lines.push_back(json.substr(open + 1, close - open - 1));
      }
      if (lines.empty()) return Fail(path + ": no \"positions\" arrays (expected the JSON of clearance plan --out)");
    }
    bool timed = false;  // a trajectory written by `clearance plan --out`: time_s, joints...
    for (std::string line; !json_file && std::getline(in, line);) {
      if (line.empty() || line[0] == '#') continue;
      if (line.find_first_of("abcdfghijklmnopqrstuvwxyzABCDFGHIJKLMNOPQRSTUVWXYZ_") != std::string::npos) {
        timed = line.compare(0, 7, "time_s,") == 0;  // a header line
        continue;
      }
      lines.push_back(timed ? line.substr(line.find(',') + 1) : line);
    }
  } else if (o.random) {
    std::mt19937_64 rng(1);
    for (long s = 0; s < *o.random; ++s) {
      for (const v1::JointInfo& j : robot.joints())
        states->push_back(std::uniform_real_distribution<double>(j.lower(), j.upper())(rng));
    }
    return 0;
  } else {
    return Fail("give states: --states \"q1,q2,...;q1,q2,...\", --states-file FILE.csv|FILE.json or --random N");
  }
  for (size_t i = 0; i < lines.size(); ++i) {
    std::vector<double> q;
    if (!ParseNumbers(lines[i], ',', &q) || q.size() != n) {
      return Fail("state " + std::to_string(i) + " ('" + lines[i] + "') needs " + std::to_string(n) + " numbers");
    }
    states->insert(states->end(), q.begin(), q.end());
  }
  if (states->empty()) return Fail("no states given");
  return 0;
}

const char* VerdictName(int v) {
  switch (v) {
    case v1::STATE_VERDICT_VALID:
      return "valid";
    case v1::STATE_VERDICT_OUT_OF_BOUNDS:
      return "out_of_bounds";
    case v1::STATE_VERDICT_SELF_COLLISION:
      return "self_collision";
    case v1::STATE_VERDICT_ENVIRONMENT:
      return "environment";
  }
  return "unspecified";
}

}  // namespace

namespace {

// --urdf ... | --free-sphere ...: both commands load their robot the same way.
void AddRobotOptions(CLI::App* command, RobotOptions* o) {
  command->add_option("--urdf", o->urdf, "the robot's URDF (with collision spheres, or --spheres)")
      ->check(CLI::ExistingFile)
      ->group("Robot");
  command->add_option("--spheres", o->spheres, "sphere YAML for a URDF without spheres (cuRobo's format)")
      ->check(CLI::ExistingFile)
      ->group("Robot");
  command->add_option("--srdf", o->srdf, "SRDF: planning groups and the self-collision pairs to skip")
      ->check(CLI::ExistingFile)
      ->group("Robot");
  command->add_option("--robot-id", o->robot_id, "the name the daemon keeps the robot under")->group("Robot");
  command->add_option("--free-sphere", o->free_sphere_m, "instead: a flying sphere of radius R (metres)")
      ->check(Positive())
      ->excludes("--urdf")
      ->group("Robot");
  command->add_option("--bounds", o->bounds_m, "the flying sphere's box X0,Y0,Z0,X1,Y1,Z1 (metres)")
      ->delimiter(',')
      ->expected(6)
      ->check(Finite())
      ->needs("--free-sphere")
      ->group("Robot");
  command->add_option("--group", o->group, "the SRDF planning group (default: its first chain group)")->group("Robot");
}

void AddCheckerOptions(CLI::App* command, CheckerOptions* o) {
  command->add_option("--checker", o->checker, "which map answers")
      ->check(CLI::IsMember({"esdf", "occupancy"}))
      ->capture_default_str();
  command->add_option("--unknown", o->unknown, "what space never observed counts as")
      ->check(CLI::IsMember({"occupied", "free"}))
      ->capture_default_str();
  command
      ->add_option("--margin", o->margin_m,
                   "the clearance every sphere keeps, metres (default: half the map's voxel, the daemon's "
                   "service.default_margin_voxels; 0 for none)")
      ->check(NonNegative());
}

}  // namespace

CLI::App* AddPlanCommand(CLI::App* app, PlanOptions* o) {
  CLI::App* plan = app->add_subcommand(
      "plan", "Plans start -> goal for a robot: the MoveIt code, the stage timings, the timed trajectory.");
  plan->footer(
      "The goal may give only --group's joints: they are planned while the rest stay. A start or goal the map "
      "alone refuses (within the margin, or up to --escape-depth inside) is left along a path on which no sphere "
      "comes closer to an obstacle.");
  AddRobotOptions(plan, &o->robot);
  plan->add_option("--start", o->start, "the start state Q,Q,... (radians, metres)")
      ->delimiter(',')
      ->required()
      ->check(Finite());
  plan->add_option("--goal", o->goal, "the goal state Q,Q,... (the whole robot, or --group's joints)")
      ->delimiter(',')
      ->required()
      ->check(Finite());
  plan->add_option("--planner", o->planner,
                   "RRTConnect, RRTConnectOMPL, RRTstar, PRM, LazyPRM, BITstar, KPIECE1, chomp or <planner>+chomp")
      ->capture_default_str();
  plan->add_option("--time", o->time_s, "the whole budget, seconds (default: the daemon's)")->check(Positive());
  plan->add_option("--range", o->range,
                   "the planner's longest joint-space edge (default: no sphere moves more than 0.5 m along one)")
      ->check(Positive());
  plan->add_option("--seed", o->seed, "the same seed on the same map gives the same path (not PRM, BITstar, KPIECE1)")
      ->check(Seed());
  AddCheckerOptions(plan, &o->check);
  plan->add_option("--preferred-margin", o->preferred_margin_m,
                   "the search first asks this much clearance, for --preferred-fraction of the budget")
      ->check(NonNegative());
  plan->add_option("--preferred-fraction", o->preferred_fraction, "... for this share of the budget (default 0.5)")
      ->check(Positive());
  plan->add_flag("--no-escape-endpoints", o->no_escape_endpoints, "a start or goal the map refuses is refused");
  plan->add_option("--escape-depth", o->escape_depth_m,
                   "how deep inside an obstacle (by the map) an escaped endpoint may be, metres (default 0.02)")
      ->check(NonNegative())
      ->excludes("--no-escape-endpoints");
  plan->add_option("--out", o->out, "writes the timed trajectory: FILE.csv (time_s, joints...) or FILE.json");
  return plan;
}

CLI::App* AddCheckCommand(CLI::App* app, CheckOptions* o) {
  CLI::App* check = app->add_subcommand("check", "A verdict and clearance per robot state, or for a trajectory.");
  check->footer(
      "Verdicts: valid, out_of_bounds, self_collision, environment or unknown; a state the map refuses names its "
      "first sphere that is not free and why.");
  AddRobotOptions(check, &o->robot);
  CLI::Option* states = check->add_option("--states", o->states, "states \"Q,Q,...;Q,Q,...\"");
  CLI::Option* file = check
                          ->add_option("--states-file", o->states_file,
                                       "states from a file: CSV, one state per line ('#' comments and a header "
                                       "line skipped; after a time_s,... header the first column is the time), or "
                                       "FILE.json as `clearance plan --out FILE.json` writes it")
                          ->check(CLI::ExistingFile);
  CLI::Option* random =
      check->add_option("--random", o->random, "N states drawn uniformly within the joint limits (seed 1)")
          ->check(Count());
  states->excludes(file)->excludes(random);
  file->excludes(random);
  AddCheckerOptions(check, &o->check);
  CLI::Option* trajectory =
      check->add_flag("--trajectory", o->trajectory, "the states as one trajectory: its first invalid waypoint");
  check->add_flag("--compare", o->compare, "both checkers on the same states: their speed and agreement")
      ->excludes(trajectory);
  return check;
}

int PlanCommand(client::Client& client, const PlanOptions& o) {
  v1::LoadRobotReply robot;
  if (int rc = LoadRobot(client, o.robot, &robot); rc != 0) return rc;
  v1::MotionPlanRequest request;
  request.set_robot_id(robot.robot_id());
  for (double v : o.start) request.mutable_start_state()->add_position(v);
  for (double v : o.goal) request.mutable_goal_state()->add_position(v);
  request.set_planner_id(o.planner);
  request.set_group_name(o.robot.group);
  if (o.seed) request.set_seed(*o.seed);
  if (o.time_s) request.set_allowed_planning_time_s(*o.time_s);
  ToProto(o.check, o.check.checker, request.mutable_options());
  if (o.range) request.set_planner_range(*o.range);
  if (o.no_escape_endpoints) request.set_escape_endpoints(false);  // absent: the service's default, on
  if (o.escape_depth_m) request.set_escape_max_depth_m(*o.escape_depth_m);
  if (o.preferred_margin_m) request.set_preferred_margin_m(*o.preferred_margin_m);
  if (o.preferred_fraction) request.set_preferred_fraction(*o.preferred_fraction);
  v1::MotionPlanResponse response;
  grpc::Status s = client.Plan(request, &response);
  if (!s.ok()) return FailRpc("Plan", s);
  std::printf("%s: %s in %.1f ms (map version %llu)%s%s\n", response.planner_id().c_str(),
              response.error_code_name().c_str(), response.planning_time_s() * 1000.0,
              static_cast<unsigned long long>(response.map_version()), response.message().empty() ? "" : ": ",
              response.message().c_str());
  for (const v1::StageTiming& t : response.stages()) std::printf("  %-9s %8.1f ms\n", t.stage().c_str(), t.ms());
  if (response.error_code() != v1::PLAN_ERROR_CODE_SUCCESS) return 3;
  std::printf(
      "  %u waypoints, path length %.3f, min clearance %.3f m (margin %.4g m), %llu state checks, duration %.2f s\n",
      response.trajectory().num_waypoints(), response.path_length(), response.min_clearance_m(), response.margin_m(),
      static_cast<unsigned long long>(response.state_checks()),
      client::UnpackDoubles(response.trajectory().times_from_start_s_f64()).back());
  if (response.start_escape_waypoints() + response.goal_escape_waypoints() > 0) {
    std::printf("  escapes: %u waypoints leave the start, %u reach the goal\n", response.start_escape_waypoints(),
                response.goal_escape_waypoints());
  }
  if (response.detoured_segments() > 0) {
    std::printf("  %u segments detoured (the final discrete check refused them)\n", response.detoured_segments());
  }
  if (response.has_optimize()) {
    std::printf("  chomp: %u iterations, cost %.4g → %.4g, %s\n", response.optimize().iterations(),
                response.optimize().cost_before(), response.optimize().cost_after(),
                response.optimize().used() ? "used" : "not used");
  }
  if (!o.out.empty()) {
    if (!WriteTrajectory(o.out, response)) return Fail("cannot write " + o.out);
    std::printf("  trajectory written to %s\n", o.out.c_str());
  }
  return 0;
}

// For each state the environment refused, its verdict line naming the first sphere that is not
// free and why: its centre was never observed (unknown space is not free), or its clearance is
// not above the margin. Asked of the map version the check used (or a newer one); "" for the
// other states (and where the map moved on and now frees them).
std::vector<std::string> EnvironmentCauses(client::Client& client, const v1::LoadRobotReply& robot,
                                           const std::vector<double>& states, const v1::CheckStatesReply& checked,
                                           const CheckerOptions& options_given) {
  const size_t n = static_cast<size_t>(robot.joints_size()), count = states.size() / n;
  std::vector<std::string> why(count);
  std::vector<size_t> refused;
  std::vector<double> q;
  for (size_t i = 0; i < count; ++i) {
    if (checked.verdicts(static_cast<int>(i)) != v1::STATE_VERDICT_ENVIRONMENT) continue;
    refused.push_back(i);
    q.insert(q.end(), states.begin() + static_cast<std::ptrdiff_t>(i * n),
             states.begin() + static_cast<std::ptrdiff_t>((i + 1) * n));
  }
  if (refused.empty()) return why;
  v1::GetRobotSpheresRequest request;
  request.set_robot_id(robot.robot_id());
  *request.mutable_states_f64() = client::PackDoubles(q);
  v1::GetRobotSpheresReply spheres;
  client::SphereResult result;
  v1::CheckOptions options;  // the check's own reading of --unknown (it already accepted the flags)
  ToProto(options_given, "esdf", &options);
  if (!client.GetRobotSpheres(request, &spheres).ok()) return why;
  const std::vector<float> xyzr = client::UnpackFloats(spheres.spheres_xyzr_f32());
  if (!client.CheckSpheres(xyzr, checked.margin_m(), &result, options.unknown_policy(), checked.map_version()).ok()) {
    return why;
  }
  const size_t per_state = spheres.sphere_count();
  for (size_t k = 0; k < refused.size(); ++k) {
    for (size_t j = 0; j < per_state; ++j) {
      const size_t s = k * per_state + j;
      if (result.free[s]) continue;
      const float* c = &xyzr[4 * s];
      char text[256];
      const std::string link =
          static_cast<int>(j) < spheres.sphere_links_size() ? spheres.sphere_links(static_cast<int>(j)) : "?";
      if (!result.observed[s]) {
        std::snprintf(text, sizeof text,
                      "unknown        sphere %zu (%s, r %.3f) at (%.3f, %.3f, %.3f) is in space never observed "
                      "(unknown space is not free)",
                      j, link.c_str(), c[3], c[0], c[1], c[2]);
      } else {
        std::snprintf(text, sizeof text,
                      "environment    sphere %zu (%s, r %.3f) at (%.3f, %.3f, %.3f): clearance %.4f m, margin %.4f m",
                      j, link.c_str(), c[3], c[0], c[1], c[2], result.clearances_m[s], checked.margin_m());
      }
      why[refused[k]] = text;
      break;
    }
  }
  return why;
}

int CheckCommand(client::Client& client, const CheckOptions& o) {
  v1::LoadRobotReply robot;
  if (int rc = LoadRobot(client, o.robot, &robot); rc != 0) return rc;
  std::vector<double> states;
  if (int rc = States(o, robot, &states); rc != 0) return rc;
  const size_t n = static_cast<size_t>(robot.joints_size());
  const size_t count = states.size() / n;
  if (o.trajectory) {
    v1::CheckTrajectoryRequest request;
    request.set_robot_id(robot.robot_id());
    *request.mutable_waypoints_f64() = client::PackDoubles(states);
    ToProto(o.check, o.check.checker, request.mutable_options());
    v1::CheckTrajectoryReply reply;
    grpc::Status s = client.CheckTrajectory(request, &reply);
    if (!s.ok()) return FailRpc("CheckTrajectory", s);
    if (reply.valid()) {
      std::printf("trajectory of %zu waypoints is valid, min clearance %.4f m (map version %llu)\n", count,
                  reply.min_clearance_m(), static_cast<unsigned long long>(reply.map_version()));
      return 0;
    }
    std::printf("trajectory invalid at waypoint %d (%s), min clearance %.4f m (map version %llu)\n",
                reply.first_invalid_index(), VerdictName(reply.first_invalid_verdict()), reply.min_clearance_m(),
                static_cast<unsigned long long>(reply.map_version()));
    return 3;
  }
  auto run = [&](const std::string& checker, v1::CheckStatesReply* reply, double* ms) -> int {
    v1::CheckStatesRequest request;
    request.set_robot_id(robot.robot_id());
    *request.mutable_states_f64() = client::PackDoubles(states);
    ToProto(o.check, checker, request.mutable_options());
    const auto t0 = std::chrono::steady_clock::now();
    grpc::Status s = client.CheckStates(request, reply);
    *ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return s.ok() ? 0 : FailRpc("CheckStates", s);
  };
  if (o.compare) {
    // Each checker's first call after a map update meets cold caches; it is reported apart, and the
    // comparison is the fastest of three calls after it.
    v1::CheckStatesReply esdf, occupancy;
    double esdf_first_ms = 0, occupancy_first_ms = 0, esdf_ms = 1e300, occupancy_ms = 1e300;
    if (int rc = run("esdf", &esdf, &esdf_first_ms); rc != 0) return rc;
    if (int rc = run("occupancy", &occupancy, &occupancy_first_ms); rc != 0) return rc;
    for (int k = 0; k < 3; ++k) {
      double ms = 0;
      if (int rc = run("esdf", &esdf, &ms); rc != 0) return rc;
      esdf_ms = std::min(esdf_ms, ms);
      if (int rc = run("occupancy", &occupancy, &ms); rc != 0) return rc;
      occupancy_ms = std::min(occupancy_ms, ms);
    }
    size_t agree = 0;
    for (size_t i = 0; i < count; ++i) agree += esdf.valid()[i] == occupancy.valid()[i];
    std::printf(
        "%zu states of %s (map version %llu), fastest of 3 calls: esdf %.1f ms (%.0f states/s, %u valid), "
        "occupancy %.1f ms (%.0f states/s, %u valid): esdf %.1fx faster, agreement %.1f %%; first calls: "
        "esdf %.1f ms, occupancy %.1f ms\n",
        count, robot.robot_id().c_str(), static_cast<unsigned long long>(esdf.map_version()), esdf_ms,
        count / (esdf_ms / 1000.0), esdf.valid_count(), occupancy_ms, count / (occupancy_ms / 1000.0),
        occupancy.valid_count(), occupancy_ms / esdf_ms, 100.0 * agree / count, esdf_first_ms, occupancy_first_ms);
    return 0;
  }
  v1::CheckStatesReply reply;
  double ms = 0;
  if (int rc = run(o.check.checker, &reply, &ms); rc != 0) return rc;
  const std::vector<float> clearance = client::UnpackFloats(reply.min_clearances_f32());
  if (count <= 50) {
    const std::vector<std::string> why = EnvironmentCauses(client, robot, states, reply, o.check);
    for (size_t i = 0; i < count; ++i) {
      if (!why[i].empty()) {
        std::printf("state %zu: %s\n", i, why[i].c_str());
      } else {
        std::printf("state %zu: %-14s clearance %.4f m\n", i, VerdictName(reply.verdicts(static_cast<int>(i))),
                    clearance[i]);
      }
    }
  }
  std::printf("%u of %zu states valid (map version %llu), %.1f ms\n", reply.valid_count(), count,
              static_cast<unsigned long long>(reply.map_version()), ms);
  return 0;
}

}  // namespace clearance::cli
