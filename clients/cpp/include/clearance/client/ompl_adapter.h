#pragma once

// Lets a planner's own OMPL setup check states and motions through clearanced. The planner says
// which spheres must be free at a state (its robot's collision spheres there); states become
// one CheckSpheres call, and a motion becomes one call holding every interpolated state's
// spheres. Thread-safe as far as the Client is; the sphere function must be too.

#include <functional>
#include <memory>
#include <vector>

#include <ompl/base/MotionValidator.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/StateValidityChecker.h>

#include "clearance/client/client.h"

namespace clearance::client {

/// Appends the spheres (x, y, z, r, world frame, metres) that must be free at `state`.
using StateSpheres = std::function<void(const ompl::base::State* state, std::vector<float>* xyzr)>;

struct ServiceCheckOptions {
  float margin_m{0.0f};                                    // free when clearance > margin
  v1::UnknownPolicy unknown{v1::UNKNOWN_POLICY_OCCUPIED};  // what unobserved space counts as
};

/// A state is valid when it satisfies the space's bounds and every sphere is free. A call that
/// fails (daemon unreachable after the client's retries) makes the state invalid, never valid.
class ServiceStateValidityChecker final : public ompl::base::StateValidityChecker {
 public:
  ServiceStateValidityChecker(const ompl::base::SpaceInformationPtr& si, std::shared_ptr<Client> client,
                              StateSpheres spheres, ServiceCheckOptions options = {});
  bool isValid(const ompl::base::State* state) const override;
  /// The smallest sphere clearance (negative in collision; -inf when the call failed).
  double clearance(const ompl::base::State* state) const override;
  /// Checks many states in one call; valid[i] for states[i]. False when the call failed.
  bool CheckStates(const std::vector<const ompl::base::State*>& states, std::vector<bool>* valid) const;
  /// The last failed call's status (OK when none failed).
  grpc::Status last_error() const;

 private:
  std::shared_ptr<Client> client_;
  StateSpheres spheres_;
  ServiceCheckOptions options_;
  mutable std::mutex mutex_;
  mutable grpc::Status last_error_;
};

/// Discrete motion checks at the space's longest valid segment fraction, all interpolated states
/// in one CheckSpheres call.
class ServiceMotionValidator final : public ompl::base::MotionValidator {
 public:
  ServiceMotionValidator(const ompl::base::SpaceInformationPtr& si,
                         std::shared_ptr<ServiceStateValidityChecker> checker);
  bool checkMotion(const ompl::base::State* s1, const ompl::base::State* s2) const override;
  bool checkMotion(const ompl::base::State* s1, const ompl::base::State* s2,
                   std::pair<ompl::base::State*, double>& last_valid) const override;

 private:
  /// Index of the first invalid state of the n+1 states along s1→s2 (n+1 when all are valid).
  unsigned FirstInvalid(const ompl::base::State* s1, const ompl::base::State* s2, unsigned n) const;
  std::shared_ptr<ServiceStateValidityChecker> checker_;
};

}  // namespace clearance::client
