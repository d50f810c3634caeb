#include "clearance/mapping/known_obstacles.h"

#include <algorithm>
#include <limits>

namespace clearance {

Status KnownObstacles::Set(const std::string& id, const Primitive& primitive) {
  if (id.empty()) return InvalidArgument("obstacle id must not be empty");
  if (Status s = primitive.Validate(); !s.ok()) return InvalidArgument("obstacle '" + id + "': " + s.message());
  for (auto& [name, p] : entries_) {
    if (name == id) {
      p = primitive;
      return Status::Ok();
    }
  }
  entries_.emplace_back(id, primitive);
  return Status::Ok();
}

Status KnownObstacles::Remove(const std::string& id) {
  auto it = std::find_if(entries_.begin(), entries_.end(), [&](const auto& e) { return e.first == id; });
  if (it == entries_.end()) return NotFound("no known obstacle with id '" + id + "'");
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
  for (const auto& [name, p] : entries_) {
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

}  // namespace clearance
