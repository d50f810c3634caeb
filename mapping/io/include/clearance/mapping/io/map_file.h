#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "clearance/mapping/known_obstacles.h"
#include "clearance/mapping/layer.h"
#include "clearance/mapping/map_snapshot.h"
#include "clearance/mapping/status.h"

namespace clearance::io {

/// A map file is an SQLite database: a `meta` table (format version, voxel size, voxels per block
/// side, voxel byte sizes, the saved map version, ESDF max distance), one `blocks` row per block
/// and layer (layer 0 TSDF, 1 ESDF; voxels as little-endian floats and integers, x fastest), and
/// one `obstacles` row per known obstacle. Every save is one transaction, so a crash during a
/// save leaves the previous contents intact.
inline constexpr int kMapFormatVersion = 1;

/// What a save wrote.
struct MapSaveReport {
  uint64_t map_version{0};   // the version saved
  size_t blocks_written{0};  // rows inserted or replaced
  size_t blocks_deleted{0};  // rows removed
  double save_ms{0.0};
};

/// A map read back from a file.
struct LoadedMap {
  uint64_t map_version{0};     // the version that was saved
  float max_distance_m{0.0f};  // the ESDF's max distance when it was saved
  std::unique_ptr<TsdfLayer> tsdf;
  std::unique_ptr<EsdfLayer> esdf;
  KnownObstacles obstacles;
};

/// Writes snapshots to map files. When the file at `path` still holds what this writer last
/// saved there, only blocks that changed since (by block identity: snapshots share unchanged
/// blocks) are written and blocks that disappeared deleted; otherwise the whole map is written.
/// Not thread-safe: one save at a time.
class MapWriter {
 public:
  Expected<MapSaveReport> Save(const std::string& path, std::shared_ptr<const MapSnapshot> snapshot,
                               float max_distance_m);

 private:
  std::string last_path_;
  std::string last_token_;  // random token the last save wrote into meta
  std::shared_ptr<const MapSnapshot> last_saved_;
};

/// Reads a map file. Errors name the file and what is wrong: NOT_FOUND (no file), DATA_LOSS
/// (not a map, corrupt rows), FAILED_PRECONDITION (unsupported format version or block size).
Expected<LoadedMap> LoadMapFile(const std::string& path);

}  // namespace clearance::io
