#pragma once

// `clearance view`: a small HTTP server on loopback that serves a web page showing a running
// clearanced live — the mesh, an ESDF slice, the known obstacles, a robot's spheres and the last
// planned path — read through the C++ client (so the daemon's token and TLS apply). The page and
// its scripts are built into the binary; three.js comes from Debian's libjs-three on this machine,
// so nothing is fetched from the internet.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "clearance/client/client.h"

namespace clearance::cli {

struct ViewOptions {
  std::string listen{"127.0.0.1:8090"};                  // host:port; port 0 = any free port
  std::string three_dir{"/usr/share/javascript/three"};  // three.min.js, examples/js/controls/OrbitControls.js
  double slice_z_m{1.0};                                 // the slice height the page starts with
  std::string robot_id;                                  // optional: show this robot's spheres at `state`
  std::vector<double> state;                             // the robot's joint values (its joint order)
  int max_request_bytes{16384};                          // a request's line and headers
  double io_timeout_s{5.0};                              // a client that sends or reads slower is dropped
};

/// One HTTP request's answer.
struct HttpReply {
  int status{200};
  std::string content_type{"application/json"};
  std::string body;
};

/// The page's resources and API over one daemon client. Not thread-safe: the server answers one
/// request at a time.
class ViewHandler {
 public:
  ViewHandler(client::Client* client, ViewOptions options);
  /// `target`: the request's path and query ("/api/slice?z=1.0").
  HttpReply Get(const std::string& target);

 private:
  HttpReply Info();
  HttpReply Mesh();
  HttpReply Slice(const std::string& query);
  HttpReply Plan();
  HttpReply Robot();
  HttpReply File(const std::string& path, const char* content_type);

  client::Client* client_;
  ViewOptions options_;
  uint64_t mesh_version_{0};  // the cached mesh's map version (0: none)
  std::string mesh_body_;
};

/// Listens on options.listen and serves until *stop becomes true (checked every 200 ms).
/// Returns false with *error set when it cannot listen (bad address, port in use). `on_listening`
/// is called once with the port it listens on.
bool ServeView(ViewHandler* handler, const ViewOptions& options, const std::atomic<bool>* stop,
               const std::function<void(int port)>& on_listening, std::string* error);

}  // namespace clearance::cli
