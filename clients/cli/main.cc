// clearance: the command-line client of clearanced. See `clearance --help`.

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "clearance/client/client.h"
#include "clearance/mapping/io/dataset.h"
#include "clearance/mapping/io/ply.h"
#include "clearance/mapping/io/png.h"
#include "cli_common.h"
#include "cli_options.h"
#include "frame_message.h"
#include "plan_commands.h"
#include "slice_image.h"
#include "view_server.h"

namespace {

using clearance::client::Client;
using clearance::client::ClientOptions;
namespace v1 = clearance::v1;

using clearance::cli::Count;
using clearance::cli::Fail;
using clearance::cli::FailRpc;
using clearance::cli::Finite;
using clearance::cli::NonNegative;
using clearance::cli::Positive;

struct ReplayOptions {
  std::string dataset;
  std::optional<int> frames, frame_stride;
  std::string old_stride;  // the old name of --frame-stride: refused, naming the new one
};
struct QueryOptions {
  double x{0}, y{0}, z{0};
  std::optional<double> radius_m;
  double margin_m{0};
};
struct SliceOptions {
  double z{0};
  std::string out;
  std::optional<double> resolution_m, range_m;
};
struct GridOptions {
  std::vector<double> min, max;
  std::string out;
};
struct ClearOptions {
  std::vector<double> box, sphere;
  std::string to{"unknown"};
};
struct ViewCommandOptions {
  clearance::cli::ViewOptions view;
  std::string port_file;
};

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

int Replay(Client& client, const ReplayOptions& o) {
  if (!o.old_stride.empty()) return Fail("replay: --stride is now --frame-stride");
  clearance::io::DatasetOptions options;
  if (o.frames) options.max_frames = *o.frames;
  if (o.frame_stride) options.frame_stride = *o.frame_stride;
  options.render_threads = 2;
  auto dataset = clearance::io::OpenDataset(o.dataset, options);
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

int Query(Client& client, const QueryOptions& o) {
  const double p[3] = {o.x, o.y, o.z};
  if (o.radius_m) {
    const double r = *o.radius_m, margin = o.margin_m;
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

int MeshCommand(Client& client, const std::string& path) {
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
  if (clearance::Status w = clearance::io::WritePly(path, out); !w.ok()) return Fail(w.ToString());
  std::printf("mesh: %zu vertices, %zu triangles (map version %llu) -> %s\n", out.vertices.size(), out.triangles.size(),
              static_cast<unsigned long long>(mesh.map_version), path.c_str());
  return 0;
}

int SliceCommand(Client& client, const SliceOptions& o) {
  const double z = o.z;
  v1::GetEsdfSliceRequest request;
  request.set_z_m(z);
  if (o.resolution_m) request.set_resolution_m(*o.resolution_m);
  v1::EsdfSlice slice;
  grpc::Status s = client.GetEsdfSlice(request, &slice);
  if (!s.ok()) return FailRpc("GetEsdfSlice", s);
  double range = 1.0;
  if (o.range_m) {
    range = *o.range_m;
  } else {
    v1::MapInfo info;
    if (client.GetMapInfo(&info).ok()) range = info.max_distance_m();
  }
  const std::vector<float> d = clearance::client::UnpackFloats(slice.distances_f32());
  const std::vector<uint8_t> observed(slice.observed().begin(), slice.observed().end());
  const clearance::cli::SliceImage img = clearance::cli::RenderSlice(d, observed, static_cast<int>(slice.width()),
                                                                     static_cast<int>(slice.height()), float(range));
  if (clearance::Status w = clearance::io::WritePngRgb(o.out, img.width, img.height, img.rgb); !w.ok()) {
    return Fail(w.ToString());
  }
  std::printf(
      "slice z=%.3f m: %ux%u samples of %.3f m from (%.2f, %.2f), colours ±%.2f m, grey = unknown "
      "(map version %llu) -> %s\n",
      z, slice.width(), slice.height(), slice.resolution_m(), slice.origin_m().x(), slice.origin_m().y(), range,
      static_cast<unsigned long long>(slice.map_version()), o.out.c_str());
  return 0;
}

int GridCommand(Client& client, const GridOptions& o) {
  const std::vector<double>& lo = o.min;
  const std::vector<double>& hi = o.max;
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
  std::ofstream out(o.out, std::ios::binary);
  if (!out) return Fail("cannot write " + o.out);
  out.write("\x93NUMPY\x01\x00", 8);
  const uint16_t len = static_cast<uint16_t>(header.size());
  out.write(reinterpret_cast<const char*>(&len), 2);
  out << header;
  out.write(reinterpret_cast<const char*>(values.data()), static_cast<std::streamsize>(values.size() * sizeof(float)));
  if (!out) return Fail("writing " + o.out + " failed");
  std::printf("grid: %u x %u x %u voxels of %.3f m, origin (%.3f, %.3f, %.3f) (map version %llu) -> %s\n", grid.size[0],
              grid.size[1], grid.size[2], grid.voxel_size_m, grid.origin_m[0], grid.origin_m[1], grid.origin_m[2],
              static_cast<unsigned long long>(grid.map_version), o.out.c_str());
  return 0;
}

int ClearCommand(Client& client, const ClearOptions& o) {
  if (o.box.empty() && o.sphere.empty()) {
    v1::ClearMapReply reply;
    grpc::Status s = client.ClearMap(&reply);
    if (!s.ok()) return FailRpc("ClearMap", s);
    std::printf("map cleared (map version %llu)\n", static_cast<unsigned long long>(reply.map_version()));
    return 0;
  }
  v1::ClearRegionRequest request;
  if (!o.box.empty()) {
    const std::vector<double>& v = o.box;
    auto* b = request.mutable_box();
    b->mutable_min_m()->set_x(v[0]);
    b->mutable_min_m()->set_y(v[1]);
    b->mutable_min_m()->set_z(v[2]);
    b->mutable_max_m()->set_x(v[3]);
    b->mutable_max_m()->set_y(v[4]);
    b->mutable_max_m()->set_z(v[5]);
  } else {
    const std::vector<double>& v = o.sphere;
    auto* sp = request.mutable_sphere();
    sp->mutable_center_m()->set_x(v[0]);
    sp->mutable_center_m()->set_y(v[1]);
    sp->mutable_center_m()->set_z(v[2]);
    sp->set_radius_m(v[3]);
  }
  const std::string& to = o.to;
  request.set_clear_to(to == "free" ? v1::CLEAR_TO_FREE : v1::CLEAR_TO_UNKNOWN);
  v1::ClearRegionReply reply;
  grpc::Status s = client.ClearRegion(request, &reply);
  if (!s.ok()) return FailRpc("ClearRegion", s);
  std::printf("region cleared to %s: %llu voxels changed (map version %llu)\n", to.c_str(),
              static_cast<unsigned long long>(reply.voxels_changed()),
              static_cast<unsigned long long>(reply.map_version()));
  return 0;
}

std::atomic<bool> g_stop_view{false};

int ViewCommand(Client& client, const ViewCommandOptions& o) {
  const clearance::cli::ViewOptions& options = o.view;
  if (!options.robot_id.empty() && options.state.empty()) {
    return Fail("--robot-id needs --state Q,Q,... (the robot's joint values, in its joint order)");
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
  const std::string& port_file = o.port_file;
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
  CLI::App app{"clearance: the command-line client of clearanced. `clearance COMMAND --help` describes a command.",
               "clearance"};
  app.require_subcommand(1);
  clearance::cli::NameFailures(&app);

  ClientOptions options;
  std::string token_file, tls_ca;
  app.add_option("--server", options.address, "clearanced's address host:port")->capture_default_str();
  app.add_option("--token-file", token_file, "bearer token for a daemon started with --auth-token-file")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-ca", tls_ca, "PEM root certificate: connect with TLS")->check(CLI::ExistingFile);
  app.add_option("--tls-server-name", options.tls_server_name,
                 "the name the certificate must carry (default: the address's host)");
  app.add_option("--timeout", options.timeout_s, "deadline of each call, seconds (replay: the whole stream)")
      ->check(Positive())
      ->capture_default_str();
  app.add_option("--connect-timeout", options.connect_timeout_s,
                 "fail at once when no daemon answers within this many seconds")
      ->check(Positive())
      ->capture_default_str();

  ReplayOptions replay;
  CLI::App* replay_command =
      app.add_subcommand("replay", "Streams a dataset's scans with a progress bar, then prints the map's info.");
  replay_command
      ->add_option("--dataset", replay.dataset,
                   "replica:DIR, replica-render:DIR, 3dmatch:DIR, ply:DIR or synthetic:room")
      ->required();
  replay_command->add_option("--frames", replay.frames, "at most this many frames (default: all)")->check(Count());
  replay_command->add_option("--frame-stride", replay.frame_stride, "every S-th frame (default 1)")->check(Count());
  replay_command->add_option("--stride", replay.old_stride)->group("");  // refused, naming --frame-stride

  CLI::App* info_command = app.add_subcommand("info", "The map's version, layers, bounds and timings.");

  QueryOptions query;
  CLI::App* query_command =
      app.add_subcommand("query", "The distance and gradient at a point; with --radius, the sphere's verdict.");
  query_command->add_option("x", query.x, "metres")->required()->check(Finite());
  query_command->add_option("y", query.y, "metres")->required()->check(Finite());
  query_command->add_option("z", query.z, "metres")->required()->check(Finite());
  CLI::Option* radius = query_command->add_option("--radius", query.radius_m, "check a sphere of this radius, metres")
                            ->check(NonNegative());
  query_command->add_option("--margin", query.margin_m, "the clearance the sphere must keep, metres")
      ->check(NonNegative())
      ->needs(radius);

  std::string mesh_out;
  CLI::App* mesh_command = app.add_subcommand("mesh", "Writes the surface mesh.");
  mesh_command->add_option("--out", mesh_out, "FILE.ply")->required();

  SliceOptions slice;
  CLI::App* slice_command =
      app.add_subcommand("slice", "Writes a colour-mapped ESDF slice at height Z with a scale in metres.");
  slice_command->add_option("--z", slice.z, "the slice's height, metres")->required()->check(Finite());
  slice_command->add_option("--out", slice.out, "FILE.png")->required();
  slice_command->add_option("--resolution", slice.resolution_m, "sample spacing, metres (default: the voxel)")
      ->check(Positive());
  slice_command->add_option("--range", slice.range_m, "colours span ±this many metres (default: the ESDF's range)")
      ->check(Positive());

  GridOptions grid;
  CLI::App* grid_command =
      app.add_subcommand("grid", "Writes the dense ESDF in a box: float32 NumPy [z][y][x], NaN where unknown.");
  grid_command->add_option("--min", grid.min, "the box's corner X,Y,Z")
      ->delimiter(',')
      ->expected(3)
      ->required()
      ->check(Finite());
  grid_command->add_option("--max", grid.max, "the opposite corner X,Y,Z")
      ->delimiter(',')
      ->expected(3)
      ->required()
      ->check(Finite());
  grid_command->add_option("--out", grid.out, "FILE.npy")->required();

  std::string save_path, load_path;
  CLI::App* save_command = app.add_subcommand("save", "Saves the map (a path relative to the daemon's map directory).");
  save_command->add_option("path", save_path, "PATH")->required();
  CLI::App* load_command = app.add_subcommand("load", "Loads a map (a path relative to the daemon's map directory).");
  load_command->add_option("path", load_path, "PATH")->required();

  ClearOptions clear;
  CLI::App* clear_command = app.add_subcommand("clear", "Clears the whole map, or a region of it.");
  CLI::Option* box = clear_command->add_option("--box", clear.box, "the region X0,Y0,Z0,X1,Y1,Z1")
                         ->delimiter(',')
                         ->expected(6)
                         ->check(Finite());
  clear_command->add_option("--sphere", clear.sphere, "the region X,Y,Z,R")
      ->delimiter(',')
      ->expected(4)
      ->check(Finite())
      ->excludes(box);
  clear_command->add_option("--to", clear.to, "what the region becomes")
      ->check(CLI::IsMember({"unknown", "free"}))
      ->capture_default_str();

  clearance::cli::PlanOptions plan;
  CLI::App* plan_command = clearance::cli::AddPlanCommand(&app, &plan);
  clearance::cli::CheckOptions check;
  CLI::App* check_command = clearance::cli::AddCheckCommand(&app, &check);

  ViewCommandOptions view;
  CLI::App* view_command =
      app.add_subcommand("view", "A web page showing the daemon live (default http://127.0.0.1:8090/).");
  view_command->footer(
      "The page shows the mesh, an ESDF slice with its scale (unknown space hatched), the known obstacles, a "
      "robot's spheres at a state and the last planned path, animated. It listens on loopback unless --listen says "
      "otherwise; three.js comes from Debian's libjs-three; Ctrl-C stops it.");
  view_command->add_option("--listen", view.view.listen, "host:port (port 0: any free port)")->capture_default_str();
  view_command->add_option("--z", view.view.slice_z_m, "the slice's height the page starts with, metres")
      ->check(Finite())
      ->capture_default_str();
  CLI::Option* robot_id =
      view_command->add_option("--robot-id", view.view.robot_id, "show this loaded robot's spheres at --state");
  view_command->add_option("--state", view.view.state, "the robot's joint values Q,Q,... (its joint order)")
      ->delimiter(',')
      ->check(Finite())
      ->needs(robot_id);
  view_command->add_option("--three-dir", view.view.three_dir, "where three.js is")->capture_default_str();
  view_command->add_option("--port-file", view.port_file, "writes the port it listens on to this file");

  // Options before or after the command: the global ones are read wherever they stand.
  for (CLI::App* command : app.get_subcommands({})) command->fallthrough();
  if (const int code = clearance::cli::ParseCommandLine(&app, argc, argv); code >= 0) return code;

  std::string error;
  if (!token_file.empty()) {
    if (!clearance::client::ReadTextFile(token_file, &options.token, &error)) return Fail(error);
    while (!options.token.empty() && std::isspace(static_cast<unsigned char>(options.token.back())))
      options.token.pop_back();
  }
  if (!tls_ca.empty() && !clearance::client::ReadTextFile(tls_ca, &options.tls_ca_pem, &error)) return Fail(error);
  std::unique_ptr<Client> client = Client::Create(options, &error);
  if (!client) return Fail(error);

  if (replay_command->parsed()) {
    const int rc = Replay(*client, replay);
    v1::MapInfo info;
    if (rc == 0 && client->GetMapInfo(&info).ok()) PrintInfo(info);
    return rc;
  }
  if (info_command->parsed()) {
    v1::MapInfo info;
    grpc::Status s = client->GetMapInfo(&info);
    if (!s.ok()) return FailRpc("GetMapInfo", s);
    PrintInfo(info);
    return 0;
  }
  if (query_command->parsed()) return Query(*client, query);
  if (mesh_command->parsed()) return MeshCommand(*client, mesh_out);
  if (slice_command->parsed()) return SliceCommand(*client, slice);
  if (grid_command->parsed()) return GridCommand(*client, grid);
  if (save_command->parsed()) {
    v1::SaveMapReply reply;
    grpc::Status s = client->SaveMap(save_path, &reply);
    if (!s.ok()) return FailRpc("SaveMap", s);
    std::printf("saved map version %llu to %s: %llu blocks written, %llu deleted, %.1f ms\n",
                static_cast<unsigned long long>(reply.map_version()), save_path.c_str(),
                static_cast<unsigned long long>(reply.blocks_written()),
                static_cast<unsigned long long>(reply.blocks_deleted()), reply.save_ms());
    return 0;
  }
  if (load_command->parsed()) {
    v1::LoadMapReply reply;
    grpc::Status s = client->LoadMap(load_path, &reply);
    if (!s.ok()) return FailRpc("LoadMap", s);
    std::printf("loaded %s: %llu blocks, now map version %llu\n", load_path.c_str(),
                static_cast<unsigned long long>(reply.blocks()), static_cast<unsigned long long>(reply.map_version()));
    return 0;
  }
  if (clear_command->parsed()) return ClearCommand(*client, clear);
  if (plan_command->parsed()) return clearance::cli::PlanCommand(*client, plan);
  if (check_command->parsed()) return clearance::cli::CheckCommand(*client, check);
  if (view_command->parsed()) return ViewCommand(*client, view);
  return Fail("no command given (see clearance --help)");
}
