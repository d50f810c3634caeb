#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#endif

namespace clearance::planning::internal {

/// A state space of joint values (an ompl::base::RealVectorStateSpace) whose distance is Euclidean
/// over the joints, a turning (continuous) joint's difference taken the short way round (at most
/// π). A planner whose space says so can find nearest states with JointNearest.
class JointMetric {
 public:
  virtual ~JointMetric() = default;
  /// Per joint: 1 when it turns all the way round (its values are angles), else 0.
  virtual const std::vector<unsigned char>& turns() const = 0;
};

/// Exact nearest neighbours under a JointMetric by a scan over every state's values, laid out in
/// blocks of kBlock states joint by joint: the loads are contiguous and the arithmetic runs in
/// vector lanes. For the trees of one planning call (up to tens of thousands of nodes) this beats
/// a metric tree (GNAT), whose every distance is a cache miss through a node's state pointer.
/// Items are values (a planner's node pointers); the first of equally near items wins.
template <typename T>
class JointNearest {
 public:
  static constexpr size_t kBlock = 8;

  explicit JointNearest(std::vector<unsigned char> turns) : turns_(std::move(turns)) {}

  size_t size() const { return items_.size(); }
  const std::vector<T>& items() const { return items_; }

  void Add(const double* q, T item) {
    const size_t dim = turns_.size();
    const size_t lane = items_.size() % kBlock;
    if (lane == 0) values_.resize(values_.size() + dim * kBlock, kPad);
    double* block = values_.data() + values_.size() - dim * kBlock;
    for (size_t j = 0; j < dim; ++j) block[j * kBlock + lane] = Stored(j, q[j]);
    items_.push_back(item);
  }

  /// The nearest item to q and *distance its distance; T{} (and +inf) when there is none.
  T Nearest(const double* q, double* distance = nullptr) const {
    const size_t dim = turns_.size();
    double x[kMaxJoints];
    const bool fits = dim <= kMaxJoints;
    if (fits) {
      for (size_t j = 0; j < dim; ++j) x[j] = Stored(j, q[j]);
    }
    double best = std::numeric_limits<double>::infinity();
    size_t at = items_.size();
    const size_t blocks = (items_.size() + kBlock - 1) / kBlock;
    alignas(64) double sum[kBlock];
    for (size_t b = 0; b < blocks; ++b) {
      const double* block = values_.data() + b * dim * kBlock;
#if defined(__AVX2__) && defined(__FMA__)
      // The loop below in two registers of four lanes; a block is looked into only when one of
      // its lanes beats the best so far.
      static_assert(kBlock == 8, "two AVX registers of doubles");
      const __m256d sign = _mm256_set1_pd(-0.0), two_pi = _mm256_set1_pd(kTwoPi);
      __m256d lo = _mm256_setzero_pd(), hi = _mm256_setzero_pd();
      for (size_t j = 0; j < dim; ++j) {
        const __m256d v = _mm256_set1_pd(fits ? x[j] : Stored(j, q[j]));
        __m256d dl = _mm256_sub_pd(v, _mm256_loadu_pd(block + j * kBlock));
        __m256d dh = _mm256_sub_pd(v, _mm256_loadu_pd(block + j * kBlock + 4));
        if (turns_[j]) {
          dl = _mm256_andnot_pd(sign, dl);
          dh = _mm256_andnot_pd(sign, dh);
          dl = _mm256_min_pd(dl, _mm256_sub_pd(two_pi, dl));
          dh = _mm256_min_pd(dh, _mm256_sub_pd(two_pi, dh));
        }
        lo = _mm256_fmadd_pd(dl, dl, lo);
        hi = _mm256_fmadd_pd(dh, dh, hi);
      }
      const __m256d limit = _mm256_set1_pd(best);
      if (_mm256_movemask_pd(_mm256_cmp_pd(lo, limit, _CMP_LT_OQ)) == 0 &&
          _mm256_movemask_pd(_mm256_cmp_pd(hi, limit, _CMP_LT_OQ)) == 0) {
        continue;
      }
      _mm256_store_pd(sum, lo);
      _mm256_store_pd(sum + 4, hi);
#else
      for (size_t l = 0; l < kBlock; ++l) sum[l] = 0.0;
      for (size_t j = 0; j < dim; ++j) {
        const double v = fits ? x[j] : Stored(j, q[j]);
        const double* lanes = block + j * kBlock;
        for (size_t l = 0; l < kBlock; ++l) {
          double d = v - lanes[l];
          if (turns_[j]) {
            d = std::abs(d);  // both in [−π, π]: at most 2π
            d = std::min(d, kTwoPi - d);
          }
          sum[l] += d * d;
        }
      }
#endif
      for (size_t l = 0; l < kBlock; ++l) {
        if (sum[l] < best) {
          best = sum[l];
          at = b * kBlock + l;
        }
      }
    }
    if (distance != nullptr) *distance = std::sqrt(best);
    return at < items_.size() ? items_[at] : T{};
  }

 private:
  static constexpr size_t kMaxJoints = 64;
  static constexpr double kTwoPi = 2.0 * M_PI;
  // Lanes past the last item: far from every state (its square sums stay finite or +inf, never
  // below a real distance).
  static constexpr double kPad = 1e150;
  // A turning joint's value as an angle in [−π, π].
  double Stored(size_t j, double v) const { return turns_[j] ? std::remainder(v, kTwoPi) : v; }

  std::vector<unsigned char> turns_;
  std::vector<double> values_;  // block b, joint j, lane l at (b · joints + j) · kBlock + l
  std::vector<T> items_;
};

}  // namespace clearance::planning::internal
