#include "clearance/mapping/compact_esdf_field.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "internal/trilinear.h"

namespace clearance {

namespace {
constexpr size_t kMaxDenseFactor = 16;              // dense index at most this many slots per brick
constexpr size_t kMaxDenseSlots = size_t{1} << 24;  // and never more than 64 MiB of indices
}  // namespace

CompactEsdfField::CompactEsdfField(const EsdfLayer& layer, float max_distance_m)
    : max_distance_m_(max_distance_m), voxel_m_(layer.voxel_size_m()), inv_voxel_(layer.inv_voxel_size()) {
  num_bricks_ = layer.num_blocks();
  if (num_bricks_ == 0) return;
  values_.resize(num_bricks_ * kBrickSize);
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
  for (size_t n = 0; n < order.size(); ++n) {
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
            const EsdfVoxel& v = blocks[c]->at({x & (kVoxelsPerSide - 1), y & (kVoxelsPerSide - 1), z & (kVoxelsPerSide - 1)});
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
  } else {
    sparse_.reserve(order.size());
    for (size_t n = 0; n < order.size(); ++n) sparse_.emplace(order[n], static_cast<int32_t>(n));
  }
}

size_t CompactEsdfField::bytes() const {
  return (values_.size() + bounds_.size()) * sizeof(float) + dense_.size() * sizeof(int32_t) +
         sparse_.size() * (sizeof(BlockIndex) + sizeof(int32_t));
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

void CompactEsdfField::SampleBatch(Span<const Vec3f> points_W, Interpolation interpolation,
                                   Span<DistanceSample> out) const {
  const size_t n = std::min(points_W.size(), out.size());
  for (size_t i = 0; i < n; ++i) out[i] = Sample(points_W[i], interpolation);
}

void CompactEsdfField::SampleDistances(Span<const Vec3f> points_W, Interpolation interpolation,
                                       Span<DistanceSample> out) const {
  const size_t n = std::min(points_W.size(), out.size());
  if (interpolation == Interpolation::kNearest) {
    for (size_t i = 0; i < n; ++i) out[i] = NearestDistance(points_W[i]);
  } else {
    for (size_t i = 0; i < n; ++i) out[i] = Trilinear<false>(points_W[i]);
  }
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
    const int32_t brick = BrickNumber(BlockFromGlobalVoxel(g0));
    if (brick >= 0) {
      const float bound = RegionBound(brick, VoxelFromGlobalVoxel(g0));
      if (bound > thresholds[i] + kBoundSlack) {  // false for a NaN bound (something unobserved)
        out[i].distance_m = bound;
        out[i].state = Observation::kObserved;
        continue;
      }
    }
    out[i] = Exact(brick, points_W[i], u, g0, interpolation);
  }
}

int CompactEsdfField::FirstNotClear(Span<const Vec4f> spheres, float margin_m, bool unknown_is_free,
                                    Interpolation interpolation) const {
  // SampleDistancesAbove with thresholds margin + r, fused: no point, threshold or sample arrays.
  for (size_t i = 0; i < spheres.size(); ++i) {
    const Vec4f& sphere = spheres[i];
    const Vec3f p = sphere.head<3>();
    Vec3f u;
    const GlobalVoxelIndex g0 = CellOf(p, &u);
    const int32_t brick = BrickNumber(BlockFromGlobalVoxel(g0));
    if (brick >= 0 && RegionBound(brick, VoxelFromGlobalVoxel(g0)) > margin_m + sphere.w() + kBoundSlack) continue;
    if (!SphereClear(Exact(brick, p, u, g0, interpolation), sphere.w(), margin_m, unknown_is_free)) {
      return static_cast<int>(i);
    }
  }
  return -1;
}

SphereSetClearance CompactEsdfField::LeastClearance(Span<const Vec4f> spheres, float margin_m, bool unknown_is_free,
                                                    Interpolation interpolation) const {
  // Region bounds first: a sphere whose bound keeps its clearance above the least one read so far
  // can neither hold the least nor be blocked where the least is not, so it needs no exact read.
  // The sphere with the lowest bound is read first (it most often holds the least).
  SphereSetClearance r;
  constexpr size_t kChunk = 128;
  float lower[kChunk];  // region bound − r, NaN where no region bounds the sphere
  for (size_t begin = 0; begin < spheres.size(); begin += kChunk) {
    const size_t m = std::min(kChunk, spheres.size() - begin);
    size_t lowest = m;
    float lowest_m = std::numeric_limits<float>::infinity();
    for (size_t k = 0; k < m; ++k) {
      const Vec4f& sphere = spheres[begin + k];
      Vec3f u;
      const GlobalVoxelIndex g0 = CellOf(sphere.head<3>(), &u);
      const int32_t brick = BrickNumber(BlockFromGlobalVoxel(g0));
      lower[k] = (brick >= 0 ? RegionBound(brick, VoxelFromGlobalVoxel(g0)) : std::numeric_limits<float>::quiet_NaN()) -
                 sphere.w();
      if (lower[k] < lowest_m) {
        lowest_m = lower[k];
        lowest = k;
      }
    }
    auto read = [&](size_t k) {
      const Vec4f& sphere = spheres[begin + k];
      const Vec3f p = sphere.head<3>();
      Vec3f u;
      const GlobalVoxelIndex g0 = CellOf(p, &u);
      const DistanceSample d = Exact(BrickNumber(BlockFromGlobalVoxel(g0)), p, u, g0, interpolation);
      // CheckSpheres' clearance and rule for `free`; the first sphere wins a tie, as in a scan.
      const float clearance = d.distance_m - sphere.w();
      const bool free = SphereClear(d, sphere.w(), margin_m, unknown_is_free);
      r.all_clear &= free;
      r.unobserved_clear |= free && d.state != Observation::kObserved;
      const int i = static_cast<int>(begin + k);
      if (clearance < r.least_m || (clearance == r.least_m && r.least >= 0 && i < r.least)) {
        r.least_m = clearance;
        r.least = i;
      }
    };
    if (lowest < m) read(lowest);
    for (size_t k = 0; k < m; ++k) {
      // A bound above the least (by the blend's rounding) keeps this clearance above it; false for NaN.
      if (k != lowest && !(lower[k] > r.least_m + kBoundSlack)) read(k);
    }
  }
  return r;
}

}  // namespace clearance
