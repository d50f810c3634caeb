#pragma once

// MotionBenchMaker problems (moveit_msgs PlanningScene + MotionPlanRequest YAML pairs in a tar
// archive: FAMILY/sceneNNNN.yaml and FAMILY/requestNNNN.yaml), read with libarchive and yaml-cpp.

#include <string>
#include <utility>
#include <vector>

#include "clearance/mapping/scene.h"
#include "clearance/mapping/status.h"
#include "clearance/planning/robot_model.h"

namespace clearance::bench {

struct MbmProblem {
  std::string family;                                        // e.g. "bookshelf_small_panda"
  std::string name;                                          // e.g. "0084"
  std::vector<std::pair<std::string, Primitive>> obstacles;  // the scene's collision objects
  std::string group;                                         // the request's planning group (empty: none named)
  std::vector<double> start;                                 // every joint of the robot, in model order
  std::vector<double> goal;                                  // the same; joints the goal leaves out: as at the start
};

/// Every problem of the archive (a start state that lacks a joint of the robot is an error naming
/// the file; names the robot lacks, such as fingers a spherized model fixes, are skipped). Shapes: box (full sizes), sphere, cylinder (height, radius); poses quaternion x, y, z, w.
Expected<std::vector<MbmProblem>> ReadMotionBenchMaker(const std::string& archive_path,
                                                       const planning::RobotModel& robot);

}  // namespace clearance::bench
