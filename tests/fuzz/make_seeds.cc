// Writes a small valid input for every fuzz target into DIR/<target>/, so that the fuzzers start
// from inputs that reach deep into each decoder. Usage: clearance-fuzz-seeds DIR
#include <archive.h>
#include <archive_entry.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "clearance/mapping/io/map_file.h"
#include "clearance/mapping/io/ply.h"
#include "clearance/mapping/io/png.h"
#include "clearance/mapping/scene.h"
#include "clearance/mapping/tsdf_integrator.h"
#include "clearance/mapping/esdf_integrator.h"
#include "clearance/v1/planning_service.pb.h"
#include "convert.h"
#include "fuzz_input.h"

namespace fs = std::filesystem;
using namespace clearance;

namespace {

void Write(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string Read(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::string Tar(const std::vector<std::pair<std::string, std::string>>& files) {
  std::vector<char> buffer(1 << 20);
  size_t used = 0;
  archive* a = archive_write_new();
  archive_write_set_format_pax_restricted(a);
  archive_write_open_memory(a, buffer.data(), buffer.size(), &used);
  for (const auto& [name, text] : files) {
    archive_entry* e = archive_entry_new();
    archive_entry_set_pathname(e, name.c_str());
    archive_entry_set_size(e, static_cast<la_int64_t>(text.size()));
    archive_entry_set_filetype(e, AE_IFREG);
    archive_entry_set_perm(e, 0644);
    archive_write_header(a, e);
    archive_write_data(a, text.data(), text.size());
    archive_entry_free(e);
  }
  archive_write_close(a);
  archive_write_free(a);
  return std::string(buffer.data(), used);
}

template <typename Request>
void Rpc(const fs::path& dir, int index, const Request& request) {
  Write(dir / "rpc" / ("seed" + std::to_string(index)),
        std::string(1, static_cast<char>(index)) + request.SerializeAsString());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: clearance-fuzz-seeds DIR\n");
    return 2;
  }
  const fs::path dir = argv[1];
  const std::string scratch = (dir / "scratch").string();

  DepthImage depth{8, 6, std::vector<float>(48, 1.25f)};
  depth.depth_m[5] = 0.0f;
  fs::create_directories(dir);
  if (!io::WriteDepthPng(scratch, depth, 0.001f).ok()) return 1;
  Write(dir / "png" / "seed", Read(scratch));

  TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.triangles = {{0, 1, 2}};
  if (!io::WritePly(scratch, mesh).ok()) return 1;
  Write(dir / "ply" / "seed", Read(scratch));
  Write(dir / "ply" / "ascii",
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");

  // A map of one scan of a sphere, with one known obstacle.
  TsdfLayer tsdf(0.1f);
  EsdfLayer esdf(0.1f);
  TsdfConfig tc;
  tc.truncation_m = 0.3f;
  auto integrator = *TsdfIntegrator::Create(TsdfIntegratorType::kProjective, tc);
  const Scene scene({Primitive::Sphere({0, 0, 1.5f}, 0.4f)});
  const PinholeCamera camera{16, 12, 10, 10, 8, 6};
  auto report = integrator->IntegrateDepth(RenderDepth(SceneRayCaster(scene), camera, Transform::Identity()), camera,
                                           Transform::Identity(), &tsdf);
  if (!report.has_value()) return 1;
  auto updater = *EsdfUpdater::Create(EsdfUpdaterType::kIncremental, EsdfConfig{});
  if (!updater->Update(tsdf, report->touched_blocks, report->removed_blocks, &esdf).has_value()) return 1;
  KnownObstacles obstacles;
  (void)obstacles.Set("box", Primitive::Box({1, 0, 0}, {0.1f, 0.1f, 0.1f}));
  fs::remove(scratch);
  if (!io::MapWriter().Save(scratch, MakeSnapshot(3, tsdf, esdf, obstacles, 2.0f), 2.0f).has_value()) return 1;
  Write(dir / "map_file" / "seed", Read(scratch));
  fs::remove(scratch);

  Write(dir / "robot" / "urdf", std::string(1, '\0') + fuzz::kArmUrdf);
  Write(dir / "robot" / "srdf",
        std::string(1, '\1') +
            "<robot name=\"arm\"><group name=\"arm\"><chain base_link=\"base\" tip_link=\"fore\"/>"
            "</group><disable_collisions link1=\"base\" link2=\"upper\" reason=\"Adjacent\"/></robot>");
  Write(dir / "robot" / "yaml", std::string(1, '\2') +
                                    "collision_spheres:\n  upper:\n    - center: [0, 0, 0.1]\n      radius: 0.05\n"
                                    "  fore:\n    - center: [0, 0, 0]\n      radius: 0.04\n");

  Write(dir / "mbm" / "seed",
        Tar({{"arm/request0001.yaml",
              "start_state:\n  joint_state:\n    name: [shoulder, slide]\n    position: [0, 0.1]\n"
              "goal_constraints:\n  - joint_constraints:\n      - {joint_name: shoulder, position: 1}\n"
              "      - {joint_name: slide, position: 0.2}\n"},
             {"arm/scene0001.yaml",
              "world:\n  collision_objects:\n    - id: box\n      pose: {position: [1, 0, 0], orientation: [0, 0, 0, "
              "1]}\n"
              "      primitives: [{type: box, dimensions: [0.1, 0.1, 0.1]}]\n"
              "      primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 1]}]\n"}}));

  // One valid request per RPC, in rpc_fuzz.cc's order.
  v1::IntegrateDepthRequest d;
  server::PoseToProto(Transform::Identity(), d.mutable_sensor_pose());
  d.mutable_depth()->set_width_px(8);
  d.mutable_depth()->set_height_px(6);
  d.mutable_depth()->set_encoding(v1::DEPTH_ENCODING_FLOAT32);
  d.mutable_depth()->set_depth_scale_m(1.0);
  d.mutable_depth()->set_data(std::string(reinterpret_cast<const char*>(depth.depth_m.data()), 48 * 4));
  d.mutable_depth()->mutable_intrinsics()->set_fx_px(8);
  d.mutable_depth()->mutable_intrinsics()->set_fy_px(8);
  d.mutable_depth()->mutable_intrinsics()->set_cx_px(4);
  d.mutable_depth()->mutable_intrinsics()->set_cy_px(3);
  d.set_wait_until_integrated(true);
  Rpc(dir, 0, d);
  const float points[6] = {0, 0, 1, 0.1f, 0, 1};
  v1::IntegratePointCloudRequest c;
  server::PoseToProto(Transform::Identity(), c.mutable_sensor_pose());
  c.set_points_xyz_f32(std::string(reinterpret_cast<const char*>(points), sizeof(points)));
  c.set_wait_until_integrated(true);
  Rpc(dir, 1, c);
  v1::SetObstaclesRequest set;
  server::ObstacleToProto("o", Primitive::Sphere({0, 0, 1}, 0.2f), set.add_obstacles());
  Rpc(dir, 2, set);
  v1::RemoveObstaclesRequest remove;
  remove.add_ids("o");
  Rpc(dir, 3, remove);
  Rpc(dir, 4, v1::GetMapInfoRequest());
  v1::QueryDistanceRequest q;
  q.set_points_xyz_f32(std::string(reinterpret_cast<const char*>(points), 12));
  q.set_want_gradients(true);
  Rpc(dir, 5, q);
  v1::CheckSpheresRequest spheres;
  const float sphere[4] = {0, 0, 1, 0.1f};
  spheres.set_spheres_xyzr_f32(std::string(reinterpret_cast<const char*>(sphere), sizeof(sphere)));
  Rpc(dir, 6, spheres);
  v1::GetEsdfSliceRequest slice;
  server::Vec3ToProto({-1, -1, 0}, slice.mutable_bounds()->mutable_min_m());
  server::Vec3ToProto({1, 1, 1}, slice.mutable_bounds()->mutable_max_m());
  slice.set_z_m(1.0);
  Rpc(dir, 7, slice);
  v1::SaveMapRequest save;
  save.set_path("seed.db");
  Rpc(dir, 8, save);
  v1::LoadMapRequest load_map;
  load_map.set_path("seed.db");
  Rpc(dir, 9, load_map);
  Rpc(dir, 10, v1::ClearMapRequest());
  v1::ClearRegionRequest clear;
  server::Vec3ToProto({0, 0, 1}, clear.mutable_sphere()->mutable_center_m());
  clear.mutable_sphere()->set_radius_m(0.3);
  clear.set_clear_to(v1::CLEAR_TO_FREE);
  Rpc(dir, 11, clear);
  v1::LoadRobotRequest robot;
  robot.set_urdf_xml(fuzz::kArmUrdf);
  robot.set_robot_id("arm");
  Rpc(dir, 12, robot);
  const double q0[3] = {0, 0, 0}, q1[3] = {1, 0.5, 0}, path[6] = {0, 0, 0, 1, 0.5, 0};
  auto states = [](const double* v, size_t n) { return std::string(reinterpret_cast<const char*>(v), n * 8); };
  v1::GetRobotSpheresRequest get;
  get.set_robot_id("s");
  get.set_states_f64(states(q0, 3));
  Rpc(dir, 13, get);
  v1::CheckStatesRequest check;
  check.set_robot_id("s");
  check.set_states_f64(states(q0, 3));
  check.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
  Rpc(dir, 14, check);
  v1::CheckMotionsRequest motions;
  motions.set_robot_id("s");
  motions.set_from_states_f64(states(q0, 3));
  motions.set_to_states_f64(states(q1, 3));
  motions.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
  Rpc(dir, 15, motions);
  v1::CheckTrajectoryRequest trajectory;
  trajectory.set_robot_id("s");
  trajectory.set_waypoints_f64(states(path, 6));
  trajectory.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
  Rpc(dir, 16, trajectory);
  v1::MotionPlanRequest plan;
  plan.set_robot_id("s");
  for (double v : q0) plan.mutable_start_state()->add_position(v);
  for (double v : q1) plan.mutable_goal_state()->add_position(v);
  plan.set_planner_id("RRTConnect+chomp");
  plan.set_allowed_planning_time_s(0.02);
  plan.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
  Rpc(dir, 17, plan);
  v1::OptimizeRequest optimize;
  optimize.set_robot_id("s");
  optimize.set_seed_f64(states(path, 6));
  optimize.mutable_optimizer()->set_time_limit_s(0.02);
  optimize.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
  Rpc(dir, 18, optimize);
  std::printf("seeds written to %s\n", dir.c_str());
  return 0;
}
