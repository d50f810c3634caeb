#include "clearance/client/ompl_adapter.h"

#include <limits>

namespace clearance::client {
namespace ob = ompl::base;

ServiceStateValidityChecker::ServiceStateValidityChecker(const ob::SpaceInformationPtr& si,
                                                         std::shared_ptr<Client> client, StateSpheres spheres,
                                                         ServiceCheckOptions options)
    : ob::StateValidityChecker(si), client_(std::move(client)), spheres_(std::move(spheres)), options_(options) {
  specs_.clearanceComputationType = ob::StateValidityCheckerSpecs::EXACT;
}

bool ServiceStateValidityChecker::CheckStates(const std::vector<const ob::State*>& states,
                                              std::vector<bool>* valid) const {
  std::vector<float> xyzr;
  std::vector<size_t> first(states.size() + 1, 0);
  valid->assign(states.size(), false);
  for (size_t i = 0; i < states.size(); ++i) {
    first[i] = xyzr.size() / 4;
    if (si_->satisfiesBounds(states[i])) spheres_(states[i], &xyzr);
  }
  first[states.size()] = xyzr.size() / 4;
  SphereResult result;
  if (!xyzr.empty()) {
    const grpc::Status s = client_->CheckSpheres(xyzr, options_.margin_m, &result, options_.unknown);
    if (!s.ok()) {
      std::lock_guard<std::mutex> lock(mutex_);
      last_error_ = s;
      return false;
    }
  }
  for (size_t i = 0; i < states.size(); ++i) {
    if (!si_->satisfiesBounds(states[i])) continue;
    bool ok = true;
    for (size_t k = first[i]; k < first[i + 1] && ok; ++k) ok = result.free[k] != 0;
    (*valid)[i] = ok;
  }
  return true;
}

bool ServiceStateValidityChecker::isValid(const ob::State* state) const {
  std::vector<bool> valid;
  return CheckStates({state}, &valid) && valid[0];
}

double ServiceStateValidityChecker::clearance(const ob::State* state) const {
  std::vector<float> xyzr;
  spheres_(state, &xyzr);
  if (xyzr.empty()) return std::numeric_limits<double>::infinity();
  SphereResult result;
  const grpc::Status s = client_->CheckSpheres(xyzr, options_.margin_m, &result, options_.unknown);
  if (!s.ok()) {
    std::lock_guard<std::mutex> lock(mutex_);
    last_error_ = s;
    return -std::numeric_limits<double>::infinity();
  }
  double c = std::numeric_limits<double>::infinity();
  for (float v : result.clearances_m) c = std::min(c, static_cast<double>(v));
  return c;
}

grpc::Status ServiceStateValidityChecker::last_error() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return last_error_;
}

ServiceMotionValidator::ServiceMotionValidator(const ob::SpaceInformationPtr& si,
                                               std::shared_ptr<ServiceStateValidityChecker> checker)
    : ob::MotionValidator(si), checker_(std::move(checker)) {}

unsigned ServiceMotionValidator::FirstInvalid(const ob::State* s1, const ob::State* s2, unsigned n) const {
  std::vector<ob::State*> owned;
  std::vector<const ob::State*> states;
  for (unsigned j = 1; j <= n; ++j) {  // s1 is valid by OMPL's contract; s2 is checked too
    ob::State* s = si_->allocState();
    si_->getStateSpace()->interpolate(s1, s2, static_cast<double>(j) / n, s);
    owned.push_back(s);
    states.push_back(s);
  }
  std::vector<bool> valid;
  const bool called = checker_->CheckStates(states, &valid);
  unsigned first = n + 1;
  for (unsigned j = 0; j < n; ++j) {
    if (!called || !valid[j]) {
      first = j + 1;
      break;
    }
  }
  for (ob::State* s : owned) si_->freeState(s);
  return first;
}

bool ServiceMotionValidator::checkMotion(const ob::State* s1, const ob::State* s2) const {
  const unsigned n = std::max(1u, si_->getStateSpace()->validSegmentCount(s1, s2));
  const bool ok = FirstInvalid(s1, s2, n) == n + 1;
  if (ok) {
    valid_++;
  } else {
    invalid_++;
  }
  return ok;
}

bool ServiceMotionValidator::checkMotion(const ob::State* s1, const ob::State* s2,
                                         std::pair<ob::State*, double>& last_valid) const {
  const unsigned n = std::max(1u, si_->getStateSpace()->validSegmentCount(s1, s2));
  const unsigned first = FirstInvalid(s1, s2, n);
  if (first == n + 1) {
    valid_++;
    return true;
  }
  last_valid.second = static_cast<double>(first - 1) / n;
  if (last_valid.first != nullptr) si_->getStateSpace()->interpolate(s1, s2, last_valid.second, last_valid.first);
  invalid_++;
  return false;
}

}  // namespace clearance::client
