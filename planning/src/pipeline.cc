#include "clearance/planning/pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <utility>

namespace clearance::planning {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Every segment of the trajectory passes the motion check the plan asked for.
bool MotionsValid(const RobotChecker& checker, const std::vector<std::vector<double>>& w, bool certified,
                  RobotChecker::Scratch* scratch, size_t* checks, size_t* first_bad) {
  for (size_t i = 1; i < w.size(); ++i) {
    const MotionReport r = certified ? checker.CheckMotionCertified(w[i - 1].data(), w[i].data(), scratch)
                                     : checker.CheckMotionDiscrete(w[i - 1].data(), w[i].data(), scratch);
    *checks += r.states_checked;
    if (!r.valid) {
      *first_bad = i;
      return false;
    }
  }
  return true;
}

}  // namespace

Expected<PlannerPipeline> ParsePlannerId(const std::string& planner_id) {
  PlannerPipeline p;
  std::string id = planner_id.empty() ? "RRTConnect" : planner_id;
  constexpr std::string_view kChomp = "chomp";
  if (id == kChomp) {
    p.chomp = true;
    return p;
  }
  if (id.size() > kChomp.size() + 1 && id.compare(id.size() - kChomp.size() - 1, std::string::npos, "+chomp") == 0) {
    p.chomp = true;
    id.resize(id.size() - kChomp.size() - 1);
  }
  for (const char* known : PlannerNames()) {
    if (id == known) {
      p.ompl = id;
      return p;
    }
  }
  return InvalidArgument("planner_id '" + planner_id + "' is unknown (" + PlannerNameList() +
                         ", chomp, or <planner>+chomp)");
}

PipelineResult PlanPipeline(std::shared_ptr<const RobotChecker> checker, std::shared_ptr<const DistanceField> field,
                            const PlannerPipeline& pipeline, const PlanRequest& request,
                            const OptimizerConfig& optimizer) {
  const auto t0 = std::chrono::steady_clock::now();
  PipelineResult out;
  PlanResult& result = out.plan;
  const RobotModel& model = checker->model();
  if (pipeline.chomp && field == nullptr) {
    result.code = PlanCode::kPlanningFailed;
    result.message = "chomp needs a distance field (the occupancy checker has none)";
    return out;
  }
  // The escapes (when the request lets the endpoints be left) stay as they are: chomp optimises
  // the searched path between them.
  SearchEnds ends;
  if (!pipeline.ompl.empty()) {
    PlanRequest ompl_request = request;
    ompl_request.planner = pipeline.ompl;
    ompl_request.smooth = request.smooth && !pipeline.chomp;  // chomp smooths the shortcut path
    result = Plan(checker, ompl_request);
    if (!result.ok() || !pipeline.chomp) return out;
    const std::vector<std::vector<double>> w = std::move(result.waypoints);
    ends.start_escape.assign(w.begin(), w.begin() + result.start_escape + 1);
    ends.goal_escape.assign(w.end() - result.goal_escape - 1, w.end());
    result.waypoints.assign(w.begin() + result.start_escape, w.end() - result.goal_escape);
  } else {
    // CHOMP alone: the same input checks as the OMPL stage makes.
    if (!(request.time_limit_s > 0.0) || !std::isfinite(request.time_limit_s)) {
      result.code = PlanCode::kPlanningFailed;
      result.message = "time_limit_s must be > 0";
      return out;
    }
    auto scratch = checker->NewScratch();
    if (!EndpointJointsValid(model, request, &result) ||
        !ResolveEnds(*checker, request, scratch.get(), &ends, &result)) {
      return out;
    }
    result.waypoints = {ends.start(), ends.goal()};
    result.margin_m = checker->config().margin_m;
  }

  // CHOMP with the budget left.
  const double left_s = request.time_limit_s - MsSince(t0) / 1000.0;
  const bool have_path = !pipeline.ompl.empty();
  if (left_s <= 0.001) {
    if (have_path) {
      out.optimize_note = "no time left for chomp";
      ends.Splice(std::move(result.waypoints), &result);
      result.total_ms = MsSince(t0);
      return out;
    }
    result.code = PlanCode::kTimedOut;
    result.message = "no time left for chomp";
    return out;
  }
  OptimizerConfig config = optimizer;
  config.time_limit_s = std::min(config.time_limit_s, left_s);
  // The optimised path answers to the margin the search found its path with (the preferred one,
  // when it did).
  std::shared_ptr<const RobotChecker> found = checker;
  if (have_path && result.margin_m > checker->config().margin_m) {
    if (Expected<std::shared_ptr<const RobotChecker>> c = checker->WithMargin(result.margin_m)) found = *c;
  }
  out.optimize_ran = true;
  out.optimize = Optimize(found, field, result.waypoints, config, request.deadline);
  const OptimizeResult& o = out.optimize;
  size_t first_bad = 0;
  auto scratch = found->NewScratch();
  bool use = o.status.ok() && o.valid;
  if (!o.status.ok()) {
    out.optimize_note = o.status.message();
  } else if (!o.valid) {
    out.optimize_note =
        "the optimised trajectory failed the re-check (min clearance " + std::to_string(o.min_clearance_m) + " m)";
  } else if (request.certified_motions &&
             !MotionsValid(*found, o.waypoints, true, scratch.get(), &result.state_checks, &first_bad)) {
    use = false;
    out.optimize_note = "segment " + std::to_string(first_bad - 1) + " of the optimised trajectory is not certified";
  }
  if (use) {
    out.optimize_used = true;
    result.waypoints = o.waypoints;
  }
  ends.Splice(std::move(result.waypoints), &result);
  if (!use && !have_path) {
    result.code = PlanCode::kPlanningFailed;
    result.message = "chomp: " + out.optimize_note;
    result.waypoints.clear();
    result.total_ms = MsSince(t0);
    return out;
  }
  result.code = PlanCode::kSuccess;
  result.path_length = PathLength(result.waypoints);
  result.times_s = TimeParameterize(model, result.waypoints, request.velocity_scale);
  result.total_ms = MsSince(t0);
  return out;
}

}  // namespace clearance::planning
