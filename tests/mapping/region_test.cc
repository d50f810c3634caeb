#include "clearance/mapping/region.h"

#include <cstring>
#include <memory>
#include <vector>

#include <gtest/gtest.h>

#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/grid_sample.h"

namespace clearance {
namespace {

constexpr float kVoxel = 0.1f;
constexpr float kTruncation = 0.3f;

// A layer whose every voxel in [-1, 1]³ is observed with distance −0.1 (inside something).
TsdfLayer ObservedCube() {
  TsdfLayer layer(kVoxel);
  for (int bz = -2; bz < 2; ++bz)
    for (int by = -2; by < 2; ++by)
      for (int bx = -2; bx < 2; ++bx) {
        TsdfBlock* b = layer.AllocateBlock({bx, by, bz});
        for (TsdfVoxel& v : b->voxels) v = {-0.1f, 5.0f};
      }
  return layer;
}

TEST(ClearRegion, SphereToUnknownForgetsExactlyTheVoxelsInside) {
  TsdfLayer layer = ObservedCube();
  const Region sphere = Region::Sphere({0.05f, 0.05f, 0.05f}, 0.35f);
  auto report = ClearTsdfRegion(sphere, ClearTo::kUnknown, kTruncation, 1.0f, 1 << 20, &layer);
  ASSERT_TRUE(report.has_value()) << report.error().ToString();
  size_t inside = 0;
  layer.ForEachBlock([&](const BlockIndex& b, const TsdfBlock& block) {
    for (int i = 0; i < kVoxelsPerBlock; ++i) {
      const Vec3f c = VoxelCenter(GlobalVoxelFromBlockAndVoxel(b, VoxelFromLinear(i)), kVoxel);
      const bool in = (c - sphere.center_m).norm() <= sphere.radius_m;
      inside += in;
      EXPECT_EQ(block.voxels[i].weight, in ? 0.0f : 5.0f) << c.transpose();
    }
  });
  EXPECT_EQ(report->voxels_changed, inside);
  EXPECT_GT(inside, 100u);
  EXPECT_TRUE(report->removed_blocks.empty());
  EXPECT_EQ(report->touched_blocks.size(), 8u);  // the sphere spans the 8 blocks around the origin
}

TEST(ClearRegion, BoxToFreeAllocatesAndMarksFreeSpaceAndEmptiedBlocksAreRemoved) {
  TsdfLayer layer(kVoxel);
  auto report = ClearTsdfRegion(Region::Box({2.0f, 2.0f, 2.0f}, {2.4f, 2.4f, 2.4f}), ClearTo::kFree, kTruncation, 1.0f,
                                1 << 20, &layer);
  ASSERT_TRUE(report.has_value());
  EXPECT_EQ(report->voxels_changed, 4u * 4u * 4u);
  const TsdfVoxel* v = layer.GetVoxel(GlobalVoxelFromPoint({2.25f, 2.25f, 2.25f}, 1.0f / kVoxel));
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->distance_m, kTruncation);
  EXPECT_EQ(v->weight, 1.0f);

  // Clearing all of it to unknown leaves no observed voxel: the blocks go.
  auto back = ClearTsdfRegion(Region::Box({1.0f, 1.0f, 1.0f}, {3.0f, 3.0f, 3.0f}), ClearTo::kUnknown, kTruncation, 1.0f,
                              1 << 20, &layer);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(layer.num_blocks(), 0u);
  EXPECT_FALSE(back->removed_blocks.empty());
}

TEST(ClearRegion, BadRegionsAndOversizedRegionsChangeNothing) {
  TsdfLayer layer = ObservedCube();
  auto inverted =
      ClearTsdfRegion(Region::Box({1, 0, 0}, {0, 1, 1}), ClearTo::kUnknown, kTruncation, 1.0f, 1 << 20, &layer);
  ASSERT_FALSE(inverted.has_value());
  EXPECT_NE(inverted.error().message().find("box.min_m"), std::string::npos);
  auto nan = ClearTsdfRegion(Region::Sphere({0, 0, NAN}, 1.0f), ClearTo::kUnknown, kTruncation, 1.0f, 1 << 20, &layer);
  ASSERT_FALSE(nan.has_value());
  EXPECT_NE(nan.error().message().find("sphere.center_m"), std::string::npos);
  auto huge = ClearTsdfRegion(Region::Box({-100, -100, -100}, {100, 100, 100}), ClearTo::kFree, kTruncation, 1.0f,
                              1 << 20, &layer);
  ASSERT_FALSE(huge.has_value());
  EXPECT_EQ(huge.error().code(), StatusCode::kResourceExhausted);
  size_t observed = 0;
  layer.ForEachBlock([&](const BlockIndex&, const TsdfBlock& b) {
    for (const TsdfVoxel& v : b.voxels) observed += v.weight == 5.0f && v.distance_m == -0.1f;
  });
  EXPECT_EQ(observed, 64u * kVoxelsPerBlock);
}

// A grid is the field at the centres of the voxels inside the box, x fastest, in any split into
// z-slices; a box of too many voxels is refused before anything is sized; the deadline stops it.
TEST(GridSample, CellsAreTheFieldAtTheVoxelCentresInTheBox) {
  auto layer = std::make_shared<EsdfLayer>(kVoxel);
  for (int bz = -2; bz < 2; ++bz)
    for (int by = -2; by < 2; ++by)
      for (int bx = -2; bx < 2; ++bx) {
        EsdfBlock* b = layer->AllocateBlock({bx, by, bz});
        for (int i = 0; i < kVoxelsPerBlock; ++i) {
          const GlobalVoxelIndex g = GlobalVoxelFromBlockAndVoxel({bx, by, bz}, VoxelFromLinear(i));
          b->voxels[i].distance_m = 0.001f * static_cast<float>(g.x + 40 * g.y + 1600 * g.z);  // one value per voxel
          b->voxels[i].flags = (g.x + g.y) % 3 == 0 ? 0 : esdf_flags::kObserved;
        }
      }
  const EsdfField field(layer, 2.0f);
  // Centres at 0.05 + 0.1 k: the box [-0.32, 0.47] x [0.04, 0.26] x [-1.0, -0.81] holds x in
  // -0.25..0.45 (8), y 0.05..0.25 (3), z -0.95..-0.85 (2).
  const Region box = Region::Box({-0.32f, 0.04f, -1.0f}, {0.47f, 0.26f, -0.81f});
  Expected<VoxelGrid> grid = GridInBox(box, kVoxel, 1000, "the limit");
  ASSERT_TRUE(grid.has_value()) << grid.error().ToString();
  EXPECT_EQ(grid->nx, 8);
  EXPECT_EQ(grid->ny, 3);
  EXPECT_EQ(grid->nz, 2);
  EXPECT_TRUE(grid->origin_m().isApprox(Vec3f(-0.25f, 0.05f, -0.95f), 1e-5f));
  const size_t n = static_cast<size_t>(grid->cells());
  std::vector<char> d(4 * n), o(n);
  ASSERT_TRUE(SampleGrid(field, *grid, 0, 1, Deadline::Never(), d.data(), o.data()).ok());  // two calls, one slice each
  ASSERT_TRUE(SampleGrid(field, *grid, 1, 2, Deadline::Never(), d.data() + 4 * n / 2, o.data() + n / 2).ok());
  size_t observed = 0;
  for (int64_t z = 0; z < grid->nz; ++z)
    for (int64_t y = 0; y < grid->ny; ++y)
      for (int64_t x = 0; x < grid->nx; ++x) {
        const size_t c = static_cast<size_t>(x + grid->nx * (y + grid->ny * z));
        const GlobalVoxelIndex g{grid->first.x + int(x), grid->first.y + int(y), grid->first.z + int(z)};
        ASSERT_TRUE(box.Contains(VoxelCenter(g, kVoxel)));
        const DistanceSample truth = field.Sample(VoxelCenter(g, kVoxel), Interpolation::kNearest);
        float got;
        std::memcpy(&got, d.data() + 4 * c, 4);
        EXPECT_EQ(got, truth.distance_m) << "cell " << c;
        EXPECT_EQ(o[c], truth.state == Observation::kObserved ? 1 : 0) << "cell " << c;
        observed += o[c];
      }
  EXPECT_GT(observed, 0u);
  EXPECT_LT(observed, n);

  Expected<VoxelGrid> big =
      GridInBox(Region::Box(Vec3f::Constant(-1e4f), Vec3f::Constant(1e4f)), kVoxel, int64_t{1} << 40, "the limit");
  ASSERT_FALSE(big.has_value());
  EXPECT_EQ(big.error().code(), StatusCode::kResourceExhausted);
  EXPECT_NE(big.error().message().find("the limit"), std::string::npos) << big.error().message();
  EXPECT_FALSE(GridInBox(Region::Box({0.01f, 0.01f, 0.01f}, {0.02f, 0.02f, 0.02f}), kVoxel, 1000, "x").has_value());
  const Status stopped = SampleGrid(field, *grid, 0, 2, Deadline::In(0.0), d.data(), o.data());
  EXPECT_EQ(stopped.code(), StatusCode::kDeadlineExceeded) << stopped.ToString();
}

// A slice is the field at its cell centres at one height, x fastest; its extent by default is the
// box of the layer's blocks.
TEST(GridSample, SlicesAreTheFieldAtTheirCellCentres) {
  auto layer = std::make_shared<EsdfLayer>(kVoxel);
  for (int by = -1; by < 1; ++by)
    for (int bx = -1; bx < 2; ++bx) {
      EsdfBlock* b = layer->AllocateBlock({bx, by, 0});
      for (int i = 0; i < kVoxelsPerBlock; ++i) {
        const GlobalVoxelIndex g = GlobalVoxelFromBlockAndVoxel({bx, by, 0}, VoxelFromLinear(i));
        b->voxels[i].distance_m = 0.001f * static_cast<float>(g.x + 40 * g.y + 1600 * g.z);
        b->voxels[i].flags = esdf_flags::kObserved;
      }
    }
  const EsdfField field(layer, 2.0f);
  TsdfLayer tsdf(kVoxel);
  Vec3f lo, hi;
  EXPECT_FALSE(LayerBounds(tsdf, &lo, &hi));
  for (const BlockIndex& b : layer->BlockIndices()) tsdf.AllocateBlock(b);
  ASSERT_TRUE(LayerBounds(tsdf, &lo, &hi));
  EXPECT_TRUE(lo.isApprox(Vec3f(-0.8f, -0.8f, 0.0f)));
  EXPECT_TRUE(hi.isApprox(Vec3f(1.6f, 0.8f, 0.8f)));
  Expected<SliceGrid> slice = SliceInBounds(lo, hi, 0.25f, 0.2f, 1000, "the limit");
  ASSERT_TRUE(slice.has_value()) << slice.error().ToString();
  EXPECT_EQ(slice->width, 12);
  EXPECT_EQ(slice->height, 8);
  const size_t n = static_cast<size_t>(slice->width * slice->height);
  std::vector<char> d(4 * n), o(n);
  ASSERT_TRUE(SampleSlice(field, *slice, Interpolation::kNearest, Deadline::Never(), d.data(), o.data()).ok());
  for (int64_t y = 0; y < slice->height; ++y)
    for (int64_t x = 0; x < slice->width; ++x) {
      const size_t c = static_cast<size_t>(x + slice->width * y);
      const Vec3f p(-0.7f + 0.2f * x, -0.7f + 0.2f * y, 0.25f);
      float got;
      std::memcpy(&got, d.data() + 4 * c, 4);
      EXPECT_EQ(got, field.Sample(p, Interpolation::kNearest).distance_m) << "cell " << c;
      EXPECT_EQ(o[c], 1) << "cell " << c;
    }
  Expected<SliceGrid> wide =
      SliceInBounds(Vec3f::Constant(-1e4f), Vec3f::Constant(1e4f), 0.0f, 1e-4f, 1000, "the limit");
  ASSERT_FALSE(wide.has_value());
  EXPECT_EQ(wide.error().code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(SampleSlice(field, *slice, Interpolation::kNearest, Deadline::In(0.0), d.data(), o.data()).code(),
            StatusCode::kDeadlineExceeded);
}

}  // namespace
}  // namespace clearance
