#include "clearance/planning/robot_model.h"

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>
#include <yaml-cpp/yaml.h>

#if defined(__AVX2__) || defined(__AVX512F__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <deque>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>

#include "internal/fma.h"

namespace clearance::planning {
namespace {

// urdfdom reports parse errors through console_bridge; collect them for the Status instead of
// letting them reach stderr. console_bridge's handler is global: one parse at a time.
class CollectingHandler final : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_WARN) messages += (messages.empty() ? "" : "; ") + text;
  }
  std::string messages;
};
std::mutex& ParseMutex() {
  static std::mutex m;
  return m;
}

Eigen::Isometry3d ToIsometry(const urdf::Pose& p) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() =
      Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return T;
}

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace

Expected<std::shared_ptr<RobotModel>> RobotModel::FromUrdfFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFound("cannot read URDF file " + path);
  std::stringstream s;
  s << in.rdbuf();
  Expected<std::shared_ptr<RobotModel>> model = FromUrdf(s.str());
  if (!model.has_value()) return Status(model.error().code(), path + ": " + model.error().message());
  return model;
}

Expected<std::shared_ptr<RobotModel>> RobotModel::FromUrdf(const std::string& urdf_xml) {
  if (urdf_xml.find_first_not_of(" \t\r\n") == std::string::npos) return InvalidArgument("URDF is empty");
  urdf::ModelInterfaceSharedPtr urdf;
  std::string messages;
  {
    std::lock_guard<std::mutex> lock(ParseMutex());
    CollectingHandler handler;
    console_bridge::useOutputHandler(&handler);
    try {
      urdf = urdf::parseURDF(urdf_xml);
    } catch (const std::exception& e) {
      handler.messages += e.what();
    }
    console_bridge::restorePreviousOutputHandler();
    messages = handler.messages;
  }
  if (urdf == nullptr)
    return InvalidArgument("malformed URDF: " + (messages.empty() ? "the parser refused it" : messages));
  if (urdf->getRoot() == nullptr) return InvalidArgument("URDF has no root link");

  auto model = std::shared_ptr<RobotModel>(new RobotModel());
  model->name_ = urdf->getName();
  // Breadth-first from the root: parents before children.
  std::deque<std::pair<urdf::LinkConstSharedPtr, int>> queue{{urdf->getRoot(), -1}};
  while (!queue.empty()) {
    auto [link, parent] = queue.front();
    queue.pop_front();
    Link l;
    l.name = link->name;
    l.parent = parent;
    if (const urdf::JointSharedPtr& j = link->parent_joint) {
      l.T_parent_joint = ToIsometry(j->parent_to_joint_origin_transform);
      l.joint_name = j->name;
      if (j->type != urdf::Joint::FIXED) {
        Joint joint;
        joint.name = j->name;
        joint.child_link = static_cast<int>(model->links_.size());
        joint.axis = Eigen::Vector3d(j->axis.x, j->axis.y, j->axis.z);
        if (joint.axis.norm() < 1e-9) return InvalidArgument("joint " + j->name + " has a zero axis");
        joint.axis.normalize();
        switch (j->type) {
          case urdf::Joint::REVOLUTE:
            joint.type = JointType::kRevolute;
            break;
          case urdf::Joint::CONTINUOUS:
            joint.type = JointType::kContinuous;
            break;
          case urdf::Joint::PRISMATIC:
            joint.type = JointType::kPrismatic;
            break;
          default:
            return InvalidArgument("joint " + j->name + ": floating and planar joints are not supported");
        }
        if (j->limits != nullptr && j->limits->velocity > 0.0 && std::isfinite(j->limits->velocity)) {
          joint.max_velocity = j->limits->velocity;
        }
        if (joint.type == JointType::kContinuous) {
          joint.lower = -M_PI;
          joint.upper = M_PI;
        } else {
          if (j->limits == nullptr) return InvalidArgument("joint " + j->name + " has no <limit>");
          joint.lower = j->limits->lower;
          joint.upper = j->limits->upper;
          if (!(joint.lower <= joint.upper) || !std::isfinite(joint.lower) || !std::isfinite(joint.upper)) {
            return InvalidArgument("joint " + j->name + " has limits [" + Num(joint.lower) + ", " + Num(joint.upper) +
                                   "]");
          }
        }
        l.joint = static_cast<int>(model->joints_.size());
        model->joints_.push_back(joint);
      }
    }
    const int index = static_cast<int>(model->links_.size());
    model->links_.push_back(l);
    for (const urdf::CollisionSharedPtr& c : link->collision_array) {
      if (c == nullptr || c->geometry == nullptr) continue;
      Shape shape{index, ToIsometry(c->origin), 3, Eigen::Vector3d::Zero()};
      switch (c->geometry->type) {
        case urdf::Geometry::SPHERE: {
          const auto& s = static_cast<const urdf::Sphere&>(*c->geometry);
          if (!(s.radius >= 0.0) || !std::isfinite(s.radius)) {
            return InvalidArgument("link " + link->name + ": sphere radius must be finite and >= 0, got " +
                                   Num(s.radius));
          }
          shape.kind = 0;
          shape.size = Eigen::Vector3d(s.radius, 0, 0);
          model->spheres_.push_back({index, shape.T_link_shape.translation(), s.radius});
          break;
        }
        case urdf::Geometry::BOX: {
          const auto& b = static_cast<const urdf::Box&>(*c->geometry);
          shape.kind = 1;
          shape.size = Eigen::Vector3d(b.dim.x, b.dim.y, b.dim.z);
          if (!shape.size.allFinite() || (shape.size.array() < 0.0).any()) {
            return InvalidArgument("link " + link->name + ": box size must be finite and >= 0");
          }
          break;
        }
        case urdf::Geometry::CYLINDER: {
          const auto& y = static_cast<const urdf::Cylinder&>(*c->geometry);
          shape.kind = 2;
          shape.size = Eigen::Vector3d(y.radius, y.length, 0);
          if (!shape.size.allFinite() || (shape.size.array() < 0.0).any()) {
            return InvalidArgument("link " + link->name + ": cylinder radius and length must be finite and >= 0");
          }
          break;
        }
        default:
          break;  // meshes
      }
      model->shapes_.push_back(shape);
    }
    for (const urdf::LinkSharedPtr& child : link->child_links) queue.emplace_back(child, index);
  }
  if (model->joints_.empty()) {
    return InvalidArgument("robot " + model->name_ + " has no revolute, continuous or prismatic joint: nothing moves");
  }
  model->ComputeMoves();
  return model;
}

void RobotModel::ComputeMoves() {
  // moves_[j][l]: joint j is on link l's path to the root.
  moves_.assign(joints_.size(), std::vector<bool>(links_.size(), false));
  for (size_t l = 0; l < links_.size(); ++l) {
    for (int k = static_cast<int>(l); k >= 0; k = links_[k].parent) {
      if (links_[k].joint >= 0) moves_[links_[k].joint][l] = true;
    }
  }
}

bool RobotModel::HasFixedJoint(const std::string& name) const {
  for (const Link& l : links_) {
    if (l.joint < 0 && l.parent >= 0 && l.joint_name == name) return true;
  }
  return false;
}

Expected<std::shared_ptr<RobotModel>> RobotModel::WithOnlyJoints(const std::vector<int>& kept,
                                                                 const std::vector<double>& q) const {
  if (kept.empty()) return InvalidArgument("robot " + name_ + ": a group must move at least one joint");
  for (size_t i = 0; i < kept.size(); ++i) {
    if (kept[i] < 0 || kept[i] >= num_joints() || (i > 0 && kept[i] <= kept[i - 1])) {
      return InvalidArgument("robot " + name_ + ": kept joints must be distinct joint indices in ascending order");
    }
  }
  if (Status s = CheckJoints(q.data(), static_cast<int>(q.size())); !s.ok()) return s;
  auto out = std::shared_ptr<RobotModel>(new RobotModel(*this));
  std::vector<int> new_index(joints_.size(), -1);
  out->joints_.clear();
  for (int j : kept) {
    new_index[j] = static_cast<int>(out->joints_.size());
    out->joints_.push_back(joints_[j]);
  }
  for (Link& l : out->links_) {
    if (l.joint < 0) continue;
    const Joint& j = joints_[l.joint];
    if (new_index[l.joint] >= 0) {
      l.joint = new_index[l.joint];
      continue;
    }
    // Held: the joint's motion at its value becomes part of the fixed frame.
    Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
    if (j.type == JointType::kPrismatic) {
      motion.translation() = q[l.joint] * j.axis;
    } else {
      motion.linear() = Eigen::AngleAxisd(q[l.joint], j.axis).toRotationMatrix();
    }
    l.T_parent_joint = l.T_parent_joint * motion;
    l.joint = -1;
  }
  out->ComputeMoves();
  return out;
}

std::shared_ptr<RobotModel> RobotModel::FreeSphere(double radius_m, const Eigen::Vector3d& lower,
                                                   const Eigen::Vector3d& upper) {
  auto model = std::shared_ptr<RobotModel>(new RobotModel());
  model->name_ = "free_sphere";
  model->links_.push_back({"world", -1, Eigen::Isometry3d::Identity(), -1, ""});
  const char* names[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    Joint j;
    j.name = names[a];
    j.type = JointType::kPrismatic;
    j.axis = Eigen::Vector3d::Unit(a);
    j.lower = lower[a];
    j.upper = upper[a];
    j.child_link = a + 1;
    model->joints_.push_back(j);
    model->links_.push_back({std::string("link_") + names[a], a, Eigen::Isometry3d::Identity(), a, names[a]});
  }
  model->spheres_.push_back({3, Eigen::Vector3d::Zero(), radius_m});
  model->ComputeMoves();
  return model;
}

Expected<std::shared_ptr<RobotModel>> RobotModel::WithSphereYaml(const std::string& yaml_text) const {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    return InvalidArgument(std::string("malformed sphere YAML: ") + e.what());
  }
  // Subscripting a scalar or a sequence throws in yaml-cpp: the shape is checked first.
  // (An absent key gives an invalid node, which is false and throws when asked its type.)
  auto map_at = [](const YAML::Node& node, const char* key) {
    return node && node.IsMap() ? node[key] : YAML::Node(YAML::NodeType::Undefined);
  };
  if (!root.IsMap()) return InvalidArgument("sphere YAML must be a map holding collision_spheres");
  const YAML::Node top = map_at(root, "collision_spheres");
  const YAML::Node spheres = top ? top : map_at(map_at(map_at(root, "robot_cfg"), "kinematics"), "collision_spheres");
  if (!spheres) return InvalidArgument("sphere YAML has no collision_spheres (top level or robot_cfg.kinematics)");
  if (spheres.IsScalar()) {
    return InvalidArgument("collision_spheres names another file ('" + spheres.Scalar() +
                           "'): pass that file's contents");
  }
  if (!spheres.IsMap()) return InvalidArgument("collision_spheres must map link names to sphere lists");
  auto model = std::make_shared<RobotModel>(*this);
  model->spheres_.clear();
  try {
    for (const auto& entry : spheres) {
      const std::string link = entry.first.as<std::string>();
      const std::string where =
          "collision_spheres." + link + " (line " + std::to_string(entry.first.Mark().line + 1) + ")";
      const int index = FindLink(link);
      if (index < 0) return InvalidArgument(where + ": no link '" + link + "' in robot " + name_);
      if (!entry.second.IsSequence()) return InvalidArgument(where + ": expected a list of spheres");
      for (const auto& s : entry.second) {
        const std::string at = "collision_spheres." + link + " line " + std::to_string(s.Mark().line + 1);
        if (!s.IsMap()) return InvalidArgument(at + ": a sphere must be a map with center and radius");
        if (!s["center"] || !s["center"].IsSequence() || s["center"].size() != 3) {
          return InvalidArgument(at + ": center must be [x, y, z]");
        }
        if (!s["radius"]) return InvalidArgument(at + ": radius is missing");
        const double r = s["radius"].as<double>();
        if (!std::isfinite(r) || r < 0.0) return InvalidArgument(at + ": radius must be >= 0, got " + Num(r));
        Eigen::Vector3d c;
        for (int a = 0; a < 3; ++a) c[a] = s["center"][a].as<double>();
        if (!c.allFinite()) return InvalidArgument(at + ": center is not finite");
        model->spheres_.push_back({index, c, r});
      }
    }
  } catch (const YAML::Exception& e) {
    return InvalidArgument(std::string("sphere YAML: ") + e.what());
  }
  return model;
}

Expected<std::shared_ptr<RobotModel>> RobotModel::WithFittedSpheres(int max_spheres_per_shape,
                                                                    int* skipped_meshes) const {
  if (max_spheres_per_shape < 1) return InvalidArgument("max_spheres_per_shape must be >= 1");
  auto model = std::make_shared<RobotModel>(*this);
  model->spheres_.clear();
  int skipped = 0;
  for (const Shape& s : shapes_) {
    switch (s.kind) {
      case 0:
        model->spheres_.push_back({s.link, s.T_link_shape.translation(), s.size.x()});
        break;
      case 1: {
        // Split the longest side into m slabs; each slab's circumscribed sphere covers it.
        int axis;
        const double longest = s.size.maxCoeff(&axis);
        Eigen::Vector3d rest = s.size;
        rest[axis] = 0;
        const double other = std::max(rest.maxCoeff(), 1e-9);
        // Clamped as a double: a slender or huge shape must not overflow the int.
        const int m = static_cast<int>(std::clamp(std::ceil(longest / other), 1.0, double(max_spheres_per_shape)));
        Eigen::Vector3d slab = s.size;
        slab[axis] /= m;
        for (int k = 0; k < m; ++k) {
          Eigen::Vector3d c = Eigen::Vector3d::Zero();
          c[axis] = -0.5 * longest + (k + 0.5) * slab[axis];
          model->spheres_.push_back({s.link, s.T_link_shape * c, 0.5 * slab.norm()});
        }
        break;
      }
      case 2: {
        const double r = s.size.x(), length = s.size.y();
        const int m = static_cast<int>(
            std::clamp(std::ceil(length / (2.0 * std::max(r, 1e-9))), 1.0, double(max_spheres_per_shape)));
        const double half = 0.5 * length / m;
        for (int k = 0; k < m; ++k) {
          const Eigen::Vector3d c(0, 0, -0.5 * length + (2 * k + 1) * half);
          model->spheres_.push_back({s.link, s.T_link_shape * c, std::sqrt(r * r + half * half)});
        }
        break;
      }
      default:
        ++skipped;
    }
  }
  if (skipped_meshes != nullptr) *skipped_meshes = skipped;
  return model;
}

int RobotModel::FindLink(const std::string& name) const {
  for (size_t i = 0; i < links_.size(); ++i) {
    if (links_[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

int RobotModel::FindJoint(const std::string& name) const {
  for (size_t i = 0; i < joints_.size(); ++i) {
    if (joints_[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

bool RobotModel::Moves(int joint, int link) const { return moves_[joint][link]; }

Status RobotModel::CheckJoints(const double* q, int n) const {
  if (n != num_joints()) {
    return InvalidArgument("expected " + std::to_string(num_joints()) + " joint values, got " + std::to_string(n));
  }
  for (int j = 0; j < n; ++j) {
    if (!std::isfinite(q[j])) return InvalidArgument("joint " + joints_[j].name + " is not finite");
    if (joints_[j].bounded() && (q[j] < joints_[j].lower - 1e-9 || q[j] > joints_[j].upper + 1e-9)) {
      return InvalidArgument("joint " + joints_[j].name + " = " + Num(q[j]) + " is outside [" + Num(joints_[j].lower) +
                             ", " + Num(joints_[j].upper) + "]");
    }
  }
  return Status::Ok();
}

void RobotModel::UnwrapContinuous(std::vector<std::vector<double>>* waypoints) const {
  for (size_t i = 1; i < waypoints->size(); ++i) {
    for (int j = 0; j < num_joints(); ++j) {
      if (joints_[j].bounded()) continue;
      const double previous = (*waypoints)[i - 1][j];
      (*waypoints)[i][j] = previous + WrapAngle((*waypoints)[i][j] - previous);
    }
  }
}

Kinematics::Kinematics(std::shared_ptr<const RobotModel> model)
    : model_(std::move(model)),
      T_world_link_(model_->links().size(), Eigen::Isometry3d::Identity()),
      T_world_joint_(model_->joints().size(), Eigen::Isometry3d::Identity()),
      spheres_W_(model_->spheres().size(), Eigen::Vector4f::Zero()),
      T_world_link_f_(model_->links().size(), Eigen::Matrix4f::Zero()) {
  const std::vector<LinkSphere>& spheres = model_->spheres();
  for (size_t i = 0; i < spheres.size(); ++i) {
    centers_L_.emplace_back(spheres[i].center_L.cast<float>().homogeneous());
    radii_.emplace_back(0.0f, 0.0f, 0.0f, static_cast<float>(spheres[i].radius));
    if (runs_.empty() || runs_.back().link != spheres[i].link) {
      runs_.push_back({spheres[i].link, static_cast<int>(i), static_cast<int>(i)});
    }
    runs_.back().end = static_cast<int>(i) + 1;
  }
  // Each link's bounding sphere: around the centroid of its spheres, reaching the farthest surface.
  const size_t links = model_->links().size();
  std::vector<Eigen::Vector3d> centre(links, Eigen::Vector3d::Zero());
  std::vector<double> reach(links, 0.0);
  std::vector<int> count(links, 0);
  for (const LinkSphere& sphere : spheres) {
    centre[sphere.link] += sphere.center_L;
    ++count[sphere.link];
  }
  for (size_t l = 0; l < links; ++l) centre[l] /= std::max(1, count[l]);
  for (const LinkSphere& sphere : spheres) {
    reach[sphere.link] = std::max(reach[sphere.link], (sphere.center_L - centre[sphere.link]).norm() + sphere.radius);
  }
  bounds_W_.assign(links, Eigen::Vector4f::Zero());
  for (size_t l = 0; l < links; ++l) {
    bound_centers_L_.emplace_back(centre[l].cast<float>().homogeneous());
    // Rounded up, and a micrometre for the float centre: it still holds every sphere of the link.
    bound_radii_.emplace_back(0.0f, 0.0f, 0.0f,
                              count[l] == 0 ? 0.0f : std::nextafter(static_cast<float>(reach[l] + 1e-6), 1e30f));
  }
  // Rotations within 1e-9 of a signed axis permutation (URDF's rounded ±π/2 angles, whose cosines
  // are ~1e-12) are taken as exact: it moves a sphere by picometres.
  fixed_.resize(links);
  for (size_t l = 0; l < links; ++l) {
    const Eigen::Matrix3d R = model_->links()[l].T_parent_joint.linear();
    FixedFrame& f = fixed_[l];
    f.permutation = true;
    for (int c = 0; c < 3 && f.permutation; ++c) {
      int nonzero = 0;
      for (int r = 0; r < 3; ++r) {
        if (std::abs(R(r, c)) < 1e-9) continue;
        ++nonzero;
        f.perm[c] = r;
        f.sign[c] = R(r, c) > 0 ? 1.0 : -1.0;
        if (std::abs(std::abs(R(r, c)) - 1.0) > 1e-9) nonzero = 2;
      }
      f.permutation = nonzero == 1;
    }
  }
  for (const Joint& j : model_->joints()) {
    axis_.push_back(j.axis == Eigen::Vector3d::UnitX()   ? 0
                    : j.axis == Eigen::Vector3d::UnitY() ? 1
                    : j.axis == Eigen::Vector3d::UnitZ() ? 2
                                                         : -1);
  }
  sin_.resize(model_->joints().size());
  cos_.resize(model_->joints().size());
}

namespace {

// sin and cos of x[0, n) to within a few ulp, branch-free (the joints' polynomials overlap in the
// pipeline, where n calls of sincos run one after another): Cody–Waite reduction by π/2 (fdlibm's
// two-part π/2) and Taylor polynomials on [−π/4, π/4], whose truncation is below 1e-17 there.
void SinCos(const double* x, int n, double* s, double* c) {
  constexpr double kTwoOverPi = 0.63661977236758134308;
  constexpr double kPio2Hi = 1.57079632673412561417e+00, kPio2Lo = 6.07710050650619224932e-11;
  // One branch-free pass the compiler vectorises, then the libm for any value beyond the
  // reduction's precision (joint values never get there).
  for (int i = 0; i < n; ++i) {
    const double k = std::abs(x[i]) < 1e5 ? std::nearbyint(x[i] * kTwoOverPi) : 0.0;  // (no int overflow below)
    const double r = (x[i] - k * kPio2Hi) - k * kPio2Lo;                              // x = k·π/2 + r, |r| ≤ π/4
    const double r2 = r * r;
    const double sr =
        r + r * r2 *
                (-1.0 / 6 +
                 r2 * (1.0 / 120 + r2 * (-1.0 / 5040 +
                                         r2 * (1.0 / 362880 +
                                               r2 * (-1.0 / 39916800 +
                                                     r2 * (1.0 / 6227020800 + r2 * (-1.0 / 1307674368000 +
                                                                                    r2 * (1.0 / 355687428096000))))))));
    const double cr =
        1.0 +
        r2 * (-0.5 +
              r2 * (1.0 / 24 +
                    r2 * (-1.0 / 720 +
                          r2 * (1.0 / 40320 +
                                r2 * (-1.0 / 3628800 + r2 * (1.0 / 479001600 + r2 * (-1.0 / 87178291200 +
                                                                                     r2 * (1.0 / 20922789888000))))))));
    // Quadrant k mod 4: (sin, cos) = (sr, cr), (cr, −sr), (−sr, −cr), (−cr, sr).
    const int64_t q = static_cast<int64_t>(k);
    const double ss = (q & 1) ? cr : sr, cc = (q & 1) ? sr : cr;
    s[i] = (q & 2) ? -ss : ss;
    c[i] = ((q + 1) & 2) ? -cc : cc;
  }
  for (int i = 0; i < n; ++i) {
    if (!(std::abs(x[i]) < 1e5)) {
      s[i] = std::sin(x[i]);
      c[i] = std::cos(x[i]);
    }
  }
}

using internal::Fma;

// The same operations on kLanes values at once (loops the compiler vectorises).
using Lanes = internal::DoubleLanes;
constexpr int kLanes = KinematicsBatch::kLanes;
inline Lanes Fma(const Lanes& a, const Lanes& b, const Lanes& c) {
  Lanes r;
  for (int i = 0; i < kLanes; ++i) r.v[i] = Fma(a.v[i], b.v[i], c.v[i]);
  return r;
}
inline Lanes Fma(const Lanes& a, double b, const Lanes& c) {
  Lanes r;
  for (int i = 0; i < kLanes; ++i) r.v[i] = Fma(a.v[i], b, c.v[i]);
  return r;
}
inline Lanes operator*(const Lanes& a, const Lanes& b) {
  Lanes r;
  for (int i = 0; i < kLanes; ++i) r.v[i] = a.v[i] * b.v[i];
  return r;
}
inline Lanes operator*(const Lanes& a, double b) {
  Lanes r;
  for (int i = 0; i < kLanes; ++i) r.v[i] = a.v[i] * b;
  return r;
}
inline Lanes operator-(const Lanes& a) {
  Lanes r;
  for (int i = 0; i < kLanes; ++i) r.v[i] = -a.v[i];
  return r;
}
inline Lanes operator-(double a, const Lanes& b) {
  Lanes r;
  for (int i = 0; i < kLanes; ++i) r.v[i] = a - b.v[i];
  return r;
}
// Rows 0-2 of a pose for kLanes states: entry (r, c) is e[4 r + c].
struct LanePose {
  Lanes* e;
  Lanes& operator()(int r, int c) const { return e[4 * r + c]; }
};

// The pose algebra of forward kinematics on rows 0-2 of 4 × 4 rigid transforms P(r, c), for one
// state (V = double, P an Eigen::Matrix4d) or for kLanes states at once (V = Lanes).
template <class V, class Pose, class Frame>
void ComposeFixedFrame(const Pose& P, const Eigen::Isometry3d& F, const Frame& f, Pose* out) {
  Pose& M = *out;
  const Eigen::Matrix4d& T = F.matrix();
  for (int r = 0; r < 3; ++r) {
    M(r, 3) = Fma(P(r, 0), T(0, 3), Fma(P(r, 1), T(1, 3), Fma(P(r, 2), T(2, 3), P(r, 3))));
  }
  if (f.permutation) {
    // Column c is sign[c] times the parent's column perm[c] (exact).
    for (int c = 0; c < 3; ++c) {
      for (int r = 0; r < 3; ++r) M(r, c) = P(r, f.perm[c]) * f.sign[c];
    }
    return;
  }
  for (int c = 0; c < 3; ++c) {
    for (int r = 0; r < 3; ++r) M(r, c) = Fma(P(r, 0), T(0, c), Fma(P(r, 1), T(1, c), P(r, 2) * T(2, c)));
  }
}

// Rodrigues' rotation about the unit axis k by the angle of cosine c and sine s, entry by entry:
// R = c·I + (1 − c)·k kᵀ + s·[k]×.
template <class V>
void AxisRotation(const Eigen::Vector3d& k, const V& c, const V& s, V (&R)[3][3]) {
  const V one_minus_c = 1.0 - c;
  for (int r = 0; r < 3; ++r) {
    for (int q = 0; q < 3; ++q) {
      const double cross = r == q ? 0.0 : (((q - r + 3) % 3 == 1) ? -1.0 : 1.0) * k[3 - r - q];
      R[r][q] = Fma(one_minus_c, k[r] * k[q], r == q ? c : s * cross);
    }
  }
}

// Joint j's motion (cos c, sin s of its value v) after its frame J.
template <class V, class Pose>
void ComposeJoint(const Pose& J, const Joint& j, int axis, const V& c, const V& s, const V& v, Pose* out) {
  Pose& M = *out;
  if (j.type == JointType::kPrismatic) {
    const V dx = v * j.axis.x(), dy = v * j.axis.y(), dz = v * j.axis.z();
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) M(r, k) = J(r, k);
      M(r, 3) = Fma(J(r, 0), dx, Fma(J(r, 1), dy, Fma(J(r, 2), dz, J(r, 3))));
    }
    return;
  }
  for (int r = 0; r < 3; ++r) M(r, 3) = J(r, 3);
  if (axis >= 0) {
    // A rotation about a frame axis mixes only the other two columns.
    const int a = (axis + 1) % 3, b = (axis + 2) % 3;
    for (int r = 0; r < 3; ++r) {
      M(r, axis) = J(r, axis);
      M(r, a) = Fma(c, J(r, a), s * J(r, b));
      M(r, b) = Fma(c, J(r, b), -(s * J(r, a)));
    }
    return;
  }
  // A general axis: M = J·R.
  V R[3][3];
  AxisRotation(j.axis, c, s, R);
  for (int q = 0; q < 3; ++q) {
    for (int r = 0; r < 3; ++r) M(r, q) = Fma(J(r, 0), R[0][q], Fma(J(r, 1), R[1][q], J(r, 2) * R[2][q]));
  }
}

#if defined(__AVX2__) && defined(__FMA__)
// The same for one state by whole columns of four doubles (row 3, 0 or 1, rides along): per
// element the templates' operations in their order, so the same values (what Kinematics runs).
inline __m256d Col(const Eigen::Matrix4d& M, int c) { return _mm256_loadu_pd(M.data() + 4 * c); }
inline void SetCol(Eigen::Matrix4d* M, int c, __m256d v) { _mm256_storeu_pd(M->data() + 4 * c, v); }

template <class Frame>
void ComposeFixedFrameColumns(const Eigen::Matrix4d& P, const Eigen::Isometry3d& F, const Frame& f,
                              Eigen::Matrix4d* M) {
  const Eigen::Matrix4d& T = F.matrix();
  const __m256d p0 = Col(P, 0), p1 = Col(P, 1), p2 = Col(P, 2);
  SetCol(M, 3,
         _mm256_fmadd_pd(
             p0, _mm256_set1_pd(T(0, 3)),
             _mm256_fmadd_pd(p1, _mm256_set1_pd(T(1, 3)), _mm256_fmadd_pd(p2, _mm256_set1_pd(T(2, 3)), Col(P, 3)))));
  if (f.permutation) {
    for (int c = 0; c < 3; ++c) SetCol(M, c, _mm256_mul_pd(Col(P, f.perm[c]), _mm256_set1_pd(f.sign[c])));
    return;
  }
  for (int c = 0; c < 3; ++c) {
    SetCol(M, c,
           _mm256_fmadd_pd(p0, _mm256_set1_pd(T(0, c)),
                           _mm256_fmadd_pd(p1, _mm256_set1_pd(T(1, c)), _mm256_mul_pd(p2, _mm256_set1_pd(T(2, c))))));
  }
}

inline void ComposeJointColumns(const Eigen::Matrix4d& J, const Joint& j, int axis, double c, double s, double v,
                                Eigen::Matrix4d* M) {
  const __m256d j0 = Col(J, 0), j1 = Col(J, 1), j2 = Col(J, 2);
  if (j.type == JointType::kPrismatic) {
    SetCol(M, 0, j0);
    SetCol(M, 1, j1);
    SetCol(M, 2, j2);
    SetCol(M, 3,
           _mm256_fmadd_pd(j0, _mm256_set1_pd(v * j.axis.x()),
                           _mm256_fmadd_pd(j1, _mm256_set1_pd(v * j.axis.y()),
                                           _mm256_fmadd_pd(j2, _mm256_set1_pd(v * j.axis.z()), Col(J, 3)))));
    return;
  }
  SetCol(M, 3, Col(J, 3));
  if (axis >= 0) {
    const int a = (axis + 1) % 3, b = (axis + 2) % 3;
    const __m256d ja = Col(J, a), jb = Col(J, b), vc = _mm256_set1_pd(c), vs = _mm256_set1_pd(s);
    const __m256d sign = _mm256_set1_pd(-0.0);
    SetCol(M, axis, Col(J, axis));
    SetCol(M, a, _mm256_fmadd_pd(vc, ja, _mm256_mul_pd(vs, jb)));
    SetCol(M, b, _mm256_fmadd_pd(vc, jb, _mm256_xor_pd(_mm256_mul_pd(vs, ja), sign)));
    return;
  }
  double R[3][3];
  AxisRotation(j.axis, c, s, R);
  for (int q = 0; q < 3; ++q) {
    SetCol(M, q,
           _mm256_fmadd_pd(j0, _mm256_set1_pd(R[0][q]),
                           _mm256_fmadd_pd(j1, _mm256_set1_pd(R[1][q]), _mm256_mul_pd(j2, _mm256_set1_pd(R[2][q])))));
  }
}
#endif

// Sphere (x, y, z, 1) + (0, 0, 0, r) through the float pose T, rows in this order of operations
// (the one the four-sphere AVX-512 step takes per lane).
inline float SphereRow(const float* T_row, const Eigen::Vector4f& c) {
  // T_row[4 k] is T(row, k) in a column-major 4 × 4 matrix.
  return Fma(T_row[8], c.z(), Fma(T_row[4], c.y(), Fma(T_row[0], c.x(), 0.0f)) + T_row[12]);
}

}  // namespace

void Kinematics::Update(const double* q) {
  const std::vector<Link>& links = model_->links();
  const std::vector<Joint>& joints = model_->joints();
  SinCos(q, static_cast<int>(joints.size()), sin_.data(), cos_.data());
  for (size_t l = 0; l < links.size(); ++l) {
    const Link& link = links[l];
    Eigen::Matrix4d& T = T_world_link_[l].matrix();
    if (link.parent < 0) continue;  // the root stays at the identity
    const Eigen::Matrix4d& P = T_world_link_[link.parent].matrix();
    Eigen::Matrix4d& J = link.joint < 0 ? T : T_world_joint_[link.joint].matrix();
#if defined(__AVX2__) && defined(__FMA__)
    ComposeFixedFrameColumns(P, link.T_parent_joint, fixed_[l], &J);
    if (link.joint < 0) continue;
    ComposeJointColumns(J, joints[link.joint], axis_[link.joint], cos_[link.joint], sin_[link.joint], q[link.joint],
                        &T);
#else
    ComposeFixedFrame<double>(P, link.T_parent_joint, fixed_[l], &J);
    if (link.joint < 0) continue;
    ComposeJoint<double>(J, joints[link.joint], axis_[link.joint], cos_[link.joint], sin_[link.joint], q[link.joint],
                         &T);
#endif
  }
  // World spheres in single precision, from the poses rounded to float.
  for (size_t l = 0; l < links.size(); ++l) {
    T_world_link_f_[l].topRows<3>() = T_world_link_[l].matrix().topRows<3>().cast<float>();
  }
  // Run by run of spheres on one link, that link's pose in registers; the radius added, not stored
  // into the centre's lane (a narrow store into a wide one stalls the next wide load of it).
  Eigen::Vector4f* out = spheres_W_.data();
  const Eigen::Vector4f* centre = centers_L_.data();
  const Eigen::Vector4f* radius = radii_.data();
  for (const SphereRun& run : runs_) {
    const Eigen::Matrix4f& T = T_world_link_f_[run.link];
    int i = run.begin;
#if defined(__AVX512F__)
    // Four spheres per step: the pose's columns in each 128-bit lane, each lane's centre
    // coordinates broadcast within it (centres are (x, y, z, 1), so the last column adds as is).
    // (The zero-masked forms: GCC 12 warns about the unmasked ones' undefined inputs.)
    constexpr __mmask16 kAll = 0xFFFF;
    const __m512 c0 = _mm512_maskz_broadcast_f32x4(kAll, _mm_load_ps(T.col(0).data())),
                 c1 = _mm512_maskz_broadcast_f32x4(kAll, _mm_load_ps(T.col(1).data())),
                 c2 = _mm512_maskz_broadcast_f32x4(kAll, _mm_load_ps(T.col(2).data())),
                 c3 = _mm512_maskz_broadcast_f32x4(kAll, _mm_load_ps(T.col(3).data()));
    for (; i < run.end; i += 4) {
      const __mmask16 lanes = static_cast<__mmask16>(run.end - i >= 4 ? 0xFFFF : (1u << (4 * (run.end - i))) - 1);
      const __m512 c = _mm512_maskz_loadu_ps(lanes, centre[i].data());
      __m512 w =
          _mm512_fmadd_ps(c0, _mm512_maskz_permute_ps(kAll, c, 0x00), _mm512_maskz_loadu_ps(lanes, radius[i].data()));
      w = _mm512_fmadd_ps(c1, _mm512_maskz_permute_ps(kAll, c, 0x55), w);
      w = _mm512_fmadd_ps(c2, _mm512_maskz_permute_ps(kAll, c, 0xAA), _mm512_add_ps(w, c3));
      _mm512_mask_storeu_ps(out[i].data(), lanes, w);
    }
#endif
    for (; i < run.end; ++i) {
      out[i] = {SphereRow(T.data(), centre[i]), SphereRow(T.data() + 1, centre[i]), SphereRow(T.data() + 2, centre[i]),
                radius[i].w()};
    }
    const Eigen::Vector4f& b = bound_centers_L_[run.link];
    bounds_W_[run.link] = {SphereRow(T.data(), b), SphereRow(T.data() + 1, b), SphereRow(T.data() + 2, b),
                           bound_radii_[run.link].w()};
  }
}

Eigen::Vector3d Kinematics::sphere_center(int i) const {
  const LinkSphere& s = model_->spheres()[i];
  return T_world_link_[s.link] * s.center_L;
}

void Kinematics::SphereJacobian(int i, Eigen::Ref<Eigen::Matrix<double, 3, Eigen::Dynamic>> J) const {
  const int link = model_->spheres()[i].link;
  const Eigen::Vector3d p = sphere_center(i);
  for (int j = 0; j < model_->num_joints(); ++j) {
    if (!model_->Moves(j, link)) {
      J.col(j).setZero();
      continue;
    }
    const Eigen::Isometry3d& T = T_world_joint_[j];
    const Eigen::Vector3d axis_W = T.linear() * model_->joints()[j].axis;
    J.col(j) = model_->joints()[j].type == JointType::kPrismatic ? axis_W : axis_W.cross(p - T.translation());
  }
}

KinematicsBatch::KinematicsBatch(std::shared_ptr<const RobotModel> model)
    : tables_(model), num_spheres_(model->spheres().size()), num_links_(model->links().size()) {
  Lanes zero, one;
  for (int i = 0; i < kLanes; ++i) zero.v[i] = 0.0, one.v[i] = 1.0;
  poses_.assign(num_links_ * 12, zero);
  for (size_t l = 0; l < num_links_; ++l) {
    for (int d = 0; d < 3; ++d) poses_[l * 12 + 5 * d] = one;  // the identity (the root keeps it)
  }
  joint_.assign(12, zero);
  values_.assign(size_t(model->num_joints()) * 3, zero);
  sin_.resize(size_t(model->num_joints()) * kLanes);
  cos_.resize(size_t(model->num_joints()) * kLanes);
  poses_f_.assign(num_links_ * 12 * kLanes, 0.0f);
  spheres_W_.assign(num_spheres_ * kLanes, Eigen::Vector4f::Zero());
  bounds_W_.assign(num_links_ * kLanes, Eigen::Vector4f::Zero());
  sphere_lanes_.assign(num_spheres_ * 3 * kLanes, 0.0f);
  bound_lanes_.assign(num_links_ * 3 * kLanes, 0.0f);
}

void KinematicsBatch::Update(const double* q, int count) {
  if (count < 1) return;
  count = std::min(count, kLanes);
  const Kinematics& k = tables_;
  const std::vector<Link>& links = k.model_->links();
  const std::vector<Joint>& joints = k.model_->joints();
  const int n = static_cast<int>(joints.size());
  SinCos(q, count * n, sin_.data(), cos_.data());
  // Lanes past count repeat the last state.
  for (int j = 0; j < n; ++j) {
    for (int lane = 0; lane < kLanes; ++lane) {
      const size_t at = size_t(std::min(lane, count - 1)) * n + j;
      values_[3 * j].v[lane] = q[at];
      values_[3 * j + 1].v[lane] = sin_[at];
      values_[3 * j + 2].v[lane] = cos_[at];
    }
  }
  for (size_t l = 0; l < links.size(); ++l) {
    const Link& link = links[l];
    if (link.parent < 0) continue;
    const LanePose P{&poses_[size_t(link.parent) * 12]};
    LanePose T{&poses_[l * 12]};
    if (link.joint < 0) {
      ComposeFixedFrame<Lanes>(P, link.T_parent_joint, k.fixed_[l], &T);
      continue;
    }
    LanePose J{joint_.data()};
    ComposeFixedFrame<Lanes>(P, link.T_parent_joint, k.fixed_[l], &J);
    const int j = link.joint;
    ComposeJoint<Lanes>(J, joints[j], k.axis_[j], values_[3 * j + 2], values_[3 * j + 1], values_[3 * j], &T);
  }
  for (size_t e = 0; e < poses_.size(); ++e) {
    for (int lane = 0; lane < kLanes; ++lane) poses_f_[e * kLanes + lane] = static_cast<float>(poses_[e].v[lane]);
  }
  // Sphere by sphere, all lanes at once (Kinematics::Update's operations, SphereRow's order); each
  // lane's (x, y, z, r) into its own array.
  const size_t ns = num_spheres_, nl = num_links_;
  auto transform = [&](const float* T, const Eigen::Vector4f& c, float r, Eigen::Vector4f* out, size_t stride,
                       float* lanes) {
#if defined(__AVX2__) && defined(__FMA__)
    const __m256 x = _mm256_set1_ps(c.x()), y = _mm256_set1_ps(c.y()), z = _mm256_set1_ps(c.z());
    __m256 w[3];
    for (int row = 0; row < 3; ++row) {
      const float* t = T + row * 4 * kLanes;
      const __m256 a = _mm256_fmadd_ps(_mm256_loadu_ps(t), x, _mm256_setzero_ps());
      const __m256 b =
          _mm256_add_ps(_mm256_fmadd_ps(_mm256_loadu_ps(t + kLanes), y, a), _mm256_loadu_ps(t + 3 * kLanes));
      w[row] = _mm256_fmadd_ps(_mm256_loadu_ps(t + 2 * kLanes), z, b);
      _mm256_storeu_ps(lanes + row * kLanes, w[row]);
    }
    // Transpose (x, y, z, r) × 8 lanes into one 4-vector per lane.
    const __m256 radius = _mm256_set1_ps(r);
    const __m256 xy_lo = _mm256_unpacklo_ps(w[0], w[1]), xy_hi = _mm256_unpackhi_ps(w[0], w[1]);
    const __m256 zr_lo = _mm256_unpacklo_ps(w[2], radius), zr_hi = _mm256_unpackhi_ps(w[2], radius);
    const __m256 v[4] = {_mm256_shuffle_ps(xy_lo, zr_lo, 0x44), _mm256_shuffle_ps(xy_lo, zr_lo, 0xEE),
                         _mm256_shuffle_ps(xy_hi, zr_hi, 0x44), _mm256_shuffle_ps(xy_hi, zr_hi, 0xEE)};
    for (int lane = 0; lane < 4; ++lane) {  // v[lane] holds lanes `lane` and `lane + 4`
      _mm_store_ps(out[lane * stride].data(), _mm256_castps256_ps128(v[lane]));
      _mm_store_ps(out[(lane + 4) * stride].data(), _mm256_extractf128_ps(v[lane], 1));
    }
#else
    for (int lane = 0; lane < kLanes; ++lane) {
      float row[3];
      for (int r3 = 0; r3 < 3; ++r3) {
        const float* t = T + r3 * 4 * kLanes + lane;
        row[r3] = Fma(t[2 * kLanes], c.z(), Fma(t[kLanes], c.y(), Fma(t[0], c.x(), 0.0f)) + t[3 * kLanes]);
        lanes[r3 * kLanes + lane] = row[r3];
      }
      out[lane * stride] = {row[0], row[1], row[2], r};
    }
#endif
  };
  for (const Kinematics::SphereRun& run : k.runs_) {
    const float* T = &poses_f_[size_t(run.link) * 12 * kLanes];
    for (int i = run.begin; i < run.end; ++i) {
      transform(T, k.centers_L_[i], k.radii_[i].w(), &spheres_W_[i], ns, &sphere_lanes_[size_t(i) * 3 * kLanes]);
    }
    transform(T, k.bound_centers_L_[run.link], k.bound_radii_[run.link].w(), &bounds_W_[run.link], nl,
              &bound_lanes_[size_t(run.link) * 3 * kLanes]);
  }
}

}  // namespace clearance::planning
