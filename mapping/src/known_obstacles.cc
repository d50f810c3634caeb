#include "clearance/mapping/known_obstacles.h"

#include <algorithm>
#include <limits>

namespace clearance {

Status KnownObstacles::Set(const std::string& id, const Primitive& primitive) {
  if (id.empty()) return InvalidArgument("obstacle id must not be empty");
  if (Status s = primitive.Validate(); !s.ok()) return InvalidArgument("obstacle '" + id + "': " + s.message());
  for (size_t i = 0; i < entries_.size(); ++i) {
    if (entries_[i].first == id) {
      entries_[i].second = primitive;
      Bound(i);
      return Status::Ok();
    }
  }
  entries_.emplace_back(id, primitive);
  balls_.emplace_back();
  Bound(entries_.size() - 1);
  return Status::Ok();
}

void KnownObstacles::Bound(size_t i) {
  const Primitive& p = entries_[i].second;
  float radius = std::numeric_limits<float>::infinity();  // a half-space has no bounding ball
  switch (p.type) {
    case PrimitiveType::kBox: radius = p.half_extents_m.norm(); break;
    case PrimitiveType::kSphere: radius = p.radius_m; break;
    case PrimitiveType::kCylinder: radius = std::hypot(p.radius_m, p.half_height_m); break;
    case PrimitiveType::kPlane: break;
  }
  // A micrometre of slack covers the float rounding of the exact distances.
  balls_[i] << p.T_W_P.translation(), radius + 1e-6f;
}

Status KnownObstacles::Remove(const std::string& id) {
  auto it = std::find_if(entries_.begin(), entries_.end(), [&](const auto& e) { return e.first == id; });
  if (it == entries_.end()) return NotFound("no known obstacle with id '" + id + "'");
  balls_.erase(balls_.begin() + (it - entries_.begin()));
  entries_.erase(it);
  return Status::Ok();
}

const Primitive* KnownObstacles::Find(const std::string& id) const {
  for (const auto& [name, p] : entries_) {
    if (name == id) return &p;
  }
  return nullptr;
}

float KnownObstacles::SignedDistance(const Vec3f& p_W, Vec3f* gradient_W) const {
  float best = std::numeric_limits<float>::infinity();
  const Primitive* nearest = nullptr;
  for (size_t i = 0; i < entries_.size(); ++i) {
    // An obstacle whose bounding ball is no nearer than the best so far cannot be nearer.
    if ((p_W - balls_[i].head<3>()).norm() - balls_[i].w() >= best) continue;
    const Primitive& p = entries_[i].second;
    const float d = p.SignedDistance(p_W);
    if (d < best) {
      best = d;
      nearest = &p;
    }
  }
  if (gradient_W != nullptr) {
    *gradient_W = Vec3f::Zero();
    if (nearest != nullptr) nearest->SignedDistance(p_W, gradient_W);  // the exact, analytic gradient
  }
  return best;
}

float KnownObstacles::SignedDistanceAbove(const Vec3f& p_W, float threshold) const {
  // The distance to a solid inside a ball is at least the distance to the ball (inside too:
  // the deepest point of the solid is no deeper than the ball's).
  const float floor = std::max(threshold, 0.0f);
  float least = std::numeric_limits<float>::infinity();
  for (size_t i = 0; i < entries_.size(); ++i) {
    const float ball = (p_W - balls_[i].head<3>()).norm() - balls_[i].w();
    if (ball > floor) {
      least = std::min(least, ball);
      continue;
    }
    const float d = entries_[i].second.SignedDistance(p_W);
    if (d <= floor) return SignedDistance(p_W);  // the exact answer is wanted
    least = std::min(least, d);
  }
  return least;
}

CombinedField::CombinedField(std::shared_ptr<const DistanceField> perceived, std::shared_ptr<const KnownObstacles> obstacles)
    : perceived_(std::move(perceived)), obstacles_(std::move(obstacles)) {}

DistanceSample CombinedField::Sample(const Vec3f& p_W, Interpolation interpolation) const {
  DistanceSample s = perceived_->Sample(p_W, interpolation);
  if (obstacles_ == nullptr || obstacles_->empty()) return s;
  Vec3f gradient;
  const float known = obstacles_->SignedDistance(p_W, &gradient);
  if (known < 0.0f || (s.state == Observation::kObserved && known < s.distance_m)) {
    s.distance_m = known;
    s.gradient_W = gradient;
    s.state = Observation::kObserved;
  } else if (s.state == Observation::kUnknown) {
    s.distance_m = known;  // unobserved, but the known obstacles are this far (see DistanceSample)
    s.gradient_W = gradient;
  }
  return s;
}

void CombinedField::SampleBatch(Span<const Vec3f> points_W, Interpolation interpolation, Span<DistanceSample> out) const {
  const size_t n = std::min(points_W.size(), out.size());
  for (size_t i = 0; i < n; ++i) out[i] = Sample(points_W[i], interpolation);
}

void CombinedField::SampleDistances(Span<const Vec3f> points_W, Interpolation interpolation, Span<DistanceSample> out) const {
  perceived_->SampleDistances(points_W, interpolation, out);
  if (obstacles_ == nullptr || obstacles_->empty()) return;
  const size_t n = std::min(points_W.size(), out.size());
  for (size_t i = 0; i < n; ++i) {
    // The same rule as Sample, without gradients.
    DistanceSample& s = out[i];
    const float known = obstacles_->SignedDistance(points_W[i]);
    if (known < 0.0f || (s.state == Observation::kObserved && known < s.distance_m)) {
      s.distance_m = known;
      s.state = Observation::kObserved;
    } else if (s.state == Observation::kUnknown) {
      s.distance_m = known;
    }
  }
}

void CombinedField::SampleDistancesAbove(Span<const Vec3f> points_W, Span<const float> thresholds,
                                         Interpolation interpolation, Span<DistanceSample> out) const {
  perceived_->SampleDistancesAbove(points_W, thresholds, interpolation, out);
  if (obstacles_ == nullptr || obstacles_->empty()) return;
  const size_t n = std::min({points_W.size(), thresholds.size(), out.size()});
  for (size_t i = 0; i < n; ++i) {
    // SampleDistances' rule. `known` is exact when at most max(t, 0), else a bound above that:
    // then it is not negative and, whether or not it is the minimum, both it and the exact value
    // are above t, so min(perceived, known) is above t exactly when the exact minimum is (and a
    // perceived answer above t may itself be a bound). An exact perceived answer at most t stays.
    DistanceSample& s = out[i];
    const float known = obstacles_->SignedDistanceAbove(points_W[i], thresholds[i]);
    if (known < 0.0f || (s.state == Observation::kObserved && known < s.distance_m)) {
      s.distance_m = known;
      s.state = Observation::kObserved;
    } else if (s.state == Observation::kUnknown) {
      s.distance_m = known;
    }
  }
}

}  // namespace clearance
