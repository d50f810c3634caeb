#include "clearance/mapping/map_snapshot.h"

#include <gtest/gtest.h>

#include <atomic>
#include <random>
#include <thread>

#include "clearance/mapping/esdf_integrator.h"
#include "support/test_support.h"

namespace clearance {
namespace {

constexpr float kVoxel = 0.08f;

TEST(SnapshotStore, VersionsOnlyGrow) {
  SnapshotStore store;
  EXPECT_EQ(store.Latest(), nullptr);
  EXPECT_EQ(store.version(), 0u);
  TsdfLayer tsdf(kVoxel);
  EsdfLayer esdf(kVoxel);
  KnownObstacles obstacles;
  ASSERT_TRUE(store.Publish(MakeSnapshot(1, tsdf, esdf, obstacles, 2.0f)).ok());
  ASSERT_TRUE(store.Publish(MakeSnapshot(3, tsdf, esdf, obstacles, 2.0f)).ok());
  EXPECT_EQ(store.Publish(MakeSnapshot(3, tsdf, esdf, obstacles, 2.0f)).code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(store.Publish(nullptr).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(store.version(), 3u);
}

// A replaced snapshot a reader still holds is not freed by that reader's release: the store keeps
// it until the writer's next Publish or Reclaim. One no reader holds is freed at once.
TEST(SnapshotStore, ReadersNeverFreeAReplacedSnapshot) {
  SnapshotStore store;
  TsdfLayer tsdf(kVoxel);
  EsdfLayer esdf(kVoxel);
  KnownObstacles obstacles;
  ASSERT_TRUE(store.Publish(MakeSnapshot(1, tsdf, esdf, obstacles, 2.0f)).ok());
  std::weak_ptr<const MapSnapshot> unheld = store.Latest();
  ASSERT_TRUE(store.Publish(MakeSnapshot(2, tsdf, esdf, obstacles, 2.0f)).ok());
  EXPECT_TRUE(unheld.expired()) << "version 1 had no reader: Publish frees it";

  std::shared_ptr<const MapSnapshot> reader = store.Latest();  // a query pins version 2
  const std::weak_ptr<const MapSnapshot> watched = reader;
  ASSERT_TRUE(store.Publish(MakeSnapshot(3, tsdf, esdf, obstacles, 2.0f)).ok());
  EXPECT_EQ(store.Reclaim(), 1u) << "version 2 is still held";
  reader.reset();  // the query ends
  EXPECT_FALSE(watched.expired()) << "the reader's release must not free the snapshot";
  EXPECT_EQ(store.Reclaim(), 0u);
  EXPECT_TRUE(watched.expired());
  EXPECT_EQ(store.version(), 3u);
}

// One writer integrates, updates the ESDF and publishes; readers hammer queries on the snapshots
// meanwhile. Each reader sees versions that never go back, and a snapshot it holds answers the
// same at the end as at the start although the writer changed the map underneath (blocks are
// copied before the writer edits them). Built with -DCLEARANCE_TSAN=ON, the suite also runs this
// under ThreadSanitizer (scripts/test.sh).
TEST(MapSnapshot, ReadersStayConsistentWhileTheWriterUpdates) {
  const Scene scene({Primitive::Sphere({0, 0, 0}, 0.4f), Primitive::Box({0.9f, 0, 0}, {0.2f, 0.3f, 0.3f})});
  TsdfConfig tc;
  tc.truncation_m = 3 * kVoxel;
  tc.dropoff_epsilon_m = kVoxel;
  auto integrator = std::move(*TsdfIntegrator::Create(TsdfIntegratorType::kProjective, tc));
  auto updater = std::move(*EsdfUpdater::Create(EsdfUpdaterType::kIncremental, EsdfConfig{}));
  TsdfLayer tsdf(kVoxel);
  EsdfLayer esdf(kVoxel);
  KnownObstacles obstacles;
  SnapshotStore store;
  ASSERT_TRUE(store.Publish(MakeSnapshot(1, tsdf, esdf, obstacles, 2.0f)).ok());

  std::atomic<bool> done{false};
  std::atomic<int> failures{0};
  std::atomic<long> queries{0};
  auto reader = [&](uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-1.2f, 1.2f);
    uint64_t last_version = 0;
    std::shared_ptr<const MapSnapshot> held;
    std::vector<Vec3f> probes;
    std::vector<DistanceSample> first;
    while (!done.load()) {
      std::shared_ptr<const MapSnapshot> s = store.Latest();
      if (s->version < last_version) failures.fetch_add(1);
      last_version = s->version;
      if (held == nullptr && s->version > 3) {  // keep one mid-run snapshot and remember its answers
        held = s;
        for (int i = 0; i < 200; ++i) probes.emplace_back(u(rng), u(rng), u(rng));
        for (const Vec3f& p : probes) first.push_back(held->field->Sample(p, Interpolation::kTrilinear));
      }
      for (int i = 0; i < 100; ++i) {
        const Vec3f p(u(rng), u(rng), u(rng));
        const DistanceSample a = s->field->Sample(p, Interpolation::kTrilinear);
        const DistanceSample b = s->field->Sample(p, Interpolation::kTrilinear);
        if (a.distance_m != b.distance_m || a.state != b.state) failures.fetch_add(1);
      }
      queries.fetch_add(200);
    }
    if (held != nullptr) {
      for (size_t i = 0; i < probes.size(); ++i) {
        const DistanceSample again = held->field->Sample(probes[i], Interpolation::kTrilinear);
        if (again.distance_m != first[i].distance_m || again.state != first[i].state) failures.fetch_add(1);
      }
    } else {
      failures.fetch_add(1000);  // the reader never saw the map change: the test proved nothing
    }
  };
  std::vector<std::thread> readers;
  for (uint32_t t = 0; t < 3; ++t) readers.emplace_back(reader, 100 + t);

  const SceneRayCaster caster(scene);
  uint64_t version = 1;
  for (const Transform& T : testing::SphereOfViews({0.3f, 0, 0}, 2.0f, 24)) {
    auto r =
        integrator->IntegrateDepth(RenderDepth(caster, testing::SmallCamera(), T), testing::SmallCamera(), T, &tsdf);
    ASSERT_TRUE(r.has_value());
    ASSERT_TRUE(updater->Update(tsdf, r->touched_blocks, r->removed_blocks, &esdf).has_value());
    ASSERT_TRUE(store.Publish(MakeSnapshot(++version, tsdf, esdf, obstacles, 2.0f)).ok());
  }
  // Let the readers work on the final map a moment, bounded by a query count, not a sleep.
  const long target = queries.load() + 20000;
  while (queries.load() < target) std::this_thread::yield();
  done = true;
  for (std::thread& t : readers) t.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(store.version(), version);
}

}  // namespace
}  // namespace clearance
