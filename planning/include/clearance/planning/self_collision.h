#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "clearance/mapping/deadline.h"
#include "clearance/planning/robot_model.h"
#include "clearance/planning/srdf.h"

namespace clearance::planning {

/// Which sphere pairs of different links are checked against each other. Immutable; thread-safe.
class SelfCollision {
 public:
  /// Link pairs disabled by an SRDF's <disable_collisions link1= link2=/> (SrdfModel::Parse; pairs
  /// naming links the model lacks are already left out there). Adjacent links are always disabled.
  static std::shared_ptr<SelfCollision> FromSrdf(const RobotModel& model, const SrdfModel& srdf);
  /// Without an SRDF: disables adjacent links and the link pairs found in contact in every one, or
  /// in none, of `samples` uniformly sampled states (MoveIt's setup-assistant rule).
  /// Null when `deadline` passes first.
  static std::shared_ptr<SelfCollision> FromSampling(const RobotModel& model, int samples, uint64_t seed,
                                                     const Deadline& deadline = Deadline());
  /// Checks every pair of spheres on different links (for robots without a model of their own).
  static std::shared_ptr<SelfCollision> AllPairs(const RobotModel& model);
  /// The same disabled link pairs over `model`, which has the same links as the one these pairs
  /// were made for (RobotModel::WithOnlyJoints): links that held joints now tie together are one
  /// rigid body, and their pairs go.
  std::shared_ptr<SelfCollision> ForModel(const RobotModel& model) const;

  /// Whether two enabled spheres overlap at the state of `k` (after its Update). Link pairs whose
  /// bounding spheres (Kinematics::link_bound) are apart are skipped whole.
  bool InCollision(const Kinematics& k) const { return InCollision(k.spheres(), k.link_bounds()); }
  /// The same from world spheres and link bounding spheres (as Kinematics or KinematicsBatch give them).
  bool InCollision(std::span<const Eigen::Vector4f> spheres, std::span<const Eigen::Vector4f> link_bounds) const;
  /// InCollision for the first `count` lanes of `k` (after its Update): bit l set when lane l's
  /// state collides. The same tests lane by lane, eight lanes per SIMD step.
  uint32_t CollidingLanes(const KinematicsBatch& k, int count) const;
  /// Smallest surface distance over enabled pairs (+inf without pairs).
  double MinDistance(const Kinematics& k) const;
  /// Enabled sphere pairs, grouped by link pair.
  const std::vector<std::pair<int, int>>& sphere_pairs() const { return pairs_; }
  /// One enabled link pair: its links and its sphere pairs, sphere_pairs()[pair_begin, pair_end)
  /// (every sphere of one link against every sphere of the other).
  struct LinkPairRange {
    int link_a, link_b;
    size_t pair_begin, pair_end;
  };
  const std::vector<LinkPairRange>& link_pairs() const { return ranges_; }
  /// For each link pair, a lower bound of the surface distance of every sphere pair in it at the
  /// state of `k`: the distance between the links' bounding spheres (less a float slack), or 0
  /// when they overlap. out.size() must be link_pairs().size().
  void LinkPairBounds(const Kinematics& k, std::span<float> out) const;
  /// The surface distances of link pair l's sphere pairs at the state of `k` into
  /// out[pair_begin, pair_end) (out indexed like sphere_pairs()); whether all are positive.
  bool PairDistances(const Kinematics& k, size_t link_pair, float* out) const;
  size_t disabled_link_pairs() const { return disabled_links_; }

 private:
  static std::shared_ptr<SelfCollision> FromDisabled(const RobotModel& model,
                                                     const std::vector<std::vector<bool>>& disabled);
  // One enabled link pair: every sphere of link_a against every sphere of link_b (members_
  // [a_begin, a_end) and [b_begin, b_end)). The links' bounding spheres are Kinematics::link_bound.
  struct LinkPair {
    int link_a, link_b;
    size_t a_begin, a_end, b_begin, b_end;
  };
  std::vector<std::pair<int, int>> pairs_;  // sphere indices
  std::vector<int32_t> first_, second_;     // the same, one array per side (for gathers)
  std::vector<int> members_;                // sphere indices per link pair side
  std::vector<LinkPair> link_pairs_;
  std::vector<LinkPairRange> ranges_;  // one per link pair, in link_pairs_ order
  size_t disabled_links_{0};
  std::vector<std::vector<bool>> disabled_;  // [link][link], as made
};

}  // namespace clearance::planning
