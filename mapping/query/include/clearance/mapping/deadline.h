#pragma once

#include <chrono>
#include <functional>
#include <string>
#include <utility>

#include "clearance/mapping/status.h"

namespace clearance {

/// When a piece of long work must stop: a point in time, and optionally a cancellation test
/// (the RPC's "client went away"). Long loops call Expired() at their boundaries (planner
/// iterations, optimiser steps, motion samples) and return Check()'s status. Cheap to copy;
/// const methods are thread-safe when the cancellation test is.
class Deadline {
 public:
  using Clock = std::chrono::steady_clock;

  /// Never().
  Deadline() : Deadline(Clock::time_point::max(), nullptr) {}

  /// Never expires (and is never cancelled).
  static Deadline Never() { return Deadline(Clock::time_point::max(), nullptr); }
  /// Expires `seconds` from now (<= 0: already expired).
  static Deadline In(double seconds) {
    if (!(seconds < 1e9)) return Never();
    return Deadline(Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                       std::chrono::duration<double>(seconds > 0.0 ? seconds : 0.0)),
                    nullptr);
  }
  /// Expires at `at`, or as soon as `cancelled()` returns true.
  static Deadline At(Clock::time_point at, std::function<bool()> cancelled = nullptr) {
    return Deadline(at, std::move(cancelled));
  }

  /// The earlier of this deadline and `seconds` from now; keeps the cancellation test.
  Deadline Within(double seconds) const {
    Deadline d = In(seconds);
    if (at_ < d.at_) d.at_ = at_;
    d.cancelled_ = cancelled_;
    return d;
  }

  /// The same time limit without the cancellation test: for work handed to another thread that
  /// may outlive what the test reads (an RPC's context).
  Deadline TimeOnly() const { return Deadline(at_, nullptr); }

  bool Expired() const { return Clock::now() >= at_ || (cancelled_ && cancelled_()); }
  bool cancelled() const { return cancelled_ && cancelled_(); }
  /// Seconds left (0 when expired; a large number for Never()).
  double remaining_s() const {
    if (at_ == Clock::time_point::max()) return 1e18;
    const double s = std::chrono::duration<double>(at_ - Clock::now()).count();
    return s > 0.0 ? s : 0.0;
  }
  Clock::time_point at() const { return at_; }

  /// Ok while time is left; else CANCELLED or DEADLINE_EXCEEDED naming `what` was stopped.
  Status Check(const std::string& what) const {
    if (Clock::now() >= at_) return Status(StatusCode::kDeadlineExceeded, what + " stopped at the caller's deadline");
    if (cancelled()) return Status(StatusCode::kCancelled, what + " stopped: the caller cancelled");
    return Status::Ok();
  }

 private:
  Deadline(Clock::time_point at, std::function<bool()> cancelled) : at_(at), cancelled_(std::move(cancelled)) {}

  Clock::time_point at_;
  std::function<bool()> cancelled_;  // may be empty
};

}  // namespace clearance
