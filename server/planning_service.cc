#include "planning_service.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <limits>
#include <set>
#include <utility>

#include "clearance/mapping/known_obstacles.h"
#include "clearance/planning/batch_checks.h"
#include "clearance/planning/pipeline.h"
#include "convert.h"
#include "map_service.h"

namespace clearance::server {
namespace {

using planning::RobotChecker;
using planning::RobotModel;

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Packed float64 states of `n` joints; every value finite.
Expected<std::vector<double>> StatesFromBytes(const std::string& bytes, const RobotModel& model,
                                              const std::string& field, int64_t max_states,
                                              const char* limit = "service.max_queries_per_batch") {
  const size_t n = static_cast<size_t>(model.num_joints());
  if (n == 0) return FailedPrecondition("robot " + model.name() + " has no joints");
  if (bytes.empty()) return InvalidArgument(field + " is empty");
  if (bytes.size() % (n * sizeof(double)) != 0) {
    return InvalidArgument(field + " holds " + std::to_string(bytes.size()) + " bytes, not a multiple of " +
                           std::to_string(n) + " joints × 8 (robot " + model.name() + ")");
  }
  const size_t count = bytes.size() / (n * sizeof(double));
  if (static_cast<int64_t>(count) > max_states) {
    return ResourceExhausted(field + " holds " + std::to_string(count) + " states, more than " + limit + " = " +
                             std::to_string(max_states));
  }
  std::vector<double> q(count * n);
  std::memcpy(q.data(), bytes.data(), bytes.size());
  for (size_t i = 0; i < q.size(); ++i) {
    if (!std::isfinite(q[i])) {
      return InvalidArgument(field + ": state " + std::to_string(i / n) + ", joint " + model.joints()[i % n].name +
                             " is not finite");
    }
  }
  return q;
}

void AppendDoubles(const double* v, size_t count, std::string* bytes) {
  const size_t at = bytes->size();
  bytes->resize(at + count * sizeof(double));
  std::memcpy(bytes->data() + at, v, count * sizeof(double));
}

// A sensor_msgs/JointState-like message in the robot's joint order, finite and within the limits.
Expected<std::vector<double>> JointStateFromProto(const v1::JointState& js, const RobotModel& model,
                                                  const std::string& field) {
  const int n = model.num_joints();
  if (js.position_size() != n) {
    return InvalidArgument(field + " has " + std::to_string(js.position_size()) + " positions; robot " + model.name() +
                           " has " + std::to_string(n) + " joints");
  }
  if (js.name_size() != 0 && js.name_size() != n) {
    return InvalidArgument(field + " has " + std::to_string(js.name_size()) + " names for " + std::to_string(n) +
                           " positions");
  }
  std::vector<double> q(n, std::numeric_limits<double>::quiet_NaN());
  for (int i = 0; i < n; ++i) {
    int j = i;
    if (js.name_size() != 0) {
      j = model.FindJoint(js.name(i));
      if (j < 0) {
        return InvalidArgument(field + ".name[" + std::to_string(i) + "] '" + js.name(i) +
                               "' is not a joint of robot " + model.name());
      }
      if (!std::isnan(q[j]))
        return InvalidArgument(field + ".name[" + std::to_string(i) + "] '" + js.name(i) + "' repeats");
    }
    const double v = js.position(i);
    const planning::Joint& joint = model.joints()[j];
    if (!std::isfinite(v)) {
      return InvalidArgument(field + ".position[" + std::to_string(i) + "] (joint " + joint.name + ") is not finite");
    }
    if (joint.bounded() && (v < joint.lower - 1e-9 || v > joint.upper + 1e-9)) {
      return InvalidArgument(field + ".position[" + std::to_string(i) + "] (joint " + joint.name + ") = " + Num(v) +
                             " is outside its limits [" + Num(joint.lower) + ", " + Num(joint.upper) + "]");
    }
    q[j] = joint.bounded() ? std::clamp(v, joint.lower, joint.upper) : v;
  }
  return q;
}

// A goal for a planning group (`model`, the group's joints of `full`): a whole state of the robot
// whose joints outside the group stay where they start, or the group's joints alone.
Expected<std::vector<double>> GroupGoalFromProto(const v1::JointState& js, const RobotModel& full,
                                                 const RobotModel& model, const std::vector<double>& start,
                                                 const std::string& group) {
  if (model.num_joints() == full.num_joints() || js.position_size() != full.num_joints()) {
    return JointStateFromProto(js, model, "goal_state");
  }
  CLEARANCE_ASSIGN_OR_RETURN(std::vector<double> whole, JointStateFromProto(js, full, "goal_state"));
  std::vector<double> goal;
  for (int j = 0; j < full.num_joints(); ++j) {
    const bool planned = model.FindJoint(full.joints()[j].name) >= 0;
    if (planned) {
      goal.push_back(whole[j]);
    } else if (std::abs(whole[j] - start[j]) > 1e-9) {
      return InvalidArgument("goal_state moves joint " + full.joints()[j].name + " (from " + Num(start[j]) + " to " +
                             Num(whole[j]) + "), which group '" + group + "' does not plan (name a group that has it)");
    }
  }
  return goal;
}

Expected<planning::OptimizerConfig> OptimizerFromProto(const v1::OptimizerOptions& o, const std::string& field,
                                                       int max_waypoints) {
  planning::OptimizerConfig c;
  if (o.waypoints() > static_cast<uint32_t>(max_waypoints)) {
    return InvalidArgument(field + ".waypoints " + std::to_string(o.waypoints()) +
                           " is more than service.max_waypoints = " + std::to_string(max_waypoints));
  }
  if (o.waypoints() != 0) c.waypoints = static_cast<int>(o.waypoints());
  if (o.smoothness_weight() != 0.0) c.smoothness_weight = o.smoothness_weight();
  if (o.acceleration_weight() != 0.0) c.acceleration_weight = o.acceleration_weight();
  if (o.obstacle_weight() != 0.0) c.obstacle_weight = o.obstacle_weight();
  if (o.epsilon_m() != 0.0) c.epsilon_m = o.epsilon_m();
  if (!o.algorithm().empty()) c.algorithm = o.algorithm();
  if (o.max_iterations() != 0) c.max_iterations = static_cast<int>(std::min<uint32_t>(o.max_iterations(), 1000000));
  if (o.time_limit_s() != 0.0) c.time_limit_s = o.time_limit_s();
  if (Status s = c.Validate(); !s.ok()) return InvalidArgument(field + "." + s.message());
  return c;
}

v1::StateVerdict VerdictToProto(planning::Verdict v) {
  switch (v) {
    case planning::Verdict::kValid:
      return v1::STATE_VERDICT_VALID;
    case planning::Verdict::kOutOfBounds:
      return v1::STATE_VERDICT_OUT_OF_BOUNDS;
    case planning::Verdict::kSelfCollision:
      return v1::STATE_VERDICT_SELF_COLLISION;
    case planning::Verdict::kEnvironment:
      return v1::STATE_VERDICT_ENVIRONMENT;
  }
  return v1::STATE_VERDICT_UNSPECIFIED;
}

v1::PlanErrorCode PlanCodeToProto(planning::PlanCode code) {
  switch (code) {
    case planning::PlanCode::kSuccess:
      return v1::PLAN_ERROR_CODE_SUCCESS;
    case planning::PlanCode::kPlanningFailed:
      return v1::PLAN_ERROR_CODE_PLANNING_FAILED;
    case planning::PlanCode::kTimedOut:
      return v1::PLAN_ERROR_CODE_TIMED_OUT;
    case planning::PlanCode::kStartStateInCollision:
      return v1::PLAN_ERROR_CODE_START_STATE_IN_COLLISION;
    case planning::PlanCode::kGoalInCollision:
      return v1::PLAN_ERROR_CODE_GOAL_IN_COLLISION;
    case planning::PlanCode::kInvalidRobotState:
      return v1::PLAN_ERROR_CODE_INVALID_ROBOT_STATE;
    case planning::PlanCode::kInvalidMotionPlan:
      return v1::PLAN_ERROR_CODE_INVALID_MOTION_PLAN;
  }
  return v1::PLAN_ERROR_CODE_UNSPECIFIED;
}

void TrajectoryToProto(const RobotModel& model, const std::vector<std::vector<double>>& waypoints,
                       const std::vector<double>& times_s, v1::RobotTrajectory* out) {
  for (const planning::Joint& j : model.joints()) out->add_joint_names(j.name);
  out->set_num_waypoints(static_cast<uint32_t>(waypoints.size()));
  for (const auto& w : waypoints) AppendDoubles(w.data(), w.size(), out->mutable_positions_f64());
  AppendDoubles(times_s.data(), times_s.size(), out->mutable_times_from_start_s_f64());
}

void StatsToProto(const planning::OptimizeResult& r, bool used, v1::OptimizeStats* out) {
  out->set_iterations(static_cast<uint32_t>(r.iterations));
  out->set_cost_before(r.cost_before);
  out->set_cost_after(r.cost_after);
  out->set_obstacle_cost_before(r.obstacle_cost_before);
  out->set_obstacle_cost_after(r.obstacle_cost_after);
  out->set_used(used);
}

const char* JointTypeName(planning::JointType t) {
  switch (t) {
    case planning::JointType::kRevolute:
      return "revolute";
    case planning::JointType::kContinuous:
      return "continuous";
    case planning::JointType::kPrismatic:
      return "prismatic";
  }
  return "revolute";
}

bool ValidRobotId(const std::string& id) {
  if (id.empty() || id.size() > 64) return false;
  for (char c : id) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.')) return false;
  }
  return true;
}

// Splits waypoints into states for the checker's helpers.
std::vector<std::vector<double>> Unpack(const std::vector<double>& packed, int n) {
  std::vector<std::vector<double>> out(packed.size() / n);
  for (size_t i = 0; i < out.size(); ++i) out[i].assign(packed.begin() + i * n, packed.begin() + (i + 1) * n);
  return out;
}

// The states a discrete check samples over motions a[i] → b[i] (or consecutive waypoints): refused
// beyond service.max_motion_samples before any is checked.
Status CheckMotionBudget(const RobotChecker& checker, const double* from, const double* to, size_t count,
                         int64_t max_samples, const std::string& what) {
  const double total = planning::MotionBatchSamples(checker, from, to, count);
  if (!(total <= static_cast<double>(max_samples))) {
    return ResourceExhausted(what + " would sample " + Num(total) + " states at options.motion_resolution " +
                             Num(checker.config().motion_resolution) +
                             ", more than service.max_motion_samples = " + std::to_string(max_samples));
  }
  return Status::Ok();
}

}  // namespace

namespace {

constexpr double kDefaultPlanningTimeS = 1.0;  // a Plan request's allowed_planning_time_s of 0

}  // namespace

PlanningServiceImpl::PlanningServiceImpl(MapCore* core, const ServiceConfig& config, std::string auth_token)
    : core_(core), config_(config), auth_token_(std::move(auth_token)) {}

Expected<std::shared_ptr<const ServedRobot>> PlanningServiceImpl::FindRobot(const std::string& id) const {
  if (id.empty()) return InvalidArgument("robot_id is empty (LoadRobot returns one)");
  std::lock_guard<std::mutex> lock(mutex_);
  const auto it = robots_.find(id);
  if (it == robots_.end()) return InvalidArgument("robot_id '" + id + "' is not loaded (call LoadRobot first)");
  return it->second;
}

Expected<PlanningServiceImpl::Bound> PlanningServiceImpl::Bind(const std::string& robot_id,
                                                               const v1::CheckOptions& options,
                                                               const std::string& field) const {
  CLEARANCE_ASSIGN_OR_RETURN(std::shared_ptr<const ServedRobot> robot, FindRobot(robot_id));
  return Bind(std::move(robot), options, field, nullptr);
}

Expected<PlanningServiceImpl::Bound> PlanningServiceImpl::Bind(std::shared_ptr<const ServedRobot> robot,
                                                               const v1::CheckOptions& options,
                                                               const std::string& field, const Group* group) const {
  Bound b;
  b.robot = std::move(robot);
  std::shared_ptr<const RobotModel> model = b.robot->model;
  std::shared_ptr<const planning::SelfCollision> self = b.robot->self;
  if (group != nullptr) {
    CLEARANCE_ASSIGN_OR_RETURN(planning::LoadedRobot planned, planning::ForGroup(*b.robot, group->name, group->held));
    model = std::move(planned.model);
    self = std::move(planned.self);
  }
  planning::CheckerConfig config;
  if (!std::isfinite(options.margin_m()) || options.margin_m() < 0.0) {
    return InvalidArgument(field + ".margin_m must be finite and >= 0, got " + Num(options.margin_m()));
  }
  config.margin_m = options.has_margin_m()
                        ? static_cast<float>(options.margin_m())
                        : static_cast<float>(config_.default_margin_voxels * core_->config().voxel_size_m);
  CLEARANCE_ASSIGN_OR_RETURN(config.unknown,
                             UnknownPolicyFromProto(options.unknown_policy(), field + ".unknown_policy"));
  if (options.motion_resolution() != 0.0) {
    if (!std::isfinite(options.motion_resolution()) || options.motion_resolution() < 1e-5) {
      return InvalidArgument(field + ".motion_resolution must be >= 1e-5 (rad or m), got " +
                             Num(options.motion_resolution()));
    }
    config.motion_resolution = options.motion_resolution();
  }
  std::shared_ptr<const SphereChecker> environment;
  switch (options.checker()) {
    case v1::CHECKER_UNSPECIFIED:
    case v1::CHECKER_ESDF: {
      std::shared_ptr<const MapSnapshot> snapshot = core_->Latest();
      if (snapshot->version < options.min_map_version()) {
        return FailedPrecondition(field + ".min_map_version " + std::to_string(options.min_map_version()) +
                                  " is not reached: the map is at " + std::to_string(snapshot->version));
      }
      b.field = snapshot->field;  // read through the snapshot's compact copy
      b.map_version = snapshot->version;
      environment = std::make_shared<DistanceFieldSphereChecker>(b.field);
      break;
    }
    case v1::CHECKER_OCCUPANCY: {
      CLEARANCE_ASSIGN_OR_RETURN(std::shared_ptr<const OccupancyView> view, core_->LatestOccupancy());
      if (view->map_version < options.min_map_version()) {
        return FailedPrecondition(field + ".min_map_version " + std::to_string(options.min_map_version()) +
                                  " is not reached: the occupancy map is at " + std::to_string(view->map_version));
      }
      b.map_version = view->map_version;
      environment = view->checker;
      break;
    }
    default:
      return InvalidArgument(field + ".checker: unknown Checker value " + std::to_string(options.checker()));
  }
  switch (options.motion_check()) {
    case v1::MOTION_CHECK_UNSPECIFIED:
      b.certified = environment->capabilities().clearance;
      break;
    case v1::MOTION_CHECK_DISCRETE:
      b.certified = false;
      break;
    case v1::MOTION_CHECK_CERTIFIED:
      if (!environment->capabilities().clearance) {
        return InvalidArgument(field +
                               ".motion_check: certified motions need checker ESDF (the occupancy map reports "
                               "no clearances)");
      }
      b.certified = true;
      break;
    default:
      return InvalidArgument(field + ".motion_check: unknown MotionCheck value " +
                             std::to_string(options.motion_check()));
  }
  CLEARANCE_ASSIGN_OR_RETURN(std::shared_ptr<RobotChecker> checker,
                             RobotChecker::Create(std::move(model), std::move(self), environment, config));
  b.checker = std::move(checker);
  return b;
}

grpc::Status PlanningServiceImpl::LoadRobot(grpc::ServerContext* context, const v1::LoadRobotRequest* request,
                                            v1::LoadRobotReply* reply) {
  return ServeRequest(context, auth_token_, "LoadRobot", [&]() -> Status {
    if (!request->robot_id().empty() && !ValidRobotId(request->robot_id())) {
      return InvalidArgument("robot_id '" + request->robot_id() + "' must be 1–64 letters, digits, '_', '-' or '.'");
    }
    // The same description again (a CLI call per plan loads its robot each time): the loaded robot
    // answers, without a second load (and its self-collision sampling).
    std::string serialized = request->SerializeAsString();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const auto& [id, loaded] : robots_) {
        if (loaded->request != serialized) continue;
        *reply = loaded->reply;
        reply->set_unchanged(true);
        return Status::Ok();
      }
    }
    auto robot = std::make_shared<ServedRobot>();
    robot->request = std::move(serialized);
    if (request->has_free_sphere()) {
      if (!request->urdf_xml().empty()) return InvalidArgument("give either urdf_xml or free_sphere, not both");
      const v1::FreeSphereRobot& f = request->free_sphere();
      if (!std::isfinite(f.radius_m()) || !(f.radius_m() > 0.0)) {
        return InvalidArgument("free_sphere.radius_m must be finite and > 0, got " + Num(f.radius_m()));
      }
      if (!f.has_lower_m() || !f.has_upper_m()) return InvalidArgument("free_sphere needs lower_m and upper_m");
      const Eigen::Vector3d lo(f.lower_m().x(), f.lower_m().y(), f.lower_m().z());
      const Eigen::Vector3d hi(f.upper_m().x(), f.upper_m().y(), f.upper_m().z());
      if (!lo.allFinite() || !hi.allFinite() || !(lo.array() < hi.array()).all()) {
        return InvalidArgument("free_sphere: lower_m must be finite and below upper_m on every axis");
      }
      if (!request->sphere_yaml().empty() || !request->srdf_xml().empty()) {
        return InvalidArgument("free_sphere takes no sphere_yaml or srdf_xml");
      }
      auto sphere = RobotModel::FreeSphere(f.radius_m(), lo, hi);
      robot->self = planning::SelfCollision::AllPairs(*sphere);
      robot->model = std::move(sphere);
    } else {
      if (request->urdf_xml().empty()) return InvalidArgument("urdf_xml is empty (or give free_sphere)");
      planning::RobotSpec spec;
      spec.urdf_xml = request->urdf_xml();
      spec.sphere_yaml = request->sphere_yaml();
      spec.srdf_xml = request->srdf_xml();
      if (request->fit_spheres_per_shape() != 0) {
        spec.fit_spheres_per_shape = static_cast<int>(std::min<uint32_t>(request->fit_spheres_per_shape(), 1000));
      }
      spec.max_links = static_cast<size_t>(config_.max_robot_links);
      spec.max_links_name = "service.max_robot_links";
      spec.max_spheres = static_cast<size_t>(config_.max_robot_spheres);
      spec.max_spheres_name = "service.max_robot_spheres";
      CLEARANCE_ASSIGN_OR_RETURN(planning::LoadedRobot loaded, planning::LoadRobot(spec, CallDeadline(context)));
      static_cast<planning::LoadedRobot&>(*robot) = std::move(loaded);
      for (const std::string& w : robot->warnings) reply->add_warnings(w);
    }
    const RobotModel& model = *robot->model;
    robot->id = request->robot_id().empty() ? model.name() : request->robot_id();
    if (!ValidRobotId(robot->id)) {
      std::string id;
      for (char c : model.name()) id += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
      robot->id = id.empty() ? "robot" : id.substr(0, 64);
    }
    reply->set_robot_id(robot->id);
    reply->set_robot_name(model.name());
    for (const planning::Joint& j : model.joints()) {
      v1::JointInfo* info = reply->add_joints();
      info->set_name(j.name);
      info->set_type(JointTypeName(j.type));
      info->set_lower(j.lower);
      info->set_upper(j.upper);
      info->set_max_velocity(j.max_velocity);
    }
    reply->set_sphere_count(static_cast<uint32_t>(model.spheres().size()));
    reply->set_self_collision_pairs(static_cast<uint32_t>(robot->self->sphere_pairs().size()));
    for (const planning::PlanningGroup& g : robot->srdf.groups) {
      v1::PlanningGroupInfo* info = reply->add_groups();
      info->set_name(g.name);
      for (int j : g.joints) info->add_joint_names(model.joints()[j].name);
      for (int l : g.tip_links) info->add_tip_links(model.links()[l].name);
    }
    if (const planning::PlanningGroup* g = robot->srdf.Default()) reply->set_default_group(g->name);
    robot->reply = *reply;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (robots_.count(robot->id) == 0 && robots_.size() >= static_cast<size_t>(config_.max_robots)) {
        return ResourceExhausted(std::to_string(robots_.size()) +
                                 " robots are loaded, service.max_robots = " + std::to_string(config_.max_robots) +
                                 " (load under an existing robot_id to replace one)");
      }
      robots_[robot->id] = robot;
    }
    return Status::Ok();
  });
}

grpc::Status PlanningServiceImpl::GetRobotSpheres(grpc::ServerContext* context,
                                                  const v1::GetRobotSpheresRequest* request,
                                                  v1::GetRobotSpheresReply* reply) {
  return ServeRequest(context, auth_token_, "GetRobotSpheres", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(auto robot, FindRobot(request->robot_id()));
    const RobotModel& model = *robot->model;
    const int64_t per_state = std::max<int64_t>(1, static_cast<int64_t>(model.spheres().size()));
    CLEARANCE_ASSIGN_OR_RETURN(std::vector<double> q, StatesFromBytes(request->states_f64(), model, "states_f64",
                                                                      config_.max_queries_per_batch / per_state,
                                                                      "service.max_queries_per_batch / spheres"));
    const size_t n = static_cast<size_t>(model.num_joints());
    const std::vector<float> spheres = planning::SpheresAtStates(robot->model, q.data(), q.size() / n);
    AppendFloats(spheres.data(), spheres.size(), reply->mutable_spheres_xyzr_f32());
    reply->set_sphere_count(static_cast<uint32_t>(model.spheres().size()));
    for (const planning::LinkSphere& s : model.spheres()) reply->add_sphere_links(model.links()[s.link].name);
    return Status::Ok();
  });
}

grpc::Status PlanningServiceImpl::CheckStates(grpc::ServerContext* context, const v1::CheckStatesRequest* request,
                                              v1::CheckStatesReply* reply) {
  return ServeRequest(context, auth_token_, "CheckStates", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(std::shared_ptr<const ServedRobot> robot, FindRobot(request->robot_id()));
    Group group;
    if (!request->group_name().empty()) {
      group.name = request->group_name();
      if (robot->srdf.Find(group.name) == nullptr) {
        CLEARANCE_RETURN_IF_ERROR(planning::ForGroup(*robot, group.name, {}).status());  // names the groups
      }
      CLEARANCE_ASSIGN_OR_RETURN(group.held, JointStateFromProto(request->held_state(), *robot->model, "held_state"));
    } else if (request->has_held_state()) {
      return InvalidArgument("held_state needs group_name (without one, states hold every joint)");
    }
    CLEARANCE_ASSIGN_OR_RETURN(Bound b,
                               Bind(robot, request->options(), "options", group.name.empty() ? nullptr : &group));
    const RobotModel& model = b.checker->model();
    // Sphere checks are what a batch costs: states × spheres within service.max_queries_per_batch.
    const int64_t per_state = std::max<int64_t>(1, static_cast<int64_t>(model.spheres().size()));
    CLEARANCE_ASSIGN_OR_RETURN(std::vector<double> q, StatesFromBytes(request->states_f64(), model, "states_f64",
                                                                      config_.max_queries_per_batch / per_state,
                                                                      "service.max_queries_per_batch / spheres"));
    const size_t n = static_cast<size_t>(model.num_joints());
    const size_t count = q.size() / n;
    const std::vector<planning::StateReport> reports =
        planning::CheckStateBatch(*b.checker, q.data(), count, config_.query_threads);
    std::string* valid = reply->mutable_valid();
    valid->resize(count);
    uint32_t valid_count = 0;
    for (size_t i = 0; i < count; ++i) {
      (*valid)[i] = reports[i].valid() ? 1 : 0;
      valid_count += reports[i].valid() ? 1 : 0;
      reply->add_verdicts(VerdictToProto(reports[i].verdict));
      AppendFloats(&reports[i].min_clearance_m, 1, reply->mutable_min_clearances_f32());
    }
    reply->set_valid_count(valid_count);
    reply->set_map_version(b.map_version);
    reply->set_margin_m(b.checker->config().margin_m);
    return Status::Ok();
  });
}

grpc::Status PlanningServiceImpl::CheckMotions(grpc::ServerContext* context, const v1::CheckMotionsRequest* request,
                                               v1::CheckMotionsReply* reply) {
  return ServeRequest(context, auth_token_, "CheckMotions", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(Bound b, Bind(request->robot_id(), request->options(), "options"));
    const RobotModel& model = b.checker->model();
    CLEARANCE_ASSIGN_OR_RETURN(
        std::vector<double> from,
        StatesFromBytes(request->from_states_f64(), model, "from_states_f64", config_.max_queries_per_batch));
    CLEARANCE_ASSIGN_OR_RETURN(std::vector<double> to, StatesFromBytes(request->to_states_f64(), model, "to_states_f64",
                                                                       config_.max_queries_per_batch));
    const size_t n = static_cast<size_t>(model.num_joints());
    if (from.size() != to.size()) {
      return InvalidArgument("from_states_f64 holds " + std::to_string(from.size() / n) + " states but to_states_f64 " +
                             std::to_string(to.size() / n));
    }
    const size_t count = from.size() / n;
    CLEARANCE_RETURN_IF_ERROR(
        CheckMotionBudget(*b.checker, from.data(), to.data(), count, config_.max_motion_samples, "CheckMotions"));
    CLEARANCE_ASSIGN_OR_RETURN(
        const std::vector<planning::MotionReport> reports,
        planning::CheckMotionBatch(*b.checker, from.data(), to.data(), count, b.certified, config_.query_threads,
                                   CallDeadline(context), "CheckMotions"));
    std::string* valid = reply->mutable_valid();
    valid->resize(count);
    uint32_t valid_count = 0;
    uint64_t checked = 0;
    for (size_t i = 0; i < count; ++i) {
      (*valid)[i] = reports[i].valid ? 1 : 0;
      valid_count += reports[i].valid ? 1 : 0;
      checked += reports[i].states_checked;
      AppendDoubles(&reports[i].last_valid_fraction, 1, reply->mutable_last_valid_fraction_f64());
    }
    reply->set_valid_count(valid_count);
    reply->set_states_checked(checked);
    reply->set_map_version(b.map_version);
    return Status::Ok();
  });
}

grpc::Status PlanningServiceImpl::CheckTrajectory(grpc::ServerContext* context,
                                                  const v1::CheckTrajectoryRequest* request,
                                                  v1::CheckTrajectoryReply* reply) {
  return ServeRequest(context, auth_token_, "CheckTrajectory", [&]() -> Status {
    CLEARANCE_ASSIGN_OR_RETURN(Bound b, Bind(request->robot_id(), request->options(), "options"));
    const RobotModel& model = b.checker->model();
    CLEARANCE_ASSIGN_OR_RETURN(std::vector<double> q, StatesFromBytes(request->waypoints_f64(), model, "waypoints_f64",
                                                                      config_.max_waypoints, "service.max_waypoints"));
    const size_t n = static_cast<size_t>(model.num_joints());
    const size_t count = q.size() / n;
    // The check, the verdict's search and the clearance each sample every segment once.
    if (count > 1) {
      CLEARANCE_RETURN_IF_ERROR(CheckMotionBudget(*b.checker, q.data(), q.data() + n, count - 1,
                                                  config_.max_motion_samples / 3, "CheckTrajectory"));
    }
    CLEARANCE_ASSIGN_OR_RETURN(
        const planning::TrajectoryReport t,
        planning::CheckTrajectory(*b.checker, q.data(), count, b.certified, CallDeadline(context), "CheckTrajectory"));
    reply->set_valid(t.valid);
    reply->set_first_invalid_index(t.first_invalid);
    reply->set_first_invalid_verdict(VerdictToProto(t.verdict));
    const float least = t.min_clearance_m;
    reply->set_min_clearance_m(least);
    reply->set_map_version(b.map_version);
    return Status::Ok();
  });
}

grpc::Status PlanningServiceImpl::Plan(grpc::ServerContext* context, const v1::MotionPlanRequest* request,
                                       v1::MotionPlanResponse* reply) {
  return ServeHeavyRequest(context, auth_token_, "Plan", [&]() -> Status {
    const auto t0 = std::chrono::steady_clock::now();
    CLEARANCE_ASSIGN_OR_RETURN(std::shared_ptr<const ServedRobot> robot, FindRobot(request->robot_id()));
    const RobotModel& full = *robot->model;
    CLEARANCE_ASSIGN_OR_RETURN(std::vector<double> start,
                               JointStateFromProto(request->start_state(), full, "start_state"));
    Group group{request->group_name(), start};
    if (group.name.empty() && robot->srdf.Default() != nullptr) group.name = robot->srdf.Default()->name;
    CLEARANCE_ASSIGN_OR_RETURN(Bound b,
                               Bind(robot, request->options(), "options", group.name.empty() ? nullptr : &group));
    const RobotModel& model = b.checker->model();
    planning::PlanRequest plan;
    CLEARANCE_ASSIGN_OR_RETURN(plan.goal, GroupGoalFromProto(request->goal_state(), full, model, start, group.name));
    for (const planning::Joint& j : model.joints()) plan.start.push_back(start[full.FindJoint(j.name)]);
    CLEARANCE_ASSIGN_OR_RETURN(planning::PlannerPipeline pipeline, planning::ParsePlannerId(request->planner_id()));
    if (pipeline.chomp && b.field == nullptr) {
      return InvalidArgument("planner_id '" + request->planner_id() +
                             "' needs options.checker ESDF: chomp follows distance gradients, which the occupancy map "
                             "does not have");
    }
    const double budget =
        request->allowed_planning_time_s() == 0.0 ? kDefaultPlanningTimeS : request->allowed_planning_time_s();
    if (!std::isfinite(budget) || budget <= 0.0) {
      return InvalidArgument("allowed_planning_time_s must be > 0, got " + Num(budget));
    }
    if (budget > config_.max_planning_time_s) {
      return InvalidArgument("allowed_planning_time_s " + Num(budget) +
                             " exceeds service.max_planning_time_s = " + Num(config_.max_planning_time_s));
    }
    const double scale = request->max_velocity_scaling_factor() == 0.0 ? 1.0 : request->max_velocity_scaling_factor();
    if (!(scale > 0.0 && scale <= 1.0)) {
      return InvalidArgument("max_velocity_scaling_factor must be in (0, 1], got " + Num(scale));
    }
    CLEARANCE_ASSIGN_OR_RETURN(planning::OptimizerConfig optimizer,
                               OptimizerFromProto(request->optimizer(), "optimizer", config_.max_waypoints));
    plan.deadline = CallDeadline(context);
    // The budget never outlives the caller's deadline.
    const double until_deadline_s =
        std::chrono::duration<double>(context->deadline() - std::chrono::system_clock::now()).count();
    // The budget is the whole call's: what was spent before the search (binding the map, which may
    // build its query copy) comes out of it.
    plan.time_limit_s = std::max(0.001, std::min(budget - MsSince(t0) / 1000.0, until_deadline_s - 0.05));
    plan.planner = pipeline.ompl.empty() ? "RRTConnect" : pipeline.ompl;
    plan.simplify = !request->skip_simplification();
    plan.certified_motions = b.certified;
    plan.velocity_scale = scale;
    if (!(request->planner_range() >= 0.0) || !std::isfinite(request->planner_range())) {
      return InvalidArgument("planner_range must be finite and >= 0, got " + Num(request->planner_range()));
    }
    plan.range = request->planner_range();
    plan.seed = request->seed();
    plan.escape_endpoints = !request->has_escape_endpoints() || request->escape_endpoints();
    if (request->has_escape_max_depth_m()) {
      const double depth = request->escape_max_depth_m();
      if (!(depth >= 0.0) || !std::isfinite(depth)) {
        return InvalidArgument("escape_max_depth_m must be finite and >= 0, got " + Num(depth));
      }
      plan.escape.max_depth_m = static_cast<float>(depth);
    }
    if (!(request->preferred_margin_m() >= 0.0) || !std::isfinite(request->preferred_margin_m())) {
      return InvalidArgument("preferred_margin_m must be finite and >= 0, got " + Num(request->preferred_margin_m()));
    }
    if (request->preferred_margin_m() > 0.0 && pipeline.ompl.empty()) {
      return InvalidArgument(
          "preferred_margin_m applies to an OMPL search: planner_id 'chomp' has none (use "
          "RRTConnect+chomp)");
    }
    plan.preferred_margin_m = request->preferred_margin_m();
    plan.preferred_fraction = request->preferred_fraction() == 0.0 ? 0.5 : request->preferred_fraction();
    if (!(plan.preferred_fraction > 0.0 && plan.preferred_fraction < 1.0)) {
      return InvalidArgument("preferred_fraction must be in (0, 1), got " + Num(request->preferred_fraction()));
    }

    if (Status s = plan.Validate(model); !s.ok()) return InvalidArgument(s.message());
    planning::PipelineResult result = planning::PlanPipeline(b.checker, b.field, pipeline, plan, optimizer);
    const planning::PlanResult& r = result.plan;
    reply->set_error_code(PlanCodeToProto(r.code));
    reply->set_error_code_name(planning::PlanCodeName(r.code));
    std::string message = r.message;
    if (r.ok() && result.optimize_ran && !result.optimize_used) {
      message = "chomp's trajectory was not used: " + result.optimize_note;
    }
    reply->set_message(message);
    if (r.ok()) {
      TrajectoryToProto(model, r.waypoints, r.times_s, reply->mutable_trajectory());
      reply->set_path_length(r.path_length);
      reply->set_start_escape_waypoints(static_cast<uint32_t>(r.start_escape));
      reply->set_goal_escape_waypoints(static_cast<uint32_t>(r.goal_escape));
      reply->set_detoured_segments(static_cast<uint32_t>(r.detoured_segments));
      reply->set_margin_m(r.margin_m);
      CLEARANCE_ASSIGN_OR_RETURN(const float least, planning::MinClearanceAlongPath(
                                                        *b.checker, r.waypoints, b.checker->config().motion_resolution,
                                                        plan.deadline, "Plan"));
      reply->set_min_clearance_m(least);
    }
    auto stage = [&](const char* name, double ms) {
      v1::StageTiming* t = reply->add_stages();
      t->set_stage(name);
      t->set_ms(ms);
    };
    if (!pipeline.ompl.empty()) {
      stage("plan", r.planning_ms);
      stage("simplify", r.simplify_ms);
    }
    if (result.optimize_ran) {
      stage("optimize", result.optimize.optimize_ms);
      StatsToProto(result.optimize, result.optimize_used, reply->mutable_optimize());
    }
    reply->set_state_checks(r.state_checks);
    reply->set_map_version(b.map_version);
    reply->set_planner_id(pipeline.ompl.empty() ? "chomp"
                                                : (pipeline.chomp ? pipeline.ompl + "+chomp" : pipeline.ompl));
    reply->set_planning_time_s(MsSince(t0) / 1000.0);
    if (r.ok()) RememberPlan(robot->id, *b.checker, r.waypoints, *reply);
    return Status::Ok();
  });
}

void PlanningServiceImpl::RememberPlan(const std::string& robot_id, const planning::RobotChecker& checker,
                                       const std::vector<std::vector<double>>& waypoints,
                                       const v1::MotionPlanResponse& reply) {
  v1::LastPlan plan;
  plan.set_robot_id(robot_id);
  plan.set_planner_id(reply.planner_id());
  plan.set_map_version(reply.map_version());
  plan.set_min_clearance_m(reply.min_clearance_m());
  *plan.mutable_trajectory() = reply.trajectory();
  // Waypoints are bounded by service.max_waypoints, spheres by the robot's load limits.
  const std::vector<float> spheres = planning::SpheresAtStates(checker.shared_model(), waypoints);
  AppendFloats(spheres.data(), spheres.size(), plan.mutable_spheres_xyzr_f32());
  plan.set_sphere_count(static_cast<uint32_t>(checker.model().spheres().size()));
  std::lock_guard<std::mutex> lock(last_plan_mutex_);
  plan.set_sequence(last_plan_.sequence() + 1);
  last_plan_ = std::move(plan);
}

grpc::Status PlanningServiceImpl::GetLastPlan(grpc::ServerContext* context, const v1::GetLastPlanRequest*,
                                              v1::LastPlan* reply) {
  return ServeRequest(context, auth_token_, "GetLastPlan", [&]() -> Status {
    std::lock_guard<std::mutex> lock(last_plan_mutex_);
    *reply = last_plan_;
    return Status::Ok();
  });
}

grpc::Status PlanningServiceImpl::Optimize(grpc::ServerContext* context, const v1::OptimizeRequest* request,
                                           v1::OptimizeReply* reply) {
  return ServeHeavyRequest(context, auth_token_, "Optimize", [&]() -> Status {
    const auto t0 = std::chrono::steady_clock::now();
    CLEARANCE_ASSIGN_OR_RETURN(Bound b, Bind(request->robot_id(), request->options(), "options"));
    if (b.field == nullptr) {
      return InvalidArgument("options.checker: Optimize needs the ESDF (the occupancy map has no distance gradients)");
    }
    const RobotModel& model = b.checker->model();
    CLEARANCE_ASSIGN_OR_RETURN(
        std::vector<double> packed,
        StatesFromBytes(request->seed_f64(), model, "seed_f64", config_.max_waypoints, "service.max_waypoints"));
    const int n = model.num_joints();
    std::vector<std::vector<double>> seed = Unpack(packed, n);
    if (seed.size() < 2) return InvalidArgument("seed_f64 holds one state; it needs a start and a goal at least");
    for (size_t i = 0; i < seed.size(); ++i) {
      if (Status s = model.CheckJoints(seed[i].data(), n); !s.ok()) {
        return InvalidArgument("seed_f64: state " + std::to_string(i) + ": " + s.message());
      }
    }
    CLEARANCE_ASSIGN_OR_RETURN(planning::OptimizerConfig optimizer,
                               OptimizerFromProto(request->optimizer(), "optimizer", config_.max_waypoints));
    if (optimizer.time_limit_s > config_.max_planning_time_s) {
      return InvalidArgument("optimizer.time_limit_s exceeds service.max_planning_time_s = " +
                             Num(config_.max_planning_time_s));
    }
    const Deadline deadline = CallDeadline(context);
    // As for Plan: the time limit is the whole call's.
    optimizer.time_limit_s = std::max(0.001, optimizer.time_limit_s - MsSince(t0) / 1000.0);
    planning::OptimizeResult r = planning::Optimize(b.checker, b.field, seed, optimizer, deadline);
    CLEARANCE_RETURN_IF_ERROR(r.status);
    bool valid = r.valid;
    if (valid && b.certified) valid = planning::MotionsCertified(*b.checker, r.waypoints, deadline);
    TrajectoryToProto(model, r.waypoints, planning::TimeParameterize(model, r.waypoints, 1.0),
                      reply->mutable_trajectory());
    reply->set_valid(valid);
    StatsToProto(r, valid, reply->mutable_stats());
    reply->set_min_clearance_m(r.min_clearance_m);
    reply->set_optimize_ms(r.optimize_ms);
    reply->set_map_version(b.map_version);
    return Status::Ok();
  });
}

}  // namespace clearance::server
