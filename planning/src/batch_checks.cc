#include "clearance/planning/batch_checks.h"

#include <atomic>
#include <cmath>

#include "clearance/planning/planner.h"

namespace clearance::planning {
namespace {

// The first invalid state on a → b every motion_resolution (∞-norm), b included; when none is, a
// certified refusal's verdict: kEnvironment.
StateReport FirstInvalidOnSegment(const RobotChecker& checker, const double* a, const double* b,
                                  RobotChecker::Scratch* s) {
  const int n = checker.model().num_joints();
  double span = 0.0;
  for (int j = 0; j < n; ++j) span = std::max(span, std::abs(b[j] - a[j]));
  const int steps = std::max(1, static_cast<int>(std::ceil(span / checker.config().motion_resolution)));
  std::vector<double> q(n);
  StateReport last;
  for (int k = 1; k <= steps; ++k) {
    const double t = static_cast<double>(k) / steps;
    for (int j = 0; j < n; ++j) q[j] = a[j] + t * (b[j] - a[j]);
    last = checker.CheckState(q.data(), s);
    if (!last.valid()) return last;
  }
  last.verdict = Verdict::kEnvironment;
  return last;
}

}  // namespace

std::vector<StateReport> CheckStateBatch(const RobotChecker& checker, const double* q, size_t count, int threads) {
  const size_t n = static_cast<size_t>(checker.model().num_joints());
  std::vector<StateReport> reports(count);
  SplitWork(count, threads, 4096, [&](size_t, size_t begin, size_t end) {
    auto scratch = checker.NewScratch();
    checker.CheckStates(q + begin * n, end - begin, scratch.get(), reports.data() + begin);
  });
  return reports;
}

double MotionBatchSamples(const RobotChecker& checker, const double* from, const double* to, size_t count) {
  const size_t n = static_cast<size_t>(checker.model().num_joints());
  double total = 0.0;
  for (size_t i = 0; i < count; ++i) total += checker.MotionSamples(from + i * n, to + i * n);
  return total;
}

Expected<std::vector<MotionReport>> CheckMotionBatch(const RobotChecker& checker, const double* from, const double* to,
                                                     size_t count, bool certified, int threads,
                                                     const Deadline& deadline, const std::string& what) {
  const size_t n = static_cast<size_t>(checker.model().num_joints());
  std::vector<MotionReport> reports(count);
  std::atomic<bool> expired{false};
  SplitWork(count, threads, 64, [&](size_t, size_t begin, size_t end) {
    auto scratch = checker.NewScratch();
    scratch->deadline = &deadline;
    for (size_t i = begin; i < end && !scratch->Expired(); ++i) {
      const double* a = from + i * n;
      const double* b = to + i * n;
      // The motion checks take the start as valid.
      const StateReport start = checker.CheckState(a, scratch.get());
      if (!start.valid()) {
        reports[i] = MotionReport{false, 0.0, 1};
        continue;
      }
      reports[i] = certified ? checker.CheckMotionCertified(a, b, scratch.get())
                             : checker.CheckMotionDiscrete(a, b, scratch.get());
      reports[i].states_checked += 1;
    }
    if (scratch->expired) expired = true;
  });
  if (expired) return deadline.Check(what);
  return reports;
}

Expected<TrajectoryReport> CheckTrajectory(const RobotChecker& checker, const double* q, size_t count, bool certified,
                                           const Deadline& deadline, const std::string& what) {
  const size_t n = static_cast<size_t>(checker.model().num_joints());
  auto scratch = checker.NewScratch();
  scratch->deadline = &deadline;
  TrajectoryReport report;
  if (count > 0) {
    const StateReport first = checker.CheckState(q, scratch.get());
    if (!first.valid()) {
      report.valid = false;
      report.first_invalid = 0;
      report.verdict = first.verdict;
    }
  }
  for (size_t i = 1; i < count && report.valid; ++i) {
    const double* a = q + (i - 1) * n;
    const double* b = q + i * n;
    const MotionReport m = certified ? checker.CheckMotionCertified(a, b, scratch.get())
                                     : checker.CheckMotionDiscrete(a, b, scratch.get());
    if (m.valid) continue;
    report.valid = false;
    report.first_invalid = static_cast<int>(i);
    if (scratch->expired) break;
    report.verdict = FirstInvalidOnSegment(checker, a, b, scratch.get()).verdict;
  }
  if (scratch->expired || deadline.Expired()) return deadline.Check(what);
  std::vector<std::vector<double>> waypoints(count);
  for (size_t i = 0; i < count; ++i) waypoints[i].assign(q + i * n, q + (i + 1) * n);
  CLEARANCE_ASSIGN_OR_RETURN(
      report.min_clearance_m,
      MinClearanceAlongPath(checker, waypoints, checker.config().motion_resolution, deadline, what));
  return report;
}

bool MotionsCertified(const RobotChecker& checker, const std::vector<std::vector<double>>& waypoints,
                      const Deadline& deadline) {
  auto scratch = checker.NewScratch();
  scratch->deadline = &deadline;
  for (size_t i = 1; i < waypoints.size(); ++i) {
    if (!checker.CheckMotionCertified(waypoints[i - 1].data(), waypoints[i].data(), scratch.get()).valid) return false;
  }
  return true;
}

namespace {
// The spheres at state(s) for s in [0, count).
template <typename State>
std::vector<float> SpheresAt(std::shared_ptr<const RobotModel> model, size_t count, State state) {
  const size_t per_state = model->spheres().size();
  Kinematics kinematics(std::move(model));
  std::vector<float> out;
  out.reserve(count * per_state * 4);
  for (size_t s = 0; s < count; ++s) {
    kinematics.Update(state(s));
    for (const Eigen::Vector4f& sphere : kinematics.spheres()) out.insert(out.end(), sphere.data(), sphere.data() + 4);
  }
  return out;
}
}  // namespace

std::vector<float> SpheresAtStates(std::shared_ptr<const RobotModel> model, const double* q, size_t count) {
  const size_t n = static_cast<size_t>(model->num_joints());
  return SpheresAt(std::move(model), count, [&](size_t s) { return q + s * n; });
}

std::vector<float> SpheresAtStates(std::shared_ptr<const RobotModel> model,
                                   const std::vector<std::vector<double>>& waypoints) {
  return SpheresAt(std::move(model), waypoints.size(), [&](size_t s) { return waypoints[s].data(); });
}

}  // namespace clearance::planning
