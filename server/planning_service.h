#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "clearance/planning/robot_checker.h"
#include "clearance/planning/robot_loader.h"
#include "clearance/v1/planning_service.grpc.pb.h"
#include "config.h"
#include "map_core.h"

namespace clearance::server {

/// A loaded robot under its id. Immutable.
struct ServedRobot : planning::LoadedRobot {
  std::string id;
  std::string request;       // the LoadRobotRequest it was loaded from, serialised
  v1::LoadRobotReply reply;  // what that load answered
};

/// The clearance.v1.PlanningService handlers: robots are loaded once and kept by id; every check,
/// plan and optimisation pins the latest map (ESDF snapshot or occupancy copy) for its whole call
/// and builds a RobotChecker over it. Thread-safe.
class PlanningServiceImpl final : public v1::PlanningService::Service {
 public:
  PlanningServiceImpl(MapCore* core, const ServiceConfig& config, std::string auth_token);

  grpc::Status LoadRobot(grpc::ServerContext*, const v1::LoadRobotRequest*, v1::LoadRobotReply*) override;
  grpc::Status GetRobotSpheres(grpc::ServerContext*, const v1::GetRobotSpheresRequest*,
                               v1::GetRobotSpheresReply*) override;
  grpc::Status CheckStates(grpc::ServerContext*, const v1::CheckStatesRequest*, v1::CheckStatesReply*) override;
  grpc::Status CheckMotions(grpc::ServerContext*, const v1::CheckMotionsRequest*, v1::CheckMotionsReply*) override;
  grpc::Status CheckTrajectory(grpc::ServerContext*, const v1::CheckTrajectoryRequest*,
                               v1::CheckTrajectoryReply*) override;
  grpc::Status Plan(grpc::ServerContext*, const v1::MotionPlanRequest*, v1::MotionPlanResponse*) override;
  grpc::Status Optimize(grpc::ServerContext*, const v1::OptimizeRequest*, v1::OptimizeReply*) override;
  grpc::Status GetLastPlan(grpc::ServerContext*, const v1::GetLastPlanRequest*, v1::LastPlan*) override;

 private:
  // A checker over the pinned map, as the request's options ask.
  struct Bound {
    std::shared_ptr<const ServedRobot> robot;
    std::shared_ptr<const planning::RobotChecker> checker;
    std::shared_ptr<const DistanceField> field;  // the ESDF's (null for the occupancy checker)
    uint64_t map_version{0};
    bool certified{false};  // motions are certified
  };
  Expected<std::shared_ptr<const ServedRobot>> FindRobot(const std::string& id) const;
  // `group`: the checker plans that group of the robot, its other joints at their values in
  // `held` (a whole state of the robot); no group: every joint.
  struct Group {
    std::string name;
    std::vector<double> held;
  };
  Expected<Bound> Bind(const std::string& robot_id, const v1::CheckOptions& options, const std::string& field) const;
  Expected<Bound> Bind(std::shared_ptr<const ServedRobot> robot, const v1::CheckOptions& options,
                       const std::string& field, const Group* group) const;
  // Keeps a successful plan for GetLastPlan: its trajectory and the spheres at each waypoint.
  void RememberPlan(const std::string& robot_id, const planning::RobotChecker& checker,
                    const std::vector<std::vector<double>>& waypoints, const v1::MotionPlanResponse& reply);

  MapCore* core_;
  ServiceConfig config_;
  std::string auth_token_;
  mutable std::mutex mutex_;  // guards robots_
  std::map<std::string, std::shared_ptr<const ServedRobot>> robots_;
  mutable std::mutex last_plan_mutex_;  // guards last_plan_
  v1::LastPlan last_plan_;              // sequence 0 until a Plan succeeds
};

}  // namespace clearance::server
