#pragma once

#include <algorithm>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "cli_options.h"  // the `clearance` CLI's validators: Finite, Positive, Count, Seed, ...

#include "clearance/mapping/status.h"

namespace clearance::bench {

using cli::Count;
using cli::Finite;
using cli::NonNegative;
using cli::Positive;

/// A benchmark's subcommand, once its options are parsed: runs it and returns the exit code.
using Run = std::function<int()>;

/// Where a benchmark's scans come from (`--dataset`, `--frames`, `--frame-stride`,
/// `--render-threads`): the same names and checks in every benchmark that reads a dataset.
struct DatasetFlags {
  std::string dataset;
  int frames{0};          // 0: all
  int frame_stride{1};    // rendered datasets: every N-th pose
  int render_threads{2};  // rendered datasets
};
/// Adds the dataset options to `command`; `fallback` non-empty: --dataset defaults to it, else it is required.
void AddDatasetFlags(CLI::App* command, DatasetFlags* flags, const std::string& fallback = "");

/// `--plain-sites` and `--sites LIST` (a comma list of edge, frontier, return, or none): the
/// three conservative-site options of an ESDF config, for experiments; absent, the daemon's.
struct SiteFlags {
  bool plain{false};
  std::vector<std::string> sites;  // given: exactly these
  bool given{false};
};
void AddSiteFlags(CLI::App* command, SiteFlags* flags, const std::string& what = "");
/// Sets the three options from the flags (unchanged when neither flag was given).
void ApplySiteFlags(const SiteFlags& flags, bool* edge, bool* frontier, bool* returns);

/// `--json`: one JSON object per result line instead of a table.
void AddJsonFlag(CLI::App* command, bool* json);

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

/// Prints "clearance-bench BENCHMARK: STATUS" to stderr; returns the exit code for bad usage, 2.
int Fail(const char* benchmark, const Status& status);

double Median(std::vector<double> v);
double Percentile(std::vector<double> v, double p);
double Mean(const std::vector<double>& v);

/// Each benchmark adds its subcommand (named as the function) and its options to `app`.
Run AddTsdf(CLI::App* app);
Run AddEsdf(CLI::App* app);
Run AddQuery(CLI::App* app);
Run AddService(CLI::App* app);
Run AddSoak(CLI::App* app);
Run AddChecks(CLI::App* app);
Run AddPlan(CLI::App* app);
Run AddDeadlines(CLI::App* app);

}  // namespace clearance::bench
