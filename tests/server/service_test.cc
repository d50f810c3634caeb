// clearanced's MapService on loopback: every RPC's normal path, the bad-input table, readers
// against a streaming writer, authentication and TLS.

#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <thread>

#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/mapper.h"
#include "clearance/mapping/surface_returns.h"
#include "convert.h"
#include "service_fixture.h"
#include "support/test_support.h"

namespace clearance::testing {
namespace {

constexpr int kViews = 8;
constexpr float kVoxel = 0.1f;

void Map(client::Client& c, int views = kViews) {
  for (int i = 0; i < views; ++i) {
    v1::IntegrateReply reply;
    ASSERT_TRUE(c.IntegrateDepth(DepthRequest(i, views, true), &reply).ok());
  }
}

uint64_t Version(client::Client& c) {
  v1::MapInfo info;
  EXPECT_TRUE(c.GetMapInfo(&info).ok());
  return info.map_version();
}

// Points inside the room, away from the walls, on a coarse lattice.
std::vector<float> RoomPoints() {
  std::vector<float> xyz;
  for (float z = -0.6f; z <= 0.6f; z += 0.3f)
    for (float y = -1.5f; y <= 1.5f; y += 0.25f)
      for (float x = -1.5f; x <= 1.5f; x += 0.25f) xyz.insert(xyz.end(), {x, y, z});
  return xyz;
}

// The mapping core's work in process: `mc`'s integrators and updater fed the scans `first`
// (view, as a point cloud?) and then every view as a depth image (what Map sends), from the
// poses as the service decodes them, through the daemon's Mapper (*return_voxels: how many voxels
// hold returns, under esdf.return_sites).
void FuseAsTheCore(const server::MapCoreConfig& mc, std::initializer_list<std::pair<int, bool>> first, TsdfLayer* tsdf,
                   EsdfLayer* esdf, size_t* return_voxels = nullptr) {
  std::unique_ptr<Mapper> mapper = *Mapper::Create(mc.mapper());
  const Scene scene = ServiceScene();
  const auto views = RingOfViews(Vec3f::Zero(), 1.6f, 0.4f, kViews);
  auto fuse = [&](int i, bool as_cloud) {
    SensorScan scan;
    const DepthImage d = RenderDepth(SceneRayCaster(scene), SmallCamera(), views[i]);
    scan.T_W_S = *server::PoseFromProto(DepthRequest(i, kViews, true).sensor_pose(), "pose", 1e4f);
    scan.is_depth = !as_cloud;
    if (as_cloud) {
      scan.cloud = DepthToPointCloud(d, SmallCamera());
    } else {
      scan.depth = d;
      scan.camera = SmallCamera();
    }
    ASSERT_TRUE(mapper->Integrate(scan).has_value());
    // The core's update after a scan it waited for (its queue drained) is a sweep.
    ASSERT_TRUE(mapper->SweepEsdf().has_value());
  };
  for (const auto& [view, as_cloud] : first) ASSERT_NO_FATAL_FAILURE(fuse(view, as_cloud));
  for (int i = 0; i < kViews; ++i) ASSERT_NO_FATAL_FAILURE(fuse(i, false));
  *tsdf = mapper->tsdf().ShareBlocks();
  *esdf = mapper->esdf().ShareBlocks();
  if (return_voxels != nullptr) *return_voxels = mapper->return_voxels();
}

// The service's trilinear distances at RoomPoints against `reference`'s: the same observed state
// everywhere, the same distance and gradient (bit for bit) where observed, at more than half the
// points. *result: the service's answer.
void ExpectTheServiceAnswersAs(client::Client& c, const EsdfField& reference, client::DistanceResult* result) {
  const std::vector<float> points = RoomPoints();
  ASSERT_TRUE(c.QueryDistance(points, result).ok());
  ASSERT_EQ(result->distances_m.size(), points.size() / 3);
  ASSERT_EQ(result->gradients.size(), points.size());
  size_t observed = 0;
  for (size_t i = 0; i < result->distances_m.size(); ++i) {
    const Vec3f p(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
    const DistanceSample expected = reference.Sample(p, Interpolation::kTrilinear);
    ASSERT_EQ(result->observed[i] == 1, expected.state == Observation::kObserved) << p.transpose();
    if (!result->observed[i]) continue;
    ++observed;
    EXPECT_EQ(result->distances_m[i], expected.distance_m) << p.transpose();
    EXPECT_EQ(result->gradients[3 * i], expected.gradient_W.x()) << p.transpose();
  }
  EXPECT_GT(observed, points.size() / 3 / 2);
}

TEST(Service, IntegrationRaisesTheVersionAndAnswersEqualTheMappingCore) {
  ServiceFixture f(ServiceFixture::DefaultOptions());  // incremental ESDF, one update per waited scan
  const uint64_t v0 = Version(f.client());
  v1::IntegrateReply reply;
  ASSERT_TRUE(f.client().IntegrateDepth(DepthRequest(0, kViews, true), &reply).ok());
  EXPECT_GT(reply.map_version(), v0);
  EXPECT_GT(reply.points_integrated(), 1000u);
  EXPECT_EQ(reply.scan_id(), 1u);
  v1::IntegrateReply cloud;
  ASSERT_TRUE(f.client().IntegratePointCloud(CloudRequest(1, kViews, true), &cloud).ok());
  EXPECT_GT(cloud.map_version(), reply.map_version());
  EXPECT_GT(cloud.points_integrated(), 1000u);
  Map(f.client());

  // The service adds nothing to the mapping core's answers: the same scans fused in process by
  // the same integrator and updater, from the poses as the service decodes them, give the same
  // field, bit for bit.
  TsdfLayer tsdf(kVoxel);
  EsdfLayer esdf(kVoxel);
  const server::MapCoreConfig& mc = f.core().config();
  ASSERT_NO_FATAL_FAILURE(FuseAsTheCore(mc, {{0, false}, {1, true}}, &tsdf, &esdf));
  const EsdfField reference(std::make_shared<const EsdfLayer>(esdf.ShareBlocks()), mc.esdf.max_distance_m);
  client::DistanceResult result;
  ASSERT_NO_FATAL_FAILURE(ExpectTheServiceAnswersAs(f.client(), reference, &result));

  // A sphere around the freest observed point (half its distance to surfaces and unobserved
  // space) is free; one in front of the sphere obstacle that reaches 0.1 m into it is not.
  const std::vector<float> points = RoomPoints();
  Vec3f freest = Vec3f::Zero();
  float most = 0.0f;
  for (size_t i = 0; i < result.distances_m.size(); ++i) {
    if (result.observed[i] && result.distances_m[i] > most) {
      most = result.distances_m[i];
      freest = Vec3f(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
    }
  }
  ASSERT_GT(most, 0.2f);
  const float spheres[8] = {freest.x(), freest.y(), freest.z(), 0.5f * most, 0.3f, 0.85f, 0.0f, 0.3f};
  client::SphereResult check;
  ASSERT_TRUE(f.client().CheckSpheres(spheres, 0.0f, &check).ok());
  ASSERT_EQ(check.free.size(), 2u);
  EXPECT_EQ(check.free[0], 1);
  EXPECT_EQ(check.free[1], 0);
  EXPECT_NEAR(check.clearances_m[1], -0.1f, 0.5f * kVoxel);
  EXPECT_EQ(check.observed[1], 1);
  EXPECT_EQ(check.free_count, 1u);
  EXPECT_EQ(check.map_version, Version(f.client()));
}

// esdf.return_sites: the daemon keeps every scan's returns (depth images and point clouds) and
// offers them to the batch ESDF — the same field as the mapping core fed the same scans, bit for
// bit, and nearer the surfaces than the plain batch field somewhere on the free side (the
// returns count). Freed space forgets them.
TEST(Service, ReturnSitesGiveTheMappingCoresFieldAndAreForgottenWhereSpaceIsFreed) {
  ServiceFixture::Options options = ServiceFixture::DefaultOptions();
  options.map.esdf_updater = EsdfUpdaterType::kBatch;
  options.map.esdf.return_sites = true;
  ServiceFixture f(options);
  v1::IntegrateReply reply;
  ASSERT_TRUE(f.client().IntegratePointCloud(CloudRequest(1, kViews, true), &reply).ok());
  Map(f.client());

  const server::MapCoreConfig& mc = f.core().config();
  TsdfLayer tsdf(kVoxel);
  EsdfLayer esdf(kVoxel), plain(kVoxel);
  size_t return_voxels = 0;
  ASSERT_NO_FATAL_FAILURE(FuseAsTheCore(mc, {{1, true}}, &tsdf, &esdf, &return_voxels));
  ASSERT_GT(return_voxels, 100u);
  EsdfConfig no_returns = mc.esdf;
  no_returns.return_sites = false;
  ASSERT_TRUE((*EsdfUpdater::Create(mc.esdf_updater, no_returns))->Rebuild(tsdf, &plain).has_value());
  const EsdfField reference(std::make_shared<const EsdfLayer>(esdf.ShareBlocks()), mc.esdf.max_distance_m);
  const EsdfField without(std::make_shared<const EsdfLayer>(plain.ShareBlocks()), mc.esdf.max_distance_m);
  client::DistanceResult result;
  ASSERT_NO_FATAL_FAILURE(ExpectTheServiceAnswersAs(f.client(), reference, &result));
  // Returns only shorten free voxels' distances: no blend rises.
  const std::vector<float> points = RoomPoints();
  size_t nearer = 0;
  for (size_t i = 0; i < result.distances_m.size(); ++i) {
    if (!result.observed[i]) continue;
    const Vec3f p(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
    const float plain_d = without.Sample(p, Interpolation::kTrilinear).distance_m;
    EXPECT_LE(result.distances_m[i], plain_d + 1e-6f) << p.transpose();
    nearer += result.distances_m[i] < plain_d - 1e-4f;
  }
  EXPECT_GT(nearer, 0u);

  // The sphere obstacle freed: its returns go with it.
  v1::ClearRegionRequest clear;
  server::Vec3ToProto({0.3f, 0.2f, 0.0f}, clear.mutable_sphere()->mutable_center_m());
  clear.mutable_sphere()->set_radius_m(0.8);
  clear.set_clear_to(v1::CLEAR_TO_FREE);
  v1::ClearRegionReply cleared;
  ASSERT_TRUE(f.client().ClearRegion(clear, &cleared).ok());
  const float centre[3] = {0.3f, 0.2f, 0.0f};
  client::DistanceResult r;
  ASSERT_TRUE(f.client().QueryDistance(centre, &r, false, v1::INTERPOLATION_NEAREST).ok());
  EXPECT_EQ(r.observed[0], 1);
  EXPECT_GT(r.distances_m[0], 0.3f);
}

TEST(Service, StreamScansIntegratesEveryScanAndCountsRefusals) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  int sent = 0;
  v1::StreamScansReply reply;
  ASSERT_TRUE(f.client()
                  .StreamScans(
                      [&](v1::ScanMessage* m) {
                        if (sent == kViews) return false;
                        if (sent == 3) {
                          *m->mutable_depth() = DepthRequest(sent, kViews, false);
                          m->mutable_depth()->mutable_depth()->set_width_px(7);  // does not match the bytes
                        } else if (sent % 2 == 0) {
                          *m->mutable_depth() = DepthRequest(sent, kViews, false);
                        } else {
                          *m->mutable_point_cloud() = CloudRequest(sent, kViews, false);
                        }
                        ++sent;
                        return true;
                      },
                      &reply)
                  .ok());
  EXPECT_EQ(reply.scans_received(), 8u);
  EXPECT_EQ(reply.scans_accepted(), 7u);
  EXPECT_EQ(reply.scans_rejected(), 1u);
  EXPECT_NE(reply.first_error().find("depth.data"), std::string::npos) << reply.first_error();
  v1::MapInfo info;
  ASSERT_TRUE(f.client().GetMapInfo(&info).ok());
  EXPECT_EQ(info.scans_integrated(), 7u);  // the reply comes once they are all in the map
  EXPECT_GE(info.map_version(), reply.map_version());
  EXPECT_GT(info.tsdf().blocks(), 0u);
  EXPECT_EQ(info.tsdf().blocks(), info.esdf().blocks());
  EXPECT_EQ(info.esdf().bytes_per_voxel(), 12u);
  EXPECT_FLOAT_EQ(info.voxel_size_m(), kVoxel);
  EXPECT_LT(info.bounds_min_m().x(), -2.0);
  EXPECT_GT(info.bounds_max_m().x(), 2.0);
  EXPECT_GT(info.surface_sites(), 0u);
}

TEST(Service, KnownObstaclesCombineByMinimumAndAreRemovedById) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  Map(f.client(), 4);
  const float p[3] = {-1.2f, 1.2f, 0.0f};
  client::DistanceResult before;
  ASSERT_TRUE(f.client().QueryDistance(p, &before).ok());
  v1::SetObstaclesRequest set;
  server::ObstacleToProto("crate", Primitive::Box({-1.2f, 1.2f, 0.0f}, {0.2f, 0.2f, 0.2f}), set.add_obstacles());
  v1::ObstaclesReply reply;
  ASSERT_TRUE(f.client().SetObstacles(set, &reply).ok());
  EXPECT_EQ(reply.obstacle_count(), 1u);
  client::DistanceResult inside;
  ASSERT_TRUE(f.client().QueryDistance(p, &inside, true, v1::INTERPOLATION_TRILINEAR, reply.map_version()).ok());
  EXPECT_NEAR(inside.distances_m[0], -0.2f, 1e-5f);
  EXPECT_EQ(inside.observed[0], 1);
  // Outside the map: 0 under OCCUPIED; under FREE the known crate's distance (or the cap).
  const float outside[6] = {-1.2f, 1.2f, 9.0f, 30.0f, 30.0f, 30.0f};
  client::DistanceResult occupied, free;
  ASSERT_TRUE(f.client().QueryDistance(outside, &occupied, false).ok());
  ASSERT_TRUE(
      f.client().QueryDistance(outside, &free, false, v1::INTERPOLATION_TRILINEAR, 0, v1::UNKNOWN_POLICY_FREE).ok());
  EXPECT_EQ(occupied.observed, (std::vector<uint8_t>{0, 0}));
  EXPECT_EQ(occupied.distances_m, (std::vector<float>{0.0f, 0.0f}));
  EXPECT_FLOAT_EQ(free.distances_m[0], 2.0f);  // the crate is 8.8 m away: capped at max_distance_m
  EXPECT_FLOAT_EQ(free.distances_m[1], 2.0f);
  ASSERT_TRUE(f.client().RemoveObstacles({"crate"}, &reply).ok());
  EXPECT_EQ(reply.obstacle_count(), 0u);
  client::DistanceResult after;
  ASSERT_TRUE(f.client().QueryDistance(p, &after).ok());
  EXPECT_EQ(after.distances_m[0], before.distances_m[0]);
}

TEST(Service, GridSliceAndMeshDescribeTheSameMap) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  Map(f.client());
  v1::GetEsdfGridRequest request;
  server::Vec3ToProto({-1.0f, -1.0f, -0.5f}, request.mutable_box()->mutable_min_m());
  server::Vec3ToProto({1.0f, 1.0f, 0.5f}, request.mutable_box()->mutable_max_m());
  request.set_max_values_per_chunk(1000);  // several chunks
  client::Grid grid;
  ASSERT_TRUE(f.client().GetEsdfGrid(request, &grid).ok());
  ASSERT_EQ(grid.size[0], 20u);
  ASSERT_EQ(grid.size[1], 20u);
  ASSERT_EQ(grid.size[2], 10u);
  ASSERT_EQ(grid.distances_m.size(), 4000u);
  // Each value is the voxel's own (nearest) distance: the same as querying its centre.
  std::vector<float> centres;
  for (uint32_t z = 0; z < grid.size[2]; ++z)
    for (uint32_t y = 0; y < grid.size[1]; ++y)
      for (uint32_t x = 0; x < grid.size[0]; ++x)
        centres.insert(centres.end(),
                       {grid.origin_m[0] + x * kVoxel, grid.origin_m[1] + y * kVoxel, grid.origin_m[2] + z * kVoxel});
  client::DistanceResult nearest;
  ASSERT_TRUE(f.client().QueryDistance(centres, &nearest, false, v1::INTERPOLATION_NEAREST).ok());
  for (size_t i = 0; i < grid.distances_m.size(); ++i) {
    ASSERT_EQ(grid.observed[i], nearest.observed[i]) << i;
    if (grid.observed[i]) {
      ASSERT_EQ(grid.distances_m[i], nearest.distances_m[i]) << i;
    }
  }

  v1::GetEsdfSliceRequest slice_request;
  slice_request.set_z_m(0.05);
  v1::EsdfSlice slice;
  ASSERT_TRUE(f.client().GetEsdfSlice(slice_request, &slice).ok());
  EXPECT_GE(slice.width(), 50u);
  EXPECT_EQ(slice.distances_f32().size(), 4u * slice.width() * slice.height());
  EXPECT_EQ(slice.observed().size(), size_t{slice.width()} * slice.height());

  client::Mesh mesh;
  ASSERT_TRUE(f.client().GetMesh(&mesh).ok());
  ASSERT_GT(mesh.triangles.size(), 300u);
  const size_t vertices = mesh.vertices.size() / 3;
  for (uint32_t t : mesh.triangles) ASSERT_LT(t, vertices);
  // Vertices lie on the scene's surfaces: most within half a voxel (marching cubes on a TSDF),
  // all within two (box edges and the 2-voxel-thin walls round off).
  const Scene scene = ServiceScene();
  size_t close = 0;
  for (size_t v = 0; v < vertices; ++v) {
    const Vec3f p(mesh.vertices[3 * v], mesh.vertices[3 * v + 1], mesh.vertices[3 * v + 2]);
    const float error = std::abs(scene.SignedDistance(p));
    close += error < 0.5f * kVoxel;
    EXPECT_LT(error, 2.0f * kVoxel) << p.transpose();
  }
  EXPECT_GT(close, vertices * 9 / 10);
}

TEST(Service, SaveLoadRestoresTheSameAnswersAndPathsStayInTheMapDirectory) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  Map(f.client());
  v1::SetObstaclesRequest set;
  server::ObstacleToProto("pillar", Primitive::Cylinder({1.5f, -1.5f, 0.0f}, 0.2f, 1.0f), set.add_obstacles());
  v1::ObstaclesReply obstacles;
  ASSERT_TRUE(f.client().SetObstacles(set, &obstacles).ok());
  const std::vector<float> points = RoomPoints();
  client::DistanceResult saved_answers;
  ASSERT_TRUE(f.client().QueryDistance(points, &saved_answers).ok());
  v1::SaveMapReply save;
  ASSERT_TRUE(f.client().SaveMap("nested/room.db", &save).ok());
  EXPECT_EQ(save.map_version(), saved_answers.map_version);
  EXPECT_GT(save.blocks_written(), 0u);

  v1::ClearMapReply cleared;
  ASSERT_TRUE(f.client().ClearMap(&cleared).ok());
  v1::MapInfo info;
  ASSERT_TRUE(f.client().GetMapInfo(&info).ok());
  EXPECT_EQ(info.tsdf().blocks(), 0u);
  client::DistanceResult empty;
  ASSERT_TRUE(f.client().QueryDistance(points, &empty).ok());
  for (size_t i = 0; i < empty.observed.size(); ++i) {
    const Vec3f p(points[3 * i], points[3 * i + 1], points[3 * i + 2]);
    // ClearMap forgets the perceived map; the known obstacle stays and is all that answers.
    if (empty.observed[i]) {
      EXPECT_LT((p - Vec3f(1.5f, -1.5f, p.z())).norm(), 0.2f + 1e-4f);
    }
  }

  v1::LoadMapReply load;
  ASSERT_TRUE(f.client().LoadMap("nested/room.db", &load).ok());
  EXPECT_GT(load.map_version(), cleared.map_version());
  client::DistanceResult loaded_answers;
  ASSERT_TRUE(f.client().QueryDistance(points, &loaded_answers).ok());
  EXPECT_EQ(loaded_answers.distances_m, saved_answers.distances_m);
  EXPECT_EQ(loaded_answers.gradients, saved_answers.gradients);
  EXPECT_EQ(loaded_answers.observed, saved_answers.observed);

  for (const std::string bad : {"../escape.db", "/tmp/abs.db", "", "a/../../b.db"}) {
    grpc::Status s = f.client().SaveMap(bad, &save);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << bad;
    EXPECT_NE(s.error_message().find("path"), std::string::npos) << s.error_message();
  }
  EXPECT_EQ(f.client().LoadMap("absent.db", &load).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST(Service, ClearRegionForgetsOrFreesTheRegion) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  Map(f.client());
  v1::ClearRegionRequest request;
  server::Vec3ToProto({0.3f, 0.2f, 0.0f}, request.mutable_sphere()->mutable_center_m());
  request.mutable_sphere()->set_radius_m(0.8);
  request.set_clear_to(v1::CLEAR_TO_UNKNOWN);
  v1::ClearRegionReply reply;
  ASSERT_TRUE(f.client().ClearRegion(request, &reply).ok());
  EXPECT_GT(reply.voxels_changed(), 500u);
  const float centre[3] = {0.3f, 0.2f, 0.0f};
  client::DistanceResult r;
  ASSERT_TRUE(f.client().QueryDistance(centre, &r, false, v1::INTERPOLATION_NEAREST).ok());
  EXPECT_EQ(r.observed[0], 0);
  EXPECT_EQ(r.map_version, reply.map_version());

  request.set_clear_to(v1::CLEAR_TO_FREE);
  ASSERT_TRUE(f.client().ClearRegion(request, &reply).ok());
  ASSERT_TRUE(f.client().QueryDistance(centre, &r, false, v1::INTERPOLATION_NEAREST).ok());
  EXPECT_EQ(r.observed[0], 1);
  EXPECT_GT(r.distances_m[0], 0.3f);  // the sphere obstacle is gone from the map
}

// Every invalid field of every request gets its status with a message naming the field; the map
// version does not move and the daemon keeps answering.
TEST(Service, BadInputIsRefusedByNameAndChangesNothing) {
  auto options = ServiceFixture::DefaultOptions();
  options.service.max_queries_per_batch = 1000;
  options.service.max_points_per_scan = 100000;
  ServiceFixture f(options);
  Map(f.client(), 2);
  auto& stub = f.client().stub();
  using Code = grpc::StatusCode;
  struct Case {
    const char* name;
    Code code;
    const char* needle;
    std::function<grpc::Status(grpc::ClientContext*)> call;
  };
  auto depth = [](const std::function<void(v1::IntegrateDepthRequest*)>& edit) {
    v1::IntegrateDepthRequest r = DepthRequest(0, kViews, true);
    edit(&r);
    return r;
  };
  auto integrate = [&](v1::IntegrateDepthRequest r) {
    return [&stub, r](grpc::ClientContext* c) {
      v1::IntegrateReply reply;
      return stub.IntegrateDepth(c, r, &reply);
    };
  };
  auto cloud = [&](const std::function<void(v1::IntegratePointCloudRequest*)>& edit) {
    v1::IntegratePointCloudRequest r = CloudRequest(0, kViews, true);
    edit(&r);
    return [&stub, r](grpc::ClientContext* c) {
      v1::IntegrateReply reply;
      return stub.IntegratePointCloud(c, r, &reply);
    };
  };
  auto spheres = [&](const std::function<void(v1::CheckSpheresRequest*)>& edit) {
    v1::CheckSpheresRequest r;
    const float s[4] = {0, 0, 0, 0.1f};
    *r.mutable_spheres_xyzr_f32() = client::PackFloats(s);
    edit(&r);
    return [&stub, r](grpc::ClientContext* c) {
      v1::CheckSpheresReply reply;
      return stub.CheckSpheres(c, r, &reply);
    };
  };
  auto query = [&](const std::function<void(v1::QueryDistanceRequest*)>& edit) {
    v1::QueryDistanceRequest r;
    const float p[3] = {0, 0, 0};
    *r.mutable_points_xyz_f32() = client::PackFloats(p);
    edit(&r);
    return [&stub, r](grpc::ClientContext* c) {
      v1::QueryDistanceReply reply;
      return stub.QueryDistance(c, r, &reply);
    };
  };
  auto obstacle = [&](const std::function<void(v1::Obstacle*)>& edit) {
    v1::SetObstaclesRequest r;
    server::ObstacleToProto("o", Primitive::Sphere({0, 0, 0}, 0.2f), r.add_obstacles());
    edit(r.mutable_obstacles(0));
    return [&stub, r](grpc::ClientContext* c) {
      v1::ObstaclesReply reply;
      return stub.SetObstacles(c, r, &reply);
    };
  };
  const float kNan = std::nanf("");
  std::vector<Case> cases = {
      {"nan translation", Code::INVALID_ARGUMENT, "sensor_pose.translation_m",
       integrate(depth([&](auto* r) { r->mutable_sensor_pose()->mutable_translation_m()->set_x(kNan); }))},
      {"non-unit quaternion", Code::INVALID_ARGUMENT, "unit quaternion",
       integrate(depth([](auto* r) { r->mutable_sensor_pose()->mutable_rotation()->set_w(2.0); }))},
      {"missing pose", Code::INVALID_ARGUMENT, "sensor_pose",
       integrate(depth([](auto* r) { r->clear_sensor_pose(); }))},
      {"bytes vs size", Code::INVALID_ARGUMENT, "depth.data",
       integrate(depth([](auto* r) { r->mutable_depth()->set_height_px(119); }))},
      {"zero width", Code::INVALID_ARGUMENT, "width_px",
       integrate(depth([](auto* r) { r->mutable_depth()->set_width_px(0); }))},
      {"zero fx", Code::INVALID_ARGUMENT, "fx_px",
       integrate(depth([](auto* r) { r->mutable_depth()->mutable_intrinsics()->set_fx_px(0); }))},
      {"negative fy", Code::INVALID_ARGUMENT, "fy_px",
       integrate(depth([](auto* r) { r->mutable_depth()->mutable_intrinsics()->set_fy_px(-500); }))},
      {"nan cx", Code::INVALID_ARGUMENT, "cx_px",
       integrate(depth([&](auto* r) { r->mutable_depth()->mutable_intrinsics()->set_cx_px(kNan); }))},
      // Far off the image every ray runs sideways past the scan budget's estimate (fuzzer).
      {"principal point far off the image", Code::INVALID_ARGUMENT, "cy_px",
       integrate(depth([&](auto* r) { r->mutable_depth()->mutable_intrinsics()->set_cy_px(196608); }))},
      {"no intrinsics", Code::INVALID_ARGUMENT, "intrinsics",
       integrate(depth([](auto* r) { r->mutable_depth()->clear_intrinsics(); }))},
      {"unspecified encoding", Code::INVALID_ARGUMENT, "depth.encoding",
       integrate(depth([](auto* r) { r->mutable_depth()->set_encoding(v1::DEPTH_ENCODING_UNSPECIFIED); }))},
      {"unknown encoding", Code::INVALID_ARGUMENT, "depth.encoding",
       integrate(depth([](auto* r) { r->mutable_depth()->set_encoding(static_cast<v1::DepthEncoding>(42)); }))},
      {"zero scale", Code::INVALID_ARGUMENT, "depth_scale_m",
       integrate(depth([](auto* r) { r->mutable_depth()->set_depth_scale_m(0); }))},
      {"oversized image", Code::RESOURCE_EXHAUSTED, "max_points_per_scan", integrate(depth([](auto* r) {
         r->mutable_depth()->set_width_px(1000);
         r->mutable_depth()->set_height_px(1000);
       }))},
      {"cloud not multiple of 12", Code::INVALID_ARGUMENT, "points_xyz_f32",
       cloud([](auto* r) { r->mutable_points_xyz_f32()->push_back('x'); })},
      {"empty cloud", Code::INVALID_ARGUMENT, "points_xyz_f32", cloud([](auto* r) { r->clear_points_xyz_f32(); })},
      {"nan point", Code::INVALID_ARGUMENT, "point 0",
       cloud([&](auto* r) { std::memcpy(r->mutable_points_xyz_f32()->data(), &kNan, 4); })},
      {"confidence count", Code::INVALID_ARGUMENT, "confidence_f32",
       cloud([](auto* r) { *r->mutable_confidence_f32() = std::string(8, '\0'); })},
      {"sphere bytes", Code::INVALID_ARGUMENT, "spheres_xyzr_f32",
       spheres([](auto* r) { r->mutable_spheres_xyzr_f32()->resize(15); })},
      {"negative radius", Code::INVALID_ARGUMENT, "negative radius", spheres([](auto* r) {
         const float s[4] = {0, 0, 0, -1};
         *r->mutable_spheres_xyzr_f32() = client::PackFloats(s);
       })},
      {"nan margin", Code::INVALID_ARGUMENT, "margin_m", spheres([&](auto* r) { r->set_margin_m(kNan); })},
      {"unknown policy", Code::INVALID_ARGUMENT, "unknown_policy",
       spheres([](auto* r) { r->set_unknown_policy(static_cast<v1::UnknownPolicy>(9)); })},
      {"too many spheres", Code::RESOURCE_EXHAUSTED, "limit",
       spheres([](auto* r) { *r->mutable_spheres_xyzr_f32() = std::string(16 * 1001, '\0'); })},
      {"future version", Code::FAILED_PRECONDITION, "min_map_version",
       spheres([](auto* r) { r->set_min_map_version(1000000); })},
      {"unknown interpolation", Code::INVALID_ARGUMENT, "interpolation",
       query([](auto* r) { r->set_interpolation(static_cast<v1::Interpolation>(7)); })},
      {"empty query", Code::INVALID_ARGUMENT, "points_xyz_f32", query([](auto* r) { r->clear_points_xyz_f32(); })},
      {"query unknown policy", Code::INVALID_ARGUMENT, "unknown_policy",
       query([](auto* r) { r->set_unknown_policy(static_cast<v1::UnknownPolicy>(5)); })},
      {"obstacle without id", Code::INVALID_ARGUMENT, "obstacles[0].id", obstacle([](auto* o) { o->clear_id(); })},
      {"obstacle type", Code::INVALID_ARGUMENT, "obstacles[0].type",
       obstacle([](auto* o) { o->set_type(v1::PRIMITIVE_TYPE_UNSPECIFIED); })},
      {"obstacle radius", Code::INVALID_ARGUMENT, "radius_m", obstacle([](auto* o) { o->set_radius_m(-1); })},
      {"remove unknown id", Code::NOT_FOUND, "ids[0]",
       [&stub](grpc::ClientContext* c) {
         v1::RemoveObstaclesRequest r;
         r.add_ids("nope");
         v1::ObstaclesReply reply;
         return stub.RemoveObstacles(c, r, &reply);
       }},
      {"clear region without region", Code::INVALID_ARGUMENT, "region",
       [&stub](grpc::ClientContext* c) {
         v1::ClearRegionRequest r;
         r.set_clear_to(v1::CLEAR_TO_FREE);
         v1::ClearRegionReply reply;
         return stub.ClearRegion(c, r, &reply);
       }},
      {"clear to unspecified", Code::INVALID_ARGUMENT, "clear_to",
       [&stub](grpc::ClientContext* c) {
         v1::ClearRegionRequest r;
         r.mutable_sphere()->mutable_center_m();
         r.mutable_sphere()->set_radius_m(1);
         v1::ClearRegionReply reply;
         return stub.ClearRegion(c, r, &reply);
       }},
      {"inverted grid box", Code::INVALID_ARGUMENT, "box",
       [&stub](grpc::ClientContext* c) {
         v1::GetEsdfGridRequest r;
         server::Vec3ToProto({1, 1, 1}, r.mutable_box()->mutable_min_m());
         server::Vec3ToProto({0, 2, 2}, r.mutable_box()->mutable_max_m());
         auto reader = stub.GetEsdfGrid(c, r);
         v1::EsdfGridChunk chunk;
         while (reader->Read(&chunk)) {
         }
         return reader->Finish();
       }},
      {"slice resolution", Code::INVALID_ARGUMENT, "resolution_m",
       [&stub](grpc::ClientContext* c) {
         v1::GetEsdfSliceRequest r;
         r.set_resolution_m(-1);
         v1::EsdfSlice reply;
         return stub.GetEsdfSlice(c, r, &reply);
       }},
  };
  const uint64_t version = Version(f.client());
  for (const Case& c : cases) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    const grpc::Status s = c.call(&context);
    EXPECT_EQ(s.error_code(), c.code) << c.name << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(c.needle), std::string::npos) << c.name << ": " << s.error_message();
    EXPECT_EQ(Version(f.client()), version) << c.name << " changed the map";
  }
}

TEST(Service, FullQueueRefusesScansOrDropsTheOldest) {
  auto options = ServiceFixture::DefaultOptions();
  options.map.scan_queue_capacity = 1;
  options.map.max_scans_per_update = 1;
  {
    ServiceFixture f(options);
    const v1::IntegrateDepthRequest r = DepthRequest(0, kViews, false);
    int refused = 0;
    for (int i = 0; i < 20; ++i) {  // submitting takes microseconds, fusing a frame milliseconds
      v1::IntegrateReply reply;
      const grpc::Status s = f.client().IntegrateDepth(r, &reply);
      if (s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
        ++refused;
        EXPECT_NE(s.error_message().find("scan_queue_capacity"), std::string::npos);
      } else {
        EXPECT_TRUE(s.ok()) << s.error_message();
      }
    }
    EXPECT_GT(refused, 0);
  }
  options.map.queue_full_policy = server::QueueFullPolicy::kDropOldest;
  ServiceFixture f(options);
  const v1::IntegrateDepthRequest r = DepthRequest(0, kViews, false);
  for (int i = 0; i < 20; ++i) {
    v1::IntegrateReply reply;
    ASSERT_TRUE(f.client().IntegrateDepth(r, &reply).ok());
  }
  v1::IntegrateReply last;
  ASSERT_TRUE(f.client().IntegrateDepth(DepthRequest(0, kViews, true), &last).ok());
  v1::MapInfo info;
  ASSERT_TRUE(f.client().GetMapInfo(&info).ok());
  EXPECT_GT(info.scans_dropped(), 0u);
  EXPECT_EQ(info.scans_integrated() + info.scans_dropped(), 21u);
}

// Eight readers query while one client streams scans: no errors, versions never go backwards,
// and the answers within one reply come from one map (two copies of the same points agree).
TEST(Service, ReadersStayConsistentWhileAScanStreamUpdatesTheMap) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  Map(f.client(), 1);
  std::atomic<bool> done{false};
  std::atomic<int> errors{0}, replies{0};
  std::vector<std::thread> readers;
  for (int t = 0; t < 8; ++t) {
    readers.emplace_back([&, t] {
      auto c = f.NewClient({});
      std::vector<float> points = RoomPoints();
      const size_t n = points.size();
      points.insert(points.end(), points.begin(), points.begin() + n);  // the same points twice
      uint64_t last = 0;
      while (!done.load()) {
        client::DistanceResult r;
        const grpc::Status s = c->QueryDistance(points, &r, t % 2 == 0);
        if (!s.ok()) {
          ++errors;
          continue;
        }
        ++replies;
        if (r.map_version < last) ++errors;
        last = r.map_version;
        const size_t m = n / 3;
        for (size_t i = 0; i < m; ++i) {
          if (r.distances_m[i] != r.distances_m[i + m] || r.observed[i] != r.observed[i + m]) {
            ++errors;
            break;
          }
        }
      }
    });
  }
  int sent = 0;
  v1::StreamScansReply reply;
  const grpc::Status s = f.client().StreamScans(
      [&](v1::ScanMessage* m) {
        if (sent == 16) return false;
        *m->mutable_depth() = DepthRequest(sent++ % kViews, kViews, false);
        return true;
      },
      &reply);
  done = true;
  for (auto& t : readers) t.join();
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_EQ(reply.scans_accepted(), 16u);
  EXPECT_EQ(errors.load(), 0);
  EXPECT_GT(replies.load(), 8);
}

TEST(Service, BearerTokenIsRequiredWhenConfigured) {
  auto options = ServiceFixture::DefaultOptions();
  options.token = "s3cret-token";
  ServiceFixture f(options);
  v1::MapInfo info;
  EXPECT_TRUE(f.client().GetMapInfo(&info).ok());
  auto anonymous = f.NewClient({});
  const grpc::Status missing = anonymous->GetMapInfo(&info);
  EXPECT_EQ(missing.error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_NE(missing.error_message().find("authorization"), std::string::npos);
  client::ClientOptions wrong;
  wrong.token = "s3cret-tokex";
  EXPECT_EQ(f.NewClient(wrong)->GetMapInfo(&info).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  wrong.token = "s3cret-token-and-more";
  EXPECT_EQ(f.NewClient(wrong)->GetMapInfo(&info).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  // Refused calls do not reach the map.
  v1::IntegrateReply reply;
  EXPECT_EQ(anonymous->IntegrateDepth(DepthRequest(0, kViews, true), &reply).error_code(),
            grpc::StatusCode::UNAUTHENTICATED);
  ASSERT_TRUE(f.client().GetMapInfo(&info).ok());
  EXPECT_EQ(info.scans_integrated(), 0u);

  EXPECT_TRUE(server::SecretsEqual("abc", "abc"));
  EXPECT_FALSE(server::SecretsEqual("abc", "abd"));
  EXPECT_FALSE(server::SecretsEqual("abc", "ab"));
  EXPECT_FALSE(server::SecretsEqual("", "a"));
}

TEST(Service, TlsWithAGeneratedCertificate) {
  if (std::system("openssl version > /dev/null 2>&1") != 0) GTEST_SKIP() << "the openssl CLI is not installed";
  const std::string dir = TempDir("tls");
  const std::string cmd =
      "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost "
      "-addext subjectAltName=DNS:localhost,IP:127.0.0.1 -keyout " +
      dir + "/key.pem -out " + dir + "/cert.pem > " + dir + "/openssl.log 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << testing::ReadFile(dir + "/openssl.log");
  grpc::SslServerCredentialsOptions ssl;
  ssl.pem_key_cert_pairs.push_back({testing::ReadFile(dir + "/key.pem"), testing::ReadFile(dir + "/cert.pem")});
  auto options = ServiceFixture::DefaultOptions();
  options.credentials = grpc::SslServerCredentials(ssl);
  ServiceFixture f(options);
  client::ClientOptions secure;
  secure.tls_ca_pem = testing::ReadFile(dir + "/cert.pem");
  secure.tls_server_name = "localhost";
  secure.timeout_s = 20;
  v1::MapInfo info;
  const grpc::Status ok = f.NewClient(secure)->GetMapInfo(&info);
  EXPECT_TRUE(ok.ok()) << ok.error_message();
  EXPECT_GT(info.map_version(), 0u);
  client::ClientOptions plain;
  plain.timeout_s = 2;
  plain.read_retries = 0;
  EXPECT_FALSE(f.NewClient(plain)->GetMapInfo(&info).ok());
}

// While scans queue up behind the updates, the incremental updater puts removals off
// (EsdfConfig::Incremental); the update after which no scan waits sweeps before it publishes. A
// sphere seen and then seen gone, the scans queued in bursts: once the last scan's result is in,
// the published field is the batch's over its TSDF, with no site of the sphere left (with no
// sweep, 17 % of the voxels are off, up to 2 m short).
TEST(MapCore, SweepsOnceItHasCaughtUp) {
  server::MapCoreConfig mc;
  mc.voxel_size_m = kVoxel;
  mc.esdf.edge_sites = mc.esdf.frontier_sites = mc.esdf.return_sites = false;  // a batch reference needs no returns
  mc.esdf.incremental.sweep_updates = 1000;                                    // only the queue sweeps
  mc.max_scans_per_update = 1;
  mc.scan_queue_capacity = 64;
  mc.tsdf.max_weight = 20.0f;  // new observations overrule old ones within a few scans
  mc.tsdf.weight_function = WeightFunction::kConstant;
  auto core = server::MapCore::Create(mc);
  ASSERT_TRUE(core.has_value()) << core.error().ToString();
  Scene without;
  AddClosedRoom(&without, 2.5f);
  Scene with = without;
  with.Add(Primitive::Sphere({0.3f, 0.2f, 0.0f}, 0.45f));
  const auto views = RingOfViews(Vec3f::Zero(), 1.6f, 0.4f, kViews);
  size_t most_queued = 0;
  std::vector<server::ScanTicket> tickets;
  auto burst = [&](const Scene& scene) {
    std::vector<server::Scan> scans;
    for (const Transform& T : views) {
      server::Scan scan;
      scan.depth = RenderDepth(SceneRayCaster(scene), SmallCamera(), T);
      scan.camera = SmallCamera();
      scan.T_W_S = T;
      scans.push_back(std::move(scan));
    }
    for (server::Scan& scan : scans) {
      auto t = (*core)->SubmitScan(std::move(scan));
      ASSERT_TRUE(t.has_value()) << t.error().ToString();
      most_queued = std::max(most_queued, t->queued_after);
      tickets.push_back(*t);
    }
  };
  ASSERT_NO_FATAL_FAILURE(burst(with));
  for (const server::ScanTicket& t : tickets) ASSERT_TRUE(t.result.get().has_value());
  // The sphere's removal, queued all at once.
  for (int round = 0; round < 3; ++round) ASSERT_NO_FATAL_FAILURE(burst(without));
  for (const server::ScanTicket& t : tickets) ASSERT_TRUE(t.result.get().has_value());
  ASSERT_GT(most_queued, 2u) << "the scans queued (removals were put off)";
  // The last scan's update found the queue empty: it swept before it published.
  const std::shared_ptr<const MapSnapshot> latest = (*core)->Latest();
  EsdfLayer batch(kVoxel);
  ASSERT_TRUE((*EsdfUpdater::Create(EsdfUpdaterType::kBatch, mc.esdf))->Rebuild(*latest->tsdf, &batch).has_value());
  size_t compared = 0, off = 0;
  double most_under_m = 0.0;
  latest->esdf->ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
    const EsdfBlock* other = batch.GetBlock(b);
    ASSERT_NE(other, nullptr);
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      if (!block.voxels[i].observed()) continue;
      const float a = std::abs(block.voxels[i].distance_m), r = std::abs(other->voxels[i].distance_m);
      if (a >= mc.esdf.max_distance_m && r >= mc.esdf.max_distance_m) continue;
      ++compared;
      off += std::abs(a - r) > 0.1f * kVoxel;
      most_under_m = std::max(most_under_m, static_cast<double>(r - a));
    }
  });
  ASSERT_GT(compared, 5000u);
  EXPECT_LE(static_cast<double>(off) / compared, 0.002) << off << " of " << compared;
  EXPECT_LE(most_under_m, 0.75 * kVoxel);
}

}  // namespace
}  // namespace clearance::testing
