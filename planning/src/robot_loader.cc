#include "clearance/planning/robot_loader.h"

#include <algorithm>

namespace clearance::planning {

Expected<LoadedRobot> LoadRobot(const RobotSpec& spec, const Deadline& deadline) {
  if (spec.urdf_xml.empty()) return InvalidArgument("urdf_xml is empty");
  Expected<std::shared_ptr<RobotModel>> parsed = RobotModel::FromUrdf(spec.urdf_xml);
  if (!parsed.has_value()) return InvalidArgument("urdf_xml: " + parsed.error().message());
  std::shared_ptr<RobotModel> m = std::move(*parsed);
  if (spec.max_links > 0 && m->links().size() > spec.max_links) {
    return ResourceExhausted("urdf_xml: robot " + m->name() + " has " + std::to_string(m->links().size()) +
                             " links, more than " + spec.max_links_name + " = " + std::to_string(spec.max_links));
  }
  LoadedRobot robot;
  if (!spec.sphere_yaml.empty()) {
    Expected<std::shared_ptr<RobotModel>> with = m->WithSphereYaml(spec.sphere_yaml);
    if (!with.has_value()) return InvalidArgument("sphere_yaml: " + with.error().message());
    m = std::move(*with);
  } else if (m->spheres().empty()) {
    int skipped = 0;
    const int per_shape = std::clamp(spec.fit_spheres_per_shape, 1, 1000);
    Expected<std::shared_ptr<RobotModel>> fitted = m->WithFittedSpheres(per_shape, &skipped);
    if (!fitted.has_value()) return InvalidArgument("urdf_xml: fitting spheres: " + fitted.error().message());
    m = std::move(*fitted);
    robot.warnings.push_back("the URDF has no collision spheres: " + std::to_string(m->spheres().size()) +
                             " fitted to its boxes, cylinders and spheres");
    if (skipped > 0) {
      robot.warnings.push_back(std::to_string(skipped) + " mesh collision shapes have no spheres (give a sphere_yaml)");
    }
  }
  if (spec.max_spheres > 0 && m->spheres().size() > spec.max_spheres) {
    return ResourceExhausted("robot " + m->name() + " has " + std::to_string(m->spheres().size()) +
                             " collision spheres, more than " + spec.max_spheres_name + " = " +
                             std::to_string(spec.max_spheres));
  }
  if (m->spheres().empty()) {
    return InvalidArgument("urdf_xml: robot " + m->name() +
                           " has no collision spheres (give <collision><sphere> elements, a sphere_yaml, or "
                           "box/cylinder shapes to fit)");
  }
  if (!spec.srdf_xml.empty()) {
    Expected<SrdfModel> srdf = SrdfModel::Parse(*m, spec.srdf_xml);
    if (!srdf.has_value()) return InvalidArgument("srdf_xml: " + srdf.error().message());
    robot.srdf = std::move(*srdf);
    robot.warnings.insert(robot.warnings.end(), robot.srdf.warnings.begin(), robot.srdf.warnings.end());
    robot.self = SelfCollision::FromSrdf(*m, robot.srdf);
  } else {
    const int samples = std::max(1, spec.self_collision_samples);
    robot.self = SelfCollision::FromSampling(*m, samples, spec.self_collision_seed, deadline);
    // Null only when the deadline passed (or the call was cancelled): Check names which.
    if (robot.self == nullptr) {
      Status stopped = deadline.Check("loading robot " + m->name() + " (sampling " + std::to_string(samples) +
                                      " states for the self-collision pairs)");
      return stopped.ok() ? Internal("self-collision sampling stopped before its deadline") : stopped;
    }
    robot.warnings.push_back("no SRDF: self-collision pairs chosen by sampling " + std::to_string(samples) + " states");
  }
  robot.model = std::move(m);
  return robot;
}

Expected<LoadedRobot> ForGroup(const LoadedRobot& robot, const std::string& group, const std::vector<double>& q) {
  const RobotModel& full = *robot.model;
  const PlanningGroup* g = group.empty() ? robot.srdf.Default() : robot.srdf.Find(group);
  if (g == nullptr && !group.empty()) {
    std::string names;
    for (const PlanningGroup& p : robot.srdf.groups) names += (names.empty() ? "" : ", ") + p.name;
    return InvalidArgument("robot " + full.name() + " has no planning group '" + group + "'" +
                           (names.empty() ? std::string(" (its SRDF defines none)") : " (it has " + names + ")"));
  }
  if (Status s = full.CheckJoints(q.data(), static_cast<int>(q.size())); !s.ok()) return s;
  if (g == nullptr || static_cast<int>(g->joints.size()) == full.num_joints()) return robot;  // every joint plans
  Expected<std::shared_ptr<RobotModel>> reduced = full.WithOnlyJoints(g->joints, q);
  if (!reduced.has_value()) return reduced.error();
  LoadedRobot out;
  out.model = *reduced;
  out.self = robot.self->ForModel(*out.model);
  out.srdf = robot.srdf;
  // The reduced model's joints are the group's: its groups index them, so keep only this one.
  PlanningGroup only = *g;
  for (size_t i = 0; i < only.joints.size(); ++i) only.joints[i] = static_cast<int>(i);
  out.srdf.groups = {only};
  out.warnings = robot.warnings;
  return out;
}

}  // namespace clearance::planning
