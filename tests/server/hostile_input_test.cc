// Hostile and runaway requests, one test per class of defect: each is refused before its work is
// done (or stopped at the caller's deadline), names what is wrong, and leaves the map as it was.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <string>

#include "clearance/client/client.h"
#include "convert.h"
#include "service_fixture.h"
#include "support/test_support.h"

namespace clearance::testing {
namespace {

namespace fs = std::filesystem;
using Code = grpc::StatusCode;

uint64_t Version(client::Client& c) {
  v1::MapInfo info;
  EXPECT_TRUE(c.GetMapInfo(&info).ok());
  return info.map_version();
}

// Runs `call` with a 30 s deadline; expects `code`, `needle` in the message and the map unchanged.
void ExpectRefused(ServiceFixture& f, const char* name, Code code, const std::string& needle,
                   const std::function<grpc::Status(grpc::ClientContext*)>& call) {
  const uint64_t version = Version(f.client());
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  const grpc::Status s = call(&context);
  EXPECT_EQ(s.error_code(), code) << name << ": " << s.error_message();
  EXPECT_NE(s.error_message().find(needle), std::string::npos) << name << ": " << s.error_message();
  EXPECT_EQ(Version(f.client()), version) << name << " changed the map";
}

v1::IntegrateDepthRequest TinyFocalImage(double focal_px) {
  v1::IntegrateDepthRequest r;
  server::PoseToProto(Transform::Identity(), r.mutable_sensor_pose());
  v1::DepthImage* d = r.mutable_depth();
  d->set_width_px(8);
  d->set_height_px(6);
  d->set_encoding(v1::DEPTH_ENCODING_FLOAT32);
  d->set_depth_scale_m(1.0);
  const std::vector<float> depth(48, 1.0f);
  d->set_data(client::PackFloats(depth));
  d->mutable_intrinsics()->set_fx_px(focal_px);
  d->mutable_intrinsics()->set_fy_px(focal_px);
  d->mutable_intrinsics()->set_cx_px(4);
  d->mutable_intrinsics()->set_cy_px(3);
  r.set_wait_until_integrated(true);
  return r;
}

// A flying sphere of 5 cm within ±2 m; its robot id ("" when it did not load).
std::string LoadFreeSphere(ServiceFixture& f) {
  v1::LoadRobotRequest load;
  load.mutable_free_sphere()->set_radius_m(0.05);
  server::Vec3ToProto(Vec3f::Constant(-2), load.mutable_free_sphere()->mutable_lower_m());
  server::Vec3ToProto(Vec3f::Constant(2), load.mutable_free_sphere()->mutable_upper_m());
  v1::LoadRobotReply loaded;
  grpc::ClientContext c;
  const grpc::Status s = f.client().planning_stub().LoadRobot(&c, load, &loaded);
  EXPECT_TRUE(s.ok()) << s.error_message();
  return loaded.robot_id();
}

// Class 1: a single request that used to kill the daemon (an image whose frustum is kilometres
// wide; a robot with nothing to move).
TEST(HostileInput, RequestsThatWouldExhaustOrCrashAreRefusedFirst) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  auto& stub = f.client().stub();
  for (double focal : {1e-3, 0.05}) {
    ExpectRefused(f, "tiny focal length", Code::RESOURCE_EXHAUSTED, "tsdf.max_blocks_per_scan",
                  [&stub, focal](grpc::ClientContext* c) {
                    v1::IntegrateReply reply;
                    return stub.IntegrateDepth(c, TinyFocalImage(focal), &reply);
                  });
  }
  // The same image at a sane focal length is fused.
  v1::IntegrateReply reply;
  EXPECT_TRUE(f.client().IntegrateDepth(TinyFocalImage(8.0), &reply).ok());
  // In a stream, the image over its budget is refused and the stream goes on (it used to be
  // retried as if the queue were full, until the caller's deadline).
  int sent = 0;
  v1::StreamScansReply streamed;
  const auto t0 = std::chrono::steady_clock::now();
  const grpc::Status s = f.client().StreamScans(
      [&](v1::ScanMessage* m) {
        if (sent == 3) return false;
        *m->mutable_depth() = TinyFocalImage(sent == 1 ? 1e-3 : 8.0);
        ++sent;
        return true;
      },
      &streamed, /*timeout_s=*/30);
  ASSERT_TRUE(s.ok()) << s.error_message();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 20.0);
  EXPECT_EQ(streamed.scans_received(), 3u);
  EXPECT_EQ(streamed.scans_accepted(), 2u);
  EXPECT_EQ(streamed.scans_rejected(), 1u);
  EXPECT_NE(streamed.first_error().find("tsdf.max_blocks_per_scan"), std::string::npos) << streamed.first_error();

  v1::LoadRobotRequest load;
  load.set_urdf_xml(R"(<robot name="statue"><link name="base"><collision><geometry><sphere radius="0.1"/>
                       </geometry></collision></link></robot>)");
  ExpectRefused(f, "robot without joints", Code::INVALID_ARGUMENT, "no revolute, continuous or prismatic joint",
                [&](grpc::ClientContext* c) {
                  v1::LoadRobotReply r;
                  return f.client().planning_stub().LoadRobot(c, load, &r);
                });
}

// Class 2: grid and slice sizes are compared before anything is allocated, in a type that
// cannot wrap.
TEST(HostileInput, GridAndSliceSizesCannotOverflowPastTheLimit) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  auto& stub = f.client().stub();
  ExpectRefused(f, "grid of 2^63 cells", Code::RESOURCE_EXHAUSTED, "max_grid_values", [&](grpc::ClientContext* c) {
    v1::GetEsdfGridRequest r;
    server::Vec3ToProto(Vec3f::Constant(-2e4f), r.mutable_box()->mutable_min_m());
    server::Vec3ToProto(Vec3f::Constant(2e4f), r.mutable_box()->mutable_max_m());
    auto reader = stub.GetEsdfGrid(c, r);
    v1::EsdfGridChunk chunk;
    while (reader->Read(&chunk)) {
    }
    return reader->Finish();
  });
  ExpectRefused(f, "slice at a fine resolution", Code::RESOURCE_EXHAUSTED, "max_grid_values",
                [&](grpc::ClientContext* c) {
                  v1::GetEsdfSliceRequest r;
                  server::Vec3ToProto({-2e4f, -2e4f, 0}, r.mutable_bounds()->mutable_min_m());
                  server::Vec3ToProto({2e4f, 2e4f, 1}, r.mutable_bounds()->mutable_max_m());
                  r.set_resolution_m(1e-4);
                  v1::EsdfSlice reply;
                  return stub.GetEsdfSlice(c, r, &reply);
                });
}

// Class 2 too: a reply that cannot be sent — distances with gradients (17 bytes a point for 12
// in), a slice larger than the message limit — is refused before it is computed, naming the limit
// (it was computed, then dropped by gRPC as too large to send).
TEST(HostileInput, AReplyThatCannotBeSentIsRefusedBeforeTheWork) {
  auto options = ServiceFixture::DefaultOptions();
  options.service.max_message_bytes = 4 << 20;
  ServiceFixture f(options);
  const std::vector<float> points(3 * 300000, 0.5f);  // 3.6 MB in; 5.1 MB out with gradients
  ExpectRefused(f, "distances with gradients", Code::RESOURCE_EXHAUSTED, "service.max_message_bytes",
                [&](grpc::ClientContext* c) {
                  v1::QueryDistanceRequest r;
                  r.set_points_xyz_f32(client::PackFloats(points));
                  r.set_want_gradients(true);
                  v1::QueryDistanceReply reply;
                  return f.client().stub().QueryDistance(c, r, &reply);
                });
  ExpectRefused(f, "a slice of 1,000 x 1,000 cells", Code::RESOURCE_EXHAUSTED, "service.max_message_bytes",
                [&](grpc::ClientContext* c) {  // 5 MB out: within max_grid_values, not the message
                  v1::GetEsdfSliceRequest r;
                  server::Vec3ToProto({0, 0, 0}, r.mutable_bounds()->mutable_min_m());
                  server::Vec3ToProto({10, 10, 1}, r.mutable_bounds()->mutable_max_m());
                  r.set_resolution_m(0.01);
                  v1::EsdfSlice reply;
                  return f.client().stub().GetEsdfSlice(c, r, &reply);
                });
  grpc::ClientContext c;  // without gradients the same batch is answered
  v1::QueryDistanceRequest r;
  r.set_points_xyz_f32(client::PackFloats(points));
  v1::QueryDistanceReply reply;
  EXPECT_TRUE(f.client().stub().QueryDistance(&c, r, &reply).ok());
  EXPECT_EQ(reply.observed().size(), 300000u);
}

// Class 3: values are validated as the float32 they become, within the map's index range.
TEST(HostileInput, ValuesAreValidatedInTheTypeAndRangeTheyAreUsedIn) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  auto& stub = f.client().stub();
  ExpectRefused(f, "pose at 1e39", Code::INVALID_ARGUMENT, "sensor_pose.translation_m.x", [&](grpc::ClientContext* c) {
    v1::IntegrateDepthRequest r = DepthRequest(0, 8, true);
    r.mutable_sensor_pose()->mutable_translation_m()->set_x(1e39);  // a finite double, infinite as float
    v1::IntegrateReply reply;
    return stub.IntegrateDepth(c, r, &reply);
  });
  ExpectRefused(f, "cloud at 1e30", Code::INVALID_ARGUMENT, "outside the map's range", [&](grpc::ClientContext* c) {
    v1::IntegratePointCloudRequest r = CloudRequest(0, 8, true);
    r.mutable_sensor_pose()->mutable_translation_m()->set_x(1e30);
    v1::IntegrateReply reply;
    return stub.IntegratePointCloud(c, r, &reply);
  });
  ExpectRefused(f, "clear ±1e12 m to free", Code::INVALID_ARGUMENT, "box.min_m", [&](grpc::ClientContext* c) {
    v1::ClearRegionRequest r;
    server::Vec3ToProto(Vec3f::Constant(-1e12f), r.mutable_box()->mutable_min_m());
    server::Vec3ToProto(Vec3f::Constant(1e12f), r.mutable_box()->mutable_max_m());
    r.set_clear_to(v1::CLEAR_TO_FREE);
    v1::ClearRegionReply reply;
    return stub.ClearRegion(c, r, &reply);
  });
  ExpectRefused(f, "slice resolution 1e-300", Code::INVALID_ARGUMENT, "resolution_m", [&](grpc::ClientContext* c) {
    v1::GetEsdfSliceRequest r;
    r.set_resolution_m(1e-300);  // 0 as a float
    v1::EsdfSlice reply;
    return stub.GetEsdfSlice(c, r, &reply);
  });
  ExpectRefused(f, "query point at 1e20", Code::INVALID_ARGUMENT, "outside the map's range",
                [&](grpc::ClientContext* c) {
                  v1::QueryDistanceRequest r;
                  const float p[3] = {1e20f, 0, 0};
                  *r.mutable_points_xyz_f32() = client::PackFloats(p);
                  v1::QueryDistanceReply reply;
                  return stub.QueryDistance(c, r, &reply);
                });
}

// Class 5: work the budgets bound is refused up front, and what runs stops at the caller's deadline.
TEST(HostileInput, RunawayWorkIsBoundedOrStopsAtTheDeadline) {
  auto options = ServiceFixture::DefaultOptions();
  options.service.max_motion_samples = 100000;
  ServiceFixture f(options);
  auto& planning = f.client().planning_stub();
  const std::string robot_id = LoadFreeSphere(f);
  ASSERT_FALSE(robot_id.empty());
  const double a[3] = {-1e6, 0, 0}, b[3] = {1e6, 0, 0};
  ExpectRefused(f, "motions of 2e6 m at 1e-5", Code::RESOURCE_EXHAUSTED, "service.max_motion_samples",
                [&](grpc::ClientContext* c) {
                  v1::CheckMotionsRequest r;
                  r.set_robot_id(robot_id);
                  r.mutable_options()->set_motion_resolution(1e-5);
                  r.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
                  r.set_from_states_f64(client::PackDoubles(a));
                  r.set_to_states_f64(client::PackDoubles(b));
                  v1::CheckMotionsReply reply;
                  return planning.CheckMotions(c, r, &reply);
                });
  ExpectRefused(f, "trajectory with a 2e6 m jump", Code::RESOURCE_EXHAUSTED, "service.max_motion_samples",
                [&](grpc::ClientContext* c) {
                  v1::CheckTrajectoryRequest r;
                  r.set_robot_id(robot_id);
                  r.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
                  const double w[6] = {-1e6, 0, 0, 1e6, 0, 0};
                  r.set_waypoints_f64(client::PackDoubles(w));
                  v1::CheckTrajectoryReply reply;
                  return planning.CheckTrajectory(c, r, &reply);
                });
  // ClearRegion to unknown over a box far wider than the map visits the map's blocks only.
  for (int i = 0; i < 2; ++i) {
    v1::IntegrateReply reply;
    ASSERT_TRUE(f.client().IntegrateDepth(DepthRequest(i, 8, true), &reply).ok());
  }
  v1::ClearRegionRequest clear;
  server::Vec3ToProto(Vec3f::Constant(-1e4f), clear.mutable_box()->mutable_min_m());
  server::Vec3ToProto(Vec3f::Constant(1e4f), clear.mutable_box()->mutable_max_m());
  clear.set_clear_to(v1::CLEAR_TO_UNKNOWN);
  grpc::ClientContext c;
  c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
  v1::ClearRegionReply cleared;
  ASSERT_TRUE(f.client().stub().ClearRegion(&c, clear, &cleared).ok());
  EXPECT_GT(cleared.voxels_changed(), 0u);
  v1::MapInfo info;
  ASSERT_TRUE(f.client().GetMapInfo(&info).ok());
  EXPECT_EQ(info.tsdf().blocks(), 0u);  // everything forgotten
}

TEST(HostileInput, LongChecksStopAtTheCallersDeadline) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  auto& planning = f.client().planning_stub();
  const std::string robot_id = LoadFreeSphere(f);
  ASSERT_FALSE(robot_id.empty());
  v1::CheckMotionsRequest r;
  r.set_robot_id(robot_id);
  r.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
  r.mutable_options()->set_motion_check(v1::MOTION_CHECK_DISCRETE);
  r.mutable_options()->set_motion_resolution(1e-5);
  std::vector<double> from, to;
  for (int i = 0; i < 100; ++i) {
    from.insert(from.end(), {-0.5, 0, 0});
    to.insert(to.end(), {0.49, 0, 0});  // 99,000 samples each: 9.9 M, within the default budget
  }
  r.set_from_states_f64(client::PackDoubles(from));
  r.set_to_states_f64(client::PackDoubles(to));
  grpc::ClientContext c;
  c.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(100));
  v1::CheckMotionsReply reply;
  const grpc::Status s = planning.CheckMotions(&c, r, &reply);
  EXPECT_EQ(s.error_code(), Code::DEADLINE_EXCEEDED) << s.error_message();
  // The daemon is free again at once: the next call is answered.
  v1::MapInfo info;
  EXPECT_TRUE(f.client().GetMapInfo(&info).ok());

  // An optimiser weight that is not finite is the caller's mistake, not an internal error.
  v1::OptimizeRequest o;
  o.set_robot_id(robot_id);
  o.mutable_options()->set_unknown_policy(v1::UNKNOWN_POLICY_FREE);
  const double seed[6] = {-0.5, 0, 0, 0.5, 0, 0};
  o.set_seed_f64(client::PackDoubles(seed));
  o.mutable_optimizer()->set_obstacle_weight(INFINITY);
  ExpectRefused(f, "infinite weight", Code::INVALID_ARGUMENT, "obstacle_weight", [&](grpc::ClientContext* ctx) {
    v1::OptimizeReply reply;
    return planning.Optimize(ctx, o, &reply);
  });
}

// A command that waited in the mapping queue past its caller's deadline is dropped, not run.
TEST(HostileInput, ACommandQueuedPastItsDeadlineIsDropped) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  v1::IntegrateReply reply;
  ASSERT_TRUE(f.client().IntegrateDepth(DepthRequest(0, 8, true), &reply).ok());
  const uint64_t version = Version(f.client());
  const size_t blocks = f.core().Latest()->tsdf->num_blocks();
  Expected<uint64_t> cleared = f.core().ClearMap(Deadline::In(0.0));
  ASSERT_FALSE(cleared.has_value());
  EXPECT_EQ(cleared.error().code(), StatusCode::kDeadlineExceeded) << cleared.error().ToString();
  EXPECT_EQ(Version(f.client()), version);
  EXPECT_EQ(f.core().Latest()->tsdf->num_blocks(), blocks);  // nothing was cleared
  EXPECT_TRUE(f.core().ClearMap(Deadline::In(30.0)).has_value());
  EXPECT_EQ(f.core().Latest()->tsdf->num_blocks(), 0u);
}

// Class 6: a link inside the map directory never leads a save outside it.
TEST(HostileInput, MapPathsNeverFollowLinksOutOfTheMapDirectory) {
  ServiceFixture f(ServiceFixture::DefaultOptions());
  const std::string maps = f.map_dir();
  const std::string dir = TempDir("hostile_paths");
  const std::string outside = dir + "/outside.db";
  fs::create_symlink(outside, maps + "/dangling.db");
  fs::create_symlink(dir, maps + "/up");
  for (const char* rel : {"dangling.db", "up/escaped.db"}) {
    Expected<std::string> p = server::ResolveMapPath(maps, rel);
    ASSERT_FALSE(p.has_value()) << rel << " resolved to " << *p;
    EXPECT_EQ(p.error().code(), StatusCode::kInvalidArgument);
  }
  v1::SaveMapReply save;
  const grpc::Status s = f.client().SaveMap("dangling.db", &save);
  EXPECT_EQ(s.error_code(), Code::INVALID_ARGUMENT) << s.error_message();
  EXPECT_NE(s.error_message().find("symbolic link"), std::string::npos) << s.error_message();
  EXPECT_FALSE(fs::exists(outside));
  EXPECT_TRUE(f.client().SaveMap("inside.db", &save).ok());  // ordinary paths still save
}

}  // namespace
}  // namespace clearance::testing
