#include "clearance/planning/robot_checker.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace clearance::planning {

Status CheckerConfig::Validate() const {
  if (!(margin_m >= 0.0f) || !std::isfinite(margin_m)) return InvalidArgument("margin_m must be finite and >= 0");
  if (!(motion_resolution > 0.0) || !std::isfinite(motion_resolution)) {
    return InvalidArgument("motion_resolution must be finite and > 0");
  }
  if (max_certify_depth < 1) return InvalidArgument("max_certify_depth must be >= 1");
  return Status::Ok();
}

RobotChecker::Scratch::Scratch(std::shared_ptr<const RobotModel> model)
    : kinematics(model),
      batch(model),
      checks(model->spheres().size()),
      enough(model->spheres().size()),
      a(model->num_joints()),
      b(model->num_joints()),
      q(model->num_joints()) {}

Expected<std::shared_ptr<RobotChecker>> RobotChecker::Create(std::shared_ptr<const RobotModel> model,
                                                             std::shared_ptr<const SelfCollision> self,
                                                             std::shared_ptr<const SphereChecker> environment,
                                                             const CheckerConfig& config) {
  CLEARANCE_RETURN_IF_ERROR(config.Validate());
  if (model == nullptr) return InvalidArgument("no robot model");
  if (environment == nullptr) return FailedPrecondition("no environment to check against (a checker needs a map)");
  if (model->spheres().empty()) return FailedPrecondition("robot " + model->name() + " has no collision spheres");
  std::shared_ptr<RobotChecker> c(new RobotChecker());
  c->model_ = std::move(model);
  c->self_ = std::move(self);
  c->environment_ = std::move(environment);
  c->config_ = config;
  c->unknown_bounded_ = c->environment_->capabilities().unknown_clearance_bounded;
  // Lever arms: the distance from joint j's origin to sphere i's centre is at most the sum of the
  // link offsets (and prismatic extensions) between them plus the sphere's offset in its link.
  const RobotModel& m = *c->model_;
  const int n = m.num_joints();
  c->lever_.assign(m.spheres().size() * n, 0.0);
  for (size_t i = 0; i < m.spheres().size(); ++i) {
    const LinkSphere& s = m.spheres()[i];
    for (int j = 0; j < n; ++j) {
      if (!m.Moves(j, s.link)) continue;
      const Joint& joint = m.joints()[j];
      if (joint.type == JointType::kPrismatic) {
        c->lever_[i * n + j] = 1.0;  // the sphere moves as far as the joint
        continue;
      }
      double reach = s.center_L.norm();
      for (int l = s.link; l != joint.child_link; l = m.links()[l].parent) {
        const Link& link = m.links()[l];
        reach += link.T_parent_joint.translation().norm();
        if (link.joint >= 0 && m.joints()[link.joint].type == JointType::kPrismatic) {
          reach += std::max(std::abs(m.joints()[link.joint].lower), std::abs(m.joints()[link.joint].upper));
        }
      }
      c->lever_[i * n + j] = reach;
    }
  }
  c->distal_.assign(size_t(n) * n, 0);
  for (int j = 0; j < n; ++j) {
    for (int k = 0; k < n; ++k) c->distal_[size_t(j) * n + k] = k != j && m.Moves(j, m.joints()[k].child_link);
  }
  return c;
}

Expected<std::shared_ptr<const RobotChecker>> RobotChecker::WithMargin(float margin_m) const {
  CheckerConfig config = config_;
  config.margin_m = margin_m;
  CLEARANCE_RETURN_IF_ERROR(config.Validate());
  return std::shared_ptr<const RobotChecker>(new RobotChecker(*this, config));
}

namespace {
bool WithinLimits(const RobotModel& model, const double* q) {
  for (int j = 0; j < model.num_joints(); ++j) {
    const Joint& joint = model.joints()[j];
    if (!std::isfinite(q[j]) || (joint.bounded() && (q[j] < joint.lower - 1e-12 || q[j] > joint.upper + 1e-12))) {
      return false;
    }
  }
  return true;
}

StateReport OutOfBounds() {
  StateReport r;
  r.verdict = Verdict::kOutOfBounds;
  r.min_clearance_m = -std::numeric_limits<float>::infinity();
  return r;
}
}  // namespace

StateReport RobotChecker::Report(Span<const Sphere> spheres, bool self_collides) const {
  StateReport r;
  const SphereSetClearance c = environment_->LeastClearance(spheres, config_.margin_m, config_.unknown);
  r.unbounded = c.unobserved_clear && !unknown_bounded_;
  r.min_clearance_m = c.least_m;
  r.worst_sphere = c.least;
  r.verdict = self_collides ? Verdict::kSelfCollision : c.all_clear ? Verdict::kValid : Verdict::kEnvironment;
  return r;
}

bool RobotChecker::EndBounds(Scratch* s, Scratch::Level* out) const {
  const auto& spheres = s->kinematics.spheres();
  // A sphere needs no clearance beyond what lets it travel the whole segment alone.
  for (size_t i = 0; i < spheres.size(); ++i) s->enough[i] = config_.margin_m + static_cast<float>(s->travel[i]);
  environment_->CheckFree(spheres, config_.margin_m, config_.unknown, s->checks, s->enough);
  bool environment_ok = true;
  out->unbounded = false;
  std::vector<float>& clear = out->clear;
  clear.resize(spheres.size());
  for (size_t i = 0; i < spheres.size(); ++i) {
    const SphereCheck& c = s->checks[i];
    environment_ok &= c.free;
    out->unbounded |= c.free && c.state != Observation::kObserved && !unknown_bounded_;
    // A sphere that is not free counts as touching: it certifies nothing.
    clear[i] = c.free ? c.clearance_m - config_.margin_m : -1.0f;
  }
  if (self_ == nullptr) return environment_ok;
  const auto& links = self_->link_pairs();
  out->pairs.resize(self_->sphere_pairs().size());
  out->links.resize(links.size());
  self_->LinkPairBounds(s->kinematics, out->links);
  bool self_ok = true;
  for (size_t l = 0; l < links.size(); ++l) self_ok &= PairsApart(s, out, l, 1.0);
  return environment_ok && self_ok;
}

StateReport RobotChecker::CheckState(const double* q, Scratch* s) const {
  if (!WithinLimits(*model_, q)) return OutOfBounds();
  s->kinematics.Update(q);
  return Report(s->kinematics.spheres(), self_ != nullptr && self_->InCollision(s->kinematics));
}

bool RobotChecker::EnvironmentFree(Span<const Sphere> spheres, Scratch* s) const {
  // The sphere that collided last time first (a planner's next state is usually near its last
  // one), then the environment up to its first sphere that is not free: most invalid states of a
  // cluttered scene are found among the first spheres.
  const float margin = config_.margin_m;
  if (s->last_collider >= 0 &&
      environment_->FirstNotFree(spheres.subspan(s->last_collider, 1), margin, config_.unknown) == 0) {
    return false;
  }
  if (const int hit = environment_->FirstNotFree(spheres, margin, config_.unknown); hit >= 0) {
    s->last_collider = hit;
    return false;
  }
  return true;
}

bool RobotChecker::IsValid(const double* q, Scratch* s) const {
  if (!WithinLimits(*model_, q)) return false;
  s->kinematics.Update(q);
  // The environment first, then self-collision.
  return EnvironmentFree(s->kinematics.spheres(), s) && (self_ == nullptr || !self_->InCollision(s->kinematics));
}

void RobotChecker::CheckStates(const double* q, size_t count, Scratch* s, StateReport* out) const {
  // Kinematics for KinematicsBatch::kLanes states at a time (the same spheres as one by one).
  const int n = model_->num_joints();
  constexpr size_t kLanes = KinematicsBatch::kLanes;
  for (size_t begin = 0; begin < count; begin += kLanes) {
    const int lanes = static_cast<int>(std::min(kLanes, count - begin));
    s->batch.Update(q + begin * n, lanes);
    const uint32_t self_hits = self_ == nullptr ? 0 : self_->CollidingLanes(s->batch, lanes);
    for (int lane = 0; lane < lanes; ++lane) {
      const double* state = q + (begin + lane) * n;
      out[begin + lane] =
          WithinLimits(*model_, state) ? Report(s->batch.spheres(lane), (self_hits >> lane) & 1) : OutOfBounds();
    }
  }
}

double RobotChecker::MotionSamples(const double* a, const double* b) const {
  double longest = 0.0;
  for (int j = 0; j < model_->num_joints(); ++j) longest = std::max(longest, std::abs(b[j] - a[j]));
  if (!std::isfinite(longest)) return std::numeric_limits<double>::infinity();
  return std::max(1.0, std::ceil(longest / config_.motion_resolution));
}

MotionReport RobotChecker::CheckMotionDiscrete(const double* a, const double* b, Scratch* s) const {
  MotionReport r;
  const double samples = MotionSamples(a, b);
  if (!(samples <= kMaxMotionSamples)) return r;  // too long to check: not known free
  const int steps = static_cast<int>(samples);
  const int n = model_->num_joints();
  // IsValid's answers for KinematicsBatch::kLanes steps at a time, in order (the batch gives each
  // state the spheres Kinematics would).
  constexpr int kLanes = KinematicsBatch::kLanes;
  s->lanes_q.resize(size_t(kLanes) * n);
  for (int first = 1; first <= steps; first += kLanes) {
    if (s->Expired()) {
      r.last_valid_fraction = static_cast<double>(first - 1) / steps;
      return r;
    }
    const int lanes = std::min(kLanes, steps - first + 1);
    for (int lane = 0; lane < lanes; ++lane) {
      const double t = static_cast<double>(first + lane) / steps;
      for (int j = 0; j < n; ++j) s->lanes_q[size_t(lane) * n + j] = a[j] + t * (b[j] - a[j]);
    }
    s->batch.Update(s->lanes_q.data(), lanes);
    const uint32_t self_hits = self_ == nullptr ? 0 : self_->CollidingLanes(s->batch, lanes);
    for (int lane = 0; lane < lanes; ++lane) {
      ++r.states_checked;
      if (!WithinLimits(*model_, &s->lanes_q[size_t(lane) * n]) || !EnvironmentFree(s->batch.spheres(lane), s) ||
          ((self_hits >> lane) & 1)) {
        r.last_valid_fraction = static_cast<double>(first + lane - 1) / steps;
        return r;
      }
    }
  }
  r.valid = true;
  r.last_valid_fraction = 1.0;
  return r;
}

bool RobotChecker::Sample(double ta, double tb, Scratch* s, MotionReport* r) const {
  // The discrete check's grid over the whole motion, t = k / steps (the same t and the same
  // states, to the bit): sampled on a grid of its own, a sub-segment could step over a sliver
  // of invalid states (between observed clearances and an unobserved pocket) that the planner's
  // final discrete check then finds.
  const int n = model_->num_joints();
  const double samples = MotionSamples(s->a.data(), s->b.data());
  if (!(samples <= kMaxMotionSamples)) return false;  // too long to check: not known free
  const int steps = static_cast<int>(samples);
  auto valid_at = [&](double t) {
    if (s->Expired()) return false;
    for (int j = 0; j < n; ++j) s->q[j] = s->a[j] + t * (s->b[j] - s->a[j]);
    ++r->states_checked;
    if (!IsValid(s->q.data(), s)) return false;
    r->last_valid_fraction = t;
    return true;
  };
  for (int k = static_cast<int>(std::floor(ta * steps)) + 1;; ++k) {
    const double t = static_cast<double>(k) / steps;
    if (t >= tb) break;
    if (t > ta && !valid_at(t)) return false;
  }
  return valid_at(tb);
}

bool RobotChecker::PairsApart(Scratch* s, Scratch::Level* level, size_t l, double scale) const {
  // Apart by more than the two links travel: no sphere pair of theirs needs a distance (and each
  // is positive).
  if (level->links[l] > scale * LinkTravel(*s, self_->link_pairs()[l])) return true;
  return self_->PairDistances(s->kinematics, l, level->pairs.data());
}

bool RobotChecker::Covered(double scale, const Bounds& a, const Bounds& b, const Scratch& s,
                           Scratch::Level* pending) const {
  // Each sphere's path length over the sub-segment is at most `scale` of its bound over a → b
  // (the bound is linear in the joint steps).
  const std::vector<double>& travel = s.travel;
  if (pending != nullptr) {
    pending->pending.clear();
    pending->pending_links.clear();
  }
  bool covered = true;
  for (size_t i = 0; i < travel.size() && (covered || pending != nullptr); ++i) {
    if (static_cast<double>(a.clear[i]) + b.clear[i] > scale * travel[i]) continue;
    covered = false;
    if (pending != nullptr) pending->pending.push_back(static_cast<int>(i));
  }
  if (self_ == nullptr) return covered;
  // Link pairs whose bounds cover their travel first; the sphere pairs of the others. Both ends
  // computed those: an end skips them only when its bound alone covers a segment at least as
  // long, and bounds are >= 0, so then the sum covers this one (its pairs are never read).
  const auto& p = self_->sphere_pairs();
  const auto& links = self_->link_pairs();
  for (size_t l = 0; l < links.size() && (covered || pending != nullptr); ++l) {
    const SelfCollision::LinkPairRange& lp = links[l];
    const double need = scale * LinkTravel(s, lp);
    if (static_cast<double>(a.links[l]) + b.links[l] > need) continue;
    for (size_t k = lp.pair_begin; k < lp.pair_end; ++k) {
      if (static_cast<double>(a.pairs[k]) + b.pairs[k] > scale * (travel[p[k].first] + travel[p[k].second])) continue;
      covered = false;
      if (pending != nullptr) pending->pending_links.push_back(static_cast<int>(l));
      break;
    }
  }
  return covered;
}

bool RobotChecker::Certify(double ta, double tb, const Bounds& a, const Bounds& b, int depth, Scratch* s,
                           MotionReport* r) const {
  if (a.unbounded || b.unbounded) return Sample(ta, tb, s, r);  // the map bounds nothing here
  // Below the deepest level, only whether the ends cover it; above, also what they leave
  // uncertified — only that needs the midpoint. A sphere (or link pair) the ends certify is free
  // over the whole sub-segment, so over every part of it: the midpoint gives it an unbounded
  // clearance.
  const bool deepest = depth >= config_.max_certify_depth;
  Scratch::Level* level = deepest ? nullptr : &s->levels[depth];  // sized before the recursion began
  if (Covered(tb - ta, a, b, *s, level)) {
    r->last_valid_fraction = tb;  // sub-segments are certified left to right
    return true;
  }
  if (deepest || s->Expired()) return false;  // cannot prove it: unsafe
  const int n = model_->num_joints();
  level->mid.resize(n);
  const double tm = 0.5 * (ta + tb);
  for (int j = 0; j < n; ++j) level->mid[j] = s->a[j] + tm * (s->b[j] - s->a[j]);
  ++r->states_checked;
  if (!EvaluatePending(s, level, tm - ta)) return false;
  return Certify(ta, tm, a, *level, depth + 1, s, r) && Certify(tm, tb, *level, b, depth + 1, s, r);
}

bool RobotChecker::EvaluatePending(Scratch* s, Scratch::Level* level, double scale) const {
  constexpr float kUnbounded = std::numeric_limits<float>::infinity();
  s->kinematics.Update(level->mid.data());  // between two states within the limits: within them
  const auto& spheres = s->kinematics.spheres();
  const size_t count = level->pending.size();
  s->subset.resize(count);
  s->subset_checks.resize(count);
  s->subset_enough.resize(count);
  for (size_t k = 0; k < count; ++k) {
    const int i = level->pending[k];
    s->subset[k] = spheres[i];
    s->subset_enough[k] = config_.margin_m + static_cast<float>(scale * s->travel[i]);
  }
  environment_->CheckFree(s->subset, config_.margin_m, config_.unknown, s->subset_checks, s->subset_enough);
  level->clear.assign(spheres.size(), kUnbounded);
  level->unbounded = false;
  for (size_t k = 0; k < count; ++k) {
    const SphereCheck& c = s->subset_checks[k];
    if (!c.free) return false;
    level->unbounded |= c.state != Observation::kObserved && !unknown_bounded_;
    level->clear[level->pending[k]] = c.clearance_m - config_.margin_m;
  }
  if (config_.unknown == UnknownPolicy::kOccupied && !unknown_bounded_) {
    // The ESDF's distances do not bound unobserved space: every sphere centre of the midpoint must
    // be observed, as in a full check (with no margin to meet, the field's region bounds answer
    // this without reading a brick where a region is all observed).
    s->subset.clear();
    for (size_t i = 0; i < spheres.size(); ++i) {
      if (level->clear[i] == kUnbounded) s->subset.push_back(spheres[i]);
    }
    if (environment_->FirstNotFree(s->subset, -kUnbounded, UnknownPolicy::kOccupied) >= 0) return false;
  }
  if (self_ == nullptr) return true;
  const auto& links = self_->link_pairs();
  s->link_bounds.resize(links.size());
  self_->LinkPairBounds(s->kinematics, s->link_bounds);
  level->links.assign(links.size(), kUnbounded);
  level->pairs.resize(self_->sphere_pairs().size());
  for (const int l : level->pending_links) {
    level->links[l] = s->link_bounds[l];
    if (!PairsApart(s, level, l, scale)) return false;
  }
  return true;
}

void RobotChecker::AxisDistances(const Kinematics& k, std::vector<double>* out) const {
  const RobotModel& m = *model_;
  const int n = m.num_joints();
  const size_t spheres = m.spheres().size();
  out->resize(spheres * n);
  double* rho = out->data();
  for (int j = 0; j < n; ++j) {
    const Joint& joint = m.joints()[j];
    if (joint.type != JointType::kRevolute) continue;
    // The axis passes through the child link's origin (the joint frame turns about it).
    const Eigen::Isometry3d& T = k.link_pose(joint.child_link);
    const Eigen::Vector3d axis = T.linear() * joint.axis, origin = T.translation();
    for (size_t i = 0; i < spheres; ++i) {
      if (lever_[i * n + j] == 0.0) continue;  // joint j does not move sphere i: Travel reads none
      rho[i * n + j] = axis.cross(k.sphere(static_cast<int>(i)).head<3>().cast<double>() - origin).norm();
    }
  }
}

void RobotChecker::Travel(Scratch* s, bool from_axes) const {
  // A sphere's speed along the motion is at most Σ_j |Δq_j|·ρ_ij(t), ρ_ij its distance from joint
  // j's axis (1 for a prismatic joint). ρ_ij changes only with the joints beyond j, by at most
  // D_ij = Σ_{k beyond j} |Δq_k|·lever_ik over the whole motion; with ρ known at both ends,
  // ρ_ij(t) <= min(ρ_a + t·D, ρ_b + (1 − t)·D) <= (ρ_a + ρ_b + D) / 2. The static lever arm bounds
  // ρ too. The float sphere centres get a micrometre of slack.
  constexpr double kSlack = 1e-6;
  const RobotModel& m = *model_;
  const int n = m.num_joints();
  const size_t spheres = m.spheres().size();
  s->travel.assign(spheres, 0.0);
  s->link_travel.assign(m.links().size(), 0.0);
  for (size_t i = 0; i < spheres; ++i) {
    const double* lever = &lever_[i * n];
    double travel = 0.0;
    for (int j = 0; j < n; ++j) {
      const double step = std::abs(s->b[j] - s->a[j]);
      if (step == 0.0 || lever[j] == 0.0) continue;
      double arm = lever[j];
      if (from_axes && m.joints()[j].type == JointType::kRevolute) {
        double beyond = 0.0;
        for (int k = 0; k < n; ++k) {
          if (distal_[size_t(j) * n + k]) beyond += std::abs(s->b[k] - s->a[k]) * lever[k];
        }
        arm = std::min(arm, 0.5 * (s->axis_a[i * n + j] + s->axis_b[i * n + j] + beyond) + kSlack);
      }
      travel += step * arm;
    }
    s->travel[i] = travel;
    double& link = s->link_travel[m.spheres()[i].link];
    link = std::max(link, travel);
  }
}

MotionReport RobotChecker::CheckMotionCertified(const double* a, const double* b, Scratch* s, KnownValid known) const {
  MotionReport r;
  if (!can_certify()) return r;  // an environment without clearances certifies nothing
  const int n = model_->num_joints();
  s->a.assign(a, a + n);
  s->b.assign(b, b + n);
  // All levels exist before the recursion takes references into them.
  const size_t depth = static_cast<size_t>(config_.max_certify_depth);
  if (s->levels.size() < depth + 2) s->levels.resize(depth + 2);
  Scratch::Level& start = s->levels[depth];
  Scratch::Level& end = s->levels[depth + 1];
  // Most motions a planner proposes end in collision: IsValid's early-exit tests (the sphere
  // that collided last first) find those before any clearance or pair distance is read — the
  // end not known valid first, and an end known valid not at all. The ends are bounded against
  // the lever-arm travel (an upper bound of the tighter one that the axis distances they yield
  // give, so what they skipped stays covered), the midpoints against the tighter travel.
  r.states_checked = 1;
  if (known == KnownValid::kA) {
    if (!IsValid(b, s)) return r;
    s->kinematics.Update(a);
  } else if (!IsValid(a, s)) {
    return r;
  }
  Travel(s, /*from_axes=*/false);
  if (!EndBounds(s, &start)) return r;
  AxisDistances(s->kinematics, &s->axis_a);
  r.states_checked = 2;
  if (known == KnownValid::kB) {
    s->kinematics.Update(b);
  } else if (!IsValid(b, s)) {
    return r;
  }
  if (!EndBounds(s, &end)) return r;
  AxisDistances(s->kinematics, &s->axis_b);
  Travel(s, /*from_axes=*/true);
  r.valid = Certify(0.0, 1.0, start, end, 0, s, &r);
  return r;
}

double RobotChecker::JointLengthForTravel(double travel_m) const {
  // Σ_j lever_ij |step_j| <= ||lever_i||₂ ||step||₂ (Cauchy–Schwarz), so a joint-space step of
  // Euclidean length travel_m / max_i ||lever_i||₂ moves no sphere farther than travel_m.
  const int n = model_->num_joints();
  double largest = 0.0;
  for (size_t i = 0; i < model_->spheres().size(); ++i) {
    double sq = 0.0;
    for (int j = 0; j < n; ++j) sq += lever_[i * n + j] * lever_[i * n + j];
    largest = std::max(largest, sq);
  }
  return largest > 0.0 ? travel_m / std::sqrt(largest) : std::numeric_limits<double>::infinity();
}

double RobotChecker::LargestTravel(const double* step) const {
  const int n = model_->num_joints();
  double largest = 0.0;
  for (size_t i = 0; i < model_->spheres().size(); ++i) {
    double travel = 0.0;
    for (int j = 0; j < n; ++j) travel += lever_[i * n + j] * std::abs(step[j]);
    largest = std::max(largest, travel);
  }
  return largest;
}

bool RobotChecker::AboveFloors(const double* q, Span<const float> floor, float clear_to, Scratch* s,
                               bool* valid) const {
  *valid = false;
  if (!WithinLimits(*model_, q)) return false;
  s->kinematics.Update(q);
  environment_->CheckBatch(s->kinematics.spheres(), config_.margin_m, config_.unknown, s->checks);
  const bool need_observed = config_.unknown == UnknownPolicy::kOccupied && !unknown_bounded_;
  bool all_free = true;
  for (size_t i = 0; i < floor.size(); ++i) {
    const SphereCheck& c = s->checks[i];
    if (need_observed && c.state != Observation::kObserved) return false;
    if (!(c.clearance_m >= floor[i])) return false;
    all_free &= c.free && c.clearance_m >= clear_to;
  }
  if (self_ != nullptr && self_->InCollision(s->kinematics)) return false;
  *valid = all_free;
  return true;
}

Status RobotChecker::Escape(const double* q0, const EscapeOptions& o, Scratch* s,
                            std::vector<std::vector<double>>* path) const {
  path->clear();
  if (!(o.max_depth_m >= 0.0f) || !(o.step_m > 0.0f) || !(o.max_travel_m > 0.0f) || !std::isfinite(o.max_depth_m) ||
      !std::isfinite(o.step_m) || !std::isfinite(o.max_travel_m)) {
    return InvalidArgument("escape: max_depth_m must be >= 0 and step_m, max_travel_m > 0 (all finite)");
  }
  if (!environment_->capabilities().gradient) {
    return FailedPrecondition("the checker has no clearance gradients to leave it by");
  }
  const RobotModel& m = *model_;
  const int n = m.num_joints();
  if (!WithinLimits(m, q0)) return FailedPrecondition("it is outside the joint limits");
  s->kinematics.Update(q0);
  if (self_ != nullptr && self_->InCollision(s->kinematics)) return FailedPrecondition("it is in self-collision");
  environment_->CheckBatch(s->kinematics.spheres(), config_.margin_m, config_.unknown, s->checks);
  const size_t count = m.spheres().size();
  const bool need_observed = config_.unknown == UnknownPolicy::kOccupied && !unknown_bounded_;
  std::vector<float> floor(count);
  bool valid = true;
  for (size_t i = 0; i < count; ++i) {
    const SphereCheck& c = s->checks[i];
    const std::string name = "sphere " + std::to_string(i) + " (link " + m.links()[m.spheres()[i].link].name + ")";
    if (need_observed && c.state != Observation::kObserved) {
      return FailedPrecondition(name + " has its centre in unobserved space");
    }
    if (!(c.clearance_m >= -o.max_depth_m)) {
      return FailedPrecondition(name + " is " + std::to_string(-c.clearance_m) + " m inside an obstacle (more than " +
                                std::to_string(o.max_depth_m) + " m)");
    }
    floor[i] = std::min(config_.margin_m, c.clearance_m);
    valid &= c.free;
  }
  path->emplace_back(q0, q0 + n);
  if (valid) return Status::Ok();

  // Up to a state whose spheres all clear the margin by step_m at least (a certified motion from a
  // state just at the margin would have to bisect without end), along the hinge
  // Σ_i max(0, target − clearance_i) in joint space: each sphere short of the target
  // pushes along Jᵢᵀ ∇clearance, weighted by how short it is; the step is scaled so that no sphere
  // can move more than step_m (lever arms), and halved while it would bring a sphere below its
  // floor or into self-collision. Between two obstacles the gradient flips from one to the other
  // (a distance field gives the nearest one's): the last step's direction is added to it first,
  // which averages such a zig-zag into the way out between them.
  const float target = config_.margin_m + o.step_m;
  Eigen::Matrix<double, 3, Eigen::Dynamic> jac(3, n);
  std::vector<double> q(q0, q0 + n), gradient(n), direction(n), previous(n, 0.0), step(n), next(n);
  bool have_previous = false;
  double travelled = 0.0;
  std::vector<double> pushes;  // [active sphere][joint]: Jᵢᵀ ∇clearance_i
  while (travelled < o.max_travel_m) {
    // An escape takes up to max_travel_m / step_m steps of many checks each: it answers to the
    // caller's deadline (the scratch's) at every step.
    if (s->Expired()) return Status(StatusCode::kDeadlineExceeded, "the deadline passed during the escape");
    std::fill(gradient.begin(), gradient.end(), 0.0);
    pushes.clear();
    for (size_t i = 0; i < count; ++i) {
      const SphereCheck& c = s->checks[i];
      if (c.clearance_m >= target) continue;
      s->kinematics.SphereJacobian(static_cast<int>(i), jac);
      const Eigen::Vector3d g = c.gradient_W.cast<double>();
      const double weight = static_cast<double>(target - c.clearance_m);
      for (int j = 0; j < n; ++j) {
        pushes.push_back(jac.col(j).dot(g));
        gradient[j] += weight * pushes.back();
      }
    }
    // Spheres pushing against each other (one's way out is towards another's obstacle): the
    // weighted sum can still bring one closer. Project it, up to 32 rounds, into every active
    // sphere's half-space by a little (kInto of the sum's length along that sphere's push): on the
    // boundary, the field's curvature over a step takes back the first-order gain.
    constexpr double kInto = 0.1;
    for (int round = 0; round < 32; ++round) {
      bool changed = false;
      double length2 = 0.0;
      for (int j = 0; j < n; ++j) length2 += gradient[j] * gradient[j];
      for (size_t k = 0; k < pushes.size(); k += n) {
        double dot = 0.0, norm2 = 0.0;
        for (int j = 0; j < n; ++j) dot += pushes[k + j] * gradient[j], norm2 += pushes[k + j] * pushes[k + j];
        const double want = kInto * std::sqrt(norm2 * length2);
        if (dot >= want || norm2 == 0.0) continue;
        for (int j = 0; j < n; ++j) gradient[j] += (want - dot) / norm2 * pushes[k + j];
        changed = true;
      }
      if (!changed) break;
    }
    const double largest = LargestTravel(gradient.data());
    if (!(largest > 0.0)) {
      path->clear();
      return FailedPrecondition("the clearance gradients of its closest spheres cancel");
    }
    for (int j = 0; j < n; ++j) gradient[j] /= largest;
    bool moved = false;
    for (int candidate = have_previous ? 0 : 1; candidate < 2 && !moved; ++candidate) {
      for (int j = 0; j < n; ++j) direction[j] = gradient[j] + (candidate == 0 ? previous[j] : 0.0);
      const double length = LargestTravel(direction.data());
      if (!(length > 0.0)) continue;
      double scale = o.step_m / length;
      for (int attempt = 0; attempt < 6 && !moved; ++attempt, scale *= 0.5) {
        for (int j = 0; j < n; ++j) {
          next[j] = std::clamp(q[j] + scale * direction[j], m.joints()[j].lower, m.joints()[j].upper);
          step[j] = next[j] - q[j];
        }
        moved = AboveFloors(next.data(), floor, target, s, &valid);
      }
    }
    if (!moved) {
      path->clear();
      return FailedPrecondition("no step up the clearance gradients keeps every sphere at least as clear as it is");
    }
    const double moved_by = LargestTravel(step.data());
    for (int j = 0; j < n; ++j) previous[j] = moved_by > 0.0 ? step[j] / moved_by : 0.0;
    have_previous = moved_by > 0.0;
    travelled += moved_by;
    q = next;
    path->push_back(q);
    if (!valid) continue;
    if (!o.straighten) return Status::Ok();
    // One straight motion instead of the steps when it passes the same test.
    const std::vector<double> a = path->front();
    for (int j = 0; j < n; ++j) step[j] = q[j] - a[j];
    const int samples = std::max(1, static_cast<int>(std::ceil(LargestTravel(step.data()) / o.step_m)));
    bool straight = true;
    for (int k = 1; k < samples && straight; ++k) {
      for (int j = 0; j < n; ++j) next[j] = a[j] + step[j] * k / samples;
      bool unused;
      straight = AboveFloors(next.data(), floor, target, s, &unused);
    }
    if (straight) *path = {a, q};
    return Status::Ok();
  }
  path->clear();
  return FailedPrecondition("no valid state within " + std::to_string(o.max_travel_m) + " m of sphere travel");
}

}  // namespace clearance::planning
