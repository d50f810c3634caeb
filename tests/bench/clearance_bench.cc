// clearance-bench: in-process benchmarks of every module, reported as JSON (--json) or a table.

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "bench_common.h"

namespace clearance::bench {

void AddDatasetFlags(CLI::App* command, DatasetFlags* flags, const std::string& fallback) {
  CLI::Option* dataset = command->add_option(
      "--dataset", flags->dataset, "replica:DIR | replica-render:DIR | 3dmatch:DIR | ply:DIR | synthetic:room");
  if (fallback.empty()) {
    dataset->required();
  } else {
    flags->dataset = fallback;
    dataset->capture_default_str();
  }
  command->add_option("--frames", flags->frames, "at most this many frames (default: all)")->check(Count());
  command->add_option("--frame-stride", flags->frame_stride, "rendered datasets: every N-th pose")
      ->check(Count())
      ->capture_default_str();
  command->add_option("--render-threads", flags->render_threads, "rendered datasets: render threads")
      ->check(Count())
      ->capture_default_str();
}

void AddSiteFlags(CLI::App* command, SiteFlags* flags, const std::string& what) {
  CLI::Option* plain = command->add_flag(
      "--plain-sites", flags->plain,
      what +
          "ESDF sites at TSDF crossings only: no edge, frontier or return sites (the daemon's default has all "
          "three), for comparison");
  command
      ->add_option("--sites", flags->sites,
                   what + "which of edge,frontier,return are on (none: plain), for experiments")
      ->delimiter(',')
      ->check(CLI::IsMember({"edge", "frontier", "return", "none"}))
      ->excludes(plain)
      ->each([flags](const std::string&) { flags->given = true; });
}

void ApplySiteFlags(const SiteFlags& flags, bool* edge, bool* frontier, bool* returns) {
  if (flags.plain) *edge = *frontier = *returns = false;
  if (!flags.given) return;
  const auto on = [&](const char* name) {
    return std::find(flags.sites.begin(), flags.sites.end(), name) != flags.sites.end();
  };
  *edge = on("edge");
  *frontier = on("frontier");
  *returns = on("return");
}

void AddJsonFlag(CLI::App* command, bool* json) {
  command->add_flag("--json", *json, "one JSON object per line instead of a table");
}

namespace {
std::string Escape(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\u%04x", c);
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}
}  // namespace

void JsonObject::Add(const std::string& key, const std::string& value) { fields_.push_back({key, Escape(value)}); }
void JsonObject::Add(const std::string& key, double value) {
  if (!std::isfinite(value)) return AddNull(key);
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6g", value);
  fields_.push_back({key, buf});
}
void JsonObject::Add(const std::string& key, long long value) { fields_.push_back({key, std::to_string(value)}); }
void JsonObject::Add(const std::string& key, bool value) { fields_.push_back({key, value ? "true" : "false"}); }
void JsonObject::AddNull(const std::string& key) { fields_.push_back({key, "null"}); }
void JsonObject::Add(const std::string& key, const std::vector<double>& values) {
  std::string out = "[";
  char buf[64];
  for (size_t i = 0; i < values.size(); ++i) {
    if (std::isfinite(values[i])) {
      std::snprintf(buf, sizeof(buf), "%.6g", values[i]);
    } else {
      std::snprintf(buf, sizeof(buf), "null");
    }
    out += (i ? "," : "") + std::string(buf);
  }
  fields_.push_back({key, out + "]"});
}

std::string JsonObject::ToJson() const {
  std::string out = "{";
  for (size_t i = 0; i < fields_.size(); ++i) {
    out += (i ? ", " : "") + Escape(fields_[i].first) + ": " + fields_[i].second;
  }
  return out + "}";
}

std::string JsonObject::ToTable() const {
  size_t width = 0;
  for (const auto& f : fields_) width = std::max(width, f.first.size());
  std::ostringstream out;
  for (const auto& f : fields_) {
    std::string v = f.second;
    if (v.size() >= 2 && v.front() == '"') v = v.substr(1, v.size() - 2);
    out << f.first << std::string(width + 2 - f.first.size(), ' ') << v << "\n";
  }
  return out.str();
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int Fail(const char* benchmark, const Status& status) {
  std::fprintf(stderr, "clearance-bench %s: %s\n", benchmark, status.ToString().c_str());
  return 2;
}

double Median(std::vector<double> v) { return Percentile(std::move(v), 50.0); }

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double rank = p / 100.0 * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(rank));
  const size_t hi = std::min(v.size() - 1, lo + 1);
  return v[lo] + (v[hi] - v[lo]) * (rank - static_cast<double>(lo));
}

double Mean(const std::vector<double>& v) {
  if (v.empty()) return NAN;
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

}  // namespace clearance::bench

int main(int argc, char** argv) {
  using namespace clearance::bench;
  CLI::App app{
      "clearance-bench: in-process benchmarks of every module, reported as a table or JSON (--json). "
      "`clearance-bench BENCHMARK --help` describes a benchmark's options.",
      "clearance-bench"};
  app.require_subcommand(1);
  clearance::cli::NameFailures(&app);
  const std::vector<std::pair<CLI::App*, Run>> benchmarks = [&] {
    std::vector<std::pair<CLI::App*, Run>> all;
    for (Run (*add)(CLI::App*) : {AddTsdf, AddEsdf, AddQuery, AddService, AddSoak, AddDeadlines, AddChecks, AddPlan}) {
      Run run = add(&app);
      all.emplace_back(app.get_subcommands({}).back(), std::move(run));
    }
    return all;
  }();
  if (const int code = clearance::cli::ParseCommandLine(&app, argc, argv); code >= 0) return code;
  for (const auto& [command, run] : benchmarks) {
    if (command->parsed()) return run();
  }
  return 2;  // require_subcommand(1) makes this unreachable
}
