// PerceiveScene: how far the perceived distances near boxes are from the truth, at the two
// truncations the planning benchmark compares (its perceived maps are made this way).

#include "clearance/mapping/occupancy/perceive.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/scene.h"
#include "support/test_support.h"

namespace clearance::occupancy {
namespace {

struct FaceError {
  double mean_m{0.0};     // mapped distance − exact distance
  double over_m{0.0};     // the largest overestimate (the map says farther than the truth)
  double largest_m{0.0};  // the largest |error|
};

// The harness's perception: 2 cm voxels, the given truncation and drop-off (in voxels).
// The plain map (sites at TSDF crossings only), which the tests below add sites to one by one.
PerceiveConfig Harness(float truncation_voxels, float dropoff_voxels) {
  PerceiveConfig config;
  config.edge_sites = config.frontier_sites = config.return_sites = false;
  config.voxel_size_m = 0.02f;
  config.truncation_voxels = truncation_voxels;
  config.dropoff_voxels = dropoff_voxels;
  config.camera = testing::SmallCamera();
  config.occupancy = false;
  config.max_range_m = 5.0f;
  config.clear_no_return_m = 0.0f;
  return config;
}

// `object` in a closed room, as the views see it.
Scene ObjectInARoom(const Primitive& object, float view_radius_m) {
  Scene scene;
  scene.Add(object);
  testing::AddClosedRoom(&scene, std::max(1.5f, view_radius_m + 0.5f));
  return scene;
}

// The scene perceived from 24 views around the object.
Expected<PerceivedMap> Perceive(const Scene& scene, const PerceiveConfig& config, float view_radius_m) {
  return PerceiveScene(SceneRayCaster(scene), testing::SphereOfViews({0, 0, 0}, view_radius_m, 24), config);
}

// The ESDF of `seen` at observed points 1 to 4 cm from `object`'s surface.
Expected<FaceError> SurfaceError(const Primitive& object, const PerceivedMap& seen, const PerceiveConfig& config) {
  const EsdfField field(seen.esdf, config.max_distance_m);
  CLEARANCE_ASSIGN_OR_RETURN(std::vector<testing::SurfaceSample> samples,
                             testing::ErrorsNearSurface(field, object, 0.4f, 0.01f, 0.04f, 4000, 3,
                                                        /*skip_unobserved=*/false));
  FaceError e;
  for (const testing::SurfaceSample& s : samples) {
    e.mean_m += s.error_m;
    e.over_m = std::max(e.over_m, s.error_m);
    e.largest_m = std::max(e.largest_m, std::abs(s.error_m));
  }
  e.mean_m /= static_cast<double>(samples.size());
  return e;
}

// `object` in a closed room, seen from 24 views around it, and the error near it.
Expected<FaceError> SurfaceError(const Primitive& object, const PerceiveConfig& config, float view_radius_m = 1.0f) {
  CLEARANCE_ASSIGN_OR_RETURN(PerceivedMap seen, Perceive(ObjectInARoom(object, view_radius_m), config, view_radius_m));
  return SurfaceError(object, seen, config);
}

// Under a sanitizer, where each perception takes minutes, the tests below look at their first
// object only.
template <typename T>
std::vector<T> UnderSanitizerTheFirst(std::vector<T> all) {
  if (testing::kUnderSanitizer) all.resize(1);
  return all;
}

// A turned cube and a can: convex edges, corners and a rim off the voxel grid.
std::vector<std::pair<const char*, Primitive>> TurnedCubeAndCan() {
  return UnderSanitizerTheFirst<std::pair<const char*, Primitive>>(
      {{"7 cm cube turned 30 degrees",
        Primitive::Box({0, 0, 0}, {0.035f, 0.035f, 0.035f},
                       Eigen::Quaternionf(Eigen::AngleAxisf(0.5236f, Vec3f(0.3f, 0.2f, 1.0f).normalized())))},
       {"can (r 3 cm, h 14 cm)", Primitive::Cylinder({0, 0, 0}, 0.03f, 0.07f)}});
}

// Truncation 2 and edge sites.
PerceiveConfig EdgeSites() {
  PerceiveConfig config = Harness(2.0f, 1.0f);
  config.edge_sites = true;
  return config;
}

void PrintChange(const char* name, const FaceError& before, const FaceError& after) {
  std::printf("%s: over at worst %.1f -> %.1f mm, |error| %.1f -> %.1f mm, mean %.2f -> %.2f mm\n", name,
              1000 * before.over_m, 1000 * after.over_m, 1000 * before.largest_m, 1000 * after.largest_m,
              1000 * before.mean_m, 1000 * after.mean_m);
}

// Near a box's faces the mapped distance is within a few millimetres of the truth; near its edges
// and corners the surface sites (zero crossings on the voxel grid's edges) lie up to a voxel
// from the edge, and the map says farther than the truth by up to 0.7 voxel: what a margin must
// cover (the planning benchmark's 1.5 cm at 2 cm voxels). A truncation of two voxels thickens
// thin objects less than three (higher mean), and is no less exact near the edges. Edge sites
// (sites at the box's edges and corners) cut the overestimate: measured at truncation 2, without /
// with: cube 10.3 / 8.5 mm, bar 13.2 / 5.9 mm, plate 12.5 / 10.7 mm.
TEST(PerceiveScene, DistancesNearABoxAreWithinAVoxelOfTheTruth) {
  const std::vector<std::pair<const char*, Primitive>> objects =
      UnderSanitizerTheFirst<std::pair<const char*, Primitive>>(
          {{"7 cm cube", Primitive::Box({0, 0, 0}, {0.035f, 0.035f, 0.035f})},
           {"4 cm bar", Primitive::Box({0, 0, 0}, {0.02f, 0.3f, 0.02f})},
           {"2 cm plate", Primitive::Box({0, 0, 0}, {0.01f, 0.3f, 0.3f})}});
  for (const auto& [name, object] : objects) {
    double mean[2];
    FaceError at_two;
    for (int i = 0; i < 2; ++i) {
      const float truncation = i == 0 ? 3.0f : 2.0f;
      Expected<FaceError> e = SurfaceError(object, Harness(truncation, 1.0f));
      ASSERT_TRUE(e.has_value()) << name << ": " << e.error().ToString();
      EXPECT_LT(e->over_m, 0.7 * 0.02) << name << ", truncation " << truncation;
      EXPECT_LT(e->largest_m, 0.7 * 0.02) << name << ", truncation " << truncation;
      EXPECT_LT(std::abs(e->mean_m), 0.004) << name << ", truncation " << truncation;
      mean[i] = e->mean_m;
      at_two = *e;  // the last is truncation 2
    }
    EXPECT_GT(mean[1], mean[0]) << name;
    PerceiveConfig with_edges = Harness(2.0f, 1.0f);
    with_edges.edge_sites = true;
    Expected<FaceError> edges = SurfaceError(object, with_edges);
    ASSERT_TRUE(edges.has_value()) << name << ": " << edges.error().ToString();
    EXPECT_LT(edges->over_m, 0.9 * at_two.over_m) << name;
    EXPECT_LT(edges->largest_m, 0.7 * 0.02) << name;
    EXPECT_LT(std::abs(edges->mean_m), 0.004) << name;
  }
}

// EsdfConfig::return_sites: past the convex edges of a turned cube and the rim of a can,
// projective fusion carves the voxels beside a silhouette (+τ from pixels that see past it), and
// the grid's crossings lie up to a voxel short of the edge; the returns the cameras measured
// there are nearer than any crossing. Every voxel they change holds the distance to a measured
// point, so no nearer than the truth. Measured (edge sites on; without / with return sites):
// cube over 17.2 / 6.9 mm at worst, mean 4.14 / 1.27 mm; can 11.8 / 7.2 mm, mean 1.35 / −0.13 mm.
TEST(PerceiveScene, ReturnSitesShrinkTheOverstatementPastCornersAndRims) {
  for (const auto& [name, object] : TurnedCubeAndCan()) {
    SCOPED_TRACE(name);
    const PerceiveConfig nearest = EdgeSites();
    PerceiveConfig returns = nearest;
    returns.return_sites = true;
    const Scene scene = ObjectInARoom(object, 1.0f);
    Expected<PerceivedMap> a = Perceive(scene, nearest, 1.0f), b = Perceive(scene, returns, 1.0f);
    ASSERT_TRUE(a.has_value()) << a.error().ToString();
    ASSERT_TRUE(b.has_value()) << b.error().ToString();
    Expected<FaceError> before = SurfaceError(object, *a, nearest), after = SurfaceError(object, *b, returns);
    ASSERT_TRUE(before.has_value()) << before.error().ToString();
    ASSERT_TRUE(after.has_value()) << after.error().ToString();
    PrintChange(name, *before, *after);
    EXPECT_LT(after->over_m, 0.8 * before->over_m);
    EXPECT_LT(after->mean_m, before->mean_m);
    EXPECT_LT(after->largest_m, 0.7 * 0.02);

    // The voxels the returns changed, against the exact distance to the scene's surfaces.
    size_t changed = 0;
    b->esdf->ForEachBlock([&](const BlockIndex& index, const EsdfBlock& block) {
      const EsdfBlock* old = a->esdf->GetBlock(index);
      ASSERT_NE(old, nullptr);
      for (int i = 0; i < kVoxelsPerBlock; ++i) {
        const float d = std::abs(block.voxels[i].distance_m);
        if (!block.voxels[i].observed() || !(d < std::abs(old->voxels[i].distance_m) - 1e-6f)) continue;
        ++changed;
        const Vec3f c = VoxelCenter(GlobalVoxelFromBlockAndVoxel(index, VoxelFromLinear(i)), 0.02f);
        float truth = std::numeric_limits<float>::infinity();
        for (const Primitive& p : scene.primitives()) truth = std::min(truth, std::abs(p.SignedDistance(c)));
        ASSERT_GE(d, truth - 1e-4f) << "voxel at " << c.transpose();
      }
    });
    EXPECT_GT(changed, 100u);
  }
}

TEST(PerceiveScene, RejectsATruncationWithinItsDropoff) {
  PerceiveConfig config;
  config.truncation_voxels = 1.0f;
  config.dropoff_voxels = 1.0f;
  const Scene scene({Primitive::Plane({0, 0, -1}, -2.0f)});
  Expected<PerceivedMap> seen = PerceiveScene(SceneRayCaster(scene), {Transform::Identity()}, config);
  ASSERT_FALSE(seen.has_value());
  EXPECT_NE(seen.error().message().find("truncation_voxels"), std::string::npos) << seen.error().ToString();
  config.truncation_voxels = 3.0f;
  config.dropoff_voxels = 0.0f;
  EXPECT_FALSE(PerceiveScene(SceneRayCaster(scene), {Transform::Identity()}, config).has_value());
}

}  // namespace
}  // namespace clearance::occupancy
