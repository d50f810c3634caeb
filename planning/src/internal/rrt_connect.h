#pragma once

#include <ompl/base/Planner.h>

namespace clearance::planning::internal {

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
/// A dropped sample costs one nearest-neighbour query and no check. The planner draws only from
/// the space's sampler, so a seeded space makes it repeatable.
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

 private:
  struct Tree;
  struct Motion;
  void FreeTrees();
  void NewTrees();  // empty ones
  Motion* Add(Tree* tree, const ompl::base::State* state, Motion* parent);

  double range_{0.0};               // 0: setup picks 0.2 × the space's extent, as OMPL's planners do
  double domain_ratio_{0.3};        // a node's first sampling radius after a failed step, × the space's extent
  double min_domain_ratio_{0.075};  // its smallest, × the space's extent
  double alpha_{1e-4};              // how much a step's outcome moves a radius
  Tree* start_{nullptr};
  Tree* goal_{nullptr};
};

}  // namespace clearance::planning::internal
