#pragma once

// The checks the `clearance` commands' options share (CLI11 validators): each names what it
// expects, and CLI11 prefixes the option's name ("--frame-stride: must be a whole number ...").

#include <CLI/CLI.hpp>

#include <cerrno>
#include <cstdlib>
#include <string>

#include "cli_common.h"

namespace clearance::cli {

/// The largest count a count option takes (frames, states).
inline constexpr long kMaxCount = 1'000'000'000;

/// A finite number (CLI11 alone reads "nan" and "inf").
inline CLI::Validator Finite() {
  return CLI::Validator(
      [](std::string& text) {
        double v;
        return ParseDouble(text, &v) ? std::string() : "must be a finite number, got '" + text + "'";
      },
      "", "finite");
}

/// A finite number above 0.
inline CLI::Validator Positive() {
  return CLI::Validator(
      [](std::string& text) {
        double v;
        return ParseDouble(text, &v) && v > 0 ? std::string() : "must be a number > 0, got '" + text + "'";
      },
      "", "positive");
}

/// A finite number at or above 0.
inline CLI::Validator NonNegative() {
  return CLI::Validator(
      [](std::string& text) {
        double v;
        return ParseDouble(text, &v) && v >= 0 ? std::string() : "must be a number >= 0, got '" + text + "'";
      },
      "", "non-negative");
}

/// A whole number in [1, kMaxCount]: no sign, fraction or exponent.
inline CLI::Validator Count() {
  return CLI::Validator(
      [](std::string& text) {
        long v;
        return ParseCount(text, kMaxCount, &v)
                   ? std::string()
                   : "must be a whole number in [1, " + std::to_string(kMaxCount) + "], got '" + text + "'";
      },
      "", "count");
}

/// A planner seed: a whole number in [1, 2^64 - 1] (0 would mean "unseeded").
inline CLI::Validator Seed() {
  return CLI::Validator(
      [](std::string& text) {
        char* end = nullptr;
        errno = 0;
        const unsigned long long seed = std::strtoull(text.c_str(), &end, 10);
        const bool ok = !text.empty() && text[0] != '-' && text[0] != '+' && *end == '\0' && errno == 0 && seed != 0;
        return ok ? std::string() : "must be a positive integer (the same seed, the same path), got '" + text + "'";
      },
      "", "seed");
}

}  // namespace clearance::cli
