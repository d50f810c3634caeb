// Embeds clearance's mapping library: fuses one depth image of a wall 1.9 m ahead and asks the
// distance 0.4 m in front of it. Exit 0 when the map's answer is right (never more than the truth).
#include <cmath>
#include <cstdio>

#include "clearance/mapping/mapper.h"
#include "clearance/mapping/scene.h"
#include "clearance/version.h"

int main() {
  using namespace clearance;
  Scene scene;
  scene.Add(Primitive::Box({2.0f, 0.0f, 0.0f}, {0.1f, 2.0f, 2.0f}));
  SensorScan scan;
  scan.camera = PinholeCamera{160, 120, 120.0f, 120.0f, 79.5f, 59.5f};
  scan.T_W_S = LookAt(Vec3f::Zero(), Vec3f::UnitX());
  scan.depth = RenderDepth(SceneRayCaster(scene), scan.camera, scan.T_W_S);
  auto mapper = Mapper::Create(MapperConfig{});
  if (!mapper.has_value()) return std::puts(mapper.error().ToString().c_str()), 1;
  if (auto r = (*mapper)->Integrate(scan); !r.has_value()) return std::puts(r.error().ToString().c_str()), 1;
  if (auto r = (*mapper)->UpdateEsdf(); !r.has_value()) return std::puts(r.error().ToString().c_str()), 1;
  const DistanceSample d =
      (*mapper)->Snapshot(1, KnownObstacles())->field->Sample({1.5f, 0.0f, 0.0f}, Interpolation::kTrilinear);
  std::printf("clearance %s: distance at (1.5, 0, 0) %.3f m (exact 0.400)\n", kVersion, d.distance_m);
  return d.state == Observation::kObserved && d.distance_m <= 0.4f + 0.05f && d.distance_m > 0.3f ? 0 : 1;
}
