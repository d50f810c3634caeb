#pragma once

#include <algorithm>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "clearance/mapping/status.h"

namespace clearance::bench {

/// --key value and --flag arguments after the subcommand. Unknown flags are errors.
class Args {
 public:
  /// known: flag names taking a value; switches: flags without one.
  static Expected<Args> Parse(int argc, char** argv, const std::vector<std::string>& known,
                              const std::vector<std::string>& switches);
  std::string Get(const std::string& key, const std::string& fallback) const;
  Expected<double> GetDouble(const std::string& key, double fallback) const;
  Expected<int> GetInt(const std::string& key, int fallback) const;
  bool Has(const std::string& key) const { return values_.count(key) > 0; }

 private:
  std::map<std::string, std::string> values_;
};

/// One flat JSON object, keys in insertion order.
class JsonObject {
 public:
  void Add(const std::string& key, const std::string& value);
  void Add(const std::string& key, const char* value) { Add(key, std::string(value)); }
  void Add(const std::string& key, double value);
  void Add(const std::string& key, long long value);
  void Add(const std::string& key, size_t value) { Add(key, static_cast<long long>(value)); }
  void Add(const std::string& key, int value) { Add(key, static_cast<long long>(value)); }
  void Add(const std::string& key, bool value);
  void AddNull(const std::string& key);
  /// An array of numbers (non-finite ones as null).
  void Add(const std::string& key, const std::vector<double>& values);
  std::string ToJson() const;
  /// Two aligned columns for people.
  std::string ToTable() const;

 private:
  std::vector<std::pair<std::string, std::string>> fields_;  // key, JSON-encoded value
};

/// The whole file at `path`, or "" when it cannot be read.
std::string ReadFile(const std::string& path);

/// Prints `help` to stdout and returns true when --help is among the arguments.
bool HelpRequested(int argc, char** argv, const char* help);
/// Prints "clearance-bench BENCHMARK: STATUS" to stderr; returns the exit code for bad usage, 2.
int Fail(const char* benchmark, const Status& status);

/// --plain-sites (crossings only) and --sites LIST (a comma list of edge, frontier, return, or
/// none) set the three conservative-site options of an ESDF config; absent, they stay as given
/// (the daemon's default). Unknown names are errors.
Status ApplySiteFlags(const Args& args, bool* edge, bool* frontier, bool* returns);

double Median(std::vector<double> v);
double Percentile(std::vector<double> v, double p);
double Mean(const std::vector<double>& v);

int RunTsdf(int argc, char** argv);
int RunEsdf(int argc, char** argv);
int RunQuery(int argc, char** argv);
int RunService(int argc, char** argv);
int RunSoak(int argc, char** argv);
int RunChecks(int argc, char** argv);
int RunPlan(int argc, char** argv);
int RunDeadlines(int argc, char** argv);

}  // namespace clearance::bench
