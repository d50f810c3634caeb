// The clearanced binary as a user runs it: start-up from flags, SIGTERM, and a kill -9 in the
// middle of a save.

#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <fcntl.h>
#include <future>
#include <sstream>
#include <thread>

#include <grpcpp/generic/generic_stub.h>

#include "clearance/client/client.h"
#include "convert.h"
#include "service_fixture.h"
#include "support/test_support.h"

extern char** environ;

namespace clearance::testing {
namespace {

namespace fs = std::filesystem;

// A clearanced process on an ephemeral loopback port.
class Daemon {
 public:
  Daemon(const std::string& dir, std::vector<std::string> args) : dir_(dir) {
    fs::remove(dir + "/port");
    std::vector<std::string> argv = {CLEARANCED_PATH, "--listen", "127.0.0.1:0", "--port-file", dir + "/port"};
    argv.insert(argv.end(), args.begin(), args.end());
    std::vector<char*> raw;
    for (std::string& a : argv) raw.push_back(a.data());
    raw.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 2, (dir + "/daemon.log").c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    EXPECT_EQ(posix_spawn(&pid_, raw[0], &actions, nullptr, raw.data(), environ), 0);
    posix_spawn_file_actions_destroy(&actions);
    for (int i = 0; i < 2000 && !fs::exists(dir + "/port"); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      int status;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        ADD_FAILURE() << "clearanced exited at start-up: " << Log();
        return;
      }
    }
    std::ifstream(dir + "/port") >> port_;
    client::ClientOptions options;
    options.address = "127.0.0.1:" + std::to_string(port_);
    options.timeout_s = 60;
    std::string error;
    client_ = client::Client::Create(options, &error);
  }
  ~Daemon() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  client::Client& client() { return *client_; }
  pid_t pid() const { return pid_; }
  int port() const { return port_; }
  /// Sends `signal` and returns the exit status (or −1 when it did not exit normally).
  int Stop(int signal) {
    // An idle client notices the server's GOAWAY only at its next poll (up to 5 s): hang up first.
    client_.reset();
    kill(pid_, signal);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string Log() const {
    std::ifstream in(dir_ + "/daemon.log");
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

 private:
  std::string dir_;
  pid_t pid_{-1};
  int port_{0};
  std::unique_ptr<client::Client> client_;
};

std::vector<float> Probe() {
  std::vector<float> xyz;
  for (float z = -0.5f; z <= 0.5f; z += 0.25f)
    for (float y = -1.5f; y <= 1.5f; y += 0.2f)
      for (float x = -1.5f; x <= 1.5f; x += 0.2f) xyz.insert(xyz.end(), {x, y, z});
  return xyz;
}

void Fuse(client::Client& c, int first, int count, int of) {
  for (int i = first; i < first + count; ++i) {
    v1::IntegrateReply reply;
    ASSERT_TRUE(c.IntegrateDepth(DepthRequest(i % of, of, true), &reply).ok());
  }
}

TEST(Daemon, KillDuringASaveLeavesThePreviousMapLoadableAndIntact) {
  const std::string dir = TempDir("daemon");
  const std::string maps = dir + "/maps";
  client::DistanceResult first;
  {
    Daemon d(dir, {"--map-dir", maps, "--voxel-size", "0.04"});
    Fuse(d.client(), 0, 4, 16);
    ASSERT_TRUE(d.client().QueryDistance(Probe(), &first).ok());
    v1::SaveMapReply saved;
    ASSERT_TRUE(d.client().SaveMap("room.db", &saved).ok());
    ASSERT_GT(saved.blocks_written(), 1000u);

    // Change most blocks, save again, and kill the daemon while the save's journal exists (the
    // transaction is open). A save that finishes before we see it is retried on a bigger change.
    bool killed = false;
    for (int attempt = 0; attempt < 6 && !killed; ++attempt) {
      Fuse(d.client(), 4 + 4 * attempt, 4, 16);
      v1::ClearRegionRequest clear;
      server::Vec3ToProto({-2.4f, -2.4f, -2.4f}, clear.mutable_box()->mutable_min_m());
      server::Vec3ToProto({2.4f, 2.4f, 0.5f * attempt - 1.0f}, clear.mutable_box()->mutable_max_m());
      clear.set_clear_to(v1::CLEAR_TO_FREE);
      v1::ClearRegionReply cleared;
      ASSERT_TRUE(d.client().ClearRegion(clear, &cleared).ok());
      auto save = std::async(std::launch::async, [&] {
        v1::SaveMapReply r;
        return d.client().SaveMap("room.db", &r);
      });
      while (save.wait_for(std::chrono::microseconds(50)) != std::future_status::ready) {
        if (fs::exists(maps + "/room.db-journal")) {
          kill(d.pid(), SIGKILL);
          killed = true;
          break;
        }
      }
      save.wait();
    }
    ASSERT_TRUE(killed) << "every save finished before its journal could be seen";
  }
  // Restarted on the file: the first map, exactly.
  Daemon d(dir, {"--map-dir", maps, "--map", maps + "/room.db", "--voxel-size", "0.04"});
  client::DistanceResult after;
  ASSERT_TRUE(d.client().QueryDistance(Probe(), &after).ok());
  EXPECT_EQ(after.observed, first.observed);
  EXPECT_EQ(after.distances_m, first.distances_m);
  EXPECT_EQ(after.gradients, first.gradients);
  EXPECT_NE(d.Log().find("loaded"), std::string::npos) << d.Log();
}

TEST(Daemon, SigtermIntegratesQueuedScansSavesAndExitsZero) {
  const std::string dir = TempDir("daemon");
  const std::string map = dir + "/final.db";
  {
    Daemon d(dir, {"--map-dir", dir, "--map", map, "--autosave-s", "3600", "--set", "map.scan_queue_capacity=64"});
    for (int i = 0; i < 8; ++i) {
      v1::IntegrateReply reply;
      ASSERT_TRUE(d.client().IntegrateDepth(DepthRequest(i, 8, false), &reply).ok());
    }
    EXPECT_EQ(d.Stop(SIGTERM), 0) << d.Log();
    EXPECT_NE(d.Log().find("stopped"), std::string::npos) << d.Log();
  }
  Daemon d(dir, {"--map-dir", dir, "--map", map});
  v1::MapInfo info;
  ASSERT_TRUE(d.client().GetMapInfo(&info).ok());
  EXPECT_GT(info.tsdf().blocks(), 100u);  // every queued scan made it into the final save
  EXPECT_EQ(d.Stop(SIGINT), 0);
}

std::pair<int, std::string> RunDaemonCli(const std::string& args) {
  // `timeout` bounds a daemon that starts when the test expects it to refuse.
  const std::string cmd = "timeout 20 " + std::string(CLEARANCED_PATH) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

TEST(Daemon, PrintConfigShowsOverridesAndBadValuesStopStartUpByName) {
  auto [rc, out] = RunDaemonCli("--print-config --voxel-size 0.02 --set esdf.max_distance_m=3");
  EXPECT_EQ(rc, 0);
  EXPECT_NE(out.find("voxel_size_m: 0.02 "), std::string::npos) << out;
  EXPECT_NE(out.find("max_distance_m: 3 "), std::string::npos) << out;
  EXPECT_NE(out.find("listen_address: \"127.0.0.1:50051\""), std::string::npos) << out;
  std::tie(rc, out) = RunDaemonCli("--set esdf.max_distance_m=-1");
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("esdf.max_distance_m"), std::string::npos) << out;
  std::tie(rc, out) = RunDaemonCli("--voxel-size fine");
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("map.voxel_size_m"), std::string::npos) << out;
  std::tie(rc, out) = RunDaemonCli("--config /nonexistent/clearance.yaml");
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out.find("/nonexistent/clearance.yaml"), std::string::npos) << out;
  std::tie(rc, out) = RunDaemonCli("--listen 127.0.0.1:0 --auth-token-file /nonexistent/token");
  EXPECT_EQ(rc, 1);
  EXPECT_NE(out.find("/nonexistent/token"), std::string::npos) << out;
}

// A raw call through gRPC's generic stub, for the standard services we have no stubs of.
struct RawCall {
  explicit RawCall(int port)
      : stub(grpc::CreateChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials())) {
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
    context.set_wait_for_ready(true);
  }
  ~RawCall() {
    cq.Shutdown();
    void* tag;
    bool ok;
    while (cq.Next(&tag, &ok)) {
    }
  }
  grpc::GenericStub stub;
  grpc::CompletionQueue cq;
  grpc::ClientContext context;
};

std::string Bytes(const grpc::ByteBuffer& buffer) {
  std::vector<grpc::Slice> slices;
  EXPECT_TRUE(buffer.Dump(&slices).ok());
  std::string bytes;
  for (const grpc::Slice& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  return bytes;
}

// grpc.health.v1.Health/Check answers SERVING for the whole server (the standard service: any
// load balancer or grpc_health_probe can ask, without our stubs).
TEST(Daemon, AnswersTheStandardHealthCheck) {
  const std::string dir = TempDir("daemon");
  Daemon d(dir, {"--map-dir", dir});
  RawCall raw(d.port());
  grpc::GenericStub& stub = raw.stub;
  grpc::CompletionQueue& cq = raw.cq;
  grpc::ClientContext& context = raw.context;
  const grpc::Slice empty_request("", 0);  // HealthCheckRequest{service: ""} encodes to no bytes
  grpc::ByteBuffer request(&empty_request, 1), response;
  auto call = stub.PrepareUnaryCall(&context, "/grpc.health.v1.Health/Check", request, &cq);
  call->StartCall();
  grpc::Status status;
  call->Finish(&response, &status, reinterpret_cast<void*>(1));
  void* tag = nullptr;
  bool ok = false;
  ASSERT_TRUE(cq.Next(&tag, &ok));
  ASSERT_TRUE(status.ok()) << status.error_message();
  const std::string bytes = Bytes(response);
  EXPECT_EQ(bytes, std::string("\x08\x01", 2));  // HealthCheckResponse{status: SERVING}
}

// Server reflection lists the API, so that grpcurl and friends work without the .proto files.
TEST(Daemon, ReflectionListsTheMapService) {
  const std::string dir = TempDir("daemon");
  Daemon d(dir, {"--map-dir", dir});
  RawCall raw(d.port());
  grpc::GenericStub& stub = raw.stub;
  grpc::CompletionQueue& cq = raw.cq;
  grpc::ClientContext& context = raw.context;
  void* tag = nullptr;
  bool ok = false;
  auto next = [&] { return cq.Next(&tag, &ok) && ok; };
  auto call = stub.PrepareCall(&context, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", &cq);
  call->StartCall(reinterpret_cast<void*>(1));
  ASSERT_TRUE(next());
  const std::string list_services("\x3a\x00", 2);  // ServerReflectionRequest{list_services: ""}
  const grpc::Slice slice(list_services.data(), list_services.size());
  grpc::ByteBuffer request(&slice, 1), response;
  call->Write(request, reinterpret_cast<void*>(2));
  ASSERT_TRUE(next());
  call->Read(&response, reinterpret_cast<void*>(3));
  ASSERT_TRUE(next());
  call->WritesDone(reinterpret_cast<void*>(4));
  ASSERT_TRUE(next());
  grpc::Status status;
  call->Finish(&status, reinterpret_cast<void*>(5));
  ASSERT_TRUE(cq.Next(&tag, &ok));
  const std::string bytes = Bytes(response);
  EXPECT_NE(bytes.find("clearance.v1.MapService"), std::string::npos);
  EXPECT_NE(bytes.find("grpc.health.v1.Health"), std::string::npos);
}

}  // namespace
}  // namespace clearance::testing

namespace clearance::testing {
namespace {

// gRPC shares a port between processes unless told not to; two daemons would split the calls.
TEST(Daemon, ASecondDaemonOnATakenAddressRefusesToStartNamingIt) {
  const std::string dir = TempDir("daemon_port");
  Daemon first(dir, {"--map-dir", dir + "/maps"});
  ASSERT_GT(first.port(), 0);
  const std::string address = "127.0.0.1:" + std::to_string(first.port());
  // `timeout` ends a second daemon that would have started (what a shared port allowed).
  auto [rc, out] = RunDaemonCli("--listen " + address + " --map-dir " + dir + "/maps2 </dev/null");
  EXPECT_EQ(rc, 2) << out;
  EXPECT_NE(out.find("cannot listen on " + address), std::string::npos) << out;
  EXPECT_NE(out.find("in use"), std::string::npos) << out;
  v1::MapInfo info;
  EXPECT_TRUE(first.client().GetMapInfo(&info).ok());  // the first one still serves
}

// A client with nowhere to go says so within its connect timeout, naming the address.
TEST(Daemon, AClientWithNoDaemonFailsFastNamingTheAddress) {
  client::ClientOptions options;
  options.address = "127.0.0.1:1";  // a privileged port nothing listens on here
  options.timeout_s = 30;
  options.connect_timeout_s = 0.5;
  std::string error;
  auto c = client::Client::Create(options, &error);
  ASSERT_NE(c, nullptr) << error;
  v1::MapInfo info;
  const grpc::Status s = c->GetMapInfo(&info);  // UNAVAILABLE from the connect timeout, not the call's deadline
  EXPECT_EQ(s.error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_NE(s.error_message().find("no clearanced listening at 127.0.0.1:1"), std::string::npos) << s.error_message();
  EXPECT_EQ(client::StatusText(s).rfind("UNAVAILABLE: ", 0), 0u) << client::StatusText(s);
  EXPECT_STREQ(client::StatusCodeName(grpc::StatusCode::INVALID_ARGUMENT), "INVALID_ARGUMENT");
}

}  // namespace
}  // namespace clearance::testing
