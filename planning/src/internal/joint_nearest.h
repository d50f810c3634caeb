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
    const Query x(*this, q);
    double best = std::numeric_limits<double>::infinity();
    size_t at = items_.size();
    alignas(64) double sum[kBlock];
    for (size_t b = 0; b < blocks(); ++b) {
      for (uint32_t below = Below(x.values(), b, best, sum); below != 0; below &= below - 1) {
        const int l = __builtin_ctz(below);
        if (sum[l] < best) {
          best = sum[l];
          at = b * kBlock + l;
        }
      }
    }
    if (distance != nullptr) *distance = std::sqrt(best);
    return at < items_.size() ? items_[at] : T{};
  }

  /// Whether an item other than the `except`-th added lies nearer to q than `distance`: stops at
  /// the first it finds (a sampler asking whether a node is its sample's nearest).
  bool AnyNearer(const double* q, double distance, size_t except) const {
    const Query x(*this, q);
    const double limit = distance * distance;
    alignas(64) double sum[kBlock];
    for (size_t b = 0; b < blocks(); ++b) {
      uint32_t below = Below(x.values(), b, limit, sum);
      if (except / kBlock == b) below &= ~(uint32_t{1} << (except % kBlock));
      if (below != 0) return true;
    }
    return false;
  }

 private:
  static constexpr size_t kMaxJoints = 64;
  // A query's values as stored (turning joints in [−π, π]).
  class Query {
   public:
    Query(const JointNearest& n, const double* q) {
      const size_t dim = n.turns_.size();
      double* x = dim <= kMaxJoints ? local_ : (heap_.resize(dim), heap_.data());
      for (size_t j = 0; j < dim; ++j) x[j] = n.Stored(j, q[j]);
      values_ = x;
    }
    const double* values() const { return values_; }

   private:
    double local_[kMaxJoints];
    std::vector<double> heap_;
    const double* values_;
  };
  size_t blocks() const { return (items_.size() + kBlock - 1) / kBlock; }
  // Block b's squared distances from x into sum, and the lanes whose sum is below `limit` (bit l
  // for lane l; a padding lane's sum is at least 1e300, never below a real state's).
  uint32_t Below(const double* x, size_t b, double limit, double* sum) const {
    const size_t dim = turns_.size();
    const double* block = values_.data() + b * dim * kBlock;
#if defined(__AVX2__) && defined(__FMA__)
    // Two registers of four lanes; a block none of whose lanes is below the limit is passed by
    // one compare each.
    static_assert(kBlock == 8, "two AVX registers of doubles");
    const __m256d sign = _mm256_set1_pd(-0.0), two_pi = _mm256_set1_pd(kTwoPi);
    __m256d lo = _mm256_setzero_pd(), hi = _mm256_setzero_pd();
    for (size_t j = 0; j < dim; ++j) {
      const __m256d v = _mm256_set1_pd(x[j]);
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
    const __m256d bound = _mm256_set1_pd(limit);
    const uint32_t below = static_cast<uint32_t>(_mm256_movemask_pd(_mm256_cmp_pd(lo, bound, _CMP_LT_OQ))) |
                           static_cast<uint32_t>(_mm256_movemask_pd(_mm256_cmp_pd(hi, bound, _CMP_LT_OQ))) << 4;
    if (below != 0) {
      _mm256_store_pd(sum, lo);
      _mm256_store_pd(sum + 4, hi);
    }
    return below;
#else
    for (size_t l = 0; l < kBlock; ++l) sum[l] = 0.0;
    for (size_t j = 0; j < dim; ++j) {
      const double* lanes = block + j * kBlock;
      for (size_t l = 0; l < kBlock; ++l) {
        double d = x[j] - lanes[l];
        if (turns_[j]) {
          d = std::abs(d);  // both in [−π, π]: at most 2π
          d = std::min(d, kTwoPi - d);
        }
        sum[l] += d * d;
      }
    }
    uint32_t below = 0;
    for (size_t l = 0; l < kBlock; ++l) below |= uint32_t{sum[l] < limit} << l;
    return below;
#endif
  }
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
