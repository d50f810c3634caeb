// Robot descriptions: the first byte picks the decoder, the rest is its text — a URDF (then its
// spheres fitted and self-collision sampled, as LoadRobot does), an SRDF or a sphere YAML for a
// fixed arm.
#include "clearance/planning/robot_model.h"
#include "clearance/planning/self_collision.h"
#include "fuzz_input.h"

using clearance::planning::RobotModel;
using clearance::planning::SelfCollision;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  static const std::shared_ptr<RobotModel> arm = *RobotModel::FromUrdf(clearance::fuzz::kArmUrdf);
  switch (data[0] % 3) {
    case 0: {
      auto model = RobotModel::FromUrdf(text);
      if (!model.has_value()) break;
      int skipped = 0;
      auto fitted = (*model)->WithFittedSpheres(2, &skipped);
      if (fitted.has_value() && !(*fitted)->spheres().empty()) (void)SelfCollision::FromSampling(**fitted, 8, 1);
      break;
    }
    case 1: {
      int skipped = 0;
      auto fitted = arm->WithFittedSpheres(2, &skipped);
      if (!fitted.has_value()) break;
      auto srdf = clearance::planning::SrdfModel::Parse(**fitted, text);
      if (srdf.has_value()) (void)SelfCollision::FromSrdf(**fitted, *srdf);
      break;
    }
    case 2:
      (void)arm->WithSphereYaml(text);
      break;
  }
  return 0;
}
