#include "clearance/mapping/scene.h"

#include <gtest/gtest.h>

#include <random>

#include "clearance/mapping/triangle_mesh.h"

namespace clearance {
namespace {

constexpr float kExact = 1e-5f;  // float round-off on metre-scale quantities

TEST(Primitive, SignedDistancesAtKnownPoints) {
  const Primitive box = Primitive::Box({1, 0, 0}, {0.5f, 0.25f, 0.25f});
  EXPECT_NEAR(box.SignedDistance({2, 0, 0}), 0.5f, kExact);
  EXPECT_NEAR(box.SignedDistance({1, 0, 0}), -0.25f, kExact);
  EXPECT_NEAR(box.SignedDistance({1.5f + 0.3f, 0.25f + 0.4f, 0}), 0.5f, kExact);  // to an edge
  const Primitive rotated =
      Primitive::Box({0, 0, 0}, {1, 0.1f, 0.1f}, Eigen::Quaternionf(Eigen::AngleAxisf(M_PI / 2, Vec3f::UnitZ())));
  EXPECT_NEAR(rotated.SignedDistance({0, 1.5f, 0}), 0.5f, kExact);
  EXPECT_NEAR(rotated.SignedDistance({0.6f, 0, 0}), 0.5f, kExact);
  EXPECT_NEAR(Primitive::Sphere({0, 0, 1}, 0.5f).SignedDistance({0, 0, 0}), 0.5f, kExact);
  const Primitive cyl = Primitive::Cylinder({0, 0, 0}, 0.5f, 1.0f);
  EXPECT_NEAR(cyl.SignedDistance({1, 0, 0}), 0.5f, kExact);
  EXPECT_NEAR(cyl.SignedDistance({0, 0, 1.5f}), 0.5f, kExact);
  EXPECT_NEAR(cyl.SignedDistance({0, 0, 0}), -0.5f, kExact);
  EXPECT_NEAR(Primitive::Plane({0, 0, 1}, 0.2f).SignedDistance({3, -2, 1.2f}), 1.0f, kExact);
}

TEST(Primitive, RayCastHitsWhereTheSignedDistanceVanishes) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1, 1);
  const Scene scene({Primitive::Box({0, 0, 0}, {0.4f, 0.3f, 0.2f},
                                    Eigen::Quaternionf(Eigen::AngleAxisf(0.3f, Vec3f(1, 2, 3).normalized()))),
                     Primitive::Sphere({1, 1, 0}, 0.3f), Primitive::Cylinder({-1, 0.5f, 0}, 0.2f, 0.5f),
                     Primitive::Plane({0, 0, 1}, -1.0f)});
  int hits = 0;
  for (int i = 0; i < 500; ++i) {
    const Vec3f origin(3 * u(rng), 3 * u(rng), 2 + u(rng));
    const Vec3f dir = (Vec3f(u(rng), u(rng), u(rng)) * 0.8f - origin).normalized();
    const float t = scene.RayCast(origin, dir, 0, 20);
    if (t < 0) continue;
    ++hits;
    EXPECT_NEAR(scene.SignedDistance(origin + dir * t), 0.0f, 1e-4f);
    // Nothing is hit earlier: the ray stays in free space before t.
    for (float s = 0; s < t - 1e-3f; s += 0.01f) ASSERT_GT(scene.SignedDistance(origin + dir * s), -1e-4f);
  }
  EXPECT_GT(hits, 300);
}

TEST(Renderer, DepthOfAPlaneFacingTheCamera) {
  const Scene scene({Primitive::Plane({0, 0, -1}, -2.0f)});  // the plane z = 2, free below
  const PinholeCamera camera{64, 48, 50, 50, 31.5f, 23.5f};
  const DepthImage depth = RenderDepth(SceneRayCaster(scene), camera, Transform::Identity());
  for (float d : depth.depth_m) ASSERT_NEAR(d, 2.0f, 1e-4f);  // z-depth, not range
}

TEST(Renderer, NoiseIsSeededAndThreadIndependent) {
  const Scene scene({Primitive::Plane({0, 0, -1}, -2.0f)});
  const PinholeCamera camera{64, 48, 50, 50, 31.5f, 23.5f};
  RenderOptions a;
  a.noise_stddev_m = 0.01f;
  a.seed = 3;
  RenderOptions b = a;
  b.threads = 2;
  const DepthImage da = RenderDepth(SceneRayCaster(scene), camera, Transform::Identity(), a);
  const DepthImage db = RenderDepth(SceneRayCaster(scene), camera, Transform::Identity(), b);
  EXPECT_EQ(da.depth_m, db.depth_m);
  double sq = 0;
  for (float d : da.depth_m) sq += (d - 2.0) * (d - 2.0);
  EXPECT_NEAR(std::sqrt(sq / da.depth_m.size()), 0.01, 0.002);
}

TEST(Renderer, LidarRangesMatchAFloorAtKnownHeight) {
  const Scene scene({Primitive::Plane({0, 0, 1}, 0.0f)});
  Transform T = Transform::Identity();
  T.translation() = Vec3f(0, 0, 1);
  LidarModel lidar;
  lidar.rings = 4;
  lidar.azimuth_steps = 90;
  lidar.min_elevation_rad = -0.6f;
  lidar.max_elevation_rad = 0.3f;  // upward beams see nothing
  const PointCloud cloud = RenderLidar(SceneRayCaster(scene), lidar, T);
  EXPECT_EQ(cloud.points_S.size(), 2u * 90u);  // the two downward rings hit the floor
  for (const Vec3f& p : cloud.points_S) EXPECT_NEAR((T * p).z(), 0.0f, 1e-4f);
}

TEST(MeshBvh, RayCastAndDistanceMatchBruteForceOnABox) {
  // A unit cube as 12 triangles.
  TriangleMesh mesh;
  for (int i = 0; i < 8; ++i) mesh.vertices.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    mesh.triangles.emplace_back(q[0], q[1], q[2]);
    mesh.triangles.emplace_back(q[0], q[2], q[3]);
  }
  const MeshBvh bvh(mesh);
  const Primitive cube = Primitive::Box({0.5f, 0.5f, 0.5f}, {0.5f, 0.5f, 0.5f});
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-2, 3);
  for (int i = 0; i < 300; ++i) {
    const Vec3f p(u(rng), u(rng), u(rng));
    EXPECT_NEAR(bvh.Distance(p), std::abs(cube.SignedDistance(p)), 1e-4f);
    const Vec3f dir = (Vec3f(0.5f, 0.5f, 0.5f) + 0.3f * Vec3f(u(rng), u(rng), u(rng)) / 3 - p).normalized();
    if (cube.SignedDistance(p) <= 0) continue;
    EXPECT_NEAR(bvh.CastRay(p, dir, 0, 100), cube.RayCast(p, dir, 0, 100), 1e-4f);
  }
}

TEST(Scene, BuiltInRoomHasAFloorAtZeroAndFreeSpaceInside) {
  const Scene room = Scene::Room();
  EXPECT_NEAR(room.SignedDistance({0, 0.5f, 0.5f}), 0.5f, 1e-4f);  // 0.5 m above the floor, clear of all
  EXPECT_LT(room.SignedDistance({1.5f, 1.0f, 0.73f}), 0.0f);       // inside the table top
  EXPECT_GT(room.SignedDistance({0.0f, 0.0f, 1.5f}), 0.3f);
}

// Analytic gradients equal central differences of the exact distance wherever it is smooth, and
// the distance they come with is the plain one.
TEST(Primitive, AnalyticGradientsMatchFiniteDifferences) {
  const Eigen::Quaternionf q(Eigen::AngleAxisf(0.6f, Vec3f(1, 2, 0.5f).normalized()));
  const Primitive primitives[] = {Primitive::Box({0.2f, -0.1f, 0.3f}, {0.4f, 0.25f, 0.15f}, q),
                                  Primitive::Sphere({0.1f, 0.2f, -0.2f}, 0.35f),
                                  Primitive::Cylinder({-0.1f, 0.0f, 0.1f}, 0.2f, 0.4f, q),
                                  Primitive::Plane(Vec3f(0.3f, -0.2f, 1.0f).normalized(), 0.1f)};
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (const Primitive& p : primitives) {
    int compared = 0;
    for (int i = 0; i < 500; ++i) {
      const Vec3f x(u(rng), u(rng), u(rng));
      Vec3f g;
      const float d = p.SignedDistance(x, &g);
      ASSERT_EQ(d, p.SignedDistance(x));
      ASSERT_NEAR(g.norm(), 1.0f, 1e-5f);
      constexpr float kStep = 1e-3f;
      Vec3f numeric;
      for (int a = 0; a < 3; ++a) {
        Vec3f lo = x, hi = x;
        lo[a] -= kStep;
        hi[a] += kStep;
        numeric[a] = (p.SignedDistance(hi) - p.SignedDistance(lo)) / (2 * kStep);
      }
      if (std::abs(numeric.norm() - 1.0f) > 1e-2f) continue;  // a kink (medial set) within the stencil
      ++compared;
      EXPECT_LT((g - numeric).norm(), 2e-2f) << "type " << static_cast<int>(p.type) << " at " << x.transpose();
    }
    EXPECT_GT(compared, 400);
  }
}

}  // namespace
}  // namespace clearance
