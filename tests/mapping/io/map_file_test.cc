#include "clearance/mapping/io/map_file.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <filesystem>
#include <fstream>

#include "clearance/mapping/esdf_integrator.h"
#include "clearance/mapping/map_snapshot.h"
#include "support/test_support.h"

namespace clearance::io {
namespace {

constexpr float kVoxel = 0.1f;

struct World {
  TsdfLayer tsdf{kVoxel};
  EsdfLayer esdf{kVoxel};
  KnownObstacles obstacles;
  std::unique_ptr<TsdfIntegrator> integrator = *TsdfIntegrator::Create(TsdfIntegratorType::kProjective, TsdfConfig{});
  std::unique_ptr<EsdfUpdater> updater = *EsdfUpdater::Create(EsdfUpdaterType::kIncremental, EsdfConfig{});
  uint64_t version = 0;

  void Fuse(const Scene& scene, int views) {
    const auto poses = testing::RingOfViews(Vec3f::Zero(), 1.5f, 0.3f, views);
    for (const Transform& T : poses) {
      const DepthImage depth = RenderDepth(SceneRayCaster(scene), testing::SmallCamera(), T);
      auto report = integrator->IntegrateDepth(depth, testing::SmallCamera(), T, &tsdf);
      ASSERT_TRUE(report.has_value());
      ASSERT_TRUE(updater->Update(tsdf, report->touched_blocks, report->removed_blocks, &esdf).has_value());
    }
  }
  std::shared_ptr<const MapSnapshot> Snapshot() { return MakeSnapshot(++version, tsdf, esdf, obstacles, 2.0f); }
};

Scene TestScene() {
  Scene scene;
  testing::AddClosedRoom(&scene, 2.5f);
  scene.Add(Primitive::Sphere({0.3f, 0.2f, 0.1f}, 0.4f));
  scene.Add(Primitive::Box({-0.6f, -0.4f, -0.2f}, {0.2f, 0.3f, 0.4f}));
  return scene;
}

template <typename V>
void ExpectSameLayer(const Layer<V>& a, const Layer<V>& b) {
  ASSERT_EQ(a.num_blocks(), b.num_blocks());
  EXPECT_EQ(a.voxel_size_m(), b.voxel_size_m());
  a.ForEachBlock([&](const BlockIndex& i, const Block<V>& block) {
    const Block<V>* other = b.GetBlock(i);
    ASSERT_NE(other, nullptr);
    EXPECT_EQ(std::memcmp(block.voxels.data(), other->voxels.data(), sizeof(block.voxels)), 0);
  });
}

TEST(MapFile, LoadRestoresExactlyWhatWasSaved) {
  World world;
  world.Fuse(TestScene(), 6);
  ASSERT_TRUE(world.obstacles
                  .Set("table", Primitive::Box({1, 1, 0}, {0.5f, 0.3f, 0.02f},
                                               Eigen::Quaternionf(Eigen::AngleAxisf(0.3f, Vec3f::UnitZ()))))
                  .ok());
  ASSERT_TRUE(world.obstacles.Set("floor", Primitive::Plane(Vec3f::UnitZ(), -1.0f)).ok());
  const std::string path = testing::TempDir("mapfile") + "/map.db";
  io::MapWriter writer;
  auto snapshot = world.Snapshot();
  auto saved = writer.Save(path, snapshot, 2.0f);
  ASSERT_TRUE(saved.has_value()) << saved.error().ToString();
  EXPECT_EQ(saved->blocks_written, world.tsdf.num_blocks() + world.esdf.num_blocks());

  auto loaded = io::LoadMapFile(path);
  ASSERT_TRUE(loaded.has_value()) << loaded.error().ToString();
  EXPECT_EQ(loaded->map_version, snapshot->version);
  EXPECT_EQ(loaded->max_distance_m, 2.0f);
  ExpectSameLayer(world.tsdf, *loaded->tsdf);
  ExpectSameLayer(world.esdf, *loaded->esdf);
  ASSERT_EQ(loaded->obstacles.size(), 2u);
  for (const Vec3f& p : {Vec3f(1, 1, 0.1f), Vec3f(0.2f, 0.9f, -0.5f), Vec3f(3, -2, 1)}) {
    EXPECT_NEAR(loaded->obstacles.SignedDistance(p), world.obstacles.SignedDistance(p), 1e-5f);
  }
}

TEST(MapFile, SecondSaveWritesOnlyChangedBlocksAndDeletesRemovedOnes) {
  World world;
  world.Fuse(TestScene(), 4);
  const std::string path = testing::TempDir("mapfile") + "/map.db";
  io::MapWriter writer;
  ASSERT_TRUE(writer.Save(path, world.Snapshot(), 2.0f).has_value());
  auto unchanged = writer.Save(path, world.Snapshot(), 2.0f);
  ASSERT_TRUE(unchanged.has_value());
  EXPECT_EQ(unchanged->blocks_written, 0u);
  EXPECT_EQ(unchanged->blocks_deleted, 0u);

  // Change a few blocks and remove one (from both layers).
  const BlockIndex gone = world.tsdf.BlockIndices().front();
  world.tsdf.RemoveBlock(gone);
  world.esdf.RemoveBlock(gone);
  const BlockIndex changed = world.tsdf.BlockIndices().front();
  world.tsdf.GetMutableBlock(changed)->voxels[0].weight += 1.0f;
  auto delta = writer.Save(path, world.Snapshot(), 2.0f);
  ASSERT_TRUE(delta.has_value());
  EXPECT_EQ(delta->blocks_written, 1u);
  EXPECT_EQ(delta->blocks_deleted, 2u);
  auto loaded = io::LoadMapFile(path);
  ASSERT_TRUE(loaded.has_value());
  ExpectSameLayer(world.tsdf, *loaded->tsdf);
  ExpectSameLayer(world.esdf, *loaded->esdf);

  // Another writer (another daemon run) does not trust the file's contents: it writes them all.
  io::MapWriter fresh;
  auto full = fresh.Save(path, world.Snapshot(), 2.0f);
  ASSERT_TRUE(full.has_value());
  EXPECT_EQ(full->blocks_written, world.tsdf.num_blocks() + world.esdf.num_blocks());
}

// What the file's blocks table is and its page size, as SQLite reports them.
struct FileLayout {
  int page_size = 0;
  std::string blocks_sql;
};
FileLayout LayoutOf(const std::string& path) {
  FileLayout layout;
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* stmt = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, "PRAGMA page_size", -1, &stmt, nullptr), SQLITE_OK);
  if (sqlite3_step(stmt) == SQLITE_ROW) layout.page_size = sqlite3_column_int(stmt, 0);
  sqlite3_finalize(stmt);
  EXPECT_EQ(sqlite3_prepare_v2(db, "SELECT sql FROM sqlite_master WHERE name = 'blocks'", -1, &stmt, nullptr),
            SQLITE_OK);
  if (sqlite3_step(stmt) == SQLITE_ROW) layout.blocks_sql = reinterpret_cast<const char*>(sqlite3_column_text(stmt, 0));
  sqlite3_finalize(stmt);
  sqlite3_close(db);
  return layout;
}

TEST(MapFile, BlocksAreRowsInLargePagesAndAWholeSaveUpgradesAnOldFile) {
  World world;
  world.Fuse(TestScene(), 4);
  const std::string dir = testing::TempDir("mapfile");
  // A new file: 32 KiB pages and a rowid table, so that a block's kilobytes stay in its page
  // (an index-organised table keeps about a quarter page of a row, the rest overflows).
  io::MapWriter writer;
  ASSERT_TRUE(writer.Save(dir + "/new.db", world.Snapshot(), 2.0f).has_value());
  const FileLayout fresh = LayoutOf(dir + "/new.db");
  EXPECT_EQ(fresh.page_size, 32768);
  EXPECT_NE(fresh.blocks_sql.find("UNIQUE"), std::string::npos) << fresh.blocks_sql;
  EXPECT_EQ(fresh.blocks_sql.find("WITHOUT ROWID"), std::string::npos) << fresh.blocks_sql;

  // A file in the earlier layout (WITHOUT ROWID): it loads, and a whole save into it
  // rewrites the table in the new layout with the same answers.
  const std::string old_path = dir + "/old.db";
  ASSERT_TRUE(writer.Save(old_path, world.Snapshot(), 2.0f).has_value());
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(old_path.c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db,
                           "ALTER TABLE blocks RENAME TO new_blocks;"
                           "CREATE TABLE blocks (layer INTEGER NOT NULL, x INTEGER NOT NULL, y INTEGER NOT NULL,"
                           " z INTEGER NOT NULL, data BLOB NOT NULL, PRIMARY KEY (layer, x, y, z)) WITHOUT ROWID;"
                           "INSERT INTO blocks SELECT layer, x, y, z, data FROM new_blocks; DROP TABLE new_blocks;",
                           nullptr, nullptr, nullptr),
              SQLITE_OK);
    sqlite3_close(db);
  }
  ASSERT_NE(LayoutOf(old_path).blocks_sql.find("WITHOUT ROWID"), std::string::npos);
  auto old_loaded = io::LoadMapFile(old_path);
  ASSERT_TRUE(old_loaded.has_value()) << old_loaded.error().ToString();
  ExpectSameLayer(world.tsdf, *old_loaded->tsdf);
  io::MapWriter another;  // another daemon run: it does not trust the file, so it writes it whole
  ASSERT_TRUE(another.Save(old_path, world.Snapshot(), 2.0f).has_value());
  EXPECT_EQ(LayoutOf(old_path).blocks_sql.find("WITHOUT ROWID"), std::string::npos);
  auto upgraded = io::LoadMapFile(old_path);
  ASSERT_TRUE(upgraded.has_value()) << upgraded.error().ToString();
  ExpectSameLayer(world.tsdf, *upgraded->tsdf);
  ExpectSameLayer(world.esdf, *upgraded->esdf);
}

TEST(MapFile, MissingCorruptAndForeignFilesAreNamedErrors) {
  const std::string dir = testing::TempDir("mapfile");
  auto missing = io::LoadMapFile(dir + "/none.db");
  ASSERT_FALSE(missing.has_value());
  EXPECT_EQ(missing.error().code(), StatusCode::kNotFound);
  EXPECT_NE(missing.error().message().find("none.db"), std::string::npos);

  std::ofstream(dir + "/garbage.db") << "this is not a database at all, just text";
  auto garbage = io::LoadMapFile(dir + "/garbage.db");
  ASSERT_FALSE(garbage.has_value());
  EXPECT_EQ(garbage.error().code(), StatusCode::kDataLoss);
  EXPECT_NE(garbage.error().message().find("garbage.db"), std::string::npos);

  // A valid map whose block row is truncated, then one with a future format version.
  World world;
  world.Fuse(TestScene(), 2);
  io::MapWriter writer;
  const std::string path = dir + "/map.db";
  ASSERT_TRUE(writer.Save(path, world.Snapshot(), 2.0f).has_value());
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db,
                         "UPDATE blocks SET data = zeroblob(100) WHERE (layer, x, y, z) IN "
                         "(SELECT layer, x, y, z FROM blocks LIMIT 1)",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  auto truncated = io::LoadMapFile(path);
  ASSERT_FALSE(truncated.has_value());
  EXPECT_EQ(truncated.error().code(), StatusCode::kDataLoss);
  EXPECT_NE(truncated.error().message().find("100 bytes"), std::string::npos) << truncated.error().message();

  ASSERT_TRUE(io::MapWriter().Save(path, world.Snapshot(), 2.0f).has_value());
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "UPDATE meta SET value = '99' WHERE key = 'format_version'", nullptr, nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
  auto future = io::LoadMapFile(path);
  ASSERT_FALSE(future.has_value());
  EXPECT_EQ(future.error().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(future.error().message().find("format version 99"), std::string::npos);
}

// Values a crafted file could hold are checked in the type the layers use (float32 voxel sizes)
// and the range their indices allow: such a file is refused whole, never loaded half-valid.
TEST(MapFile, CraftedSizesAndIndicesAreRefusedAsDataLoss) {
  const std::string dir = testing::TempDir("mapfile_crafted");
  World world;
  world.Fuse(TestScene(), 2);
  const std::pair<const char*, const char*> edits[] = {
      {"UPDATE meta SET value = '1e-50' WHERE key = 'voxel_size_m'", "voxel_size_m"},  // 0 as a float
      {"UPDATE meta SET value = '1e300' WHERE key = 'voxel_size_m'", "voxel_size_m"},  // infinite as a float
      {"UPDATE meta SET value = 'nan' WHERE key = 'esdf_max_distance_m'", "esdf_max_distance_m"},
      {"UPDATE blocks SET x = 2147483647 WHERE (layer, x, y, z) IN (SELECT layer, x, y, z FROM blocks LIMIT 1)",
       "outside the map's range"},
      {"UPDATE blocks SET z = -2147483648 WHERE (layer, x, y, z) IN (SELECT layer, x, y, z FROM blocks LIMIT 1)",
       "outside the map's range"},
      {"UPDATE blocks SET y = 4294967296 WHERE (layer, x, y, z) IN (SELECT layer, x, y, z FROM blocks LIMIT 1)",
       "outside the map's range"},  // would wrap to 0 as an int
  };
  for (const auto& [sql, needle] : edits) {
    const std::string path = dir + "/map.db";
    std::filesystem::remove(path);
    ASSERT_TRUE(io::MapWriter().Save(path, world.Snapshot(), 2.0f).has_value());
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    ASSERT_EQ(sqlite3_exec(db, sql, nullptr, nullptr, nullptr), SQLITE_OK) << sql;
    sqlite3_close(db);
    auto loaded = io::LoadMapFile(path);
    ASSERT_FALSE(loaded.has_value()) << sql;
    EXPECT_EQ(loaded.error().code(), StatusCode::kDataLoss) << sql;
    EXPECT_NE(loaded.error().message().find(needle), std::string::npos) << sql << ": " << loaded.error().message();
  }
}

// A symbolic link as the map file is not followed (it could lead out of the map directory).
TEST(MapFile, ALinkAsTheMapFileIsNotFollowed) {
  const std::string dir = testing::TempDir("mapfile_link");
  World world;
  world.Fuse(TestScene(), 1);
  std::filesystem::create_symlink(dir + "/elsewhere.db", dir + "/link.db");
  auto saved = io::MapWriter().Save(dir + "/link.db", world.Snapshot(), 2.0f);
  EXPECT_FALSE(saved.has_value());
  EXPECT_FALSE(std::filesystem::exists(dir + "/elsewhere.db"));
}

}  // namespace
}  // namespace clearance::io
