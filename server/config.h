#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "clearance/mapping/status.h"
#include "map_core.h"

namespace clearance::server {

/// Where maps go unless the configuration says otherwise: $XDG_STATE_HOME/clearance/maps, else
/// $HOME/.local/state/clearance/maps (never the directory the daemon happens to start in); empty
/// when neither variable is set. A relative XDG_STATE_HOME is ignored, as the XDG specification
/// says. The two-argument form takes the variables' values (nullptr: unset).
std::string DefaultMapDirectory();
std::string DefaultMapDirectory(const char* xdg_state_home, const char* home);

/// The daemon's service parameters (the map's are MapCoreConfig).
struct ServiceConfig {
  std::string listen_address{"127.0.0.1:50051"};  // host:port; port 0 picks a free one
  std::string tls_cert_file;                      // PEM certificate chain; with tls_key_file enables TLS
  std::string tls_key_file;                       // PEM private key
  std::string auth_token_file;                    // a file holding the bearer token every call must carry; empty = off
  // Largest request or reply; >= 1 MiB. gRPC receives a whole request before any handler can
  // look at its deadline, so this also bounds the work past a deadline (docs/robustness.md).
  int64_t max_message_bytes{16 << 20};
  int64_t max_points_per_scan{5'000'000};    // pixels or points in one scan; >= 1
  int64_t max_queries_per_batch{5'000'000};  // points or spheres in one query; >= 1
  int64_t max_grid_values{64'000'000};       // voxels in one GetEsdfGrid / GetEsdfSlice; >= 1
  int query_threads{2};                      // threads one large QueryDistance/CheckSpheres batch is split over; >= 1
  std::string map_directory{DefaultMapDirectory()};  // SaveMap/LoadMap paths are relative to this
  std::string map_file;                              // loaded at start-up when it exists, and the autosave target
  double autosave_s{0.0};                            // save map_file this often when the map changed; 0 = off; >= 0
  double max_planning_time_s{60.0};                  // the largest planning budget one Plan may ask for; > 0
  int max_robots{32};                      // robots loaded at once (LoadRobot beyond: RESOURCE_EXHAUSTED); >= 1
  int max_robot_links{1024};               // links of one LoadRobot's URDF; >= 1
  int max_robot_spheres{4096};             // collision spheres of one robot (given or fitted); >= 1
  int64_t max_motion_samples{10'000'000};  // states one CheckMotions/CheckTrajectory samples; in [1, 2^30]
  int max_waypoints{10000};                // waypoints of a CheckTrajectory, Optimize seed or optimizer.waypoints; >= 3
  double default_margin_voxels{0.5};       // CheckOptions without margin_m: this × map.voxel_size_m; >= 0
  std::string port_file;                   // when set, the bound port is written here once listening

  Status Validate() const;
};

struct DaemonConfig {
  MapCoreConfig map;
  ServiceConfig service;

  Status Validate() const;
};

/// Reads a YAML file over `config` (keys absent keep their values; unknown keys are errors).
Status LoadConfigFile(const std::string& path, DaemonConfig* config);
/// Sets one field by its dotted name ("esdf.max_distance_m") from text.
Status SetConfigField(const std::string& dotted_name, const std::string& value, DaemonConfig* config);
/// The configuration as YAML, one commented line per field: the same text LoadConfigFile reads.
std::string FormatConfig(const DaemonConfig& config);

}  // namespace clearance::server
