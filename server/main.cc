// clearanced: the clearance mapping daemon. See `clearanced --help`.

#include <malloc.h>
#include <signal.h>

#include <cstdio>
#include <cstring>
#include <string>

#include "config.h"
#include "daemon.h"

namespace {

constexpr const char* kUsage = R"(clearanced: the clearance mapping service (gRPC).

usage: clearanced [--config FILE] [options] [--set SECTION.FIELD=VALUE ...]

  --config FILE          YAML configuration (sections map, tsdf, esdf, mesher, service)
  --set S.F=V            override one field, e.g. --set esdf.max_distance_m=3
  --listen ADDR          service.listen_address (default 127.0.0.1:50051; port 0 = any)
  --voxel-size M         map.voxel_size_m
  --map FILE             service.map_file: loaded at start-up when it exists, autosave target
  --map-dir DIR          service.map_directory: SaveMap/LoadMap paths are confined to it
                         (default ~/.local/state/clearance/maps, or $XDG_STATE_HOME/clearance/maps)
  --autosave-s N         service.autosave_s: save --map every N s when the map changed
  --tls-cert FILE        service.tls_cert_file (with --tls-key: serve TLS)
  --tls-key FILE         service.tls_key_file
  --auth-token-file F    service.auth_token_file: every call needs "authorization: Bearer <token>"
  --port-file FILE       write the bound port here once listening
  --print-config         print the effective configuration as YAML and exit
  --help                 this text

Flags apply after the config file, in order. SIGINT/SIGTERM stop it cleanly (queued scans are
integrated, a running save finishes) with exit status 0.
)";

}  // namespace

int main(int argc, char** argv) {
  using clearance::server::DaemonConfig;
  DaemonConfig config;
  bool print = false;
  // The config file is read first so that flags override it wherever they stand.
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::strcmp(argv[i], "--config") == 0) {
      if (clearance::Status s = clearance::server::LoadConfigFile(argv[i + 1], &config); !s.ok()) {
        std::fprintf(stderr, "clearanced: %s\n", s.ToString().c_str());
        return 2;
      }
    }
  }
  const std::pair<const char*, const char*> shorthands[] = {
      {"--listen", "service.listen_address"}, {"--voxel-size", "map.voxel_size_m"},
      {"--map", "service.map_file"},          {"--map-dir", "service.map_directory"},
      {"--autosave-s", "service.autosave_s"}, {"--tls-cert", "service.tls_cert_file"},
      {"--tls-key", "service.tls_key_file"},  {"--auth-token-file", "service.auth_token_file"},
      {"--port-file", "service.port_file"},
  };
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (arg == "--print-config") {
      print = true;
      continue;
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "clearanced: %s needs a value (or is unknown); see --help\n", arg.c_str());
      return 2;
    }
    const std::string value = argv[++i];
    if (arg == "--config") continue;
    std::string field;
    std::string field_value = value;
    if (arg == "--set") {
      const size_t eq = value.find('=');
      if (eq == std::string::npos) {
        std::fprintf(stderr, "clearanced: --set expects SECTION.FIELD=VALUE, got '%s'\n", value.c_str());
        return 2;
      }
      field = value.substr(0, eq);
      field_value = value.substr(eq + 1);
    }
    for (const auto& [flag, name] : shorthands) {
      if (arg == flag) field = name;
    }
    if (field.empty()) {
      std::fprintf(stderr, "clearanced: unknown option %s; see --help\n", arg.c_str());
      return 2;
    }
    if (clearance::Status s = clearance::server::SetConfigField(field, field_value, &config); !s.ok()) {
      std::fprintf(stderr, "clearanced: %s: %s\n", arg.c_str(), s.message().c_str());
      return 2;
    }
  }
  if (clearance::Status s = config.Validate(); !s.ok()) {
    std::fprintf(stderr, "clearanced: invalid configuration: %s\n", s.message().c_str());
    return 2;
  }
  if (print) {
    std::fputs(clearance::server::FormatConfig(config).c_str(), stdout);
    return 0;
  }
  // Signals are taken by RunDaemon's sigwait, never by a gRPC or mapping thread.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  signal(SIGPIPE, SIG_IGN);
  // Query batches allocate megabytes per call: keep such buffers in the heap instead of mapping
  // and unmapping (and page-faulting) fresh memory for every request. 32 MiB is twice the default
  // service.max_message_bytes (16 MiB), so a request's and its reply's buffers stay in the heap;
  // larger allocations are mapped and go back to the system whole when freed.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 64 << 20);
  return clearance::server::RunDaemon(config);
}
