#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "clearance/mapping/deadline.h"
#include "clearance/mapping/distance_field.h"

namespace clearance {

/// A sphere (x, y, z, r): centre in the world frame and radius, metres.
using Sphere = Vec4f;

/// The answer for one sphere.
struct SphereCheck {
  float clearance_m{0.0f};          // distance of the centre minus the radius; < 0 penetrates
  Vec3f gradient_W{Vec3f::Zero()};  // gradient of the clearance (that of the distance)
  Observation state{Observation::kUnknown};
  bool free{false};  // clearance > margin and, under kOccupied, observed
};

/// Checks each sphere against `field`: free when its clearance exceeds `margin_m` (and, under
/// UnknownPolicy::kOccupied, its centre is observed). out.size() must equal spheres.size().
/// Thread-safe when the field is; never allocates.
/// With `gradients` false, gradient_W is left unspecified (cheaper: collision checks need none).
void CheckSpheres(const DistanceField& field, Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                  Interpolation interpolation, Span<SphereCheck> out, bool gradients = true);

/// CheckSpheres for callers that only need `free`, or a clearance only up to enough_m[i] (empty:
/// margin_m for all): `free` is decided exactly as CheckSpheres decides it, but a sphere whose
/// clearance provably exceeds max(margin_m, enough_m[i]) may answer a lower bound above it where
/// the field bounds it cheaply (DistanceField::SampleDistancesAbove); gradient_W is left unspecified.
void CheckSpheresFree(const DistanceField& field, Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                      Interpolation interpolation, Span<SphereCheck> out, Span<const float> enough_m = {});

/// A large batch read for a caller with a deadline (the service's QueryDistance and CheckSpheres):
/// the answers are computed in chunks on the stack (no allocation per item) over up to `threads`
/// threads (at least 16,384 items each) and handed to emit(first, answers) for consecutive items
/// from `first` — from several threads at once, for disjoint ranges. Once `deadline` has passed
/// (looked at every 16 chunks, ~0.5 ms of work) the rest is left out and the deadline's status,
/// naming `what`, returned. SampleBatchInChunks reads as DistanceField::SampleBatch,
/// CheckSpheresInChunks as CheckSpheres without gradients.
Status SampleBatchInChunks(const DistanceField& field, Span<const Vec3f> points_W, Interpolation interpolation,
                           int threads, const Deadline& deadline, const std::string& what,
                           const std::function<void(size_t first, Span<const DistanceSample> answers)>& emit);
Status CheckSpheresInChunks(const DistanceField& field, Span<const Sphere> spheres, float margin_m,
                            UnknownPolicy unknown, Interpolation interpolation, int threads, const Deadline& deadline,
                            const std::string& what,
                            const std::function<void(size_t first, Span<const SphereCheck> answers)>& emit);

/// One sphere: "is this sphere free with margin m".
SphereCheck CheckSphere(const DistanceField& field, const Sphere& sphere, float margin_m, UnknownPolicy unknown,
                        Interpolation interpolation = Interpolation::kTrilinear);

/// What a sphere checker can answer, stated as data.
struct SphereCheckerCapabilities {
  bool clearance{false};  // clearance_m is the distance to the nearest obstacle minus the radius
  bool gradient{false};   // gradient_W is filled
  // clearance_m of spheres whose centre is unknown bounds every obstacle (see FieldCapabilities)
  bool unknown_clearance_bounded{false};
};

/// The collision-checking interface shared by the ESDF and the occupancy baselines, so that one
/// contract test runs against every implementation. Thread-safe; Check never allocates.
/// Every checker provides two methods: Check and capabilities. The others default to Check (and
/// to each other) and answer the same; a checker overrides them only to answer faster.
class SphereChecker {
 public:
  virtual ~SphereChecker() = default;
  /// Whether `sphere` is free with `margin_m`. The state is that of the sphere's centre.
  virtual SphereCheck Check(const Sphere& sphere, float margin_m, UnknownPolicy unknown) const = 0;
  /// Check for each sphere; out.size() must equal spheres.size().
  virtual void CheckBatch(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                          Span<SphereCheck> out) const;
  /// CheckBatch with gradient_W left unspecified (what state checks need; cheaper where it matters).
  virtual void CheckClearances(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                               Span<SphereCheck> out) const {
    CheckBatch(spheres, margin_m, unknown, out);
  }
  /// CheckClearances for callers that only need `free` (validity checks), or each clearance only
  /// up to enough_m[i] (certified motions; empty: margin_m for all): `free` as CheckBatch decides
  /// it, but a sphere whose clearance provably exceeds max(margin_m, enough_m[i]) may answer a lower
  /// bound above that where the checker bounds it cheaply.
  virtual void CheckFree(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown, Span<SphereCheck> out,
                         Span<const float> enough_m = {}) const {
    (void)enough_m;
    CheckClearances(spheres, margin_m, unknown, out);
  }
  /// The first sphere that is not free with margin_m (as CheckBatch decides `free`), -1 when all
  /// are: what validity checks ask. It stops there, and may skip what CheckFree would fill (the
  /// default checks sphere by sphere).
  virtual int FirstNotFree(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown) const;
  /// The least clearance of the spheres and whether all are free, as from CheckClearances (what a
  /// full state report asks); it may skip spheres that can neither hold the least nor be blocked.
  virtual SphereSetClearance LeastClearance(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown) const;
  virtual SphereCheckerCapabilities capabilities() const = 0;
};

/// Sphere checks by one distance lookup per sphere.
class DistanceFieldSphereChecker final : public SphereChecker {
 public:
  explicit DistanceFieldSphereChecker(std::shared_ptr<const DistanceField> field,
                                      Interpolation interpolation = Interpolation::kTrilinear)
      : field_(std::move(field)), interpolation_(interpolation) {}
  SphereCheck Check(const Sphere& sphere, float margin_m, UnknownPolicy unknown) const override {
    return CheckSphere(*field_, sphere, margin_m, unknown, interpolation_);
  }
  void CheckBatch(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                  Span<SphereCheck> out) const override {
    CheckSpheres(*field_, spheres, margin_m, unknown, interpolation_, out);
  }
  void CheckClearances(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown,
                       Span<SphereCheck> out) const override {
    CheckSpheres(*field_, spheres, margin_m, unknown, interpolation_, out, /*gradients=*/false);
  }
  void CheckFree(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown, Span<SphereCheck> out,
                 Span<const float> enough_m = {}) const override {
    CheckSpheresFree(*field_, spheres, margin_m, unknown, interpolation_, out, enough_m);
  }
  int FirstNotFree(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown) const override {
    return field_->FirstNotClear(spheres, margin_m, unknown, interpolation_);
  }
  SphereSetClearance LeastClearance(Span<const Sphere> spheres, float margin_m, UnknownPolicy unknown) const override {
    return field_->LeastClearance(spheres, margin_m, unknown, interpolation_);
  }
  SphereCheckerCapabilities capabilities() const override {
    const FieldCapabilities f = field_->capabilities();
    return {true, f.has_gradient, f.unknown_distance_bounds_all};
  }

 private:
  std::shared_ptr<const DistanceField> field_;
  Interpolation interpolation_;
};

}  // namespace clearance
