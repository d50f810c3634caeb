#pragma once

// What every `clearance` command shares: how failures are printed and numbers are read.

#include <string>
#include <vector>

#include <grpcpp/support/status.h>

namespace clearance::cli {

/// Prints "clearance: message" to stderr; returns the exit code 1.
int Fail(const std::string& message);
/// Prints "clearance: <what> failed: <message> (<code>)" to stderr; returns 1.
int FailRpc(const char* what, const grpc::Status& s);
/// One finite number, the whole string.
bool ParseDouble(const std::string& text, double* out);
/// A whole number in [1, max] (no sign, no fraction, no exponent), the whole string.
bool ParseCount(const std::string& text, long max, long* out);
/// Finite numbers separated by `separator` (at least one; every item a number).
bool ParseNumbers(const std::string& text, char separator, std::vector<double>* out);

}  // namespace clearance::cli
