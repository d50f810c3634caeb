#pragma once

#include "clearance/mapping/scene.h"
#include "clearance/mapping/sphere_check.h"

namespace clearance::testing {

/// Exact sphere clearances against an analytic scene: ground truth for checker and planner tests.
/// Every point counts as observed.
class SceneSphereChecker final : public SphereChecker {
 public:
  explicit SceneSphereChecker(Scene scene) : scene_(std::move(scene)) {}
  SphereCheck Check(const Sphere& s, float margin_m, UnknownPolicy) const override {
    SphereCheck c;
    c.clearance_m = scene_.SignedDistance(s.head<3>()) - s.w();
    c.state = Observation::kObserved;
    c.free = c.clearance_m > margin_m;
    return c;
  }
  SphereCheckerCapabilities capabilities() const override { return {true, false, true}; }
  const Scene& scene() const { return scene_; }

 private:
  Scene scene_;
};

}  // namespace clearance::testing
