#include "service_fixture.h"

#include <gtest/gtest.h>

#include "convert.h"
#include "support/test_support.h"

namespace clearance::testing {
namespace {

Transform View(int i, int n) { return RingOfViews(Vec3f::Zero(), 1.6f, 0.4f, n)[i]; }

}  // namespace

Scene ServiceScene() {
  Scene scene;
  AddClosedRoom(&scene, 2.5f);
  scene.Add(Primitive::Sphere({0.3f, 0.2f, 0.0f}, 0.45f));
  scene.Add(Primitive::Box({-0.7f, -0.5f, -0.3f}, {0.25f, 0.3f, 0.4f}));
  return scene;
}

v1::IntegrateDepthRequest DepthRequest(int i, int n, bool wait) {
  const Scene scene = ServiceScene();
  const PinholeCamera camera = SmallCamera();
  const Transform T = View(i, n);
  const DepthImage depth = RenderDepth(SceneRayCaster(scene), camera, T);
  v1::IntegrateDepthRequest r;
  r.set_sensor_id("test");
  r.set_stamp_ns(i);
  server::PoseToProto(T, r.mutable_sensor_pose());
  r.set_wait_until_integrated(wait);
  v1::DepthImage* d = r.mutable_depth();
  d->set_width_px(depth.width);
  d->set_height_px(depth.height);
  d->set_encoding(v1::DEPTH_ENCODING_FLOAT32);
  d->set_depth_scale_m(1.0);
  *d->mutable_data() = client::PackFloats(depth.depth_m);
  d->mutable_intrinsics()->set_fx_px(camera.fx);
  d->mutable_intrinsics()->set_fy_px(camera.fy);
  d->mutable_intrinsics()->set_cx_px(camera.cx);
  d->mutable_intrinsics()->set_cy_px(camera.cy);
  return r;
}

v1::IntegratePointCloudRequest CloudRequest(int i, int n, bool wait) {
  const Scene scene = ServiceScene();
  const Transform T = View(i, n);
  const PointCloud cloud = DepthToPointCloud(RenderDepth(SceneRayCaster(scene), SmallCamera(), T), SmallCamera());
  v1::IntegratePointCloudRequest r;
  r.set_sensor_id("cloud");
  server::PoseToProto(T, r.mutable_sensor_pose());
  r.set_wait_until_integrated(wait);
  *r.mutable_points_xyz_f32() =
      std::string(reinterpret_cast<const char*>(cloud.points_S.data()), cloud.points_S.size() * sizeof(Vec3f));
  return r;
}

ServiceFixture::Options ServiceFixture::DefaultOptions() {
  Options o;
  o.map.voxel_size_m = 0.1f;
  o.map.tsdf.truncation_m = 0.3f;
  o.map.esdf.max_distance_m = 2.0f;
  o.service.listen_address = "127.0.0.1:0";
  return o;
}

ServiceFixture::ServiceFixture(const Options& options) {
  map_dir_ = TempDir("service");
  server::ServiceConfig service = options.service;
  service.map_directory = map_dir_;
  auto core = server::MapCore::Create(options.map);
  EXPECT_TRUE(core.has_value()) << core.error().ToString();
  core_ = std::move(*core);
  service_ = std::make_unique<server::MapServiceImpl>(core_.get(), service, options.token);
  planning_service_ = std::make_unique<server::PlanningServiceImpl>(core_.get(), service, options.token);
  grpc::ServerBuilder builder;
  builder.AddListeningPort("127.0.0.1:0", options.credentials ? options.credentials : grpc::InsecureServerCredentials(),
                           &port_);
  builder.SetMaxReceiveMessageSize(static_cast<int>(service.max_message_bytes));
  builder.RegisterService(service_.get());
  builder.RegisterService(planning_service_.get());
  server_ = builder.BuildAndStart();
  EXPECT_NE(port_, 0);
  client::ClientOptions c;
  c.token = options.token;
  c.timeout_s = 60;
  if (options.credentials == nullptr) client_ = NewClient(c);
}

std::unique_ptr<client::Client> ServiceFixture::NewClient(client::ClientOptions options) const {
  options.address = "127.0.0.1:" + std::to_string(port_);
  std::string error;
  auto c = client::Client::Create(options, &error);
  EXPECT_NE(c, nullptr) << error;
  return c;
}

ServiceFixture::~ServiceFixture() {
  if (server_) server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
  if (core_) core_->Shutdown();
}

}  // namespace clearance::testing
