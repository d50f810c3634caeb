#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "clearance/mapping/types.h"

namespace clearance {

/// Voxels per block side: blocks are kVoxelsPerSide³ voxels. A compile-time constant.
inline constexpr int kVoxelsPerSide = 8;
inline constexpr int kVoxelsPerBlock = kVoxelsPerSide * kVoxelsPerSide * kVoxelsPerSide;
inline constexpr int kVoxelsPerSideLog2 = 3;

/// An integer 3-vector whose Tag makes block, voxel-in-block and global-voxel indices distinct
/// types: one never converts into another except through the named functions below.
template <typename Tag>
struct Index3 {
  int32_t x{0};  // along world x
  int32_t y{0};  // along world y
  int32_t z{0};  // along world z

  friend bool operator==(const Index3& a, const Index3& b) = default;
  Index3 operator+(const Index3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  Index3 operator-(const Index3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  Vec3i ToVector() const { return {x, y, z}; }

  template <typename H>
  friend H AbslHashValue(H h, const Index3& i) {
    return H::combine(std::move(h), i.x, i.y, i.z);
  }
};

struct BlockTag {};
struct VoxelTag {};
struct GlobalVoxelTag {};
/// Index of a block in the layer's block grid (block size = kVoxelsPerSide voxels).
using BlockIndex = Index3<BlockTag>;
/// Index of a voxel inside its block, each coordinate in [0, kVoxelsPerSide).
using VoxelIndex = Index3<VoxelTag>;
/// Index of a voxel in the infinite global voxel grid; voxel g covers [g, g+1) · voxel_size.
using GlobalVoxelIndex = Index3<GlobalVoxelTag>;

/// Fast, well-mixed hash for any Index3 (used by hash maps keyed by indices).
struct IndexHash {
  template <typename Tag>
  size_t operator()(const Index3<Tag>& i) const {
    // Large odd multipliers spread neighbouring indices over the table (Teschner et al. 2003).
    const uint64_t h = static_cast<uint64_t>(static_cast<uint32_t>(i.x)) * 73856093ull ^
                       static_cast<uint64_t>(static_cast<uint32_t>(i.y)) * 19349669ull ^
                       static_cast<uint64_t>(static_cast<uint32_t>(i.z)) * 83492791ull;
    return static_cast<size_t>(h * 0x9E3779B97F4A7C15ull >> 16);
  }
};

/// floor(a / kVoxelsPerSide) for any sign (an arithmetic shift).
inline int32_t FloorDivVoxelsPerSide(int32_t a) { return a >> kVoxelsPerSideLog2; }

/// The voxel sizes a map may have, metres (below a micrometre float positions lose the voxel).
inline constexpr float kMinVoxelSizeM = 1e-4f;
inline constexpr float kMaxVoxelSizeM = 100.0f;

/// The largest |coordinate| (metres, any axis) a map of voxel size v holds: 2^19 voxels from the
/// origin, where float positions still resolve a sixteenth of a voxel and every voxel and block
/// index stays far inside int32. Inputs beyond it are refused, not wrapped.
inline float MaxCoordinateM(float voxel_size_m) { return voxel_size_m * static_cast<float>(1 << 19); }
/// Whether every coordinate of p is finite and within MaxCoordinateM(voxel_size_m).
inline bool WithinMapRange(const Vec3f& p, float voxel_size_m) {
  const float limit = MaxCoordinateM(voxel_size_m);
  return std::abs(p.x()) <= limit && std::abs(p.y()) <= limit && std::abs(p.z()) <= limit;  // false for NaN
}

/// Global voxel containing world point p_W: floor(p_W / voxel_size_m) per axis.
inline GlobalVoxelIndex GlobalVoxelFromPoint(const Vec3f& p_W, float inv_voxel_size) {
  return {static_cast<int32_t>(std::floor(p_W.x() * inv_voxel_size)),
          static_cast<int32_t>(std::floor(p_W.y() * inv_voxel_size)),
          static_cast<int32_t>(std::floor(p_W.z() * inv_voxel_size))};
}

/// Block containing global voxel g.
inline BlockIndex BlockFromGlobalVoxel(const GlobalVoxelIndex& g) {
  return {FloorDivVoxelsPerSide(g.x), FloorDivVoxelsPerSide(g.y), FloorDivVoxelsPerSide(g.z)};
}

/// Position of global voxel g inside its block.
inline VoxelIndex VoxelFromGlobalVoxel(const GlobalVoxelIndex& g) {
  constexpr int32_t kMask = kVoxelsPerSide - 1;
  return {g.x & kMask, g.y & kMask, g.z & kMask};
}

/// Global voxel of voxel v in block b.
inline GlobalVoxelIndex GlobalVoxelFromBlockAndVoxel(const BlockIndex& b, const VoxelIndex& v) {
  return {b.x * kVoxelsPerSide + v.x, b.y * kVoxelsPerSide + v.y, b.z * kVoxelsPerSide + v.z};
}

/// Block containing world point p_W, for blocks of side block_size_m.
inline BlockIndex BlockFromPoint(const Vec3f& p_W, float inv_block_size) {
  return {static_cast<int32_t>(std::floor(p_W.x() * inv_block_size)),
          static_cast<int32_t>(std::floor(p_W.y() * inv_block_size)),
          static_cast<int32_t>(std::floor(p_W.z() * inv_block_size))};
}

/// Centre of global voxel g in world coordinates.
inline Vec3f VoxelCenter(const GlobalVoxelIndex& g, float voxel_size_m) {
  return {(static_cast<float>(g.x) + 0.5f) * voxel_size_m, (static_cast<float>(g.y) + 0.5f) * voxel_size_m,
          (static_cast<float>(g.z) + 0.5f) * voxel_size_m};
}

/// Minimum corner of block b in world coordinates.
inline Vec3f BlockOrigin(const BlockIndex& b, float block_size_m) {
  return {static_cast<float>(b.x) * block_size_m, static_cast<float>(b.y) * block_size_m,
          static_cast<float>(b.z) * block_size_m};
}

/// Row-major position of v in a block's voxel array: x fastest, then y, then z.
inline int LinearFromVoxel(const VoxelIndex& v) { return v.x + kVoxelsPerSide * (v.y + kVoxelsPerSide * v.z); }

/// Inverse of LinearFromVoxel.
inline VoxelIndex VoxelFromLinear(int linear) {
  return {linear % kVoxelsPerSide, (linear / kVoxelsPerSide) % kVoxelsPerSide,
          linear / (kVoxelsPerSide * kVoxelsPerSide)};
}

}  // namespace clearance
