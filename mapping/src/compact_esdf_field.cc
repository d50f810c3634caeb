#include "clearance/mapping/compact_esdf_field.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#endif

#include "internal/trilinear.h"

namespace clearance {

namespace {
constexpr size_t kMaxDenseFactor = 16;              // dense index at most this many slots per brick
constexpr size_t kMaxDenseSlots = size_t{1} << 24;  // and never more than 64 MiB of indices

// Bit k set where !(v[k] > t) (NaN included), for m <= 64 values.
uint64_t NotAbove(const float* v, size_t m, float t) {
  uint64_t mask = 0;
  size_t k = 0;
#if defined(__AVX2__) && defined(__FMA__)
  const __m256 threshold = _mm256_set1_ps(t);
  for (; k + 8 <= m; k += 8) {
    const int bits = _mm256_movemask_ps(_mm256_cmp_ps(_mm256_loadu_ps(v + k), threshold, _CMP_NGT_UQ));
    mask |= static_cast<uint64_t>(static_cast<uint32_t>(bits)) << k;
  }
#endif
  for (; k < m; ++k) mask |= static_cast<uint64_t>(!(v[k] > t)) << k;
  return mask;
}

// The first index of the least of v[0, m) (NaN skipped), m when none is below +inf.
size_t FirstLeast(const float* v, size_t m) {
  float least = std::numeric_limits<float>::infinity();
  size_t k = 0;
#if defined(__AVX2__) && defined(__FMA__)
  if (m >= 8) {
    __m256 acc = _mm256_set1_ps(least);
    for (; k + 8 <= m; k += 8) acc = _mm256_min_ps(_mm256_loadu_ps(v + k), acc);  // NaN lanes keep acc
    __m128 h = _mm_min_ps(_mm256_castps256_ps128(acc), _mm256_extractf128_ps(acc, 1));
    h = _mm_min_ps(h, _mm_movehl_ps(h, h));
    h = _mm_min_ss(h, _mm_movehdup_ps(h));
    least = _mm_cvtss_f32(h);
  }
#endif
  for (; k < m; ++k) least = v[k] < least ? v[k] : least;
  if (!(least < std::numeric_limits<float>::infinity())) return m;
  size_t i = 0;
  while (v[i] != least) ++i;
  return i;
}
}  // namespace

CompactEsdfField::CompactEsdfField(const EsdfLayer& layer, float max_distance_m)
    : CompactEsdfField(layer, max_distance_m, nullptr) {}

std::shared_ptr<const CompactEsdfField> CompactEsdfField::Build(const EsdfLayer& layer, float max_distance_m,
                                                                const Deadline& stop, size_t* bricks_built) {
  std::shared_ptr<const CompactEsdfField> copy(new CompactEsdfField(layer, max_distance_m, &stop));
  if (bricks_built != nullptr) *bricks_built = copy->bricks_built_;
  return copy->stopped_ ? nullptr : copy;
}

CompactEsdfField::CompactEsdfField(const EsdfLayer& layer, float max_distance_m, const Deadline* stop)
    : max_distance_m_(max_distance_m), voxel_m_(layer.voxel_size_m()), inv_voxel_(layer.inv_voxel_size()) {
  num_bricks_ = layer.num_blocks();
  if (num_bricks_ == 0) return;
  values_.resize(num_bricks_ * kBrickSize);  // not zeroed: every value is written below
  bounds_.resize(num_bricks_ * kRegionsPerBrick);
  BlockIndex lo{INT32_MAX, INT32_MAX, INT32_MAX}, hi{INT32_MIN, INT32_MIN, INT32_MIN};
  std::vector<BlockIndex> order;
  order.reserve(num_bricks_);
  layer.ForEachBlock([&](const BlockIndex& b, const EsdfBlock&) {
    lo = {std::min(lo.x, b.x), std::min(lo.y, b.y), std::min(lo.z, b.z)};
    hi = {std::max(hi.x, b.x), std::max(hi.y, b.y), std::max(hi.z, b.z)};
    order.push_back(b);
  });
  // Bricks in z, y, x order of their blocks, so that neighbouring blocks sit near in memory.
  std::sort(order.begin(), order.end(), [](const BlockIndex& a, const BlockIndex& b) {
    return a.z != b.z ? a.z < b.z : a.y != b.y ? a.y < b.y : a.x < b.x;
  });
  const float unknown = std::numeric_limits<float>::quiet_NaN();
  constexpr size_t kBricksPerStopCheck = 64;  // about a tenth of a millisecond of work
  for (size_t n = 0; n < order.size(); ++n) {
    if (stop != nullptr && n % kBricksPerStopCheck == 0 && stop->Expired()) {
      stopped_ = true;
      bricks_built_ = n;
      return;
    }
    const BlockIndex& b = order[n];
    // The block and its 7 +x/+y/+z neighbours: corner (dx, dy, dz) of the brick's 2×2×2 block set.
    const EsdfBlock* blocks[8];
    for (int c = 0; c < 8; ++c) blocks[c] = layer.GetBlock({b.x + (c & 1), b.y + ((c >> 1) & 1), b.z + ((c >> 2) & 1)});
    float* brick = values_.data() + n * kBrickSize;
    for (int z = 0; z < kSide; ++z) {
      for (int y = 0; y < kSide; ++y) {
        for (int x = 0; x < kSide; ++x) {
          const int c = (x == kVoxelsPerSide) | ((y == kVoxelsPerSide) << 1) | ((z == kVoxelsPerSide) << 2);
          float value = unknown;
          if (blocks[c] != nullptr) {
            const EsdfVoxel& v =
                blocks[c]->at({x & (kVoxelsPerSide - 1), y & (kVoxelsPerSide - 1), z & (kVoxelsPerSide - 1)});
            if (v.observed()) value = v.distance_m;
          }
          brick[x + kSide * (y + kSide * z)] = value;
        }
      }
    }
    // Region (rx, ry, rz) holds the cells whose first corner is in [k·r, k·r + k) per axis: its
    // reads touch values [k·r, k·r + k] per axis. Any unobserved value makes the bound NaN.
    constexpr int k = kRegionCells;
    float* bound = bounds_.data() + n * kRegionsPerBrick;
    for (int rz = 0; rz < kRegionsPerSide; ++rz) {
      for (int ry = 0; ry < kRegionsPerSide; ++ry) {
        for (int rx = 0; rx < kRegionsPerSide; ++rx) {
          float least = std::numeric_limits<float>::infinity();
          bool unobserved = false;
          for (int z = k * rz; z <= k * rz + k; ++z) {
            for (int y = k * ry; y <= k * ry + k; ++y) {
              for (int x = k * rx; x <= k * rx + k; ++x) {
                const float value = brick[x + kSide * (y + kSide * z)];
                least = std::min(least, value);
                unobserved |= std::isnan(value);
              }
            }
          }
          bound[rx + kRegionsPerSide * (ry + kRegionsPerSide * rz)] = unobserved ? unknown : least;
        }
      }
    }
  }
  const size_t slots = size_t(hi.x - lo.x + 1) * size_t(hi.y - lo.y + 1) * size_t(hi.z - lo.z + 1);
  if (slots <= kMaxDenseFactor * num_bricks_ && slots <= kMaxDenseSlots) {
    dense_origin_ = lo;
    dense_dims_[0] = static_cast<uint32_t>(hi.x - lo.x + 1);
    dense_dims_[1] = static_cast<uint32_t>(hi.y - lo.y + 1);
    dense_dims_[2] = static_cast<uint32_t>(hi.z - lo.z + 1);
    dense_.assign(slots, -1);
    for (size_t n = 0; n < order.size(); ++n) {
      const BlockIndex& b = order[n];
      dense_[size_t(b.x - lo.x) + dense_dims_[0] * (size_t(b.y - lo.y) + dense_dims_[1] * size_t(b.z - lo.z))] =
          static_cast<int32_t>(n);
    }
    // The region grid: kRegionsPerBrick floats per slot, 256 bytes next to a brick's 2.9 KB, and
    // at most kMaxDenseFactor slots per brick (the `checks` work cell: 3.7, 6.9 MiB of grid for
    // 20 MiB of bricks).
    constexpr int r = kRegionsPerSide;
    region_origin_ = {lo.x * r, lo.y * r, lo.z * r};
    for (int a = 0; a < 3; ++a) region_dims_[a] = dense_dims_[a] * r;
    region_grid_.assign(slots * kRegionsPerBrick, unknown);
    for (size_t n = 0; n < order.size(); ++n) {
      const BlockIndex& b = order[n];
      for (int rz = 0; rz < r; ++rz) {
        for (int ry = 0; ry < r; ++ry) {
          for (int rx = 0; rx < r; ++rx) {
            const size_t x = size_t(b.x - lo.x) * r + rx, y = size_t(b.y - lo.y) * r + ry,
                         z = size_t(b.z - lo.z) * r + rz;
            region_grid_[x + region_dims_[0] * (y + region_dims_[1] * z)] =
                bounds_[n * kRegionsPerBrick + rx + r * (ry + r * rz)];
          }
        }
      }
    }
    // Eight lanes' corners are gathered with 32-bit value indices (GatherCorners).
    gather_ready_ = values_.size() + kBrickSize < size_t{INT32_MAX};
    // CellBound reads the grid from here on: the per-brick copy would be dead weight.
    bounds_.clear();
    bounds_.shrink_to_fit();
  } else {
    sparse_.reserve(order.size());
    for (size_t n = 0; n < order.size(); ++n) sparse_.emplace(order[n], static_cast<int32_t>(n));
  }
  bricks_built_ = num_bricks_;
}

size_t CompactEsdfField::bytes() const {
  return (values_.size() + bounds_.size() + region_grid_.size()) * sizeof(float) + dense_.size() * sizeof(int32_t) +
         sparse_.size() * (sizeof(BlockIndex) + sizeof(int32_t));
}

inline GlobalVoxelIndex CompactEsdfField::CellOf(const Vec3f& p_W, Vec3f* u) const {
  *u = internal::CellFrame(p_W, inv_voxel_);
  return {static_cast<int32_t>(std::floor(u->x())), static_cast<int32_t>(std::floor(u->y())),
          static_cast<int32_t>(std::floor(u->z()))};
}

void CompactEsdfField::LowerBounds(const Vec4f* spheres, size_t m, float* lower) const {
  size_t k = 0;
#if defined(__AVX2__) && defined(__FMA__)
  if (!region_grid_.empty()) {
    // CellBound(CellOf(p)) in eight lanes: the same fma and floor, the region grid gathered.
    const __m256 inv = _mm256_set1_ps(inv_voxel_), half = _mm256_set1_ps(0.5f);
    const __m256 nan = _mm256_set1_ps(std::numeric_limits<float>::quiet_NaN());
    const __m256i ox = _mm256_set1_epi32(region_origin_.x), oy = _mm256_set1_epi32(region_origin_.y),
                  oz = _mm256_set1_epi32(region_origin_.z);
    const __m256i nx = _mm256_set1_epi32(static_cast<int32_t>(region_dims_[0])),
                  ny = _mm256_set1_epi32(static_cast<int32_t>(region_dims_[1])),
                  nz = _mm256_set1_epi32(static_cast<int32_t>(region_dims_[2]));
    const __m256i minus_one = _mm256_set1_epi32(-1);
    // The transpose below leaves spheres in lane order 0 2 4 6 1 3 5 7; this puts them back.
    const __m256i unshuffle = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
    const float* grid = region_grid_.data();
    auto region = [&](__m256 c, __m256i origin, __m256i n, __m256i* inside) {
      const __m256i g = _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_fmsub_ps(c, inv, half)));
      const __m256i r = _mm256_sub_epi32(_mm256_srai_epi32(g, kRegionShift), origin);
      *inside = _mm256_and_si256(*inside, _mm256_and_si256(_mm256_cmpgt_epi32(r, minus_one), _mm256_cmpgt_epi32(n, r)));
      return r;
    };
    for (; k + 8 <= m; k += 8) {
      const float* s = spheres[k].data();  // 8 spheres of (x, y, z, r): two per 256-bit load
      const __m256 a = _mm256_loadu_ps(s), b = _mm256_loadu_ps(s + 8), c = _mm256_loadu_ps(s + 16),
                   d = _mm256_loadu_ps(s + 24);
      const __m256 ab_lo = _mm256_unpacklo_ps(a, b), ab_hi = _mm256_unpackhi_ps(a, b);
      const __m256 cd_lo = _mm256_unpacklo_ps(c, d), cd_hi = _mm256_unpackhi_ps(c, d);
      const __m256 x = _mm256_shuffle_ps(ab_lo, cd_lo, 0x44), y = _mm256_shuffle_ps(ab_lo, cd_lo, 0xEE);
      const __m256 z = _mm256_shuffle_ps(ab_hi, cd_hi, 0x44), radius = _mm256_shuffle_ps(ab_hi, cd_hi, 0xEE);
      __m256i inside = minus_one;
      const __m256i rx = region(x, ox, nx, &inside), ry = region(y, oy, ny, &inside), rz = region(z, oz, nz, &inside);
      const __m256i index =
          _mm256_add_epi32(rx, _mm256_mullo_epi32(nx, _mm256_add_epi32(ry, _mm256_mullo_epi32(ny, rz))));
      const __m256 bound = _mm256_mask_i32gather_ps(nan, grid, index, _mm256_castsi256_ps(inside), 4);
      _mm256_storeu_ps(lower + k, _mm256_permutevar8x32_ps(_mm256_sub_ps(bound, radius), unshuffle));
    }
  }
#endif
  for (; k < m; ++k) {
    Vec3f u;
    lower[k] = CellBound(CellOf(spheres[k].head<3>(), &u)) - spheres[k].w();
  }
}

int32_t CompactEsdfField::BrickNumber(const BlockIndex& b) const {
  if (!dense_.empty()) {
    const uint32_t x = static_cast<uint32_t>(b.x - dense_origin_.x), y = static_cast<uint32_t>(b.y - dense_origin_.y),
                   z = static_cast<uint32_t>(b.z - dense_origin_.z);
    if (x >= dense_dims_[0] || y >= dense_dims_[1] || z >= dense_dims_[2]) return -1;
    return dense_[x + size_t(dense_dims_[0]) * (y + size_t(dense_dims_[1]) * z)];
  }
  const auto it = sparse_.find(b);
  return it == sparse_.end() ? -1 : it->second;
}

FieldCapabilities CompactEsdfField::capabilities() const {
  FieldCapabilities c;
  c.exact_euclidean = true;
  c.has_gradient = true;
  c.max_distance_m = max_distance_m_;
  c.resolution_m = voxel_m_;
  c.unknown_distance_bounds_all = num_bricks_ == 0;
  return c;
}

DistanceSample CompactEsdfField::NearestDistance(const Vec3f& p_W) const {
  DistanceSample s;
  const GlobalVoxelIndex g = GlobalVoxelFromPoint(p_W, inv_voxel_);
  const float* brick = Brick(BlockFromGlobalVoxel(g));
  if (brick == nullptr) return s;
  const VoxelIndex v = VoxelFromGlobalVoxel(g);
  const float d = brick[v.x + kSide * (v.y + kSide * v.z)];
  if (std::isnan(d)) return s;
  s.distance_m = d;
  s.state = Observation::kObserved;
  return s;
}

template <bool kGradient>
DistanceSample CompactEsdfField::TrilinearIn(const float* brick, const VoxelIndex& v0, const Vec3f& u,
                                             const GlobalVoxelIndex& g0) const {
  DistanceSample s;
  const float* c = brick + v0.x + kSide * (v0.y + kSide * v0.z);
  constexpr int kY = kSide, kZ = kSide * kSide;
  const float d[8] = {c[0], c[1], c[kY], c[kY + 1], c[kZ], c[kZ + 1], c[kZ + kY], c[kZ + kY + 1]};
  const Vec3f t(u.x() - static_cast<float>(g0.x), u.y() - static_cast<float>(g0.y), u.z() - static_cast<float>(g0.z));
  const DistanceSample blended = internal::TrilinearBlend<kGradient>(d, t, inv_voxel_);
  // Some corner is unobserved (NaN survives every weight, 0 included).
  return std::isnan(blended.distance_m) ? s : blended;
}

template <bool kGradient>
DistanceSample CompactEsdfField::Trilinear(const Vec3f& p_W) const {
  // The blend of EsdfField::TrilinearImpl (internal/trilinear.h), so that the answers are the same.
  Vec3f u;
  const GlobalVoxelIndex g0 = CellOf(p_W, &u);
  const float* brick = Brick(BlockFromGlobalVoxel(g0));
  if (brick == nullptr) return DistanceSample{};
  return TrilinearIn<kGradient>(brick, VoxelFromGlobalVoxel(g0), u, g0);
}

DistanceSample CompactEsdfField::Sample(const Vec3f& p_W, Interpolation interpolation) const {
  if (interpolation == Interpolation::kTrilinear) return Trilinear<true>(p_W);
  DistanceSample s = NearestDistance(p_W);
  if (s.state != Observation::kObserved) return s;
  // As EsdfField: the gradient of a nearest read is that of the trilinear field, when defined.
  const DistanceSample t = Trilinear<true>(p_W);
  if (t.state == Observation::kObserved) s.gradient_W = t.gradient_W;
  return s;
}

#if defined(__AVX2__) && defined(__FMA__)
void CompactEsdfField::GatherCorners(internal::EightCells* c, size_t m) const {
  // The dense index and the eight corners gathered in eight lanes: the brick number of each cell's
  // block (-1 outside the index's box or where there is no brick), then value
  // brick · kBrickSize + the corner's offset in the brick, NaN for lanes without a brick.
  const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), minus_one = _mm256_set1_epi32(-1);
  __m256i valid = _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(m)), lanes);
  __m256i slot = _mm256_setzero_si256(), offset = _mm256_setzero_si256();
  const int32_t origin[3] = {dense_origin_.x, dense_origin_.y, dense_origin_.z};
  for (int a = 2; a >= 0; --a) {
    const __m256i g = _mm256_load_si256(reinterpret_cast<const __m256i*>(c->g[a]));
    const __m256i dims = _mm256_set1_epi32(static_cast<int32_t>(dense_dims_[a]));
    const __m256i b = _mm256_sub_epi32(_mm256_srai_epi32(g, kVoxelsPerSideLog2), _mm256_set1_epi32(origin[a]));
    valid = _mm256_and_si256(valid, _mm256_and_si256(_mm256_cmpgt_epi32(b, minus_one), _mm256_cmpgt_epi32(dims, b)));
    slot = _mm256_add_epi32(b, _mm256_mullo_epi32(dims, slot));  // x + X · (y + Y · z)
    offset = _mm256_add_epi32(_mm256_and_si256(g, _mm256_set1_epi32(kVoxelsPerSide - 1)),
                              _mm256_mullo_epi32(_mm256_set1_epi32(kSide), offset));
  }
  const __m256i brick =
      _mm256_mask_i32gather_epi32(minus_one, dense_.data(), slot, valid, static_cast<int>(sizeof(int32_t)));
  valid = _mm256_and_si256(valid, _mm256_cmpgt_epi32(brick, minus_one));
  const __m256i first = _mm256_add_epi32(_mm256_mullo_epi32(brick, _mm256_set1_epi32(kBrickSize)), offset);
  const __m256 nan = _mm256_set1_ps(std::numeric_limits<float>::quiet_NaN());
  for (int i = 0; i < 8; ++i) {
    const __m256 d = _mm256_mask_i32gather_ps(nan, values_.data() + internal::kCornerOffsets<kSide>[i], first,
                                              _mm256_castsi256_ps(valid), static_cast<int>(sizeof(float)));
    _mm256_store_ps(c->d[i], d);
  }
  _mm256_store_si256(reinterpret_cast<__m256i*>(c->known), valid);
}
#endif

template <bool kGradient>
void CompactEsdfField::TrilinearReads(Span<const Vec3f> points_W, Span<DistanceSample> out) const {
  // Eight at a time (internal/trilinear.h): the lanes' bricks first (independent loads that
  // overlap), then each brick's eight values, NaN where unobserved.
  constexpr int kLanes = internal::EightCells::kLanes;
  internal::TrilinearReads<kGradient>(
      points_W, inv_voxel_, /*nan_unknown=*/true,
      [this](internal::EightCells* c, size_t m) {
        // Stands in for a missing brick without a branch per lane: all NaN, so unknown.
        alignas(64) static const std::array<float, kBrickSize> kNothingObserved = [] {
          std::array<float, kBrickSize> a;
          a.fill(std::numeric_limits<float>::quiet_NaN());
          return a;
        }();
#if defined(__AVX2__) && defined(__FMA__)
        if (gather_ready_) return GatherCorners(c, m);
#endif
        const float* bricks[kLanes];
        for (size_t k = 0; k < m; ++k) {
          const float* b = Brick(BlockFromGlobalVoxel({c->g[0][k], c->g[1][k], c->g[2][k]}));
          bricks[k] = b != nullptr ? b : kNothingObserved.data();
        }
        for (size_t k = 0; k < m; ++k) {
          const VoxelIndex v0 = VoxelFromGlobalVoxel({c->g[0][k], c->g[1][k], c->g[2][k]});
          const float* first = bricks[k] + v0.x + kSide * (v0.y + kSide * v0.z);
          for (int i = 0; i < 8; ++i) c->d[i][k] = first[internal::kCornerOffsets<kSide>[i]];
          c->known[k] = -1;
        }
      },
      out);
}

void CompactEsdfField::SampleBatch(Span<const Vec3f> points_W, Interpolation interpolation,
                                   Span<DistanceSample> out) const {
  if (interpolation == Interpolation::kTrilinear) return TrilinearReads<true>(points_W, out);
  const size_t n = std::min(points_W.size(), out.size());
  for (size_t i = 0; i < n; ++i) out[i] = Sample(points_W[i], interpolation);
}

void CompactEsdfField::SampleDistances(Span<const Vec3f> points_W, Interpolation interpolation,
                                       Span<DistanceSample> out) const {
  if (interpolation == Interpolation::kTrilinear) return TrilinearReads<false>(points_W, out);
  const size_t n = std::min(points_W.size(), out.size());
  for (size_t i = 0; i < n; ++i) out[i] = NearestDistance(points_W[i]);
}

DistanceSample CompactEsdfField::Exact(int32_t brick, const Vec3f& p_W, const Vec3f& u, const GlobalVoxelIndex& g0,
                                       Interpolation interpolation) const {
  if (interpolation == Interpolation::kNearest) return NearestDistance(p_W);
  // Without a brick the cell has no corners; a nearest read may still find its voxel in the next block.
  if (brick < 0) return DistanceSample{};
  return TrilinearIn<false>(values_.data() + size_t(brick) * kBrickSize, VoxelFromGlobalVoxel(g0), u, g0);
}

void CompactEsdfField::SampleDistancesAbove(Span<const Vec3f> points_W, Span<const float> thresholds,
                                            Interpolation interpolation, Span<DistanceSample> out) const {
  const size_t n = std::min({points_W.size(), thresholds.size(), out.size()});
  for (size_t i = 0; i < n; ++i) {
    // The cell of the trilinear read; a nearest read is one of its corners, so in the same region.
    Vec3f u;
    const GlobalVoxelIndex g0 = CellOf(points_W[i], &u);
    const float bound = CellBound(g0);
    if (bound > thresholds[i] + kBoundSlack) {  // false for a NaN bound (no brick, something unobserved)
      out[i].distance_m = bound;
      out[i].state = Observation::kObserved;
      continue;
    }
    out[i] = Exact(BrickNumber(BlockFromGlobalVoxel(g0)), points_W[i], u, g0, interpolation);
  }
}

int CompactEsdfField::FirstNotClear(Span<const Vec4f> spheres, float margin_m, UnknownPolicy unknown,
                                    Interpolation interpolation) const {
  // SampleDistancesAbove with thresholds margin + r, fused: no point, threshold or sample arrays;
  // the bounds of a few spheres at a time (the first blocked one ends the scan).
  constexpr size_t kChunk = 16;
  float lower[kChunk];
  for (size_t begin = 0; begin < spheres.size(); begin += kChunk) {
    const size_t m = std::min(kChunk, spheres.size() - begin);
    LowerBounds(spheres.data() + begin, m, lower);
    // The spheres whose bound does not keep them clear (NaN: no bound), in order.
    for (uint64_t unsure = NotAbove(lower, m, margin_m + kBoundSlack); unsure != 0; unsure &= unsure - 1) {
      const size_t k = static_cast<size_t>(__builtin_ctzll(unsure));
      const Vec4f& sphere = spheres[begin + k];
      const Vec3f p = sphere.head<3>();
      Vec3f u;
      const GlobalVoxelIndex g0 = CellOf(p, &u);
      const DistanceSample d = Exact(BrickNumber(BlockFromGlobalVoxel(g0)), p, u, g0, interpolation);
      if (!SphereClear(d, sphere.w(), margin_m, unknown)) return static_cast<int>(begin + k);
    }
  }
  return -1;
}

SphereSetClearance CompactEsdfField::LeastClearance(Span<const Vec4f> spheres, float margin_m, UnknownPolicy unknown,
                                                    Interpolation interpolation) const {
  // Region bounds first: a sphere whose bound keeps its clearance above the least one read so far
  // can neither hold the least nor be blocked where the least is not, so it needs no exact read.
  // The sphere with the lowest bound is read first (it most often holds the least).
  SphereSetClearance r;
  constexpr size_t kChunk = 64;
  float lower[kChunk];  // region bound − r, NaN where no region bounds the sphere
  for (size_t begin = 0; begin < spheres.size(); begin += kChunk) {
    const size_t m = std::min(kChunk, spheres.size() - begin);
    LowerBounds(spheres.data() + begin, m, lower);
    const size_t lowest = FirstLeast(lower, m);
    auto read = [&](size_t k) {
      const Vec4f& sphere = spheres[begin + k];
      const Vec3f p = sphere.head<3>();
      Vec3f u;
      const GlobalVoxelIndex g0 = CellOf(p, &u);
      const DistanceSample d = Exact(BrickNumber(BlockFromGlobalVoxel(g0)), p, u, g0, interpolation);
      // CheckSpheres' clearance and rule for `free`; the first sphere wins a tie, as in a scan.
      const float clearance = d.distance_m - sphere.w();
      const bool free = SphereClear(d, sphere.w(), margin_m, unknown);
      r.all_clear &= free;
      r.unobserved_clear |= free && d.state != Observation::kObserved;
      const int i = static_cast<int>(begin + k);
      if (clearance < r.least_m || (clearance == r.least_m && r.least >= 0 && i < r.least)) {
        r.least_m = clearance;
        r.least = i;
      }
    };
    if (lowest < m) read(lowest);
    // A bound above the least (by the blend's rounding) keeps this clearance above it; false for
    // NaN. The least only falls as spheres are read: the mask is a superset, each bit rechecked.
    uint64_t unsure = NotAbove(lower, m, r.least_m + kBoundSlack);
    if (lowest < m) unsure &= ~(uint64_t{1} << lowest);
    for (; unsure != 0; unsure &= unsure - 1) {
      const size_t k = static_cast<size_t>(__builtin_ctzll(unsure));
      if (!(lower[k] > r.least_m + kBoundSlack)) read(k);
    }
  }
  return r;
}

}  // namespace clearance
