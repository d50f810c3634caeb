#pragma once

#include "config.h"

namespace clearance::server {

/// Runs clearanced until SIGINT or SIGTERM: loads service.map_file when it exists, serves
/// MapService, grpc.health.v1.Health and server reflection, autosaves, and on a signal stops
/// taking calls, lets running calls (a save among them) finish, integrates the scans already
/// queued, saves once more when autosave is on, and returns 0. Start-up errors return 1 with a
/// message on stderr. Call with SIGINT and SIGTERM blocked in every thread.
int RunDaemon(const DaemonConfig& config);

}  // namespace clearance::server
