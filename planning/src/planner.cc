#include "clearance/planning/planner.h"

#include "internal/joint_nearest.h"
#include "internal/rrt_connect.h"

#include <ompl/base/MotionValidator.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/informedtrees/BITstar.h>
#include <ompl/geometric/planners/kpiece/KPIECE1.h>
#include <ompl/geometric/planners/prm/LazyPRM.h>
#include <ompl/geometric/planners/prm/PRM.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <utility>

namespace clearance::planning {
namespace ob = ompl::base;
namespace og = ompl::geometric;

const char* PlanCodeName(PlanCode code) {
  switch (code) {
    case PlanCode::kSuccess:
      return "SUCCESS";
    case PlanCode::kPlanningFailed:
      return "PLANNING_FAILED";
    case PlanCode::kTimedOut:
      return "TIMED_OUT";
    case PlanCode::kStartStateInCollision:
      return "START_STATE_IN_COLLISION";
    case PlanCode::kGoalInCollision:
      return "GOAL_IN_COLLISION";
    case PlanCode::kInvalidRobotState:
      return "INVALID_ROBOT_STATE";
    case PlanCode::kInvalidMotionPlan:
      return "INVALID_MOTION_PLAN";
  }
  return "PLANNING_FAILED";
}

double DefaultRange(const RobotChecker& checker) { return checker.JointLengthForTravel(kDefaultEdgeTravelM); }

Span<const char* const> PlannerNames() {
  static const char* const kPlanners[] = {"RRTConnect", "RRTConnectOMPL", "RRTstar", "PRM",
                                          "LazyPRM",    "BITstar",        "KPIECE1"};
  return kPlanners;
}

std::string PlannerNameList() {
  std::string list;
  for (const char* p : PlannerNames()) list += (list.empty() ? "" : ", ") + std::string(p);
  return list;
}

Status PlanRequest::Validate(const RobotModel& model) const {
  if (!(time_limit_s > 0.0) || !std::isfinite(time_limit_s)) return InvalidArgument("time_limit_s must be > 0");
  if (!(velocity_scale > 0.0 && velocity_scale <= 1.0)) return InvalidArgument("velocity_scale must be in (0, 1]");
  if (!(range >= 0.0) || !std::isfinite(range)) return InvalidArgument("range must be finite and >= 0");
  if (!(preferred_margin_m >= 0.0) || !std::isfinite(preferred_margin_m)) {
    return InvalidArgument("preferred_margin_m must be finite and >= 0");
  }
  if (!(preferred_fraction > 0.0 && preferred_fraction < 1.0))
    return InvalidArgument("preferred_fraction must be in (0, 1)");
  bool known = false;
  for (const char* p : PlannerNames()) known |= planner == p;
  if (!known) return InvalidArgument("unknown planner '" + planner + "' (" + PlannerNameList() + ")");
  if (seed != 0 && (planner == "PRM" || planner == "BITstar" || planner == "KPIECE1")) {
    return InvalidArgument("seed: planner " + planner +
                           " cannot be seeded (PRM grows its roadmap on a thread of its own; BITstar and KPIECE1 "
                           "keep random generators out of reach); RRTConnect, RRTConnectOMPL, RRTstar and LazyPRM can");
  }
  return Status::Ok();
}

namespace {

// OMPL may call the checkers from its own threads (PRM grows its roadmap in one).
struct Shared {
  std::shared_ptr<const RobotChecker> checker;
  std::mutex mutex;
  std::vector<std::unique_ptr<RobotChecker::Scratch>> scratches;
  std::atomic<size_t> checks{0};
  const uint64_t id = NextId();  // unique per planning call, unlike an address that may be reused
  static uint64_t NextId() {
    static std::atomic<uint64_t> next{1};
    return next++;
  }
  // One scratch per OMPL thread, found without locking after the first call.
  RobotChecker::Scratch* Scratch() {
    thread_local uint64_t owner = 0;
    thread_local RobotChecker::Scratch* cached = nullptr;
    if (owner != id) {
      std::lock_guard<std::mutex> lock(mutex);
      scratches.push_back(checker->NewScratch());
      cached = scratches.back().get();
      owner = id;
    }
    return cached;
  }
};

const double* Values(const ob::State* s) { return s->as<ob::RealVectorStateSpace::StateType>()->values; }

// The robot's joint space: continuous joints wrap (their distance and interpolation go the short
// way round, their values stay in [-π, π]); the others are bounded coordinates.
// The k-th generator seed of a request seeded with `seed`: SplitMix64 of the pair, never 0 (OMPL
// reads a 0 seed as "pick one").
std::uint_fast32_t DerivedSeed(uint64_t seed, uint64_t k) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (k + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<std::uint_fast32_t>(z & 0x7fffffffu) | 1u;
}

// OMPL's uniform sampler with its generator seeded.
class SeededSampler final : public ob::RealVectorStateSampler {
 public:
  SeededSampler(const ob::StateSpace* space, std::uint_fast32_t seed) : ob::RealVectorStateSampler(space) {
    rng_.setLocalSeed(seed);
  }
};

// A planner or simplifier whose own generator is seeded (OMPL keeps it in a protected `rng_`).
template <typename Base>
class Seeded final : public Base {
 public:
  Seeded(const ob::SpaceInformationPtr& si, std::uint_fast32_t seed) : Base(si) { this->rng_.setLocalSeed(seed); }
};

// The planners' joint space; its metric is the one JointNearest scans (our RRT-Connect's trees).
class JointSpace final : public ob::RealVectorStateSpace, public internal::JointMetric {
 public:
  explicit JointSpace(const RobotModel& model, uint64_t seed = 0)
      : ob::RealVectorStateSpace(model.num_joints()), seed_(seed) {
    ob::RealVectorBounds bounds(model.num_joints());
    for (int j = 0; j < model.num_joints(); ++j) {
      bounds.setLow(j, model.joints()[j].lower);
      bounds.setHigh(j, model.joints()[j].upper);
      wrap_.push_back(model.joints()[j].bounded() ? 0 : 1);
    }
    setBounds(bounds);
  }
  // With a seed, the samplers the planners ask for draw from generators derived from it, in the
  // order they are asked for (one planning call asks from one thread, but PRM, which is refused).
  ob::StateSamplerPtr allocDefaultStateSampler() const override {
    if (seed_ == 0) return ob::RealVectorStateSpace::allocDefaultStateSampler();
    return std::make_shared<SeededSampler>(this, DerivedSeed(seed_, samplers_++));
  }
  // The k-th seed for the planning call's own generators (planner, simplifier, detours), apart
  // from the samplers'.
  std::uint_fast32_t NextSeed() const { return DerivedSeed(seed_ ^ 0x5DEECE66Dull, others_++); }
  uint64_t seed() const { return seed_; }
  // OMPL's nearest-neighbour structures call this more than anything else (a fifth of a Fetch
  // search before our RRT-Connect scanned its trees itself): no library call for the continuous
  // joints' turns.
  double distance(const ob::State* a, const ob::State* b) const override {
    const double* x = Values(a);
    const double* y = Values(b);
    double d2 = 0.0;
    for (size_t j = 0; j < wrap_.size(); ++j) {
      double d = y[j] - x[j];
      if (wrap_[j]) d = WrapAngle(d);
      d2 += d * d;
    }
    return std::sqrt(d2);
  }
  void interpolate(const ob::State* from, const ob::State* to, double t, ob::State* state) const override {
    const double* x = Values(from);
    const double* y = Values(to);
    double* out = state->as<StateType>()->values;
    for (size_t j = 0; j < wrap_.size(); ++j) {
      out[j] = wrap_[j] ? WrapAngle(x[j] + t * WrapAngle(y[j] - x[j])) : x[j] + t * (y[j] - x[j]);
    }
  }
  void enforceBounds(ob::State* state) const override {
    double* v = state->as<StateType>()->values;
    for (size_t j = 0; j < wrap_.size(); ++j) {
      v[j] = wrap_[j] ? WrapAngle(v[j]) : std::clamp(v[j], bounds_.low[j], bounds_.high[j]);
    }
  }
  bool satisfiesBounds(const ob::State* state) const override {
    const double* v = Values(state);
    for (size_t j = 0; j < wrap_.size(); ++j) {
      if (!wrap_[j] && (v[j] < bounds_.low[j] - std::numeric_limits<double>::epsilon() ||
                        v[j] > bounds_.high[j] + std::numeric_limits<double>::epsilon())) {
        return false;
      }
    }
    return true;
  }
  const std::vector<unsigned char>& turns() const override { return wrap_; }
  bool wraps() const { return std::find(wrap_.begin(), wrap_.end(), 1) != wrap_.end(); }
  // b's continuous joints within π of a's: the motion OMPL means from a to b.
  const double* Toward(const double* a, const double* b, std::vector<double>* buffer) const {
    if (!wraps()) return b;
    buffer->assign(b, b + wrap_.size());
    for (size_t j = 0; j < wrap_.size(); ++j) {
      if (wrap_[j]) (*buffer)[j] = a[j] + WrapAngle(b[j] - a[j]);
    }
    return buffer->data();
  }

 private:
  std::vector<unsigned char> wrap_;  // per joint: continuous (bytes, not bits: distance() reads them most)
  uint64_t seed_;
  mutable std::atomic<uint64_t> samplers_{0};
  mutable std::atomic<uint64_t> others_{0};
};

// The space's seed for the next generator, or 0 (unseeded).
std::uint_fast32_t NextSeed(const ob::SpaceInformationPtr& si) {
  const JointSpace& space = *si->getStateSpace()->as<JointSpace>();
  return space.seed() == 0 ? 0 : space.NextSeed();
}

// OMPL's simplifier, its generator seeded when the space is.
std::unique_ptr<og::PathSimplifier> MakeSimplifier(const ob::SpaceInformationPtr& si) {
  const std::uint_fast32_t seed = NextSeed(si);
  if (seed == 0) return std::make_unique<og::PathSimplifier>(si);
  return std::make_unique<Seeded<og::PathSimplifier>>(si, seed);
}

class Validity final : public ob::StateValidityChecker {
 public:
  Validity(const ob::SpaceInformationPtr& si, Shared* shared) : ob::StateValidityChecker(si), shared_(shared) {}
  bool isValid(const ob::State* s) const override {
    ++shared_->checks;
    return shared_->checker->IsValid(Values(s), shared_->Scratch());
  }
  double clearance(const ob::State* s) const override {
    ++shared_->checks;
    return shared_->checker->CheckState(Values(s), shared_->Scratch()).min_clearance_m;
  }

 private:
  Shared* shared_;
};

class Motion final : public ob::MotionValidator, public internal::NodeMotionValidator {
 public:
  Motion(const ob::SpaceInformationPtr& si, Shared* shared, bool certified)
      : ob::MotionValidator(si), shared_(shared), certified_(certified) {}
  // OMPL's convention takes a as valid; the certified check makes sure of both ends.
  bool checkMotion(const ob::State* a, const ob::State* b) const override {
    return Check(a, b, RobotChecker::KnownValid::kNeither);
  }
  bool CheckMotionFromNode(const ob::State* a, const ob::State* b, bool a_is_node) const override {
    return Check(a, b, a_is_node ? RobotChecker::KnownValid::kA : RobotChecker::KnownValid::kB);
  }
  bool checkMotion(const ob::State* a, const ob::State* b, std::pair<ob::State*, double>& last) const override {
    const MotionReport r = shared_->checker->CheckMotionDiscrete(
        Values(a), Space().Toward(Values(a), Values(b), &toward_), shared_->Scratch());
    shared_->checks += r.states_checked;
    if (!r.valid) {
      last.second = r.last_valid_fraction;
      if (last.first != nullptr) si_->getStateSpace()->interpolate(a, b, r.last_valid_fraction, last.first);
      invalid_++;
      return false;
    }
    valid_++;
    return true;
  }

 private:
  bool Check(const ob::State* a, const ob::State* b, RobotChecker::KnownValid known) const {
    const double* to = Space().Toward(Values(a), Values(b), &toward_);
    const RobotChecker& checker = *shared_->checker;
    MotionReport r;
    const bool check_a = known == RobotChecker::KnownValid::kB;  // the discrete check takes a as valid
    if (certified_) {
      r = checker.CheckMotionCertified(Values(a), to, shared_->Scratch(), known);
    } else if (!check_a || checker.IsValid(Values(a), shared_->Scratch())) {
      r = checker.CheckMotionDiscrete(Values(a), to, shared_->Scratch());
      r.states_checked += check_a;
    } else {
      r.states_checked = 1;
    }
    shared_->checks += r.states_checked;
    (r.valid ? valid_ : invalid_)++;
    return r.valid;
  }
  const JointSpace& Space() const { return *si_->getStateSpace()->as<JointSpace>(); }
  Shared* shared_;
  bool certified_;
  // One per validator; OMPL calls a validator from one thread (PRM's roadmap thread has its own
  // space information and validator here).
  mutable std::vector<double> toward_;
};

ob::PlannerPtr MakePlanner(const std::string& name, const ob::SpaceInformationPtr& si) {
  // Ours: RRT-Connect with a dynamic sampling domain.
  if (name == "RRTConnect") {
    auto planner = std::make_shared<internal::DomainRRTConnect>(si);
    if (const std::uint_fast32_t seed = NextSeed(si); seed != 0) planner->SetSeed(seed);
    return planner;
  }
  // Seeded: the planners that keep a generator of their own get it seeded; LazyPRM draws only
  // from the space's (seeded) samplers. Validate refuses a seed for the others.
  if (const std::uint_fast32_t seed = NextSeed(si); seed != 0) {
    if (name == "RRTstar") return std::make_shared<Seeded<og::RRTstar>>(si, seed);
    if (name == "LazyPRM") return std::make_shared<og::LazyPRM>(si);
    return std::make_shared<Seeded<og::RRTConnect>>(si, seed);  // RRTConnectOMPL
  }
  if (name == "RRTstar") return std::make_shared<og::RRTstar>(si);
  if (name == "PRM") return std::make_shared<og::PRM>(si);
  if (name == "LazyPRM") return std::make_shared<og::LazyPRM>(si);
  // Named as OMPL names its default (k-nearest) variant, which it otherwise renames, warning on
  // every construction.
  if (name == "BITstar") {
    auto bit = std::make_shared<og::BITstar>(si, "kBITstar");
    // No graph pruning: a prune removes samples one by one from OMPL's GNAT, which rebuilds itself
    // as they go, all in one step between two looks at the termination condition — 80–450 ms on
    // the 2 cm room, so that 3 of 8 one-second searches ran 1.08–1.45 s. Unpruned, 8 of 8 ended
    // within 1.006 s with paths as short (clearance-bench deadlines).
    bit->setPruning(false);
    return bit;
  }
  if (name == "KPIECE1") return std::make_shared<og::KPIECE1>(si);
  return std::make_shared<og::RRTConnect>(si);  // RRTConnectOMPL
}

double Ms(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// A way from a to b whose every motion passes the discrete check (RRTConnect with `range`, then
// OMPL's vertex reduction), within `time_s`: its states after a, up to and including b, or empty.
std::vector<std::vector<double>> DiscreteDetour(const ob::SpaceInformationPtr& planned, Shared* shared,
                                                const std::vector<double>& a, const std::vector<double>& b,
                                                double range, double time_s) {
  const ob::StateSpacePtr& space = planned->getStateSpace();
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker(std::make_shared<Validity>(si, shared));
  si->setMotionValidator(std::make_shared<Motion>(si, shared, /*certified=*/false));
  og::SimpleSetup setup(si);
  ob::ScopedState<> from(space), to(space);
  for (size_t j = 0; j < a.size(); ++j) {
    from[j] = a[j];
    to[j] = b[j];
  }
  setup.setStartAndGoalStates(from, to);
  const std::uint_fast32_t seed = NextSeed(planned);
  auto planner = seed == 0 ? std::make_shared<og::RRTConnect>(si) : std::make_shared<Seeded<og::RRTConnect>>(si, seed);
  if (range > 0.0 && std::isfinite(range)) planner->setRange(range);
  setup.setPlanner(planner);
  setup.setup();
  std::vector<std::vector<double>> via;
  try {
    if (setup.solve(time_s) != ob::PlannerStatus::EXACT_SOLUTION) return via;
  } catch (const std::exception&) {
    return via;
  }
  og::PathGeometric path = setup.getSolutionPath();
  MakeSimplifier(si)->reduceVertices(path);
  for (size_t i = 1; i < path.getStateCount(); ++i) {
    const double* v = Values(path.getState(i));
    via.emplace_back(v, v + a.size());
  }
  return via;
}

}  // namespace

double PathLength(const std::vector<std::vector<double>>& waypoints) {
  double length = 0.0;
  for (size_t i = 1; i < waypoints.size(); ++i) {
    double d = 0.0;
    for (size_t j = 0; j < waypoints[i].size(); ++j) {
      d += (waypoints[i][j] - waypoints[i - 1][j]) * (waypoints[i][j] - waypoints[i - 1][j]);
    }
    length += std::sqrt(d);
  }
  return length;
}

std::vector<double> TimeParameterize(const RobotModel& model, const std::vector<std::vector<double>>& waypoints,
                                     double velocity_scale) {
  std::vector<double> times(waypoints.size(), 0.0);
  for (size_t i = 1; i < waypoints.size(); ++i) {
    double dt = 0.0;
    for (int j = 0; j < model.num_joints(); ++j) {
      dt = std::max(
          dt, std::abs(waypoints[i][j] - waypoints[i - 1][j]) / (velocity_scale * model.joints()[j].max_velocity));
    }
    times[i] = times[i - 1] + dt;
  }
  return times;
}

namespace {
// LeastClearanceAlongPath's walk; with a deadline, stops (setting *expired) once it passes, looking
// every 64 states.
StateReport WalkPath(const RobotChecker& checker, const std::vector<std::vector<double>>& waypoints, double step,
                     std::vector<double>* at, const Deadline* deadline, bool* expired) {
  auto scratch = checker.NewScratch();
  size_t checked = 0;
  const int n = checker.model().num_joints();
  StateReport least;
  least.min_clearance_m = std::numeric_limits<float>::infinity();
  std::vector<double> q(n);
  for (size_t i = 1; i < waypoints.size(); ++i) {
    double longest = 0.0;
    for (int j = 0; j < n; ++j) longest = std::max(longest, std::abs(waypoints[i][j] - waypoints[i - 1][j]));
    const int steps = std::max(1, static_cast<int>(std::ceil(longest / step)));
    for (int s = 0; s <= steps; ++s) {
      for (int j = 0; j < n; ++j) q[j] = waypoints[i - 1][j] + (waypoints[i][j] - waypoints[i - 1][j]) * s / steps;
      if (deadline != nullptr && ++checked % 64 == 0 && deadline->Expired()) {
        *expired = true;
        return least;
      }
      const StateReport r = checker.CheckState(q.data(), scratch.get());
      if (r.min_clearance_m < least.min_clearance_m) {
        least = r;
        if (at != nullptr) *at = q;
      }
    }
  }
  return least;
}
}  // namespace

StateReport LeastClearanceAlongPath(const RobotChecker& checker, const std::vector<std::vector<double>>& waypoints,
                                    double step, std::vector<double>* at) {
  return WalkPath(checker, waypoints, step, at, nullptr, nullptr);
}

float MinClearanceAlongPath(const RobotChecker& checker, const std::vector<std::vector<double>>& waypoints,
                            double step) {
  return LeastClearanceAlongPath(checker, waypoints, step).min_clearance_m;
}

Expected<float> MinClearanceAlongPath(const RobotChecker& checker, const std::vector<std::vector<double>>& waypoints,
                                      double step, const Deadline& deadline, const std::string& what) {
  bool expired = false;
  const StateReport least = WalkPath(checker, waypoints, step, nullptr, &deadline, &expired);
  if (expired) return deadline.Check(what);
  return least.min_clearance_m;
}

bool EndpointJointsValid(const RobotModel& model, const PlanRequest& request, PlanResult* result) {
  for (const auto* q : {&request.start, &request.goal}) {
    if (Status s = model.CheckJoints(q->data(), static_cast<int>(q->size())); !s.ok()) {
      result->code = PlanCode::kInvalidRobotState;
      result->message = std::string(q == &request.start ? "start: " : "goal: ") + s.message();
      return false;
    }
  }
  return true;
}

namespace {

bool ResolveEach(const RobotChecker& checker, const PlanRequest& request, RobotChecker::Scratch* scratch,
                 SearchEnds* ends, PlanResult* result) {
  for (const bool start : {true, false}) {
    const std::vector<double>& q = start ? request.start : request.goal;
    std::vector<std::vector<double>>& escape = start ? ends->start_escape : ends->goal_escape;
    const StateReport report = checker.CheckState(q.data(), scratch);
    std::string why;
    if (report.valid()) {
      escape = {q};
      continue;
    }
    if (request.escape_endpoints && report.verdict == Verdict::kEnvironment) {
      const Status s = checker.Escape(q.data(), request.escape, scratch, &escape);
      if (s.ok()) {
        if (!start) std::reverse(escape.begin(), escape.end());  // goal's escape ends at the goal
        continue;
      }
      if (s.code() == StatusCode::kDeadlineExceeded) {
        result->code = PlanCode::kTimedOut;
        result->message = std::string("the budget ran out while leaving the ") + (start ? "start" : "goal");
        return false;
      }
      why = ", and it cannot be left: " + s.message();
    }
    result->code = start ? PlanCode::kStartStateInCollision : PlanCode::kGoalInCollision;
    result->message = std::string(start ? "the start" : "the goal") + " state is in collision" + why;
    return false;
  }
  return true;
}

}  // namespace

bool ResolveEnds(const RobotChecker& checker, const PlanRequest& request, RobotChecker::Scratch* scratch,
                 SearchEnds* ends, PlanResult* result) {
  // The endpoints' checks and escapes come out of the plan's budget, whoever calls.
  const Deadline until = request.deadline.Within(request.time_limit_s);
  const Deadline* const outer = scratch->deadline;
  scratch->deadline = &until;
  const bool ok = ResolveEach(checker, request, scratch, ends, result);
  scratch->deadline = outer;
  return ok;
}

void SearchEnds::Splice(std::vector<std::vector<double>> searched, PlanResult* result) const {
  std::vector<std::vector<double>>& w = result->waypoints;
  w.assign(start_escape.begin(), start_escape.end() - 1);
  w.insert(w.end(), searched.begin(), searched.end());
  w.insert(w.end(), goal_escape.begin() + 1, goal_escape.end());
  result->start_escape = start_escape.size() - 1;
  result->goal_escape = goal_escape.size() - 1;
}

PlanResult Plan(std::shared_ptr<const RobotChecker> checker, const PlanRequest& request) {
  const auto t0 = std::chrono::steady_clock::now();
  PlanResult result;
  const RobotModel& model = checker->model();
  if (Status s = request.Validate(model); !s.ok()) {
    result.code = PlanCode::kPlanningFailed;
    result.message = s.message();
    return result;
  }
  if (!EndpointJointsValid(model, request, &result)) return result;
  if (request.certified_motions && !checker->can_certify()) {
    result.message = "certified motions need an environment that reports clearances";
    return result;
  }
  // The preferred margin's checker, when the request asks for more clearance than the checker's
  // and the endpoints (or their escapes) meet it.
  auto scratch = checker->NewScratch();
  SearchEnds ends;
  std::shared_ptr<const RobotChecker> preferred;
  if (request.preferred_margin_m > checker->config().margin_m) {
    Expected<std::shared_ptr<const RobotChecker>> p =
        checker->WithMargin(static_cast<float>(request.preferred_margin_m));
    PlanResult refused;
    if (p && ResolveEnds(**p, request, scratch.get(), &ends, &refused)) preferred = *p;
  }
  if (preferred == nullptr && !ResolveEnds(*checker, request, scratch.get(), &ends, &result)) return result;
  // The checker the search, the simplification and the final check answer to.
  std::shared_ptr<const RobotChecker> use = preferred != nullptr ? preferred : checker;
  Shared shared;
  shared.checker = use;

  const int n = model.num_joints();
  auto space = std::make_shared<JointSpace>(model, request.seed);
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker(std::make_shared<Validity>(si, &shared));
  si->setMotionValidator(std::make_shared<Motion>(si, &shared, request.certified_motions));
  og::SimpleSetup setup(si);
  ob::ScopedState<> start(space), goal(space);
  for (int j = 0; j < n; ++j) {
    start[j] = ends.start()[j];
    goal[j] = ends.goal()[j];
  }
  space->enforceBounds(start.get());  // continuous joints into [-π, π]
  space->enforceBounds(goal.get());
  setup.setStartAndGoalStates(start, goal);
  ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
  ob::PlannerPtr planner = MakePlanner(request.planner, si);
  const double range = request.range > 0.0 ? request.range : DefaultRange(*use);
  if (std::isfinite(range) && planner->params().hasParam("range")) {
    char text[32];
    const auto end = std::to_chars(text, text + sizeof text, range).ptr;  // round-trips exactly
    planner->params().setParam("range", std::string(text, end));
    result.range = range;
  }
  setup.setPlanner(planner);
  setup.setup();

  const auto search = std::chrono::steady_clock::now();
  ob::PlannerStatus status;
  // OMPL's clock, or the caller's deadline and cancellation, whichever comes first.
  auto solve = [&](double time_s) {
    return setup.solve(ob::plannerOrTerminationCondition(
        ob::timedPlannerTerminationCondition(time_s),
        ob::PlannerTerminationCondition([&request] { return request.deadline.Expired(); })));
  };
  try {
    if (preferred != nullptr) {
      status = solve(request.preferred_fraction * request.time_limit_s);
      result.preferred_search_ms = Ms(search);
      if (status != ob::PlannerStatus::EXACT_SOLUTION) {
        // The same trees grow on under the checker's own margin: their states and edges clear
        // the preferred one, so they are valid under it too. The approximate path goes.
        use = checker;
        shared.checker = checker;
        setup.getProblemDefinition()->clearSolutionPaths();
        status = solve(std::max(0.0, request.time_limit_s - Ms(search) / 1000.0));
      }
    } else {
      status = solve(request.time_limit_s);
    }
  } catch (const std::exception& e) {
    result.message = std::string("OMPL: ") + e.what();
    return result;
  }
  result.margin_m = use->config().margin_m;
  result.planning_ms = Ms(search);
  if (status != ob::PlannerStatus::EXACT_SOLUTION) {
    result.code = status == ob::PlannerStatus::TIMEOUT || status == ob::PlannerStatus::APPROXIMATE_SOLUTION
                      ? PlanCode::kTimedOut
                      : PlanCode::kPlanningFailed;
    result.message = std::string("OMPL: ") + status.asString();
    result.state_checks = shared.checks;
    result.total_ms = Ms(t0);
    return result;
  }
  og::PathGeometric path = setup.getSolutionPath();
  if (request.simplify) {
    const auto simplify = std::chrono::steady_clock::now();
    // Simplification converges long before a planning budget: give it a fifth of it at most.
    const double left_s = std::max(0.0, request.time_limit_s - result.planning_ms / 1000.0);
    std::unique_ptr<og::PathSimplifier> simplify_path = MakeSimplifier(si);
    og::PathSimplifier& simplifier = *simplify_path;
    const double budget_s = std::clamp(left_s, 0.01, 0.2 * request.time_limit_s);
    if (request.smooth) {
      simplifier.simplify(path, budget_s);
    } else {
      // Shortcuts only, as OMPL's simplify does before smoothing: fewer vertices, then random
      // shortcuts, until neither helps or the budget is spent.
      const ob::PlannerTerminationCondition ptc = ob::timedPlannerTerminationCondition(budget_s);
      for (int round = 0; round < 5 && !ptc(); ++round) {
        const bool fewer = simplifier.reduceVertices(path);
        const bool shorter = !ptc() && simplifier.shortcutPath(path);
        if (!fewer && !shorter) break;
      }
    }
    result.simplify_ms = Ms(simplify);
  }
  std::vector<std::vector<double>> searched;
  for (size_t i = 0; i < path.getStateCount(); ++i) {
    const double* v = Values(path.getState(i));
    searched.emplace_back(v, v + n);
  }
  // From the start as given (OMPL's had its continuous joints wrapped), each turn the short way.
  searched.front() = ends.start();
  model.UnwrapContinuous(&searched);
  // The searched path is re-checked densely, whatever checked it during the search (the escapes
  // were checked by RobotChecker::Escape). Certification bounds observed obstacles only: under
  // "unknown is occupied" a certified motion can cross an unobserved pocket between the states it
  // checked. Such a segment is replaced by a detour searched with discrete motions (which pass
  // this check by construction) in the time left.
  for (size_t i = 1; i < searched.size(); ++i) {
    const MotionReport r = use->CheckMotionDiscrete(searched[i - 1].data(), searched[i].data(), scratch.get());
    shared.checks += r.states_checked;
    if (r.valid) continue;
    const double left_s = request.time_limit_s - Ms(t0) / 1000.0;
    std::vector<std::vector<double>> via;
    if (request.certified_motions && left_s > 0.0) {
      via = DiscreteDetour(si, &shared, searched[i - 1], searched[i], range, left_s);
    }
    if (via.empty()) {
      result.code = PlanCode::kInvalidMotionPlan;
      result.message =
          "segment " + std::to_string(i - 1 + ends.start_escape.size() - 1) + " failed the final check" +
          (request.certified_motions ? " and no detour with discrete motions was found in the time left" : "");
      result.state_checks = shared.checks;
      result.total_ms = Ms(t0);
      return result;
    }
    ++result.detoured_segments;
    // The detour replaces the segment; the loop re-checks its motions (they pass) and goes on.
    searched.erase(searched.begin() + static_cast<std::ptrdiff_t>(i));
    searched.insert(searched.begin() + static_cast<std::ptrdiff_t>(i), via.begin(), via.end());
    model.UnwrapContinuous(&searched);  // the detour's states came from OMPL, wrapped
    --i;
  }
  ends.Splice(std::move(searched), &result);
  model.UnwrapContinuous(&result.waypoints);  // the goal's escape: where the search arrived
  result.path_length = PathLength(result.waypoints);
  result.times_s = TimeParameterize(model, result.waypoints, request.velocity_scale);
  result.code = PlanCode::kSuccess;
  result.state_checks = shared.checks;
  result.total_ms = Ms(t0);
  return result;
}

}  // namespace clearance::planning
