#pragma once

// Dense grids of voxel-centre samples of a distance field (GetEsdfGrid's payload).

#include <cstdint>
#include <string>

#include "clearance/mapping/deadline.h"
#include "clearance/mapping/distance_field.h"
#include "clearance/mapping/index.h"
#include "clearance/mapping/region.h"
#include "clearance/mapping/status.h"

namespace clearance {

/// The voxels (of a layer of voxel_size_m) whose centres lie in a box: cell (x, y, z) is the voxel
/// first + (x, y, z).
struct VoxelGrid {
  GlobalVoxelIndex first{};
  int64_t nx{0}, ny{0}, nz{0};
  float voxel_size_m{0.0f};
  int64_t cells() const { return nx * ny * nz; }
  Vec3f origin_m() const { return VoxelCenter(first, voxel_size_m); }  // centre of cell (0, 0, 0)
};

/// The grid of `box` (a box Region within the map's range). INVALID_ARGUMENT when it holds no
/// voxel centre; RESOURCE_EXHAUSTED, naming `limit_name`, beyond max_cells (the count is formed in
/// double first, so no size overflows).
Expected<VoxelGrid> GridInBox(const Region& box, float voxel_size_m, int64_t max_cells, const std::string& limit_name);

/// Cells of z-slices [z_begin, z_end) of `grid`, x fastest, then y, then z: the field's distance at
/// the voxel centre (nearest voxel) as float32 into distances_f32 (4 bytes per cell, unaligned
/// allowed) and 1 (observed) or 0 into observed. Looks at `deadline` every 65,536 cells and
/// returns its status once it passes (the outputs are then partly written).
Status SampleGrid(const DistanceField& field, const VoxelGrid& grid, int64_t z_begin, int64_t z_end,
                  const Deadline& deadline, char* distances_f32, char* observed);

/// A horizontal slice: width × height samples at one height, cell (x, y) centred at
/// origin_m + (x, y, 0) × resolution_m.
struct SliceGrid {
  Vec3f origin_m{Vec3f::Zero()};
  float resolution_m{0.0f};
  int64_t width{0}, height{0};
};

/// The slice of the x-y box [lo_m, hi_m] at height z_m in cells of resolution_m (> 0): at least
/// one cell per axis, the first centred half a cell inside lo_m. RESOURCE_EXHAUSTED, naming
/// `limit_name`, beyond max_cells (counted in double: a fine resolution over a wide box cannot
/// wrap an integer).
Expected<SliceGrid> SliceInBounds(const Vec3f& lo_m, const Vec3f& hi_m, float z_m, float resolution_m,
                                  int64_t max_cells, const std::string& limit_name);

/// The field over the slice with `interpolation`, x fastest: float32 distances (4 bytes per cell,
/// unaligned allowed) and observed flags (1 or 0). Looks at `deadline` every 65,536 cells.
Status SampleSlice(const DistanceField& field, const SliceGrid& slice, Interpolation interpolation,
                   const Deadline& deadline, char* distances_f32, char* observed);

/// The box of a TSDF layer's blocks: the lower corner of its lowest block to the upper corner of
/// its highest. False (and nothing written) when it has none.
bool LayerBounds(const TsdfLayer& layer, Vec3f* lo_m, Vec3f* hi_m);

}  // namespace clearance
