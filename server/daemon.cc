#include "daemon.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <signal.h>

#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "background.h"
#include "map_service.h"
#include "planning_service.h"

namespace clearance::server {
namespace {

// Idle RPC threads the server keeps polling for calls (see the builder below): enough for a few
// planners and a viewer at once; more callers than this still get threads, started on demand.
constexpr int kMaxIdleRpcThreads = 16;

Expected<std::string> ReadSecretFile(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFound(std::string("cannot read ") + what + " " + path);
  std::stringstream s;
  s << in.rdbuf();
  std::string text = s.str();
  if (std::string(what) == "auth token file") {
    while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
    while (!text.empty() && std::isspace(static_cast<unsigned char>(text.front()))) text.erase(text.begin());
    if (text.empty()) return InvalidArgument(std::string(what) + " " + path + " is empty");
  }
  return text;
}

}  // namespace

int RunDaemon(const DaemonConfig& config) {
  auto fail = [](const Status& s) {
    std::fprintf(stderr, "clearanced: %s\n", s.ToString().c_str());
    return 1;
  };
  if (Status s = config.Validate(); !s.ok()) return fail(s);
  const ServiceConfig& sc = config.service;
  std::string token;
  if (!sc.auth_token_file.empty()) {
    Expected<std::string> t = ReadSecretFile(sc.auth_token_file, "auth token file");
    if (!t.has_value()) return fail(t.error());
    token = *t;
  }
  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
  if (!sc.tls_cert_file.empty()) {
    Expected<std::string> cert = ReadSecretFile(sc.tls_cert_file, "TLS certificate");
    if (!cert.has_value()) return fail(cert.error());
    Expected<std::string> key = ReadSecretFile(sc.tls_key_file, "TLS key");
    if (!key.has_value()) return fail(key.error());
    grpc::SslServerCredentialsOptions options;
    options.pem_key_cert_pairs.push_back({*key, *cert});
    credentials = grpc::SslServerCredentials(options);
  }
  std::error_code ec;
  std::filesystem::create_directories(sc.map_directory, ec);
  if (ec)
    return fail(FailedPrecondition("cannot create service.map_directory " + sc.map_directory + ": " + ec.message()));

  Expected<std::unique_ptr<MapCore>> created = MapCore::Create(config.map);
  if (!created.has_value()) return fail(created.error());
  std::unique_ptr<MapCore> core = std::move(*created);
  if (!sc.map_file.empty() && std::filesystem::exists(sc.map_file)) {
    Expected<io::LoadedMap> map = io::LoadMapFile(sc.map_file);
    if (!map.has_value()) return fail(map.error());
    const size_t blocks = map->tsdf->num_blocks();
    Expected<uint64_t> version = core->Replace(std::move(*map));
    if (!version.has_value()) return fail(version.error());
    std::fprintf(stderr, "clearanced: loaded %s (%zu blocks), map version %llu\n", sc.map_file.c_str(), blocks,
                 static_cast<unsigned long long>(*version));
  }

  MapServiceImpl service(core.get(), sc, token);
  PlanningServiceImpl planning_service(core.get(), sc, token);
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  // No SO_REUSEPORT: a second daemon on a taken address must fail, not split the clients' calls.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  builder.AddListeningPort(sc.listen_address, credentials, &port);
  // gRPC's sync server keeps at most two idle polling threads by default: under more concurrent
  // callers than that, every finished call ends its thread and the next call starts one (hundreds
  // of thread starts a second at four CheckSpheres clients, each a clone, a fresh stack and a
  // wait for the scheduler). Idle threads beyond two are kept for cq_timeout (10 s) instead.
  builder.SetSyncServerOption(grpc::ServerBuilder::SyncServerOption::MAX_POLLERS, kMaxIdleRpcThreads);
  builder.SetMaxReceiveMessageSize(static_cast<int>(sc.max_message_bytes));
  builder.SetMaxSendMessageSize(static_cast<int>(sc.max_message_bytes));
  builder.RegisterService(&service);
  builder.RegisterService(&planning_service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || port == 0) {
    std::fprintf(stderr,
                 "clearanced: cannot listen on %s: the address is in use (another clearanced?) or not available "
                 "here; choose another with --listen or service.listen_address\n",
                 sc.listen_address.c_str());
    return 2;
  }
  if (!sc.port_file.empty()) {
    const std::string tmp = sc.port_file + ".tmp";
    std::ofstream(tmp) << port << "\n";
    std::filesystem::rename(tmp, sc.port_file, ec);  // readers never see a half-written file
  }
  std::fprintf(stderr, "clearanced: listening on %s (port %d)%s%s; maps in %s\n", sc.listen_address.c_str(), port,
               sc.tls_cert_file.empty() ? "" : ", TLS", token.empty() ? "" : ", bearer token required",
               sc.map_directory.c_str());

  std::mutex mutex;
  std::condition_variable stop_cv;
  bool stopping = false;
  auto save = [&](const char* why) {
    if (sc.map_file.empty()) return;
    Expected<io::MapSaveReport> r = core->Save(sc.map_file);
    if (!r.has_value()) {
      std::fprintf(stderr, "clearanced: %s save to %s failed: %s\n", why, sc.map_file.c_str(),
                   r.error().ToString().c_str());
    }
  };
  std::thread autosave;
  if (sc.autosave_s > 0.0) {
    autosave = std::thread([&] {
      BecomeBackgroundThread("clr-autosave");
      uint64_t saved_version = core->Latest()->version;
      std::unique_lock<std::mutex> lock(mutex);
      while (!stop_cv.wait_for(lock, std::chrono::duration<double>(sc.autosave_s), [&] { return stopping; })) {
        const uint64_t version = core->Latest()->version;
        if (version == saved_version) continue;
        lock.unlock();
        save("autosave");
        saved_version = version;
        lock.lock();
      }
    });
  }

  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  int signal_number = 0;
  sigwait(&signals, &signal_number);
  std::fprintf(stderr, "clearanced: %s received: finishing running calls, integrating queued scans\n",
               signal_number == SIGINT ? "SIGINT" : "SIGTERM");
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(30));
  {
    std::lock_guard<std::mutex> lock(mutex);
    stopping = true;
  }
  stop_cv.notify_all();
  if (autosave.joinable()) autosave.join();
  core->Shutdown();  // drains the scan queue
  if (sc.autosave_s > 0.0) save("final");
  std::fprintf(stderr, "clearanced: stopped\n");
  return 0;
}

}  // namespace clearance::server
