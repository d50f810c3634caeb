#include "clearance/mapping/io/dataset.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "clearance/mapping/io/ply.h"
#include "clearance/mapping/io/png.h"
#include "support/test_support.h"

namespace clearance::io {
namespace {

TEST(Replica, ReadsTheSharedOffice0Frames) {
  CLEARANCE_REQUIRE_SHARED("data/replica_office0/cam_params.json");
  const std::string dir = testing::SharedDir() + "/data/replica_office0";
  Expected<std::unique_ptr<Dataset>> ds = OpenDataset("replica:" + dir);
  ASSERT_TRUE(ds.has_value()) << ds.error().ToString();
  EXPECT_EQ((*ds)->num_frames(), 4);
  Expected<Frame> f = (*ds)->LoadFrame(2);
  ASSERT_TRUE(f.has_value()) << f.error().ToString();
  EXPECT_EQ(f->camera.width, 1200);
  EXPECT_EQ(f->camera.height, 680);
  EXPECT_FLOAT_EQ(f->camera.fx, 600.0f);
  EXPECT_FLOAT_EQ(f->camera.cx, 599.5f);
  ASSERT_EQ(f->depth.depth_m.size(), 1200u * 680u);
  size_t valid = 0;
  for (float d : f->depth.depth_m) valid += d > 0.1f && d < 20.0f;
  EXPECT_GT(valid, 1200u * 680u * 9 / 10);  // an indoor render: nearly every pixel returns
  // traj.txt line 3 holds frame 2's pose; its translation is the last column.
  EXPECT_NEAR(f->T_W_S.translation().x(), -0.3231536f, 1e-5f);
  EXPECT_FALSE((*ds)->LoadFrame(4).has_value());
  Expected<GroundTruth> gt = (*ds)->LoadGroundTruth();
  ASSERT_TRUE(gt.has_value());
  ASSERT_TRUE(gt->mesh.has_value());
  EXPECT_EQ(gt->mesh->vertices.size(), 25149u);
  EXPECT_EQ(gt->mesh->triangles.size(), 50000u);
}

TEST(Replica, MissingAndCorruptFilesAreNamed) {
  const std::string dir = testing::TempDir("replica");
  Expected<std::unique_ptr<Dataset>> none = OpenDataset("replica:" + dir);
  ASSERT_FALSE(none.has_value());
  EXPECT_NE(none.error().message().find("cam_params.json"), std::string::npos);
  {
    std::ofstream(dir + "/cam_params.json")
        << R"({"camera": {"w": 8, "h": 4, "fx": 5.0, "fy": 5.0, "cx": 3.5, "cy": 1.5}})";
  }
  none = OpenDataset("replica:" + dir);
  ASSERT_FALSE(none.has_value());
  EXPECT_NE(none.error().message().find("scale"), std::string::npos);
  {
    std::ofstream(dir + "/cam_params.json")
        << R"({"camera": {"w": 8, "h": 4, "fx": 5.0, "fy": 5.0, "cx": 3.5, "cy": 1.5, "scale": 1000.0}})";
    std::ofstream(dir + "/traj.txt") << "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n"
                                     << "2 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n";  // frame 1: not a rotation
  }
  none = OpenDataset("replica:" + dir);
  ASSERT_FALSE(none.has_value());
  EXPECT_NE(none.error().message().find("depth000000.png"), std::string::npos);
  std::filesystem::create_directories(dir + "/results");
  DepthImage d{8, 4, std::vector<float>(32, 1.5f)};
  ASSERT_TRUE(WriteDepthPng(dir + "/results/depth000000.png", d, 1000.0f).ok());
  ASSERT_TRUE(WriteDepthPng(dir + "/results/depth000001.png", d, 1000.0f).ok());
  Expected<std::unique_ptr<Dataset>> ds = OpenDataset("replica:" + dir);
  ASSERT_TRUE(ds.has_value()) << ds.error().ToString();
  ASSERT_EQ((*ds)->num_frames(), 2);
  Expected<Frame> f0 = (*ds)->LoadFrame(0);
  ASSERT_TRUE(f0.has_value());
  EXPECT_FLOAT_EQ(f0->depth.depth_m[5], 1.5f);
  Expected<Frame> f1 = (*ds)->LoadFrame(1);
  ASSERT_FALSE(f1.has_value());  // the bad pose is rejected, naming where it came from
  EXPECT_NE(f1.error().message().find("traj.txt line 2"), std::string::npos) << f1.error().message();
  { std::ofstream(dir + "/results/depth000000.png") << "garbage"; }
  Expected<Frame> corrupt = (*ds)->LoadFrame(0);
  ASSERT_FALSE(corrupt.has_value());
  EXPECT_NE(corrupt.error().message().find("depth000000.png"), std::string::npos);
}

TEST(ThreeDMatch, ReadsAFixtureInMillimetres) {
  const std::string dir = testing::TempDir("3dmatch");
  { std::ofstream(dir + "/camera-intrinsics.txt") << "585 0 320\n0 585 240\n0 0 1\n"; }
  std::filesystem::create_directories(dir + "/seq-01");
  for (int i = 0; i < 3; ++i) {
    char name[64];
    std::snprintf(name, sizeof(name), "%s/seq-01/frame-%06d", dir.c_str(), i);
    Image16 raw{640, 480, std::vector<uint16_t>(640 * 480, static_cast<uint16_t>(1000 + 100 * i))};
    raw.pixels[0] = 0;
    raw.pixels[1] = 65535;  // 7-Scenes' invalid marker
    ASSERT_TRUE(WritePng16(std::string(name) + ".depth.png", raw).ok());
    std::ofstream(std::string(name) + ".pose.txt") << "1 0 0 " << i * 0.1 << "\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
  }
  Expected<std::unique_ptr<Dataset>> ds = OpenDataset("3dmatch:" + dir);
  ASSERT_TRUE(ds.has_value()) << ds.error().ToString();
  ASSERT_EQ((*ds)->num_frames(), 3);
  Expected<Frame> f = (*ds)->LoadFrame(2);
  ASSERT_TRUE(f.has_value()) << f.error().ToString();
  EXPECT_FLOAT_EQ(f->camera.fx, 585.0f);
  EXPECT_FLOAT_EQ(f->camera.cy, 240.0f);
  EXPECT_EQ(f->camera.width, 640);
  EXPECT_FLOAT_EQ(f->depth.depth_m[2], 1.2f);
  EXPECT_EQ(f->depth.depth_m[0], 0.0f);
  EXPECT_EQ(f->depth.depth_m[1], 0.0f);
  EXPECT_NEAR(f->T_W_S.translation().x(), 0.2f, 1e-6f);
  // A corrupt pose file is named.
  { std::ofstream(dir + "/seq-01/frame-000001.pose.txt") << "1 0 0\n"; }
  Expected<Frame> bad = (*ds)->LoadFrame(1);
  ASSERT_FALSE(bad.has_value());
  EXPECT_NE(bad.error().message().find("frame-000001.pose.txt"), std::string::npos);
}

TEST(PlyClouds, ReadsPointCloudsWithPoses) {
  const std::string dir = testing::TempDir("plyclouds");
  TriangleMesh cloud;
  cloud.vertices = {Vec3f(0, 0, 1), Vec3f(0.1f, 0, 1)};
  ASSERT_TRUE(WritePly(dir + "/frame-000000.ply", cloud).ok());
  { std::ofstream(dir + "/frame-000000.pose.txt") << "1 0 0 0\n0 1 0 0\n0 0 1 0.5\n0 0 0 1\n"; }
  Expected<std::unique_ptr<Dataset>> ds = OpenDataset("ply:" + dir);
  ASSERT_TRUE(ds.has_value()) << ds.error().ToString();
  Expected<Frame> f = (*ds)->LoadFrame(0);
  ASSERT_TRUE(f.has_value()) << f.error().ToString();
  EXPECT_FALSE(f->has_depth);
  ASSERT_EQ(f->cloud.points_S.size(), 2u);
  EXPECT_FLOAT_EQ(f->T_W_S.translation().z(), 0.5f);
}

TEST(Datasets, UnknownSpecsAreErrors) {
  EXPECT_EQ(OpenDataset("nonsense").error().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(OpenDataset("kitti:/x").error().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(OpenDataset("synthetic:castle").error().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(OpenDataset("3dmatch:/does/not/exist").error().code(), StatusCode::kNotFound);
}

TEST(Datasets, SyntheticRoomRendersFramesWithItsScene) {
  DatasetOptions options;
  options.max_frames = 2;
  Expected<std::unique_ptr<Dataset>> ds = OpenDataset("synthetic:room", options);
  ASSERT_TRUE(ds.has_value());
  ASSERT_EQ((*ds)->num_frames(), 2);
  Expected<Frame> f = (*ds)->LoadFrame(1);
  ASSERT_TRUE(f.has_value());
  Expected<GroundTruth> gt = (*ds)->LoadGroundTruth();
  ASSERT_TRUE(gt.has_value() && gt->scene.has_value());
  // Every return lies on the scene's surface.
  size_t checked = 0;
  for (int v = 0; v < f->depth.height; v += 16) {
    for (int u = 0; u < f->depth.width; u += 16) {
      const float d = f->depth.at(u, v);
      if (d <= 0) continue;
      const Vec3f p = f->T_W_S * (f->camera.RayThroughPixel(u, v) * d);
      ASSERT_NEAR(gt->scene->SignedDistance(p), 0.0f, 1e-3f);
      ++checked;
    }
  }
  EXPECT_GT(checked, 500u);
}

TEST(Datasets, ReplicaRenderRaycastsTheSharedMesh) {
  CLEARANCE_REQUIRE_SHARED("data/replica_office0/office0_mesh.ply");
  DatasetOptions options;
  options.max_frames = 1;
  options.render_threads = 2;
  Expected<std::unique_ptr<Dataset>> rendered =
      OpenDataset("replica-render:" + testing::SharedDir() + "/data/replica_office0", options);
  ASSERT_TRUE(rendered.has_value()) << rendered.error().ToString();
  Expected<std::unique_ptr<Dataset>> real = OpenDataset("replica:" + testing::SharedDir() + "/data/replica_office0");
  Expected<Frame> a = (*rendered)->LoadFrame(0);
  Expected<Frame> b = (*real)->LoadFrame(0);
  ASSERT_TRUE(a.has_value() && b.has_value());
  // The mesh is a decimated copy of the scan the real frames were rendered from: most pixels
  // agree within 5 cm.
  size_t agree = 0, both = 0;
  for (size_t i = 0; i < a->depth.depth_m.size(); i += 7) {
    if (a->depth.depth_m[i] <= 0 || b->depth.depth_m[i] <= 0) continue;
    ++both;
    agree += std::abs(a->depth.depth_m[i] - b->depth.depth_m[i]) < 0.05f;
  }
  ASSERT_GT(both, 10000u);
  EXPECT_GT(static_cast<double>(agree) / both, 0.9);
}

}  // namespace
}  // namespace clearance::io
