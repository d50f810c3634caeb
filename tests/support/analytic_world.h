#pragma once

#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/known_obstacles.h"
#include "clearance/planning/robot_checker.h"

namespace clearance::testing {

/// Exact distances and gradients from known primitives over an empty perceived map; the checker
/// reads the same field with unknown space free (only the primitives are obstacles).
struct AnalyticWorld {
  std::shared_ptr<const DistanceField> field;
  std::shared_ptr<planning::RobotChecker> checker;
  AnalyticWorld(std::shared_ptr<planning::RobotModel> robot, const std::vector<Primitive>& primitives,
                float margin_m = 0.0f, std::shared_ptr<const planning::SelfCollision> self = nullptr) {
    auto obstacles = std::make_shared<KnownObstacles>();
    for (size_t i = 0; i < primitives.size(); ++i) {
      const Status s = obstacles->Set("o" + std::to_string(i), primitives[i]);
      EXPECT_TRUE(s.ok()) << s.ToString();
    }
    field = std::make_shared<CombinedField>(std::make_shared<EsdfField>(std::make_shared<const EsdfLayer>(0.05f), 2.0f),
                                            obstacles);
    planning::CheckerConfig config;
    config.unknown = UnknownPolicy::kFree;
    config.motion_resolution = 0.005;
    config.margin_m = margin_m;
    checker = *planning::RobotChecker::Create(robot, std::move(self),
                                              std::make_shared<DistanceFieldSphereChecker>(field), config);
  }
};

}  // namespace clearance::testing
