#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "clearance/mapping/distance_field.h"
#include "clearance/mapping/scene.h"
#include "clearance/mapping/status.h"

namespace clearance {

/// Analytic obstacles that users declare because they know them (tables, fixtures, walls), by id.
/// A value type: copies are independent. Not thread-safe to mutate; const methods are.
class KnownObstacles {
 public:
  /// Adds or replaces obstacle `id`. Errors: empty id, invalid primitive (named field).
  Status Set(const std::string& id, const Primitive& primitive);
  /// Removes obstacle `id`; NOT_FOUND when there is none.
  Status Remove(const std::string& id);
  void Clear() { entries_.clear(); }

  size_t size() const { return entries_.size(); }
  bool empty() const { return entries_.empty(); }
  const Primitive* Find(const std::string& id) const;
  /// Every obstacle with its id, in the order they were first set.
  const std::vector<std::pair<std::string, Primitive>>& entries() const { return entries_; }

  /// Exact signed distance to the union (minimum over obstacles; +inf when empty) and, when
  /// gradient_W is not null, its unit gradient.
  float SignedDistance(const Vec3f& p_W, Vec3f* gradient_W = nullptr) const;
  /// SignedDistance when it is at most max(threshold, 0); otherwise possibly a lower bound above
  /// that instead (from each obstacle's bounding ball: an obstacle whose ball is farther than the
  /// threshold is not evaluated).
  float SignedDistanceAbove(const Vec3f& p_W, float threshold) const;
  /// SignedDistanceAbove for each point (out[i] for points_W[i] and thresholds[i]), with the
  /// obstacles culled once per group of neighbouring points (a robot's spheres in order) by their
  /// exact distance from the group, and the rest evaluated for the group's points at once: the
  /// same exact answers, to the bit, and other lower bounds above the thresholds.
  void SignedDistancesAbove(Span<const Vec3f> points_W, Span<const float> thresholds, Span<float> out) const;

 private:
  void Bound(size_t i);  // balls_[i] from entries_[i]
  // The least signed distance over the obstacles when it is at most `floor` (and *nearest, the
  // obstacle), else a lower bound above `floor`; obstacles are skipped by their bounding balls.
  float Nearest(const Vec3f& p_W, float floor, const Primitive** nearest) const;
  std::vector<std::pair<std::string, Primitive>> entries_;
  std::vector<Eigen::Vector4f> balls_;  // per obstacle: a ball holding it (centre, radius; +inf for a plane)
};

/// The perceived field combined with known obstacles: the minimum of both, gradient of the
/// minimum. Inside a known obstacle the answer is observed (it is known to be occupied); elsewhere
/// unknown perceived space stays unknown. Thread-safe.
class CombinedField final : public DistanceField {
 public:
  CombinedField(std::shared_ptr<const DistanceField> perceived, std::shared_ptr<const KnownObstacles> obstacles);

  DistanceSample Sample(const Vec3f& p_W, Interpolation interpolation) const override;
  void SampleBatch(Span<const Vec3f> points_W, Interpolation interpolation, Span<DistanceSample> out) const override;
  void SampleDistances(Span<const Vec3f> points_W, Interpolation interpolation,
                       Span<DistanceSample> out) const override;
  void SampleDistancesAbove(Span<const Vec3f> points_W, Span<const float> thresholds, Interpolation interpolation,
                            Span<DistanceSample> out) const override;
  FieldCapabilities capabilities() const override { return perceived_->capabilities(); }

 private:
  // The rule of the minimum: `known` replaces s's distance (and makes it observed when inside an
  // obstacle or nearer than an observed distance; stays unknown where s is); whether it did.
  static bool Combine(float known, DistanceSample* s);
  std::shared_ptr<const DistanceField> perceived_;
  std::shared_ptr<const KnownObstacles> obstacles_;
};

}  // namespace clearance
