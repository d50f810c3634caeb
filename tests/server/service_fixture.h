#pragma once

// An in-process clearanced on loopback (ephemeral port) with a client, and scan builders.

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "clearance/client/client.h"
#include "clearance/mapping/scene.h"
#include "config.h"
#include "map_core.h"
#include "map_service.h"
#include "planning_service.h"

namespace clearance::testing {

/// The scene every service test maps: a closed 5 m room with a sphere and a box in it.
Scene ServiceScene();
/// A depth request of ServiceScene seen from ring view `i` of `n` (float32 encoding).
v1::IntegrateDepthRequest DepthRequest(int i, int n, bool wait);
/// A point-cloud request (the same view, back-projected).
v1::IntegratePointCloudRequest CloudRequest(int i, int n, bool wait);

class ServiceFixture {
 public:
  struct Options {
    server::MapCoreConfig map;
    server::ServiceConfig service;
    std::string token;
    std::shared_ptr<grpc::ServerCredentials> credentials;  // null = insecure
  };
  static Options DefaultOptions();

  explicit ServiceFixture(const Options& options);
  ~ServiceFixture();

  server::MapCore& core() { return *core_; }
  client::Client& client() { return *client_; }
  /// A new client with these options (address filled in).
  std::unique_ptr<client::Client> NewClient(client::ClientOptions options) const;
  int port() const { return port_; }
  const std::string& map_dir() const { return map_dir_; }

 private:
  std::string map_dir_;
  std::unique_ptr<server::MapCore> core_;
  std::unique_ptr<server::MapServiceImpl> service_;
  std::unique_ptr<server::PlanningServiceImpl> planning_service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<client::Client> client_;
  int port_{0};
};

}  // namespace clearance::testing
