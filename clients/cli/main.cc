// clearance: the command-line client of clearanced. See `clearance --help`.

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "clearance/client/client.h"
#include "clearance/mapping/io/dataset.h"
#include "clearance/mapping/io/ply.h"
#include "clearance/mapping/io/png.h"
#include "cli_common.h"
#include "frame_message.h"
#include "plan_commands.h"
#include "slice_image.h"
#include "view_server.h"

namespace {

using clearance::client::Client;
using clearance::client::ClientOptions;
namespace v1 = clearance::v1;

constexpr const char* kUsage = R"(clearance: command-line client of clearanced.

usage: clearance [global options] COMMAND [arguments]

commands:
  replay --dataset SPEC [--frames N] [--frame-stride S]
                          stream a dataset's scans (replica:DIR, replica-render:DIR, 3dmatch:DIR,
                          ply:DIR, synthetic:room) with a progress bar; prints the final map info
  info                    map version, layers, bounds, timings
  query X Y Z [--radius R] [--margin M]
                          distance and gradient at a point; with --radius, the sphere check
  mesh --out FILE.ply     the surface mesh
  slice --z Z --out FILE.png [--resolution R] [--range M]
                          a colour-mapped ESDF slice at height Z with a scale in metres
  grid --min X,Y,Z --max X,Y,Z --out FILE.npy
                          dense ESDF distances in a box (float32 NumPy array [z][y][x]; NaN = unknown)
  save PATH | load PATH   map files, relative to the daemon's map directory
  clear [--box X0,Y0,Z0,X1,Y1,Z1 | --sphere X,Y,Z,R] [--to unknown|free]
                          the whole map, or a region
%PLAN%
  view [--listen HOST:PORT] [--z Z] [--robot-id ID --state Q,Q,...] [--three-dir DIR] [--port-file FILE]
                          a web page (default http://127.0.0.1:8090/) showing the daemon live: the mesh,
                          an ESDF slice at height Z with its scale (unknown space hatched), the known
                          obstacles, robot ID's spheres at a state, the last planned path animated.
                          Listens on loopback unless --listen says otherwise; three.js comes from
                          Debian's libjs-three (/usr/share/javascript/three); Ctrl-C stops it
global options:
  --server ADDR           clearanced address (default 127.0.0.1:50051)
  --token-file FILE       bearer token for a daemon started with --auth-token-file
  --tls-ca FILE           PEM root certificate: connect with TLS
  --tls-server-name NAME  name the certificate must carry (default: the address's host)
  --timeout S             deadline of each call in seconds (default 30; replay: the whole stream)
  --connect-timeout S     fail at once when no daemon answers within S seconds (default 2)
)";

void PrintUsage(std::FILE* out) {
  std::string usage = kUsage;
  usage.replace(usage.find("%PLAN%"), 6, clearance::cli::kPlanUsage);
  std::fputs(usage.c_str(), out);
}

using clearance::cli::Fail;
using clearance::cli::FailRpc;
using clearance::cli::ParseCount;
using clearance::cli::ParseDouble;

// Exactly n comma-separated numbers.
bool ParseList(const std::string& s, size_t n, std::vector<double>* out) {
  return clearance::cli::ParseNumbers(s, ',', out) && out->size() == n;
}

void PrintInfo(const v1::MapInfo& info) {
  std::printf("map version       %llu\n", static_cast<unsigned long long>(info.map_version()));
  std::printf("voxel size        %.4g m (%u per block side), truncation %.4g m, max distance %.4g m\n",
              info.voxel_size_m(), info.voxels_per_block_side(), info.truncation_m(), info.max_distance_m());
  std::printf("integrator / esdf %s / %s\n", info.tsdf_integrator().c_str(), info.esdf_updater().c_str());
  std::printf("tsdf              %llu blocks, %.2f MiB\n", static_cast<unsigned long long>(info.tsdf().blocks()),
              info.tsdf().bytes() / 1048576.0);
  std::printf("esdf              %llu blocks, %.2f MiB, %llu surface sites\n",
              static_cast<unsigned long long>(info.esdf().blocks()), info.esdf().bytes() / 1048576.0,
              static_cast<unsigned long long>(info.surface_sites()));
  std::printf("bounds            [%.2f, %.2f, %.2f] .. [%.2f, %.2f, %.2f] m\n", info.bounds_min_m().x(),
              info.bounds_min_m().y(), info.bounds_min_m().z(), info.bounds_max_m().x(), info.bounds_max_m().y(),
              info.bounds_max_m().z());
  std::printf("scans             %llu integrated, %llu dropped, %u queued\n",
              static_cast<unsigned long long>(info.scans_integrated()),
              static_cast<unsigned long long>(info.scans_dropped()), info.queued_scans());
  std::printf("last update       integrate %.2f ms, esdf %.2f ms\n", info.last_integrate_ms(),
              info.last_esdf_update_ms());
  std::printf("known obstacles   %u\n", info.obstacle_count());
}

// Progress on a terminal: a bar with frames/s and ETA, redrawn in place; otherwise a plain line
// every 10 % of the frames.
class Progress {
 public:
  explicit Progress(int total) : total_(total), tty_(isatty(STDERR_FILENO)), start_(std::chrono::steady_clock::now()) {}
  void Update(int done) {
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    const double rate = s > 0 ? done / s : 0.0;
    const double eta = rate > 0 ? (total_ - done) / rate : 0.0;
    if (tty_) {
      constexpr int kWidth = 30;
      const int filled = total_ > 0 ? kWidth * done / total_ : 0;
      std::fprintf(stderr, "\r[%s%s] %d/%d frames  %.1f frames/s  ETA %.0f s ", std::string(filled, '#').c_str(),
                   std::string(kWidth - filled, '.').c_str(), done, total_, rate, eta);
      if (done == total_) std::fprintf(stderr, "\n");
    } else if (done == total_ || (total_ >= 10 && done % (total_ / 10) == 0)) {
      std::fprintf(stderr, "replay: %d/%d frames, %.1f frames/s, ETA %.0f s\n", done, total_, rate, eta);
    }
  }

 private:
  int total_;
  bool tty_;
  std::chrono::steady_clock::time_point start_;
};

int Replay(Client& client, std::map<std::string, std::string>& opts) {
  if (!opts.count("--dataset")) return Fail("replay needs --dataset SPEC");
  clearance::io::DatasetOptions options;
  // The name clearance-bench uses for the same thing.
  if (opts.count("--stride")) return Fail("replay: --stride is now --frame-stride");
  constexpr long kMaxCount = 1'000'000'000;
  const std::pair<const char*, int*> counts[] = {{"--frames", &options.max_frames},
                                                 {"--frame-stride", &options.frame_stride}};
  for (const auto& [name, field] : counts) {
    if (!opts.count(name)) continue;
    long count = 0;
    if (!ParseCount(opts[name], kMaxCount, &count)) {
      return Fail(std::string(name) + " must be a whole number in [1, " + std::to_string(kMaxCount) + "], got '" +
                  opts[name] + "'");
    }
    *field = static_cast<int>(count);
  }
  options.render_threads = 2;
  auto dataset = clearance::io::OpenDataset(opts["--dataset"], options);
  if (!dataset.has_value()) return Fail(dataset.error().ToString());
  const int n = (*dataset)->num_frames();
  Progress progress(n);
  int next = 0, skipped = 0;
  std::string load_error;
  v1::StreamScansReply reply;
  const grpc::Status s = client.StreamScans(
      [&](v1::ScanMessage* message) {
        while (next < n) {
          auto frame = (*dataset)->LoadFrame(next++);
          progress.Update(next);
          if (!frame.has_value()) {  // e.g. a pose that is not rigid: skipped, never fused
            ++skipped;
            if (load_error.empty()) load_error = frame.error().ToString();
            continue;
          }
          clearance::cli::FrameToScanMessage(*frame, "replay", message);
          return true;
        }
        return false;
      },
      &reply, client.options().timeout_s > 30 ? client.options().timeout_s : 3600.0);
  if (!s.ok()) return FailRpc("replay", s);
  std::printf("replay: %llu scans sent, %llu accepted, %llu rejected, %d frames skipped; map version %llu\n",
              static_cast<unsigned long long>(reply.scans_received()),
              static_cast<unsigned long long>(reply.scans_accepted()),
              static_cast<unsigned long long>(reply.scans_rejected()), skipped,
              static_cast<unsigned long long>(reply.map_version()));
  if (!reply.first_error().empty()) std::printf("replay: first refusal: %s\n", reply.first_error().c_str());
  if (!load_error.empty()) std::printf("replay: first skipped frame: %s\n", load_error.c_str());
  return reply.scans_rejected() == 0 ? 0 : 1;
}

int Query(Client& client, const std::vector<std::string>& args, std::map<std::string, std::string>& opts) {
  if (args.size() != 3) return Fail("query needs X Y Z");
  double p[3];
  for (int i = 0; i < 3; ++i) {
    if (!ParseDouble(args[i], &p[i])) return Fail("query: '" + args[i] + "' is not a number");
  }
  if (opts.count("--radius")) {
    double r, margin = 0;
    if (!ParseDouble(opts["--radius"], &r) || r < 0) return Fail("--radius must be >= 0");
    if (opts.count("--margin") && !ParseDouble(opts["--margin"], &margin)) return Fail("--margin must be a number");
    const float sphere[4] = {float(p[0]), float(p[1]), float(p[2]), float(r)};
    clearance::client::SphereResult result;
    grpc::Status s = client.CheckSpheres(sphere, static_cast<float>(margin), &result);
    if (!s.ok()) return FailRpc("CheckSpheres", s);
    const unsigned long long version = result.map_version;
    if (!result.observed[0]) {
      // Its centre was never observed: no clearance to report, and unknown space is not free.
      std::printf(
          "sphere (%.3f, %.3f, %.3f) r=%.3f: unknown (its centre was never observed; unknown space is not "
          "free), map version %llu\n",
          p[0], p[1], p[2], r, version);
    } else {
      std::printf("sphere (%.3f, %.3f, %.3f) r=%.3f: %s, clearance %.4f m (margin %.3f m), map version %llu\n", p[0],
                  p[1], p[2], r, result.free[0] ? "free" : "not free", result.clearances_m[0], margin, version);
    }
    return 0;
  }
  const float point[3] = {float(p[0]), float(p[1]), float(p[2])};
  clearance::client::DistanceResult result;
  grpc::Status s = client.QueryDistance(point, &result);
  if (!s.ok()) return FailRpc("QueryDistance", s);
  if (!result.observed[0]) {
    std::printf("(%.3f, %.3f, %.3f): unknown (not observed), map version %llu\n", p[0], p[1], p[2],
                static_cast<unsigned long long>(result.map_version));
  } else {
    std::printf("(%.3f, %.3f, %.3f): distance %.4f m, gradient (%.3f, %.3f, %.3f), map version %llu\n", p[0], p[1],
                p[2], result.distances_m[0], result.gradients[0], result.gradients[1], result.gradients[2],
                static_cast<unsigned long long>(result.map_version));
  }
  return 0;
}

int MeshCommand(Client& client, std::map<std::string, std::string>& opts) {
  if (!opts.count("--out")) return Fail("mesh needs --out FILE.ply");
  clearance::client::Mesh mesh;
  grpc::Status s = client.GetMesh(&mesh);
  if (!s.ok()) return FailRpc("GetMesh", s);
  clearance::TriangleMesh out;
  for (size_t i = 0; i + 2 < mesh.vertices.size(); i += 3)
    out.vertices.emplace_back(mesh.vertices[i], mesh.vertices[i + 1], mesh.vertices[i + 2]);
  for (size_t i = 0; i + 2 < mesh.normals.size(); i += 3)
    out.normals.emplace_back(mesh.normals[i], mesh.normals[i + 1], mesh.normals[i + 2]);
  for (size_t i = 0; i + 2 < mesh.triangles.size(); i += 3) {
    out.triangles.emplace_back(int(mesh.triangles[i]), int(mesh.triangles[i + 1]), int(mesh.triangles[i + 2]));
  }
  if (clearance::Status w = clearance::io::WritePly(opts["--out"], out); !w.ok()) return Fail(w.ToString());
  std::printf("mesh: %zu vertices, %zu triangles (map version %llu) -> %s\n", out.vertices.size(), out.triangles.size(),
              static_cast<unsigned long long>(mesh.map_version), opts["--out"].c_str());
  return 0;
}

int SliceCommand(Client& client, std::map<std::string, std::string>& opts) {
  double z;
  if (!opts.count("--z") || !ParseDouble(opts["--z"], &z)) return Fail("slice needs --z Z");
  if (!opts.count("--out")) return Fail("slice needs --out FILE.png");
  v1::GetEsdfSliceRequest request;
  request.set_z_m(z);
  double v;
  if (opts.count("--resolution")) {
    if (!ParseDouble(opts["--resolution"], &v) || v <= 0) return Fail("--resolution must be > 0");
    request.set_resolution_m(v);
  }
  v1::EsdfSlice slice;
  grpc::Status s = client.GetEsdfSlice(request, &slice);
  if (!s.ok()) return FailRpc("GetEsdfSlice", s);
  double range = 1.0;
  if (opts.count("--range")) {
    if (!ParseDouble(opts["--range"], &range) || range <= 0) return Fail("--range must be > 0");
  } else {
    v1::MapInfo info;
    if (client.GetMapInfo(&info).ok()) range = info.max_distance_m();
  }
  const std::vector<float> d = clearance::client::UnpackFloats(slice.distances_f32());
  const std::vector<uint8_t> o(slice.observed().begin(), slice.observed().end());
  const clearance::cli::SliceImage img = clearance::cli::RenderSlice(d, o, static_cast<int>(slice.width()),
                                                                     static_cast<int>(slice.height()), float(range));
  if (clearance::Status w = clearance::io::WritePngRgb(opts["--out"], img.width, img.height, img.rgb); !w.ok()) {
    return Fail(w.ToString());
  }
  std::printf(
      "slice z=%.3f m: %ux%u samples of %.3f m from (%.2f, %.2f), colours ±%.2f m, grey = unknown "
      "(map version %llu) -> %s\n",
      z, slice.width(), slice.height(), slice.resolution_m(), slice.origin_m().x(), slice.origin_m().y(), range,
      static_cast<unsigned long long>(slice.map_version()), opts["--out"].c_str());
  return 0;
}

int GridCommand(Client& client, std::map<std::string, std::string>& opts) {
  std::vector<double> lo, hi;
  if (!opts.count("--min") || !ParseList(opts["--min"], 3, &lo)) return Fail("grid needs --min X,Y,Z");
  if (!opts.count("--max") || !ParseList(opts["--max"], 3, &hi)) return Fail("grid needs --max X,Y,Z");
  if (!opts.count("--out")) return Fail("grid needs --out FILE.npy");
  v1::GetEsdfGridRequest request;
  request.mutable_box()->mutable_min_m()->set_x(lo[0]);
  request.mutable_box()->mutable_min_m()->set_y(lo[1]);
  request.mutable_box()->mutable_min_m()->set_z(lo[2]);
  request.mutable_box()->mutable_max_m()->set_x(hi[0]);
  request.mutable_box()->mutable_max_m()->set_y(hi[1]);
  request.mutable_box()->mutable_max_m()->set_z(hi[2]);
  clearance::client::Grid grid;
  grpc::Status s = client.GetEsdfGrid(request, &grid);
  if (!s.ok()) return FailRpc("GetEsdfGrid", s);
  std::vector<float> values = grid.distances_m;
  for (size_t i = 0; i < values.size(); ++i) {
    if (!grid.observed[i]) values[i] = std::nanf("");
  }
  // NumPy .npy version 1.0: magic, header length, a Python dict padded to 64 bytes, the data.
  char dict[256];
  std::snprintf(dict, sizeof(dict), "{'descr': '<f4', 'fortran_order': False, 'shape': (%u, %u, %u), }", grid.size[2],
                grid.size[1], grid.size[0]);
  std::string header = dict;
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::ofstream out(opts["--out"], std::ios::binary);
  if (!out) return Fail("cannot write " + opts["--out"]);
  out.write("\x93NUMPY\x01\x00", 8);
  const uint16_t len = static_cast<uint16_t>(header.size());
  out.write(reinterpret_cast<const char*>(&len), 2);
  out << header;
  out.write(reinterpret_cast<const char*>(values.data()), static_cast<std::streamsize>(values.size() * sizeof(float)));
  if (!out) return Fail("writing " + opts["--out"] + " failed");
  std::printf("grid: %u x %u x %u voxels of %.3f m, origin (%.3f, %.3f, %.3f) (map version %llu) -> %s\n", grid.size[0],
              grid.size[1], grid.size[2], grid.voxel_size_m, grid.origin_m[0], grid.origin_m[1], grid.origin_m[2],
              static_cast<unsigned long long>(grid.map_version), opts["--out"].c_str());
  return 0;
}

int ClearCommand(Client& client, std::map<std::string, std::string>& opts) {
  if (!opts.count("--box") && !opts.count("--sphere")) {
    v1::ClearMapReply reply;
    grpc::Status s = client.ClearMap(&reply);
    if (!s.ok()) return FailRpc("ClearMap", s);
    std::printf("map cleared (map version %llu)\n", static_cast<unsigned long long>(reply.map_version()));
    return 0;
  }
  v1::ClearRegionRequest request;
  std::vector<double> v;
  if (opts.count("--box")) {
    if (!ParseList(opts["--box"], 6, &v)) return Fail("--box expects X0,Y0,Z0,X1,Y1,Z1");
    auto* b = request.mutable_box();
    b->mutable_min_m()->set_x(v[0]);
    b->mutable_min_m()->set_y(v[1]);
    b->mutable_min_m()->set_z(v[2]);
    b->mutable_max_m()->set_x(v[3]);
    b->mutable_max_m()->set_y(v[4]);
    b->mutable_max_m()->set_z(v[5]);
  } else {
    if (!ParseList(opts["--sphere"], 4, &v)) return Fail("--sphere expects X,Y,Z,R");
    auto* sp = request.mutable_sphere();
    sp->mutable_center_m()->set_x(v[0]);
    sp->mutable_center_m()->set_y(v[1]);
    sp->mutable_center_m()->set_z(v[2]);
    sp->set_radius_m(v[3]);
  }
  const std::string to = opts.count("--to") ? opts["--to"] : "unknown";
  if (to == "unknown") {
    request.set_clear_to(v1::CLEAR_TO_UNKNOWN);
  } else if (to == "free") {
    request.set_clear_to(v1::CLEAR_TO_FREE);
  } else {
    return Fail("--to must be unknown or free");
  }
  v1::ClearRegionReply reply;
  grpc::Status s = client.ClearRegion(request, &reply);
  if (!s.ok()) return FailRpc("ClearRegion", s);
  std::printf("region cleared to %s: %llu voxels changed (map version %llu)\n", to.c_str(),
              static_cast<unsigned long long>(reply.voxels_changed()),
              static_cast<unsigned long long>(reply.map_version()));
  return 0;
}

std::atomic<bool> g_stop_view{false};

int ViewCommand(Client& client, std::map<std::string, std::string>& opts) {
  clearance::cli::ViewOptions options;
  if (opts.count("--listen")) options.listen = opts["--listen"];
  if (opts.count("--three-dir")) options.three_dir = opts["--three-dir"];
  if (opts.count("--z") && !ParseDouble(opts["--z"], &options.slice_z_m)) return Fail("--z must be a number");
  if (opts.count("--robot-id")) {
    options.robot_id = opts["--robot-id"];
    if (!opts.count("--state") || !clearance::cli::ParseNumbers(opts["--state"], ',', &options.state)) {
      return Fail("--robot-id needs --state Q,Q,... (the robot's joint values, in its joint order)");
    }
  } else if (opts.count("--state")) {
    return Fail("--state needs --robot-id ID (a robot the daemon has loaded)");
  }
  v1::MapInfo info;  // fail now, not in the browser, when no daemon answers
  if (grpc::Status s = client.GetMapInfo(&info); !s.ok()) return FailRpc("GetMapInfo", s);
  struct sigaction stop {};
  stop.sa_handler = [](int) { g_stop_view = true; };
  sigaction(SIGINT, &stop, nullptr);
  sigaction(SIGTERM, &stop, nullptr);
  const std::string host = options.listen.substr(0, options.listen.rfind(':'));
  if (host != "127.0.0.1" && host != "localhost" && host != "[::1]" && host != "::1") {
    std::fprintf(stderr,
                 "clearance view: warning: listening on %s, not loopback: whoever reaches it reads the map with "
                 "this client's credentials (the page has no login)\n",
                 host.c_str());
  }
  clearance::cli::ViewHandler handler(&client, options);
  std::string error;
  const std::string port_file = opts.count("--port-file") ? opts["--port-file"] : "";
  const bool ok = clearance::cli::ServeView(
      &handler, options, &g_stop_view,
      [&](int port) {
        std::printf("clearance view: http://%s:%d/ (map version %llu at %s; Ctrl-C stops)\n", host.c_str(), port,
                    static_cast<unsigned long long>(info.map_version()), client.options().address.c_str());
        std::fflush(stdout);
        if (!port_file.empty()) {
          const std::string tmp = port_file + ".tmp";
          if (FILE* f = std::fopen(tmp.c_str(), "w")) {
            std::fprintf(f, "%d\n", port);
            std::fclose(f);
            std::rename(tmp.c_str(), port_file.c_str());
          }
        }
      },
      &error);
  return ok ? 0 : Fail(error);
}

}  // namespace

int main(int argc, char** argv) {
  // gRPC's own log lines (a refused TLS handshake prints several) would bury the one line the
  // CLI prints about the failure; GRPC_VERBOSITY set by the user still wins.
  setenv("GRPC_VERBOSITY", "NONE", /*overwrite=*/0);
  // Options with a value, anywhere on the line; everything else is the command and its arguments.
  static const char* kValued[] = {
      "--server",   "--token-file", "--tls-ca",     "--tls-server-name", "--timeout",   "--connect-timeout",
      "--dataset",  "--frames",     "--stride",     "--frame-stride",    "--radius",    "--margin",
      "--out",      "--z",          "--resolution", "--range",           "--min",       "--max",
      "--box",      "--sphere",     "--to",         "--listen",          "--three-dir", "--state",
      "--port-file"};
  std::map<std::string, std::string> opts;
  std::vector<std::string> positional;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      PrintUsage(stdout);
      return 0;
    }
    bool valued = false;
    for (const char* name : kValued) valued |= arg == name;
    for (const char* const* name = clearance::cli::kPlanOptions; *name != nullptr; ++name) valued |= arg == *name;
    if (arg == "--trajectory" || arg == "--compare" || arg == "--escape-endpoints" || arg == "--no-escape-endpoints") {
      opts[arg] = "1";
    } else if (valued) {
      if (i + 1 >= argc) return Fail(arg + " needs a value");
      opts[arg] = argv[++i];
    } else if (arg.size() > 2 && arg.compare(0, 2, "--") == 0 && !(arg.size() > 1 && std::isdigit(arg[2]))) {
      return Fail("unknown option " + arg + "; see --help");
    } else {
      positional.push_back(arg);
    }
  }
  if (positional.empty()) {
    PrintUsage(stderr);
    return 2;
  }
  ClientOptions options;
  if (opts.count("--server")) options.address = opts["--server"];
  std::string error;
  if (opts.count("--token-file")) {
    if (!clearance::client::ReadTextFile(opts["--token-file"], &options.token, &error)) return Fail(error);
    while (!options.token.empty() && std::isspace(static_cast<unsigned char>(options.token.back())))
      options.token.pop_back();
  }
  if (opts.count("--tls-ca") && !clearance::client::ReadTextFile(opts["--tls-ca"], &options.tls_ca_pem, &error)) {
    return Fail(error);
  }
  if (opts.count("--tls-server-name")) options.tls_server_name = opts["--tls-server-name"];
  if (opts.count("--connect-timeout") &&
      (!ParseDouble(opts["--connect-timeout"], &options.connect_timeout_s) || options.connect_timeout_s <= 0)) {
    return Fail("--connect-timeout must be > 0");
  }
  if (opts.count("--timeout") && (!ParseDouble(opts["--timeout"], &options.timeout_s) || options.timeout_s <= 0)) {
    return Fail("--timeout must be > 0");
  }
  std::unique_ptr<Client> client = Client::Create(options, &error);
  if (!client) return Fail(error);

  const std::string command = positional[0];
  const std::vector<std::string> args(positional.begin() + 1, positional.end());
  if (command == "replay") {
    const int rc = Replay(*client, opts);
    v1::MapInfo info;
    if (rc == 0 && client->GetMapInfo(&info).ok()) PrintInfo(info);
    return rc;
  }
  if (command == "info") {
    v1::MapInfo info;
    grpc::Status s = client->GetMapInfo(&info);
    if (!s.ok()) return FailRpc("GetMapInfo", s);
    PrintInfo(info);
    return 0;
  }
  if (command == "query") return Query(*client, args, opts);
  if (command == "mesh") return MeshCommand(*client, opts);
  if (command == "slice") return SliceCommand(*client, opts);
  if (command == "grid") return GridCommand(*client, opts);
  if (command == "save" || command == "load") {
    if (args.size() != 1) return Fail(command + " needs PATH");
    if (command == "save") {
      v1::SaveMapReply reply;
      grpc::Status s = client->SaveMap(args[0], &reply);
      if (!s.ok()) return FailRpc("SaveMap", s);
      std::printf("saved map version %llu to %s: %llu blocks written, %llu deleted, %.1f ms\n",
                  static_cast<unsigned long long>(reply.map_version()), args[0].c_str(),
                  static_cast<unsigned long long>(reply.blocks_written()),
                  static_cast<unsigned long long>(reply.blocks_deleted()), reply.save_ms());
    } else {
      v1::LoadMapReply reply;
      grpc::Status s = client->LoadMap(args[0], &reply);
      if (!s.ok()) return FailRpc("LoadMap", s);
      std::printf("loaded %s: %llu blocks, now map version %llu\n", args[0].c_str(),
                  static_cast<unsigned long long>(reply.blocks()),
                  static_cast<unsigned long long>(reply.map_version()));
    }
    return 0;
  }
  if (command == "clear") return ClearCommand(*client, opts);
  if (command == "plan") return clearance::cli::PlanCommand(*client, opts);
  if (command == "view") return ViewCommand(*client, opts);
  if (command == "check") return clearance::cli::CheckCommand(*client, opts);
  return Fail("unknown command '" + command + "'; see --help");
}
