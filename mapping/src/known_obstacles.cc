#include "clearance/mapping/known_obstacles.h"

#include <algorithm>
#include <limits>

#include "internal/primitive_distance.h"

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
    case PrimitiveType::kBox:
      radius = p.half_extents_m.norm();
      break;
    case PrimitiveType::kSphere:
      radius = p.radius_m;
      break;
    case PrimitiveType::kCylinder:
      radius = std::hypot(p.radius_m, p.half_height_m);
      break;
    case PrimitiveType::kPlane:
      break;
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

float KnownObstacles::Nearest(const Vec3f& p_W, float floor, const Primitive** nearest) const {
  // The distance to a solid inside a ball is at least the distance to the ball (inside too: the
  // deepest point of the solid is no deeper than the ball's). So an obstacle whose ball is no
  // nearer than the best so far cannot be nearer, and one whose ball is beyond the floor cannot be
  // at most the floor.
  float best = std::numeric_limits<float>::infinity();    // least exact distance evaluated
  float beyond = std::numeric_limits<float>::infinity();  // least ball left beyond the floor
  for (size_t i = 0; i < entries_.size(); ++i) {
    const float ball = (p_W - balls_[i].head<3>()).norm() - balls_[i].w();
    if (ball >= best) continue;
    if (ball > floor) {
      beyond = std::min(beyond, ball);
      continue;
    }
    const Primitive& p = entries_[i].second;
    const float d = p.SignedDistance(p_W);
    if (d < best) {
      best = d;
      *nearest = &p;
    }
  }
  // At most the floor, `best` is the minimum: every obstacle left out is farther.
  return best <= floor ? best : std::min(best, beyond);
}

namespace {

constexpr int kLanes = 8;  // points per group: one AVX register of floats

// min(best[k], the obstacle's signed distance at point k) for the kLanes points (x, y, z): the
// formulas of Primitive::SignedDistance in a loop over the lanes, vectorised by the compiler.
void LeastWith(const Primitive& p, const float* __restrict x, const float* __restrict y, const float* __restrict z,
               float* __restrict best) {
  const internal::PrimitiveFrame f = internal::PrimitiveFrame::Of(p.T_W_P);
  switch (p.type) {
    case PrimitiveType::kBox: {
      const float hx = p.half_extents_m.x(), hy = p.half_extents_m.y(), hz = p.half_extents_m.z();
      for (int k = 0; k < kLanes; ++k) {
        float px, py, pz;
        f.Apply(x[k], y[k], z[k], &px, &py, &pz);
        best[k] = std::min(best[k], internal::BoxDistance(px, py, pz, hx, hy, hz));
      }
      return;
    }
    case PrimitiveType::kSphere:
      for (int k = 0; k < kLanes; ++k) {
        float px, py, pz;
        f.Apply(x[k], y[k], z[k], &px, &py, &pz);
        best[k] = std::min(best[k], internal::SphereDistance(px, py, pz, p.radius_m));
      }
      return;
    case PrimitiveType::kCylinder: {
      const float radius = p.radius_m, half_height = p.half_height_m;
      for (int k = 0; k < kLanes; ++k) {
        float px, py, pz;
        f.Apply(x[k], y[k], z[k], &px, &py, &pz);
        best[k] = std::min(best[k], internal::CylinderDistance(px, py, pz, radius, half_height));
      }
      return;
    }
    case PrimitiveType::kPlane:
      for (int k = 0; k < kLanes; ++k) {
        float px, py, pz;
        f.Apply(x[k], y[k], z[k], &px, &py, &pz);
        best[k] = std::min(best[k], pz);
      }
      return;
  }
}

}  // namespace

void KnownObstacles::SignedDistancesAbove(Span<const Vec3f> points_W, Span<const float> thresholds,
                                          Span<float> out) const {
  const size_t n = std::min({points_W.size(), thresholds.size(), out.size()});
  // Groups of up to kLanes neighbouring points. A signed distance changes by at most the distance
  // moved, so an obstacle whose distance from the group's centre, less the group's `spread` (the
  // farthest point from the centre), is above the group's largest threshold is above every
  // point's: left out, its gap is a lower bound. The others are evaluated exactly at every
  // point of the group at once. More obstacles than the list holds: one point at a time.
  constexpr size_t kListed = 512;
  if (entries_.size() > kListed) {
    for (size_t i = 0; i < n; ++i) out[i] = SignedDistanceAbove(points_W[i], thresholds[i]);
    return;
  }
  uint32_t listed[kListed];
  alignas(32) float x[kLanes], y[kLanes], z[kLanes], best[kLanes];
  for (size_t begin = 0; begin < n; begin += kLanes) {
    const size_t m = std::min<size_t>(kLanes, n - begin);
    Vec3f centre = Vec3f::Zero();
    float floor = 0.0f;
    for (size_t k = 0; k < m; ++k) {
      centre += points_W[begin + k];
      floor = std::max(floor, thresholds[begin + k]);
    }
    centre /= static_cast<float>(m);
    float spread = 0.0f;
    for (size_t k = 0; k < m; ++k) spread = std::max(spread, (points_W[begin + k] - centre).norm());
    spread = spread * (1.0f + 1e-6f) + 1e-6f;  // the float rounding of the norms above
    // The float rounding of a distance at the centre: a few units in the last place of the
    // coordinates it is computed from.
    const float scale = centre.cwiseAbs().sum();
    size_t count = 0;
    float culled = std::numeric_limits<float>::infinity();  // the least gap of the obstacles left out
    for (size_t i = 0; i < entries_.size(); ++i) {
      const Primitive& p = entries_[i].second;
      const float slack = 2e-6f * (1.0f + scale + p.T_W_P.translation().cwiseAbs().sum());
      const float gap = p.SignedDistance(centre) - spread - slack;
      if (gap > floor) {
        culled = std::min(culled, gap);
      } else {
        listed[count++] = static_cast<uint32_t>(i);
      }
    }
    for (size_t k = 0; k < static_cast<size_t>(kLanes); ++k) {
      const Vec3f& q = points_W[begin + std::min(k, m - 1)];  // a short group repeats its last point
      x[k] = q.x();
      y[k] = q.y();
      z[k] = q.z();
      best[k] = std::numeric_limits<float>::infinity();
    }
    for (size_t c = 0; c < count; ++c) LeastWith(entries_[listed[c]].second, x, y, z, best);
    for (size_t k = 0; k < m; ++k) {
      const float t = std::max(thresholds[begin + k], 0.0f);
      // Exact when at most t (no culled obstacle comes that near); above t, a bound either way.
      out[begin + k] = best[k] <= t ? best[k] : std::min(best[k], culled);
    }
  }
}

float KnownObstacles::SignedDistance(const Vec3f& p_W, Vec3f* gradient_W) const {
  const Primitive* nearest = nullptr;
  const float best = Nearest(p_W, std::numeric_limits<float>::infinity(), &nearest);
  if (gradient_W != nullptr) {
    *gradient_W = Vec3f::Zero();
    if (nearest != nullptr) nearest->SignedDistance(p_W, gradient_W);  // the exact, analytic gradient
  }
  return best;
}

float KnownObstacles::SignedDistanceAbove(const Vec3f& p_W, float threshold) const {
  const Primitive* nearest = nullptr;
  return Nearest(p_W, std::max(threshold, 0.0f), &nearest);
}

CombinedField::CombinedField(std::shared_ptr<const DistanceField> perceived,
                             std::shared_ptr<const KnownObstacles> obstacles)
    : perceived_(std::move(perceived)), obstacles_(std::move(obstacles)) {}

bool CombinedField::Combine(float known, DistanceSample* s) {
  if (known < 0.0f || (s->state == Observation::kObserved && known < s->distance_m)) {
    s->distance_m = known;
    s->state = Observation::kObserved;
    return true;
  }
  if (s->state == Observation::kUnknown) {
    s->distance_m = known;  // unobserved, but the known obstacles are this far (see DistanceSample)
    return true;
  }
  return false;
}

DistanceSample CombinedField::Sample(const Vec3f& p_W, Interpolation interpolation) const {
  DistanceSample s = perceived_->Sample(p_W, interpolation);
  if (obstacles_ == nullptr || obstacles_->empty()) return s;
  Vec3f gradient;
  const float known = obstacles_->SignedDistance(p_W, &gradient);
  if (Combine(known, &s)) s.gradient_W = gradient;
  return s;
}

void CombinedField::SampleBatch(Span<const Vec3f> points_W, Interpolation interpolation,
                                Span<DistanceSample> out) const {
  perceived_->SampleBatch(points_W, interpolation, out);
  if (obstacles_ == nullptr || obstacles_->empty()) return;
  const size_t n = std::min(points_W.size(), out.size());
  for (size_t i = 0; i < n; ++i) {  // the rule of Sample
    Vec3f gradient;
    if (Combine(obstacles_->SignedDistance(points_W[i], &gradient), &out[i])) out[i].gradient_W = gradient;
  }
}

void CombinedField::SampleDistances(Span<const Vec3f> points_W, Interpolation interpolation,
                                    Span<DistanceSample> out) const {
  perceived_->SampleDistances(points_W, interpolation, out);
  if (obstacles_ == nullptr || obstacles_->empty()) return;
  const size_t n = std::min(points_W.size(), out.size());
  for (size_t i = 0; i < n; ++i) {
    Combine(obstacles_->SignedDistance(points_W[i]), &out[i]);  // the rule of Sample, without gradients
  }
}

void CombinedField::SampleDistancesAbove(Span<const Vec3f> points_W, Span<const float> thresholds,
                                         Interpolation interpolation, Span<DistanceSample> out) const {
  perceived_->SampleDistancesAbove(points_W, thresholds, interpolation, out);
  if (obstacles_ == nullptr || obstacles_->empty()) return;
  const size_t n = std::min({points_W.size(), thresholds.size(), out.size()});
  constexpr size_t kChunk = 64;
  float known[kChunk];
  for (size_t begin = 0; begin < n; begin += kChunk) {
    const size_t m = std::min(kChunk, n - begin);
    obstacles_->SignedDistancesAbove(points_W.subspan(begin, m), thresholds.subspan(begin, m), Span<float>(known, m));
    // SampleDistances' rule. `known` is exact when at most max(t, 0), else a bound above that:
    // then it is not negative and, whether or not it is the minimum, both it and the exact value
    // are above t, so min(perceived, known) is above t exactly when the exact minimum is (and a
    // perceived answer above t may itself be a bound). An exact perceived answer at most t stays.
    for (size_t k = 0; k < m; ++k) Combine(known[k], &out[begin + k]);
  }
}

}  // namespace clearance
