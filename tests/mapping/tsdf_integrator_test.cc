#include "clearance/mapping/tsdf_integrator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "support/test_support.h"

namespace clearance {

// Names the integrator in test listings instead of printing its bytes.
void PrintTo(TsdfIntegratorType type, std::ostream* os) { *os << TsdfIntegratorTypeName(type); }

namespace {

using testing::IntegrateViews;
using testing::RingOfViews;
using testing::SmallCamera;

constexpr float kVoxel = 0.05f;
constexpr float kTruncation = 3 * kVoxel;

// An error statistic over the observed voxels near a scene's surface.
struct NearSurfaceError {
  size_t voxels{0};      // observed voxels with |exact SDF| below the band checked
  size_t wrong_sign{0};  // of those beyond half a voxel from the surface, sign disagrees
  float p50_m{0};        // median of |D − exact|
  float p95_m{0};        // 95th percentile of |D − exact|
  float max_m{0};
};

NearSurfaceError Compare(const TsdfLayer& layer, const Scene& scene, float band_m) {
  NearSurfaceError e;
  std::vector<float> errors;
  layer.ForEachBlock([&](const BlockIndex& b, const TsdfBlock& block) {
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      const TsdfVoxel& v = block.voxels[i];
      if (v.weight <= 0) continue;
      const Vec3f x = VoxelCenter(GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i)), layer.voxel_size_m());
      const float exact = scene.SignedDistance(x);
      if (std::abs(exact) > band_m) continue;
      ++e.voxels;
      errors.push_back(std::abs(v.distance_m - exact));
      if (std::abs(exact) > 0.5f * layer.voxel_size_m() && (v.distance_m < 0) != (exact < 0)) ++e.wrong_sign;
    }
  });
  if (errors.empty()) return e;
  std::sort(errors.begin(), errors.end());
  e.p50_m = errors[errors.size() / 2];
  e.p95_m = errors[errors.size() * 95 / 100];
  e.max_m = errors.back();
  return e;
}

Scene SphereAndBox() {
  return Scene({Primitive::Sphere({0, 0, 0.5f}, 0.4f),
                Primitive::Box({0.9f, 0.0f, 0.3f}, {0.2f, 0.3f, 0.3f},
                               Eigen::Quaternionf(Eigen::AngleAxisf(0.4f, Vec3f::UnitZ()))),
                Primitive::Plane({0, 0, 1}, 0.0f)});
}

Scene Objects() {
  Scene s = SphereAndBox();
  return Scene({s.primitives()[0], s.primitives()[1]});
}

std::unique_ptr<TsdfIntegrator> Make(TsdfIntegratorType type, TsdfConfig config = {}) {
  config.truncation_m = kTruncation;
  config.dropoff_epsilon_m = kVoxel;
  auto integrator = TsdfIntegrator::Create(type, config);
  EXPECT_TRUE(integrator.has_value()) << integrator.error().ToString();
  return std::move(*integrator);
}

class EveryIntegrator : public ::testing::TestWithParam<TsdfIntegratorType> {};

// Within a voxel of the surface, the fused TSDF approaches the exact signed distance. A TSDF
// measures distance along viewing rays (projective) or to the measured point (raycasting), which
// exceeds the Euclidean distance by 1/cos of the incidence angle, and views from all around
// average such overestimates in; so the bound is statistical: the median error under half a
// voxel, the 95th percentile under one voxel, and the sign right beyond half a voxel from the
// surface for 99 % of voxels (measured: median 0.46, p95 0.94 voxel for projective).
TEST_P(EveryIntegrator, FusedDistanceMatchesExactSdfNearTheSurface) {
  const Scene scene = Objects();
  TsdfLayer layer(kVoxel);
  auto integrator = Make(GetParam());
  IntegrateViews(scene, SmallCamera(), testing::SphereOfViews({0.4f, 0, 0.4f}, 2.2f, 20), integrator.get(), &layer);
  const NearSurfaceError e = Compare(layer, scene, kVoxel);
  ASSERT_GT(e.voxels, 1500u);
  // The fast integrator drops rays by design, so fewer measurements average out: 1.5× looser.
  const float slack = GetParam() == TsdfIntegratorType::kFast ? 1.5f : 1.0f;
  EXPECT_LT(e.p50_m, slack * 0.5f * kVoxel);
  EXPECT_LT(e.p95_m, slack * 1.0f * kVoxel) << "max " << e.max_m;
  EXPECT_LT(static_cast<double>(e.wrong_sign) / e.voxels, 0.01) << e.wrong_sign << " of " << e.voxels;
}

// Without carving, only blocks within the truncation band of an observed surface are allocated:
// every block's centre lies within τ plus half a block diagonal of the true surface.
TEST_P(EveryIntegrator, AllocatesBlocksOnlyWhereObserved) {
  const Scene scene = SphereAndBox();
  TsdfLayer layer(kVoxel);
  TsdfConfig config;
  config.voxel_carving = false;
  auto integrator = Make(GetParam(), config);
  IntegrateViews(scene, SmallCamera(), RingOfViews({0.3f, 0, 0.4f}, 2.0f, 0.8f, 4), integrator.get(), &layer);
  ASSERT_GT(layer.num_blocks(), 10u);
  const float reach = kTruncation + 0.5f * std::sqrt(3.0f) * layer.block_size_m();
  layer.ForEachBlock([&](const BlockIndex& b, const TsdfBlock& block) {
    const Vec3f c = BlockOrigin(b, layer.block_size_m()) + Vec3f::Constant(0.5f * layer.block_size_m());
    EXPECT_LT(std::abs(scene.SignedDistance(c)), reach) << "block " << b.x << " " << b.y << " " << b.z;
    bool observed = false;
    for (const TsdfVoxel& v : block.voxels) observed |= v.weight > 0;
    EXPECT_TRUE(observed) << "an allocated block holds no observed voxel";
  });
}

TEST_P(EveryIntegrator, InvalidReturnsAreCountedAndSkipped) {
  const PinholeCamera camera{4, 2, 4, 4, 1.5f, 0.5f};
  DepthImage depth{4,
                   2,
                   {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(), 0.0f, -1.0f, 0.05f,
                    9.0f, 1.0f, 1.0f}};
  TsdfLayer layer(kVoxel);
  auto integrator = Make(GetParam());
  Expected<IntegrationReport> r = integrator->IntegrateDepth(depth, camera, Transform::Identity(), &layer);
  ASSERT_TRUE(r.has_value()) << r.error().ToString();
  EXPECT_EQ(r->points_total, 8u);
  EXPECT_EQ(r->skipped_invalid, 4u);    // NaN, Inf, 0, −1
  EXPECT_EQ(r->skipped_too_close, 1u);  // 5 cm < min_ray_length_m
  EXPECT_EQ(r->skipped_too_far, 1u);    // 9 m > max_ray_length_m
  EXPECT_EQ(r->points_integrated, 2u);
  // Only the two valid returns at 1 m left a trace: nothing beyond 1 m + τ was touched.
  layer.ForEachBlock([&](const BlockIndex& b, const TsdfBlock&) {
    EXPECT_LT(BlockOrigin(b, layer.block_size_m()).z(), 1.0f + kTruncation + 1e-3f);
  });
}

TEST_P(EveryIntegrator, EmptyScanIsValidAndChangesNothing) {
  TsdfLayer layer(kVoxel);
  auto integrator = Make(GetParam());
  const PinholeCamera camera = SmallCamera();
  DepthImage empty{camera.width, camera.height, std::vector<float>(camera.width * camera.height, 0.0f)};
  Expected<IntegrationReport> r = integrator->IntegrateDepth(empty, camera, Transform::Identity(), &layer);
  ASSERT_TRUE(r.has_value()) << r.error().ToString();
  EXPECT_EQ(layer.num_blocks(), 0u);
  EXPECT_TRUE(r->touched_blocks.empty());
  if (GetParam() != TsdfIntegratorType::kProjective) {
    Expected<IntegrationReport> rp = integrator->IntegratePoints(PointCloud{}, Transform::Identity(), &layer);
    ASSERT_TRUE(rp.has_value());
    EXPECT_EQ(layer.num_blocks(), 0u);
  }
}

TEST_P(EveryIntegrator, BadPosesAreRejectedAndNothingIsFused) {
  const Scene scene({Primitive::Plane({0, 0, -1}, -1.0f)});
  const PinholeCamera camera = SmallCamera();
  const DepthImage depth = RenderDepth(SceneRayCaster(scene), camera, Transform::Identity());
  TsdfLayer layer(kVoxel);
  auto integrator = Make(GetParam());
  Transform scaled = Transform::Identity();
  scaled.linear() *= 1.01f;  // not orthonormal beyond 1e-3
  Transform nan = Transform::Identity();
  nan.translation().x() = std::numeric_limits<float>::quiet_NaN();
  Transform mirrored = Transform::Identity();
  mirrored.linear()(0, 0) = -1.0f;
  for (const Transform& bad : {scaled, nan, mirrored}) {
    Expected<IntegrationReport> r = integrator->IntegrateDepth(depth, camera, bad, &layer);
    ASSERT_FALSE(r.has_value());
    EXPECT_EQ(r.error().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(r.error().message().find("pose"), std::string::npos) << r.error().message();
  }
  EXPECT_EQ(layer.num_blocks(), 0u);
  Transform almost = Transform::Identity();
  almost.linear() *= 1.0004f;  // within the 1e-3 tolerance
  EXPECT_TRUE(integrator->IntegrateDepth(depth, camera, almost, &layer).has_value());
}

TEST_P(EveryIntegrator, MismatchedImageAndBadCameraAreErrors) {
  TsdfLayer layer(kVoxel);
  auto integrator = Make(GetParam());
  PinholeCamera camera = SmallCamera();
  DepthImage small{10, 10, std::vector<float>(100, 1.0f)};
  auto r = integrator->IntegrateDepth(small, camera, Transform::Identity(), &layer);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message().find("camera"), std::string::npos);
  DepthImage truncated{camera.width, camera.height, std::vector<float>(10, 1.0f)};
  EXPECT_FALSE(integrator->IntegrateDepth(truncated, camera, Transform::Identity(), &layer).has_value());
  camera.fx = -1;
  DepthImage ok{camera.width, camera.height, std::vector<float>(camera.width * camera.height, 1.0f)};
  r = integrator->IntegrateDepth(ok, camera, Transform::Identity(), &layer);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message().find("fx"), std::string::npos);
  EXPECT_EQ(layer.num_blocks(), 0u);
}

TEST_P(EveryIntegrator, DecayRemovesStaleBlocks) {
  const Scene scene({Primitive::Plane({0, 0, -1}, -1.0f)});
  const PinholeCamera camera = SmallCamera();
  TsdfConfig config;
  config.decay_factor = 0.5f;
  config.min_weight = 0.1f;
  config.weight_function = WeightFunction::kConstant;
  auto integrator = Make(GetParam(), config);
  TsdfLayer layer(kVoxel);
  IntegrateViews(scene, camera, {Transform::Identity()}, integrator.get(), &layer);
  const size_t blocks = layer.num_blocks();
  ASSERT_GT(blocks, 0u);
  float max_weight = 0;
  layer.ForEachBlock([&](const BlockIndex&, const TsdfBlock& b) {
    for (const TsdfVoxel& v : b.voxels) max_weight = std::max(max_weight, v.weight);
  });
  // The heaviest voxel falls below min_weight after exactly n halvings.
  int n = 0;
  for (float w = max_weight; w >= config.min_weight; w *= config.decay_factor) ++n;
  DepthImage empty{camera.width, camera.height, std::vector<float>(camera.width * camera.height, 0.0f)};
  size_t removed = 0;
  for (int i = 0; i < n; ++i) {
    auto r = integrator->IntegrateDepth(empty, camera, Transform::Identity(), &layer);
    ASSERT_TRUE(r.has_value());
    removed += r->removed_blocks.size();
    if (i + 1 < n) {
      ASSERT_GT(layer.num_blocks(), 0u) << "all blocks gone after " << i + 1 << " of " << n;
    }
  }
  EXPECT_EQ(removed, blocks);
  EXPECT_EQ(layer.num_blocks(), 0u);
}

TEST_P(EveryIntegrator, TwoThreadsGiveTheSameMapAsOne) {
  const Scene scene = SphereAndBox();
  TsdfConfig two;
  two.threads = 2;
  TsdfLayer a(kVoxel), b(kVoxel);
  auto one_thread = Make(GetParam());
  auto two_threads = Make(GetParam(), two);
  const auto views = RingOfViews({0.3f, 0, 0.4f}, 2.0f, 0.8f, 3);
  IntegrateViews(scene, SmallCamera(), views, one_thread.get(), &a);
  IntegrateViews(scene, SmallCamera(), views, two_threads.get(), &b);
  ASSERT_EQ(a.num_blocks(), b.num_blocks());
  // Threads own blocks (projective) or voxels (raycasting) and every voxel sees its updates in
  // the same order, so the maps are bit-identical.
  a.ForEachBlock([&](const BlockIndex& index, const TsdfBlock& block) {
    const TsdfBlock* other = b.GetBlock(index);
    ASSERT_NE(other, nullptr);
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      ASSERT_EQ(block.voxels[i].distance_m, other->voxels[i].distance_m);
      ASSERT_EQ(block.voxels[i].weight, other->voxels[i].weight);
    }
  });
}

INSTANTIATE_TEST_SUITE_P(AllTypes, EveryIntegrator,
                         ::testing::Values(TsdfIntegratorType::kProjective, TsdfIntegratorType::kSimple,
                                           TsdfIntegratorType::kMerged, TsdfIntegratorType::kFast),
                         [](const auto& info) { return std::string(TsdfIntegratorTypeName(info.param)); });

// The budget estimate is taken before any work, so it must not fall below what a scan really
// touches: each view's touched blocks, depth image and point cloud alike, with voxel carving and
// with clearing rays.
TEST_P(EveryIntegrator, ScanBudgetEstimateIsNotBelowTheBlocksAScanTouches) {
  const Scene scene = SphereAndBox();
  for (const bool clearing : {false, true}) {
    TsdfConfig config;
    config.truncation_m = kTruncation;
    config.dropoff_epsilon_m = kVoxel;
    config.clear_invalid_returns = clearing;
    auto integrator = Make(GetParam(), config);
    TsdfLayer layer(kVoxel);
    for (const Transform& T : RingOfViews({0.3f, 0, 0.4f}, 2.0f, 0.8f, 6)) {
      const DepthImage depth = RenderDepth(SceneRayCaster(scene), SmallCamera(), T);
      const bool image = GetParam() == TsdfIntegratorType::kProjective;
      const PointCloud cloud = DepthToPointCloud(depth, SmallCamera());
      const double estimate = image ? EstimateDepthScanBlocks(depth, SmallCamera(), integrator->config(), kVoxel)
                                    : EstimateCloudScanBlocks(cloud, integrator->config(), kVoxel);
      TsdfLayer fresh(kVoxel);  // every block the scan touches is new here
      auto report = image ? integrator->IntegrateDepth(depth, SmallCamera(), T, &fresh)
                          : integrator->IntegratePoints(cloud, T, &fresh);
      ASSERT_TRUE(report.has_value()) << report.error().ToString();
      EXPECT_GE(estimate, static_cast<double>(report->touched_blocks.size())) << "clearing " << clearing;
      EXPECT_GT(report->touched_blocks.size(), 0u);
    }
  }
  // A scan over the budget is refused before anything is fused.
  TsdfConfig tight;
  tight.truncation_m = kTruncation;
  tight.dropoff_epsilon_m = kVoxel;
  tight.max_blocks_per_scan = 1;
  auto integrator = Make(GetParam(), tight);
  const Transform T = RingOfViews({0.3f, 0, 0.4f}, 2.0f, 0.8f, 1)[0];
  const DepthImage depth = RenderDepth(SceneRayCaster(scene), SmallCamera(), T);
  TsdfLayer layer(kVoxel);
  auto refused = GetParam() == TsdfIntegratorType::kProjective
                     ? integrator->IntegrateDepth(depth, SmallCamera(), T, &layer)
                     : integrator->IntegratePoints(DepthToPointCloud(depth, SmallCamera()), T, &layer);
  ASSERT_FALSE(refused.has_value());
  EXPECT_EQ(refused.error().code(), StatusCode::kResourceExhausted);
  EXPECT_NE(refused.error().message().find("max_blocks_per_scan"), std::string::npos);
  EXPECT_EQ(layer.num_blocks(), 0u);
}

// The estimate assumes a centred principal point; an off-centre one (or a turned camera) can
// reach more blocks than it says. The projective integrator counts the blocks it selects before
// it changes anything: with the budget at the estimate, a scan either stays within it or is
// refused with the layer as it was (no decay, no block).
// A refused scan leaves the layer as it was: the same blocks, bit for bit.
void ExpectLayerUnchanged(const TsdfLayer& before, const TsdfLayer& layer) {
  ASSERT_EQ(layer.num_blocks(), before.num_blocks());
  before.ForEachBlock([&](const BlockIndex& b, const TsdfBlock& block) {
    const TsdfBlock* now = layer.GetBlock(b);
    ASSERT_NE(now, nullptr);
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      ASSERT_EQ(now->voxels[i].weight, block.voxels[i].weight);
      ASSERT_EQ(now->voxels[i].distance_m, block.voxels[i].distance_m);
    }
  });
}

TEST(ProjectiveTsdfIntegrator, NeverFusesMoreBlocksThanTheBudget) {
  Scene scene;
  testing::AddClosedRoom(&scene, 3.0f);
  TsdfConfig config;
  config.truncation_m = 0.1f;
  config.dropoff_epsilon_m = 0.02f;
  config.decay_factor = 0.5f;  // a refused scan must not decay the layer either
  int refused_by_count = 0;
  for (const float centre : {0.5f, 2.0f, -1.0f}) {
    for (const float roll : {0.0f, 0.7f}) {
      SCOPED_TRACE(::testing::Message() << "principal point at " << centre << " of the image, roll " << roll);
      PinholeCamera camera = SmallCamera();
      camera.cx = centre * static_cast<float>(camera.width);
      camera.cy = centre * static_cast<float>(camera.height);
      Transform T = LookAt(Vec3f(0.5f, 0.2f, 0.1f), Vec3f(2.0f, 1.3f, -0.7f));
      T.linear() = T.linear() * Eigen::AngleAxisf(roll, Vec3f::UnitZ()).toRotationMatrix();
      const DepthImage depth = RenderDepth(SceneRayCaster(scene), camera, T);
      TsdfConfig budget = config;
      budget.max_blocks_per_scan =
          static_cast<int64_t>(std::ceil(EstimateDepthScanBlocks(depth, camera, config, 0.02f)));
      auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, budget));
      // A layer that already holds a scan (from a centred camera, without the budget).
      TsdfLayer layer(0.02f);
      auto unbounded = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, config));
      ASSERT_TRUE(
          unbounded->IntegrateDepth(RenderDepth(SceneRayCaster(scene), SmallCamera(), T), SmallCamera(), T, &layer)
              .has_value());
      const TsdfLayer before = layer.ShareBlocks();
      auto report = integrator->IntegrateDepth(depth, camera, T, &layer);
      if (report.has_value()) {
        EXPECT_LE(static_cast<int64_t>(report->touched_blocks.size()), budget.max_blocks_per_scan);
        continue;
      }
      ASSERT_EQ(report.error().code(), StatusCode::kResourceExhausted) << report.error().ToString();
      refused_by_count += report.error().message().find("reaches more than") != std::string::npos;
      ExpectLayerUnchanged(before, layer);
    }
  }
  // The principal point at (−w, −h) reaches 2,165 blocks where the estimate says 2,109.
  EXPECT_GE(refused_by_count, 1);
}

// The ray-casting integrators count the blocks their rays cross before they change anything: a
// cloud of short rays from a sensor just off a block corner (each crosses up to four blocks in
// less than a block's length) either stays within a budget at its estimate or is refused with
// the layer as it was (no decay, no block).
TEST(RaycastTsdfIntegrator, NeverFusesMoreBlocksThanTheBudget) {
  for (const TsdfIntegratorType type :
       {TsdfIntegratorType::kSimple, TsdfIntegratorType::kMerged, TsdfIntegratorType::kFast}) {
    for (const int rays : {1, 3, 12}) {
      SCOPED_TRACE(::testing::Message() << TsdfIntegratorTypeName(type) << ", " << rays << " rays");
      TsdfConfig config;
      config.truncation_m = 0.1f;
      config.dropoff_epsilon_m = 0.05f;
      config.decay_factor = 0.5f;
      config.min_ray_length_m = 0.01f;
      PointCloud cloud;
      for (int i = 0; i < rays; ++i) {
        const float a = 0.5f * static_cast<float>(i);
        cloud.points_S.push_back(0.02f * Vec3f(1.0f + std::cos(a), 1.0f + std::sin(a), 1.0f + 0.3f * a).normalized());
      }
      Transform T = Transform::Identity();
      T.translation() = Vec3f(-0.001f, -0.002f, -0.0015f);  // just below the corner of block (0, 0, 0)
      TsdfConfig budget = config;
      budget.max_blocks_per_scan = static_cast<int64_t>(std::ceil(EstimateCloudScanBlocks(cloud, config, 0.05f)));
      auto made = TsdfIntegrator::Create(type, budget);
      ASSERT_TRUE(made.has_value()) << made.error().ToString();
      auto integrator = std::move(*made);
      // A layer that already holds the same scan from farther back (without the budget).
      TsdfLayer layer(0.05f);
      Transform back = T;
      back.translation() -= Vec3f(0.3f, 0.3f, 0.3f);
      auto unbounded = std::move(*TsdfIntegrator::Create(type, config));
      ASSERT_TRUE(unbounded->IntegratePoints(cloud, back, &layer).has_value());
      const TsdfLayer before = layer.ShareBlocks();
      auto report = integrator->IntegratePoints(cloud, T, &layer);
      if (report.has_value()) {
        EXPECT_LE(static_cast<int64_t>(report->touched_blocks.size()), budget.max_blocks_per_scan);
        int64_t blocks = 0;
        layer.ForEachBlock([&](const BlockIndex& b, const TsdfBlock&) { blocks += before.GetBlock(b) == nullptr; });
        EXPECT_LE(blocks, budget.max_blocks_per_scan);
        continue;
      }
      ASSERT_EQ(report.error().code(), StatusCode::kResourceExhausted) << report.error().ToString();
      EXPECT_NE(report.error().message().find("max_blocks_per_scan"), std::string::npos);
      ExpectLayerUnchanged(before, layer);
    }
  }
}

TEST(TsdfConfig, EachInvalidFieldIsNamed) {
  struct Case {
    const char* field;
    void (*breaker)(TsdfConfig*);
  };
  const Case cases[] = {
      {"truncation_m", [](TsdfConfig* c) { c->truncation_m = 0; }},
      {"max_weight", [](TsdfConfig* c) { c->max_weight = -1; }},
      {"dropoff_epsilon_m", [](TsdfConfig* c) { c->dropoff_epsilon_m = 1.0f; }},
      {"min_ray_length_m", [](TsdfConfig* c) { c->min_ray_length_m = -0.1f; }},
      {"max_ray_length_m", [](TsdfConfig* c) { c->max_ray_length_m = 0.05f; }},
      {"clearing_distance_m", [](TsdfConfig* c) { c->clearing_distance_m = 0; }},
      {"decay_factor", [](TsdfConfig* c) { c->decay_factor = 1.5f; }},
      {"min_weight", [](TsdfConfig* c) { c->min_weight = -1; }},
      {"start_voxel_subsampling", [](TsdfConfig* c) { c->raycast.start_voxel_subsampling = 0; }},
      {"threads", [](TsdfConfig* c) { c->threads = 0; }},
  };
  EXPECT_TRUE(TsdfConfig{}.Validate().ok());
  for (const Case& c : cases) {
    TsdfConfig config;
    c.breaker(&config);
    const Status s = config.Validate();
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << c.field;
    EXPECT_NE(s.message().find(c.field), std::string::npos) << s.message();
    EXPECT_FALSE(TsdfIntegrator::Create(TsdfIntegratorType::kMerged, config).has_value());
  }
}

TEST(TsdfIntegrator, ProjectiveNeedsAnImage) {
  auto integrator = Make(TsdfIntegratorType::kProjective);
  TsdfLayer layer(kVoxel);
  auto r = integrator->IntegratePoints(PointCloud{{Vec3f(0, 0, 1)}, {}}, Transform::Identity(), &layer);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code(), StatusCode::kFailedPrecondition);
}

// One camera looking straight at a wall at depth 2 m along +z: the voxel column on the optical
// axis sees exactly one measurement, so its weight is the weight function itself.
struct AxisProbe {
  TsdfVoxel in_front;  // centre 1 voxel in front of the wall
  TsdfVoxel behind;    // centre 2.5 voxels behind the wall (in the drop-off)
};

AxisProbe ProbeWall(TsdfIntegratorType type, const TsdfConfig& config) {
  const Scene wall({Primitive::Plane({0, 0, -1}, -2.0f)});  // surface z = 2, solid beyond
  const PinholeCamera camera{33, 33, 40, 40, 16, 16};
  Transform T = Transform::Identity();
  T.translation() = Vec3f(0.5f * kVoxel, 0.5f * kVoxel, 0.0f);  // optical axis through voxel centres
  TsdfLayer layer(kVoxel);
  auto integrator = Make(type, config);
  const DepthImage depth = RenderDepth(SceneRayCaster(wall), camera, T);
  EXPECT_TRUE(integrator->IntegrateDepth(depth, camera, T, &layer).has_value());
  // The wall at z = 2.0 is a voxel face: voxel 38's centre is 0.025 m... choose centres by index.
  const TsdfVoxel* front = layer.GetVoxel({0, 0, 38});  // centre z = 1.925: 0.075 m in front
  const TsdfVoxel* back = layer.GetVoxel({0, 0, 42});   // centre z = 2.125: 0.125 m behind
  AxisProbe p;
  if (front) p.in_front = *front;
  if (back) p.behind = *back;
  return p;
}

TEST(Weighting, EachFunctionGivesItsDefinedWeight) {
  for (TsdfIntegratorType type : {TsdfIntegratorType::kProjective, TsdfIntegratorType::kSimple}) {
    SCOPED_TRACE(std::string(TsdfIntegratorTypeName(type)));
    TsdfConfig c;
    c.weight_dropoff = false;
    c.weight_function = WeightFunction::kConstant;
    AxisProbe p = ProbeWall(type, c);
    EXPECT_FLOAT_EQ(p.in_front.weight, 1.0f);
    EXPECT_NEAR(p.in_front.distance_m, 0.075f, 1e-3f);
    EXPECT_NEAR(p.behind.distance_m, -0.125f, 1e-3f);
    c.weight_function = WeightFunction::kInverseSquare;
    p = ProbeWall(type, c);
    EXPECT_NEAR(p.in_front.weight, 1.0f / (2.0f * 2.0f), 1e-4f);  // z of the measured point = 2 m
    if (type == TsdfIntegratorType::kProjective) {
      c.weight_function = WeightFunction::kProjectedArea;
      p = ProbeWall(type, c);
      EXPECT_NEAR(p.in_front.weight, 40.0f * 40.0f * kVoxel * kVoxel / 4.0f, 1e-3f);  // fx·fy·v²/z²
    }
  }
}

TEST(Weighting, DropoffFallsLinearlyBehindTheSurface) {
  TsdfConfig c;
  c.weight_function = WeightFunction::kConstant;
  c.weight_dropoff = true;
  const AxisProbe p = ProbeWall(TsdfIntegratorType::kProjective, c);
  EXPECT_FLOAT_EQ(p.in_front.weight, 1.0f);  // in front: full weight
  // d = −0.125: w = (τ + d) / (τ − ε) = 0.025 / 0.1.
  EXPECT_NEAR(p.behind.weight, 0.25f, 1e-3f);
}

TEST(Weighting, WeightIsCappedAtMaxWeight) {
  TsdfConfig c;
  c.weight_function = WeightFunction::kConstant;
  c.max_weight = 3.0f;
  const Scene wall({Primitive::Plane({0, 0, -1}, -2.0f)});
  TsdfLayer layer(kVoxel);
  auto integrator = Make(TsdfIntegratorType::kProjective, c);
  IntegrateViews(wall, SmallCamera(), std::vector<Transform>(5, Transform::Identity()), integrator.get(), &layer);
  layer.ForEachBlock([](const BlockIndex&, const TsdfBlock& block) {
    for (const TsdfVoxel& v : block.voxels) ASSERT_LE(v.weight, 3.0f);
  });
  const TsdfVoxel* v = layer.GetVoxel({0, 0, 38});
  ASSERT_NE(v, nullptr);
  EXPECT_FLOAT_EQ(v->weight, 3.0f);
}

TEST(Weighting, ConfidenceScalesWeightsAndMergedBundlesTakeTheMean) {
  TsdfConfig c;
  c.weight_function = WeightFunction::kConstant;
  c.weight_dropoff = false;
  c.use_confidence = true;
  // 50 points inside one voxel at 2 m along +z, confidence 0.4.
  PointCloud cloud;
  for (int i = 0; i < 50; ++i) {
    cloud.points_S.emplace_back(0.01f + 0.0005f * i, 0.02f, 2.01f);
    cloud.confidence.push_back(0.4f);
  }
  for (TsdfIntegratorType type : {TsdfIntegratorType::kSimple, TsdfIntegratorType::kMerged}) {
    TsdfLayer layer(kVoxel);
    auto integrator = Make(type, c);
    ASSERT_TRUE(integrator->IntegratePoints(cloud, Transform::Identity(), &layer).has_value());
    const TsdfVoxel* v = layer.GetVoxel({0, 0, 38});
    ASSERT_NE(v, nullptr);
    // simple: 50 rays of weight 0.4 each; merged: one bundle whose weight is the mean, 0.4.
    EXPECT_NEAR(v->weight, type == TsdfIntegratorType::kSimple ? 20.0f : 0.4f, 1e-3f) << TsdfIntegratorTypeName(type);
  }
  PointCloud bad = cloud;
  bad.confidence[3] = 1.5f;
  TsdfLayer layer(kVoxel);
  auto r = Make(TsdfIntegratorType::kSimple, c)->IntegratePoints(bad, Transform::Identity(), &layer);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message().find("confidence[3]"), std::string::npos);
}

TEST(Raycasting, MergedAgreesWithSimple) {
  const Scene scene = SphereAndBox();
  TsdfLayer simple(kVoxel), merged(kVoxel);
  auto s = Make(TsdfIntegratorType::kSimple);
  auto m = Make(TsdfIntegratorType::kMerged);
  const auto views = RingOfViews({0.3f, 0, 0.4f}, 2.0f, 0.8f, 6);
  IntegrateViews(scene, SmallCamera(), views, s.get(), &simple);
  IntegrateViews(scene, SmallCamera(), views, m.get(), &merged);
  std::vector<float> diffs;
  simple.ForEachBlock([&](const BlockIndex& b, const TsdfBlock& block) {
    const TsdfBlock* other = merged.GetBlock(b);
    if (other == nullptr) return;
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      if (block.voxels[i].weight <= 0 || other->voxels[i].weight <= 0) continue;
      if (std::abs(block.voxels[i].distance_m) >= kTruncation) continue;  // compare inside the band
      diffs.push_back(std::abs(block.voxels[i].distance_m - other->voxels[i].distance_m));
    }
  });
  ASSERT_GT(diffs.size(), 1000u);
  std::sort(diffs.begin(), diffs.end());
  // Merging moves each ray's end by at most half a voxel diagonal within its voxel.
  EXPECT_LT(diffs[diffs.size() / 2], 0.25f * kVoxel);
  EXPECT_LT(diffs[diffs.size() * 95 / 100], 0.87f * kVoxel);
}

// A thin wall (one voxel thick) seen by rays that graze it. Of the wall voxels that hold a
// measured point (the surface this scan saw), return the fraction that still reads as surface
// (D < half a voxel): without anti-grazing, the free-space updates of rays passing along the wall
// toward farther parts of it erase many of them; with it they survive.
double SurvivingWallFraction(TsdfIntegratorType type, bool anti_grazing) {
  const Scene wall({Primitive::Box({0.0f, 2.0f, 0.0f}, {0.5f * kVoxel, 2.0f, 1.0f})});  // x ∈ ±v/2, y ∈ [0, 4]
  const PinholeCamera camera{200, 150, 150, 150, 99.5f, 74.5f};
  const Transform T = LookAt(Vec3f(-0.3f, -0.5f, 0.0f), Vec3f(0.05f, 3.0f, 0.0f));
  TsdfConfig c;
  c.raycast.anti_grazing = anti_grazing;
  c.max_ray_length_m = 6.0f;
  TsdfLayer layer(kVoxel);
  auto integrator = Make(type, c);
  const DepthImage depth = RenderDepth(SceneRayCaster(wall), camera, T);
  EXPECT_TRUE(integrator->IntegrateDepth(depth, camera, T, &layer).has_value());
  absl::flat_hash_set<GlobalVoxelIndex, IndexHash> surface;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const float d = depth.at(u, v);
      if (d > 0) surface.insert(GlobalVoxelFromPoint(T * (camera.RayThroughPixel(u, v) * d), 1.0f / kVoxel));
    }
  }
  size_t total = 0, surviving = 0;
  for (const GlobalVoxelIndex& g : surface) {
    const TsdfVoxel* v = layer.GetVoxel(g);
    ++total;
    if (v != nullptr && v->weight > 0 && v->distance_m < 0.5f * kVoxel) ++surviving;
  }
  EXPECT_GT(total, 200u);
  return static_cast<double>(surviving) / static_cast<double>(total);
}

TEST(Raycasting, AntiGrazingKeepsThinWallsThatGrazingRaysErode) {
  for (TsdfIntegratorType type : {TsdfIntegratorType::kSimple, TsdfIntegratorType::kMerged}) {
    const double without = SurvivingWallFraction(type, false);
    const double with = SurvivingWallFraction(type, true);
    EXPECT_GT(with, 0.9) << TsdfIntegratorTypeName(type);
    EXPECT_LT(without, 0.75) << TsdfIntegratorTypeName(type);
  }
}

TEST(Raycasting, ClearingRaysFreeSpaceWhereNothingReturns) {
  const Scene wall({Primitive::Plane({0, 0, -1}, -2.0f)});  // surface at z = 2
  const PinholeCamera camera = SmallCamera();
  TsdfConfig c;
  c.clear_invalid_returns = true;
  c.clearing_distance_m = 1.5f;
  c.weight_function = WeightFunction::kConstant;
  c.weight_dropoff = false;
  for (TsdfIntegratorType type : {TsdfIntegratorType::kProjective, TsdfIntegratorType::kSimple}) {
    SCOPED_TRACE(std::string(TsdfIntegratorTypeName(type)));
    TsdfLayer layer(kVoxel);
    auto integrator = Make(type, c);
    IntegrateViews(wall, camera, {Transform::Identity()}, integrator.get(), &layer);
    const TsdfVoxel* near_ptr = layer.GetVoxel({0, 0, 28});  // centre z = 1.425: inside the clearing
    const TsdfVoxel* band_ptr = layer.GetVoxel({0, 0, 39});  // centre z = 1.975: beyond it, in the band
    ASSERT_NE(near_ptr, nullptr);
    ASSERT_NE(band_ptr, nullptr);
    const TsdfVoxel near_before = *near_ptr, band_before = *band_ptr;
    DepthImage none{camera.width, camera.height, std::vector<float>(camera.width * camera.height, 0.0f)};
    for (int i = 0; i < 3; ++i) {
      auto r = integrator->IntegrateDepth(none, camera, Transform::Identity(), &layer);
      ASSERT_TRUE(r.has_value());
      EXPECT_GT(r->clearing_rays, 0u);
    }
    const TsdfVoxel near_after = *layer.GetVoxel({0, 0, 28});
    const TsdfVoxel band_after = *layer.GetVoxel({0, 0, 39});
    // Free: the weighted mean of truncation distances (within rounding: clang's build lands ~10
    // ULPs below, GCC's on it).
    EXPECT_NEAR(near_after.distance_m, kTruncation, 1e-6f);
    EXPECT_GT(near_after.weight, near_before.weight);  // and observed again, three times
    EXPECT_FLOAT_EQ(band_after.distance_m, band_before.distance_m);
    EXPECT_FLOAT_EQ(band_after.weight, band_before.weight);
  }
}

}  // namespace
}  // namespace clearance
