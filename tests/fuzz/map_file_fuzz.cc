// Map files (SQLite): a loaded map must be one the daemon can use, or a named error.
#include <cmath>
#include <cstdlib>

#include "clearance/mapping/io/map_file.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto map = clearance::io::LoadMapFile(clearance::fuzz::WriteScratch(data, size, ".db"));
  if (!map.has_value()) return 0;
  // What the loader promises: usable voxel sizes and block indices inside the map's range.
  const float v = map->tsdf->voxel_size_m();
  if (!(v >= clearance::kMinVoxelSizeM && v <= clearance::kMaxVoxelSizeM)) std::abort();
  const float range = clearance::MaxCoordinateM(v);
  map->tsdf->ForEachBlock([&](const clearance::BlockIndex& b, const clearance::TsdfBlock&) {
    const clearance::Vec3f o = clearance::BlockOrigin(b, map->tsdf->block_size_m());
    if (!clearance::WithinMapRange(o, v) || !(std::abs(o.x()) <= range)) std::abort();
  });
  return 0;
}
