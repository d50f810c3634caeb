#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <tuple>

#include <algorithm>
#include <cmath>
#include <random>

#include "clearance/mapping/esdf_integrator.h"
#include "support/test_support.h"

namespace clearance {
namespace {

constexpr float kVoxel = 0.05f;

// Compares every k-th observed voxel's nearest-site centre distance with the brute-force minimum
// over all sites of the TSDF.
struct Exactness {
  size_t checked{0};
  size_t off{0};            // voxels whose distance differs from the brute force by > 1e-4 voxel
  double max_error_vox{0};  // largest difference, in voxels
};

Exactness CompareWithBruteForce(const TsdfLayer& tsdf, const EsdfLayer& esdf, float max_distance_m, int stride,
                                float within_m = 1e9f) {
  const std::vector<SurfaceSite> sites = ExtractSurfaceSites(tsdf, 1e-4f);
  Exactness e;
  int k = 0;
  const double cap = max_distance_m / kVoxel;
  esdf.ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      if (++k % stride != 0) continue;
      const EsdfVoxel& v = block.voxels[i];
      // Unobserved voxels can be cut off from their nearest site by unallocated space, which the
      // wavefront cannot cross (the batch transform spans it); they are answered as unknown.
      if (!v.observed()) continue;
      const GlobalVoxelIndex g = GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i));
      if (VoxelCenter(g, kVoxel).norm() > within_m) continue;
      double best = 1e30;
      for (const SurfaceSite& s : sites) {
        const double dx = s.voxel.x - g.x, dy = s.voxel.y - g.y, dz = s.voxel.z - g.z;
        best = std::min(best, dx * dx + dy * dy + dz * dz);
      }
      best = std::sqrt(best);
      if (best > cap) continue;  // beyond the cap both saturate
      const double ours = v.has_site() ? std::sqrt(static_cast<double>(v.nearest_site_squared())) : 1e30;
      const double err = std::abs(ours - best);
      ++e.checked;
      e.off += err > 1e-4;
      e.max_error_vox = std::max(e.max_error_vox, err);
    }
  });
  return e;
}

TsdfConfig Fusion() {
  TsdfConfig c;
  c.truncation_m = 3 * kVoxel;
  c.dropoff_epsilon_m = kVoxel;
  c.max_ray_length_m = 3.5f;
  return c;
}

// Fuses the small camera's view from T and updates the ESDF from the blocks it touched and removed.
void FuseView(const SceneRayCaster& caster, const Transform& T, TsdfIntegrator& integrator, EsdfUpdater& updater,
              TsdfLayer* tsdf, EsdfLayer* esdf) {
  auto r = integrator.IntegrateDepth(RenderDepth(caster, testing::SmallCamera(), T), testing::SmallCamera(), T, tsdf);
  ASSERT_TRUE(r.has_value());
  auto u = updater.Update(*tsdf, r->touched_blocks, r->removed_blocks, esdf);
  ASSERT_TRUE(u.has_value()) << u.error().ToString();
}

// Frame by frame, the incremental field matches the brute-force nearest site; the rare misses
// (a voxel whose nearest site reaches none of its neighbours first) stay under a tenth of a voxel
// and 0.1 % of the voxels.
TEST(EsdfIncremental, MatchesBruteForceAfterEachFrameOfRandomScenes) {
  for (uint32_t seed : {11u, 12u}) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-0.6f, 0.6f), r(0.15f, 0.35f);
    const Scene scene({Primitive::Sphere({u(rng), u(rng), u(rng)}, r(rng)),
                       Primitive::Box({u(rng), u(rng), u(rng)}, {r(rng), r(rng), r(rng)},
                                      Eigen::Quaternionf(Eigen::AngleAxisf(u(rng) * 3, Vec3f::UnitZ()))),
                       Primitive::Cylinder({u(rng), u(rng), u(rng)}, 0.5f * r(rng), r(rng))});
    TsdfLayer tsdf(kVoxel);
    EsdfLayer esdf(kVoxel);
    EsdfConfig config;
    config.max_distance_m = 1.0f;
    config.incremental.sweep_updates = 1;  // no removal put off: exact after every update
    auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, Fusion()));
    auto updater = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kIncremental, config));
    const SceneRayCaster caster(scene);
    const auto views = testing::SphereOfViews({0, 0, 0}, 2.0f, 8);
    for (size_t f = 0; f < views.size(); ++f) {
      auto r = integrator->IntegrateDepth(RenderDepth(caster, testing::SmallCamera(), views[f]), testing::SmallCamera(),
                                          views[f], &tsdf);
      ASSERT_TRUE(r.has_value());
      auto u = updater->Update(tsdf, r->touched_blocks, r->removed_blocks, &esdf);
      ASSERT_TRUE(u.has_value()) << u.error().ToString();
      ASSERT_EQ(esdf.num_blocks(), tsdf.num_blocks());
      if (f % 3 != 2 && f + 1 != views.size()) continue;
      const Exactness e = CompareWithBruteForce(tsdf, esdf, config.max_distance_m, 3);
      ASSERT_GT(e.checked, 1000u);
      EXPECT_LT(e.max_error_vox, 0.1) << "seed " << seed << " frame " << f;
      EXPECT_LE(static_cast<double>(e.off) / e.checked, 0.001) << e.off << " of " << e.checked;
    }
  }
}

// An obstacle that disappears (its space is then seen free) raises every distance that depended
// on it: afterwards the field matches the brute force over the remaining sites.
TEST(EsdfIncremental, RemovingAnObstacleRaisesTheDistancesThatDependedOnIt) {
  // Inside a closed room, so that the rays through the vanished sphere return from its walls.
  Scene without({Primitive::Box({0.8f, 0, 0}, {0.1f, 0.4f, 0.4f})});
  testing::AddClosedRoom(&without, 2.0f);
  Scene with = without;
  with.Add(Primitive::Sphere({0, 0, 0}, 0.3f));
  TsdfLayer tsdf(kVoxel);
  EsdfLayer esdf(kVoxel);
  EsdfConfig config;
  config.max_distance_m = 1.5f;
  config.incremental.sweep_updates = 1;
  TsdfConfig fusion = Fusion();
  fusion.max_weight = 20.0f;  // lets new observations overrule old ones within a few frames
  fusion.weight_function = WeightFunction::kConstant;
  fusion.max_ray_length_m = 6.0f;
  auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, fusion));
  auto updater = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kIncremental, config));
  const auto views = testing::SphereOfViews({0.3f, 0, 0}, 1.4f, 6);
  auto run = [&](const Scene& scene, int rounds) {
    const SceneRayCaster caster(scene);
    for (int round = 0; round < rounds; ++round) {
      for (const Transform& T : views) {
        ASSERT_NO_FATAL_FAILURE(FuseView(caster, T, *integrator, *updater, &tsdf, &esdf));
      }
    }
  };
  run(with, 1);
  const Vec3f probe(0.0f, 0.0f, 0.45f);  // 15 cm above the sphere, 0.8 m from the box
  const EsdfVoxel* before = esdf.GetVoxel(GlobalVoxelFromPoint(probe, 1.0f / kVoxel));
  ASSERT_NE(before, nullptr);
  EXPECT_LT(before->distance_m, 0.25f);
  run(without, 2);
  const EsdfVoxel* after = esdf.GetVoxel(GlobalVoxelFromPoint(probe, 1.0f / kVoxel));
  ASSERT_NE(after, nullptr);
  EXPECT_GT(after->distance_m, 0.6f) << "nearest site at " << after->nearest_site_offset(0) << " "
                                     << after->nearest_site_offset(1) << " " << after->nearest_site_offset(2);
  const Exactness e = CompareWithBruteForce(tsdf, esdf, config.max_distance_m, 3, 1.0f);  // around the change
  ASSERT_GT(e.checked, 2000u);
  EXPECT_LT(e.max_error_vox, 0.1);
  EXPECT_LE(static_cast<double>(e.off) / e.checked, 0.001) << e.off << " of " << e.checked;
}

TEST(EsdfIncremental, AgreesWithTheBatchUpdater) {
  const Scene scene({Primitive::Sphere({0.2f, 0.1f, 0}, 0.35f), Primitive::Plane({0, 0, 1}, -0.5f)});
  TsdfLayer tsdf(kVoxel);
  auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, Fusion()));
  testing::IntegrateViews(scene, testing::SmallCamera(), testing::SphereOfViews({0, 0, 0}, 2.0f, 12), integrator.get(),
                          &tsdf);
  EsdfConfig config;
  config.max_distance_m = 1.0f;
  EsdfLayer inc(kVoxel), batch(kVoxel);
  ASSERT_TRUE((*EsdfUpdater::Create(EsdfUpdaterType::kIncremental, config))->Rebuild(tsdf, &inc).has_value());
  ASSERT_TRUE((*EsdfUpdater::Create(EsdfUpdaterType::kBatch, config))->Rebuild(tsdf, &batch).has_value());
  ASSERT_EQ(inc.num_blocks(), batch.num_blocks());
  size_t compared = 0, differ = 0;
  inc.ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
    const EsdfBlock* other = batch.GetBlock(b);
    ASSERT_NE(other, nullptr);
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      const EsdfVoxel& a = block.voxels[i];
      const EsdfVoxel& c = other->voxels[i];
      ASSERT_EQ(a.observed(), c.observed());
      ASSERT_EQ(a.is_site(), c.is_site());
      if (std::abs(c.distance_m) >= config.max_distance_m || !c.observed()) continue;
      ++compared;
      // Both are distances to crossing points of nearest sites; the batch also looks at its
      // neighbours' sites, so it can only be nearer.
      differ += std::abs(a.distance_m - c.distance_m) > 0.5f * kVoxel;
      ASSERT_EQ(a.distance_m < 0, c.distance_m < 0);
    }
  });
  ASSERT_GT(compared, 20000u);
  EXPECT_LT(static_cast<double>(differ) / compared, 0.001);
}

// The same integrations handed over as block sets built in different orders (and so iterated
// differently) give the same field, bit for bit: equidistant sites are chosen by a fixed rule.
TEST(EsdfIncremental, ResultDoesNotDependOnTheOrderBlocksArrive) {
  const Scene scene({Primitive::Box({0.1f, 0.0f, 0.0f}, {0.3f, 0.25f, 0.2f}), Primitive::Plane({0, 0, 1}, -0.5f)});
  TsdfLayer tsdf(kVoxel);
  auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, Fusion()));
  EsdfConfig config;
  config.max_distance_m = 1.0f;
  auto forward = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kIncremental, config));
  auto backward = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kIncremental, config));
  EsdfLayer a(kVoxel), b(kVoxel);
  for (const Transform& T : testing::SphereOfViews({0, 0, 0}, 2.0f, 6)) {
    const DepthImage depth = RenderDepth(SceneRayCaster(scene), testing::SmallCamera(), T);
    auto report = integrator->IntegrateDepth(depth, testing::SmallCamera(), T, &tsdf);
    ASSERT_TRUE(report.has_value());
    std::vector<BlockIndex> order(report->touched_blocks.begin(), report->touched_blocks.end());
    std::sort(order.begin(), order.end(), [](const BlockIndex& p, const BlockIndex& q) {
      return std::tie(p.x, p.y, p.z) < std::tie(q.x, q.y, q.z);
    });
    BlockSet ascending, descending;
    descending.reserve(4096);  // another capacity: another iteration order
    for (const BlockIndex& i : order) ascending.insert(i);
    for (auto it = order.rbegin(); it != order.rend(); ++it) descending.insert(*it);
    ASSERT_TRUE(forward->Update(tsdf, ascending, {}, &a).has_value());
    ASSERT_TRUE(backward->Update(tsdf, descending, {}, &b).has_value());
  }
  ASSERT_EQ(a.num_blocks(), b.num_blocks());
  size_t differ = 0;
  a.ForEachBlock([&](const BlockIndex& i, const EsdfBlock& block) {
    const EsdfBlock* other = b.GetBlock(i);
    ASSERT_NE(other, nullptr);
    differ += std::memcmp(block.voxels.data(), other->voxels.data(), sizeof(block.voxels)) != 0;
  });
  EXPECT_EQ(differ, 0u);
}

}  // namespace
}  // namespace clearance

namespace clearance {
namespace {

// Voxblox's quasi-Euclidean propagation (26-neighbour steps of 1, √2, √3 voxels) overestimates:
// in 3-D a grid path is up to 12.8 % longer than the straight line (direction (1, 0.41, 0.32));
// the often quoted 8 % is the 2-D figure. Paths that detour around unallocated space add more.
// The exact batch field is the reference; voxels at least 3 voxels from the surface are compared.
TEST(EsdfQuasi, OverestimatesWithinTheGridPathBound) {
  const Scene scene(
      {Primitive::Sphere({0.2f, 0.1f, 0}, 0.35f), Primitive::Box({-0.5f, 0.3f, 0.2f}, {0.2f, 0.2f, 0.2f})});
  TsdfLayer tsdf(kVoxel);
  auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, Fusion()));
  testing::IntegrateViews(scene, testing::SmallCamera(), testing::SphereOfViews({0, 0, 0}, 2.0f, 12), integrator.get(),
                          &tsdf);
  EsdfConfig config;
  config.max_distance_m = 1.0f;
  EsdfLayer quasi(kVoxel), exact(kVoxel);
  ASSERT_TRUE((*EsdfUpdater::Create(EsdfUpdaterType::kQuasi, config))->Rebuild(tsdf, &quasi).has_value());
  ASSERT_TRUE((*EsdfUpdater::Create(EsdfUpdaterType::kBatch, config))->Rebuild(tsdf, &exact).has_value());
  std::vector<double> overestimate;
  quasi.ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
    const EsdfBlock* e = exact.GetBlock(b);
    ASSERT_NE(e, nullptr);
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      const float q = block.voxels[i].distance_m, x = e->voxels[i].distance_m;
      if (!block.voxels[i].observed() || std::abs(x) < 3 * kVoxel || std::abs(q) >= config.max_distance_m) continue;
      ASSERT_EQ(q < 0, x < 0);
      // Never shorter than the straight line (up to the exact field's own sub-voxel slack: it
      // measures to the crossing of the nearest site by centre, measured up to 0.75 voxel farther).
      ASSERT_GE(std::abs(q), std::abs(x) - 0.75f * kVoxel);
      overestimate.push_back((std::abs(q) - std::abs(x)) / std::abs(x));
    }
  });
  ASSERT_GT(overestimate.size(), 10000u);
  std::sort(overestimate.begin(), overestimate.end());
  EXPECT_LT(overestimate[overestimate.size() * 95 / 100], 0.128);  // measured 0.125
  EXPECT_LT(overestimate.back(), 0.25);                            // measured 0.23 (detours)
  EXPECT_GT(overestimate.back(), 0.05);                            // and it is quasi: the exact updaters are not
}

}  // namespace
}  // namespace clearance

namespace clearance {
namespace {

// Snapshots share unchanged blocks: an update over blocks whose TSDF did not change must not copy
// the blocks a snapshot holds just by reading them (every block would be copied otherwise).
TEST(EsdfIncremental, UpdatesCopyOnlyTheBlocksTheyChange) {
  const Scene scene({Primitive::Sphere({0, 0, 0}, 0.35f), Primitive::Box({0.7f, 0.2f, 0}, {0.15f, 0.2f, 0.3f})});
  TsdfLayer tsdf(kVoxel);
  EsdfLayer esdf(kVoxel);
  auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, Fusion()));
  auto updater = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kIncremental, EsdfConfig{}));
  testing::IntegrateViews(scene, testing::SmallCamera(), testing::SphereOfViews({0.2f, 0, 0}, 2.0f, 6),
                          integrator.get(), &tsdf);
  ASSERT_TRUE(updater->Rebuild(tsdf, &esdf).has_value());
  const EsdfLayer snapshot = esdf.ShareBlocks();
  BlockSet all;
  for (const BlockIndex& b : tsdf.BlockIndices()) all.insert(b);
  auto again = updater->Update(tsdf, all, {}, &esdf);
  ASSERT_TRUE(again.has_value());
  EXPECT_TRUE(again->updated_blocks.empty()) << again->updated_blocks.size() << " blocks reported changed";
  size_t copied = 0;
  snapshot.ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) { copied += esdf.GetBlock(b) != &block; });
  ASSERT_GT(snapshot.num_blocks(), 100u);
  EXPECT_EQ(copied, 0u) << "of " << snapshot.num_blocks();
}

}  // namespace
}  // namespace clearance

#include "clearance/mapping/mapper.h"
#include "clearance/mapping/region.h"
#include "clearance/mapping/surface_returns.h"

namespace clearance {
namespace {

struct FieldDifference {
  size_t compared{0};
  size_t off{0};   // voxels whose distances differ by more than a tenth of a voxel
  size_t over{0};  // ... and the incremental one is the larger
  double max_over_m{0.0};
};

// Every allocated voxel of `a` against `b`, where either is below the maximum distance.
FieldDifference CompareFields(const EsdfLayer& a, const EsdfLayer& b, float max_distance_m) {
  FieldDifference d;
  EXPECT_EQ(a.num_blocks(), b.num_blocks());
  a.ForEachBlock([&](const BlockIndex& i, const EsdfBlock& block) {
    const EsdfBlock* other = b.GetBlock(i);
    if (other == nullptr) {
      ADD_FAILURE() << "block missing";
      return;
    }
    for (int k = 0; k < kVoxelsPerBlock; ++k) {
      const float x = block.voxels[k].distance_m, y = other->voxels[k].distance_m;
      EXPECT_EQ(block.voxels[k].observed(), other->voxels[k].observed());
      // Unobserved voxels can be cut off from their nearest site by unallocated space, which the
      // wavefront cannot cross (the batch transform spans it); they are answered as unknown.
      if (!block.voxels[k].observed()) continue;
      if (std::abs(x) >= max_distance_m && std::abs(y) >= max_distance_m) continue;
      ++d.compared;
      if (std::abs(x - y) <= 0.1f * kVoxel) continue;
      ++d.off;
      if (std::abs(x) > std::abs(y)) {
        ++d.over;
        d.max_over_m = std::max(d.max_over_m, static_cast<double>(std::abs(x) - std::abs(y)));
      }
    }
  });
  return d;
}

// Frontier, edge and return sites and TSDF bounds in the incremental updater: after scans that
// add surfaces, scans that free space where an obstacle was, a region cleared to unknown (blocks
// removed) and scans that see it again, the field kept up to date equals the batch field over the
// same TSDF and returns. The batch also looks at its neighbours' sites for the nearest crossing
// (EsdfIncremental.AgreesWithTheBatchUpdater), and so does the incremental one; equidistant sites
// may be chosen differently, so a few voxels differ by up to half a voxel.
TEST(EsdfIncremental, ConservativeSitesMatchTheBatchAfterEveryKindOfChange) {
  Scene without({Primitive::Box({0.5f, -0.2f, -0.1f}, {0.2f, 0.15f, 0.25f}),
                 Primitive::Box({-0.4f, 0.4f, 0.0f}, {0.15f, 0.1f, 0.2f},
                                Eigen::Quaternionf(Eigen::AngleAxisf(0.6f, Vec3f::UnitZ()))),
                 Primitive::Cylinder({-0.3f, -0.4f, 0.0f}, 0.1f, 0.3f)});
  testing::AddClosedRoom(&without, 1.5f);
  Scene with = without;
  with.Add(Primitive::Sphere({0.0f, 0.0f, 0.0f}, 0.25f));
  TsdfConfig fusion = Fusion();
  fusion.max_weight = 20.0f;  // new observations overrule old ones within a few frames
  fusion.weight_function = WeightFunction::kConstant;
  fusion.max_ray_length_m = 5.0f;
  // Two Mappers fed the same scans and clears: the incremental one updated after every scan,
  // the batch one recomputed at each check.
  MapperConfig mc;
  mc.voxel_size_m = kVoxel;
  mc.tsdf = fusion;
  mc.esdf.max_distance_m = 1.0f;
  mc.esdf.edge_sites = true;
  mc.esdf.frontier_sites = true;
  mc.esdf.return_sites = true;
  mc.esdf.incremental.sweep_updates = 1;
  const EsdfConfig& config = mc.esdf;
  std::unique_ptr<Mapper> inc = std::move(*Mapper::Create(mc));
  mc.esdf_updater = EsdfUpdaterType::kBatch;
  std::unique_ptr<Mapper> batch = std::move(*Mapper::Create(mc));
  auto scan = [&](const Scene& scene, const std::vector<Transform>& views) {
    const Status s = testing::ScanInto(scene, views, {inc.get(), batch.get()}, inc.get());
    ASSERT_TRUE(s.ok()) << s.ToString();
  };
  auto check = [&](const char* stage, size_t* sites) {
    auto r = batch->UpdateEsdf();
    ASSERT_TRUE(r.has_value()) << r.error().ToString();
    *sites = r->sites;
    ASSERT_EQ(inc->return_voxels(), batch->return_voxels());
    const FieldDifference d = CompareFields(inc->esdf(), batch->esdf(), config.max_distance_m);
    ASSERT_GT(d.compared, 20000u) << stage;
    EXPECT_LE(static_cast<double>(d.off) / d.compared, 0.002) << stage << ": " << d.off << " of " << d.compared;
    // Measured: at most 0.2 % of the voxels and 0.5 voxel, from equidistant sites chosen
    // differently and rare wavefront misses; each offer left out costs more than that.
    EXPECT_LE(d.max_over_m, 0.75 * kVoxel) << stage;
    std::printf("%s: %zu sites, %zu return voxels, %zu voxels compared, %zu off (%zu longer, up to %.4f m)\n", stage,
                r->sites, inc->return_voxels(), d.compared, d.off, d.over, d.max_over_m);
  };
  const auto near = testing::SphereOfViews({0.0f, 0.0f, 0.0f}, 1.0f, 8);
  size_t sites_seen = 0, sites_freed = 0, sites_cleared = 0, sites_again = 0;
  ASSERT_NO_FATAL_FAILURE(scan(with, {near.begin(), near.begin() + 4}));
  ASSERT_NO_FATAL_FAILURE(check("half the views", &sites_seen));
  ASSERT_NO_FATAL_FAILURE(scan(with, {near.begin() + 4, near.end()}));
  ASSERT_NO_FATAL_FAILURE(scan(without, near));
  ASSERT_NO_FATAL_FAILURE(scan(without, near));
  ASSERT_NO_FATAL_FAILURE(check("sphere gone", &sites_freed));
  const Region region = Region::Box({0.2f, -0.6f, -0.5f}, {1.0f, 0.2f, 0.5f});
  auto cleared = inc->ClearRegion(region, ClearTo::kUnknown);
  ASSERT_TRUE(cleared.has_value());
  ASSERT_GT(cleared->removed_blocks.size(), 0u);
  ASSERT_TRUE(batch->ClearRegion(region, ClearTo::kUnknown).has_value());
  ASSERT_TRUE(inc->UpdateEsdf().has_value());
  ASSERT_NO_FATAL_FAILURE(check("region cleared", &sites_cleared));
  ASSERT_NO_FATAL_FAILURE(scan(without, {near.begin(), near.begin() + 3}));
  ASSERT_NO_FATAL_FAILURE(check("seen again", &sites_again));
  // Most of the map forgotten at once (the updater recomputes what is left instead of running its
  // wavefronts through the forgotten blocks), then seen again: the next updates go on from there.
  const size_t blocks_before = inc->esdf().num_blocks();
  const Region most = Region::Box({-2.0f, -2.0f, -2.0f}, {0.3f, 2.0f, 2.0f});
  auto forgotten = inc->ClearRegion(most, ClearTo::kUnknown);
  ASSERT_TRUE(forgotten.has_value());
  ASSERT_GE(2 * forgotten->removed_blocks.size(), blocks_before);
  ASSERT_TRUE(batch->ClearRegion(most, ClearTo::kUnknown).has_value());
  ASSERT_TRUE(inc->UpdateEsdf().has_value());
  size_t sites_most = 0, sites_back = 0;
  ASSERT_NO_FATAL_FAILURE(check("most forgotten", &sites_most));
  ASSERT_NO_FATAL_FAILURE(scan(without, {near.begin() + 3, near.begin() + 6}));
  ASSERT_NO_FATAL_FAILURE(check("seen once more", &sites_back));
  // Each stage changed the sites: the comparisons are not of one field.
  EXPECT_NE(sites_seen, sites_freed);
  EXPECT_NE(sites_freed, sites_cleared);
  EXPECT_NE(sites_cleared, sites_again);
  EXPECT_NE(sites_again, sites_most);
  EXPECT_NE(sites_most, sites_back);
}

// Threads split the site refresh and the distances, not the answer: with 1, 2 and 3 threads the
// incremental field is the same, voxel for voxel (distance, flags, nearest site, crossing), after
// scans that add, free and re-observe space and a region cleared to unknown.
TEST(EsdfIncremental, ThreadsGiveTheFieldOfOneThread) {
  Scene without({Primitive::Box({0.5f, -0.2f, -0.1f}, {0.2f, 0.15f, 0.25f}),
                 Primitive::Cylinder({-0.3f, -0.4f, 0.0f}, 0.1f, 0.3f)});
  testing::AddClosedRoom(&without, 1.5f);
  Scene with = without;
  with.Add(Primitive::Sphere({0.0f, 0.0f, 0.0f}, 0.25f));
  MapperConfig mc;
  mc.voxel_size_m = kVoxel;
  mc.tsdf = Fusion();
  mc.tsdf.max_weight = 20.0f;
  mc.tsdf.weight_function = WeightFunction::kConstant;
  mc.esdf = SafeEsdfConfig();
  mc.esdf.max_distance_m = 1.0f;
  std::vector<std::unique_ptr<Mapper>> mappers;
  for (int threads : {1, 2, 3}) {
    mc.esdf.threads = threads;
    mappers.push_back(std::move(*Mapper::Create(mc)));
  }
  auto scan = [&](const Scene& scene, const std::vector<Transform>& views) {
    for (const auto& m : mappers) {
      const Status s = testing::ScanInto(scene, views, {m.get()}, m.get());
      ASSERT_TRUE(s.ok()) << s.ToString();
    }
  };
  auto same = [&](const char* stage) {
    const EsdfLayer& one = mappers[0]->esdf();
    size_t sites = 0, written = 0;
    one.ForEachBlock([&](const BlockIndex&, const EsdfBlock& block) {
      for (const EsdfVoxel& v : block.voxels) {
        sites += v.is_site();
        written += v.distance_m != mc.esdf.max_distance_m;
      }
    });
    ASSERT_GT(sites, 1000u) << stage;  // a field, not an empty one
    ASSERT_GT(written, 10000u) << stage;
    for (size_t k = 1; k < mappers.size(); ++k) {
      const EsdfLayer& other = mappers[k]->esdf();
      ASSERT_EQ(one.num_blocks(), other.num_blocks()) << stage;
      size_t differ = 0;
      one.ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
        const EsdfBlock* o = other.GetBlock(b);
        ASSERT_NE(o, nullptr) << stage;
        for (int i = 0; i < kVoxelsPerBlock; ++i) {
          const EsdfVoxel &x = block.voxels[i], &y = o->voxels[i];
          differ += x.distance_m != y.distance_m || x.flags != y.flags ||
                    std::memcmp(x.site_offset, y.site_offset, sizeof(x.site_offset)) != 0 ||
                    x.nearest_site_squared() != y.nearest_site_squared();
        }
      });
      EXPECT_EQ(differ, 0u) << stage << ", " << k + 1 << " threads";
    }
  };
  const auto near = testing::SphereOfViews({0.0f, 0.0f, 0.0f}, 1.0f, 6);
  ASSERT_NO_FATAL_FAILURE(scan(with, {near.begin(), near.begin() + 3}));
  ASSERT_NO_FATAL_FAILURE(same("first views"));
  ASSERT_NO_FATAL_FAILURE(scan(without, near));
  ASSERT_NO_FATAL_FAILURE(same("sphere gone"));
  const Region region = Region::Box({0.2f, -0.6f, -0.5f}, {1.0f, 0.2f, 0.5f});
  for (const auto& m : mappers) {
    ASSERT_TRUE(m->ClearRegion(region, ClearTo::kUnknown).has_value());
    ASSERT_TRUE(m->UpdateEsdf().has_value());
  }
  ASSERT_NO_FATAL_FAILURE(same("region cleared"));
  ASSERT_NO_FATAL_FAILURE(scan(with, {near.begin() + 2, near.begin() + 5}));
  ASSERT_NO_FATAL_FAILURE(same("seen again"));
}

// Returns that arrive with no TSDF change (the TSDF was fused earlier) are offered all the same:
// the update re-offers the blocks within reach of the returns that changed.
TEST(EsdfIncremental, ReturnsAreOfferedWhereverTheyChange) {
  const Scene scene({Primitive::Box({0.1f, 0.0f, 0.0f}, {0.2f, 0.2f, 0.2f},
                                    Eigen::Quaternionf(Eigen::AngleAxisf(0.5f, Vec3f::UnitZ())))});
  const auto views = testing::SphereOfViews({0, 0, 0}, 1.2f, 8);
  TsdfLayer tsdf(kVoxel);
  auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, Fusion()));
  testing::IntegrateViews(scene, testing::SmallCamera(), views, integrator.get(), &tsdf);
  EsdfConfig config;
  config.max_distance_m = 1.0f;
  config.return_sites = true;
  SurfaceReturns returns(kVoxel);
  auto updater = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kIncremental, config));
  updater->set_returns(&returns);
  EsdfLayer inc(kVoxel);
  ASSERT_TRUE(updater->Rebuild(tsdf, &inc).has_value());
  const EsdfLayer before = inc.ShareBlocks();
  for (const Transform& T : views) {
    returns.AddDepth(RenderDepth(SceneRayCaster(scene), testing::SmallCamera(), T), testing::SmallCamera(), T,
                     Fusion().min_ray_length_m, Fusion().max_ray_length_m);
  }
  auto u = updater->Update(tsdf, {}, {}, &inc);
  ASSERT_TRUE(u.has_value()) << u.error().ToString();
  EXPECT_GT(u->updated_blocks.size(), 0u);
  EsdfLayer batch(kVoxel);
  auto reference = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kBatch, config));
  reference->set_returns(&returns);
  ASSERT_TRUE(reference->Rebuild(tsdf, &batch).has_value());
  const FieldDifference d = CompareFields(inc, batch, config.max_distance_m);
  const FieldDifference changed = CompareFields(before, batch, config.max_distance_m);
  ASSERT_GT(d.compared, 2000u);
  EXPECT_GT(changed.off, 100u) << "the returns changed the field";
  EXPECT_LE(static_cast<double>(d.off) / d.compared, 0.002) << d.off << " of " << d.compared;
  EXPECT_LE(d.max_over_m, 0.75 * kVoxel);
}

// A board thinner than a voxel, seen from above and below at grazing angles, leaves the TSDF no
// zero crossing: the views from either side average to small positive distances. Without return
// sites the field above it says the distance to the room's walls; with them (both updaters) the
// returns in its voxels are sites and the field stays within a voxel of the truth.
TEST(EsdfIncremental, ABoardThinnerThanAVoxelStillBlocksWithReturnSites) {
  Scene scene({Primitive::Box({0.0f, 0.0f, 0.0f}, {0.5f, 0.4f, 0.01f})});  // 2 cm thick
  testing::AddClosedRoom(&scene, 2.0f);
  std::vector<Transform> views;
  for (float h : {0.25f, -0.25f}) {
    for (int i = 0; i < 8; ++i) {
      const float a = 2.0f * static_cast<float>(M_PI) * (i + 0.5f * (h < 0)) / 8;
      views.push_back(LookAt(Vec3f(1.5f * std::cos(a), 1.5f * std::sin(a), h), Vec3f::Zero()));
    }
  }
  double worst[2][2] = {{0, 0}, {0, 0}};  // [return sites][incremental]
  for (int with = 0; with < 2; ++with) {
    for (int incremental = 0; incremental < 2; ++incremental) {
      MapperConfig mc;
      mc.voxel_size_m = kVoxel;
      mc.tsdf = Fusion();
      mc.tsdf.max_ray_length_m = 6.0f;
      mc.esdf.max_distance_m = 1.0f;
      mc.esdf.return_sites = with == 1;
      mc.esdf_updater = incremental ? EsdfUpdaterType::kIncremental : EsdfUpdaterType::kBatch;
      std::unique_ptr<Mapper> mapper = std::move(*Mapper::Create(mc));
      const Status s = testing::ScanInto(scene, views, {mapper.get()}, incremental ? mapper.get() : nullptr);
      ASSERT_TRUE(s.ok()) << s.ToString();
      ASSERT_TRUE(mapper->UpdateEsdf().has_value());
      // Voxels 1 to 4 voxels above and below the board, over its middle.
      for (int z = 1; z <= 4; ++z) {
        for (int sign : {-1, 1}) {
          for (float x = -0.3f; x <= 0.3f; x += kVoxel) {
            for (float y = -0.25f; y <= 0.25f; y += kVoxel) {
              const Vec3f p(x, y, sign * (z + 0.5f) * kVoxel);
              const EsdfVoxel* v = mapper->esdf().GetVoxel(GlobalVoxelFromPoint(p, 1.0f / kVoxel));
              if (v == nullptr || !v->observed()) continue;
              const Vec3f c = VoxelCenter(GlobalVoxelFromPoint(p, 1.0f / kVoxel), kVoxel);
              const double truth = std::abs(c.z()) - 0.01;
              worst[with][incremental] = std::max(worst[with][incremental], v->distance_m - truth);
            }
          }
        }
      }
    }
  }
  std::printf("over the board: %.3f / %.3f m without return sites (batch / incremental), %.3f / %.3f with\n",
              worst[0][0], worst[0][1], worst[1][0], worst[1][1]);
  EXPECT_GT(worst[0][0], 3 * kVoxel);  // lost without them
  EXPECT_LE(worst[1][0], kVoxel);
  EXPECT_LE(worst[1][1], kVoxel);
}

// Removals put off until a sweep (EsdfConfig::Incremental::sweep_updates, the default map's 10
// here 4): a sphere vanishes from a room, a camera moves past the frontier. Between sweeps the
// field keeps the sites that went, so it may only understate the batch's over the same TSDF, and
// it does; after a sweep it is the batch's again (the brute force's, over the sites left).
TEST(EsdfIncremental, RemovalsPutOffUntilASweepOnlyUnderstate) {
  Scene without({Primitive::Box({0.8f, 0, 0}, {0.1f, 0.4f, 0.4f})});
  testing::AddClosedRoom(&without, 2.0f);
  Scene with = without;
  with.Add(Primitive::Sphere({0, 0, 0}, 0.3f));
  TsdfConfig fusion = Fusion();
  fusion.max_weight = 20.0f;
  fusion.weight_function = WeightFunction::kConstant;
  fusion.max_ray_length_m = 6.0f;
  for (const bool frontier : {false, true}) {
    EsdfConfig config;
    config.max_distance_m = 1.5f;
    config.frontier_sites = frontier;
    config.incremental.sweep_updates = 4;
    TsdfLayer tsdf(kVoxel);
    EsdfLayer esdf(kVoxel);
    auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, fusion));
    auto updater = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kIncremental, config));
    auto batch = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kBatch, config));
    const auto views = testing::SphereOfViews({0.3f, 0, 0}, 1.4f, 6);
    size_t updates = 0;
    double most_under_m = 0.0;
    auto run = [&](const Scene& scene, int rounds) {
      const SceneRayCaster caster(scene);
      for (int round = 0; round < rounds; ++round) {
        for (const Transform& T : views) {
          ASSERT_NO_FATAL_FAILURE(FuseView(caster, T, *integrator, *updater, &tsdf, &esdf));
          if (++updates % 3 != 0) continue;  // compared at every third update
          EsdfLayer reference(kVoxel);
          ASSERT_TRUE(batch->Rebuild(tsdf, &reference).has_value());
          const FieldDifference d = CompareFields(esdf, reference, config.max_distance_m);
          ASSERT_GT(d.compared, 10000u);
          // Never above the batch but where the two measure to equidistant sites or another
          // neighbour's crossing (EsdfIncremental.AgreesWithTheBatchUpdater): 0.21 % of the
          // voxels at one update here with no removal put off.
          EXPECT_LE(static_cast<double>(d.over) / d.compared, 0.004) << "update " << updates;
          EXPECT_LE(d.max_over_m, 0.75 * kVoxel) << "update " << updates;
          esdf.ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
            const EsdfBlock* other = reference.GetBlock(b);
            for (int i = 0; i < kVoxelsPerBlock && other != nullptr; ++i) {
              if (!block.voxels[i].observed()) continue;
              most_under_m = std::max(most_under_m, static_cast<double>(std::abs(other->voxels[i].distance_m) -
                                                                        std::abs(block.voxels[i].distance_m)));
            }
          });
        }
      }
    };
    run(with, 1);
    run(without, 2);
    ASSERT_EQ(updates, 18u);
    // The 18th update was no sweep; two more, the second one is.
    const SceneRayCaster caster(without);
    for (int k = 0; k < 2; ++k) {
      ASSERT_NO_FATAL_FAILURE(FuseView(caster, views[static_cast<size_t>(k)], *integrator, *updater, &tsdf, &esdf));
    }
    // Measured: 0.25 m (0.91 m with frontier sites) below the batch at worst; 0.015 m with no
    // removal put off (sweep_updates 1).
    std::printf("frontier %d: up to %.3f m below the batch between sweeps\n", frontier, most_under_m);
    EXPECT_GT(most_under_m, 2 * kVoxel) << "removals were put off";
    if (!frontier) {
      // Around the change, as EsdfIncremental.RemovingAnObstacleRaisesTheDistancesThatDependedOnIt.
      const Exactness e = CompareWithBruteForce(tsdf, esdf, config.max_distance_m, 3, 1.0f);
      ASSERT_GT(e.checked, 2000u);
      EXPECT_LT(e.max_error_vox, 0.1) << "after the sweep";
      EXPECT_LE(static_cast<double>(e.off) / e.checked, 0.001) << e.off << " of " << e.checked;
    } else {
      EsdfLayer reference(kVoxel);
      ASSERT_TRUE(batch->Rebuild(tsdf, &reference).has_value());
      const FieldDifference d = CompareFields(esdf, reference, config.max_distance_m);
      EXPECT_LE(static_cast<double>(d.off) / d.compared, 0.002) << "after the sweep: " << d.off << " of " << d.compared;
    }
  }
}
}  // namespace
}  // namespace clearance
