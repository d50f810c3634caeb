#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "clearance/planning/robot_checker.h"
#include "clearance/v1/planning_service.grpc.pb.h"
#include "config.h"
#include "map_core.h"

namespace clearance::server {

/// A loaded robot: its model and its self-collision pairs. Immutable.
struct LoadedRobot {
  std::string id;
  std::shared_ptr<const planning::RobotModel> model;
  std::shared_ptr<const planning::SelfCollision> self;
};

/// The clearance.v1.PlanningService handlers: robots are loaded once and kept by id; every check,
/// plan and optimisation pins the latest map (ESDF snapshot or occupancy copy) for its whole call
/// and builds a RobotChecker over it. Thread-safe.
class PlanningServiceImpl final : public v1::PlanningService::Service {
 public:
  PlanningServiceImpl(MapCore* core, const ServiceConfig& config, std::string auth_token);

  grpc::Status LoadRobot(grpc::ServerContext*, const v1::LoadRobotRequest*, v1::LoadRobotReply*) override;
  grpc::Status GetRobotSpheres(grpc::ServerContext*, const v1::GetRobotSpheresRequest*, v1::GetRobotSpheresReply*) override;
  grpc::Status CheckStates(grpc::ServerContext*, const v1::CheckStatesRequest*, v1::CheckStatesReply*) override;
  grpc::Status CheckMotions(grpc::ServerContext*, const v1::CheckMotionsRequest*, v1::CheckMotionsReply*) override;
  grpc::Status CheckTrajectory(grpc::ServerContext*, const v1::CheckTrajectoryRequest*, v1::CheckTrajectoryReply*) override;
  grpc::Status Plan(grpc::ServerContext*, const v1::MotionPlanRequest*, v1::MotionPlanResponse*) override;
  grpc::Status Optimize(grpc::ServerContext*, const v1::OptimizeRequest*, v1::OptimizeReply*) override;

 private:
  // A checker over the pinned map, as the request's options ask.
  struct Bound {
    std::shared_ptr<const LoadedRobot> robot;
    std::shared_ptr<const planning::RobotChecker> checker;
    std::shared_ptr<const DistanceField> field;  // the ESDF's (null for the occupancy checker)
    uint64_t map_version{0};
    bool certified{false};                        // motions are certified
  };
  Expected<std::shared_ptr<const LoadedRobot>> FindRobot(const std::string& id) const;
  Expected<Bound> Bind(const std::string& robot_id, const v1::CheckOptions& options, const std::string& field) const;

  MapCore* core_;
  ServiceConfig config_;
  std::string auth_token_;
  mutable std::mutex mutex_;  // guards robots_
  std::map<std::string, std::shared_ptr<const LoadedRobot>> robots_;
};

}  // namespace clearance::server
