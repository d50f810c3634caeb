#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <variant>

namespace clearance {

/// Canonical error codes, named as gRPC names them so the server maps them one to one.
enum class StatusCode {
  kOk = 0,
  kCancelled,
  kUnknown,
  kInvalidArgument,
  kDeadlineExceeded,
  kNotFound,
  kAlreadyExists,
  kPermissionDenied,
  kResourceExhausted,
  kFailedPrecondition,
  kAborted,
  kOutOfRange,
  kUnimplemented,
  kInternal,
  kUnavailable,
  kDataLoss,
  kUnauthenticated,
};

/// A code plus a message naming what is wrong. Cheap to copy when ok.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status Ok() { return Status(); }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  /// "INVALID_ARGUMENT: depth image is 10x10 but the camera is 640x480".
  std::string ToString() const;

 private:
  StatusCode code_{StatusCode::kOk};  // kOk means success; message is then empty
  std::string message_;               // names the offending field and value
};

inline Status InvalidArgument(std::string m) { return {StatusCode::kInvalidArgument, std::move(m)}; }
inline Status NotFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
inline Status FailedPrecondition(std::string m) { return {StatusCode::kFailedPrecondition, std::move(m)}; }
inline Status DataLoss(std::string m) { return {StatusCode::kDataLoss, std::move(m)}; }
inline Status Internal(std::string m) { return {StatusCode::kInternal, std::move(m)}; }
inline Status Unimplemented(std::string m) { return {StatusCode::kUnimplemented, std::move(m)}; }
inline Status OutOfRange(std::string m) { return {StatusCode::kOutOfRange, std::move(m)}; }
inline Status ResourceExhausted(std::string m) { return {StatusCode::kResourceExhausted, std::move(m)}; }

/// A value or the Status saying why there is none. The call sites match std::expected
/// (has_value, value, operator*, operator->, error), so moving to C++23 changes no caller.
/// Name of a code ("INVALID_ARGUMENT"), for messages and logs.
inline const char* StatusCodeName(StatusCode code) {
  switch (code) {
    case StatusCode::kOk:
      return "OK";
    case StatusCode::kCancelled:
      return "CANCELLED";
    case StatusCode::kUnknown:
      return "UNKNOWN";
    case StatusCode::kInvalidArgument:
      return "INVALID_ARGUMENT";
    case StatusCode::kDeadlineExceeded:
      return "DEADLINE_EXCEEDED";
    case StatusCode::kNotFound:
      return "NOT_FOUND";
    case StatusCode::kAlreadyExists:
      return "ALREADY_EXISTS";
    case StatusCode::kPermissionDenied:
      return "PERMISSION_DENIED";
    case StatusCode::kResourceExhausted:
      return "RESOURCE_EXHAUSTED";
    case StatusCode::kFailedPrecondition:
      return "FAILED_PRECONDITION";
    case StatusCode::kAborted:
      return "ABORTED";
    case StatusCode::kOutOfRange:
      return "OUT_OF_RANGE";
    case StatusCode::kUnimplemented:
      return "UNIMPLEMENTED";
    case StatusCode::kInternal:
      return "INTERNAL";
    case StatusCode::kUnavailable:
      return "UNAVAILABLE";
    case StatusCode::kDataLoss:
      return "DATA_LOSS";
    case StatusCode::kUnauthenticated:
      return "UNAUTHENTICATED";
  }
  return "UNKNOWN";
}

inline std::string Status::ToString() const {
  if (ok()) return "OK";
  return std::string(StatusCodeName(code_)) + ": " + message_;
}

template <typename T>
class [[nodiscard]] Expected {
 public:
  Expected(T value) : data_(std::move(value)) {}        // NOLINT: implicit like std::expected
  Expected(Status status) : data_(std::move(status)) {  // NOLINT
    if (std::get<Status>(data_).ok()) data_ = Status(StatusCode::kInternal, "Expected built from an ok Status");
  }

  bool has_value() const { return data_.index() == 0; }
  explicit operator bool() const { return has_value(); }
  T& value() & { return std::get<T>(data_); }
  const T& value() const& { return std::get<T>(data_); }
  T&& value() && { return std::get<T>(std::move(data_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  const Status& error() const { return std::get<Status>(data_); }
  /// Ok when a value is held, else the error.
  Status status() const { return has_value() ? Status::Ok() : error(); }

 private:
  std::variant<T, Status> data_;
};

}  // namespace clearance

#define CLEARANCE_CONCAT_INNER(a, b) a##b
#define CLEARANCE_CONCAT(a, b) CLEARANCE_CONCAT_INNER(a, b)

/// Returns the Status from the enclosing function when it is not ok.
#define CLEARANCE_RETURN_IF_ERROR(expr)                    \
  do {                                                     \
    ::clearance::Status clearance_status_ = (expr);        \
    if (!clearance_status_.ok()) return clearance_status_; \
  } while (0)

/// `CLEARANCE_ASSIGN_OR_RETURN(T x, MakeT());` declares x from an Expected or returns its error.
#define CLEARANCE_ASSIGN_OR_RETURN(decl, expr)                      \
  auto CLEARANCE_CONCAT(clearance_expected_, __LINE__) = (expr);    \
  if (!CLEARANCE_CONCAT(clearance_expected_, __LINE__).has_value()) \
    return CLEARANCE_CONCAT(clearance_expected_, __LINE__).error(); \
  decl = std::move(CLEARANCE_CONCAT(clearance_expected_, __LINE__).value())

/// Invariant checks for our own bugs. CHECK is always on; DCHECK only in debug builds.
#define CLEARANCE_CHECK(cond)                                                                 \
  do {                                                                                        \
    if (!(cond)) {                                                                            \
      std::fprintf(stderr, "%s:%d: CLEARANCE_CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                                           \
    }                                                                                         \
  } while (0)
#ifdef NDEBUG
#define CLEARANCE_DCHECK(cond) \
  do {                         \
  } while (0)
#else
#define CLEARANCE_DCHECK(cond) CLEARANCE_CHECK(cond)
#endif
