#pragma once

#include <memory>
#include <vector>

#include "clearance/mapping/deadline.h"
#include "clearance/mapping/sphere_check.h"
#include "clearance/planning/robot_model.h"
#include "clearance/planning/self_collision.h"

namespace clearance::planning {

/// Every parameter of state and motion checking.
struct CheckerConfig {
  float margin_m{0.0f};                             // every sphere's clearance must exceed this; >= 0
  UnknownPolicy unknown{UnknownPolicy::kOccupied};  // what a sphere centre in unobserved space counts as
  double motion_resolution{0.01};                   // discrete motions: largest joint step (∞-norm, rad or m); > 0
  int max_certify_depth{16};                        // certified motions: bisections before giving up (unsafe); >= 1

  Status Validate() const;
};

/// Why a state is invalid.
enum class Verdict { kValid, kOutOfBounds, kSelfCollision, kEnvironment };

struct StateReport {
  Verdict verdict{Verdict::kValid};
  float min_clearance_m{0.0f};  // smallest sphere clearance against the environment (−inf out of bounds)
  int worst_sphere{-1};         // the sphere with that clearance
  // Some sphere counts as free only because unknown space is free (UnknownPolicy::kFree): its
  // clearance bounds the known obstacles, not the perceived ones, so it certifies no motion
  // (unless the map perceives nothing: SphereCheckerCapabilities::unknown_clearance_bounded).
  bool unbounded{false};
  bool valid() const { return verdict == Verdict::kValid; }
};

struct MotionReport {
  bool valid{false};
  double last_valid_fraction{0.0};  // of the way from a to b: the last state known valid (certified:
                                    // the end of the certified prefix, a lower bound)
  size_t states_checked{0};
};

/// A robot against an environment: joint limits, self-collision between spheres of different
/// links, and every sphere's clearance (distance − radius) above the margin according to a
/// SphereChecker — the ESDF's (DistanceFieldSphereChecker) or the occupancy baseline's
/// (FclOctreeSphereChecker), interchangeably. Thread-safe: each thread uses its own Scratch.
class RobotChecker {
 public:
  /// `self` may be null (no self-collision checks). Errors: invalid config, a robot without spheres.
  static Expected<std::shared_ptr<RobotChecker>> Create(std::shared_ptr<const RobotModel> model,
                                                        std::shared_ptr<const SelfCollision> self,
                                                        std::shared_ptr<const SphereChecker> environment,
                                                        const CheckerConfig& config);

  /// Per-thread working memory.
  struct Scratch {
    explicit Scratch(std::shared_ptr<const RobotModel> model);
    Kinematics kinematics;
    KinematicsBatch batch;        // CheckStates and discrete motions
    std::vector<double> lanes_q;  // discrete motions: the batch's states
    std::vector<SphereCheck> checks;
    std::vector<float> enough;  // certified motions: the clearance each sphere needs at most
    std::vector<double> a, b, q;
    int last_collider{-1};  // IsValid: the sphere that collided last, checked first next time
    // When set, motion checks stop at it: the motion is reported invalid (never free unchecked)
    // and `expired` is set, so that the caller can tell a refusal from a timeout.
    const Deadline* deadline{nullptr};
    bool expired{false};
    bool Expired() {
      if (deadline == nullptr) return false;
      if (!expired && deadline->Expired()) expired = true;
      return expired;
    }
    // Certified motions: sphere travel bounds over the segment (and their largest per link), and
    // one state per bisection level (midpoints; the last two levels hold the segment's ends).
    struct Level {
      std::vector<double> mid;
      std::vector<float> clear;  // per sphere: clearance above the margin (−1 when not free)
      std::vector<float> pairs;  // per self-collision sphere pair: surface distance
      std::vector<float> links;  // per link pair: lower bound of its sphere pairs' distances
      bool unbounded{false};
      std::vector<int> pending, pending_links;  // midpoints: what the segment's ends leave uncertified
    };
    std::vector<Eigen::Vector4f> subset;  // midpoints: the pending spheres, their checks and needs
    std::vector<SphereCheck> subset_checks;
    std::vector<float> subset_enough, link_bounds;
    std::vector<double> travel, link_travel;
    std::vector<double> axis_a, axis_b;  // [sphere][joint]: distance of the sphere from the joint's axis at a, b
    std::vector<Level> levels;
  };
  std::unique_ptr<Scratch> NewScratch() const { return std::make_unique<Scratch>(model_); }

  /// One state (num_joints values; not finite or outside the limits → kOutOfBounds).
  StateReport CheckState(const double* q, Scratch* scratch) const;
  /// `count` states packed one after another.
  void CheckStates(const double* q, size_t count, Scratch* scratch, StateReport* out) const;
  /// Only whether q is valid: the same answer as CheckState(q).valid(), stopping at the first
  /// sphere in collision (what planners ask millions of times).
  bool IsValid(const double* q, Scratch* scratch) const;
  /// The states a discrete check of a → b samples: ceil(∞-norm of b − a / motion_resolution),
  /// at least 1 (infinite when not finite). A motion of more than kMaxMotionSamples is invalid
  /// (it cannot be checked); services bound the sum over a request before checking.
  double MotionSamples(const double* a, const double* b) const;
  static constexpr double kMaxMotionSamples = 1 << 30;
  /// States every motion_resolution along a → b (a is taken as valid; b is checked).
  MotionReport CheckMotionDiscrete(const double* a, const double* b, Scratch* scratch) const;
  /// Certified: a sub-segment is accepted only when no sphere can move farther than its clearance
  /// allows (sphere displacement bounded by the joint steps times lever arms); otherwise it is
  /// bisected, up to max_certify_depth. Needs an environment that reports clearances. Collisions
  /// with observed and known obstacles are certified; under kOccupied the checked states must be
  /// observed, but unobserved space between them is not bounded by the ESDF. Under kFree, a
  /// sub-segment with an end whose sphere centre is unobserved (no bound on the perceived
  /// obstacles there) is checked discretely at motion_resolution instead.
  /// `known`: an end the caller knows valid by this checker (a planner's tree node): its
  /// early-exit test is skipped, the other end's comes first (the same answer, sooner).
  enum class KnownValid { kNeither, kA, kB };
  MotionReport CheckMotionCertified(const double* a, const double* b, Scratch* scratch,
                                    KnownValid known = KnownValid::kNeither) const;
  bool can_certify() const { return environment_->capabilities().clearance; }

  /// Leaving a start or goal that only the environment refuses: a pick pose on a perceived map
  /// sits within the reconstruction's error of the surface it picks from.
  struct EscapeOptions {
    float max_depth_m{0.02f};  // how deep inside an obstacle (by the map) a sphere of q may be; >= 0
    float step_m{0.001f};      // most any sphere moves between two checked states; > 0
    float max_travel_m{0.3f};  // most any sphere moves over the whole escape; > 0
    bool straighten{true};     // one straight motion instead of the steps when it passes the same test
  };
  /// From q — within the limits, free of self-collision, every sphere centre observed (under
  /// kOccupied), no sphere more than max_depth_m inside an obstacle — small steps up the clearance
  /// gradients to a valid state whose spheres all clear the margin by step_m, along which no
  /// sphere's clearance falls below the smaller of the margin and its clearance at q: at every
  /// checked state, and the checked states are close enough that no sphere moves more than
  /// step_m between two (so by 1-Lipschitz distances it dips at most step_m / 2 between them),
  /// and self-collision stays free at every one. `path` gets q … the valid state (two states when
  /// `straighten` and the straight line between them passes the same test; only q when q is
  /// valid; nothing on error). Needs gradients (FAILED_PRECONDITION without them, and naming the
  /// sphere or condition when q cannot be left so).
  Status Escape(const double* q, const EscapeOptions& options, Scratch* scratch,
                std::vector<std::vector<double>>* path) const;

  const RobotModel& model() const { return *model_; }
  const std::shared_ptr<const RobotModel>& shared_model() const { return model_; }
  const CheckerConfig& config() const { return config_; }
  const SelfCollision* self_collision() const { return self_.get(); }  // null: none checked
  /// The same robot, self-collision and environment with another margin (a planner's preferred
  /// clearance, say); scratches of either serve both. Errors: a margin that is negative or not finite.
  Expected<std::shared_ptr<const RobotChecker>> WithMargin(float margin_m) const;
  /// Upper bound on how fast sphere i moves per unit of joint j (its lever arm), metres per rad or m.
  double lever_arm(int sphere, int joint) const { return lever_[sphere * model_->num_joints() + joint]; }
  /// The longest joint-space step (Euclidean, the norm OMPL's planners measure edges in) along
  /// which, by the lever arms, no sphere moves farther than travel_m (+∞ when no joint moves one).
  double JointLengthForTravel(double travel_m) const;

 private:
  RobotChecker() = default;
  RobotChecker(const RobotChecker& other, const CheckerConfig& config) : RobotChecker(other) { config_ = config; }
  // A certified motion's end, with its kinematics updated (and found valid by IsValid): the
  // clearances a segment with the scratch travel needs, into out. Each is exact or a lower bound
  // above what the segment needs: a sphere's clearance above travel[i] (from the field's region
  // bounds), a link pair's bound above its links' travels, whose sphere pairs are then not
  // computed at all. So the same segments are certified as with exact values. False when a
  // sphere or pair is not free.
  bool EndBounds(Scratch* s, Scratch::Level* out) const;
  // IsValid's environment part for a state's world spheres (the last colliding sphere first).
  bool EnvironmentFree(Span<const Sphere> spheres, Scratch* s) const;
  // The report of a state within the limits from its world spheres and its self-collision verdict.
  StateReport Report(Span<const Sphere> spheres, bool self_collides) const;
  // Certifies the sub-segment [ta, tb] of scratch a → b given the clearances at its ends, which
  // were evaluated for segments at least as long.
  using Bounds = Scratch::Level;
  bool Certify(double ta, double tb, const Bounds& a, const Bounds& b, int depth, Scratch* s, MotionReport* r) const;
  // The most both links of a link pair travel over scratch a → b.
  static double LinkTravel(const Scratch& s, const SelfCollision::LinkPairRange& lp) {
    return s.link_travel[lp.link_a] + s.link_travel[lp.link_b];
  }
  // Whether link pair l's spheres are apart in `level`'s state: by its bound (level->links[l])
  // when that covers a sub-segment of `scale` alone, else by its sphere pairs' distances, which go
  // into level->pairs.
  bool PairsApart(Scratch* s, Scratch::Level* level, size_t l, double scale) const;
  // Whether the ends' clearances certify a sub-segment of `scale` for every sphere and link pair;
  // with `pending`, what they leave uncertified goes into its pending lists.
  bool Covered(double scale, const Bounds& a, const Bounds& b, const Scratch& s, Scratch::Level* pending) const;
  // The midpoint of level (its `mid` state) for what its segment's ends leave uncertified
  // (level->pending, pending_links), for a sub-segment of `scale`; everything else gets an
  // unbounded clearance. Whether those pending spheres and link pairs are free.
  bool EvaluatePending(Scratch* s, Scratch::Level* level, double scale) const;
  // Each sphere's distance from each revolute joint's axis at the scratch's kinematic state.
  void AxisDistances(const Kinematics& k, std::vector<double>* out) const;
  // Sphere travel bounds over scratch a → b from the lever arms (Create) or, tighter, from the
  // axis distances at both ends (see CheckMotionCertified); and their largest per link.
  void Travel(Scratch* s, bool from_axes) const;
  // The sub-segment (ta, tb] of scratch a → b checked at the states CheckMotionDiscrete checks on
  // a → b that fall inside it, and at tb: where certification samples, it refuses whatever the
  // discrete check of the whole motion would.
  bool Sample(double ta, double tb, Scratch* s, MotionReport* r) const;
  // Escape: whether state q keeps every sphere's clearance >= floor[i] (observed, under
  // kOccupied) and is free of self-collision, with gradients in s->checks; `valid` says whether
  // it is also a valid state with every clearance >= clear_to.
  bool AboveFloors(const double* q, Span<const float> floor, float clear_to, Scratch* s, bool* valid) const;
  // The most any sphere moves per unit of step (joint values): Σ_j lever_ij |step_j|, largest i.
  double LargestTravel(const double* step) const;

  std::shared_ptr<const RobotModel> model_;
  std::shared_ptr<const SelfCollision> self_;
  std::shared_ptr<const SphereChecker> environment_;
  CheckerConfig config_;
  std::vector<double> lever_;    // [sphere][joint]
  std::vector<uint8_t> distal_;  // [joint][joint]: the second joint lies beyond the first (moves with it)
  bool unknown_bounded_{false};  // the environment's unknown clearances bound every obstacle
};

}  // namespace clearance::planning
