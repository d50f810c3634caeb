#include "clearance/mapping/mesher.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <tuple>

#include "clearance/mapping/io/ply.h"
#include "support/test_support.h"

namespace clearance {
namespace {

constexpr float kVoxel = 0.04f;

// A sphere fused from 12 views, and the mesh of it.
struct SphereMap {
  Scene scene{{Primitive::Sphere({0.1f, -0.05f, 0.02f}, 0.5f)}};
  TsdfLayer layer{kVoxel};
  TriangleMesh mesh;
  SphereMap() {
    TsdfConfig config;
    config.truncation_m = 3 * kVoxel;
    config.dropoff_epsilon_m = kVoxel;
    auto integrator = TsdfIntegrator::Create(TsdfIntegratorType::kProjective, config);
    testing::IntegrateViews(scene, testing::SmallCamera(), testing::SphereOfViews({0.1f, -0.05f, 0.02f}, 1.8f, 24),
                            integrator->get(), &layer);
    TsdfMesher mesher;
    EXPECT_TRUE(mesher.Rebuild(layer).ok());
    mesh = mesher.Extract();
  }
};

const SphereMap& Sphere() {
  static const SphereMap* map = new SphereMap();
  return *map;
}

TEST(Mesher, SphereVerticesLieOnTheSphere) {
  const SphereMap& s = Sphere();
  ASSERT_GT(s.mesh.triangles.size(), 1000u);
  // The projective TSDF measures distance along viewing rays; where oblique views of a curved
  // surface are averaged in, the zero crossing moves by a fraction of a voxel. Nearly every
  // vertex stays within a quarter voxel, and none beyond half a voxel.
  std::vector<float> errors;
  for (const Vec3f& v : s.mesh.vertices) errors.push_back(std::abs(s.scene.SignedDistance(v)));
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() * 99 / 100], 0.25f * kVoxel);
  EXPECT_LT(errors.back(), 0.5f * kVoxel);
}

TEST(Mesher, NormalsAndWindingPointOutward) {
  const SphereMap& s = Sphere();
  const Vec3f c(0.1f, -0.05f, 0.02f);
  ASSERT_EQ(s.mesh.normals.size(), s.mesh.vertices.size());
  for (size_t i = 0; i < s.mesh.vertices.size(); ++i) {
    ASSERT_GT(s.mesh.normals[i].dot((s.mesh.vertices[i] - c).normalized()), 0.9f);
  }
  for (const Eigen::Vector3i& t : s.mesh.triangles) {
    const Vec3f& a = s.mesh.vertices[t[0]];
    const Vec3f n = (s.mesh.vertices[t[1]] - a).cross(s.mesh.vertices[t[2]] - a);
    ASSERT_GE(n.dot(a - c), 0.0f);
  }
}

TEST(Mesher, NoDuplicatedSeamVerticesAndAClosedSurface) {
  const SphereMap& s = Sphere();
  std::map<std::tuple<float, float, float>, int> seen;
  for (const Vec3f& v : s.mesh.vertices) ASSERT_TRUE(seen.emplace(std::make_tuple(v.x(), v.y(), v.z()), 0).second);
  // Closed and manifold: every edge is shared by exactly two triangles.
  std::map<std::pair<int, int>, int> edges;
  for (const Eigen::Vector3i& t : s.mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      const int a = t[k], b = t[(k + 1) % 3];
      ++edges[{std::min(a, b), std::max(a, b)}];
    }
  }
  size_t open = 0;
  for (const auto& [edge, count] : edges) open += count != 2;
  EXPECT_EQ(open, 0u);
}

TEST(Mesher, IncrementalUpdateEqualsRebuild) {
  const Scene scene({Primitive::Box({0, 0, 1.5f}, {0.3f, 0.3f, 0.3f}), Primitive::Plane({0, 0, -1}, -2.2f)});
  TsdfLayer layer(kVoxel);
  TsdfConfig config;
  config.truncation_m = 3 * kVoxel;
  config.dropoff_epsilon_m = kVoxel;
  auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, config));
  TsdfMesher incremental;
  const SceneRayCaster caster(scene);
  for (const Transform& T : testing::RingOfViews({0, 0, 1.5f}, 1.5f, 0.0f, 5)) {
    auto r =
        integrator->IntegrateDepth(RenderDepth(caster, testing::SmallCamera(), T), testing::SmallCamera(), T, &layer);
    ASSERT_TRUE(r.has_value());
    incremental.Update(layer, r->touched_blocks, r->removed_blocks);
  }
  TsdfMesher full;
  ASSERT_TRUE(full.Rebuild(layer).ok());
  const TriangleMesh a = incremental.Extract(), b = full.Extract();
  EXPECT_EQ(a.vertices.size(), b.vertices.size());
  EXPECT_EQ(a.triangles.size(), b.triangles.size());
  EXPECT_GT(a.triangles.size(), 100u);
}

// A rebuild past the caller's deadline stops with its status and keeps no partial mesh.
TEST(Mesher, RebuildStopsAtTheDeadline) {
  const SphereMap& s = Sphere();
  TsdfMesher mesher;
  const Status late = mesher.Rebuild(s.layer, Deadline::In(0.0));
  EXPECT_EQ(late.code(), StatusCode::kDeadlineExceeded) << late.ToString();
  EXPECT_NE(late.message().find("meshing"), std::string::npos) << late.message();
  EXPECT_EQ(mesher.num_mesh_blocks(), 0u);
  bool cancel = true;
  const Status cancelled =
      mesher.Rebuild(s.layer, Deadline::At(Deadline::Clock::time_point::max(), [&] { return cancel; }));
  EXPECT_EQ(cancelled.code(), StatusCode::kCancelled) << cancelled.ToString();
  cancel = false;
  ASSERT_TRUE(mesher.Rebuild(s.layer, Deadline::At(Deadline::Clock::time_point::max(), [&] { return cancel; })).ok());
  EXPECT_EQ(mesher.Extract().triangles.size(), s.mesh.triangles.size());
}

TEST(Ply, WrittenMeshReadsBackIdentical) {
  const SphereMap& s = Sphere();
  const std::string path = testing::TempDir("ply") + "/sphere.ply";
  ASSERT_TRUE(io::WritePly(path, s.mesh).ok());
  Expected<TriangleMesh> back = io::ReadPly(path);
  ASSERT_TRUE(back.has_value()) << back.error().ToString();
  ASSERT_EQ(back->vertices.size(), s.mesh.vertices.size());
  ASSERT_EQ(back->triangles.size(), s.mesh.triangles.size());
  for (size_t i = 0; i < s.mesh.vertices.size(); ++i) {
    ASSERT_EQ(back->vertices[i], s.mesh.vertices[i]);
    ASSERT_EQ(back->normals[i], s.mesh.normals[i]);
  }
  for (size_t i = 0; i < s.mesh.triangles.size(); ++i) ASSERT_EQ(back->triangles[i], s.mesh.triangles[i]);
}

}  // namespace
}  // namespace clearance
