#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <tuple>
#include <utility>
#include <vector>

#include "clearance/mapping/compact_esdf_field.h"
#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/esdf_integrator.h"
#include "clearance/mapping/sphere_check.h"
#include "clearance/mapping/surface_returns.h"
#include "support/test_support.h"

namespace clearance {
namespace {

constexpr float kVoxel = 0.05f;

// A random scene of 3 primitives in a 2 m cube, fused from 20 views around it.
struct FusedScene {
  Scene scene;
  TsdfLayer tsdf{kVoxel};
  explicit FusedScene(uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-0.6f, 0.6f), r(0.15f, 0.35f);
    scene.Add(Primitive::Sphere({u(rng), u(rng), u(rng)}, r(rng)));
    scene.Add(Primitive::Box({u(rng), u(rng), u(rng)}, {r(rng), r(rng), r(rng)},
                             Eigen::Quaternionf(Eigen::AngleAxisf(u(rng) * 3, Vec3f(u(rng), u(rng), 1).normalized()))));
    scene.Add(
        Primitive::Cylinder({u(rng), u(rng), u(rng)}, 0.5f * r(rng), r(rng),
                            Eigen::Quaternionf(Eigen::AngleAxisf(u(rng) * 3, Vec3f(1, u(rng), u(rng)).normalized()))));
    TsdfConfig config;
    config.truncation_m = 3 * kVoxel;
    config.dropoff_epsilon_m = kVoxel;
    config.max_ray_length_m = 3.0f;
    auto integrator = TsdfIntegrator::Create(TsdfIntegratorType::kProjective, config);
    testing::IntegrateViews(scene, testing::SmallCamera(), testing::SphereOfViews({0, 0, 0}, 2.0f, 20),
                            integrator->get(), &tsdf);
  }
};

EsdfLayer Batch(const TsdfLayer& tsdf, EsdfConfig config = {}, SurfaceReturns* returns = nullptr) {
  EsdfLayer esdf(tsdf.voxel_size_m());
  auto updater = EsdfUpdater::Create(EsdfUpdaterType::kBatch, config);
  EXPECT_TRUE(updater.has_value());
  (*updater)->set_returns(returns);
  auto report = (*updater)->Rebuild(tsdf, &esdf);
  EXPECT_TRUE(report.has_value()) << report.error().ToString();
  return esdf;
}

// The transform finds, for every voxel, a site at the smallest centre distance: exactly the
// brute-force minimum over all sites (squared distances are integers in voxel units).
// With edge sites too (their points are up to √3 voxels from their centres, so the nearest site
// by centre owns the nearest point less often), and with frontier sites.
TEST(EsdfBatch, NearestSiteEqualsBruteForceOnRandomScenes) {
  for (const auto& [seed, edges, frontier] : {std::tuple{1u, false, false},
                                              {2u, false, false},
                                              {3u, false, false},
                                              {1u, true, false},
                                              {2u, true, false},
                                              {3u, true, false},
                                              {1u, false, true},
                                              {2u, true, true}}) {
    SCOPED_TRACE(::testing::Message() << "seed " << seed << (edges ? ", edge sites" : "")
                                      << (frontier ? ", frontier sites" : ""));
    const FusedScene fused(seed);
    EsdfConfig config;
    config.max_distance_m = 10.0f;  // no cap: every voxel is compared
    config.edge_sites = edges;
    config.frontier_sites = frontier;
    const EsdfLayer esdf = Batch(fused.tsdf, config);
    const std::vector<SurfaceSite> sites = ExtractSurfaceSites(fused.tsdf, config.min_weight, config.site_rule());
    ASSERT_GT(sites.size(), 500u);
    size_t checked = 0, subvoxel_off = 0;
    float subvoxel_max_m = 0;
    double subvoxel_sum = 0;
    int stride = 0;
    esdf.ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
      for (int i = 0; i < kVoxelsPerBlock; ++i) {
        // Every 5th voxel keeps the brute force quick; every 20th under a sanitizer (the same
        // scenes and sites, a quarter of the comparisons).
        if (++stride % (testing::kUnderSanitizer ? 20 : 5) != 0) continue;
        const EsdfVoxel& v = block.voxels[i];
        ASSERT_TRUE(v.has_site());
        const GlobalVoxelIndex g = GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i));
        const Vec3f c = VoxelCenter(g, kVoxel);
        int64_t best_sq = INT64_MAX;
        float best_point = 1e9f;
        for (const SurfaceSite& s : sites) {
          const int64_t dx = s.voxel.x - g.x, dy = s.voxel.y - g.y, dz = s.voxel.z - g.z;
          best_sq = std::min(best_sq, dx * dx + dy * dy + dz * dz);
          best_point = std::min(best_point, (c - s.point_W).norm());
        }
        const int64_t ours_sq = v.nearest_site_squared();
        ASSERT_EQ(ours_sq, best_sq) << "voxel " << g.x << " " << g.y << " " << g.z;
        // The written distance is to the nearest crossing point among the nearest sites of the
        // voxel and its neighbours: never nearer than the true nearest crossing, and farther by a
        // small fraction of a voxel on average (the transform is exact for centres, not crossings).
        const float err = std::abs(v.distance_m) - best_point;
        ASSERT_GE(err, -1e-5f);  // never nearer than the nearest crossing
        subvoxel_max_m = std::max(subvoxel_max_m, err);
        subvoxel_off += err > 1e-4f;
        subvoxel_sum += err;
        ++checked;
      }
    });
    ASSERT_GT(checked, 5000u);
    // Measured: mean 0.04 voxel, max 0.75 voxel, a third of the voxels off by more than 0.1 mm;
    // with edge sites mean 0.04–0.09 voxel, max 0.88 voxel (the voxels sampled vary with the
    // layer's iteration order).
    EXPECT_LT(subvoxel_sum / checked, (edges ? 0.15 : 0.1) * kVoxel) << subvoxel_off << " of " << checked << " off";
    EXPECT_LT(subvoxel_max_m, (edges ? 1.0f : 0.87f) * kVoxel);
  }
}

struct BoxError {
  double face_worst{0.0};      // |error| where the nearest box point is on a face, a voxel from its edges
  double past_edge_over{0.0};  // the largest overestimate elsewhere (past an edge or a corner)
  double under{0.0};           // the largest underestimate anywhere
  double mean{0.0};
};

// The batch ESDF of an exact TSDF of `box` (every voxel holds its true signed distance, clamped
// to the truncation) against the exact distance at random points 1–4 cm out, at 2 cm voxels.
// With `interior_unobserved`, the voxels inside the box are unobserved (a box seen only through
// the free space around it: faces no ray ends on). With `return_spacing_m`, points on its faces
// at that spacing (as a camera's returns, exact) go to the updater as SurfaceReturns.
BoxError ExactTsdfError(const Primitive& box, const EsdfConfig& config, bool interior_unobserved = false,
                        float return_spacing_m = 0.0f) {
  const Vec3f half = box.half_extents_m;
  constexpr float kFine = 0.02f, kTau = 2 * kFine;
  TsdfLayer tsdf(kFine);
  const int blocks = static_cast<int>(std::ceil((half.maxCoeff() + 0.1f) / tsdf.block_size_m()));
  for (int bz = -blocks; bz < blocks; ++bz) {
    for (int by = -blocks; by < blocks; ++by) {
      for (int bx = -blocks; bx < blocks; ++bx) {
        TsdfBlock* block = tsdf.AllocateBlock({bx, by, bz});
        for (int i = 0; i < kVoxelsPerBlock; ++i) {
          const Vec3f c = VoxelCenter(GlobalVoxelFromBlockAndVoxel({bx, by, bz}, VoxelFromLinear(i)), kFine);
          const float d = box.SignedDistance(c);
          block->voxels[i].distance_m = interior_unobserved && d < 0.0f ? 0.0f : std::clamp(d, -kTau, kTau);
          block->voxels[i].weight = interior_unobserved && d < 0.0f ? 0.0f : 1.0f;
        }
      }
    }
  }
  SurfaceReturns returns(kFine);
  if (return_spacing_m > 0.0f) {
    // A grid on each face, shifted off the corners by a third of the spacing (no return need
    // land on a corner), plus the faces' own edges at the same spacing.
    for (int a = 0; a < 3; ++a) {
      const int b = (a + 1) % 3, c = (a + 2) % 3;
      const int nb = static_cast<int>(2 * half[b] / return_spacing_m),
                nc = static_cast<int>(2 * half[c] / return_spacing_m);
      for (const float side : {-1.0f, 1.0f}) {
        for (int i = 0; i <= nb; ++i) {
          for (int j = 0; j <= nc; ++j) {
            Vec3f local;
            local[a] = side * half[a];
            local[b] = std::min(half[b], -half[b] + (static_cast<float>(i) + 0.33f) * return_spacing_m);
            local[c] = std::min(half[c], -half[c] + (static_cast<float>(j) + 0.33f) * return_spacing_m);
            returns.Add(box.T_W_P * local);
          }
        }
      }
    }
  }
  const EsdfField field(std::make_shared<const EsdfLayer>(Batch(tsdf, config, &returns)), config.max_distance_m);
  const Expected<std::vector<testing::SurfaceSample>> samples =
      testing::ErrorsNearSurface(field, box, 0.35f, 0.01f, 0.04f, 4000, 5, /*skip_unobserved=*/interior_unobserved);
  BoxError e;
  EXPECT_TRUE(samples.has_value()) << samples.error().ToString();
  if (!samples.has_value()) return e;
  for (const auto& [p, error] : *samples) {
    const Vec3f local = box.T_W_P.inverse() * p;
    int clamped = 0;
    bool off_edges = true;
    for (int a = 0; a < 3; ++a) {
      clamped += std::abs(local[a]) > half[a];
      off_edges &= std::abs(local[a]) > half[a] || std::abs(local[a]) < half[a] - kFine;
    }
    if (clamped == 1 && off_edges) {
      e.face_worst = std::max(e.face_worst, std::abs(error));
    } else {
      e.past_edge_over = std::max(e.past_edge_over, error);
    }
    e.under = std::max(e.under, -error);
    e.mean += error;
  }
  e.mean /= static_cast<double>(samples->size());
  return e;
}

// Off the faces the distances are exact; past a convex edge or corner the map says farther than
// the truth: the sites are zero crossings on the grid's axis edges, up to a voxel short of the
// box's edge. That is the structural part of the perceived maps' corner error
// (PerceiveScene.DistancesNearABoxAreWithinAVoxelOfTheTruth finds about the same after fusion).
// Edge sites (EsdfConfig::edge_sites) hold the edges and corners themselves, and halve it.
// Measured, without / with edge sites: past the edges 9.6 / 7.1 mm (cube; what is left is the
// trilinear blend of a corner's cone), 13.8 / 5.6 mm (bar); never nearer than the truth. The bar
// turned 10°, 30°, 45° about a tilted axis: 15.8 / 14.3, 14.5 / 13.8, 15.8 / 15.8 mm past the
// edges, and edge sites up to 2.1 mm nearer than the truth.
EsdfConfig EdgeSites() {
  EsdfConfig config;
  config.edge_sites = true;
  return config;
}

TEST(EsdfBatch, ExactTsdfOfABoxOverstatesOnlyPastItsEdges) {
  constexpr float kFine = 0.02f;
  const std::pair<const char*, Vec3f> boxes[] = {{"7 cm cube", {0.035f, 0.035f, 0.035f}},
                                                 {"4 cm bar", {0.02f, 0.3f, 0.02f}}};
  for (const auto& [name, half] : boxes) {
    SCOPED_TRACE(name);
    const Primitive box = Primitive::Box({0, 0, 0}, half);
    const BoxError plain = ExactTsdfError(box, EsdfConfig{}), edges = ExactTsdfError(box, EdgeSites());
    for (const BoxError& e : {plain, edges}) {
      EXPECT_LT(e.face_worst, 0.05 * kFine);
      EXPECT_LT(e.under, 0.05 * kFine);
      EXPECT_LT(std::abs(e.mean), 0.25 * kFine);
    }
    EXPECT_LT(plain.past_edge_over, 0.75 * kFine);
    EXPECT_LT(edges.past_edge_over, 0.4 * kFine);
    EXPECT_LT(edges.past_edge_over, 0.8 * plain.past_edge_over);
    EXPECT_LT(edges.mean, plain.mean);
  }
  for (const float yaw_deg : {10.0f, 30.0f, 45.0f}) {
    SCOPED_TRACE(::testing::Message() << "bar turned " << yaw_deg << " degrees");
    const Primitive box =
        Primitive::Box({0, 0, 0}, {0.02f, 0.3f, 0.02f},
                       Eigen::Quaternionf(Eigen::AngleAxisf(yaw_deg * static_cast<float>(M_PI) / 180.0f,
                                                            Vec3f(0.3f, 0.0f, 1.0f).normalized())));
    const BoxError plain = ExactTsdfError(box, EsdfConfig{}), edges = ExactTsdfError(box, EdgeSites());
    // Turned off the grid, most rows of crossings do not line up and the edge points are few:
    // never worse past the edges, never more than a few millimetres nearer than the truth.
    EXPECT_LE(edges.past_edge_over, plain.past_edge_over + 1e-4);
    EXPECT_LE(edges.mean, plain.mean + 1e-4);
    EXPECT_LT(edges.under, 0.15 * kFine);
  }
}

// The boxes the frontier-site and TSDF-bound tests measure: a cube and a bar on the grid, and the
// bar turned off it.
std::vector<std::pair<const char*, Primitive>> CubeBarAndTurnedBar() {
  return {{"7 cm cube", Primitive::Box({0, 0, 0}, {0.035f, 0.035f, 0.035f})},
          {"4 cm bar", Primitive::Box({0, 0, 0}, {0.02f, 0.3f, 0.02f})},
          {"bar turned 30 degrees",
           Primitive::Box({0, 0, 0}, {0.02f, 0.3f, 0.02f},
                          Eigen::Quaternionf(Eigen::AngleAxisf(0.5236f, Vec3f(0.3f, 0.0f, 1.0f).normalized())))}};
}

// A box whose inside no ray reached (only the free space around it is observed: the TSDF has no
// zero crossing there). Without frontier sites the field has no site near it at all; with them
// unobserved space begins where the observed voxels end, and distances near the box are the
// distances to it, within a voxel's quantisation and never much farther.
TEST(EsdfBatch, FrontierSitesBoundAnUnobservedBox) {
  constexpr float kFine = 0.02f;
  for (const auto& [name, box] : CubeBarAndTurnedBar()) {
    SCOPED_TRACE(name);
    EsdfConfig frontier;
    frontier.frontier_sites = true;
    const BoxError none = ExactTsdfError(box, EsdfConfig{}, true), e = ExactTsdfError(box, frontier, true);
    EXPECT_GT(none.mean, 0.5);  // no site: the saturated 2 m
    std::printf("%s: faces %.1f mm off, past edges %.1f mm over, %.1f mm under at worst, mean %.1f mm\n", name,
                1000 * e.face_worst, 1000 * e.past_edge_over, 1000 * e.under, 1000 * e.mean);
    // Measured: the cube's faces (mid-voxel) 5.0 mm under, the bar's (on voxel faces) exact; past
    // the edges 5.2, 13.1, 14.0 mm over (as plain sites of an observed box); the turned bar 8.2 mm
    // under at worst.
    EXPECT_LT(e.face_worst, 0.3 * kFine);
    EXPECT_LT(e.past_edge_over, 0.75 * kFine);
    EXPECT_LT(e.under, 0.5 * kFine);
  }
}

// EsdfConfig::return_sites: measured points on the faces (here exact, 5 mm apart, none on a
// corner) are offered to the voxels within 3 voxels of theirs. Past a turned box's edges, where
// the grid's crossings lie up to a voxel short of the edge and edge sites find few rows to meet,
// the returns beside the edge are nearer; and a return is on the surface, so no voxel is pulled
// under the truth by one (what is left under is the crossings' and the blend's). Measured, edge
// sites without / with return sites: past the edges 7.0 / 7.0 mm (cube: the blend of its
// corners' cones), 5.6 / 5.1 (bar), 13.8 / 5.6 (bar turned 30°), 18.6 / 7.1 (cube turned 30°);
// under at worst 0, 0, 1.8 / 1.9, 4.7 / 4.7 mm.
TEST(EsdfBatch, ReturnSitesTakeTheOverstatementPastTurnedEdges) {
  std::vector<std::pair<const char*, Primitive>> boxes = CubeBarAndTurnedBar();
  boxes.push_back({"7 cm cube turned 30 degrees", Primitive::Box({0, 0, 0}, {0.035f, 0.035f, 0.035f},
                                                                 Eigen::Quaternionf(Eigen::AngleAxisf(
                                                                     0.5236f, Vec3f(0.3f, 0.2f, 1.0f).normalized())))});
  for (const auto& [name, box] : boxes) {
    SCOPED_TRACE(name);
    EsdfConfig with = EdgeSites();
    with.return_sites = true;
    const BoxError edges = ExactTsdfError(box, EdgeSites()), e = ExactTsdfError(box, with, false, 0.005f);
    std::printf(
        "%s: past edges %.1f mm over with return sites (%.1f without), %.1f mm under (%.1f), mean %.2f mm (%.2f)\n",
        name, 1000 * e.past_edge_over, 1000 * edges.past_edge_over, 1000 * e.under, 1000 * edges.under, 1000 * e.mean,
        1000 * edges.mean);
    std::printf("  faces %.2f mm off at worst (%.2f without)\n", 1000 * e.face_worst, 1000 * edges.face_worst);
    EXPECT_LE(e.past_edge_over, edges.past_edge_over + 1e-4);
    // The returns themselves are exact; what moves the worst underestimate is the trilinear blend
    // of a cell whose corners now disagree less: by micrometres in the GCC build, by up to 0.6 mm
    // in clang's sanitizer build, whose rounding differs. Under is the
    // safe side; the bound keeps it from growing by more than that.
    EXPECT_LE(e.under, edges.under + 1e-3);
    EXPECT_LE(e.face_worst, edges.face_worst + 2e-4);
    EXPECT_LT(e.mean, edges.mean);
    if (std::string(name).find("turned") != std::string::npos) {
      EXPECT_LT(e.past_edge_over, 0.6 * edges.past_edge_over);
    }
  }
  // With no returns the option changes nothing; the quasi updater refuses it.
  {
    const Primitive bar = CubeBarAndTurnedBar()[2].second;
    EsdfConfig with = EdgeSites();
    with.return_sites = true;
    const BoxError a = ExactTsdfError(bar, EdgeSites()), b = ExactTsdfError(bar, with);
    EXPECT_DOUBLE_EQ(a.past_edge_over, b.past_edge_over);
    EXPECT_DOUBLE_EQ(a.mean, b.mean);
  }
  EsdfConfig returns;
  returns.return_sites = true;
  Expected<std::unique_ptr<EsdfUpdater>> quasi = EsdfUpdater::Create(EsdfUpdaterType::kQuasi, returns);
  ASSERT_FALSE(quasi.has_value());
  EXPECT_NE(quasi.error().message().find("return_sites"), std::string::npos) << quasi.error().ToString();
  EXPECT_TRUE(EsdfUpdater::Create(EsdfUpdaterType::kIncremental, returns).has_value());
}

TEST(EsdfBatch, SignFollowsTheTsdfAndUnobservedIsFlagged) {
  const FusedScene fused(4);
  const EsdfLayer esdf = Batch(fused.tsdf);
  size_t inside = 0;
  esdf.ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
    const TsdfBlock* t = fused.tsdf.GetBlock(b);
    ASSERT_NE(t, nullptr);
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      const EsdfVoxel& e = block.voxels[i];
      const TsdfVoxel& v = t->voxels[i];
      if (v.weight < 1e-4f) {
        ASSERT_FALSE(e.observed());
        ASSERT_GE(e.distance_m, 0.0f);
      } else {
        ASSERT_TRUE(e.observed());
        ASSERT_EQ(e.distance_m < 0, v.distance_m < 0);
        inside += v.distance_m < 0;
      }
    }
  });
  EXPECT_GT(inside, 100u);
}

// Away from the surface, the ESDF is the Euclidean distance to the true surface within the
// accuracy of the fused zero crossing (a fraction of a voxel) plus half a voxel diagonal.
TEST(EsdfBatch, DistancesMatchTheAnalyticSceneInObservedFreeSpace) {
  const FusedScene fused(5);
  EsdfConfig config;
  config.max_distance_m = 1.0f;
  const EsdfLayer esdf = Batch(fused.tsdf, config);
  std::vector<float> errors;
  esdf.ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      const EsdfVoxel& e = block.voxels[i];
      if (!e.observed() || e.distance_m <= 2 * kVoxel || e.distance_m >= config.max_distance_m) continue;
      const Vec3f c = VoxelCenter(GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i)), kVoxel);
      errors.push_back(std::abs(e.distance_m - fused.scene.SignedDistance(c)));
    }
  });
  ASSERT_GT(errors.size(), 10000u);
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 0.25f * kVoxel);
  EXPECT_LT(errors[errors.size() * 99 / 100], 1.0f * kVoxel);
}

TEST(EsdfBatch, DistancesSaturateAtTheCap) {
  const FusedScene fused(6);
  EsdfConfig config;
  config.max_distance_m = 0.3f;
  const EsdfLayer esdf = Batch(fused.tsdf, config);
  size_t capped = 0;
  esdf.ForEachBlock([&](const BlockIndex&, const EsdfBlock& block) {
    for (const EsdfVoxel& e : block.voxels) {
      ASSERT_LE(std::abs(e.distance_m), 0.3f);
      capped += e.distance_m == 0.3f;
    }
  });
  EXPECT_GT(capped, 1000u);
}

TEST(EsdfBatch, BlocksFollowTheTsdf) {
  FusedScene fused(7);
  auto updater = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kBatch, EsdfConfig{}));
  EsdfLayer esdf(kVoxel);
  ASSERT_TRUE(updater->Rebuild(fused.tsdf, &esdf).has_value());
  EXPECT_EQ(esdf.num_blocks(), fused.tsdf.num_blocks());
  const BlockIndex gone = fused.tsdf.BlockIndices().front();
  fused.tsdf.RemoveBlock(gone);
  auto report = updater->Update(fused.tsdf, {}, {gone}, &esdf);
  ASSERT_TRUE(report.has_value());
  EXPECT_EQ(esdf.GetBlock(gone), nullptr);
  EXPECT_TRUE(report->removed_blocks.contains(gone));
  EsdfLayer wrong(0.1f);
  EXPECT_EQ(updater->Rebuild(fused.tsdf, &wrong).error().code(), StatusCode::kInvalidArgument);
  EsdfConfig tiny;
  tiny.batch.max_dense_voxels = 1000;
  auto small = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kBatch, tiny));
  EXPECT_EQ(small->Rebuild(fused.tsdf, &esdf).error().code(), StatusCode::kResourceExhausted);
}

TEST(EsdfConfig, EachInvalidFieldIsNamed) {
  EXPECT_TRUE(EsdfConfig{}.Validate().ok());
  EsdfConfig c;
  c.max_distance_m = 0;
  EXPECT_NE(c.Validate().message().find("max_distance_m"), std::string::npos);
  c = EsdfConfig{};
  c.min_weight = -1;
  EXPECT_NE(c.Validate().message().find("min_weight"), std::string::npos);
  c = EsdfConfig{};
  c.threads = 0;
  EXPECT_NE(c.Validate().message().find("threads"), std::string::npos);
  EXPECT_FALSE(EsdfUpdater::Create(EsdfUpdaterType::kBatch, c).has_value());
}

TEST(EsdfField, TrilinearGradientMatchesFiniteDifferences) {
  const FusedScene fused(8);
  auto esdf = std::make_shared<EsdfLayer>(Batch(fused.tsdf));
  const EsdfField field(esdf, 2.0f);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.2f, 1.2f);
  int checked = 0;
  const float h = 1e-3f;  // well inside one trilinear cell for most points
  for (int i = 0; i < 3000 && checked < 500; ++i) {
    const Vec3f p(u(rng), u(rng), u(rng));
    const DistanceSample s = field.Sample(p, Interpolation::kTrilinear);
    if (s.state != Observation::kObserved || s.gradient_W.isZero()) continue;
    Vec3f fd;
    bool ok = true;
    for (int a = 0; a < 3; ++a) {
      Vec3f lo = p, hi = p;
      lo[a] -= h;
      hi[a] += h;
      const DistanceSample sl = field.Sample(lo, Interpolation::kTrilinear);
      const DistanceSample sh = field.Sample(hi, Interpolation::kTrilinear);
      ok &= sl.state == Observation::kObserved && sh.state == Observation::kObserved;
      fd[a] = (sh.distance_m - sl.distance_m) / (2 * h);
    }
    // Skip points where the difference straddles a cell face (the gradient jumps there).
    const Vec3f cell = p / kVoxel - Vec3f::Constant(0.5f);
    const Vec3f frac = cell - cell.array().floor().matrix();
    if (!ok || frac.minCoeff() < 0.05f || frac.maxCoeff() > 0.95f || fd.norm() < 1e-3f) continue;
    ++checked;
    EXPECT_NEAR(s.gradient_W.dot(fd.normalized()), 1.0f, 1e-3f) << p.transpose();
  }
  EXPECT_GT(checked, 300);
}

TEST(EsdfField, UnknownOutsideTheMapAndExactAtVoxelCentres) {
  const FusedScene fused(9);
  auto esdf = std::make_shared<EsdfLayer>(Batch(fused.tsdf));
  const EsdfField field(esdf, 2.0f);
  EXPECT_EQ(field.Sample({50, 50, 50}, Interpolation::kTrilinear).state, Observation::kUnknown);
  EXPECT_EQ(field.Sample({50, 50, 50}, Interpolation::kNearest).state, Observation::kUnknown);
  size_t compared = 0;
  esdf->ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
    for (int i = 0; i < kVoxelsPerBlock; i += 7) {
      const EsdfVoxel& e = block.voxels[i];
      const Vec3f c = VoxelCenter(GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i)), kVoxel);
      const DistanceSample nearest = field.Sample(c, Interpolation::kNearest);
      ASSERT_EQ(nearest.state == Observation::kObserved, e.observed());
      if (!e.observed()) continue;
      ASSERT_EQ(nearest.distance_m, e.distance_m);
      const DistanceSample tri = field.Sample(c, Interpolation::kTrilinear);
      if (tri.state == Observation::kObserved) {
        ASSERT_NEAR(tri.distance_m, e.distance_m, 1e-5f);
        ++compared;
      }
    }
  });
  EXPECT_GT(compared, 1000u);
  std::vector<Vec3f> points = {Vec3f(0, 0, 1.5f), Vec3f(50, 0, 0)};
  std::vector<DistanceSample> out(2);
  field.SampleBatch(points, Interpolation::kTrilinear, out);
  EXPECT_EQ(out[1].state, Observation::kUnknown);
  EXPECT_EQ(out[0].distance_m, field.Sample(points[0], Interpolation::kTrilinear).distance_m);
}

// The batch ESDF of FusedScene(10) with every `every`-th block (in index order) removed: holes of
// unobserved space inside the map.
std::shared_ptr<EsdfLayer> WithHoles(size_t every) {
  const FusedScene fused(10);
  auto esdf = std::make_shared<EsdfLayer>(Batch(fused.tsdf));
  std::vector<BlockIndex> blocks = esdf->BlockIndices();
  std::sort(blocks.begin(), blocks.end(),
            [](const BlockIndex& a, const BlockIndex& b) { return std::tie(a.x, a.y, a.z) < std::tie(b.x, b.y, b.z); });
  for (size_t i = 0; i < blocks.size(); i += every) esdf->RemoveBlock(blocks[i]);
  return esdf;
}

// The compact copy answers what EsdfField answers, sample for sample: distances, gradients and
// states, at random points, on block faces, edges and corners (where its bricks hold the
// neighbours' voxels), in holes punched into the map and outside it; in batches too (read eight
// at a time, by gathers where the CPU has them), and EsdfField's batches answer as its single reads.
TEST(CompactEsdfField, AnswersExactlyWhatEsdfFieldAnswers) {
  // Holes: every fifth block dropped, so that bricks border missing neighbours.
  const std::shared_ptr<EsdfLayer> esdf = WithHoles(5);
  const EsdfField reference(esdf, 2.0f);
  const CompactEsdfField compact(*esdf, 2.0f);
  EXPECT_EQ(compact.num_bricks(), esdf->num_blocks());
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-1.4f, 1.4f);
  std::vector<Vec3f> points;
  for (int i = 0; i < 20000; ++i) points.emplace_back(u(rng), u(rng), u(rng));
  // Points whose trilinear cell straddles block faces: just inside a block's last voxel centre.
  const float block_m = kVoxel * kVoxelsPerSide;
  for (int i = 0; i < 20000; ++i) {
    Vec3f p(u(rng), u(rng), u(rng));
    for (int a = 0; a < 3; ++a) {
      if (rng() % 2 == 0)
        p[a] = (std::floor(p[a] / block_m) + 1) * block_m - 0.5f * kVoxel + 0.3f * kVoxel * (u(rng) / 1.4f);
    }
    points.push_back(p);
  }
  points.emplace_back(50, 50, 50);
  size_t observed = 0, unknown = 0;
  for (const Interpolation interpolation : {Interpolation::kTrilinear, Interpolation::kNearest}) {
    std::vector<DistanceSample> batch(points.size()), distances(points.size()), reference_distances(points.size()),
        reference_batch(points.size());
    compact.SampleBatch(points, interpolation, batch);
    compact.SampleDistances(points, interpolation, distances);
    reference.SampleDistances(points, interpolation, reference_distances);
    reference.SampleBatch(points, interpolation, reference_batch);  // eight at a time: the same floats
    for (size_t i = 0; i < points.size(); ++i) {
      const DistanceSample want = reference.Sample(points[i], interpolation);
      const DistanceSample got = compact.Sample(points[i], interpolation);
      ASSERT_EQ(got.state, want.state) << points[i].transpose();
      ASSERT_EQ(got.distance_m, want.distance_m) << points[i].transpose();
      ASSERT_EQ(got.gradient_W, want.gradient_W) << points[i].transpose();
      ASSERT_EQ(batch[i].distance_m, want.distance_m);
      ASSERT_EQ(batch[i].gradient_W, want.gradient_W);
      ASSERT_EQ(distances[i].state, want.state);
      ASSERT_EQ(distances[i].distance_m, reference_distances[i].distance_m);
      ASSERT_EQ(reference_distances[i].state, want.state);
      ASSERT_EQ(reference_distances[i].distance_m, want.distance_m);
      ASSERT_EQ(reference_batch[i].state, want.state);
      ASSERT_EQ(reference_batch[i].distance_m, want.distance_m);
      ASSERT_EQ(reference_batch[i].gradient_W, want.gradient_W);
      (want.state == Observation::kObserved ? observed : unknown) += 1;
    }
  }
  EXPECT_GT(observed, 5000u);
  EXPECT_GT(unknown, 2000u);
  EXPECT_EQ(compact.Sample({50, 50, 50}, Interpolation::kTrilinear).state, Observation::kUnknown);
  EXPECT_GT(compact.bytes(), compact.num_bricks() * 729 * sizeof(float) - 1);
}

// A copy of a later version of the same map shares the bricks whose blocks did not change and
// rebuilds the rest — also the bricks of a changed block's −x/−y/−z neighbours, which hold its
// first voxel layer — and answers exactly what a whole copy of that version answers.
TEST(CompactEsdfField, UpdateRebuildsWhatChangedAndAnswersAsAWholeCopy) {
  const std::shared_ptr<EsdfLayer> writer = WithHoles(5);
  const auto first = std::make_shared<const EsdfLayer>(writer->ShareBlocks());
  size_t built = 0;
  const std::shared_ptr<const CompactEsdfField> v1 = CompactEsdfField::Update(first, 2.0f, nullptr, &built);
  EXPECT_EQ(built, first->num_blocks());
  // The writer changes every voxel of a few blocks (copied, as a snapshot shares them), drops one
  // block and adds one.
  std::vector<BlockIndex> blocks = writer->BlockIndices();
  std::sort(blocks.begin(), blocks.end(),
            [](const BlockIndex& a, const BlockIndex& b) { return std::tie(a.x, a.y, a.z) < std::tie(b.x, b.y, b.z); });
  ASSERT_GT(blocks.size(), 100u);
  std::vector<BlockIndex> changed;
  for (size_t i = 7; i < blocks.size(); i += blocks.size() / 6) changed.push_back(blocks[i]);
  for (const BlockIndex& b : changed) {
    EsdfBlock* block = writer->GetMutableBlock(b);
    ASSERT_NE(block, first->GetBlock(b)) << "a shared block must be copied before it changes";
    for (EsdfVoxel& v : block->voxels) v.distance_m += 0.01f;
  }
  writer->RemoveBlock(blocks[blocks.size() / 2]);
  const BlockIndex added = blocks.back();
  writer->AllocateBlock({added.x + 1, added.y, added.z})->voxels[0].flags = esdf_flags::kObserved;
  const auto second = std::make_shared<const EsdfLayer>(writer->ShareBlocks());
  const std::shared_ptr<const CompactEsdfField> v2 = CompactEsdfField::Update(second, 2.0f, v1.get(), &built);
  EXPECT_GT(built, changed.size());  // neighbours too
  EXPECT_LE(built, 8 * (changed.size() + 2));
  const CompactEsdfField whole(*second, 2.0f);
  EXPECT_EQ(v2->num_bricks(), whole.num_bricks());
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> u(-1.4f, 1.4f);
  std::vector<Vec3f> points;
  for (int i = 0; i < 40000; ++i) points.emplace_back(u(rng), u(rng), u(rng));
  std::vector<DistanceSample> got(points.size()), want(points.size()), old(points.size());
  size_t differs_from_v1 = 0;
  for (const Interpolation interpolation : {Interpolation::kTrilinear, Interpolation::kNearest}) {
    v2->SampleBatch(points, interpolation, got);
    whole.SampleBatch(points, interpolation, want);
    v1->SampleBatch(points, interpolation, old);
    for (size_t i = 0; i < points.size(); ++i) {
      ASSERT_EQ(got[i].state, want[i].state) << points[i].transpose();
      ASSERT_EQ(got[i].distance_m, want[i].distance_m) << points[i].transpose();
      ASSERT_EQ(got[i].gradient_W, want[i].gradient_W) << points[i].transpose();
      differs_from_v1 += got[i].state != old[i].state || got[i].distance_m != old[i].distance_m;
    }
  }
  EXPECT_GT(differs_from_v1, 100u) << "the change must be visible to the test";
  // The first version's copy still answers for the first version (its bricks were not touched).
  const CompactEsdfField whole_first(*first, 2.0f);
  v1->SampleBatch(points, Interpolation::kTrilinear, old);
  whole_first.SampleBatch(points, Interpolation::kTrilinear, want);
  for (size_t i = 0; i < points.size(); ++i) ASSERT_EQ(old[i].distance_m, want[i].distance_m);
}

// Validity checks ask only "is the distance above t": the region bounds answer most of them without
// the brick, and must decide every one exactly as the exact distances do.
TEST(CompactEsdfField, DistancesAboveDecideAsExactDistancesDo) {
  const std::shared_ptr<EsdfLayer> esdf = WithHoles(7);  // unobserved holes
  auto compact = std::make_shared<const CompactEsdfField>(*esdf, 2.0f);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1.4f, 1.4f), offset(-0.08f, 0.08f), unit(0.0f, 1.0f);
  for (const Interpolation interpolation : {Interpolation::kTrilinear, Interpolation::kNearest}) {
    std::vector<Vec3f> points;
    for (int i = 0; i < 30000; ++i) points.emplace_back(u(rng), u(rng), u(rng));
    std::vector<DistanceSample> exact(points.size()), above(points.size());
    compact->SampleDistances(points, interpolation, exact);
    // Thresholds at the exact distance (to the float), around it, and below it by up to a region.
    std::vector<float> thresholds(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      const float d = exact[i].state == Observation::kObserved ? exact[i].distance_m : 0.1f;
      const float r = unit(rng);
      thresholds[i] = r < 0.1f   ? d
                      : r < 0.2f ? std::nextafter(d, -1.0f)
                      : r < 0.5f ? d + offset(rng)
                                 : d - 8 * kVoxel * unit(rng);
    }
    compact->SampleDistancesAbove(points, thresholds, interpolation, above);
    size_t bounded = 0, decided_free = 0;
    for (size_t i = 0; i < points.size(); ++i) {
      const bool want = exact[i].state == Observation::kObserved && exact[i].distance_m > thresholds[i];
      const bool got = above[i].state == Observation::kObserved && above[i].distance_m > thresholds[i];
      ASSERT_EQ(got, want) << points[i].transpose() << " threshold " << thresholds[i];
      decided_free += want;
      if (!want) {  // every answer that is not "above" is the exact one
        ASSERT_EQ(above[i].state, exact[i].state);
        ASSERT_EQ(above[i].distance_m, exact[i].distance_m);
      } else {
        ASSERT_LE(above[i].distance_m, exact[i].distance_m);
        bounded += above[i].distance_m < exact[i].distance_m;
      }
    }
    EXPECT_GT(decided_free, 1500u);
    // Regions near unobserved voxels (object interiors, holes) bound nothing; the rest do.
    EXPECT_GT(bounded, decided_free / 20) << "the region bounds decided too few reads";
  }
  // Through the sphere checker: the same verdicts as the exact clearances, at several margins;
  // and the first sphere not free of a run of spheres, from the compact copy's fused FirstNotClear
  // and from DistanceField's default one (over EsdfField).
  const DistanceFieldSphereChecker checker(compact);
  const DistanceFieldSphereChecker by_default(std::make_shared<const EsdfField>(esdf, 2.0f));
  // The same map with one far block: the copy's index is then a hash map, not a dense box.
  const std::shared_ptr<EsdfLayer> far = WithHoles(7);
  far->AllocateBlock({4000, 0, 0});
  const DistanceFieldSphereChecker hashed(std::make_shared<const CompactEsdfField>(*far, 2.0f));
  std::vector<Sphere> spheres;
  for (int i = 0; i < 20000; ++i) spheres.emplace_back(u(rng), u(rng), u(rng), 0.1f * unit(rng));
  // Some far outside the map (below and above its box on each axis): no region bounds them.
  for (int i = 0; i < 20000; i += 37) spheres[i].head<3>() *= (i % 2 == 0 ? 30.0f : -30.0f);
  std::vector<SphereCheck> exact(spheres.size()), free(spheres.size());
  size_t blocked_sets = 0, clear_sets = 0;
  for (const UnknownPolicy policy : {UnknownPolicy::kOccupied, UnknownPolicy::kFree}) {
    for (const float margin : {0.0f, 0.01f, 0.1f}) {
      checker.CheckClearances(spheres, margin, policy, exact);
      checker.CheckFree(spheres, margin, policy, free);
      for (size_t i = 0; i < spheres.size(); ++i) {
        ASSERT_EQ(free[i].free, exact[i].free) << spheres[i].transpose() << " margin " << margin;
        if (free[i].free) {
          ASSERT_GT(free[i].clearance_m, margin);
        }
      }
      // Runs of 40 free spheres (more than the default's chunk) with one not free at k and another
      // 7 later, or none (k = 40).
      std::vector<Sphere> free_ones, blocked;
      for (size_t i = 0; i < spheres.size(); ++i) (exact[i].free ? free_ones : blocked).push_back(spheres[i]);
      ASSERT_GT(blocked.size(), 100u);
      ASSERT_GT(free_ones.size(), 100u);
      for (size_t r = 0; r < 410; ++r) {
        const int k = static_cast<int>(r % 41);
        std::vector<Sphere> run;
        for (int j = 0; j < 40; ++j) {
          run.push_back(j == k || j == k + 7 ? blocked[(r + j) % blocked.size()]
                                             : free_ones[(r * 40 + j) % free_ones.size()]);
        }
        const int want = k < 40 ? k : -1;
        ASSERT_EQ(checker.FirstNotFree(run, margin, policy), want) << "margin " << margin;
        ASSERT_EQ(by_default.FirstNotFree(run, margin, policy), want) << "margin " << margin;
        ASSERT_EQ(hashed.FirstNotFree(run, margin, policy), want) << "margin " << margin;
      }
      // Sets of 59 spheres (a Panda's) in a 0.2 m box, as one state's are: the least clearance, its
      // sphere and the verdicts, from the compact copy's bound-pruned reads, the default and a scan.
      for (int set = 0; set < 300; ++set) {
        const Vec3f centre(u(rng), u(rng), u(rng));
        std::vector<Sphere> group;
        for (int k = 0; k < 59; ++k) {
          group.emplace_back(centre.x() + 1.25f * offset(rng), centre.y() + 1.25f * offset(rng),
                             centre.z() + 1.25f * offset(rng), 0.03f * unit(rng));
        }
        if (set % 5 == 0) group[set % 59].head<3>() *= 40.0f;  // one sphere far outside the map
        // Duplicates make ties: the first of them must win.
        group[40] = group[3];
        std::vector<SphereCheck> checks(group.size());
        checker.CheckClearances(group, margin, policy, checks);
        SphereSetClearance want;
        for (size_t k = 0; k < group.size(); ++k) {
          want.all_clear &= checks[k].free;
          want.unobserved_clear |= checks[k].free && checks[k].state != Observation::kObserved;
          if (checks[k].clearance_m < want.least_m) {
            want.least_m = checks[k].clearance_m;
            want.least = static_cast<int>(k);
          }
        }
        for (const SphereSetClearance& got :
             {checker.LeastClearance(group, margin, policy), by_default.LeastClearance(group, margin, policy),
              hashed.LeastClearance(group, margin, policy)}) {
          ASSERT_EQ(got.least_m, want.least_m) << "set " << set << " margin " << margin;
          ASSERT_EQ(got.least, want.least) << "set " << set;
          ASSERT_EQ(got.all_clear, want.all_clear) << "set " << set;
          ASSERT_EQ(got.unobserved_clear, want.unobserved_clear) << "set " << set;
        }
        blocked_sets += !want.all_clear;
        clear_sets += want.all_clear;
      }
    }
  }
  EXPECT_GT(blocked_sets, 100u);
  EXPECT_GT(clear_sets, 30u);
}

}  // namespace
}  // namespace clearance
