#include "clearance/mapping/compact_esdf_field.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#endif

#include "internal/trilinear.h"

namespace clearance {

namespace {
constexpr size_t kMaxDenseFactor = 16;              // dense index at most this many slots per brick
constexpr size_t kMaxDenseSlots = size_t{1} << 24;  // and never more than 128 MiB of pointers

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

CompactEsdfField::CompactEsdfField(float max_distance_m, const EsdfLayer& layer)
    : max_distance_m_(max_distance_m), voxel_m_(layer.voxel_size_m()), inv_voxel_(layer.inv_voxel_size()) {}

CompactEsdfField::CompactEsdfField(const EsdfLayer& layer, float max_distance_m)
    : CompactEsdfField(max_distance_m, layer) {
  pool_ = BlockPool<Brick>::Create();
  bricks_.reserve(layer.num_blocks());
  layer.ForEachBlock([&](const BlockIndex& b, const EsdfBlock&) {
    std::shared_ptr<Brick> brick = pool_->Allocate();
    BuildBrick(layer, b, brick.get());
    bricks_.emplace(b, std::move(brick));
  });
  BuildIndex();
}

std::shared_ptr<const CompactEsdfField> CompactEsdfField::Update(std::shared_ptr<const EsdfLayer> layer,
                                                                 float max_distance_m, const CompactEsdfField* previous,
                                                                 size_t* bricks_built) {
  std::shared_ptr<CompactEsdfField> copy(new CompactEsdfField(max_distance_m, *layer));
  const EsdfLayer* before =
      previous != nullptr && previous->source_ != nullptr && previous->source_->voxel_size_m() == layer->voxel_size_m()
          ? previous->source_.get()
          : nullptr;
  // A brick holds its block and the first layer of its +x/+y/+z neighbours: a changed (or new, or
  // removed) block changes the bricks of itself and of its −x/−y/−z neighbours. Unchanged blocks
  // are the same objects in both layers (the writer copies a block a snapshot shares before
  // changing it, and the earlier layer is such a snapshot).
  BlockSet stale;
  if (before != nullptr) {
    auto changed = [&stale](const BlockIndex& b) {
      for (int n = 0; n < 8; ++n) stale.insert({b.x - (n & 1), b.y - ((n >> 1) & 1), b.z - ((n >> 2) & 1)});
    };
    layer->ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
      if (before->GetBlock(b) != &block) changed(b);
    });
    before->ForEachBlock([&](const BlockIndex& b, const EsdfBlock&) {
      if (layer->GetBlock(b) == nullptr) changed(b);
    });
  }
  // Bricks come from one pool per map, so that a version's new bricks reuse the memory of those
  // the versions before it dropped (no page faults, no general-purpose malloc per brick).
  copy->pool_ = before != nullptr ? previous->pool_ : BlockPool<Brick>::Create();
  size_t built = 0;
  copy->bricks_.reserve(layer->num_blocks());
  layer->ForEachBlock([&](const BlockIndex& b, const EsdfBlock&) {
    if (before != nullptr && !stale.contains(b)) {
      const auto it = previous->bricks_.find(b);
      if (it != previous->bricks_.end()) {
        copy->bricks_.emplace(b, it->second);
        return;
      }
    }
    std::shared_ptr<Brick> brick = copy->pool_->Allocate();
    BuildBrick(*layer, b, brick.get());
    copy->bricks_.emplace(b, std::move(brick));
    ++built;
  });
  copy->BuildIndex();
  copy->source_ = std::move(layer);
  if (bricks_built != nullptr) *bricks_built = built;
  return copy;
}

void CompactEsdfField::BuildBrick(const EsdfLayer& layer, const BlockIndex& b, Brick* brick) {
  constexpr float kUnknown = std::numeric_limits<float>::quiet_NaN();
  constexpr int kLast = kVoxelsPerSide - 1;
  // The block and its 7 +x/+y/+z neighbours: corner (dx, dy, dz) of the brick's 2×2×2 block set.
  const EsdfBlock* blocks[8];
  for (int c = 0; c < 8; ++c) blocks[c] = layer.GetBlock({b.x + (c & 1), b.y + ((c >> 1) & 1), b.z + ((c >> 2) & 1)});
  auto value = [](const EsdfVoxel& v) { return v.observed() ? v.distance_m : kUnknown; };
  // Row by row: x = 0..7 from one block, x = 8 from its +x neighbour.
  for (int z = 0; z < kSide; ++z) {
    for (int y = 0; y < kSide; ++y) {
      const int c = ((y == kVoxelsPerSide) << 1) | ((z == kVoxelsPerSide) << 2);
      float* row = brick->values + kSide * (y + kSide * z);
      if (blocks[c] != nullptr) {
        const EsdfVoxel* voxels = &blocks[c]->at({0, y & kLast, z & kLast});
        for (int x = 0; x < kVoxelsPerSide; ++x) row[x] = value(voxels[x]);
      } else {
        std::fill(row, row + kVoxelsPerSide, kUnknown);
      }
      row[kVoxelsPerSide] = blocks[c | 1] != nullptr ? value(blocks[c | 1]->at({0, y & kLast, z & kLast})) : kUnknown;
    }
  }
  // Region (rx, ry, rz) holds the cells whose first corner is in [k·r, k·r + k) per axis: its
  // reads touch values [k·r, k·r + k] per axis; its bound is their least, NaN when any is NaN.
  // Separably: over x within each row, then over y, then over z (a minimum needs no order).
  constexpr int k = kRegionCells, kR = kRegionsPerSide;
  auto least = [](float a, float b) { return std::isnan(a) || std::isnan(b) ? kUnknown : std::min(a, b); };
  float along_x[kSide][kSide][kR];  // [z][y][rx]
  for (int z = 0; z < kSide; ++z) {
    for (int y = 0; y < kSide; ++y) {
      const float* row = brick->values + kSide * (y + kSide * z);
      for (int rx = 0; rx < kR; ++rx) {
        float m = row[k * rx];
        for (int x = k * rx + 1; x <= k * rx + k; ++x) m = least(m, row[x]);
        along_x[z][y][rx] = m;
      }
    }
  }
  float along_xy[kSide][kR][kR];  // [z][ry][rx]
  for (int z = 0; z < kSide; ++z) {
    for (int ry = 0; ry < kR; ++ry) {
      for (int rx = 0; rx < kR; ++rx) {
        float m = along_x[z][k * ry][rx];
        for (int y = k * ry + 1; y <= k * ry + k; ++y) m = least(m, along_x[z][y][rx]);
        along_xy[z][ry][rx] = m;
      }
    }
  }
  for (int rz = 0; rz < kR; ++rz) {
    for (int ry = 0; ry < kR; ++ry) {
      for (int rx = 0; rx < kR; ++rx) {
        float m = along_xy[k * rz][ry][rx];
        for (int z = k * rz + 1; z <= k * rz + k; ++z) m = least(m, along_xy[z][ry][rx]);
        brick->bounds[rx + kR * (ry + kR * rz)] = m;
      }
    }
  }
}

void CompactEsdfField::BuildIndex() {
  if (bricks_.empty()) return;
  BlockIndex lo{INT32_MAX, INT32_MAX, INT32_MAX}, hi{INT32_MIN, INT32_MIN, INT32_MIN};
  for (const auto& [b, brick] : bricks_) {
    lo = {std::min(lo.x, b.x), std::min(lo.y, b.y), std::min(lo.z, b.z)};
    hi = {std::max(hi.x, b.x), std::max(hi.y, b.y), std::max(hi.z, b.z)};
  }
  const size_t slots = size_t(hi.x - lo.x + 1) * size_t(hi.y - lo.y + 1) * size_t(hi.z - lo.z + 1);
  if (slots > kMaxDenseFactor * bricks_.size() || slots > kMaxDenseSlots) return;  // lookups hash
  dense_origin_ = lo;
  dense_dims_[0] = static_cast<uint32_t>(hi.x - lo.x + 1);
  dense_dims_[1] = static_cast<uint32_t>(hi.y - lo.y + 1);
  dense_dims_[2] = static_cast<uint32_t>(hi.z - lo.z + 1);
  dense_.assign(slots, nullptr);
  for (const auto& [b, brick] : bricks_) {
    dense_[size_t(b.x - lo.x) + dense_dims_[0] * (size_t(b.y - lo.y) + dense_dims_[1] * size_t(b.z - lo.z))] =
        brick.get();
  }
}

size_t CompactEsdfField::bytes() const {
  return bricks_.size() * (sizeof(Brick) + sizeof(BlockIndex) + sizeof(std::shared_ptr<const Brick>)) +
         dense_.size() * sizeof(const Brick*);
}

inline GlobalVoxelIndex CompactEsdfField::CellOf(const Vec3f& p_W, Vec3f* u) const {
  *u = internal::CellFrame(p_W, inv_voxel_);
  return {static_cast<int32_t>(std::floor(u->x())), static_cast<int32_t>(std::floor(u->y())),
          static_cast<int32_t>(std::floor(u->z()))};
}

#if defined(__AVX2__) && defined(__FMA__)
namespace {

// The dense index's slots of the blocks holding eight global voxels (x, y, z lanes), with the
// lanes inside the index's box: slot = bx + X · (by + Y · bz) relative to the box's origin.
struct Slots {
  __m256i slot;
  __m256i inside;
};
inline Slots SlotsOf(const __m256i g[3], __m256i valid, const BlockIndex& origin, const uint32_t dims[3]) {
  const __m256i minus_one = _mm256_set1_epi32(-1);
  const int32_t o[3] = {origin.x, origin.y, origin.z};
  __m256i slot = _mm256_setzero_si256();
  for (int a = 2; a >= 0; --a) {
    const __m256i n = _mm256_set1_epi32(static_cast<int32_t>(dims[a]));
    const __m256i b = _mm256_sub_epi32(_mm256_srai_epi32(g[a], kVoxelsPerSideLog2), _mm256_set1_epi32(o[a]));
    valid = _mm256_and_si256(valid, _mm256_and_si256(_mm256_cmpgt_epi32(b, minus_one), _mm256_cmpgt_epi32(n, b)));
    slot = _mm256_add_epi32(b, _mm256_mullo_epi32(n, slot));
  }
  return {slot, valid};
}

// Half h (lanes 4h to 4h + 3) of eight 32-bit lanes.
inline __m128i Half(__m256i v, int h) { return h == 0 ? _mm256_castsi256_si128(v) : _mm256_extracti128_si256(v, 1); }

// Four lanes' pointers from `table` at the 32-bit slots of half h of `slot` (0 where `inside` is not set).
inline __m256i GatherPointers(const void* const* table, __m256i slot, __m256i inside, int h) {
  return _mm256_mask_i32gather_epi64(_mm256_setzero_si256(), reinterpret_cast<const long long*>(table), Half(slot, h),
                                     _mm256_cvtepi32_epi64(Half(inside, h)), 8);
}

// Four floats at byte addresses base[k] + 4 · offset[k] (offset: four 32-bit lanes), `fallback`
// where base[k] is 0.
inline __m128 GatherAt(__m256i base, __m128i offset, __m128 fallback) {
  const __m256i address = _mm256_add_epi64(base, _mm256_slli_epi64(_mm256_cvtepi32_epi64(offset), 2));
  const __m256i has = _mm256_cmpgt_epi64(base, _mm256_setzero_si256());  // user-space addresses are positive
  const __m128i mask =
      _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(has, _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6)));
  return _mm256_mask_i64gather_ps(fallback, static_cast<const float*>(nullptr), address, _mm_castsi128_ps(mask), 1);
}

}  // namespace
#endif

void CompactEsdfField::LowerBounds(const Vec4f* spheres, size_t m, float* lower) const {
  size_t k = 0;
#if defined(__AVX2__) && defined(__FMA__)
  if (!dense_.empty()) {
    // CellBound(CellOf(p)) in eight lanes: the same fma and floor, the dense index and the bound gathered.
    const __m256 inv = _mm256_set1_ps(inv_voxel_), half = _mm256_set1_ps(0.5f);
    const __m128 nan = _mm_set1_ps(std::numeric_limits<float>::quiet_NaN());
    // The transpose below leaves spheres in lane order 0 2 4 6 1 3 5 7; this puts them back.
    const __m256i unshuffle = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
    const __m256i cell_mask = _mm256_set1_epi32(kVoxelsPerSide - 1);
    const auto* table = reinterpret_cast<const void* const*>(dense_.data());
    constexpr int kBoundsOffset = offsetof(Brick, bounds) / sizeof(float);
    for (; k + 8 <= m; k += 8) {
      const float* s = spheres[k].data();  // 8 spheres of (x, y, z, r): two per 256-bit load
      const __m256 a = _mm256_loadu_ps(s), b = _mm256_loadu_ps(s + 8), c = _mm256_loadu_ps(s + 16),
                   d = _mm256_loadu_ps(s + 24);
      const __m256 ab_lo = _mm256_unpacklo_ps(a, b), ab_hi = _mm256_unpackhi_ps(a, b);
      const __m256 cd_lo = _mm256_unpacklo_ps(c, d), cd_hi = _mm256_unpackhi_ps(c, d);
      const __m256 x = _mm256_shuffle_ps(ab_lo, cd_lo, 0x44), y = _mm256_shuffle_ps(ab_lo, cd_lo, 0xEE);
      const __m256 z = _mm256_shuffle_ps(ab_hi, cd_hi, 0x44), radius = _mm256_shuffle_ps(ab_hi, cd_hi, 0xEE);
      __m256i g[3];
      const __m256 p[3] = {x, y, z};
      __m256i region = _mm256_setzero_si256();
      for (int i = 2; i >= 0; --i) {
        g[i] = _mm256_cvttps_epi32(_mm256_floor_ps(_mm256_fmsub_ps(p[i], inv, half)));
        const __m256i r = _mm256_srai_epi32(_mm256_and_si256(g[i], cell_mask), kRegionShift);
        region = _mm256_add_epi32(r, _mm256_mullo_epi32(_mm256_set1_epi32(kRegionsPerSide), region));
      }
      const Slots slots = SlotsOf(g, _mm256_set1_epi32(-1), dense_origin_, dense_dims_);
      const __m256i offset = _mm256_add_epi32(region, _mm256_set1_epi32(kBoundsOffset));
      __m128 bound[2];
      for (int h = 0; h < 2; ++h)
        bound[h] = GatherAt(GatherPointers(table, slots.slot, slots.inside, h), Half(offset, h), nan);
      const __m256 bounds = _mm256_set_m128(bound[1], bound[0]);
      _mm256_storeu_ps(lower + k, _mm256_permutevar8x32_ps(_mm256_sub_ps(bounds, radius), unshuffle));
    }
  }
#endif
  for (; k < m; ++k) {
    Vec3f u;
    lower[k] = CellBound(CellOf(spheres[k].head<3>(), &u)) - spheres[k].w();
  }
}

FieldCapabilities CompactEsdfField::capabilities() const {
  FieldCapabilities c;
  c.exact_euclidean = true;
  c.has_gradient = true;
  c.max_distance_m = max_distance_m_;
  c.resolution_m = voxel_m_;
  c.unknown_distance_bounds_all = bricks_.empty();
  return c;
}

DistanceSample CompactEsdfField::NearestDistance(const Vec3f& p_W) const {
  DistanceSample s;
  const GlobalVoxelIndex g = GlobalVoxelFromPoint(p_W, inv_voxel_);
  const Brick* brick = BrickAt(BlockFromGlobalVoxel(g));
  if (brick == nullptr) return s;
  const VoxelIndex v = VoxelFromGlobalVoxel(g);
  const float d = brick->values[v.x + kSide * (v.y + kSide * v.z)];
  if (std::isnan(d)) return s;
  s.distance_m = d;
  s.state = Observation::kObserved;
  return s;
}

template <bool kGradient>
DistanceSample CompactEsdfField::TrilinearIn(const float* values, const VoxelIndex& v0, const Vec3f& u,
                                             const GlobalVoxelIndex& g0) const {
  DistanceSample s;
  const float* c = values + v0.x + kSide * (v0.y + kSide * v0.z);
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
  const Brick* brick = BrickAt(BlockFromGlobalVoxel(g0));
  if (brick == nullptr) return DistanceSample{};
  return TrilinearIn<kGradient>(brick->values, VoxelFromGlobalVoxel(g0), u, g0);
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
  // In eight lanes: each cell's brick from the dense index (two gathers of four pointers), then its
  // eight corners (gathers of four by address), NaN for lanes without a brick.
  const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  __m256i g[3], offset = _mm256_setzero_si256();
  for (int a = 2; a >= 0; --a) {
    g[a] = _mm256_load_si256(reinterpret_cast<const __m256i*>(c->g[a]));
    offset = _mm256_add_epi32(_mm256_and_si256(g[a], _mm256_set1_epi32(kVoxelsPerSide - 1)),
                              _mm256_mullo_epi32(_mm256_set1_epi32(kSide), offset));
  }
  const Slots slots =
      SlotsOf(g, _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(m)), lanes), dense_origin_, dense_dims_);
  const auto* table = reinterpret_cast<const void* const*>(dense_.data());
  static_assert(offsetof(Brick, values) == 0);
  const __m256i bricks[2] = {GatherPointers(table, slots.slot, slots.inside, 0),
                             GatherPointers(table, slots.slot, slots.inside, 1)};
  const __m128 nan = _mm_set1_ps(std::numeric_limits<float>::quiet_NaN());
  for (int i = 0; i < 8; ++i) {
    const __m256i corner = _mm256_add_epi32(offset, _mm256_set1_epi32(internal::kCornerOffsets<kSide>[i]));
    _mm256_store_ps(
        c->d[i], _mm256_set_m128(GatherAt(bricks[1], Half(corner, 1), nan), GatherAt(bricks[0], Half(corner, 0), nan)));
  }
  _mm256_store_si256(reinterpret_cast<__m256i*>(c->known), _mm256_set1_epi32(-1));  // NaN says unknown
}
#endif

template <bool kGradient>
void CompactEsdfField::TrilinearReads(Span<const Vec3f> points_W, Span<DistanceSample> out) const {
  // Eight at a time (internal/trilinear.h): gathered with the dense index; else the lanes' bricks
  // first (independent loads that overlap), then each brick's eight values, NaN where unobserved.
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
        if (!dense_.empty()) return GatherCorners(c, m);
#endif
        const float* bricks[kLanes];
        for (size_t k = 0; k < m; ++k) {
          const Brick* b = BrickAt(BlockFromGlobalVoxel({c->g[0][k], c->g[1][k], c->g[2][k]}));
          bricks[k] = b != nullptr ? b->values : kNothingObserved.data();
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

DistanceSample CompactEsdfField::Exact(const Brick* brick, const Vec3f& p_W, const Vec3f& u, const GlobalVoxelIndex& g0,
                                       Interpolation interpolation) const {
  if (interpolation == Interpolation::kNearest) return NearestDistance(p_W);
  // Without a brick the cell has no corners; a nearest read may still find its voxel in the next block.
  if (brick == nullptr) return DistanceSample{};
  return TrilinearIn<false>(brick->values, VoxelFromGlobalVoxel(g0), u, g0);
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
    out[i] = Exact(BrickAt(BlockFromGlobalVoxel(g0)), points_W[i], u, g0, interpolation);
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
      const DistanceSample d = Exact(BrickAt(BlockFromGlobalVoxel(g0)), p, u, g0, interpolation);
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
      const DistanceSample d = Exact(BrickAt(BlockFromGlobalVoxel(g0)), p, u, g0, interpolation);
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
