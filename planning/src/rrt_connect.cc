#include "internal/rrt_connect.h"

#include <ompl/base/PlannerData.h>
#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/datastructures/NearestNeighbors.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/tools/config/SelfConfig.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <vector>

namespace clearance::planning::internal {
namespace ob = ompl::base;

struct DomainRRTConnect::Motion {
  ob::State* state{nullptr};
  Motion* parent{nullptr};
  double radius{std::numeric_limits<double>::infinity()};  // sampling domain; ∞ until a step from it fails
};

struct DomainRRTConnect::Tree {
  std::unique_ptr<ompl::NearestNeighbors<Motion*>> nodes;
  std::vector<Motion*> owned;
  bool is_start{false};
};

DomainRRTConnect::DomainRRTConnect(const ob::SpaceInformationPtr& si) : ob::Planner(si, "RRTConnect") {
  specs_.recognizedGoal = ob::GOAL_SAMPLEABLE_REGION;
  specs_.directed = true;
  declareParam<double>("range", this, &DomainRRTConnect::setRange, &DomainRRTConnect::getRange, "0.:1.:10000.");
}

DomainRRTConnect::~DomainRRTConnect() { FreeTrees(); }

void DomainRRTConnect::FreeTrees() {
  for (Tree* tree : {start_, goal_}) {
    if (tree == nullptr) continue;
    for (Motion* m : tree->owned) {
      si_->freeState(m->state);
      delete m;
    }
    delete tree;
  }
  start_ = goal_ = nullptr;
}

void DomainRRTConnect::NewTrees() {
  FreeTrees();
  start_ = new Tree;
  goal_ = new Tree;
  start_->is_start = true;
  for (Tree* tree : {start_, goal_}) {
    tree->nodes.reset(ompl::tools::SelfConfig::getDefaultNearestNeighbors<Motion*>(this));
    tree->nodes->setDistanceFunction(
        [this](const Motion* a, const Motion* b) { return si_->distance(a->state, b->state); });
  }
}

void DomainRRTConnect::clear() {
  Planner::clear();  // forgets the start and goal states given so far: the trees go with them
  NewTrees();
}

void DomainRRTConnect::setup() {
  Planner::setup();
  ompl::tools::SelfConfig config(si_, getName());
  config.configurePlannerRange(range_);  // 0 → 0.2 × the space's extent
  NewTrees();
}

DomainRRTConnect::Motion* DomainRRTConnect::Add(Tree* tree, const ob::State* state, Motion* parent) {
  auto* m = new Motion;
  m->state = si_->cloneState(state);
  m->parent = parent;
  tree->owned.push_back(m);
  tree->nodes->add(m);
  return m;
}

ob::PlannerStatus DomainRRTConnect::solve(const ob::PlannerTerminationCondition& ptc) {
  checkValidity();
  if (start_ == nullptr) NewTrees();
  auto* goal = dynamic_cast<ob::GoalSampleableRegion*>(pdef_->getGoal().get());
  if (goal == nullptr) return ob::PlannerStatus::UNRECOGNIZED_GOAL_TYPE;
  while (const ob::State* s = pis_.nextStart()) Add(start_, s, nullptr);
  if (start_->nodes->size() == 0) return ob::PlannerStatus::INVALID_START;
  if (goal_->nodes->size() == 0) {
    if (const ob::State* g = pis_.nextGoal(ptc)) Add(goal_, g, nullptr);
  }
  if (goal_->nodes->size() == 0) return ob::PlannerStatus::INVALID_GOAL;
  ob::StateSamplerPtr sampler = si_->allocStateSampler();

  const double extent = si_->getMaximumExtent();
  const double first_radius = domain_ratio_ * extent;
  const double min_radius = min_domain_ratio_ * extent;
  ob::State* sample = si_->allocState();
  ob::State* step = si_->allocState();
  auto scratch = std::make_unique<Motion>();
  scratch->state = sample;
  // A motion from a node of `tree` to a state, checked in the direction the path will run.
  auto motion_valid = [this](const Tree* tree, const ob::State* from_tree, const ob::State* to) {
    return tree->is_start ? si_->checkMotion(from_tree, to) : si_->checkMotion(to, from_tree);
  };
  std::pair<Motion*, Motion*> met{nullptr, nullptr};  // a start-tree node and a goal-tree node joined

  // The straight motion first: many problems need nothing else.
  Motion* s0 = start_->owned.front();
  Motion* g0 = goal_->owned.front();
  if (si_->checkMotion(s0->state, g0->state)) met = {s0, g0};

  Tree* grow = goal_;  // the start's tree grows first
  while (met.first == nullptr && !ptc()) {
    // Alternate, but a tree with fewer than half the other's nodes grows again.
    Tree* other = grow == start_ ? goal_ : start_;
    if (other->nodes->size() <= 2 * grow->nodes->size()) std::swap(grow, other);
    if (pis_.haveMoreGoalStates() && goal_->nodes->size() < start_->nodes->size() / 2 + 1) {
      if (const ob::State* g = pis_.nextGoal()) Add(goal_, g, nullptr);
    }

    sampler->sampleUniform(sample);
    Motion* near = grow->nodes->nearest(scratch.get());
    const double d = si_->distance(near->state, sample);
    if (d > near->radius) continue;  // outside that node's domain: no check spent
    const ob::State* target = sample;
    if (d > range_) {
      si_->getStateSpace()->interpolate(near->state, sample, range_ / d, step);
      target = step;
    }
    if (!motion_valid(grow, near->state, target)) {
      near->radius = std::isinf(near->radius) ? first_radius : std::max(near->radius * (1.0 - alpha_), min_radius);
      continue;
    }
    if (!std::isinf(near->radius)) near->radius *= 1.0 + alpha_;
    Motion* added = Add(grow, target, near);

    // Connect: the other tree steps toward the new node, each step at most `range`.
    Motion* from = other->nodes->nearest(added);
    const double gap = si_->distance(from->state, added->state);
    const int steps = std::max(1, static_cast<int>(std::ceil(gap / range_)));
    for (int k = 1; k <= steps && !ptc(); ++k) {
      const bool last = k == steps;
      if (!last) si_->getStateSpace()->interpolate(from->state, added->state, 1.0 / (steps - k + 1), step);
      const ob::State* to = last ? added->state : step;
      if (!motion_valid(other, from->state, to)) break;
      if (last) {
        met = grow == start_ ? std::make_pair(added, from) : std::make_pair(from, added);
        break;
      }
      from = Add(other, to, from);
    }
  }
  si_->freeState(sample);
  si_->freeState(step);
  scratch->state = nullptr;
  if (met.first == nullptr) return ob::PlannerStatus::TIMEOUT;

  std::vector<const ob::State*> states;
  for (const Motion* m = met.first; m != nullptr; m = m->parent) states.push_back(m->state);
  std::reverse(states.begin(), states.end());
  for (const Motion* m = met.second; m != nullptr; m = m->parent) states.push_back(m->state);
  auto path = std::make_shared<ompl::geometric::PathGeometric>(si_);
  for (const ob::State* s : states) path->append(s);
  pdef_->addSolutionPath(path, false, 0.0, getName());
  return ob::PlannerStatus::EXACT_SOLUTION;
}

void DomainRRTConnect::getPlannerData(ob::PlannerData& data) const {
  Planner::getPlannerData(data);
  for (const Tree* tree : {start_, goal_}) {
    if (tree == nullptr) continue;
    for (const Motion* m : tree->owned) {
      if (m->parent == nullptr) {
        if (tree->is_start) {
          data.addStartVertex(ob::PlannerDataVertex(m->state, 1));
        } else {
          data.addGoalVertex(ob::PlannerDataVertex(m->state, 2));
        }
      } else if (tree->is_start) {
        data.addEdge(ob::PlannerDataVertex(m->parent->state, 1), ob::PlannerDataVertex(m->state, 1));
      } else {
        data.addEdge(ob::PlannerDataVertex(m->state, 2), ob::PlannerDataVertex(m->parent->state, 2));
      }
    }
  }
}

}  // namespace clearance::planning::internal
