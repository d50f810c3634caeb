#pragma once

// Where a robot's spheres go, for benchmarks that place a scene or cameras around any robot.

#include <Eigen/Geometry>

#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "clearance/planning/robot_model.h"

namespace clearance::bench {

/// The world box of the robot's spheres at `k`'s current state.
inline Eigen::AlignedBox3f SphereBox(const planning::Kinematics& k) {
  Eigen::AlignedBox3f box;
  for (const Eigen::Vector4f& sphere : k.spheres()) {
    box.extend(Eigen::Vector3f(sphere.head<3>() - Eigen::Vector3f::Constant(sphere.w())));
    box.extend(Eigen::Vector3f(sphere.head<3>() + Eigen::Vector3f::Constant(sphere.w())));
  }
  return box;
}

/// Calls `visit(kinematics, index)` at `samples` states drawn uniformly within the joint limits
/// (seeded, so every run visits the same states).
template <class Visit>
void ForSampledStates(const planning::RobotModel& robot, int samples, uint64_t seed, Visit visit) {
  planning::Kinematics k(std::make_shared<planning::RobotModel>(robot));
  std::mt19937_64 rng(seed);
  std::vector<double> q(robot.num_joints());
  for (int s = 0; s < samples; ++s) {
    for (int j = 0; j < robot.num_joints(); ++j) {
      q[j] = std::uniform_real_distribution<double>(robot.joints()[j].lower, robot.joints()[j].upper)(rng);
    }
    k.Update(q.data());
    visit(static_cast<const planning::Kinematics&>(k), s);
  }
}

}  // namespace clearance::bench
