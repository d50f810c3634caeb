// clearance-bench: in-process benchmarks of every module, reported as JSON (--json) or a table.

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "bench_common.h"

namespace clearance::bench {

Expected<Args> Args::Parse(int argc, char** argv, const std::vector<std::string>& known,
                           const std::vector<std::string>& switches) {
  Args args;
  for (int i = 0; i < argc; ++i) {
    const std::string a = argv[i];
    if (a.rfind("--", 0) != 0) return InvalidArgument("unexpected argument '" + a + "'");
    const std::string key = a.substr(2);
    if (std::find(switches.begin(), switches.end(), key) != switches.end()) {
      args.values_[key] = "1";
      continue;
    }
    if (std::find(known.begin(), known.end(), key) == known.end()) return InvalidArgument("unknown flag '" + a + "'");
    if (i + 1 >= argc) return InvalidArgument("flag '" + a + "' needs a value");
    args.values_[key] = argv[++i];
  }
  return args;
}

std::string Args::Get(const std::string& key, const std::string& fallback) const {
  auto it = values_.find(key);
  return it == values_.end() ? fallback : it->second;
}

Expected<double> Args::GetDouble(const std::string& key, double fallback) const {
  auto it = values_.find(key);
  if (it == values_.end()) return fallback;
  char* end = nullptr;
  const double v = std::strtod(it->second.c_str(), &end);
  if (end == it->second.c_str() || *end != '\0' || !std::isfinite(v)) {
    return InvalidArgument("--" + key + " expects a number, got '" + it->second + "'");
  }
  return v;
}

Expected<int> Args::GetInt(const std::string& key, int fallback) const {
  auto it = values_.find(key);
  if (it == values_.end()) return fallback;
  char* end = nullptr;
  const long v = std::strtol(it->second.c_str(), &end, 10);
  if (end == it->second.c_str() || *end != '\0')
    return InvalidArgument("--" + key + " expects an integer, got '" + it->second + "'");
  return static_cast<int>(v);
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

Status ApplySiteFlags(const Args& args, bool* edge, bool* frontier, bool* returns) {
  if (args.Has("plain-sites")) *edge = *frontier = *returns = false;
  if (!args.Has("sites")) return Status::Ok();
  const std::string list = args.Get("sites", "");
  bool chosen[3] = {false, false, false};
  std::stringstream in(list);
  for (std::string name; std::getline(in, name, ',');) {
    if (name == "edge") {
      chosen[0] = true;
    } else if (name == "frontier") {
      chosen[1] = true;
    } else if (name == "return") {
      chosen[2] = true;
    } else if (name != "none" || list != "none") {
      return InvalidArgument("--sites takes a comma list of edge, frontier, return, or none; got '" + list + "'");
    }
  }
  *edge = chosen[0];
  *frontier = chosen[1];
  *returns = chosen[2];
  return Status::Ok();
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

bool HelpRequested(int argc, char** argv, const char* help) {
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--help") == 0) {
      std::fputs(help, stdout);
      return true;
    }
  }
  return false;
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
  const char* usage =
      "usage: clearance-bench tsdf --dataset SPEC [--voxel-size M] [--integrator "
      "projective|simple|merged|fast|octomap]\n"
      "                           [--threads N] [--repeat N] [--frames N] [--json] ...\n"
      "       clearance-bench esdf --dataset SPEC [--voxel-size M] [--esdf incremental|batch] [--json] ...\n"
      "       clearance-bench query --dataset SPEC [--voxel-size M] [--spheres N] [--json] ...\n"
      "       clearance-bench service [--dataset SPEC] [--voxel-size M] [--json] ...\n"
      "       clearance-bench checks [--robot URDF] [--voxel-size M] [--json] ...\n"
      "       clearance-bench plan [--problems TAR] [--planner NAME] [--time-limit S] [--json] ...\n"
      "       clearance-bench soak [--minutes M] [--voxel-size M] [--clients N] [--json]\n"
      "       clearance-bench deadlines [--voxel-size M] [--deadline-ms MS] [--budget-s S] [--json]\n"
      "       clearance-bench tsdf|esdf|query|service|soak|deadlines|checks|plan --help   for every flag\n";
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0) {
    std::fputs(usage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string command = argv[1];
  if (command == "tsdf") return clearance::bench::RunTsdf(argc - 2, argv + 2);
  if (command == "esdf") return clearance::bench::RunEsdf(argc - 2, argv + 2);
  if (command == "query") return clearance::bench::RunQuery(argc - 2, argv + 2);
  if (command == "service") return clearance::bench::RunService(argc - 2, argv + 2);
  if (command == "soak") return clearance::bench::RunSoak(argc - 2, argv + 2);
  if (command == "checks") return clearance::bench::RunChecks(argc - 2, argv + 2);
  if (command == "plan") return clearance::bench::RunPlan(argc - 2, argv + 2);
  if (command == "deadlines") return clearance::bench::RunDeadlines(argc - 2, argv + 2);
  std::fprintf(stderr, "clearance-bench: unknown benchmark '%s'\n%s", command.c_str(), usage);
  return 2;
}
