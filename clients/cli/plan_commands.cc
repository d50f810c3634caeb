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

namespace clearance::cli {
namespace {

namespace v1 = clearance::v1;

bool ReadFile(const std::string& path, std::string* text) {
  std::string error;
  return client::ReadTextFile(path, text, &error);
}

// Loads the robot the options describe: --urdf FILE [--spheres YAML] [--srdf FILE], or
// --free-sphere R --bounds X0,Y0,Z0,X1,Y1,Z1. Returns 0 and fills `reply`, or the exit code.
int LoadRobot(client::Client& client, std::map<std::string, std::string>& opts, v1::LoadRobotReply* reply) {
  v1::LoadRobotRequest request;
  if (opts.count("--robot-id")) request.set_robot_id(opts["--robot-id"]);
  if (opts.count("--free-sphere")) {
    std::vector<double> r, b;
    if (!ParseNumbers(opts["--free-sphere"], ',', &r) || r.size() != 1)
      return Fail("--free-sphere takes a radius in metres");
    if (!opts.count("--bounds") || !ParseNumbers(opts["--bounds"], ',', &b) || b.size() != 6) {
      return Fail("--free-sphere needs --bounds X0,Y0,Z0,X1,Y1,Z1 (metres)");
    }
    v1::FreeSphereRobot* f = request.mutable_free_sphere();
    f->set_radius_m(r[0]);
    f->mutable_lower_m()->set_x(b[0]);
    f->mutable_lower_m()->set_y(b[1]);
    f->mutable_lower_m()->set_z(b[2]);
    f->mutable_upper_m()->set_x(b[3]);
    f->mutable_upper_m()->set_y(b[4]);
    f->mutable_upper_m()->set_z(b[5]);
    if (request.robot_id().empty()) request.set_robot_id("free_sphere");
  } else if (opts.count("--urdf")) {
    if (!ReadFile(opts["--urdf"], request.mutable_urdf_xml())) return Fail("cannot read " + opts["--urdf"]);
    if (opts.count("--spheres") && !ReadFile(opts["--spheres"], request.mutable_sphere_yaml())) {
      return Fail("cannot read " + opts["--spheres"]);
    }
    if (opts.count("--srdf") && !ReadFile(opts["--srdf"], request.mutable_srdf_xml())) {
      return Fail("cannot read " + opts["--srdf"]);
    }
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
  if (opts.count("--group")) {
    bool known = false;
    std::string names;
    for (const v1::PlanningGroupInfo& g : reply->groups()) {
      known |= g.name() == opts["--group"];
      names += (names.empty() ? "" : ", ") + g.name();
    }
    if (!known) {
      return Fail("--group " + opts["--group"] + ": robot " + reply->robot_id() + " has " +
                  (names.empty() ? std::string("no groups (give its --srdf)") : "groups " + names));
    }
  }
  return 0;
}

// --checker, --unknown, --margin into CheckOptions.
int Options(std::map<std::string, std::string>& opts, const std::string& checker, v1::CheckOptions* out) {
  if (checker == "esdf") {
    out->set_checker(v1::CHECKER_ESDF);
  } else if (checker == "occupancy") {
    out->set_checker(v1::CHECKER_OCCUPANCY);
  } else {
    return Fail("--checker must be esdf or occupancy");
  }
  const std::string unknown = opts.count("--unknown") ? opts["--unknown"] : "occupied";
  if (unknown == "occupied") {
    out->set_unknown_policy(v1::UNKNOWN_POLICY_OCCUPIED);
  } else if (unknown == "free") {
    out->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
  } else {
    return Fail("--unknown must be occupied or free");
  }
  if (opts.count("--margin")) {
    std::vector<double> m;
    if (!ParseNumbers(opts["--margin"], ',', &m) || m.size() != 1) return Fail("--margin takes metres");
    out->set_margin_m(m[0]);
  }
  return 0;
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
int States(std::map<std::string, std::string>& opts, const v1::LoadRobotReply& robot, std::vector<double>* states) {
  const size_t n = static_cast<size_t>(robot.joints_size());
  std::vector<std::string> lines;
  if (opts.count("--states")) {
    std::stringstream in(opts["--states"]);
    for (std::string line; std::getline(in, line, ';');) lines.push_back(line);
  } else if (opts.count("--states-file")) {
    const std::string& path = opts["--states-file"];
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
  } else if (opts.count("--random")) {
    std::vector<double> c;
    if (!ParseNumbers(opts["--random"], ',', &c) || c.size() != 1 || c[0] < 1) return Fail("--random takes a count");
    std::mt19937_64 rng(1);
    for (int s = 0; s < static_cast<int>(c[0]); ++s) {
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

const char* const kPlanUsage =
    R"(  plan ROBOT --start Q,Q,... --goal Q,Q,... [--group NAME] [--planner NAME] [--time S] [--range R] [--seed N]
       [--checker esdf|occupancy] [--unknown occupied|free] [--margin M] [--preferred-margin M [--preferred-fraction F]]
       [--no-escape-endpoints | --escape-depth M] [--out FILE.csv|FILE.json]
                          plans start → goal (the whole robot; the goal may give only --group's joints,
                          which are planned while the rest stay; default: the SRDF's first chain group)
                          (RRTConnect default; RRTstar, PRM, LazyPRM, BITstar, KPIECE1,
                          chomp, <planner>+chomp); prints the MoveIt error code and stage timings,
                          writes the timed trajectory; --margin: the clearance every sphere keeps
                          (default: half the map's voxel, service.default_margin_voxels; 0 for none);
                          --preferred-margin: the search asks that much
                          clearance for F (0.5) of the budget, then --margin; --range: the planner's
                          longest joint-space edge (default: no sphere moves more than 0.5 m along one);
                          a start or goal the map alone refuses (within the margin, or up to
                          --escape-depth (0.02) m inside) is left along a path on which no sphere comes
                          closer to an obstacle (--no-escape-endpoints: refused instead); --seed N:
                          the same seed on the same map gives the same path (not PRM, BITstar, KPIECE1)
  check ROBOT (--states "Q,..;Q,.." | --states-file FILE.csv|FILE.json | --random N) [--checker esdf|occupancy]
       [--unknown occupied|free] [--margin M] [--trajectory | --compare]
                          a verdict and clearance per state; --trajectory: the states as one
                          trajectory (first invalid waypoint); --compare: both checkers on the same
                          states, their speed and agreement
    ROBOT is --urdf FILE [--spheres YAML] [--srdf FILE] [--robot-id ID]
          or --free-sphere R --bounds X0,Y0,Z0,X1,Y1,Z1 (a flying sphere, metres)
)";

const char* const kPlanOptions[] = {"--urdf",
                                    "--spheres",
                                    "--srdf",
                                    "--robot-id",
                                    "--free-sphere",
                                    "--bounds",
                                    "--start",
                                    "--goal",
                                    "--planner",
                                    "--time",
                                    "--checker",
                                    "--unknown",
                                    "--states",
                                    "--states-file",
                                    "--random",
                                    "--escape-depth",
                                    "--range",
                                    "--preferred-margin",
                                    "--preferred-fraction",
                                    "--group",
                                    "--seed",
                                    nullptr};

int PlanCommand(client::Client& client, std::map<std::string, std::string>& opts) {
  v1::LoadRobotReply robot;
  if (int rc = LoadRobot(client, opts, &robot); rc != 0) return rc;
  v1::MotionPlanRequest request;
  request.set_robot_id(robot.robot_id());
  std::vector<double> start, goal;
  if (!opts.count("--start") || !ParseNumbers(opts["--start"], ',', &start)) return Fail("--start Q,Q,... is required");
  if (!opts.count("--goal") || !ParseNumbers(opts["--goal"], ',', &goal)) return Fail("--goal Q,Q,... is required");
  for (double v : start) request.mutable_start_state()->add_position(v);
  for (double v : goal) request.mutable_goal_state()->add_position(v);
  request.set_planner_id(opts.count("--planner") ? opts["--planner"] : "RRTConnect");
  if (opts.count("--group")) request.set_group_name(opts["--group"]);
  if (opts.count("--seed")) {
    const std::string& text = opts["--seed"];
    char* end = nullptr;
    errno = 0;
    const unsigned long long seed = std::strtoull(text.c_str(), &end, 10);
    if (text.empty() || text[0] == '-' || *end != '\0' || errno != 0 || seed == 0) {
      return Fail("--seed must be a positive integer (the same seed, the same path), got '" + text + "'");
    }
    request.set_seed(seed);
  }
  if (opts.count("--time")) {
    std::vector<double> t;
    if (!ParseNumbers(opts["--time"], ',', &t) || t.size() != 1) return Fail("--time takes seconds");
    request.set_allowed_planning_time_s(t[0]);
  }
  if (int rc = Options(opts, opts.count("--checker") ? opts["--checker"] : "esdf", request.mutable_options());
      rc != 0) {
    return rc;
  }
  if (opts.count("--range")) {
    std::vector<double> range;
    if (!ParseNumbers(opts["--range"], ',', &range) || range.size() != 1)
      return Fail("--range takes a joint-space length");
    request.set_planner_range(range[0]);
  }
  if (opts.count("--no-escape-endpoints")) request.set_escape_endpoints(false);  // absent: the service's default, on
  if (opts.count("--escape-depth")) {
    std::vector<double> d;
    if (!ParseNumbers(opts["--escape-depth"], ',', &d) || d.size() != 1) return Fail("--escape-depth takes metres");
    request.set_escape_max_depth_m(d[0]);
  }
  for (const char* name : {"--preferred-margin", "--preferred-fraction"}) {
    if (!opts.count(name)) continue;
    std::vector<double> v;
    if (!ParseNumbers(opts[name], ',', &v) || v.size() != 1) return Fail(std::string(name) + " takes one number");
    name == std::string("--preferred-margin") ? request.set_preferred_margin_m(v[0])
                                              : request.set_preferred_fraction(v[0]);
  }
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
  if (opts.count("--out")) {
    if (!WriteTrajectory(opts["--out"], response)) return Fail("cannot write " + opts["--out"]);
    std::printf("  trajectory written to %s\n", opts["--out"].c_str());
  }
  return 0;
}

// For each state the environment refused, its verdict line naming the first sphere that is not
// free and why: its centre was never observed (unknown space is not free), or its clearance is
// not above the margin. Asked of the map version the check used (or a newer one); "" for the
// other states (and where the map moved on and now frees them).
std::vector<std::string> EnvironmentCauses(client::Client& client, const v1::LoadRobotReply& robot,
                                           const std::vector<double>& states, const v1::CheckStatesReply& checked,
                                           std::map<std::string, std::string>& opts) {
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
  if (Options(opts, "esdf", &options) != 0 || !client.GetRobotSpheres(request, &spheres).ok()) return why;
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

int CheckCommand(client::Client& client, std::map<std::string, std::string>& opts) {
  v1::LoadRobotReply robot;
  if (int rc = LoadRobot(client, opts, &robot); rc != 0) return rc;
  std::vector<double> states;
  if (int rc = States(opts, robot, &states); rc != 0) return rc;
  const size_t n = static_cast<size_t>(robot.joints_size());
  const size_t count = states.size() / n;
  if (opts.count("--trajectory")) {
    v1::CheckTrajectoryRequest request;
    request.set_robot_id(robot.robot_id());
    *request.mutable_waypoints_f64() = client::PackDoubles(states);
    if (int rc = Options(opts, opts.count("--checker") ? opts["--checker"] : "esdf", request.mutable_options());
        rc != 0) {
      return rc;
    }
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
    if (int rc = Options(opts, checker, request.mutable_options()); rc != 0) return rc;
    const auto t0 = std::chrono::steady_clock::now();
    grpc::Status s = client.CheckStates(request, reply);
    *ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return s.ok() ? 0 : FailRpc("CheckStates", s);
  };
  if (opts.count("--compare")) {
    // Each checker's first call after a map update also builds its query structure (the ESDF's
    // compact copy); it is reported apart, and the comparison is the fastest of three calls after it.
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
        "occupancy %.1f ms (%.0f states/s, %u valid): esdf %.1fx faster, agreement %.1f %%; first calls "
        "(with the map's query copy built): esdf %.1f ms, occupancy %.1f ms\n",
        count, robot.robot_id().c_str(), static_cast<unsigned long long>(esdf.map_version()), esdf_ms,
        count / (esdf_ms / 1000.0), esdf.valid_count(), occupancy_ms, count / (occupancy_ms / 1000.0),
        occupancy.valid_count(), occupancy_ms / esdf_ms, 100.0 * agree / count, esdf_first_ms, occupancy_first_ms);
    return 0;
  }
  v1::CheckStatesReply reply;
  double ms = 0;
  if (int rc = run(opts.count("--checker") ? opts["--checker"] : "esdf", &reply, &ms); rc != 0) return rc;
  const std::vector<float> clearance = client::UnpackFloats(reply.min_clearances_f32());
  if (count <= 50) {
    const std::vector<std::string> why = EnvironmentCauses(client, robot, states, reply, opts);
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
