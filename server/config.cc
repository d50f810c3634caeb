#include "config.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <functional>
#include <map>
#include <set>
#include <sstream>

#include "clearance/planning/optimizer.h"

namespace clearance::server {
namespace {

// Text ↔ field, one overload per field type.
// The shortest text that reads back as the same value.
template <typename T>
std::string FormatReal(T v, int max_digits) {
  char b[64];
  for (int digits = 6; digits <= max_digits; ++digits) {
    std::snprintf(b, sizeof(b), "%.*g", digits, static_cast<double>(v));
    if (static_cast<T>(std::strtod(b, nullptr)) == v) break;
  }
  return b;
}
std::string Format(float v) { return FormatReal(v, 9); }
std::string Format(double v) { return FormatReal(v, 17); }
std::string Format(int v) { return std::to_string(v); }
std::string Format(int64_t v) { return std::to_string(v); }
std::string Format(size_t v) { return std::to_string(v); }
std::string Format(bool v) { return v ? "true" : "false"; }
std::string Format(const std::string& v) {
  YAML::Emitter e;
  e << YAML::DoubleQuoted << v;
  return e.c_str();
}
std::string Format(TsdfIntegratorType v) { return std::string(TsdfIntegratorTypeName(v)); }
std::string Format(WeightFunction v) { return std::string(WeightFunctionName(v)); }
std::string Format(EsdfUpdaterType v) { return std::string(EsdfUpdaterTypeName(v)); }
std::string Format(QueueFullPolicy v) { return std::string(QueueFullPolicyName(v)); }

Status Parse(const std::string& s, double* out) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !std::isfinite(v))
    return InvalidArgument("expected a finite number, got '" + s + "'");
  *out = v;
  return Status::Ok();
}
Status Parse(const std::string& s, float* out) {
  double v;
  CLEARANCE_RETURN_IF_ERROR(Parse(s, &v));
  *out = static_cast<float>(v);
  return Status::Ok();
}
Status Parse(const std::string& s, int64_t* out) {
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0' || errno != 0) return InvalidArgument("expected an integer, got '" + s + "'");
  *out = v;
  return Status::Ok();
}
Status Parse(const std::string& s, int* out) {
  int64_t v;
  CLEARANCE_RETURN_IF_ERROR(Parse(s, &v));
  if (v < INT32_MIN || v > INT32_MAX) return InvalidArgument("integer out of range: '" + s + "'");
  *out = static_cast<int>(v);
  return Status::Ok();
}
Status Parse(const std::string& s, size_t* out) {
  int64_t v;
  CLEARANCE_RETURN_IF_ERROR(Parse(s, &v));
  if (v < 0) return InvalidArgument("expected a non-negative integer, got '" + s + "'");
  *out = static_cast<size_t>(v);
  return Status::Ok();
}
Status Parse(const std::string& s, bool* out) {
  if (s == "true" || s == "1" || s == "yes" || s == "on") return *out = true, Status::Ok();
  if (s == "false" || s == "0" || s == "no" || s == "off") return *out = false, Status::Ok();
  return InvalidArgument("expected true or false, got '" + s + "'");
}
Status Parse(const std::string& s, std::string* out) {
  *out = s;
  return Status::Ok();
}
template <typename E, typename F>
Status ParseEnum(const std::string& s, E* out, F&& parse) {
  Expected<E> v = parse(s);
  if (!v.has_value()) return v.error();
  *out = *v;
  return Status::Ok();
}
Status Parse(const std::string& s, TsdfIntegratorType* out) { return ParseEnum(s, out, ParseTsdfIntegratorType); }
Status Parse(const std::string& s, WeightFunction* out) { return ParseEnum(s, out, ParseWeightFunction); }
Status Parse(const std::string& s, EsdfUpdaterType* out) { return ParseEnum(s, out, ParseEsdfUpdaterType); }
Status Parse(const std::string& s, QueueFullPolicy* out) { return ParseEnum(s, out, ParseQueueFullPolicy); }

// Every configurable field, listed once: section, name, the field, its meaning.
template <typename Config, typename V>
void VisitFields(Config& c, V&& v) {
  v("map", "voxel_size_m", c.map.voxel_size_m, "voxel edge, metres; > 0");
  v("map", "depth_integrator", c.map.depth_integrator, "projective | merged | simple | fast");
  v("map", "point_cloud_integrator", c.map.point_cloud_integrator, "merged | simple | fast");
  v("map", "esdf_updater", c.map.esdf_updater, "incremental | batch | quasi");
  v("map", "scan_queue_capacity", c.map.scan_queue_capacity, "scans waiting at most; >= 1");
  v("map", "queue_full_policy", c.map.queue_full_policy, "reject (RESOURCE_EXHAUSTED) | drop_oldest (counted)");
  v("map", "max_scans_per_update", c.map.max_scans_per_update, "queued scans fused per ESDF update; >= 1");
  v("map", "max_clear_voxels", c.map.max_clear_voxels, "ClearRegion to free: largest region, voxels; >= 1");
  v("map", "occupancy_enabled", c.map.occupancy_enabled, "also keep an OctoMap of the same scans (checker: occupancy)");
  v("occupancy", "resolution_m", c.map.occupancy.resolution_m, "OctoMap leaf size; 0 = map.voxel_size_m");
  v("occupancy", "max_range_m", c.map.occupancy.max_range_m, "rays are cut here; > 0");
  v("occupancy", "prob_hit", c.map.occupancy.prob_hit, "P(occupied | hit); in (0.5, 1)");
  v("occupancy", "prob_miss", c.map.occupancy.prob_miss, "P(occupied | pass-through); in (0, 0.5)");
  v("occupancy", "discretize", c.map.occupancy.discretize, "OctoMap's discretised insertion (faster, approximate)");
  v("tsdf", "truncation_m", c.map.tsdf.truncation_m, "truncation distance; > 0");
  v("tsdf", "max_weight", c.map.tsdf.max_weight, "running weight cap; > 0");
  v("tsdf", "weight_function", c.map.tsdf.weight_function, "constant | inverse_square | projected_area");
  v("tsdf", "weight_dropoff", c.map.tsdf.weight_dropoff, "weights fall behind surfaces");
  v("tsdf", "dropoff_epsilon_m", c.map.tsdf.dropoff_epsilon_m, "drop-off start behind the surface; in (0, truncation)");
  v("tsdf", "use_confidence", c.map.tsdf.use_confidence, "scale weights by per-point confidence");
  v("tsdf", "min_ray_length_m", c.map.tsdf.min_ray_length_m, "closer returns are skipped; >= 0");
  v("tsdf", "max_ray_length_m", c.map.tsdf.max_ray_length_m, "farther returns are skipped; > min_ray_length_m");
  v("tsdf", "voxel_carving", c.map.tsdf.voxel_carving, "update free space between sensor and surface");
  v("tsdf", "clear_invalid_returns", c.map.tsdf.clear_invalid_returns, "invalid/far returns clear free space");
  v("tsdf", "clearing_distance_m", c.map.tsdf.clearing_distance_m, "how far such rays clear; > 0");
  v("tsdf", "anti_grazing", c.map.tsdf.raycast.anti_grazing, "raycasting: keep this scan's surface voxels");
  v("tsdf", "decay_factor", c.map.tsdf.decay_factor, "weights multiplied by this per scan; (0, 1]");
  v("tsdf", "min_weight", c.map.tsdf.min_weight, "lighter voxels are unobserved; >= 0");
  v("tsdf", "start_voxel_subsampling", c.map.tsdf.raycast.start_voxel_subsampling, "fast integrator start grid; >= 1");
  v("tsdf", "threads", c.map.tsdf.threads, "integration threads (default: one per core, at most 4); >= 1");
  v("tsdf", "max_blocks_per_scan", c.map.tsdf.max_blocks_per_scan,
    "a scan whose frustum could touch more blocks is refused; >= 1");
  v("esdf", "max_distance_m", c.map.esdf.max_distance_m, "distances saturate here; > 0");
  v("esdf", "min_weight", c.map.esdf.min_weight, "TSDF voxels lighter than this are unobserved; > 0");
  v("esdf", "threads", c.map.esdf.threads, "update threads (default: one per core, at most 4); >= 1");
  v("esdf", "max_dense_voxels", c.map.esdf.batch.max_dense_voxels, "batch: largest dense grid; > 0");
  v("esdf", "sweep_updates", c.map.esdf.incremental.sweep_updates,
    "incremental, while scans wait: sites that went are removed together every N updates; >= 1");
  v("esdf", "edge_sites", c.map.esdf.edge_sites, "sites at box edges and corners");
  v("esdf", "frontier_sites", c.map.esdf.frontier_sites,
    "unobserved space counts as surface: a sphere clear by the field is clear of it");
  v("esdf", "return_sites", c.map.esdf.return_sites,
    "batch, incremental: the scans' measured returns are sites too (past turned corners and rims)");
  v("mesher", "min_weight", c.map.mesher.min_weight, "cubes meshed when all corners weigh this; > 0");
  v("mesher", "threads", c.map.mesher.threads, "meshing threads; >= 1");
  v("service", "listen_address", c.service.listen_address, "host:port; loopback by default; port 0 = any free");
  v("service", "tls_cert_file", c.service.tls_cert_file, "PEM certificate chain; with tls_key_file enables TLS");
  v("service", "tls_key_file", c.service.tls_key_file, "PEM private key");
  v("service", "auth_token_file", c.service.auth_token_file, "bearer token file; empty = no authentication");
  v("service", "max_message_bytes", c.service.max_message_bytes, "largest message; >= 1048576");
  v("service", "max_points_per_scan", c.service.max_points_per_scan, "pixels or points per scan; >= 1");
  v("service", "max_queries_per_batch", c.service.max_queries_per_batch, "points or spheres per query; >= 1");
  v("service", "max_grid_values", c.service.max_grid_values, "values per GetEsdfGrid/GetEsdfSlice; >= 1");
  v("service", "query_threads", c.service.query_threads, "threads a large query batch is split over; >= 1");
  v("service", "map_directory", c.service.map_directory,
    "SaveMap/LoadMap paths are confined to this directory (default: $XDG_STATE_HOME/clearance/maps or "
    "~/.local/state/clearance/maps)");
  v("service", "map_file", c.service.map_file, "loaded at start-up when present; autosave target");
  v("service", "autosave_s", c.service.autosave_s, "autosave period, seconds; 0 = off");
  v("service", "max_planning_time_s", c.service.max_planning_time_s, "largest Plan budget, seconds; > 0");
  v("service", "max_robots", c.service.max_robots, "robots loaded at once; >= 1");
  v("service", "max_robot_links", c.service.max_robot_links, "links of one robot's URDF; >= 1");
  v("service", "max_robot_spheres", c.service.max_robot_spheres, "collision spheres of one robot; >= 1");
  v("service", "max_motion_samples", c.service.max_motion_samples,
    "states one CheckMotions/CheckTrajectory may sample; in [1, 1073741824]");
  v("service", "max_waypoints", c.service.max_waypoints,
    "waypoints per trajectory, seed or optimisation; in [3, 10000]");
  v("service", "default_margin_voxels", c.service.default_margin_voxels,
    "checks and plans without a margin: this many voxels of clearance; >= 0");
  v("service", "port_file", c.service.port_file, "write the bound port here once listening");
}

}  // namespace

std::string DefaultMapDirectory(const char* xdg_state_home, const char* home) {
  if (xdg_state_home != nullptr && xdg_state_home[0] == '/') return std::string(xdg_state_home) + "/clearance/maps";
  if (home != nullptr && home[0] != '\0') return std::string(home) + "/.local/state/clearance/maps";
  return "";
}

std::string DefaultMapDirectory() { return DefaultMapDirectory(std::getenv("XDG_STATE_HOME"), std::getenv("HOME")); }

Status ServiceConfig::Validate() const {
  if (listen_address.empty()) return InvalidArgument("service.listen_address is empty");
  if (tls_cert_file.empty() != tls_key_file.empty()) {
    return InvalidArgument("service.tls_cert_file and service.tls_key_file must be given together");
  }
  if (max_message_bytes < (1 << 20)) {
    return InvalidArgument("service.max_message_bytes must be >= 1048576, got " + std::to_string(max_message_bytes));
  }
  if (max_message_bytes > INT32_MAX) {
    return InvalidArgument("service.max_message_bytes must be <= 2147483647, got " + std::to_string(max_message_bytes));
  }
  if (max_points_per_scan < 1) return InvalidArgument("service.max_points_per_scan must be >= 1");
  if (max_queries_per_batch < 1) return InvalidArgument("service.max_queries_per_batch must be >= 1");
  if (max_grid_values < 1) return InvalidArgument("service.max_grid_values must be >= 1");
  if (query_threads < 1)
    return InvalidArgument("service.query_threads must be >= 1, got " + std::to_string(query_threads));
  if (map_directory.empty()) {
    return InvalidArgument(
        "service.map_directory is empty: give --map-dir DIR (the default, $XDG_STATE_HOME/clearance/maps or "
        "$HOME/.local/state/clearance/maps, needs one of those variables)");
  }
  if (!std::isfinite(autosave_s) || autosave_s < 0.0) {
    return InvalidArgument("service.autosave_s must be >= 0, got " + std::to_string(autosave_s));
  }
  if (!std::isfinite(max_planning_time_s) || !(max_planning_time_s > 0.0)) {
    return InvalidArgument("service.max_planning_time_s must be > 0, got " + std::to_string(max_planning_time_s));
  }
  if (max_robots < 1) return InvalidArgument("service.max_robots must be >= 1, got " + std::to_string(max_robots));
  if (max_robot_links < 1)
    return InvalidArgument("service.max_robot_links must be >= 1, got " + std::to_string(max_robot_links));
  if (max_robot_spheres < 1) {
    return InvalidArgument("service.max_robot_spheres must be >= 1, got " + std::to_string(max_robot_spheres));
  }
  if (max_motion_samples < 1 || max_motion_samples > (int64_t{1} << 30)) {
    return InvalidArgument("service.max_motion_samples must be in [1, 1073741824], got " +
                           std::to_string(max_motion_samples));
  }
  if (!(default_margin_voxels >= 0.0) || !std::isfinite(default_margin_voxels)) {
    return InvalidArgument("service.default_margin_voxels must be finite and >= 0, got " +
                           std::to_string(default_margin_voxels));
  }
  if (max_waypoints < 3 || max_waypoints > planning::OptimizerConfig::kMaxWaypoints) {
    return InvalidArgument("service.max_waypoints must be in [3, " +
                           std::to_string(planning::OptimizerConfig::kMaxWaypoints) + "], got " +
                           std::to_string(max_waypoints));
  }
  if (autosave_s > 0.0 && map_file.empty()) return InvalidArgument("service.autosave_s needs service.map_file");
  return Status::Ok();
}

Status DaemonConfig::Validate() const {
  CLEARANCE_RETURN_IF_ERROR(map.Validate());
  return service.Validate();
}

Status SetConfigField(const std::string& dotted, const std::string& value, DaemonConfig* config) {
  Status result = InvalidArgument("unknown configuration field '" + dotted + "' (see clearanced --print-config)");
  VisitFields(*config, [&](const char* section, const char* name, auto& field, const char*) {
    if (dotted != std::string(section) + "." + name) return;
    Status s = Parse(value, &field);
    result = s.ok() ? Status::Ok() : InvalidArgument(dotted + ": " + s.message());
  });
  return result;
}

Status LoadConfigFile(const std::string& path, DaemonConfig* config) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return NotFound("cannot read config file " + path);
  } catch (const YAML::Exception& e) {
    return InvalidArgument("config file " + path + ": " + e.what());
  }
  if (root.IsNull()) return Status::Ok();
  if (!root.IsMap())
    return InvalidArgument("config file " + path + ": expected sections (map, tsdf, esdf, mesher, service)");
  std::set<std::string> known;
  VisitFields(*config, [&](const char* section, const char* name, auto&, const char*) {
    known.insert(std::string(section) + "." + name);
  });
  try {
    for (const auto& section : root) {
      const std::string section_name = section.first.as<std::string>();
      if (!section.second.IsMap()) {
        return InvalidArgument("config file " + path + ": section '" + section_name + "' must be a map of fields");
      }
      for (const auto& field : section.second) {
        const std::string dotted = section_name + "." + field.first.as<std::string>();
        if (!known.contains(dotted)) {
          return InvalidArgument("config file " + path + ": unknown field '" + dotted + "' (line " +
                                 std::to_string(field.first.Mark().line + 1) + ")");
        }
        if (!field.second.IsScalar()) {
          return InvalidArgument("config file " + path + ": " + dotted + " must be a single value");
        }
        Status s = SetConfigField(dotted, field.second.Scalar(), config);
        if (!s.ok()) {
          return InvalidArgument("config file " + path + " line " + std::to_string(field.second.Mark().line + 1) +
                                 ": " + s.message());
        }
      }
    }
  } catch (const YAML::Exception& e) {
    return InvalidArgument("config file " + path + ": " + e.what());
  }
  return Status::Ok();
}

std::string FormatConfig(const DaemonConfig& config) {
  std::ostringstream out;
  std::string current;
  VisitFields(config, [&](const char* section, const char* name, const auto& field, const char* help) {
    if (current != section) {
      out << section << ":\n";
      current = section;
    }
    out << "  " << name << ": " << Format(field) << "  # " << help << "\n";
  });
  return out.str();
}

}  // namespace clearance::server
