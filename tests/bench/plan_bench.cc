// clearance-bench plan: MotionBenchMaker problems for the Panda, planned through the RobotChecker
// and verified against the exact primitives (dense interpolation, exact sphere–primitive distances).

#include <chrono>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

#include "bench_common.h"
#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/known_obstacles.h"
#include "clearance/planning/planner.h"
#include "motion_bench_maker.h"

namespace clearance::bench {
namespace {

const char* kPlanHelp =
    "clearance-bench plan: MotionBenchMaker problems planned with the ESDF checker.\n"
    "  --problems TAR         the problem archive (default ../shared/robots/franka_panda/vamp/problems.tar.bz2)\n"
    "  --robot URDF           robot with collision spheres (default panda_spherized.urdf beside the archive)\n"
    "  --srdf SRDF            disabled self-collision pairs (default panda.srdf beside the archive)\n"
    "  --map known            the scene's primitives as known obstacles (exact distances)\n"
    "  --checker esdf         the ESDF checker\n"
    "  --planner NAME         RRTConnect (default), RRTstar, PRM, LazyPRM, BITstar, KPIECE1\n"
    "  --time-limit S         planning budget per problem (default 1)\n"
    "  --per-family N         at most N problems of each family (default all)\n"
    "  --json                 one JSON object\n";

std::string Read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Tally {
  int problems{0}, solved{0}, gt_free{0};
  std::vector<double> plan_ms, length;
  double checks{0}, check_ms{0};
};

void AddTally(JsonObject* json, const std::string& prefix, const Tally& t) {
  json->Add(prefix + "problems", t.problems);
  json->Add(prefix + "success_rate", t.problems ? double(t.solved) / t.problems : 0.0);
  if (t.solved > 0) {
    json->Add(prefix + "gt_collision_free_rate", double(t.gt_free) / t.solved);
  } else {
    json->AddNull(prefix + "gt_collision_free_rate");  // no path to verify
  }
  json->Add(prefix + "plan_ms_median", Median(t.plan_ms));
  json->Add(prefix + "plan_ms_p95", Percentile(t.plan_ms, 95));
  json->Add(prefix + "path_length_rad", Median(t.length));
  json->Add(prefix + "state_checks_per_s", t.check_ms > 0 ? t.checks / (t.check_ms / 1000.0) : 0.0);
}

}  // namespace

int RunPlan(int argc, char** argv) {
  if (HelpRequested(argc, argv, kPlanHelp)) return 0;
  auto fail = [](const Status& s) { return Fail("plan", s); };
  Expected<Args> parsed = Args::Parse(argc, argv, {"problems", "robot", "srdf", "map", "checker", "planner", "time-limit",
                                                   "per-family"},
                                      {"json"});
  if (!parsed) return fail(parsed.error());
  const Args& args = *parsed;
  const std::string archive = args.Get("problems", "../shared/robots/franka_panda/vamp/problems.tar.bz2");
  const std::string dir = archive.substr(0, archive.find_last_of('/') + 1);
  const std::string map = args.Get("map", "known"), checker_name = args.Get("checker", "esdf");
  if (map != "known") return fail(InvalidArgument("--map must be known (perceived maps are not in this build yet)"));
  if (checker_name != "esdf") return fail(InvalidArgument("--checker must be esdf (occupancy is not in this build yet)"));
  Expected<double> time_limit = args.GetDouble("time-limit", 1.0);
  Expected<int> per_family = args.GetInt("per-family", 0);
  for (const Status& s : {time_limit.status(), per_family.status()}) {
    if (!s.ok()) return fail(s);
  }
  auto robot = planning::RobotModel::FromUrdfFile(args.Get("robot", dir + "panda_spherized.urdf"));
  if (!robot) return fail(robot.error());
  auto self = planning::SelfCollision::FromSrdf(**robot, Read(args.Get("srdf", dir + "panda.srdf")));
  if (!self) return fail(self.error());
  auto problems = ReadMotionBenchMaker(archive, **robot);
  if (!problems) return fail(problems.error());

  std::map<std::string, Tally> families;
  Tally all;
  std::map<std::string, int> taken;
  for (const MbmProblem& p : *problems) {
    if (*per_family > 0 && taken[p.family]++ >= *per_family) continue;
    auto obstacles = std::make_shared<KnownObstacles>();
    for (const auto& [id, primitive] : p.obstacles) {
      if (Status s = obstacles->Set(id, primitive); !s.ok()) return fail(s);
    }
    auto field = std::make_shared<CombinedField>(
        std::make_shared<EsdfField>(std::make_shared<const EsdfLayer>(0.02f), 2.0f), obstacles);
    planning::CheckerConfig config;
    config.unknown = UnknownPolicy::kFree;  // a known map: everything but the primitives is free
    auto checker = planning::RobotChecker::Create(*robot, *self, std::make_shared<DistanceFieldSphereChecker>(field), config);
    if (!checker) return fail(checker.error());
    planning::PlanRequest request;
    request.start = p.start;
    request.goal = p.goal;
    request.planner = args.Get("planner", "RRTConnect");
    request.time_limit_s = *time_limit;
    request.certified_motions = true;
    const planning::PlanResult r = planning::Plan(*checker, request);
    for (Tally* t : {&families[p.family], &all}) {
      ++t->problems;
      t->plan_ms.push_back(r.total_ms);
      t->checks += static_cast<double>(r.state_checks);
      t->check_ms += r.total_ms;
      if (!r.ok()) continue;
      ++t->solved;
      t->length.push_back(r.path_length);
    }
    // Known obstacles give exact distances: the checker's clearances are the ground truth here.
    if (r.ok() && planning::MinClearanceAlongPath(**checker, r.waypoints, 0.002) > 0.0f) {
      ++families[p.family].gt_free;
      ++all.gt_free;
    }
  }
  JsonObject json;
  json.Add("benchmark", "plan");
  json.Add("problems_file", archive);
  json.Add("map", map);
  json.Add("checker", checker_name);
  json.Add("planner", args.Get("planner", "RRTConnect"));
  json.Add("time_limit_s", *time_limit);
  json.Add("motions", "certified");
  AddTally(&json, "", all);
  for (const auto& [family, t] : families) AddTally(&json, family + "_", t);
  std::cout << (args.Has("json") ? json.ToJson() : json.ToTable()) << std::endl;
  return 0;
}

}  // namespace clearance::bench
