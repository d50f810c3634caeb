#include "clearance/mapping/esdf_field.h"

#include <algorithm>
#include <bit>
#include <cmath>

#include "internal/trilinear.h"

namespace clearance {

namespace {
constexpr size_t kMaxDenseFactor = 16;              // dense index at most this many slots per block
constexpr size_t kMaxDenseSlots = size_t{1} << 24;  // and never more than 128 MiB of pointers
}  // namespace

EsdfField::EsdfField(std::shared_ptr<const EsdfLayer> layer, float max_distance_m)
    : layer_(std::move(layer)),
      max_distance_m_(max_distance_m),
      voxel_m_(layer_->voxel_size_m()),
      inv_voxel_(layer_->inv_voxel_size()) {
  if (layer_->num_blocks() == 0) return;
  BlockIndex lo{INT32_MAX, INT32_MAX, INT32_MAX}, hi{INT32_MIN, INT32_MIN, INT32_MIN};
  layer_->ForEachBlock([&](const BlockIndex& b, const EsdfBlock&) {
    lo = {std::min(lo.x, b.x), std::min(lo.y, b.y), std::min(lo.z, b.z)};
    hi = {std::max(hi.x, b.x), std::max(hi.y, b.y), std::max(hi.z, b.z)};
  });
  const size_t slots = size_t(hi.x - lo.x + 1) * size_t(hi.y - lo.y + 1) * size_t(hi.z - lo.z + 1);
  if (slots > kMaxDenseFactor * layer_->num_blocks() || slots > kMaxDenseSlots) return;
  dense_origin_ = lo;
  dense_dims_[0] = hi.x - lo.x + 1;
  dense_dims_[1] = hi.y - lo.y + 1;
  dense_dims_[2] = hi.z - lo.z + 1;
  dense_.assign(slots, nullptr);
  layer_->ForEachBlock([&](const BlockIndex& b, const EsdfBlock& block) {
    dense_[size_t(b.x - lo.x) +
           size_t(dense_dims_[0]) * (size_t(b.y - lo.y) + size_t(dense_dims_[1]) * size_t(b.z - lo.z))] = &block;
  });
}

const EsdfBlock* EsdfField::Block(const BlockIndex& b) const {
  if (dense_.empty()) return layer_->GetBlock(b);
  const uint32_t x = static_cast<uint32_t>(b.x - dense_origin_.x), y = static_cast<uint32_t>(b.y - dense_origin_.y),
                 z = static_cast<uint32_t>(b.z - dense_origin_.z);
  if (x >= static_cast<uint32_t>(dense_dims_[0]) || y >= static_cast<uint32_t>(dense_dims_[1]) ||
      z >= static_cast<uint32_t>(dense_dims_[2])) {
    return nullptr;
  }
  return dense_[x + size_t(dense_dims_[0]) * (y + size_t(dense_dims_[1]) * z)];
}

const EsdfVoxel* EsdfField::Voxel(const GlobalVoxelIndex& g) const {
  const EsdfBlock* b = Block(BlockFromGlobalVoxel(g));
  return b == nullptr ? nullptr : &b->at(VoxelFromGlobalVoxel(g));
}

FieldCapabilities EsdfField::capabilities() const {
  FieldCapabilities c;
  c.exact_euclidean = true;
  c.has_gradient = true;
  c.max_distance_m = max_distance_m_;
  c.resolution_m = voxel_m_;
  c.unknown_distance_bounds_all = layer_->num_blocks() == 0;
  return c;
}

DistanceSample EsdfField::Sample(const Vec3f& p_W, Interpolation interpolation) const {
  return interpolation == Interpolation::kNearest ? Nearest(p_W) : Trilinear(p_W);
}

void EsdfField::SampleBatch(Span<const Vec3f> points_W, Interpolation interpolation, Span<DistanceSample> out) const {
  const size_t n = std::min(points_W.size(), out.size());
  if (interpolation == Interpolation::kNearest) {
    for (size_t i = 0; i < n; ++i) out[i] = Nearest(points_W[i]);
  } else {
    TrilinearReads<true>(points_W, out);
  }
}

void EsdfField::SampleDistances(Span<const Vec3f> points_W, Interpolation interpolation,
                                Span<DistanceSample> out) const {
  const size_t n = std::min(points_W.size(), out.size());
  if (interpolation == Interpolation::kNearest) {
    for (size_t i = 0; i < n; ++i) out[i] = NearestDistance(points_W[i]);
  } else {
    TrilinearReads<false>(points_W, out);
  }
}

inline bool EsdfField::CornersInBlock(const EsdfBlock& block, const VoxelIndex& v0, float* d, size_t stride) {
  // All 8 corners in one block: the flags of all eight tested at once.
  const EsdfVoxel* first = &block.at(v0);
  uint8_t flags = 0xff;
  for (int c = 0; c < 8; ++c) {
    const EsdfVoxel& v = first[internal::kCornerOffsets<kVoxelsPerSide>[c]];
    flags &= v.flags;
    d[c * stride] = v.distance_m;
  }
  return (flags & esdf_flags::kObserved) != 0;
}

bool EsdfField::Corners(const GlobalVoxelIndex& g0, float* d, size_t stride) const {
  const VoxelIndex v0 = VoxelFromGlobalVoxel(g0);
  const BlockIndex b0 = BlockFromGlobalVoxel(g0);
  constexpr int kLast = kVoxelsPerSide - 1;
  // Which axes the cell crosses a block face on; the corners then lie in up to 8 blocks, and only
  // those are looked up (most crossing cells cross one face: 2 lookups, not one per corner).
  const int crosses = (v0.x == kLast) | ((v0.y == kLast) << 1) | ((v0.z == kLast) << 2);
  const EsdfBlock* blocks[8] = {};
  for (int n = 0; n < 8; ++n) {
    if ((n & ~crosses) != 0) continue;  // no corner lies in that neighbour
    blocks[n] = Block({b0.x + (n & 1), b0.y + ((n >> 1) & 1), b0.z + ((n >> 2) & 1)});
    if (blocks[n] == nullptr) return false;
  }
  for (int c = 0; c < 8; ++c) {
    const int x = v0.x + (c & 1), y = v0.y + ((c >> 1) & 1), z = v0.z + ((c >> 2) & 1);
    const int n = (x >> kVoxelsPerSideLog2) | ((y >> kVoxelsPerSideLog2) << 1) | ((z >> kVoxelsPerSideLog2) << 2);
    const EsdfVoxel& v = blocks[n]->at({x & kLast, y & kLast, z & kLast});
    if (!v.observed()) return false;
    d[c * stride] = v.distance_m;
  }
  return true;
}

template <bool kGradient>
void EsdfField::TrilinearReads(Span<const Vec3f> points_W, Span<DistanceSample> out) const {
  constexpr int kLanes = internal::EightCells::kLanes;
  if (layer_->num_blocks() == 0) {  // nothing observed (known obstacles alone): no block to look up
    std::fill_n(out.data(), std::min(points_W.size(), out.size()), DistanceSample{});
    return;
  }
  internal::TrilinearReads<kGradient>(
      points_W, inv_voxel_, /*nan_unknown=*/false,
      [this](internal::EightCells* c, size_t m) {
        // The eight lanes' blocks first (independent loads that overlap), then their corners.
        const EsdfBlock* blocks[kLanes];
        for (size_t k = 0; k < m; ++k) blocks[k] = Block(BlockFromGlobalVoxel({c->g[0][k], c->g[1][k], c->g[2][k]}));
        for (size_t k = 0; k < m; ++k) {
          const GlobalVoxelIndex g0{c->g[0][k], c->g[1][k], c->g[2][k]};
          const VoxelIndex v0 = VoxelFromGlobalVoxel(g0);
          bool known;
          if (v0.x < kVoxelsPerSide - 1 && v0.y < kVoxelsPerSide - 1 && v0.z < kVoxelsPerSide - 1) {
            known = blocks[k] != nullptr && CornersInBlock(*blocks[k], v0, &c->d[0][k], kLanes);
          } else {
            known = Corners(g0, &c->d[0][k], kLanes);
          }
          c->known[k] = known ? -1 : 0;
        }
      },
      out);
}

DistanceSample EsdfField::NearestDistance(const Vec3f& p_W) const {
  DistanceSample s;
  const EsdfVoxel* v = Voxel(GlobalVoxelFromPoint(p_W, inv_voxel_));
  if (v == nullptr || !v->observed()) return s;
  s.distance_m = v->distance_m;
  s.state = Observation::kObserved;
  return s;
}

DistanceSample EsdfField::Nearest(const Vec3f& p_W) const {
  DistanceSample s = NearestDistance(p_W);
  if (s.state != Observation::kObserved) return s;
  // The gradient of the nearest read is that of the trilinear field around the point, when defined.
  const DistanceSample t = Trilinear(p_W);
  if (t.state == Observation::kObserved) s.gradient_W = t.gradient_W;
  return s;
}

template <bool kGradient>
DistanceSample EsdfField::TrilinearImpl(const Vec3f& p_W) const {
  // Voxel centres sit at (g + 0.5)·v: the cell of centres holding p starts at floor(p/v − 0.5).
  const Vec3f u = internal::CellFrame(p_W, inv_voxel_);
  const GlobalVoxelIndex g0{static_cast<int32_t>(std::floor(u.x())), static_cast<int32_t>(std::floor(u.y())),
                            static_cast<int32_t>(std::floor(u.z()))};
  float d[8];
  if (!Corners(g0, d, 1)) return DistanceSample{};
  const Vec3f t(u.x() - static_cast<float>(g0.x), u.y() - static_cast<float>(g0.y), u.z() - static_cast<float>(g0.z));
  return internal::TrilinearBlend<kGradient>(d, t, inv_voxel_);
}

template DistanceSample EsdfField::TrilinearImpl<true>(const Vec3f&) const;
template DistanceSample EsdfField::TrilinearImpl<false>(const Vec3f&) const;

}  // namespace clearance
