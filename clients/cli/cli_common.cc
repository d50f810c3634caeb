#include "cli_common.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "clearance/client/client.h"

namespace clearance::cli {

int Fail(const std::string& message) {
  std::fprintf(stderr, "clearance: %s\n", message.c_str());
  return 1;
}

int FailRpc(const char* what, const grpc::Status& s) {
  std::fprintf(stderr, "clearance: %s failed: %s\n", what, client::StatusText(s).c_str());
  return 1;
}

bool ParseDouble(const std::string& text, double* out) {
  char* end = nullptr;
  *out = std::strtod(text.c_str(), &end);
  return !text.empty() && *end == '\0' && std::isfinite(*out);
}

bool ParseCount(const std::string& text, long max, long* out) {
  if (text.empty() || text.size() > 18 || text.find_first_not_of("0123456789") != std::string::npos) return false;
  *out = std::strtol(text.c_str(), nullptr, 10);
  return *out >= 1 && *out <= max;
}

bool ParseNumbers(const std::string& text, char separator, std::vector<double>* out) {
  out->clear();
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, separator);) {
    double v;
    if (!ParseDouble(item, &v)) return false;
    out->push_back(v);
  }
  return !out->empty();
}

}  // namespace clearance::cli
