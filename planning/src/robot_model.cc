#include "clearance/planning/robot_model.h"

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>
#include <yaml-cpp/yaml.h>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <deque>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>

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
  T.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z).normalized().toRotationMatrix();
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
  if (urdf == nullptr) return InvalidArgument("malformed URDF: " + (messages.empty() ? "the parser refused it" : messages));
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
      if (j->type != urdf::Joint::FIXED) {
        Joint joint;
        joint.name = j->name;
        joint.child_link = static_cast<int>(model->links_.size());
        joint.axis = Eigen::Vector3d(j->axis.x, j->axis.y, j->axis.z);
        if (joint.axis.norm() < 1e-9) return InvalidArgument("joint " + j->name + " has a zero axis");
        joint.axis.normalize();
        switch (j->type) {
          case urdf::Joint::REVOLUTE: joint.type = JointType::kRevolute; break;
          case urdf::Joint::CONTINUOUS: joint.type = JointType::kContinuous; break;
          case urdf::Joint::PRISMATIC: joint.type = JointType::kPrismatic; break;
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
            return InvalidArgument("joint " + j->name + " has limits [" + Num(joint.lower) + ", " + Num(joint.upper) + "]");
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
          if (!(s.radius >= 0.0)) return InvalidArgument("link " + link->name + ": negative sphere radius " + Num(s.radius));
          shape.kind = 0;
          shape.size = Eigen::Vector3d(s.radius, 0, 0);
          model->spheres_.push_back({index, shape.T_link_shape.translation(), s.radius});
          break;
        }
        case urdf::Geometry::BOX: {
          const auto& b = static_cast<const urdf::Box&>(*c->geometry);
          shape.kind = 1;
          shape.size = Eigen::Vector3d(b.dim.x, b.dim.y, b.dim.z);
          break;
        }
        case urdf::Geometry::CYLINDER: {
          const auto& y = static_cast<const urdf::Cylinder&>(*c->geometry);
          shape.kind = 2;
          shape.size = Eigen::Vector3d(y.radius, y.length, 0);
          break;
        }
        default: break;  // meshes
      }
      model->shapes_.push_back(shape);
    }
    for (const urdf::LinkSharedPtr& child : link->child_links) queue.emplace_back(child, index);
  }
  // moves_[j][l]: joint j is on link l's path to the root.
  model->moves_.assign(model->joints_.size(), std::vector<bool>(model->links_.size(), false));
  for (size_t l = 0; l < model->links_.size(); ++l) {
    for (int k = static_cast<int>(l); k >= 0; k = model->links_[k].parent) {
      if (model->links_[k].joint >= 0) model->moves_[model->links_[k].joint][l] = true;
    }
  }
  return model;
}

std::shared_ptr<RobotModel> RobotModel::FreeSphere(double radius_m, const Eigen::Vector3d& lower,
                                                   const Eigen::Vector3d& upper) {
  auto model = std::shared_ptr<RobotModel>(new RobotModel());
  model->name_ = "free_sphere";
  model->links_.push_back({"world", -1, Eigen::Isometry3d::Identity(), -1});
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
    model->links_.push_back({std::string("link_") + names[a], a, Eigen::Isometry3d::Identity(), a});
  }
  model->spheres_.push_back({3, Eigen::Vector3d::Zero(), radius_m});
  model->moves_.assign(3, std::vector<bool>(4, false));
  for (int j = 0; j < 3; ++j)
    for (int l = j + 1; l < 4; ++l) model->moves_[j][l] = true;
  return model;
}

Expected<std::shared_ptr<RobotModel>> RobotModel::WithSphereYaml(const std::string& yaml_text) const {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    return InvalidArgument(std::string("malformed sphere YAML: ") + e.what());
  }
  YAML::Node spheres = root["collision_spheres"];
  if (!spheres && root["robot_cfg"] && root["robot_cfg"]["kinematics"]) spheres = root["robot_cfg"]["kinematics"]["collision_spheres"];
  if (!spheres) return InvalidArgument("sphere YAML has no collision_spheres (top level or robot_cfg.kinematics)");
  if (spheres.IsScalar()) {
    return InvalidArgument("collision_spheres names another file ('" + spheres.Scalar() + "'): pass that file's contents");
  }
  if (!spheres.IsMap()) return InvalidArgument("collision_spheres must map link names to sphere lists");
  auto model = std::make_shared<RobotModel>(*this);
  model->spheres_.clear();
  try {
    for (const auto& entry : spheres) {
      const std::string link = entry.first.as<std::string>();
      const std::string where = "collision_spheres." + link + " (line " + std::to_string(entry.first.Mark().line + 1) + ")";
      const int index = FindLink(link);
      if (index < 0) return InvalidArgument(where + ": no link '" + link + "' in robot " + name_);
      if (!entry.second.IsSequence()) return InvalidArgument(where + ": expected a list of spheres");
      for (const auto& s : entry.second) {
        const std::string at = "collision_spheres." + link + " line " + std::to_string(s.Mark().line + 1);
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

Expected<std::shared_ptr<RobotModel>> RobotModel::WithFittedSpheres(int max_spheres_per_shape, int* skipped_meshes) const {
  if (max_spheres_per_shape < 1) return InvalidArgument("max_spheres_per_shape must be >= 1");
  auto model = std::make_shared<RobotModel>(*this);
  model->spheres_.clear();
  int skipped = 0;
  for (const Shape& s : shapes_) {
    switch (s.kind) {
      case 0: model->spheres_.push_back({s.link, s.T_link_shape.translation(), s.size.x()}); break;
      case 1: {
        // Split the longest side into m slabs; each slab's circumscribed sphere covers it.
        int axis;
        const double longest = s.size.maxCoeff(&axis);
        Eigen::Vector3d rest = s.size;
        rest[axis] = 0;
        const double other = std::max(rest.maxCoeff(), 1e-9);
        const int m = std::clamp(static_cast<int>(std::ceil(longest / other)), 1, max_spheres_per_shape);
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
        const int m = std::clamp(static_cast<int>(std::ceil(length / (2.0 * std::max(r, 1e-9)))), 1, max_spheres_per_shape);
        const double half = 0.5 * length / m;
        for (int k = 0; k < m; ++k) {
          const Eigen::Vector3d c(0, 0, -0.5 * length + (2 * k + 1) * half);
          model->spheres_.push_back({s.link, s.T_link_shape * c, std::sqrt(r * r + half * half)});
        }
        break;
      }
      default: ++skipped;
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
    if (q[j] < joints_[j].lower - 1e-9 || q[j] > joints_[j].upper + 1e-9) {
      return InvalidArgument("joint " + joints_[j].name + " = " + Num(q[j]) + " is outside [" + Num(joints_[j].lower) +
                             ", " + Num(joints_[j].upper) + "]");
    }
  }
  return Status::Ok();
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
    axis_.push_back(j.axis == Eigen::Vector3d::UnitX() ? 0 : j.axis == Eigen::Vector3d::UnitY() ? 1
                    : j.axis == Eigen::Vector3d::UnitZ() ? 2 : -1);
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
    const double r = (x[i] - k * kPio2Hi) - k * kPio2Lo;  // x = k·π/2 + r, |r| ≤ π/4
    const double r2 = r * r;
    const double sr =
        r + r * r2 * (-1.0 / 6 + r2 * (1.0 / 120 + r2 * (-1.0 / 5040 + r2 * (1.0 / 362880 + r2 * (-1.0 / 39916800 +
            r2 * (1.0 / 6227020800 + r2 * (-1.0 / 1307674368000 + r2 * (1.0 / 355687428096000))))))));
    const double cr =
        1.0 + r2 * (-0.5 + r2 * (1.0 / 24 + r2 * (-1.0 / 720 + r2 * (1.0 / 40320 + r2 * (-1.0 / 3628800 +
            r2 * (1.0 / 479001600 + r2 * (-1.0 / 87178291200 + r2 * (1.0 / 20922789888000))))))));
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

}  // namespace

inline void Kinematics::ComposeFixed(int link, Eigen::Isometry3d* out) const {
  const Link& l = model_->links()[link];
  const Eigen::Matrix4d& P = T_world_link_[l.parent].matrix();
  const FixedFrame& f = fixed_[link];
  if (!f.permutation) {
    // One 4 × 4 product: whole columns of four doubles are SIMD registers (a 3 × 3 block is not),
    // and the last rows (0, 0, 0, 1) multiply to exactly (0, 0, 0, 1).
    out->matrix().noalias() = P * l.T_parent_joint.matrix();
    return;
  }
  // Whole 4-vector columns (their last entries stay 0 and 1).
  const Eigen::Vector3d& t = l.T_parent_joint.translation();
  Eigen::Matrix4d& M = out->matrix();
  M.col(3) = P.col(0) * t.x() + P.col(1) * t.y() + (P.col(2) * t.z() + P.col(3));
  for (int c = 0; c < 3; ++c) M.col(c) = f.sign[c] * P.col(f.perm[c]);
}

void Kinematics::Update(const double* q) {
  const std::vector<Link>& links = model_->links();
  const std::vector<Joint>& joints = model_->joints();
  SinCos(q, static_cast<int>(joints.size()), sin_.data(), cos_.data());
  for (size_t l = 0; l < links.size(); ++l) {
    const Link& link = links[l];
    Eigen::Isometry3d& T = T_world_link_[l];
    if (link.parent < 0) {
      T = Eigen::Isometry3d::Identity();
      continue;
    }
    if (link.joint < 0) {
      ComposeFixed(static_cast<int>(l), &T);
      continue;
    }
    Eigen::Isometry3d& T_joint = T_world_joint_[link.joint];
    ComposeFixed(static_cast<int>(l), &T_joint);
    const Joint& j = joints[link.joint];
    const double v = q[link.joint];
    if (j.type == JointType::kPrismatic) {
      T.linear() = T_joint.linear();
      T.translation().noalias() = T_joint.linear() * (j.axis * v);
      T.translation() += T_joint.translation();
      continue;
    }
    const double c = cos_[link.joint], s = sin_[link.joint];
    const int axis = axis_[link.joint];
    if (axis >= 0) {
      // A rotation about a frame axis mixes only the other two columns (whole 4-vectors: their
      // last entries are 0 and stay 0).
      const int a = (axis + 1) % 3, b = (axis + 2) % 3;
      const Eigen::Matrix4d& R = T_joint.matrix();
      Eigen::Matrix4d& M = T.matrix();
      M.col(axis) = R.col(axis);
      M.col(a) = c * R.col(a) + s * R.col(b);
      M.col(b) = c * R.col(b) - s * R.col(a);
      M.col(3) = R.col(3);
    } else {
      T.translation() = T_joint.translation();
      const auto R = T_joint.linear();
      T.linear().noalias() = R * Eigen::AngleAxisd(v, j.axis).toRotationMatrix();
    }
  }
  // World spheres in single precision: one vectorised 4 × 4 product each.
  for (size_t l = 0; l < links.size(); ++l) {
    T_world_link_f_[l].topRows<3>() = T_world_link_[l].matrix().topRows<3>().cast<float>();
  }
  // Run by run of spheres on one link, that link's pose in registers; the radius added, not stored
  // into the centre's lane (a narrow store into a wide one stalls the next wide load of it).
  Eigen::Vector4f* out = spheres_W_.data();
  const Eigen::Vector4f* centre = centers_L_.data();
  const Eigen::Vector4f* radius = radii_.data();
  for (const SphereRun& run : runs_) {
    const Eigen::Matrix4f T = T_world_link_f_[run.link];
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
      __m512 w = _mm512_fmadd_ps(c0, _mm512_maskz_permute_ps(kAll, c, 0x00), _mm512_maskz_loadu_ps(lanes, radius[i].data()));
      w = _mm512_fmadd_ps(c1, _mm512_maskz_permute_ps(kAll, c, 0x55), w);
      w = _mm512_fmadd_ps(c2, _mm512_maskz_permute_ps(kAll, c, 0xAA), _mm512_add_ps(w, c3));
      _mm512_mask_storeu_ps(out[i].data(), lanes, w);
    }
#endif
    for (; i < run.end; ++i) out[i].noalias() = T * centre[i] + radius[i];
    bounds_W_[run.link].noalias() = T * bound_centers_L_[run.link] + bound_radii_[run.link];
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

}  // namespace clearance::planning
