#include "internal/rrt_connect.h"

#include "internal/joint_nearest.h"

#include <ompl/base/PlannerData.h>
#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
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
  size_t index{0};                                         // in its tree's `owned`
};

struct DomainRRTConnect::Tree {
  // The nodes' nearest-neighbour search: a scan of their joint values when the space is one of
  // joints (JointMetric), else OMPL's default structure.
  std::unique_ptr<JointNearest<Motion*>> joints;
  std::unique_ptr<ompl::NearestNeighbors<Motion*>> nodes;
  std::vector<Motion*> owned;
  bool is_start{false};
  // Fenwick sums of the nodes' weights (sums[k] holds the weights of nodes (k − lowbit(k), k],
  // 1-based), their total, and the changes since they were last summed afresh.
  std::vector<double> sums{0.0};
  double total{0.0};
  size_t changes{0};
};

namespace {
const double* Values(const ob::State* s) { return s->as<ob::RealVectorStateSpace::StateType>()->values; }
size_t LowBit(size_t k) { return k & (~k + 1); }
double Prefix(const std::vector<double>& sums, size_t k) {
  double s = 0.0;
  for (; k > 0; k -= LowBit(k)) s += sums[k];
  return s;
}
}  // namespace

double DomainRRTConnect::Weight(double radius) const {
  // A ball's volume over that of a ball of the first radius. A node without a radius samples the
  // whole space: a ball of the extent holds every state of it.
  return std::pow(std::min(radius, extent_) / first_radius_, dimension_);
}

void DomainRRTConnect::SetRadius(Tree* tree, Motion* m, double radius) {
  const double change = Weight(radius) - Weight(m->radius);
  m->radius = radius;
  if (++tree->changes > 4 * tree->owned.size() + 256) {
    Reweigh(tree);
    return;
  }
  for (size_t k = m->index + 1; k < tree->sums.size(); k += LowBit(k)) tree->sums[k] += change;
  tree->total += change;
}

void DomainRRTConnect::Reweigh(Tree* tree) const {
  const size_t n = tree->owned.size();
  tree->sums.assign(n + 1, 0.0);
  tree->total = 0.0;
  for (size_t k = 1; k <= n; ++k) {
    const double w = Weight(tree->owned[k - 1]->radius);
    tree->total += w;
    tree->sums[k] += w;
    if (const size_t up = k + LowBit(k); up <= n) tree->sums[up] += tree->sums[k];
  }
  tree->changes = 0;
}

DomainRRTConnect::Motion* DomainRRTConnect::Pick(const Tree& tree) {
  // The node whose share of the running sum holds a uniform draw below the total.
  double rest = rng_.uniform01() * tree.total;
  const size_t n = tree.owned.size();
  size_t at = 0;
  size_t step = 1;
  while (2 * step <= n) step *= 2;
  for (; step > 0; step /= 2) {
    if (at + step <= n && tree.sums[at + step] <= rest) {
      at += step;
      rest -= tree.sums[at];
    }
  }
  return tree.owned[std::min(at, n - 1)];
}

bool DomainRRTConnect::PickFromBalls(const Tree& tree) const {
  // Uniform samples are kept at the rate vol(domain) / vol(box), samples from the balls at
  // vol(domain) / Σ vol(ball): the balls when their volumes add up to less than the box.
  return balls_ && std::log(tree.total) < log_box_over_ball_;
}

bool DomainRRTConnect::SampleInBall(const Motion* m, ob::State* out, double* length) {
  // A uniform direction (normalised Gaussian) at a radius r·u^(1/n).
  double squared = 0.0;
  for (double& g : direction_) {
    g = rng_.gaussian01();
    squared += g * g;
  }
  if (!(squared > 0.0)) return false;
  *length = std::min(m->radius, extent_) * std::pow(rng_.uniform01(), 1.0 / dimension_);
  const double scale = *length / std::sqrt(squared);
  const double* from = Values(m->state);
  double* to = out->as<ob::RealVectorStateSpace::StateType>()->values;
  for (int j = 0; j < dimension_; ++j) to[j] = from[j] + scale * direction_[j];
  if (!si_->satisfiesBounds(out)) return false;
  si_->enforceBounds(out);  // a joint that turns all the way: into its turn
  return true;
}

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
  const auto* metric = dynamic_cast<const JointMetric*>(si_->getStateSpace().get());
  for (Tree* tree : {start_, goal_}) {
    if (metric != nullptr) {
      tree->joints = std::make_unique<JointNearest<Motion*>>(metric->turns());
      continue;
    }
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
  Measure();
  NewTrees();
}

void DomainRRTConnect::Measure() {
  extent_ = si_->getMaximumExtent();
  first_radius_ = domain_ratio_ * extent_;
  const ob::StateSpacePtr& space = si_->getStateSpace();
  dimension_ = static_cast<int>(space->getDimension());
  direction_.assign(dimension_, 0.0);
  balls_ = false;
  if (space->getType() != ob::STATE_SPACE_REAL_VECTOR || dimension_ < 1 || !(first_radius_ > 0.0) ||
      !std::isfinite(extent_)) {
    return;
  }
  // log vol(box) − log vol(ball of the first radius), the ball's being π^(n/2) rⁿ / Γ(n/2 + 1).
  const ob::RealVectorBounds& bounds = space->as<ob::RealVectorStateSpace>()->getBounds();
  const double n = dimension_;
  double log_box = 0.0;
  for (int j = 0; j < dimension_; ++j) log_box += std::log(bounds.high[j] - bounds.low[j]);
  const double log_ball = 0.5 * n * std::log(M_PI) - std::lgamma(0.5 * n + 1.0) + n * std::log(first_radius_);
  log_box_over_ball_ = log_box - log_ball;
  balls_ = std::isfinite(log_box_over_ball_);
}

DomainRRTConnect::Motion* DomainRRTConnect::Nearest(const Tree& tree, Motion* query) const {
  return tree.joints != nullptr ? tree.joints->Nearest(Values(query->state)) : tree.nodes->nearest(query);
}

DomainRRTConnect::Motion* DomainRRTConnect::Add(Tree* tree, const ob::State* state, Motion* parent) {
  auto* m = new Motion;
  m->state = si_->cloneState(state);
  m->parent = parent;
  m->index = tree->owned.size();
  tree->owned.push_back(m);
  if (tree->joints != nullptr) {
    tree->joints->Add(Values(m->state), m);
  } else {
    tree->nodes->add(m);
  }
  // The new Fenwick entry sums the weights of nodes (k − lowbit(k), k]: its own and those before.
  const size_t k = tree->owned.size();
  const double w = Weight(m->radius);
  tree->sums.push_back(w + Prefix(tree->sums, k - 1) - Prefix(tree->sums, k - LowBit(k)));
  tree->total += w;
  return m;
}

ob::PlannerStatus DomainRRTConnect::solve(const ob::PlannerTerminationCondition& ptc) {
  checkValidity();
  if (!(extent_ > 0.0)) Measure();
  if (start_ == nullptr) NewTrees();
  auto* goal = dynamic_cast<ob::GoalSampleableRegion*>(pdef_->getGoal().get());
  if (goal == nullptr) return ob::PlannerStatus::UNRECOGNIZED_GOAL_TYPE;
  while (const ob::State* s = pis_.nextStart()) Add(start_, s, nullptr);
  if (start_->owned.size() == 0) return ob::PlannerStatus::INVALID_START;
  if (goal_->owned.size() == 0) {
    if (const ob::State* g = pis_.nextGoal(ptc)) Add(goal_, g, nullptr);
  }
  if (goal_->owned.size() == 0) return ob::PlannerStatus::INVALID_GOAL;
  ob::StateSamplerPtr sampler = si_->allocStateSampler();
  const double min_radius = min_domain_ratio_ * extent_;
  ob::State* sample = si_->allocState();
  ob::State* step = si_->allocState();
  auto scratch = std::make_unique<Motion>();
  scratch->state = sample;
  // A motion from a node of `tree` to a state, checked in the direction the path will run (the
  // state's validity too: OMPL's checkMotion takes its first state as valid).
  const auto* nodes = dynamic_cast<const NodeMotionValidator*>(si_->getMotionValidator().get());
  auto motion_valid = [this, nodes](const Tree* tree, const ob::State* from_tree, const ob::State* to) {
    if (nodes != nullptr) {
      return tree->is_start ? nodes->CheckMotionFromNode(from_tree, to, true)
                            : nodes->CheckMotionFromNode(to, from_tree, false);
    }
    return tree->is_start ? si_->checkMotion(from_tree, to) : si_->isValid(to) && si_->checkMotion(to, from_tree);
  };
  std::pair<Motion*, Motion*> met{nullptr, nullptr};  // a start-tree node and a goal-tree node joined

  // The straight motion first: many problems need nothing else.
  Motion* s0 = start_->owned.front();
  Motion* g0 = goal_->owned.front();
  if (si_->checkMotion(s0->state, g0->state)) met = {s0, g0};

  Tree* grow = goal_;  // the start's tree grows first
  // The clock is read after every check, and every 64 dropped samples (a few microseconds).
  bool checked = true;
  for (unsigned iteration = 0; met.first == nullptr; ++iteration) {
    if ((checked || iteration % 64 == 0) && ptc()) break;
    checked = false;
    // Alternate, but a tree with fewer than half the other's nodes grows again.
    Tree* other = grow == start_ ? goal_ : start_;
    if (other->owned.size() <= 2 * grow->owned.size()) std::swap(grow, other);
    if (pis_.haveMoreGoalStates() && goal_->owned.size() < start_->owned.size() / 2 + 1) {
      if (const ob::State* g = pis_.nextGoal()) Add(goal_, g, nullptr);
    }

    Motion* near = nullptr;
    double d = 0.0;
    if (PickFromBalls(*grow)) {
      Motion* picked = Pick(*grow);
      double length = 0.0;
      if (!SampleInBall(picked, sample, &length)) continue;
      near = picked;
      d = si_->distance(picked->state, sample);
      // A turn wrapped onto itself, or another node's domain: drawn there too often. (The scan
      // stops at the first nearer node it finds.)
      if (d < length * (1.0 - 1e-9)) continue;
      if (grow->joints != nullptr ? grow->joints->AnyNearer(Values(sample), d, picked->index)
                                  : Nearest(*grow, scratch.get()) != picked) {
        continue;
      }
    } else {
      sampler->sampleUniform(sample);
      near = Nearest(*grow, scratch.get());
      d = si_->distance(near->state, sample);
    }
    if (d > near->radius) continue;  // outside that node's domain: no check spent
    checked = true;
    const ob::State* target = sample;
    if (d > range_) {
      si_->getStateSpace()->interpolate(near->state, sample, range_ / d, step);
      target = step;
    }
    if (!motion_valid(grow, near->state, target)) {
      SetRadius(grow, near,
                std::isinf(near->radius) ? first_radius_ : std::max(near->radius * (1.0 - alpha_), min_radius));
      continue;
    }
    if (!std::isinf(near->radius)) SetRadius(grow, near, near->radius * (1.0 + alpha_));
    Motion* added = Add(grow, target, near);

    // Connect: the other tree steps toward the new node, each step at most `range`.
    Motion* from = Nearest(*other, added);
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
