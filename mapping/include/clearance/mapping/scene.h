#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "clearance/mapping/sensor.h"
#include "clearance/mapping/status.h"
#include "clearance/mapping/types.h"

namespace clearance {

/// Kinds of analytic primitive; each has an exact signed distance and an exact ray cast.
enum class PrimitiveType { kBox, kSphere, kCylinder, kPlane };

/// An analytic solid in the world frame. Signed distance is negative inside.
/// - box: centred at T_W_P's origin, half extents `half_extents_m` along the P axes;
/// - sphere: centre T_W_P's origin, `radius_m`;
/// - cylinder: axis P's z through its origin, `radius_m`, from −half_height_m to +half_height_m;
/// - plane: the half-space below P's x-y plane (z_P < 0 is inside), normal P's +z.
struct Primitive {
  PrimitiveType type{PrimitiveType::kSphere};  // which solid
  Transform T_W_P{Transform::Identity()};      // pose of the primitive frame P in the world
  Vec3f half_extents_m{Vec3f::Zero()};         // box only: half sizes along P's axes; > 0
  float radius_m{0.0f};                        // sphere and cylinder: radius; > 0
  float half_height_m{0.0f};                   // cylinder only: half length along P's z; > 0

  static Primitive Box(const Vec3f& center_W, const Vec3f& half_extents_m,
                       const Eigen::Quaternionf& q_W_P = Eigen::Quaternionf::Identity());
  static Primitive Sphere(const Vec3f& center_W, float radius_m);
  static Primitive Cylinder(const Vec3f& center_W, float radius_m, float half_height_m,
                            const Eigen::Quaternionf& q_W_P = Eigen::Quaternionf::Identity());
  /// The half-space {x : n·x < offset} with unit normal n pointing to free space.
  static Primitive Plane(const Vec3f& normal_W, float offset_m);

  /// Ok when the sizes are positive and the pose is a rigid transform; names the field.
  Status Validate() const;
  /// Exact signed distance from p_W to the solid's surface, metres, negative inside.
  float SignedDistance(const Vec3f& p_W) const;
  /// The same with its unit gradient (world frame); on a medial set (equidistant from two faces)
  /// one of the one-sided gradients.
  float SignedDistance(const Vec3f& p_W, Vec3f* gradient_W) const;
  /// Smallest t in [t_min, t_max] where origin + t·dir (dir unit) enters the solid, or −1.
  float RayCast(const Vec3f& origin_W, const Vec3f& dir_W, float t_min, float t_max) const;
};

/// A list of primitives. The signed distance of the union is the minimum over the primitives:
/// exact outside all of them, and a bound inside where they overlap.
class Scene {
 public:
  Scene() = default;
  explicit Scene(std::vector<Primitive> primitives) : primitives_(std::move(primitives)) {}

  void Add(const Primitive& primitive) { primitives_.push_back(primitive); }
  const std::vector<Primitive>& primitives() const { return primitives_; }

  float SignedDistance(const Vec3f& p_W) const;
  /// First hit along the ray in [t_min, t_max], or −1.
  float RayCast(const Vec3f& origin_W, const Vec3f& dir_W, float t_min, float t_max) const;

  /// The built-in room: a 10 × 8 × 3 m room (floor, four walls, ceiling open) with a table, a
  /// shelf and two pillars. Its floor is z = 0.
  static Scene Room();

 private:
  std::vector<Primitive> primitives_;
};

/// Something a ray can be cast against (a Scene, a TriangleMesh).
class RayCastable {
 public:
  virtual ~RayCastable() = default;
  /// First hit along origin + t·dir (dir unit) in [t_min, t_max], or −1.
  virtual float CastRay(const Vec3f& origin_W, const Vec3f& dir_W, float t_min, float t_max) const = 0;
};

/// Adapts a Scene to RayCastable.
class SceneRayCaster final : public RayCastable {
 public:
  explicit SceneRayCaster(const Scene& scene) : scene_(scene) {}
  float CastRay(const Vec3f& o, const Vec3f& d, float t_min, float t_max) const override {
    return scene_.RayCast(o, d, t_min, t_max);
  }

 private:
  const Scene& scene_;
};

/// Options of the synthetic sensors.
struct RenderOptions {
  float max_range_m{10.0f};    // no return beyond (depth 0 / point left out)
  float noise_stddev_m{0.0f};  // Gaussian noise added to each depth or range; >= 0
  uint64_t seed{1};            // seed of the noise generator
  int threads{1};              // rows rendered in parallel; >= 1
};

/// Renders the exact depth image (z-depth in metres, 0 = no return) seen from T_W_S.
DepthImage RenderDepth(const RayCastable& world, const PinholeCamera& camera, const Transform& T_W_S,
                       const RenderOptions& options = {});

/// A spinning LiDAR: `rings` beams spread evenly over [min_elevation_rad, max_elevation_rad],
/// `azimuth_steps` firings over 360°, about the sensor's z axis.
struct LidarModel {
  int rings{16};                      // beams; > 0
  int azimuth_steps{1024};            // firings per revolution; > 0
  float min_elevation_rad{-0.2618f};  // lowest beam (−15°)
  float max_elevation_rad{0.2618f};   // highest beam (+15°)
};

/// Renders the points a LiDAR at T_W_S measures, in the sensor frame (returns only).
PointCloud RenderLidar(const RayCastable& world, const LidarModel& lidar, const Transform& T_W_S,
                       const RenderOptions& options = {});

/// A camera pose at eye_W looking at target_W, image y axis toward −up_W.
Transform LookAt(const Vec3f& eye_W, const Vec3f& target_W, const Vec3f& up_W = Vec3f::UnitZ());

}  // namespace clearance
