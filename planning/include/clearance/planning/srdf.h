#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "clearance/mapping/status.h"
#include "clearance/planning/robot_model.h"

namespace clearance::planning {

/// A planning group: the moving joints it plans, in the model's order, and the links it reaches
/// (a chain's tip, an end effector's parent link, else its deepest joint's child link; one per
/// arm for a group of several arms).
struct PlanningGroup {
  std::string name;
  std::vector<int> joints;     // indices into RobotModel::joints(), ascending
  std::vector<int> tip_links;  // indices into RobotModel::links()
  bool chain{false};           // defined by a <chain> (MoveIt's kinematic chain groups)
};

/// What an SRDF (MoveIt's semantic robot description) says about a RobotModel, resolved against
/// it. An SRDF is written for the robot's full description: names the model lacks (links and joints
/// of meshes, sensors or grippers a spherized URDF leaves out) are listed in `warnings` and ignored,
/// as MoveIt does.
struct SrdfModel {
  std::vector<std::pair<int, int>> disabled_link_pairs;  // <disable_collisions>, both links known
  std::vector<PlanningGroup> groups;                     // in the file's order; groups that move nothing left out
  std::vector<std::string> warnings;

  /// Parses and resolves. Errors: malformed XML (with its line), no <robot> root, a
  /// <disable_collisions> without both links, a group without a name, a <chain> without both ends
  /// or whose base is not an ancestor of its tip, subgroups that include each other.
  static Expected<SrdfModel> Parse(const RobotModel& model, const std::string& srdf_xml);

  /// The group of that name, or null.
  const PlanningGroup* Find(std::string_view name) const;
  /// The group a request that names none plans: the first chain group, else the first group;
  /// null when the SRDF has no group (plan every joint then).
  const PlanningGroup* Default() const;
};

}  // namespace clearance::planning
