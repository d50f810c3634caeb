#pragma once

// The trilinear blend both ESDF fields use, one point at a time and eight at a time, so that every
// reader answers alike by construction: each operation is written out (std::fma where a product
// meets a sum), so no compiler contraction can make the scalar and the vector blend differ.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#endif

#include "clearance/mapping/distance_field.h"
#include "clearance/mapping/index.h"

namespace clearance::internal {

/// p_W in voxel units − ½, the frame of trilinear cells (voxel centres at integers): one rounding
/// per component, an explicit fma, so that every reader — vectorised or not, whatever the
/// compiler contracts — puts a point in the same cell.
inline Vec3f CellFrame(const Vec3f& p_W, float inv_voxel) {
  return {std::fma(p_W.x(), inv_voxel, -0.5f), std::fma(p_W.y(), inv_voxel, -0.5f),
          std::fma(p_W.z(), inv_voxel, -0.5f)};
}

/// Interpolates the 8 corner distances d (corner c at x = c & 1, y = (c >> 1) & 1, z = c >> 2) at
/// fractions t within the cell: along x, then y, then z; with kGradient, the unit gradient of the
/// trilinear field too (the partial derivatives fall out of the same terms). A NaN corner makes the
/// distance NaN. BlendEight below is the same arithmetic in eight lanes.
template <bool kGradient>
DistanceSample TrilinearBlend(const float d[8], const Vec3f& t, float inv_voxel) {
  DistanceSample s;
  const float tx = t.x(), ty = t.y(), tz = t.z();
  const float sx = 1 - tx, sy = 1 - ty, sz = 1 - tz;
  const float d00 = std::fma(d[1], tx, d[0] * sx), d10 = std::fma(d[3], tx, d[2] * sx);
  const float d01 = std::fma(d[5], tx, d[4] * sx), d11 = std::fma(d[7], tx, d[6] * sx);
  const float d0 = std::fma(d10, ty, d00 * sy), d1 = std::fma(d11, ty, d01 * sy);
  s.distance_m = std::fma(d1, tz, d0 * sz);
  s.state = Observation::kObserved;
  if constexpr (!kGradient) return s;
  const float a0 = (d[1] - d[0]) * sy, a1 = (d[3] - d[2]) * ty, a2 = (d[5] - d[4]) * sy, a3 = (d[7] - d[6]) * ty;
  const float gx = std::fma(a3, tz, std::fma(a2, tz, std::fma(a1, sz, a0 * sz))) * inv_voxel;
  const float gy = std::fma(d11 - d01, tz, (d10 - d00) * sz) * inv_voxel;
  const float gz = (d1 - d0) * inv_voxel;
  const float len = std::sqrt(std::fma(gx, gx, std::fma(gy, gy, gz * gz)));
  if (len > 1e-6f) s.gradient_W = Vec3f(gx / len, gy / len, gz / len);
  return s;
}

/// Up to eight trilinear reads at once: the cells of the points, the corner distances a field
/// fetches for each (d[c][lane]), then the blend in eight lanes.
struct EightCells {
  static constexpr int kLanes = 8;
  alignas(32) float u[3][kLanes];     // the points in the cell frame (CellFrame)
  alignas(32) int32_t g[3][kLanes];   // each cell's first corner, floor(u)
  alignas(32) float d[8][kLanes];     // corner distances, corner c of lane k at d[c][k]
  alignas(32) int32_t known[kLanes];  // -1 where the field fetched all eight corners, else 0
};

/// u and g of points[0, m), m ≤ 8 (the other lanes hold cell 0 and are never read).
inline void CellsOfEight(const Vec3f* points, size_t m, float inv_voxel, EightCells* c) {
#if defined(__AVX2__) && defined(__FMA__)
  static_assert(sizeof(Vec3f) == 3 * sizeof(float));
  const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(m)), lanes);
  const __m256i stride = _mm256_mullo_epi32(lanes, _mm256_set1_epi32(3));
  const __m256 inv = _mm256_set1_ps(inv_voxel), half = _mm256_set1_ps(0.5f), zero = _mm256_setzero_ps();
  const float* base = points[0].data();
  for (int a = 0; a < 3; ++a) {
    const __m256 p = _mm256_mask_i32gather_ps(zero, base + a, stride, _mm256_castsi256_ps(mask), 4);
    const __m256 u = _mm256_fmsub_ps(p, inv, half);  // fma(p, inv, −½), as CellFrame
    _mm256_store_ps(c->u[a], u);
    _mm256_store_si256(reinterpret_cast<__m256i*>(c->g[a]), _mm256_cvttps_epi32(_mm256_floor_ps(u)));
  }
#else
  for (int k = 0; k < EightCells::kLanes; ++k) {
    const Vec3f u = static_cast<size_t>(k) < m ? CellFrame(points[k], inv_voxel) : Vec3f(0, 0, 0);
    for (int a = 0; a < 3; ++a) {
      c->u[a][k] = u[a];
      c->g[a][k] = static_cast<int32_t>(std::floor(u[a]));
    }
  }
#endif
}

/// The blends of lanes [0, m) into out[0, m): TrilinearBlend's answer where `known` (and, with
/// nan_unknown, where no corner is NaN), else DistanceSample{} (unknown).
template <bool kGradient>
void BlendEight(const EightCells& c, size_t m, float inv_voxel, bool nan_unknown, DistanceSample* out) {
#if defined(__AVX2__) && defined(__FMA__)
  alignas(32) float dist[8], gx[8], gy[8], gz[8];
  alignas(32) int32_t known[8];
  const __m256 one = _mm256_set1_ps(1.0f);
  const __m256 tx = _mm256_sub_ps(_mm256_load_ps(c.u[0]),
                                  _mm256_cvtepi32_ps(_mm256_load_si256(reinterpret_cast<const __m256i*>(c.g[0])))),
               ty = _mm256_sub_ps(_mm256_load_ps(c.u[1]),
                                  _mm256_cvtepi32_ps(_mm256_load_si256(reinterpret_cast<const __m256i*>(c.g[1])))),
               tz = _mm256_sub_ps(_mm256_load_ps(c.u[2]),
                                  _mm256_cvtepi32_ps(_mm256_load_si256(reinterpret_cast<const __m256i*>(c.g[2]))));
  const __m256 sx = _mm256_sub_ps(one, tx), sy = _mm256_sub_ps(one, ty), sz = _mm256_sub_ps(one, tz);
  __m256 d[8];
  for (int k = 0; k < 8; ++k) d[k] = _mm256_load_ps(c.d[k]);
  const __m256 d00 = _mm256_fmadd_ps(d[1], tx, _mm256_mul_ps(d[0], sx)),
               d10 = _mm256_fmadd_ps(d[3], tx, _mm256_mul_ps(d[2], sx)),
               d01 = _mm256_fmadd_ps(d[5], tx, _mm256_mul_ps(d[4], sx)),
               d11 = _mm256_fmadd_ps(d[7], tx, _mm256_mul_ps(d[6], sx));
  const __m256 d0 = _mm256_fmadd_ps(d10, ty, _mm256_mul_ps(d00, sy)),
               d1 = _mm256_fmadd_ps(d11, ty, _mm256_mul_ps(d01, sy));
  const __m256 distance = _mm256_fmadd_ps(d1, tz, _mm256_mul_ps(d0, sz));
  __m256i ok = _mm256_load_si256(reinterpret_cast<const __m256i*>(c.known));
  if (nan_unknown) ok = _mm256_and_si256(ok, _mm256_castps_si256(_mm256_cmp_ps(distance, distance, _CMP_ORD_Q)));
  _mm256_store_ps(dist, distance);
  _mm256_store_si256(reinterpret_cast<__m256i*>(known), ok);
  if constexpr (kGradient) {
    const __m256 inv = _mm256_set1_ps(inv_voxel);
    const __m256 a0 = _mm256_mul_ps(_mm256_sub_ps(d[1], d[0]), sy), a1 = _mm256_mul_ps(_mm256_sub_ps(d[3], d[2]), ty),
                 a2 = _mm256_mul_ps(_mm256_sub_ps(d[5], d[4]), sy), a3 = _mm256_mul_ps(_mm256_sub_ps(d[7], d[6]), ty);
    const __m256 x = _mm256_mul_ps(
        _mm256_fmadd_ps(a3, tz, _mm256_fmadd_ps(a2, tz, _mm256_fmadd_ps(a1, sz, _mm256_mul_ps(a0, sz)))), inv);
    const __m256 y =
        _mm256_mul_ps(_mm256_fmadd_ps(_mm256_sub_ps(d11, d01), tz, _mm256_mul_ps(_mm256_sub_ps(d10, d00), sz)), inv);
    const __m256 z = _mm256_mul_ps(_mm256_sub_ps(d1, d0), inv);
    const __m256 len = _mm256_sqrt_ps(_mm256_fmadd_ps(x, x, _mm256_fmadd_ps(y, y, _mm256_mul_ps(z, z))));
    const __m256 defined = _mm256_cmp_ps(len, _mm256_set1_ps(1e-6f), _CMP_GT_OQ);
    _mm256_store_ps(gx, _mm256_and_ps(defined, _mm256_div_ps(x, len)));
    _mm256_store_ps(gy, _mm256_and_ps(defined, _mm256_div_ps(y, len)));
    _mm256_store_ps(gz, _mm256_and_ps(defined, _mm256_div_ps(z, len)));
  }
  for (size_t k = 0; k < m; ++k) {
    DistanceSample& s = out[k];
    if (known[k] == 0) {
      s = DistanceSample{};
      continue;
    }
    s.distance_m = dist[k];
    s.state = Observation::kObserved;
    if constexpr (kGradient) {
      s.gradient_W = Vec3f(gx[k], gy[k], gz[k]);
    } else {
      s.gradient_W.setZero();
    }
  }
#else
  for (size_t k = 0; k < m; ++k) {
    if (c.known[k] == 0) {
      out[k] = DistanceSample{};
      continue;
    }
    float d[8];
    for (int i = 0; i < 8; ++i) d[i] = c.d[i][k];
    const Vec3f t(c.u[0][k] - static_cast<float>(c.g[0][k]), c.u[1][k] - static_cast<float>(c.g[1][k]),
                  c.u[2][k] - static_cast<float>(c.g[2][k]));
    out[k] = TrilinearBlend<kGradient>(d, t, inv_voxel);
    if (nan_unknown && std::isnan(out[k].distance_m)) out[k] = DistanceSample{};
  }
#endif
}

/// Trilinear reads of every point, eight at a time: fetch(&c, m) is the field's part — for each
/// lane k < m it writes the distances at the 8 corners of the cell whose first corner is
/// (c.g[0][k], c.g[1][k], c.g[2][k]) to c.d[·][k] and sets c.known[k] to -1 where it found all
/// eight, else to 0 (a field whose unobserved values are NaN sets -1 and passes nan_unknown).
/// The answers are TrilinearBlend's, bit for bit.
template <bool kGradient, typename FetchEight>
void TrilinearReads(Span<const Vec3f> points_W, float inv_voxel, bool nan_unknown, FetchEight&& fetch,
                    Span<DistanceSample> out) {
  const size_t n = std::min(points_W.size(), out.size());
  EightCells c{};  // lanes a fetch leaves alone hold zeros, never stale values
  for (size_t begin = 0; begin < n; begin += EightCells::kLanes) {
    const size_t m = std::min<size_t>(EightCells::kLanes, n - begin);
    CellsOfEight(points_W.data() + begin, m, inv_voxel, &c);
    fetch(&c, m);
    BlendEight<kGradient>(c, m, inv_voxel, nan_unknown, out.data() + begin);
  }
}

/// The offsets of a trilinear cell's 8 corners from its first corner, in a row-major array of
/// `side` values per row (corner c at x = c & 1, y = (c >> 1) & 1, z = c >> 2).
template <int kSide>
inline constexpr int kCornerOffsets[8] = {
    0, 1, kSide, kSide + 1, kSide* kSide, kSide* kSide + 1, kSide* kSide + kSide, kSide* kSide + kSide + 1};

}  // namespace clearance::internal
