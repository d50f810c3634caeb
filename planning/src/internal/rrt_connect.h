#pragma once

#include <ompl/base/Planner.h>
#include <ompl/util/RandomNumbers.h>

#include <cstdint>
#include <vector>

namespace clearance::planning::internal {

/// A motion validator told which end of a motion is a tree node, valid already: it checks the
/// other end first and that one's validity too, whichever way the motion runs (OMPL's
/// checkMotion(a, b) takes a as valid).
class NodeMotionValidator {
 public:
  virtual ~NodeMotionValidator() = default;
  virtual bool CheckMotionFromNode(const ompl::base::State* a, const ompl::base::State* b, bool a_is_node) const = 0;
};

/// RRT-Connect (Kuffner and LaValle 2000) with a dynamic sampling domain (Yershova et al. 2005)
/// and balanced trees, as an OMPL planner (one tree from the starts, one from the goal's states).
///
/// After a try of the straight motion, each iteration draws a uniform sample, finds its nearest
/// node in the tree whose turn it is (the trees alternate, but one with fewer than half the
/// other's nodes grows again), and steps from that node toward it by at most `range`. A node whose
/// step failed gets a sampling radius (`domain_ratio` × the space's extent at first): a sample
/// whose nearest node lies farther than that node's radius is dropped, so a tree inside a shelf or
/// a cage is not driven again and again against the same walls (on the Fetch's bookshelf problems
/// 99 % of uniform samples collide). A failure shrinks the radius by a factor (1 − alpha) down to
/// `min_domain_ratio` × the extent; a success from a node with a radius widens it by (1 + alpha).
/// After a successful step the other tree steps toward the new node, in equal steps of at most
/// `range`, until one fails or the trees meet.
///
/// The samples are uniform over the tree's sampling domain (the states whose nearest node's radius
/// holds them), drawn in one of two exact ways, whichever drops fewer: uniform samples of the space
/// that fall outside are dropped (one nearest-neighbour query each, no check), or a node is picked
/// with probability proportional to its ball's volume and a point drawn uniformly in that ball,
/// dropped unless that node is its nearest and it lies within the bounds. A tree in a pocket —
/// one node, its radius at the smallest, a ball 1/10,000 of the Panda's joint space — then steps
/// at the rate its checks allow instead of one step per 10,000 samples.
/// Repeatable when the space's samplers and the planner's generator (SetSeed) are seeded.
class DomainRRTConnect final : public ompl::base::Planner {
 public:
  explicit DomainRRTConnect(const ompl::base::SpaceInformationPtr& si);
  ~DomainRRTConnect() override;

  ompl::base::PlannerStatus solve(const ompl::base::PlannerTerminationCondition& ptc) override;
  void clear() override;
  void setup() override;
  void getPlannerData(ompl::base::PlannerData& data) const override;

  void setRange(double range) { range_ = range; }
  double getRange() const { return range_; }
  void SetSeed(std::uint_fast32_t seed) { rng_.setLocalSeed(seed); }
  /// The domain's first and smallest radius (× the space's extent) and how much a step's outcome
  /// moves it (the defaults: 0.3, 0.075, 1e-4). Before setup.
  void SetDomain(double first_ratio, double min_ratio, double alpha) {
    domain_ratio_ = first_ratio;
    min_domain_ratio_ = min_ratio;
    alpha_ = alpha;
  }

 private:
  struct Tree;
  struct Motion;
  void Measure();  // extent_ … balls_, from the space
  void FreeTrees();
  void NewTrees();  // empty ones
  Motion* Add(Tree* tree, const ompl::base::State* state, Motion* parent);
  Motion* Nearest(const Tree& tree, Motion* query) const;  // the tree's node nearest to query's state
  // The sampling domain's ball volumes, node by node (a Fenwick tree over the nodes' weights).
  double Weight(double radius) const;
  void SetRadius(Tree* tree, Motion* m, double radius);
  void Reweigh(Tree* tree) const;  // every weight again (bounds the sums' rounding)
  Motion* Pick(const Tree& tree);  // a node, with probability proportional to its weight
  bool PickFromBalls(const Tree& tree) const;
  // A point drawn uniformly in m's ball into `out`, false when it leaves the bounds (or, on a
  // joint that turns, wraps onto itself); *length its distance from m.
  bool SampleInBall(const Motion* m, ompl::base::State* out, double* length);

  double range_{0.0};               // 0: setup picks 0.2 × the space's extent, as OMPL's planners do
  double domain_ratio_{0.3};        // a node's first sampling radius after a failed step, × the space's extent
  double min_domain_ratio_{0.075};  // its smallest, × the space's extent
  double alpha_{1e-4};              // how much a step's outcome moves a radius
  // Set by solve: the space's extent (a radius that holds it holds every state), the first radius,
  // the dimension, and log(box volume / volume of a ball of the first radius); balls need a space
  // of real vectors.
  double extent_{0.0};
  double first_radius_{0.0};
  int dimension_{0};
  double log_box_over_ball_{0.0};
  bool balls_{false};
  ompl::RNG rng_;
  std::vector<double> direction_;
  Tree* start_{nullptr};
  Tree* goal_{nullptr};
};

}  // namespace clearance::planning::internal
