#include "convert.h"

#include <gtest/gtest.h>

#include "clearance/client/client.h"

namespace clearance::server {
namespace {

const float kRange = MaxCoordinateM(0.05f);  // the map range of a 5 cm map

TEST(Convert, PoseRoundTrips) {
  Transform T = Transform::Identity();
  T.linear() = Eigen::AngleAxisf(0.7f, Vec3f(1, 2, 3).normalized()).toRotationMatrix();
  T.translation() = Vec3f(1.5f, -2.0f, 0.25f);
  v1::Pose pose;
  PoseToProto(T, &pose);
  auto back = PoseFromProto(pose, "pose", kRange);
  ASSERT_TRUE(back.has_value());
  EXPECT_TRUE(back->matrix().isApprox(T.matrix(), 1e-6f));
  pose.mutable_rotation()->set_w(pose.rotation().w() * 1.01);
  auto scaled = PoseFromProto(pose, "pose", kRange);
  ASSERT_FALSE(scaled.has_value());
  EXPECT_NE(scaled.error().message().find("pose.rotation"), std::string::npos);
}

TEST(Convert, ObstaclesRoundTripForEveryType) {
  const Eigen::Quaternionf q(Eigen::AngleAxisf(0.4f, Vec3f::UnitY()));
  const Primitive primitives[] = {Primitive::Box({1, 2, 3}, {0.1f, 0.2f, 0.3f}, q), Primitive::Sphere({0, 1, 0}, 0.5f),
                                  Primitive::Cylinder({2, 0, 1}, 0.3f, 0.8f, q),
                                  Primitive::Plane(Vec3f::UnitZ(), 0.2f)};
  for (const Primitive& p : primitives) {
    v1::Obstacle o;
    ObstacleToProto("x", p, &o);
    auto back = ObstacleFromProto(o, "o", kRange);
    ASSERT_TRUE(back.has_value()) << back.error().ToString();
    EXPECT_EQ(back->first, "x");
    for (const Vec3f& point : {Vec3f(0, 0, 0), Vec3f(1, 2, 3.2f), Vec3f(-1, 0.5f, 2)}) {
      EXPECT_NEAR(back->second.SignedDistance(point), p.SignedDistance(point), 1e-5f);
    }
  }
}

TEST(Convert, DepthEncodingsDecodeToMetres) {
  v1::IntegrateDepthRequest r;
  PoseToProto(Transform::Identity(), r.mutable_sensor_pose());
  v1::DepthImage* d = r.mutable_depth();
  d->set_width_px(2);
  d->set_height_px(1);
  d->set_encoding(v1::DEPTH_ENCODING_UINT16);
  d->set_depth_scale_m(0.001);
  const uint16_t mm[2] = {1500, 0};
  d->set_data(std::string(reinterpret_cast<const char*>(mm), 4));
  d->mutable_intrinsics()->set_fx_px(100);
  d->mutable_intrinsics()->set_fy_px(100);
  auto scan = ScanFromProto(r, 100, kRange);
  ASSERT_TRUE(scan.has_value()) << scan.error().ToString();
  EXPECT_NEAR(scan->depth.depth_m[0], 1.5f, 1e-6f);
  EXPECT_EQ(scan->depth.depth_m[1], 0.0f);
  EXPECT_EQ(scan->camera.width, 2);
  d->set_encoding(v1::DEPTH_ENCODING_FLOAT32);
  const float m[2] = {2.25f, 3.5f};
  d->set_data(client::PackFloats(m));
  d->set_depth_scale_m(1.0);
  scan = ScanFromProto(r, 100, kRange);
  ASSERT_TRUE(scan.has_value());
  EXPECT_EQ(scan->depth.depth_m[1], 3.5f);
}

TEST(Convert, EveryStatusCodeMapsToItsGrpcName) {
  for (int c = 0; c <= static_cast<int>(StatusCode::kUnauthenticated); ++c) {
    const auto code = static_cast<StatusCode>(c);
    const grpc::Status g = ToGrpcStatus(Status(code, "m"));
    EXPECT_EQ(static_cast<int>(g.error_code()), c) << StatusCodeName(code);  // gRPC numbers codes the same way
  }
}

}  // namespace
}  // namespace clearance::server
