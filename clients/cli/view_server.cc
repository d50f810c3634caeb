#include "view_server.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "cli_common.h"

namespace clearance::cli {

// The page and its script, built into the binary (view_assets.cc, generated from clients/viewer/).
extern const char* const kViewerIndexHtml;
extern const char* const kViewerJs;

namespace {

namespace v1 = clearance::v1;

// ---- JSON, written by hand: numbers, strings and arrays are all the page needs -----------------

void Number(double v, std::string* out) {
  if (!std::isfinite(v)) {
    *out += "null";
    return;
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  *out += buf;
}

void String(const std::string& s, std::string* out) {
  *out += '"';
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      *out += '\\';
      *out += c;
    } else if (u < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\u%04x", u);
      *out += buf;
    } else {
      *out += c;
    }
  }
  *out += '"';
}

void Key(const char* key, std::string* out) {
  if (out->back() != '{') *out += ',';
  String(key, out);
  *out += ':';
}

void Floats(const std::vector<float>& values, std::string* out) {
  *out += '[';
  for (size_t i = 0; i < values.size(); ++i) {
    if (i > 0) *out += ',';
    Number(values[i], out);
  }
  *out += ']';
}

void Vec(const v1::Vec3& v, std::string* out) {
  *out += '[';
  Number(v.x(), out);
  *out += ',';
  Number(v.y(), out);
  *out += ',';
  Number(v.z(), out);
  *out += ']';
}

HttpReply Error(int status, const std::string& message) {
  HttpReply reply{status, "application/json", "{"};
  Key("error", &reply.body);
  String(message, &reply.body);
  reply.body += '}';
  return reply;
}

HttpReply RpcError(const char* rpc, const grpc::Status& s) {
  return Error(502, std::string(rpc) + " failed: " + client::StatusText(s));
}

// The value of `name` in a query string "a=1&b=2" (no percent-decoding: the page sends numbers).
bool QueryValue(const std::string& query, const std::string& name, std::string* value) {
  size_t pos = 0;
  while (pos <= query.size()) {
    const size_t end = std::min(query.find('&', pos), query.size());
    const std::string item = query.substr(pos, end - pos);
    if (item.compare(0, name.size() + 1, name + "=") == 0) {
      *value = item.substr(name.size() + 1);
      return true;
    }
    pos = end + 1;
  }
  return false;
}

template <typename T>
void Append(const T& value, std::string* out) {
  out->append(reinterpret_cast<const char*>(&value), sizeof(T));
}

const char* ObstacleType(v1::PrimitiveType type) {
  switch (type) {
    case v1::PRIMITIVE_TYPE_BOX:
      return "box";
    case v1::PRIMITIVE_TYPE_SPHERE:
      return "sphere";
    case v1::PRIMITIVE_TYPE_CYLINDER:
      return "cylinder";
    case v1::PRIMITIVE_TYPE_PLANE:
      return "plane";
    default:
      return "unknown";
  }
}

}  // namespace

ViewHandler::ViewHandler(client::Client* client, ViewOptions options) : client_(client), options_(std::move(options)) {}

HttpReply ViewHandler::Get(const std::string& target) {
  const size_t q = target.find('?');
  const std::string path = target.substr(0, q);
  const std::string query = q == std::string::npos ? "" : target.substr(q + 1);
  if (path == "/" || path == "/index.html") return {200, "text/html; charset=utf-8", kViewerIndexHtml};
  if (path == "/viewer.js") return {200, "text/javascript; charset=utf-8", kViewerJs};
  if (path == "/three.min.js") return File(options_.three_dir + "/three.min.js", "text/javascript");
  if (path == "/OrbitControls.js") {
    return File(options_.three_dir + "/examples/js/controls/OrbitControls.js", "text/javascript");
  }
  if (path == "/api/info") return Info();
  if (path == "/api/mesh") return Mesh();
  if (path == "/api/slice") return Slice(query);
  if (path == "/api/plan") return Plan();
  if (path == "/api/robot") return Robot();
  return Error(404, "no such resource: " + path);
}

HttpReply ViewHandler::File(const std::string& path, const char* content_type) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return Error(404, path +
                          " is missing: install Debian's libjs-three (apt install libjs-three) or pass "
                          "--three-dir DIR");
  }
  std::ostringstream body;
  body << in.rdbuf();
  return {200, content_type, body.str()};
}

HttpReply ViewHandler::Info() {
  v1::MapInfo info;
  const grpc::Status s = client_->GetMapInfo(&info, 0, /*include_obstacles=*/true);
  if (!s.ok()) return RpcError("GetMapInfo", s);
  HttpReply reply{200, "application/json", "{"};
  std::string& o = reply.body;
  Key("address", &o);
  String(client_->options().address, &o);
  Key("map_version", &o);
  Number(static_cast<double>(info.map_version()), &o);
  Key("voxel_size_m", &o);
  Number(info.voxel_size_m(), &o);
  Key("max_distance_m", &o);
  Number(info.max_distance_m(), &o);
  Key("esdf_updater", &o);
  String(info.esdf_updater(), &o);
  Key("scans_integrated", &o);
  Number(static_cast<double>(info.scans_integrated()), &o);
  Key("tsdf_blocks", &o);
  Number(static_cast<double>(info.tsdf().blocks()), &o);
  Key("bounds_min_m", &o);
  Vec(info.bounds_min_m(), &o);
  Key("bounds_max_m", &o);
  Vec(info.bounds_max_m(), &o);
  Key("slice_z_m", &o);
  Number(options_.slice_z_m, &o);
  Key("obstacles", &o);
  o += '[';
  for (int i = 0; i < info.obstacles_size(); ++i) {
    const v1::Obstacle& ob = info.obstacles(i);
    if (i > 0) o += ',';
    o += '{';
    Key("id", &o);
    String(ob.id(), &o);
    Key("type", &o);
    String(ObstacleType(ob.type()), &o);
    Key("translation", &o);
    Vec(ob.pose().translation_m(), &o);
    Key("rotation_wxyz", &o);
    Floats({static_cast<float>(ob.pose().rotation().w()), static_cast<float>(ob.pose().rotation().x()),
            static_cast<float>(ob.pose().rotation().y()), static_cast<float>(ob.pose().rotation().z())},
           &o);
    Key("half_extents", &o);
    Vec(ob.half_extents_m(), &o);
    Key("radius", &o);
    Number(ob.radius_m(), &o);
    Key("half_height", &o);
    Number(ob.half_height_m(), &o);
    o += '}';
  }
  o += "]}";
  return reply;
}

// Binary, little-endian: u32 vertices, u32 triangles, u64 map version, then float32 x,y,z per
// vertex, float32 normals, u32 indices. Kept per map version: the page asks again on every change.
HttpReply ViewHandler::Mesh() {
  v1::MapInfo info;
  grpc::Status s = client_->GetMapInfo(&info);
  if (!s.ok()) return RpcError("GetMapInfo", s);
  if (info.map_version() != mesh_version_ || mesh_body_.empty()) {
    client::Mesh mesh;
    s = client_->GetMesh(&mesh, info.map_version());
    if (!s.ok()) return RpcError("GetMesh", s);
    std::string body;
    Append(static_cast<uint32_t>(mesh.vertices.size() / 3), &body);
    Append(static_cast<uint32_t>(mesh.triangles.size() / 3), &body);
    Append(static_cast<uint64_t>(mesh.map_version), &body);
    body.append(reinterpret_cast<const char*>(mesh.vertices.data()), mesh.vertices.size() * sizeof(float));
    body.append(reinterpret_cast<const char*>(mesh.normals.data()), mesh.normals.size() * sizeof(float));
    body.append(reinterpret_cast<const char*>(mesh.triangles.data()), mesh.triangles.size() * sizeof(uint32_t));
    mesh_body_ = std::move(body);
    mesh_version_ = mesh.map_version;
  }
  return {200, "application/octet-stream", mesh_body_};
}

// Binary, little-endian: u32 width, u32 height, f32 origin x, origin y, resolution, z, u64 map
// version, then width × height float32 distances (x fastest) and as many observed bytes.
HttpReply ViewHandler::Slice(const std::string& query) {
  v1::GetEsdfSliceRequest request;
  double z = options_.slice_z_m;
  std::string value;
  if (QueryValue(query, "z", &value) && !ParseDouble(value, &z))
    return Error(400, "z must be a number, got '" + value + "'");
  request.set_z_m(z);
  v1::EsdfSlice slice;
  const grpc::Status s = client_->GetEsdfSlice(request, &slice);
  if (!s.ok()) return RpcError("GetEsdfSlice", s);
  HttpReply reply{200, "application/octet-stream", ""};
  std::string& o = reply.body;
  Append(slice.width(), &o);
  Append(slice.height(), &o);
  Append(static_cast<float>(slice.origin_m().x()), &o);
  Append(static_cast<float>(slice.origin_m().y()), &o);
  Append(static_cast<float>(slice.resolution_m()), &o);
  Append(static_cast<float>(z), &o);
  Append(static_cast<uint64_t>(slice.map_version()), &o);
  o += slice.distances_f32();
  o += slice.observed();
  return reply;
}

HttpReply ViewHandler::Plan() {
  v1::LastPlan plan;
  const grpc::Status s = client_->GetLastPlan(&plan);
  if (!s.ok()) return RpcError("GetLastPlan", s);
  HttpReply reply{200, "application/json", "{"};
  std::string& o = reply.body;
  Key("sequence", &o);
  Number(static_cast<double>(plan.sequence()), &o);
  Key("robot_id", &o);
  String(plan.robot_id(), &o);
  Key("planner_id", &o);
  String(plan.planner_id(), &o);
  Key("map_version", &o);
  Number(static_cast<double>(plan.map_version()), &o);
  Key("min_clearance_m", &o);
  Number(plan.min_clearance_m(), &o);
  Key("waypoints", &o);
  Number(plan.trajectory().num_waypoints(), &o);
  Key("times_s", &o);
  const std::vector<double> times = client::UnpackDoubles(plan.trajectory().times_from_start_s_f64());
  Floats(std::vector<float>(times.begin(), times.end()), &o);
  Key("sphere_count", &o);
  Number(plan.sphere_count(), &o);
  Key("spheres_xyzr", &o);
  Floats(client::UnpackFloats(plan.spheres_xyzr_f32()), &o);
  o += '}';
  return reply;
}

HttpReply ViewHandler::Robot() {
  HttpReply reply{200, "application/json", "{"};
  std::string& o = reply.body;
  Key("robot_id", &o);
  String(options_.robot_id, &o);
  Key("spheres_xyzr", &o);
  if (options_.robot_id.empty()) {
    o += "[]}";
    return reply;
  }
  v1::GetRobotSpheresRequest request;
  request.set_robot_id(options_.robot_id);
  request.set_states_f64(client::PackDoubles(options_.state));
  v1::GetRobotSpheresReply spheres;
  const grpc::Status s = client_->GetRobotSpheres(request, &spheres);
  if (!s.ok()) return RpcError("GetRobotSpheres", s);
  Floats(client::UnpackFloats(spheres.spheres_xyzr_f32()), &o);
  o += '}';
  return reply;
}

namespace {

// host:port → a bound, listening socket. No SO_REUSEPORT: a second server on the port fails.
int Listen(const std::string& listen, std::string* error) {
  const size_t colon = listen.rfind(':');
  if (colon == std::string::npos) {
    *error = "--listen must be HOST:PORT, got '" + listen + "'";
    return -1;
  }
  const std::string host = listen.substr(0, colon), port = listen.substr(colon + 1);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* found = nullptr;
  if (const int rc = getaddrinfo(host.c_str(), port.c_str(), &hints, &found); rc != 0) {
    *error = "cannot resolve --listen " + listen + ": " + gai_strerror(rc);
    return -1;
  }
  int fd = -1;
  std::string why;
  for (addrinfo* a = found; a != nullptr && fd < 0; a = a->ai_next) {
    fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    const int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));  // a restart may reuse a TIME_WAIT port
    if (bind(fd, a->ai_addr, a->ai_addrlen) != 0 || ::listen(fd, 16) != 0) {
      why = std::strerror(errno);
      close(fd);
      fd = -1;
    }
  }
  freeaddrinfo(found);
  if (fd < 0) *error = "cannot listen on " + listen + ": " + (why.empty() ? "no usable address" : why);
  return fd;
}

int BoundPort(int fd) {
  sockaddr_storage addr{};
  socklen_t len = sizeof(addr);
  if (getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) return -1;
  if (addr.ss_family == AF_INET) return ntohs(reinterpret_cast<sockaddr_in*>(&addr)->sin_port);
  return ntohs(reinterpret_cast<sockaddr_in6*>(&addr)->sin6_port);
}

const char* Reason(int status) {
  switch (status) {
    case 200:
      return "OK";
    case 400:
      return "Bad Request";
    case 404:
      return "Not Found";
    case 405:
      return "Method Not Allowed";
    case 413:
      return "Request Header Fields Too Large";
    case 502:
      return "Bad Gateway";
    default:
      return "Error";
  }
}

void SendAll(int fd, const std::string& data) {
  size_t sent = 0;
  while (sent < data.size()) {
    const ssize_t n = send(fd, data.data() + sent, data.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) return;  // the browser went away or stalled past the timeout
    sent += static_cast<size_t>(n);
  }
}

// The status line, the headers and the body; the connection closes after it.
void SendReply(int fd, const HttpReply& reply) {
  SendAll(fd, "HTTP/1.1 " + std::to_string(reply.status) + " " + Reason(reply.status) + "\r\nContent-Type: " +
                  reply.content_type + "\r\nContent-Length: " + std::to_string(reply.body.size()) +
                  "\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n");
  SendAll(fd, reply.body);
}

// One request on a connected socket: read the head (bounded), answer, close.
void ServeConnection(int fd, ViewHandler* handler, const ViewOptions& options) {
  timeval tv{};
  tv.tv_sec = static_cast<time_t>(options.io_timeout_s);
  tv.tv_usec = static_cast<suseconds_t>((options.io_timeout_s - tv.tv_sec) * 1e6);
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
  setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof(tv));
  std::string head;
  char buf[4096];
  while (head.find("\r\n\r\n") == std::string::npos) {
    if (head.size() >= static_cast<size_t>(options.max_request_bytes)) {
      return SendReply(fd,
                       Error(413, "request head larger than " + std::to_string(options.max_request_bytes) + " bytes"));
    }
    const ssize_t n = recv(fd, buf, sizeof(buf), 0);
    if (n <= 0) return;  // closed or timed out
    head.append(buf, static_cast<size_t>(n));
  }
  const std::string line = head.substr(0, head.find("\r\n"));
  const size_t sp1 = line.find(' '), sp2 = line.rfind(' ');
  HttpReply reply;
  if (sp1 == std::string::npos || sp2 <= sp1) {
    reply = Error(400, "malformed request line");
  } else if (line.substr(0, sp1) != "GET") {
    reply = Error(405, "only GET is served");
  } else {
    try {
      reply = handler->Get(line.substr(sp1 + 1, sp2 - sp1 - 1));
    } catch (const std::exception& e) {
      reply = Error(502, std::string("unexpected error: ") + e.what());
    }
  }
  SendReply(fd, reply);
}

}  // namespace

bool ServeView(ViewHandler* handler, const ViewOptions& options, const std::atomic<bool>* stop,
               const std::function<void(int port)>& on_listening, std::string* error) {
  const int fd = Listen(options.listen, error);
  if (fd < 0) return false;
  if (on_listening) on_listening(BoundPort(fd));
  while (stop == nullptr || !stop->load()) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 200) <= 0) continue;
    const int conn = accept4(fd, nullptr, nullptr, SOCK_CLOEXEC);
    if (conn < 0) continue;
    ServeConnection(conn, handler, options);
    close(conn);
  }
  close(fd);
  return true;
}

}  // namespace clearance::cli
