#pragma once

#include <cmath>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "clearance/mapping/status.h"

namespace clearance::planning {

/// A joint that moves: revolute (with limits), continuous (revolute without limits: any finite
/// angle is valid, lower/upper are ±π for sampling, and a motion between two angles is the one
/// its values give: planners return paths whose consecutive angles differ by at most π, the short
/// way round) or prismatic.
enum class JointType { kRevolute, kContinuous, kPrismatic };

/// The angle in [-π, π] that differs from `a` by a multiple of 2π. Inline, with one correction for
/// the usual argument (a difference of two angles in [-π, π]): the planners' distance calls it for
/// every continuous joint of every pair of states.
inline double WrapAngle(double a) {
  if (a > M_PI) {
    a -= 2.0 * M_PI;
  } else if (a < -M_PI) {
    a += 2.0 * M_PI;
  }
  return std::abs(a) <= M_PI ? a : std::remainder(a, 2.0 * M_PI);
}

struct Joint {
  std::string name;
  JointType type{JointType::kRevolute};
  Eigen::Vector3d axis{Eigen::Vector3d::UnitZ()};  // unit, in the joint frame
  double lower{0.0};                               // rad or m
  double upper{0.0};                               // rad or m; >= lower
  double max_velocity{1.0};                        // rad/s or m/s from the URDF's <limit velocity>; 1 when absent; > 0
  int child_link{-1};                              // the link this joint moves
  /// Whether a value outside [lower, upper] is invalid (all but continuous joints).
  bool bounded() const { return type != JointType::kContinuous; }
};

/// One link of the kinematic tree. Links are ordered so that every parent precedes its children.
struct Link {
  std::string name;
  int parent{-1};                                                   // parent link, -1 for the root
  Eigen::Isometry3d T_parent_joint{Eigen::Isometry3d::Identity()};  // joint frame in the parent link
  int joint{-1};           // index into joints(), -1 for a fixed joint or the root
  std::string joint_name;  // the URDF joint that attaches it (empty for the root)
};

/// A collision sphere rigidly attached to a link.
struct LinkSphere {
  int link{-1};
  Eigen::Vector3d center_L{Eigen::Vector3d::Zero()};  // in the link frame, metres
  double radius{0.0};                                 // metres, >= 0
};

/// The kinematic tree of a robot and its collision spheres. Immutable once built; share it
/// between threads (STYLE §8) and give each thread its own Kinematics workspace.
class RobotModel {
 public:
  /// Parses URDF text (urdfdom): links, revolute/continuous/prismatic/fixed joints, limits.
  /// Collision spheres come from the URDF's <collision><sphere> elements (none is not an error:
  /// load a sphere file or fit spheres next). Errors: malformed XML (with the parser's message),
  /// floating or planar joints, revolute or prismatic joints without limits, lower > upper.
  static Expected<std::shared_ptr<RobotModel>> FromUrdf(const std::string& urdf_xml);
  static Expected<std::shared_ptr<RobotModel>> FromUrdfFile(const std::string& path);
  /// A free-flying sphere: three prismatic joints x, y, z within [lower, upper] and one sphere.
  static std::shared_ptr<RobotModel> FreeSphere(double radius_m, const Eigen::Vector3d& lower,
                                                const Eigen::Vector3d& upper);

  /// A copy with the spheres of a sphere file in the cuRobo layout
  /// (`collision_spheres: {link: [{center: [x, y, z], radius: r}, ...]}`, at the top level or
  /// under robot_cfg.kinematics). Errors name the link or the line: unknown link, negative or
  /// missing radius, a centre that is not three numbers, malformed YAML.
  Expected<std::shared_ptr<RobotModel>> WithSphereYaml(const std::string& yaml_text) const;
  /// A copy whose spheres are fitted to the URDF's box, cylinder and sphere collision shapes
  /// (`max_spheres_per_shape` per shape at most; each shape is covered: every point of it lies in
  /// some sphere). Mesh shapes are skipped and counted in *skipped_meshes.
  Expected<std::shared_ptr<RobotModel>> WithFittedSpheres(int max_spheres_per_shape, int* skipped_meshes) const;

  const std::string& name() const { return name_; }
  const std::vector<Link>& links() const { return links_; }
  const std::vector<Joint>& joints() const { return joints_; }
  const std::vector<LinkSphere>& spheres() const { return spheres_; }
  int num_joints() const { return static_cast<int>(joints_.size()); }
  /// Index of the named link or joint, -1 when there is none.
  int FindLink(const std::string& name) const;
  int FindJoint(const std::string& name) const;
  /// Whether the URDF has a fixed joint of that name (one that joints() does not list).
  bool HasFixedJoint(const std::string& name) const;
  /// A copy that moves only the joints `kept` (indices into joints(), ascending, at least one):
  /// every other joint is fixed at its value in `q` (num_joints() values within the limits; a
  /// planning group's joints, the rest held where the robot stands). Links, spheres and their
  /// names are the same; joints() holds the kept joints in their order.
  Expected<std::shared_ptr<RobotModel>> WithOnlyJoints(const std::vector<int>& kept,
                                                       const std::vector<double>& q) const;
  /// Whether joint j moves link l (j lies on l's path to the root).
  bool Moves(int joint, int link) const;
  /// INVALID_ARGUMENT naming the joint when q has the wrong size, a non-finite value or one outside
  /// the limits (of a bounded joint).
  Status CheckJoints(const double* q, int n) const;
  /// Each continuous joint of waypoints[i] moved by a multiple of 2π to within π of its value in
  /// waypoints[i - 1] (the first waypoint as it is): the straight lines between them turn the short
  /// way round.
  void UnwrapContinuous(std::vector<std::vector<double>>* waypoints) const;

 private:
  struct Shape {  // a URDF collision shape, kept for fitting
    int link;
    Eigen::Isometry3d T_link_shape;
    int kind;              // 0 sphere, 1 box, 2 cylinder, 3 mesh
    Eigen::Vector3d size;  // sphere: (r, 0, 0); box: full sizes; cylinder: (r, length, 0)
  };
  std::string name_;
  std::vector<Link> links_;
  std::vector<Joint> joints_;
  std::vector<LinkSphere> spheres_;
  std::vector<Shape> shapes_;
  std::vector<std::vector<bool>> moves_;  // [joint][link]
  void ComputeMoves();
};

/// Forward kinematics scratch for one thread: link poses, world sphere centres and their
/// Jacobians. Allocates only at construction; Update and SphereJacobian never allocate.
class Kinematics {
 public:
  explicit Kinematics(std::shared_ptr<const RobotModel> model);
  /// Link poses and world sphere centres at joint values q (model().num_joints() values, not
  /// checked: call RobotModel::CheckJoints on untrusted input).
  void Update(const double* q);
  const Eigen::Isometry3d& link_pose(int link) const { return T_world_link_[link]; }
  /// Sphere i as (x, y, z, r) in the world frame after the last Update.
  const Eigen::Vector4f& sphere(int i) const { return spheres_W_[i]; }
  const std::vector<Eigen::Vector4f>& spheres() const { return spheres_W_; }
  /// Link l's bounding sphere (x, y, z, r) in the world frame after the last Update: around the
  /// centroid of its collision spheres, reaching their farthest surface (r = 0 for a link without
  /// spheres). Float, like the spheres it holds (its radius rounded up).
  const Eigen::Vector4f& link_bound(int link) const { return bounds_W_[link]; }
  const std::vector<Eigen::Vector4f>& link_bounds() const { return bounds_W_; }
  /// Sphere i's centre in double precision (computed from its link's pose).
  Eigen::Vector3d sphere_center(int i) const;
  /// d(centre of sphere i)/dq, 3 × num_joints, after the last Update.
  void SphereJacobian(int i, Eigen::Ref<Eigen::Matrix<double, 3, Eigen::Dynamic>> J) const;
  const RobotModel& model() const { return *model_; }

 private:
  std::shared_ptr<const RobotModel> model_;
  std::vector<Eigen::Isometry3d> T_world_link_;
  std::vector<Eigen::Isometry3d> T_world_joint_;  // per movable joint: its frame (after T_parent_joint)
  std::vector<Eigen::Vector4f> spheres_W_;
  // Link poses in single precision with a zero last row, for the spheres: pose · (c, 1) + (0, 0, 0, r).
  std::vector<Eigen::Matrix4f> T_world_link_f_;
  std::vector<Eigen::Vector4f> centers_L_;  // (x, y, z, 1) of each sphere in its link
  std::vector<Eigen::Vector4f> radii_;      // (0, 0, 0, r) of each sphere
  struct SphereRun {
    int link, begin, end;  // spheres [begin, end) are on `link`
  };
  std::vector<SphereRun> runs_;
  std::vector<Eigen::Vector4f> bounds_W_, bound_centers_L_, bound_radii_;  // per link, as spheres
  std::vector<int> axis_;  // per joint: 0, 1, 2 when its axis is x, y or z; else -1
  // Per link: whether T_parent_joint's rotation is a signed permutation of the axes (column j is
  // sign[j] times axis perm[j]: the common ±90° URDF frames), so composing with it moves columns.
  struct FixedFrame {
    bool permutation{false};
    int perm[3] = {0, 1, 2};
    double sign[3] = {1, 1, 1};
  };
  std::vector<FixedFrame> fixed_;
  std::vector<double> sin_, cos_;  // per joint, for the q of the running Update

  friend class KinematicsBatch;  // shares the tables above
};

namespace internal {
/// One double per lane of KinematicsBatch.
struct alignas(64) DoubleLanes {
  double v[8];
};
}  // namespace internal

/// Forward kinematics of up to kLanes states at once, one SIMD lane per state (VAMP's layout): the
/// world spheres and link bounding spheres Kinematics::Update gives each state, the same floats
/// (the same operations per lane). For batch state checks. Allocates only at construction.
class KinematicsBatch {
 public:
  static constexpr int kLanes = 8;
  explicit KinematicsBatch(std::shared_ptr<const RobotModel> model);
  /// States q + s · num_joints for s < count, 1 <= count <= kLanes (nothing below 1, kLanes above;
  /// values not checked, as Kinematics::Update: a state outside the limits gives meaningless
  /// spheres, nothing worse).
  void Update(const double* q, int count);
  /// After the last Update, lane (< its count): sphere i as (x, y, z, r) and link l's bounding
  /// sphere, as Kinematics::sphere and Kinematics::link_bound give them.
  std::span<const Eigen::Vector4f> spheres(int lane) const {
    return {spheres_W_.data() + size_t(lane) * num_spheres_, num_spheres_};
  }
  std::span<const Eigen::Vector4f> link_bounds(int lane) const {
    return {bounds_W_.data() + size_t(lane) * num_links_, num_links_};
  }
  /// The same centres lane by lane: kLanes x values, then kLanes y, then kLanes z (the radii are
  /// the model's, the same in every lane).
  const float* sphere_lanes(int i) const { return sphere_lanes_.data() + size_t(i) * 3 * kLanes; }
  const float* link_bound_lanes(int link) const { return bound_lanes_.data() + size_t(link) * 3 * kLanes; }

 private:
  using Lanes = internal::DoubleLanes;
  static_assert(sizeof(Lanes::v) / sizeof(double) == kLanes);
  Kinematics tables_;  // the model's frames, axes and link-local spheres (its poses unused)
  size_t num_spheres_, num_links_;
  std::vector<Lanes> poses_;       // per link, rows 0-2 of its pose: 12 entries (row-major)
  std::vector<Lanes> joint_;       // the running joint's frame, 12 entries
  std::vector<Lanes> values_;      // per joint: its value, sine and cosine
  std::vector<double> sin_, cos_;  // [state][joint]
  std::vector<float> poses_f_;     // per link, its 12 entries in single precision, kLanes floats each
  std::vector<Eigen::Vector4f> spheres_W_, bounds_W_;  // [lane][sphere], [lane][link]
  std::vector<float> sphere_lanes_, bound_lanes_;      // [sphere][xyz][lane], [link][xyz][lane]
};

}  // namespace clearance::planning
