#include "clearance/mapping/io/map_file.h"

#include <sqlite3.h>

#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <random>
#include <vector>

namespace clearance::io {
namespace {

static_assert(std::endian::native == std::endian::little, "map files store little-endian voxels as they lie in memory");

constexpr int kTsdfLayer = 0;
constexpr int kEsdfLayer = 1;

// One connection, closed on every path out.
class Database {
 public:
  ~Database() {
    if (db_ != nullptr) sqlite3_close(db_);
  }
  Status Open(const std::string& path, int flags) {
    path_ = path;
    // A symbolic link as the file is refused: it could lead out of the map directory.
    if (sqlite3_open_v2(path.c_str(), &db_, flags | SQLITE_OPEN_NOFOLLOW, nullptr) != SQLITE_OK) {
      return DataLoss("cannot open map file " + path + ": " + (db_ ? sqlite3_errmsg(db_) : "out of memory"));
    }
    sqlite3_busy_timeout(db_, 5000);
    return Status::Ok();
  }
  Status Exec(const char* sql) {
    char* error = nullptr;
    if (sqlite3_exec(db_, sql, nullptr, nullptr, &error) != SQLITE_OK) {
      std::string message = error ? error : "unknown error";
      sqlite3_free(error);
      return DataLoss("map file " + path_ + ": " + message + " (in: " + sql + ")");
    }
    return Status::Ok();
  }
  Status Error(const std::string& what) const {
    return DataLoss("map file " + path_ + ": " + what + ": " + sqlite3_errmsg(db_));
  }
  sqlite3* get() const { return db_; }
  const std::string& path() const { return path_; }

 private:
  sqlite3* db_{nullptr};
  std::string path_;
};

class Statement {
 public:
  Statement(Database& db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db.get(), sql, -1, &stmt_, nullptr) != SQLITE_OK) stmt_ = nullptr;
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  bool ok() const { return stmt_ != nullptr; }
  sqlite3_stmt* get() const { return stmt_; }
  Status Step(const std::string& what) {
    const int rc = sqlite3_step(stmt_);
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
    if (rc != SQLITE_DONE) return db_.Error(what);
    return Status::Ok();
  }

 private:
  Database& db_;
  sqlite3_stmt* stmt_{nullptr};
};

std::string RandomToken() {
  std::random_device device;
  std::string token;
  for (int i = 0; i < 4; ++i) token += std::to_string(device()) + "-";
  return token;
}

std::vector<float> EncodePrimitive(const Primitive& p) {
  const Eigen::Quaternionf q(p.T_W_P.rotation());
  const Vec3f t = p.T_W_P.translation();
  return {static_cast<float>(p.type),
          q.w(),
          q.x(),
          q.y(),
          q.z(),
          t.x(),
          t.y(),
          t.z(),
          p.half_extents_m.x(),
          p.half_extents_m.y(),
          p.half_extents_m.z(),
          p.radius_m,
          p.half_height_m};
}

Expected<Primitive> DecodePrimitive(const float* f, size_t n, const std::string& where) {
  if (n != 13) return DataLoss(where + ": obstacle record has " + std::to_string(n) + " values, expected 13");
  if (!(f[0] >= 0.0f && f[0] <= static_cast<float>(PrimitiveType::kPlane))) {
    return DataLoss(where + ": unknown primitive type " + std::to_string(f[0]));
  }
  const int type = static_cast<int>(f[0]);
  if (type < 0 || type > static_cast<int>(PrimitiveType::kPlane) || f[0] != static_cast<float>(type)) {
    return DataLoss(where + ": unknown primitive type " + std::to_string(f[0]));
  }
  Primitive p;
  p.type = static_cast<PrimitiveType>(type);
  const Eigen::Quaternionf q(f[1], f[2], f[3], f[4]);
  p.T_W_P = Transform::Identity();
  p.T_W_P.linear() = q.toRotationMatrix();
  p.T_W_P.translation() = Vec3f(f[5], f[6], f[7]);
  p.half_extents_m = Vec3f(f[8], f[9], f[10]);
  p.radius_m = f[11];
  p.half_height_m = f[12];
  if (Status s = p.Validate(); !s.ok()) return DataLoss(where + ": " + s.message());
  return p;
}

template <typename Voxel>
bool ValidVoxels(const Voxel* voxels);
template <>
bool ValidVoxels(const TsdfVoxel* v) {
  for (int i = 0; i < kVoxelsPerBlock; ++i) {
    if (!std::isfinite(v[i].distance_m) || !std::isfinite(v[i].weight) || v[i].weight < 0.0f) return false;
  }
  return true;
}
template <>
bool ValidVoxels(const EsdfVoxel* v) {
  for (int i = 0; i < kVoxelsPerBlock; ++i) {
    if (!std::isfinite(v[i].distance_m) || (v[i].flags & ~0x7) != 0) return false;
  }
  return true;
}

// Writes the blocks of `layer` that differ from `previous` (all when previous is null) and
// deletes the rows of blocks that are gone.
template <typename Voxel>
Status WriteLayer(Database& db, Statement& insert, Statement& erase, int layer_id, const Layer<Voxel>& layer,
                  const Layer<Voxel>* previous, MapSaveReport* report) {
  Status status = Status::Ok();
  layer.ForEachBlock([&](const BlockIndex& b, const Block<Voxel>& block) {
    if (!status.ok()) return;
    if (previous != nullptr && previous->GetBlock(b) == &block) return;  // shared: unchanged
    sqlite3_bind_int(insert.get(), 1, layer_id);
    sqlite3_bind_int(insert.get(), 2, b.x);
    sqlite3_bind_int(insert.get(), 3, b.y);
    sqlite3_bind_int(insert.get(), 4, b.z);
    sqlite3_bind_blob(insert.get(), 5, block.voxels.data(), sizeof(block.voxels), SQLITE_STATIC);
    status = insert.Step("writing a block");
    ++report->blocks_written;
  });
  if (!status.ok() || previous == nullptr) return status;
  previous->ForEachBlock([&](const BlockIndex& b, const Block<Voxel>&) {
    if (!status.ok() || layer.GetBlock(b) != nullptr) return;
    sqlite3_bind_int(erase.get(), 1, layer_id);
    sqlite3_bind_int(erase.get(), 2, b.x);
    sqlite3_bind_int(erase.get(), 3, b.y);
    sqlite3_bind_int(erase.get(), 4, b.z);
    status = erase.Step("deleting a block");
    ++report->blocks_deleted;
  });
  return status;
}

Expected<std::string> ReadMeta(Database& db, const char* key) {
  Statement get(db, "SELECT value FROM meta WHERE key = ?1");
  if (!get.ok()) return DataLoss("map file " + db.path() + " has no meta table (not a clearance map?)");
  sqlite3_bind_text(get.get(), 1, key, -1, SQLITE_STATIC);
  if (sqlite3_step(get.get()) != SQLITE_ROW) return DataLoss("map file " + db.path() + " has no meta entry " + key);
  const unsigned char* text = sqlite3_column_text(get.get(), 0);
  return std::string(text ? reinterpret_cast<const char*>(text) : "");
}

Expected<double> ReadMetaNumber(Database& db, const char* key) {
  CLEARANCE_ASSIGN_OR_RETURN(std::string text, ReadMeta(db, key));
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(value)) {
    return DataLoss("map file " + db.path() + ": meta " + key + " is not a number: '" + text + "'");
  }
  return value;
}

template <typename Voxel>
Status ReadLayer(Database& db, int layer_id, Layer<Voxel>* layer) {
  Statement rows(db, "SELECT x, y, z, data FROM blocks WHERE layer = ?1");
  if (!rows.ok()) return db.Error("reading blocks");
  sqlite3_bind_int(rows.get(), 1, layer_id);
  int rc;
  while ((rc = sqlite3_step(rows.get())) == SQLITE_ROW) {
    const BlockIndex b{sqlite3_column_int(rows.get(), 0), sqlite3_column_int(rows.get(), 1),
                       sqlite3_column_int(rows.get(), 2)};
    const void* data = sqlite3_column_blob(rows.get(), 3);
    const int bytes = sqlite3_column_bytes(rows.get(), 3);
    const std::string where = "map file " + db.path() + ": layer " + std::to_string(layer_id) + " block (" +
                              std::to_string(b.x) + ", " + std::to_string(b.y) + ", " + std::to_string(b.z) + ")";
    // Blocks live within the map's range (MaxCoordinateM), where every index is far from wrapping.
    const int64_t limit =
        static_cast<int64_t>(std::floor(MaxCoordinateM(layer->voxel_size_m()) / layer->block_size_m()));
    for (int64_t c : {sqlite3_column_int64(rows.get(), 0), sqlite3_column_int64(rows.get(), 1),
                      sqlite3_column_int64(rows.get(), 2)}) {
      if (c < -limit || c > limit) {
        return DataLoss(where + ": block index " + std::to_string(c) + " is outside the map's range ±" +
                        std::to_string(limit) + " blocks");
      }
    }
    if (bytes != static_cast<int>(sizeof(Voxel) * kVoxelsPerBlock) || data == nullptr) {
      return DataLoss(where + " has " + std::to_string(bytes) + " bytes, expected " +
                      std::to_string(sizeof(Voxel) * kVoxelsPerBlock));
    }
    std::shared_ptr<Block<Voxel>> block = layer->NewBlock();
    std::memcpy(block->voxels.data(), data, sizeof(block->voxels));
    if (!ValidVoxels<Voxel>(block->voxels.data())) return DataLoss(where + " holds non-finite or out-of-range voxels");
    if (layer->GetBlock(b) != nullptr) return DataLoss(where + " appears twice");
    layer->InsertBlock(b, std::move(block));
  }
  if (rc != SQLITE_DONE) return db.Error("reading blocks");
  return Status::Ok();
}

}  // namespace

Expected<MapSaveReport> MapWriter::Save(const std::string& path, std::shared_ptr<const MapSnapshot> snapshot,
                                        float max_distance_m) {
  const auto t0 = std::chrono::steady_clock::now();
  if (snapshot == nullptr || snapshot->tsdf == nullptr || snapshot->esdf == nullptr) {
    return FailedPrecondition("there is no map to save yet");
  }
  Database db;
  CLEARANCE_RETURN_IF_ERROR(db.Open(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE));
  // 32 KiB pages (a new file's; an existing file keeps its own): a block's 4 KiB (TSDF) or 6 KiB
  // (ESDF) row fits in a page with others. At SQLite's default 4 KiB each row spilled into
  // overflow pages, and saving the 2 cm room (72,678 blocks) took 4.5 s instead of 0.48.
  // A rollback journal written to disk before the database changes: a crash at any point
  // leaves either the old or the new contents.
  CLEARANCE_RETURN_IF_ERROR(db.Exec("PRAGMA page_size=32768; PRAGMA journal_mode=DELETE; PRAGMA synchronous=FULL;"));
  CLEARANCE_RETURN_IF_ERROR(db.Exec("BEGIN IMMEDIATE"));
  bool committed = false;
  struct Rollback {
    Database& db;
    bool& committed;
    ~Rollback() {
      if (!committed) sqlite3_exec(db.get(), "ROLLBACK", nullptr, nullptr, nullptr);
    }
  } rollback{db, committed};
  // Blocks in a rowid table, found through a unique index on their place: the rows are kilobytes,
  // and an index-organised (WITHOUT ROWID) table keeps only about a quarter page of a row
  // in its tree, the rest in overflow pages. Files written before keep that table until a save
  // rewrites it whole.
  constexpr const char* kCreateBlocks =
      "CREATE TABLE IF NOT EXISTS blocks (layer INTEGER NOT NULL, x INTEGER NOT NULL, y INTEGER NOT NULL,"
      " z INTEGER NOT NULL, data BLOB NOT NULL, UNIQUE (layer, x, y, z));";
  CLEARANCE_RETURN_IF_ERROR(db.Exec("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);"));
  CLEARANCE_RETURN_IF_ERROR(db.Exec(kCreateBlocks));
  CLEARANCE_RETURN_IF_ERROR(db.Exec("CREATE TABLE IF NOT EXISTS obstacles (id TEXT PRIMARY KEY, data BLOB NOT NULL);"));

  // Incremental only when the file still carries the token of our last save to it.
  const MapSnapshot* previous = nullptr;
  if (last_saved_ != nullptr && path == last_path_) {
    Expected<std::string> token = ReadMeta(db, "save_token");
    if (token.has_value() && *token == last_token_) previous = last_saved_.get();
  }
  const bool same_voxel_size = previous != nullptr && previous->tsdf->voxel_size_m() == snapshot->tsdf->voxel_size_m();
  if (!same_voxel_size) {
    previous = nullptr;
    CLEARANCE_RETURN_IF_ERROR(db.Exec("DROP TABLE blocks; DELETE FROM obstacles; DELETE FROM meta;"));
    CLEARANCE_RETURN_IF_ERROR(db.Exec(kCreateBlocks));
  }

  MapSaveReport report;
  report.map_version = snapshot->version;
  {
    Statement insert(db, "INSERT OR REPLACE INTO blocks (layer, x, y, z, data) VALUES (?1, ?2, ?3, ?4, ?5)");
    Statement erase(db, "DELETE FROM blocks WHERE layer = ?1 AND x = ?2 AND y = ?3 AND z = ?4");
    if (!insert.ok() || !erase.ok()) return db.Error("preparing block statements");
    CLEARANCE_RETURN_IF_ERROR(
        WriteLayer(db, insert, erase, kTsdfLayer, *snapshot->tsdf, previous ? previous->tsdf.get() : nullptr, &report));
    CLEARANCE_RETURN_IF_ERROR(
        WriteLayer(db, insert, erase, kEsdfLayer, *snapshot->esdf, previous ? previous->esdf.get() : nullptr, &report));
  }
  {
    CLEARANCE_RETURN_IF_ERROR(db.Exec("DELETE FROM obstacles"));
    Statement insert(db, "INSERT INTO obstacles (id, data) VALUES (?1, ?2)");
    if (!insert.ok()) return db.Error("preparing obstacle statement");
    for (const auto& [id, primitive] : snapshot->obstacles->entries()) {
      const std::vector<float> data = EncodePrimitive(primitive);
      sqlite3_bind_text(insert.get(), 1, id.c_str(), static_cast<int>(id.size()), SQLITE_TRANSIENT);
      sqlite3_bind_blob(insert.get(), 2, data.data(), static_cast<int>(data.size() * sizeof(float)), SQLITE_TRANSIENT);
      CLEARANCE_RETURN_IF_ERROR(insert.Step("writing an obstacle"));
    }
  }
  const std::string token = RandomToken();
  {
    Statement put(db, "INSERT OR REPLACE INTO meta (key, value) VALUES (?1, ?2)");
    if (!put.ok()) return db.Error("preparing meta statement");
    auto set = [&](const char* key, const std::string& value) {
      sqlite3_bind_text(put.get(), 1, key, -1, SQLITE_STATIC);
      sqlite3_bind_text(put.get(), 2, value.c_str(), static_cast<int>(value.size()), SQLITE_TRANSIENT);
      return put.Step(std::string("writing meta ") + key);
    };
    char voxel[64];
    std::snprintf(voxel, sizeof(voxel), "%.9g", snapshot->tsdf->voxel_size_m());
    char distance[64];
    std::snprintf(distance, sizeof(distance), "%.9g", max_distance_m);
    CLEARANCE_RETURN_IF_ERROR(set("format_version", std::to_string(kMapFormatVersion)));
    CLEARANCE_RETURN_IF_ERROR(set("voxel_size_m", voxel));
    CLEARANCE_RETURN_IF_ERROR(set("voxels_per_side", std::to_string(kVoxelsPerSide)));
    CLEARANCE_RETURN_IF_ERROR(set("tsdf_voxel_bytes", std::to_string(sizeof(TsdfVoxel))));
    CLEARANCE_RETURN_IF_ERROR(set("esdf_voxel_bytes", std::to_string(sizeof(EsdfVoxel))));
    CLEARANCE_RETURN_IF_ERROR(set("esdf_max_distance_m", distance));
    CLEARANCE_RETURN_IF_ERROR(set("map_version", std::to_string(snapshot->version)));
    CLEARANCE_RETURN_IF_ERROR(set("save_token", token));
  }
  CLEARANCE_RETURN_IF_ERROR(db.Exec("COMMIT"));
  committed = true;
  last_path_ = path;
  last_token_ = token;
  // The next save compares layers only: the snapshot's read copy and obstacles are not kept.
  auto kept = std::make_shared<MapSnapshot>();
  kept->version = snapshot->version;
  kept->tsdf = snapshot->tsdf;
  kept->esdf = snapshot->esdf;
  last_saved_ = std::move(kept);
  report.save_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

Expected<LoadedMap> LoadMapFile(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return NotFound("no map file at " + path);
  Database db;
  // Read-write (never created): a hot journal left by a crash mid-save is rolled back on open.
  CLEARANCE_RETURN_IF_ERROR(db.Open(path, SQLITE_OPEN_READWRITE));
  // Reads inside one transaction see one committed state.
  CLEARANCE_RETURN_IF_ERROR(db.Exec("BEGIN"));
  CLEARANCE_ASSIGN_OR_RETURN(const double format, ReadMetaNumber(db, "format_version"));
  if (format != kMapFormatVersion) {
    return FailedPrecondition("map file " + path + " has format version " + std::to_string(static_cast<int>(format)) +
                              "; this build reads version " + std::to_string(kMapFormatVersion));
  }
  CLEARANCE_ASSIGN_OR_RETURN(const double side, ReadMetaNumber(db, "voxels_per_side"));
  CLEARANCE_ASSIGN_OR_RETURN(const double tsdf_bytes, ReadMetaNumber(db, "tsdf_voxel_bytes"));
  CLEARANCE_ASSIGN_OR_RETURN(const double esdf_bytes, ReadMetaNumber(db, "esdf_voxel_bytes"));
  if (side != kVoxelsPerSide || tsdf_bytes != sizeof(TsdfVoxel) || esdf_bytes != sizeof(EsdfVoxel)) {
    return FailedPrecondition("map file " + path + " has blocks of " + std::to_string(static_cast<int>(side)) +
                              " voxels per side and voxels of " + std::to_string(static_cast<int>(tsdf_bytes)) + "/" +
                              std::to_string(static_cast<int>(esdf_bytes)) + " bytes; this build uses " +
                              std::to_string(kVoxelsPerSide) + " and " + std::to_string(sizeof(TsdfVoxel)) + "/" +
                              std::to_string(sizeof(EsdfVoxel)));
  }
  CLEARANCE_ASSIGN_OR_RETURN(const double voxel, ReadMetaNumber(db, "voxel_size_m"));
  // Checked as the float32 the layers use: 1e-50 is 0 there and 1e300 infinite.
  const float voxel_f = static_cast<float>(voxel);
  if (!(voxel_f >= kMinVoxelSizeM && voxel_f <= kMaxVoxelSizeM)) {
    return DataLoss("map file " + path + ": voxel_size_m must be in [" + std::to_string(kMinVoxelSizeM) + ", " +
                    std::to_string(kMaxVoxelSizeM) + "] m, got " + std::to_string(voxel));
  }
  CLEARANCE_ASSIGN_OR_RETURN(const double max_distance, ReadMetaNumber(db, "esdf_max_distance_m"));
  if (!(std::isfinite(static_cast<float>(max_distance)) && max_distance > 0.0)) {
    return DataLoss("map file " + path + ": esdf_max_distance_m must be finite and > 0, got " +
                    std::to_string(max_distance));
  }
  CLEARANCE_ASSIGN_OR_RETURN(const double version, ReadMetaNumber(db, "map_version"));
  if (!(version >= 0.0 && version < 9e15)) {
    return DataLoss("map file " + path + ": map_version must be a count, got " + std::to_string(version));
  }

  LoadedMap map;
  map.map_version = static_cast<uint64_t>(version);
  map.max_distance_m = static_cast<float>(max_distance);
  map.tsdf = std::make_unique<TsdfLayer>(static_cast<float>(voxel));
  map.esdf = std::make_unique<EsdfLayer>(static_cast<float>(voxel));
  CLEARANCE_RETURN_IF_ERROR(ReadLayer(db, kTsdfLayer, map.tsdf.get()));
  CLEARANCE_RETURN_IF_ERROR(ReadLayer(db, kEsdfLayer, map.esdf.get()));
  Statement rows(db, "SELECT id, data FROM obstacles");
  if (!rows.ok()) return db.Error("reading obstacles");
  int rc;
  while ((rc = sqlite3_step(rows.get())) == SQLITE_ROW) {
    const unsigned char* id = sqlite3_column_text(rows.get(), 0);
    const void* data = sqlite3_column_blob(rows.get(), 1);
    const int bytes = sqlite3_column_bytes(rows.get(), 1);
    const std::string name = id ? reinterpret_cast<const char*>(id) : "";
    std::vector<float> values(static_cast<size_t>(bytes) / sizeof(float));
    if (data != nullptr && bytes % sizeof(float) == 0) std::memcpy(values.data(), data, static_cast<size_t>(bytes));
    CLEARANCE_ASSIGN_OR_RETURN(Primitive primitive,
                               DecodePrimitive(values.data(), bytes % sizeof(float) == 0 ? values.size() : 0,
                                               "map file " + path + ": obstacle '" + name + "'"));
    CLEARANCE_RETURN_IF_ERROR(map.obstacles.Set(name, primitive));
  }
  if (rc != SQLITE_DONE) return db.Error("reading obstacles");
  return map;
}

}  // namespace clearance::io
