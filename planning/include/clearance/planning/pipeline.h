#pragma once

#include <memory>
#include <string>

#include "clearance/mapping/distance_field.h"
#include "clearance/planning/optimizer.h"
#include "clearance/planning/planner.h"

namespace clearance::planning {

/// A planner id as the API takes it: an OMPL planner ("RRTConnect"), "chomp" (optimisation from
/// a straight line), or "<OMPL planner>+chomp" (the OMPL path optimised).
struct PlannerPipeline {
  std::string ompl;  // empty for "chomp" alone
  bool chomp{false};
};
/// INVALID_ARGUMENT naming the id when it is none of those.
Expected<PlannerPipeline> ParsePlannerId(const std::string& planner_id);

struct PipelineResult {
  PlanResult plan;  // the returned trajectory (OMPL's or the optimised one) and timings
  bool optimize_ran{false};
  bool optimize_used{false};  // the optimised trajectory passed every re-check and was returned
  OptimizeResult optimize;    // when it ran
  std::string optimize_note;  // why an optimised trajectory was not used
};

/// Plans start → goal within request.time_limit_s in all: the OMPL stage (request.planner) when
/// the pipeline has one, then CHOMP (needs `field`, the distance field the checker reads) with
/// the budget left, seeded by the OMPL path or the straight line. An optimised trajectory replaces
/// the OMPL path only when it passes the checker's re-check (certified motions when
/// request.certified_motions); "chomp" alone fails (PLANNING_FAILED) when it does not.
PipelineResult PlanPipeline(std::shared_ptr<const RobotChecker> checker, std::shared_ptr<const DistanceField> field,
                            const PlannerPipeline& pipeline, const PlanRequest& request,
                            const OptimizerConfig& optimizer);

}  // namespace clearance::planning
