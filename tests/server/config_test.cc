#include "config.h"

#include <gtest/gtest.h>

#include <fstream>

#include "support/test_support.h"

namespace clearance::server {
namespace {

TEST(DaemonConfig, DefaultsAreValidAndListenOnLoopback) {
  DaemonConfig config;
  EXPECT_TRUE(config.Validate().ok()) << config.Validate().ToString();
  EXPECT_EQ(config.service.listen_address.rfind("127.0.0.1:", 0), 0u);
  EXPECT_EQ(config.service.max_message_bytes, 16 << 20);
}

// Start from valid defaults, break one field per case, check the message names it.
TEST(DaemonConfig, EachInvalidFieldIsNamed) {
  const std::pair<const char*, const char*> cases[] = {
      {"map.voxel_size_m", "0"},
      {"map.voxel_size_m", "-0.1"},
      {"map.scan_queue_capacity", "0"},
      {"map.max_scans_per_update", "0"},
      {"map.max_clear_voxels", "0"},
      {"tsdf.truncation_m", "0"},
      {"tsdf.max_weight", "-1"},
      {"tsdf.decay_factor", "1.5"},
      {"tsdf.threads", "0"},
      {"esdf.max_distance_m", "0"},
      {"esdf.threads", "0"},
      {"mesher.threads", "0"},
      {"service.max_message_bytes", "10"},
      {"service.max_points_per_scan", "0"},
      {"service.autosave_s", "-1"},
      {"service.listen_address", ""},
      {"service.map_directory", ""},
      {"service.max_robot_links", "0"},
      {"service.max_robot_spheres", "0"},
      {"service.max_motion_samples", "0"},
      {"service.max_motion_samples", "2000000000"},
      {"service.max_waypoints", "2"},
      {"service.max_waypoints", "10001"},
      {"tsdf.max_blocks_per_scan", "0"},
  };
  for (const auto& [field, value] : cases) {
    DaemonConfig config;
    ASSERT_TRUE(SetConfigField(field, value, &config).ok()) << field;
    const Status s = config.Validate();
    EXPECT_FALSE(s.ok()) << field << "=" << value;
    EXPECT_NE(s.message().find(std::string(field).substr(std::string(field).find('.') + 1)), std::string::npos)
        << field << ": " << s.message();
  }
  DaemonConfig config;
  config.map.point_cloud_integrator = TsdfIntegratorType::kProjective;
  EXPECT_NE(config.Validate().message().find("point_cloud_integrator"), std::string::npos);
  config = DaemonConfig{};
  config.service.tls_cert_file = "cert.pem";
  EXPECT_NE(config.Validate().message().find("tls_key_file"), std::string::npos);
  config = DaemonConfig{};
  config.service.autosave_s = 5;
  EXPECT_NE(config.Validate().message().find("map_file"), std::string::npos);
  config = DaemonConfig{};
  // Every updater takes edge and frontier sites; the quasi one no returns.
  for (const char* field : {"esdf.edge_sites", "esdf.frontier_sites"}) {
    config = DaemonConfig{};
    ASSERT_TRUE(SetConfigField(field, "true", &config).ok());
    for (EsdfUpdaterType type : {EsdfUpdaterType::kIncremental, EsdfUpdaterType::kBatch, EsdfUpdaterType::kQuasi}) {
      config.map.esdf_updater = type;
      config.map.esdf.return_sites = type != EsdfUpdaterType::kQuasi;  // on by default; quasi takes none
      EXPECT_TRUE(config.Validate().ok()) << field << ": " << config.Validate().ToString();
    }
  }
  // The default (return sites on) names the field to a quasi updater.
  config = DaemonConfig{};
  config.map.esdf_updater = EsdfUpdaterType::kQuasi;
  EXPECT_NE(config.Validate().message().find("esdf.return_sites"), std::string::npos);
  config = DaemonConfig{};
  ASSERT_TRUE(SetConfigField("esdf.return_sites", "true", &config).ok());
  EXPECT_TRUE(config.Validate().ok()) << config.Validate().ToString();
  config.map.esdf_updater = EsdfUpdaterType::kQuasi;
  EXPECT_NE(config.Validate().message().find("esdf.return_sites"), std::string::npos);
  config.map.esdf_updater = EsdfUpdaterType::kBatch;
  EXPECT_TRUE(config.Validate().ok()) << config.Validate().ToString();
}

TEST(DaemonConfig, PrintedConfigReadsBackIdentically) {
  DaemonConfig config;
  config.map.voxel_size_m = 0.02f;
  config.map.esdf_updater = EsdfUpdaterType::kBatch;
  config.map.tsdf.weight_function = WeightFunction::kConstant;
  config.map.tsdf.raycast.anti_grazing = true;
  config.service.map_directory = "/var/lib/clearance maps";
  config.service.autosave_s = 2.5;
  config.service.map_file = "a.db";
  const std::string text = FormatConfig(config);
  const std::string path = testing::TempDir("config") + "/c.yaml";
  std::ofstream(path) << text;
  DaemonConfig read;
  ASSERT_TRUE(LoadConfigFile(path, &read).ok());
  EXPECT_EQ(FormatConfig(read), text);
  EXPECT_EQ(read.map.voxel_size_m, 0.02f);
  EXPECT_EQ(read.map.esdf_updater, EsdfUpdaterType::kBatch);
  EXPECT_EQ(read.service.map_directory, "/var/lib/clearance maps");
}

TEST(DaemonConfig, FileErrorsNameTheFieldAndLine) {
  const std::string dir = testing::TempDir("config");
  DaemonConfig config;
  std::ofstream(dir + "/typo.yaml") << "map:\n  voxel_size_m: 0.1\n  voxel_sise_m: 0.2\n";
  Status s = LoadConfigFile(dir + "/typo.yaml", &config);
  EXPECT_NE(s.message().find("map.voxel_sise_m"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("line 3"), std::string::npos) << s.message();
  std::ofstream(dir + "/bad.yaml") << "esdf:\n  max_distance_m: far\n";
  s = LoadConfigFile(dir + "/bad.yaml", &config);
  EXPECT_NE(s.message().find("esdf.max_distance_m"), std::string::npos) << s.message();
  std::ofstream(dir + "/enum.yaml") << "map:\n  esdf_updater: magic\n";
  s = LoadConfigFile(dir + "/enum.yaml", &config);
  EXPECT_NE(s.message().find("magic"), std::string::npos) << s.message();
  EXPECT_EQ(LoadConfigFile(dir + "/absent.yaml", &config).code(), StatusCode::kNotFound);
  EXPECT_FALSE(SetConfigField("nope.field", "1", &config).ok());
}

// The maps go to the user's state directory by default, never where the daemon happens to start.
TEST(DaemonConfig, MapsGoToTheUsersStateDirectoryByDefault) {
  EXPECT_EQ(DefaultMapDirectory(nullptr, "/home/robot"), "/home/robot/.local/state/clearance/maps");
  EXPECT_EQ(DefaultMapDirectory("/var/state", "/home/robot"), "/var/state/clearance/maps");
  // Not absolute: ignored, as the XDG specification says.
  EXPECT_EQ(DefaultMapDirectory("relative", "/home/robot"), "/home/robot/.local/state/clearance/maps");
  EXPECT_EQ(DefaultMapDirectory(nullptr, nullptr), "");
  EXPECT_EQ(DefaultMapDirectory("", ""), "");
  EXPECT_EQ(DaemonConfig{}.service.map_directory, DefaultMapDirectory());  // what a config starts with
  DaemonConfig config;
  config.service.map_directory = DefaultMapDirectory(nullptr, nullptr);  // no HOME, no XDG_STATE_HOME
  const Status s = config.Validate();
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("--map-dir"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace clearance::server
