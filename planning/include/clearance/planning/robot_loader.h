#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "clearance/mapping/deadline.h"
#include "clearance/planning/robot_model.h"
#include "clearance/planning/self_collision.h"
#include "clearance/planning/srdf.h"

namespace clearance::planning {

/// What a robot is loaded from, and the policy for what is missing.
struct RobotSpec {
  std::string urdf_xml;
  std::string sphere_yaml;           // cuRobo layout; empty: the URDF's <sphere> shapes, else fitted ones
  std::string srdf_xml;              // empty: self-collision pairs by sampling
  int fit_spheres_per_shape{8};      // spheres fitted per box/cylinder shape when the URDF has no spheres; 1–1000
  int self_collision_samples{2000};  // states sampled for the pairs without an SRDF; >= 1
  uint64_t self_collision_seed{1};
  size_t max_links{0};    // more links: RESOURCE_EXHAUSTED naming the limit (0: no limit)
  size_t max_spheres{0};  // more spheres, given or fitted: RESOURCE_EXHAUSTED (0: no limit)
  std::string max_links_name{"max_links"}, max_spheres_name{"max_spheres"};  // how errors name the limits
};

/// A robot ready to plan: its model, its self-collision pairs, its SRDF's groups (none without an
/// SRDF) and what the loader warns about (fitted spheres, SRDF names the model lacks, sampled pairs).
struct LoadedRobot {
  std::shared_ptr<const RobotModel> model;
  std::shared_ptr<const SelfCollision> self;
  SrdfModel srdf;
  std::vector<std::string> warnings;
};

/// Loads a robot by the spec's policy. Errors name the part that is wrong (urdf_xml:, sphere_yaml:,
/// srdf_xml:) or the limit; DEADLINE_EXCEEDED or CANCELLED when `deadline` passes while sampling.
Expected<LoadedRobot> LoadRobot(const RobotSpec& spec, const Deadline& deadline = Deadline());

/// The robot as one of its groups plans it: the group's joints move, every other joint is held at
/// its value in `q` (RobotModel::WithOnlyJoints), with the same self-collision pairs (links keep
/// their indices). `group` empty: the SRDF's default group, or every joint without one. Errors: no
/// such group (naming the groups there are), `q` not a valid state of the full model.
Expected<LoadedRobot> ForGroup(const LoadedRobot& robot, const std::string& group, const std::vector<double>& q);

}  // namespace clearance::planning
