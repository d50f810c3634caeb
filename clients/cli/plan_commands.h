#pragma once

// `clearance plan` and `clearance check`: robots, plans and checks through the PlanningService.

#include <map>
#include <string>

#include "clearance/client/client.h"

namespace clearance::cli {

/// The usage lines of both commands (part of `clearance --help`).
extern const char* const kPlanUsage;
/// The valued options they add to the command line, null-terminated.
extern const char* const kPlanOptions[];

int PlanCommand(client::Client& client, std::map<std::string, std::string>& opts);
int CheckCommand(client::Client& client, std::map<std::string, std::string>& opts);

}  // namespace clearance::cli
