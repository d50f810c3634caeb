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
  std::string family;                                    // e.g. "bookshelf_small_panda"
  std::string name;                                      // e.g. "0084"
  std::vector<std::pair<std::string, Primitive>> obstacles;  // the scene's collision objects
  std::vector<double> start;                             // the robot's joints, in model order
  std::vector<double> goal;
};

/// Every problem of the archive whose joints name the robot's joints (others are errors naming the
/// file). Shapes: box (full sizes), sphere, cylinder (height, radius); poses quaternion x, y, z, w.
Expected<std::vector<MbmProblem>> ReadMotionBenchMaker(const std::string& archive_path,
                                                       const planning::RobotModel& robot);

}  // namespace clearance::bench
