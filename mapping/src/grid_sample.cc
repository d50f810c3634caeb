#include "clearance/mapping/grid_sample.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

namespace clearance {

namespace {

// Samples `count` cells whose centres point_of(c) gives, in batches of 65,536 (the deadline is
// looked at before each, naming `what`): distance as float32 into distances_f32 and 1 (observed)
// or 0 into observed, cell c at offset c.
template <typename PointOf>
Status SampleCells(const DistanceField& field, Interpolation interpolation, int64_t count, PointOf point_of,
                   const Deadline& deadline, const char* what, char* distances_f32, char* observed) {
  constexpr int64_t kBatch = 65536;
  std::vector<Vec3f> points;
  std::vector<DistanceSample> samples;
  points.reserve(static_cast<size_t>(std::min(count, kBatch)));
  for (int64_t c0 = 0; c0 < count; c0 += kBatch) {
    CLEARANCE_RETURN_IF_ERROR(deadline.Check(what));
    const int64_t c1 = std::min(count, c0 + kBatch);
    points.clear();
    for (int64_t c = c0; c < c1; ++c) points.push_back(point_of(c));
    samples.resize(points.size());
    field.SampleBatch(points, interpolation, samples);
    for (size_t i = 0; i < samples.size(); ++i) {
      const size_t out = static_cast<size_t>(c0) + i;
      std::memcpy(distances_f32 + out * sizeof(float), &samples[i].distance_m, sizeof(float));
      observed[out] = samples[i].state == Observation::kObserved ? 1 : 0;
    }
  }
  return Status::Ok();
}

}  // namespace

Expected<VoxelGrid> GridInBox(const Region& box, float voxel_size_m, int64_t max_cells, const std::string& limit_name) {
  const float v = voxel_size_m;
  // The voxels whose centres lie in [min, max]: from the first centre at or above min.
  const GlobalVoxelIndex lo = GlobalVoxelFromPoint((box.min_m.array() - 0.5f * v).matrix(), 1.0f / v);
  const GlobalVoxelIndex hi = GlobalVoxelFromPoint((box.max_m.array() - 0.5f * v).matrix(), 1.0f / v);
  VoxelGrid grid;
  grid.voxel_size_m = v;
  grid.first = {lo.x + 1, lo.y + 1, lo.z + 1};
  // Indices are within ±2^20 (the box is within the map's range), so the counts are exact in
  // int64; the product is compared in double before anything is sized by it.
  grid.nx = std::max<int64_t>(0, int64_t{hi.x} - grid.first.x + 1);
  grid.ny = std::max<int64_t>(0, int64_t{hi.y} - grid.first.y + 1);
  grid.nz = std::max<int64_t>(0, int64_t{hi.z} - grid.first.z + 1);
  const double cells = static_cast<double>(grid.nx) * static_cast<double>(grid.ny) * static_cast<double>(grid.nz);
  if (cells == 0.0) return InvalidArgument("box contains no voxel centre");
  if (cells > static_cast<double>(max_cells)) {
    return ResourceExhausted("box holds " + std::to_string(grid.nx) + "x" + std::to_string(grid.ny) + "x" +
                             std::to_string(grid.nz) + " voxels, more than " + limit_name + " = " +
                             std::to_string(max_cells));
  }
  return grid;
}

Status SampleGrid(const DistanceField& field, const VoxelGrid& grid, int64_t z_begin, int64_t z_end,
                  const Deadline& deadline, char* distances_f32, char* observed) {
  const int64_t plane = grid.nx * grid.ny, begin = z_begin * plane;
  return SampleCells(
      field, Interpolation::kNearest, (z_end - z_begin) * plane,
      [&](int64_t c) {
        const int64_t g = begin + c, x = g % grid.nx, y = (g / grid.nx) % grid.ny, z = g / plane;
        return VoxelCenter({grid.first.x + static_cast<int32_t>(x), grid.first.y + static_cast<int32_t>(y),
                            grid.first.z + static_cast<int32_t>(z)},
                           grid.voxel_size_m);
      },
      deadline, "sampling the grid", distances_f32, observed);
}

Expected<SliceGrid> SliceInBounds(const Vec3f& lo_m, const Vec3f& hi_m, float z_m, float resolution_m,
                                  int64_t max_cells, const std::string& limit_name) {
  if (!(resolution_m > 0.0f)) return InvalidArgument("the slice's resolution must be > 0");
  const float res = resolution_m;
  const double wd = std::max(1.0, std::floor((static_cast<double>(hi_m.x()) - lo_m.x()) / res));
  const double hd = std::max(1.0, std::floor((static_cast<double>(hi_m.y()) - lo_m.y()) / res));
  if (wd * hd > static_cast<double>(max_cells)) {
    char size[64];
    std::snprintf(size, sizeof size, "%gx%g", wd, hd);
    return ResourceExhausted("slice of " + std::string(size) + " samples is more than " + limit_name + " = " +
                             std::to_string(max_cells));
  }
  SliceGrid slice;
  slice.width = static_cast<int64_t>(wd);
  slice.height = static_cast<int64_t>(hd);
  slice.resolution_m = res;
  slice.origin_m = Vec3f(lo_m.x() + 0.5f * res, lo_m.y() + 0.5f * res, z_m);
  return slice;
}

Status SampleSlice(const DistanceField& field, const SliceGrid& slice, Interpolation interpolation,
                   const Deadline& deadline, char* distances_f32, char* observed) {
  const float res = slice.resolution_m;
  return SampleCells(
      field, interpolation, slice.width * slice.height,
      [&](int64_t c) {
        const int64_t x = c % slice.width, y = c / slice.width;
        return Vec3f(slice.origin_m.x() + x * res, slice.origin_m.y() + y * res, slice.origin_m.z());
      },
      deadline, "sampling the slice", distances_f32, observed);
}

bool LayerBounds(const TsdfLayer& layer, Vec3f* lo_m, Vec3f* hi_m) {
  if (layer.num_blocks() == 0) return false;
  Eigen::Vector3i lo = Eigen::Vector3i::Constant(INT32_MAX), hi = Eigen::Vector3i::Constant(INT32_MIN);
  layer.ForEachBlock([&](const BlockIndex& b, const TsdfBlock&) {
    lo = lo.cwiseMin(Eigen::Vector3i(b.x, b.y, b.z));
    hi = hi.cwiseMax(Eigen::Vector3i(b.x, b.y, b.z));
  });
  const float s = layer.block_size_m();
  *lo_m = lo.cast<float>() * s;
  *hi_m = (hi.cast<float>() + Vec3f::Ones()) * s;
  return true;
}

}  // namespace clearance
