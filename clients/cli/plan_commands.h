#pragma once

// `clearance plan` and `clearance check`: robots, plans and checks through the PlanningService.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "clearance/client/client.h"

namespace CLI {
class App;
}

namespace clearance::cli {

/// Which robot a command loads: a URDF (with its spheres and SRDF), or a flying sphere.
struct RobotOptions {
  std::string urdf, spheres, srdf, robot_id, group;
  std::optional<double> free_sphere_m;  // a flying sphere of this radius ...
  std::vector<double> bounds_m;         // ... within X0,Y0,Z0,X1,Y1,Z1
};

/// Which checker answers, what unknown space counts as, the clearance kept.
struct CheckerOptions {
  std::string checker{"esdf"};
  std::string unknown{"occupied"};
  std::optional<double> margin_m;  // absent: the service's default
};

struct PlanOptions {
  RobotOptions robot;
  CheckerOptions check;
  std::vector<double> start, goal;
  std::string planner{"RRTConnect"};
  std::optional<double> time_s, range, escape_depth_m, preferred_margin_m, preferred_fraction;
  std::optional<uint64_t> seed;
  bool no_escape_endpoints{false};
  std::string out;
};

struct CheckOptions {
  RobotOptions robot;
  CheckerOptions check;
  std::string states, states_file;
  std::optional<long> random;
  bool trajectory{false}, compare{false};
};

/// Registers `plan` and `check` on the command line; each fills its options when given.
CLI::App* AddPlanCommand(CLI::App* app, PlanOptions* options);
CLI::App* AddCheckCommand(CLI::App* app, CheckOptions* options);

int PlanCommand(client::Client& client, const PlanOptions& options);
int CheckCommand(client::Client& client, const CheckOptions& options);

}  // namespace clearance::cli
