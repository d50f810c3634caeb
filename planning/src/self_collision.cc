#include "clearance/planning/self_collision.h"

#include <algorithm>
#include <limits>
#include <random>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#endif

#include "internal/fma.h"

namespace clearance::planning {
namespace {

std::vector<std::vector<bool>> AdjacentDisabled(const RobotModel& model) {
  const size_t n = model.links().size();
  std::vector<std::vector<bool>> disabled(n, std::vector<bool>(n, false));
  for (size_t l = 0; l < n; ++l) {
    disabled[l][l] = true;
    const int p = model.links()[l].parent;
    if (p >= 0) disabled[l][p] = disabled[p][l] = true;
  }
  return disabled;
}

// Links joined by fixed joints move together; their spheres are one rigid body with the parent.
bool Rigid(const RobotModel& model, int a, int b) {
  auto root = [&](int l) {
    while (model.links()[l].parent >= 0 && model.links()[l].joint < 0) l = model.links()[l].parent;
    return l;
  };
  return root(a) == root(b);
}

}  // namespace

std::shared_ptr<SelfCollision> SelfCollision::FromDisabled(const RobotModel& model,
                                                           const std::vector<std::vector<bool>>& disabled) {
  auto sc = std::make_shared<SelfCollision>();
  const auto& spheres = model.spheres();
  for (size_t i = 0; i < spheres.size(); ++i) {
    for (size_t j = i + 1; j < spheres.size(); ++j) {
      const int a = spheres[i].link, b = spheres[j].link;
      if (a == b || disabled[a][b] || Rigid(model, a, b)) continue;
      sc->pairs_.emplace_back(static_cast<int>(i), static_cast<int>(j));
    }
  }
  auto key = [&](const std::pair<int, int>& p) {
    const int a = spheres[p.first].link, b = spheres[p.second].link;
    return std::make_pair(std::min(a, b), std::max(a, b));
  };
  std::stable_sort(sc->pairs_.begin(), sc->pairs_.end(), [&](const auto& x, const auto& y) { return key(x) < key(y); });
  // Pairs are enabled per link pair, so each group is all of one link's spheres against all of
  // the other's.
  for (size_t k = 0; k < sc->pairs_.size();) {
    const auto [a, b] = key(sc->pairs_[k]);
    const size_t first = k;
    while (k < sc->pairs_.size() && key(sc->pairs_[k]) == std::make_pair(a, b)) ++k;
    sc->ranges_.push_back({a, b, first, k});
    LinkPair lp{a, b, 0, 0, 0, 0};
    lp.a_begin = sc->members_.size();
    for (size_t i = 0; i < spheres.size(); ++i) {
      if (spheres[i].link == a) sc->members_.push_back(static_cast<int>(i));
    }
    lp.a_end = lp.b_begin = sc->members_.size();
    for (size_t i = 0; i < spheres.size(); ++i) {
      if (spheres[i].link == b) sc->members_.push_back(static_cast<int>(i));
    }
    lp.b_end = sc->members_.size();
    sc->link_pairs_.push_back(lp);
  }
  for (const auto& [i, j] : sc->pairs_) {
    sc->first_.push_back(i);
    sc->second_.push_back(j);
  }
  for (size_t a = 0; a < disabled.size(); ++a)
    for (size_t b = a + 1; b < disabled.size(); ++b) sc->disabled_links_ += disabled[a][b];
  sc->disabled_ = disabled;
  return sc;
}

std::shared_ptr<SelfCollision> SelfCollision::ForModel(const RobotModel& model) const {
  return FromDisabled(model, disabled_);
}

std::shared_ptr<SelfCollision> SelfCollision::FromSrdf(const RobotModel& model, const SrdfModel& srdf) {
  std::vector<std::vector<bool>> disabled = AdjacentDisabled(model);
  for (const auto& [a, b] : srdf.disabled_link_pairs) disabled[a][b] = disabled[b][a] = true;
  return FromDisabled(model, disabled);
}

std::shared_ptr<SelfCollision> SelfCollision::AllPairs(const RobotModel& model) {
  const size_t n = model.links().size();
  std::vector<std::vector<bool>> none(n, std::vector<bool>(n, false));
  for (size_t l = 0; l < n; ++l) none[l][l] = true;
  return FromDisabled(model, none);
}

std::shared_ptr<SelfCollision> SelfCollision::FromSampling(const RobotModel& model, int samples, uint64_t seed,
                                                           const Deadline& deadline) {
  const size_t n = model.links().size();
  std::vector<std::vector<int>> contacts(n, std::vector<int>(n, 0));
  auto shared = std::make_shared<RobotModel>(model);
  Kinematics k(shared);
  std::mt19937_64 rng(seed);
  std::vector<double> q(model.num_joints());
  const auto& spheres = model.spheres();
  std::vector<std::vector<bool>> touching(n, std::vector<bool>(n, false));
  for (int s = 0; s < samples; ++s) {
    if (deadline.Expired()) return nullptr;
    for (auto& row : touching) row.assign(n, false);
    for (int j = 0; j < model.num_joints(); ++j) {
      q[j] = std::uniform_real_distribution<double>(model.joints()[j].lower, model.joints()[j].upper)(rng);
    }
    k.Update(q.data());
    for (size_t i = 0; i < spheres.size(); ++i) {
      for (size_t j = i + 1; j < spheres.size(); ++j) {
        const int a = spheres[i].link, b = spheres[j].link;
        if (a == b) continue;
        const double d = (k.sphere_center(static_cast<int>(i)) - k.sphere_center(static_cast<int>(j))).norm();
        if (d < spheres[i].radius + spheres[j].radius) touching[a][b] = touching[b][a] = true;
      }
    }
    for (size_t a = 0; a < n; ++a)
      for (size_t b = 0; b < n; ++b) contacts[a][b] += touching[a][b];
  }
  std::vector<std::vector<bool>> disabled = AdjacentDisabled(model);
  for (size_t a = 0; a < n; ++a) {
    for (size_t b = 0; b < n; ++b) {
      if (contacts[a][b] == 0 || contacts[a][b] == samples) disabled[a][b] = true;
    }
  }
  return FromDisabled(model, disabled);
}

namespace {
// Squared distance of two centres, in the order CollidingLanes takes it lane by lane.
inline float Distance2(const Eigen::Vector4f& a, const Eigen::Vector4f& b) {
  const float dx = a.x() - b.x(), dy = a.y() - b.y(), dz = a.z() - b.z();
  return internal::Fma(dz, dz, internal::Fma(dy, dy, dx * dx));
}
constexpr float kSphereSlack = 1e-6f;  // a micrometre: the rounding of float sphere centres
}  // namespace

bool SelfCollision::InCollision(std::span<const Eigen::Vector4f> spheres,
                                std::span<const Eigen::Vector4f> link_bounds) const {
  for (const LinkPair& lp : link_pairs_) {
    const Eigen::Vector4f& bound_a = link_bounds[lp.link_a];
    const Eigen::Vector4f& bound_b = link_bounds[lp.link_b];
    const float reach = bound_a.w() + bound_b.w() + kSphereSlack;
    // The links' bounding spheres are apart, and so are all their spheres.
    if (Distance2(bound_a, bound_b) >= reach * reach) continue;
    const float rb = bound_b.w() + kSphereSlack;
    for (size_t x = lp.a_begin; x < lp.a_end; ++x) {
      const Eigen::Vector4f& a = spheres[members_[x]];
      const float ra = a.w() + rb;
      if (Distance2(a, bound_b) >= ra * ra) continue;  // outside link b's bounding sphere
      for (size_t y = lp.b_begin; y < lp.b_end; ++y) {
        const Eigen::Vector4f& b = spheres[members_[y]];
        const float r = a.w() + b.w();
        if (Distance2(a, b) < r * r) return true;
      }
    }
  }
  return false;
}

uint32_t SelfCollision::CollidingLanes(const KinematicsBatch& k, int count) const {
  const uint32_t all = (uint32_t{1} << count) - 1;
  uint32_t hit = 0;
#if defined(__AVX2__) && defined(__FMA__)
  // InCollision's tests for all lanes at once, each lane dropped once it collides.
  constexpr int kLanes = KinematicsBatch::kLanes;
  static_assert(kLanes == 8, "one AVX register of lanes");
  auto distance2 = [](const float* a, const float* b) {
    const __m256 dx = _mm256_sub_ps(_mm256_loadu_ps(a), _mm256_loadu_ps(b));
    const __m256 dy = _mm256_sub_ps(_mm256_loadu_ps(a + kLanes), _mm256_loadu_ps(b + kLanes));
    const __m256 dz = _mm256_sub_ps(_mm256_loadu_ps(a + 2 * kLanes), _mm256_loadu_ps(b + 2 * kLanes));
    return _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
  };
  // Lanes where !(d² >= limit) (InCollision looks further there) and where d² < limit (a hit).
  auto not_at_least = [](__m256 d2, float limit) {
    return static_cast<uint32_t>(_mm256_movemask_ps(_mm256_cmp_ps(d2, _mm256_set1_ps(limit), _CMP_NGE_UQ)));
  };
  auto below = [](__m256 d2, float limit) {
    return static_cast<uint32_t>(_mm256_movemask_ps(_mm256_cmp_ps(d2, _mm256_set1_ps(limit), _CMP_LT_OQ)));
  };
  const std::span<const Eigen::Vector4f> spheres = k.spheres(0), bounds = k.link_bounds(0);  // radii: every lane's
  for (const LinkPair& lp : link_pairs_) {
    const float* bound_b = k.link_bound_lanes(lp.link_b);
    const float reach = bounds[lp.link_a].w() + bounds[lp.link_b].w() + kSphereSlack;
    uint32_t near = all & ~hit & not_at_least(distance2(k.link_bound_lanes(lp.link_a), bound_b), reach * reach);
    if (near == 0) continue;
    const float rb = bounds[lp.link_b].w() + kSphereSlack;
    for (size_t x = lp.a_begin; x < lp.a_end && near != 0; ++x) {
      const int i = members_[x];
      const float* a = k.sphere_lanes(i);
      const float ra = spheres[i].w() + rb;
      uint32_t inside = near & not_at_least(distance2(a, bound_b), ra * ra);
      for (size_t y = lp.b_begin; y < lp.b_end && inside != 0; ++y) {
        const int j = members_[y];
        const float r = spheres[i].w() + spheres[j].w();
        const uint32_t h = inside & below(distance2(a, k.sphere_lanes(j)), r * r);
        hit |= h;
        inside &= ~h;
        near &= ~h;
      }
    }
  }
#else
  for (int lane = 0; lane < count; ++lane) hit |= uint32_t{InCollision(k.spheres(lane), k.link_bounds(lane))} << lane;
#endif
  return hit & all;
}

void SelfCollision::LinkPairBounds(const Kinematics& k, std::span<float> out) const {
  // Sphere distances are taken between float centres: kSphereSlack covers their rounding.
  for (size_t p = 0; p < link_pairs_.size(); ++p) {
    const Eigen::Vector4f& a = k.link_bound(link_pairs_[p].link_a);
    const Eigen::Vector4f& b = k.link_bound(link_pairs_[p].link_b);
    out[p] = std::max(0.0f, (a.head<3>() - b.head<3>()).norm() - a.w() - b.w() - kSphereSlack);
  }
}

bool SelfCollision::PairDistances(const Kinematics& k, size_t link_pair, float* __restrict out) const {
  const LinkPairRange& range = ranges_[link_pair];
  const float* __restrict s = k.spheres().data()->data();  // x, y, z, r per sphere
  const int32_t* __restrict first = first_.data();
  const int32_t* __restrict second = second_.data();
  // Gathers and a vector square root (planning builds with -fno-math-errno), then the test.
  for (size_t p = range.pair_begin; p < range.pair_end; ++p) {
    const int32_t a = 4 * first[p], b = 4 * second[p];
    const float dx = s[a] - s[b], dy = s[a + 1] - s[b + 1], dz = s[a + 2] - s[b + 2];
    out[p] = std::sqrt(dx * dx + dy * dy + dz * dz) - s[a + 3] - s[b + 3];
  }
  int touching = 0;
  for (size_t p = range.pair_begin; p < range.pair_end; ++p) touching += out[p] <= 0.0f;
  return touching == 0;
}

double SelfCollision::MinDistance(const Kinematics& k) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& [i, j] : pairs_) {
    const Eigen::Vector4f& a = k.sphere(i);
    const Eigen::Vector4f& b = k.sphere(j);
    best = std::min(best, static_cast<double>((a.head<3>() - b.head<3>()).norm() - a.w() - b.w()));
  }
  return best;
}

}  // namespace clearance::planning
