#pragma once

// The checks the `clearance` commands' options share (CLI11 validators): each names what it
// expects, and CLI11 prefixes the option's name ("--frame-stride: must be a whole number ...").

#include <CLI/CLI.hpp>

#include <cerrno>
#include <cstdlib>
#include <string>
#include <utility>

#include "cli_common.h"

namespace clearance::cli {

/// The largest count a count option takes (frames, states).
inline constexpr long kMaxCount = 1'000'000'000;

/// A finite number that `holds`, else "must be <what>, got '...'" (CLI11 alone reads "nan" and "inf").
template <typename Predicate>
CLI::Validator NumberValidator(Predicate holds, std::string what, std::string name) {
  return CLI::Validator(
      [holds, what](std::string& text) {
        double v;
        return ParseDouble(text, &v) && holds(v) ? std::string() : "must be " + what + ", got '" + text + "'";
      },
      "", std::move(name));
}

/// A finite number.
inline CLI::Validator Finite() {
  return NumberValidator([](double) { return true; }, "a finite number", "finite");
}

/// A finite number above 0.
inline CLI::Validator Positive() {
  return NumberValidator([](double v) { return v > 0; }, "a number > 0", "positive");
}

/// A finite number at or above 0.
inline CLI::Validator NonNegative() {
  return NumberValidator([](double v) { return v >= 0; }, "a number >= 0", "non-negative");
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

/// Errors name the program, the command they are in and where its help is:
/// "PROGRAM: --frames: must be ... (see PROGRAM COMMAND --help)".
inline void NameFailures(CLI::App* app) {
  app->failure_message([](const CLI::App* root, const CLI::Error& e) {
    std::string name = root->get_name();  // and the command the error is in, when one was given
    if (const std::vector<CLI::App*> given = root->get_subcommands(); !given.empty()) {
      name += " " + given.front()->get_name();
    }
    return root->get_name() + ": " + std::string(e.what()) + " (see " + name + " --help)\n";
  });
}

/// Parses the command line: -1 when the program goes on, else the exit code (0 after --help,
/// 2 for a wrong command line, its error printed).
inline int ParseCommandLine(CLI::App* app, int argc, char** argv) {
  try {
    app->parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app->exit(e);
  } catch (const CLI::ParseError& e) {
    app->exit(e);
    return 2;
  }
  return -1;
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
