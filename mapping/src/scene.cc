#include "clearance/mapping/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "clearance/mapping/parallel.h"
#include "internal/primitive_distance.h"

namespace clearance {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// Intersects [*lo, *hi] with the slab a ≤ o + t·d ≤ b along one axis; false when empty.
bool ClipSlab(float o, float d, float a, float b, float* lo, float* hi) {
  if (d == 0.0f) return o >= a && o <= b;
  float t0 = (a - o) / d, t1 = (b - o) / d;
  if (t0 > t1) std::swap(t0, t1);
  *lo = std::max(*lo, t0);
  *hi = std::min(*hi, t1);
  return *lo <= *hi;
}

// The interval of t where the ray (in the primitive frame) is inside the convex solid.
bool InsideInterval(const Primitive& p, const Vec3f& o, const Vec3f& d, float* lo, float* hi) {
  *lo = -kInf;
  *hi = kInf;
  switch (p.type) {
    case PrimitiveType::kBox:
      for (int a = 0; a < 3; ++a) {
        if (!ClipSlab(o[a], d[a], -p.half_extents_m[a], p.half_extents_m[a], lo, hi)) return false;
      }
      return true;
    case PrimitiveType::kSphere: {
      const float b = o.dot(d);
      const float c = o.squaredNorm() - p.radius_m * p.radius_m;
      const float disc = b * b - c;
      if (disc < 0) return false;
      const float s = std::sqrt(disc);
      *lo = -b - s;
      *hi = -b + s;
      return true;
    }
    case PrimitiveType::kCylinder: {
      if (!ClipSlab(o.z(), d.z(), -p.half_height_m, p.half_height_m, lo, hi)) return false;
      const float a = d.x() * d.x() + d.y() * d.y();
      const float b = o.x() * d.x() + o.y() * d.y();
      const float c = o.x() * o.x() + o.y() * o.y() - p.radius_m * p.radius_m;
      if (a == 0.0f) return c <= 0.0f;
      const float disc = b * b - a * c;
      if (disc < 0) return false;
      const float s = std::sqrt(disc);
      *lo = std::max(*lo, (-b - s) / a);
      *hi = std::min(*hi, (-b + s) / a);
      return *lo <= *hi;
    }
    case PrimitiveType::kPlane:
      return ClipSlab(o.z(), d.z(), -kInf, 0.0f, lo, hi);
  }
  return false;
}

}  // namespace

Primitive Primitive::Box(const Vec3f& center_W, const Vec3f& half_extents_m, const Eigen::Quaternionf& q_W_P) {
  Primitive p;
  p.type = PrimitiveType::kBox;
  p.T_W_P = Transform::Identity();
  p.T_W_P.linear() = q_W_P.normalized().toRotationMatrix();
  p.T_W_P.translation() = center_W;
  p.half_extents_m = half_extents_m;
  return p;
}

Primitive Primitive::Sphere(const Vec3f& center_W, float radius_m) {
  Primitive p;
  p.type = PrimitiveType::kSphere;
  p.T_W_P = Transform::Identity();
  p.T_W_P.translation() = center_W;
  p.radius_m = radius_m;
  return p;
}

Primitive Primitive::Cylinder(const Vec3f& center_W, float radius_m, float half_height_m,
                              const Eigen::Quaternionf& q_W_P) {
  Primitive p = Box(center_W, Vec3f::Zero(), q_W_P);
  p.type = PrimitiveType::kCylinder;
  p.radius_m = radius_m;
  p.half_height_m = half_height_m;
  return p;
}

Primitive Primitive::Plane(const Vec3f& normal_W, float offset_m) {
  const Vec3f n = normal_W.normalized();
  Primitive p = Box(n * offset_m, Vec3f::Zero(), Eigen::Quaternionf::FromTwoVectors(Vec3f::UnitZ(), n));
  p.type = PrimitiveType::kPlane;
  return p;
}

Status Primitive::Validate() const {
  CLEARANCE_RETURN_IF_ERROR(ValidatePose(T_W_P));
  switch (type) {
    case PrimitiveType::kBox:
      if (!(half_extents_m.allFinite() && half_extents_m.minCoeff() > 0)) {
        return InvalidArgument("box half_extents_m must be finite and > 0");
      }
      break;
    case PrimitiveType::kSphere:
      if (!(std::isfinite(radius_m) && radius_m > 0)) return InvalidArgument("sphere radius_m must be finite and > 0");
      break;
    case PrimitiveType::kCylinder:
      if (!(std::isfinite(radius_m) && radius_m > 0))
        return InvalidArgument("cylinder radius_m must be finite and > 0");
      if (!(std::isfinite(half_height_m) && half_height_m > 0)) {
        return InvalidArgument("cylinder half_height_m must be finite and > 0");
      }
      break;
    case PrimitiveType::kPlane:
      break;
  }
  return Status::Ok();
}

// p_W in the primitive's frame. T_W_P is rigid (Validate), so its inverse is the transposed
// rotation: no general 3×3 inverse per query.
namespace {
Vec3f InPrimitiveFrame(const Transform& T_W_P, const Vec3f& p_W) {
  return T_W_P.linear().transpose() * (p_W - T_W_P.translation());
}
}  // namespace

float Primitive::SignedDistance(const Vec3f& p_W) const {
  // The formulas the lane path evaluates too (internal/primitive_distance.h).
  float x, y, z;
  internal::PrimitiveFrame::Of(T_W_P).Apply(p_W.x(), p_W.y(), p_W.z(), &x, &y, &z);
  return internal::LocalDistance(*this, x, y, z);
}

float Primitive::SignedDistance(const Vec3f& p_W, Vec3f* gradient_W) const {
  // The distance as SignedDistance(p_W) computes it, to the bit; the gradient beside it.
  float x, y, z;
  internal::PrimitiveFrame::Of(T_W_P).Apply(p_W.x(), p_W.y(), p_W.z(), &x, &y, &z);
  const float d = internal::LocalDistance(*this, x, y, z);
  if (gradient_W == nullptr) return d;
  const Vec3f p(x, y, z);
  Vec3f g = Vec3f::UnitZ();  // in the primitive frame
  switch (type) {
    case PrimitiveType::kBox: {
      const Vec3f q = p.cwiseAbs() - half_extents_m;
      const Vec3f sign(p.x() < 0 ? -1.0f : 1.0f, p.y() < 0 ? -1.0f : 1.0f, p.z() < 0 ? -1.0f : 1.0f);
      const Vec3f outside = q.cwiseMax(0.0f);
      const float out = outside.norm();
      int axis;
      q.maxCoeff(&axis);
      if (out > 0.0f) {
        g = outside.cwiseProduct(sign) / out;
      } else {
        g = Vec3f::Zero();
        g[axis] = sign[axis];
      }
      break;
    }
    case PrimitiveType::kSphere: {
      const float n = p.norm();
      if (n > 0.0f) g = p / n;
      break;
    }
    case PrimitiveType::kCylinder: {
      const float r = std::sqrt(x * x + y * y);
      const Eigen::Vector2f q(r - radius_m, std::abs(z) - half_height_m);
      const Vec3f radial = r > 0.0f ? Vec3f(x / r, y / r, 0.0f) : Vec3f::UnitX();
      const Vec3f axial(0.0f, 0.0f, z < 0 ? -1.0f : 1.0f);
      const Eigen::Vector2f outside = q.cwiseMax(0.0f);
      const float out = outside.norm();
      if (out > 0.0f) {
        g = (outside.x() * radial + outside.y() * axial) / out;
      } else {
        g = q.x() > q.y() ? radial : axial;
      }
      break;
    }
    case PrimitiveType::kPlane:
      break;
  }
  *gradient_W = T_W_P.linear() * g;
  return d;
}

float Primitive::RayCast(const Vec3f& origin_W, const Vec3f& dir_W, float t_min, float t_max) const {
  float lo, hi;
  if (!InsideInterval(*this, InPrimitiveFrame(T_W_P, origin_W), T_W_P.linear().transpose() * dir_W, &lo, &hi)) {
    return -1.0f;
  }
  const float t = std::max(lo, t_min);
  return t <= std::min(hi, t_max) ? t : -1.0f;
}

float Scene::SignedDistance(const Vec3f& p_W) const {
  float d = kInf;
  for (const Primitive& p : primitives_) d = std::min(d, p.SignedDistance(p_W));
  return d;
}

float Scene::RayCast(const Vec3f& origin_W, const Vec3f& dir_W, float t_min, float t_max) const {
  float best = -1.0f;
  for (const Primitive& p : primitives_) {
    const float t = p.RayCast(origin_W, dir_W, t_min, best >= 0 ? best : t_max);
    if (t >= 0 && (best < 0 || t < best)) best = t;
  }
  return best;
}

Scene Scene::Room() {
  Scene s;
  const float wall = 0.1f;                                                   // half thickness
  s.Add(Primitive::Box({0, 0, -wall}, {5 + 2 * wall, 4 + 2 * wall, wall}));  // floor, top at z = 0
  s.Add(Primitive::Box({5 + wall, 0, 1.5f}, {wall, 4 + 2 * wall, 1.5f}));    // +x wall
  s.Add(Primitive::Box({-5 - wall, 0, 1.5f}, {wall, 4 + 2 * wall, 1.5f}));   // −x wall
  s.Add(Primitive::Box({0, 4 + wall, 1.5f}, {5, wall, 1.5f}));               // +y wall
  s.Add(Primitive::Box({0, -4 - wall, 1.5f}, {5, wall, 1.5f}));              // −y wall
  // Table: a 1.6 × 1.0 m top at 0.75 m on four legs.
  s.Add(Primitive::Box({1.5f, 1.0f, 0.73f}, {0.8f, 0.5f, 0.02f}));
  for (float dx : {-0.72f, 0.72f}) {
    for (float dy : {-0.42f, 0.42f}) s.Add(Primitive::Cylinder({1.5f + dx, 1.0f + dy, 0.355f}, 0.03f, 0.355f));
  }
  // Shelf against the −y wall: two side panels and four boards.
  for (float dx : {-0.6f, 0.6f}) s.Add(Primitive::Box({-3.0f + dx, -3.7f, 0.9f}, {0.02f, 0.2f, 0.9f}));
  for (float z : {0.1f, 0.6f, 1.1f, 1.6f}) s.Add(Primitive::Box({-3.0f, -3.7f, z}, {0.58f, 0.2f, 0.015f}));
  // Two pillars, a ball and a box turned by 30°.
  s.Add(Primitive::Cylinder({-1.5f, 2.0f, 1.5f}, 0.25f, 1.5f));
  s.Add(Primitive::Cylinder({2.5f, -2.0f, 1.5f}, 0.25f, 1.5f));
  s.Add(Primitive::Sphere({-2.5f, 0.5f, 0.4f}, 0.4f));
  s.Add(Primitive::Box({0.5f, -1.5f, 0.3f}, {0.4f, 0.3f, 0.3f},
                       Eigen::Quaternionf(Eigen::AngleAxisf(0.5236f, Vec3f::UnitZ()))));
  return s;
}

DepthImage RenderDepth(const RayCastable& world, const PinholeCamera& camera, const Transform& T_W_S,
                       const RenderOptions& options) {
  DepthImage image;
  image.width = camera.width;
  image.height = camera.height;
  image.depth_m.assign(static_cast<size_t>(camera.width) * camera.height, 0.0f);
  const Vec3f origin = T_W_S.translation();
  const Mat3f R = T_W_S.linear();
  ParallelFor(static_cast<size_t>(camera.height), options.threads, [&](size_t v0, size_t v1, int) {
    for (size_t v = v0; v < v1; ++v) {
      // One generator per row, seeded by (seed, row): the image does not depend on threads.
      std::mt19937_64 rng(options.seed * 0x9E3779B97F4A7C15ull + v);
      std::normal_distribution<float> noise(0.0f, options.noise_stddev_m);
      for (int u = 0; u < camera.width; ++u) {
        const Vec3f ray_S = camera.RayThroughPixel(static_cast<float>(u), static_cast<float>(v));
        const float norm = ray_S.norm();
        const Vec3f dir_W = R * (ray_S / norm);
        const float t = world.CastRay(origin, dir_W, 0.0f, options.max_range_m * norm);
        if (t < 0) continue;
        float depth = t / norm;
        if (depth > options.max_range_m) continue;
        if (options.noise_stddev_m > 0) depth = std::max(1e-3f, depth + noise(rng));
        image.depth_m[v * camera.width + u] = depth;
      }
    }
  });
  return image;
}

PointCloud RenderLidar(const RayCastable& world, const LidarModel& lidar, const Transform& T_W_S,
                       const RenderOptions& options) {
  PointCloud cloud;
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<float> noise(0.0f, options.noise_stddev_m);
  const Vec3f origin = T_W_S.translation();
  for (int ring = 0; ring < lidar.rings; ++ring) {
    const float elevation =
        lidar.rings == 1
            ? lidar.min_elevation_rad
            : lidar.min_elevation_rad + (lidar.max_elevation_rad - lidar.min_elevation_rad) * ring / (lidar.rings - 1);
    for (int a = 0; a < lidar.azimuth_steps; ++a) {
      const float azimuth = 2.0f * static_cast<float>(M_PI) * a / lidar.azimuth_steps;
      const Vec3f dir_S(std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth),
                        std::sin(elevation));
      const float t = world.CastRay(origin, T_W_S.linear() * dir_S, 0.0f, options.max_range_m);
      if (t < 0) continue;
      float range = t;
      if (options.noise_stddev_m > 0) range = std::max(1e-3f, range + noise(rng));
      cloud.points_S.push_back(dir_S * range);
    }
  }
  return cloud;
}

Transform LookAt(const Vec3f& eye_W, const Vec3f& target_W, const Vec3f& up_W) {
  const Vec3f z = (target_W - eye_W).normalized();
  Vec3f x = z.cross(up_W);
  if (x.squaredNorm() < 1e-10f) x = z.cross(Vec3f::UnitX());
  x.normalize();
  const Vec3f y = z.cross(x);
  Transform T = Transform::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = eye_W;
  return T;
}

}  // namespace clearance
