#include "clearance/mapping/sphere_check.h"

#include <algorithm>

namespace clearance {

SphereCheck CheckSphere(const DistanceField& field, const Sphere& sphere, float margin_m, UnknownPolicy unknown,
                        Interpolation interpolation) {
  const DistanceSample s = field.Sample(sphere.head<3>(), interpolation);
  SphereCheck c;
  c.state = s.state;
  c.clearance_m = s.distance_m - sphere.w();
  c.gradient_W = s.gradient_W;
  if (s.state == Observation::kObserved) {
    c.free = c.clearance_m > margin_m;
  } else {
    c.free = unknown == UnknownPolicy::kFree;
  }
  return c;
}

void CheckSpheres(const DistanceField& field, Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                  Interpolation interpolation, Span<SphereCheck> out) {
  const size_t n = std::min(spheres.size(), out.size());
  for (size_t i = 0; i < n; ++i) out[i] = CheckSphere(field, spheres[i], margin_m, unknown, interpolation);
}

void SphereChecker::CheckBatch(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                               Span<SphereCheck> out) const {
  const size_t n = std::min(spheres.size(), out.size());
  for (size_t i = 0; i < n; ++i) out[i] = Check(spheres[i], margin_m, unknown);
}

}  // namespace clearance
