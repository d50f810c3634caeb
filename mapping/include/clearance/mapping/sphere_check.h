#pragma once

#include <cstdint>

#include "clearance/mapping/distance_field.h"

namespace clearance {

/// What a sphere touching unknown space counts as. The caller chooses; planning defaults to occupied.
enum class UnknownPolicy : uint8_t {
  kOccupied = 0,  // unknown space is an obstacle: such a sphere is not free
  kFree = 1,      // unknown space is free: only the observed distance (if any) decides
};

/// A sphere (x, y, z, r): centre in the world frame and radius, metres.
using Sphere = Eigen::Vector4f;

/// The answer for one sphere.
struct SphereCheck {
  float clearance_m{0.0f};           // distance of the centre minus the radius; < 0 penetrates
  Vec3f gradient_W{Vec3f::Zero()};   // gradient of the clearance (that of the distance)
  Observation state{Observation::kUnknown};
  bool free{false};                  // clearance > margin and, under kOccupied, observed
};

/// Checks each sphere against `field`: free when its clearance exceeds `margin_m` (and, under
/// UnknownPolicy::kOccupied, its centre is observed). out.size() must equal spheres.size().
/// Thread-safe when the field is; never allocates.
void CheckSpheres(const DistanceField& field, Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                  Interpolation interpolation, Span<SphereCheck> out);

/// One sphere: "is this sphere free with margin m".
SphereCheck CheckSphere(const DistanceField& field, const Sphere& sphere, float margin_m, UnknownPolicy unknown,
                        Interpolation interpolation = Interpolation::kTrilinear);

}  // namespace clearance
