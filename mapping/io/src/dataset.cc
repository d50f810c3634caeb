#include "clearance/mapping/io/dataset.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "clearance/mapping/io/ply.h"
#include "clearance/mapping/io/png.h"

namespace clearance::io {
namespace fs = std::filesystem;
namespace {

Expected<std::string> ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFound(path + ": cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The number after "key": in a flat JSON text (enough for cam_params.json).
Expected<double> JsonNumber(const std::string& text, const std::string& key, const std::string& path) {
  const std::string quoted = "\"" + key + "\"";
  const size_t at = text.find(quoted);
  if (at == std::string::npos) return DataLoss(path + ": missing field \"" + key + "\"");
  size_t colon = text.find(':', at + quoted.size());
  if (colon == std::string::npos) return DataLoss(path + ": field \"" + key + "\" has no value");
  const char* begin = text.c_str() + colon + 1;
  char* end = nullptr;
  const double v = std::strtod(begin, &end);
  if (end == begin || !std::isfinite(v)) return DataLoss(path + ": field \"" + key + "\" is not a number");
  return v;
}

std::string FrameName(const std::string& prefix, int i, const std::string& suffix) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d", i);
  return prefix + buf + suffix;
}

Expected<Transform> PoseOfFrame(const Mat4d& m, const std::string& where) {
  Expected<Transform> pose = PoseFromMatrix(m);
  if (!pose) return InvalidArgument(where + ": " + pose.error().message());
  return pose;
}

class ReplicaDataset final : public Dataset {
 public:
  static Expected<std::unique_ptr<Dataset>> Open(const std::string& dir, const DatasetOptions& options) {
    auto ds = std::unique_ptr<ReplicaDataset>(new ReplicaDataset());
    ds->dir_ = dir;
    if (!fs::is_directory(dir)) return NotFound(dir + ": not a directory (replica:DIR)");
    CLEARANCE_ASSIGN_OR_RETURN(ds->camera_, ReadReplicaCamera(dir + "/cam_params.json", &ds->scale_));
    CLEARANCE_ASSIGN_OR_RETURN(ds->poses_, ReadTrajectory(dir + "/traj.txt"));
    for (const char* sub : {"results", "depth"}) {
      if (fs::exists(dir + "/" + sub + "/" + FrameName("depth", 0, ".png"))) ds->depth_dir_ = dir + "/" + sub;
    }
    if (ds->depth_dir_.empty()) {
      return NotFound(dir + ": no depth frames (expected results/depth000000.png or depth/depth000000.png)");
    }
    int n = 0;
    while (n < static_cast<int>(ds->poses_.size()) && fs::exists(ds->depth_dir_ + "/" + FrameName("depth", n, ".png")))
      ++n;
    ds->frames_ = options.max_frames > 0 ? std::min(n, options.max_frames) : n;
    return std::unique_ptr<Dataset>(std::move(ds));
  }

  std::string name() const override { return "replica:" + dir_; }
  int num_frames() const override { return frames_; }

  Expected<Frame> LoadFrame(int i) override {
    if (i < 0 || i >= frames_) return OutOfRange("frame " + std::to_string(i) + " of " + std::to_string(frames_));
    Frame f;
    f.index = i;
    CLEARANCE_ASSIGN_OR_RETURN(f.T_W_S, PoseOfFrame(poses_[i], dir_ + "/traj.txt line " + std::to_string(i + 1)));
    const std::string path = depth_dir_ + "/" + FrameName("depth", i, ".png");
    CLEARANCE_ASSIGN_OR_RETURN(f.depth, ReadDepthPng(path, scale_));
    if (f.depth.width != camera_.width || f.depth.height != camera_.height) {
      return DataLoss(path + ": image is " + std::to_string(f.depth.width) + "x" + std::to_string(f.depth.height) +
                      " but cam_params.json says " + std::to_string(camera_.width) + "x" +
                      std::to_string(camera_.height));
    }
    f.has_depth = true;
    f.camera = camera_;
    return f;
  }

  Expected<GroundTruth> LoadGroundTruth() override {
    GroundTruth gt;
    for (const char* name : {"office0_mesh.ply", "mesh.ply"}) {
      const std::string path = dir_ + "/" + name;
      if (!fs::exists(path)) continue;
      CLEARANCE_ASSIGN_OR_RETURN(TriangleMesh mesh, ReadPly(path));
      gt.mesh = std::move(mesh);
      break;
    }
    return gt;
  }

 private:
  std::string dir_;
  std::string depth_dir_;
  PinholeCamera camera_;
  float scale_{1.0f};
  std::vector<Mat4d> poses_;
  int frames_{0};
};

// Depth rendered from a mesh or a scene at a list of poses.
class RenderedDataset final : public Dataset {
 public:
  RenderedDataset(std::string name, PinholeCamera camera, std::vector<Mat4d> poses, GroundTruth gt,
                  const DatasetOptions& options, float max_range_m)
      : name_(std::move(name)), camera_(camera), poses_(std::move(poses)), gt_(std::move(gt)), options_(options) {
    render_.max_range_m = max_range_m;
    render_.threads = options.render_threads;
    if (gt_.mesh) bvh_ = std::make_unique<MeshBvh>(*gt_.mesh);
    if (gt_.scene) scene_caster_ = std::make_unique<SceneRayCaster>(*gt_.scene);
    const int stride = std::max(1, options.frame_stride);
    const int n = (static_cast<int>(poses_.size()) + stride - 1) / stride;
    frames_ = options.max_frames > 0 ? std::min(n, options.max_frames) : n;
  }

  std::string name() const override { return name_; }
  int num_frames() const override { return frames_; }

  Expected<Frame> LoadFrame(int i) override {
    if (i < 0 || i >= frames_) return OutOfRange("frame " + std::to_string(i) + " of " + std::to_string(frames_));
    const int pose_index = i * std::max(1, options_.frame_stride);
    Frame f;
    f.index = i;
    CLEARANCE_ASSIGN_OR_RETURN(f.T_W_S, PoseOfFrame(poses_[pose_index], name_ + " pose " + std::to_string(pose_index)));
    const RayCastable& world = bvh_ ? static_cast<const RayCastable&>(*bvh_) : *scene_caster_;
    f.depth = RenderDepth(world, camera_, f.T_W_S, render_);
    f.camera = camera_;
    f.has_depth = true;
    return f;
  }

  Expected<GroundTruth> LoadGroundTruth() override { return gt_; }

 private:
  std::string name_;
  PinholeCamera camera_;
  std::vector<Mat4d> poses_;
  GroundTruth gt_;
  DatasetOptions options_;
  RenderOptions render_;
  std::unique_ptr<MeshBvh> bvh_;
  std::unique_ptr<SceneRayCaster> scene_caster_;
  int frames_{0};
};

class ThreeDMatchDataset final : public Dataset {
 public:
  static Expected<std::unique_ptr<Dataset>> Open(const std::string& dir, const DatasetOptions& options) {
    if (!fs::is_directory(dir)) return NotFound(dir + ": not a directory (3dmatch:DIR)");
    auto ds = std::unique_ptr<ThreeDMatchDataset>(new ThreeDMatchDataset());
    ds->dir_ = dir;
    std::string k_path;
    for (const std::string& cand : {dir + "/camera-intrinsics.txt", dir + "/../camera-intrinsics.txt"}) {
      if (fs::exists(cand)) {
        k_path = cand;
        break;
      }
    }
    if (k_path.empty()) return NotFound(dir + "/camera-intrinsics.txt: missing (3×3 intrinsics matrix)");
    std::ifstream in(k_path);
    double k[9];
    for (double& v : k) {
      if (!(in >> v)) return DataLoss(k_path + ": expected 9 numbers (a 3×3 matrix)");
    }
    ds->frame_dir_ = dir;
    if (!fs::exists(dir + "/" + FrameName("frame-", 0, ".depth.png")) &&
        fs::exists(dir + "/seq-01/" + FrameName("frame-", 0, ".depth.png"))) {
      ds->frame_dir_ = dir + "/seq-01";
    }
    int n = 0;
    while (fs::exists(ds->frame_dir_ + "/" + FrameName("frame-", n, ".depth.png"))) ++n;
    if (n == 0) return NotFound(dir + ": no frames (expected frame-000000.depth.png)");
    // The image size comes from the first frame.
    CLEARANCE_ASSIGN_OR_RETURN(Image16 first, ReadPng16(ds->frame_dir_ + "/" + FrameName("frame-", 0, ".depth.png")));
    ds->camera_ = {first.width,
                   first.height,
                   static_cast<float>(k[0]),
                   static_cast<float>(k[4]),
                   static_cast<float>(k[2]),
                   static_cast<float>(k[5])};
    if (Status s = ds->camera_.Validate(); !s.ok()) return DataLoss(k_path + ": " + s.message());
    ds->frames_ = options.max_frames > 0 ? std::min(n, options.max_frames) : n;
    return std::unique_ptr<Dataset>(std::move(ds));
  }

  std::string name() const override { return "3dmatch:" + dir_; }
  int num_frames() const override { return frames_; }

  Expected<Frame> LoadFrame(int i) override {
    if (i < 0 || i >= frames_) return OutOfRange("frame " + std::to_string(i) + " of " + std::to_string(frames_));
    Frame f;
    f.index = i;
    const std::string pose_path = frame_dir_ + "/" + FrameName("frame-", i, ".pose.txt");
    CLEARANCE_ASSIGN_OR_RETURN(Mat4d m, ReadMatrix4(pose_path));
    CLEARANCE_ASSIGN_OR_RETURN(f.T_W_S, PoseOfFrame(m, pose_path));
    const std::string path = frame_dir_ + "/" + FrameName("frame-", i, ".depth.png");
    CLEARANCE_ASSIGN_OR_RETURN(f.depth, ReadDepthPng(path, 1000.0f));
    if (f.depth.width != camera_.width || f.depth.height != camera_.height) {
      return DataLoss(path + ": image size differs from the first frame");
    }
    // 7-Scenes marks invalid depth with 65535.
    for (float& d : f.depth.depth_m) {
      if (d >= 65.535f) d = 0.0f;
    }
    f.has_depth = true;
    f.camera = camera_;
    return f;
  }

  Expected<GroundTruth> LoadGroundTruth() override { return GroundTruth{}; }

 private:
  std::string dir_;
  std::string frame_dir_;
  PinholeCamera camera_;
  int frames_{0};
};

class PlyCloudDataset final : public Dataset {
 public:
  static Expected<std::unique_ptr<Dataset>> Open(const std::string& dir, const DatasetOptions& options) {
    if (!fs::is_directory(dir)) return NotFound(dir + ": not a directory (ply:DIR)");
    auto ds = std::unique_ptr<PlyCloudDataset>(new PlyCloudDataset());
    ds->dir_ = dir;
    int n = 0;
    while (fs::exists(dir + "/" + FrameName("frame-", n, ".ply"))) ++n;
    if (n == 0) return NotFound(dir + ": no point clouds (expected frame-000000.ply)");
    ds->frames_ = options.max_frames > 0 ? std::min(n, options.max_frames) : n;
    return std::unique_ptr<Dataset>(std::move(ds));
  }

  std::string name() const override { return "ply:" + dir_; }
  int num_frames() const override { return frames_; }

  Expected<Frame> LoadFrame(int i) override {
    if (i < 0 || i >= frames_) return OutOfRange("frame " + std::to_string(i) + " of " + std::to_string(frames_));
    Frame f;
    f.index = i;
    const std::string pose_path = dir_ + "/" + FrameName("frame-", i, ".pose.txt");
    CLEARANCE_ASSIGN_OR_RETURN(Mat4d m, ReadMatrix4(pose_path));
    CLEARANCE_ASSIGN_OR_RETURN(f.T_W_S, PoseOfFrame(m, pose_path));
    CLEARANCE_ASSIGN_OR_RETURN(TriangleMesh cloud, ReadPly(dir_ + "/" + FrameName("frame-", i, ".ply")));
    f.cloud.points_S = std::move(cloud.vertices);
    return f;
  }

  Expected<GroundTruth> LoadGroundTruth() override { return GroundTruth{}; }

 private:
  std::string dir_;
  int frames_{0};
};

// The built-in room seen by a camera circling its centre, looking outward and slightly down.
std::unique_ptr<Dataset> SyntheticRoom(const DatasetOptions& options) {
  const PinholeCamera camera{640, 480, 525.0f, 525.0f, 319.5f, 239.5f};
  std::vector<Mat4d> poses;
  constexpr int kFrames = 60;
  for (int i = 0; i < kFrames; ++i) {
    const float a = 2.0f * static_cast<float>(M_PI) * i / kFrames;
    const Vec3f eye(1.2f * std::cos(a), 1.0f * std::sin(a), 1.3f + 0.2f * std::sin(3 * a));
    const Vec3f target = eye + Vec3f(std::cos(a + 0.6f), std::sin(a + 0.6f), -0.35f);
    poses.push_back(LookAt(eye, target).matrix().cast<double>());
  }
  GroundTruth gt;
  gt.scene = Scene::Room();
  return std::make_unique<RenderedDataset>("synthetic:room", camera, std::move(poses), std::move(gt), options, 8.0f);
}

}  // namespace

Expected<PinholeCamera> ReadReplicaCamera(const std::string& path, float* depth_scale) {
  CLEARANCE_ASSIGN_OR_RETURN(std::string text, ReadText(path));
  double v[7];
  const char* keys[7] = {"w", "h", "fx", "fy", "cx", "cy", "scale"};
  for (int i = 0; i < 7; ++i) {
    CLEARANCE_ASSIGN_OR_RETURN(v[i], JsonNumber(text, keys[i], path));
  }
  PinholeCamera camera{static_cast<int>(v[0]),   static_cast<int>(v[1]),   static_cast<float>(v[2]),
                       static_cast<float>(v[3]), static_cast<float>(v[4]), static_cast<float>(v[5])};
  if (Status s = camera.Validate(); !s.ok()) return DataLoss(path + ": " + s.message());
  if (!(v[6] > 0)) return DataLoss(path + ": scale must be > 0");
  if (depth_scale != nullptr) *depth_scale = static_cast<float>(v[6]);
  return camera;
}

Expected<std::vector<Mat4d>> ReadTrajectory(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFound(path + ": cannot open trajectory file");
  std::vector<Mat4d> poses;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream ls(line);
    Mat4d m;
    for (int k = 0; k < 16; ++k) {
      if (!(ls >> m(k / 4, k % 4))) {
        return DataLoss(path + ":" + std::to_string(line_no) + ": expected 16 numbers (a row-major 4x4 pose)");
      }
    }
    poses.push_back(m);
  }
  if (poses.empty()) return DataLoss(path + ": no poses");
  return poses;
}

Expected<Mat4d> ReadMatrix4(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFound(path + ": cannot open pose file");
  Mat4d m;
  for (int k = 0; k < 16; ++k) {
    if (!(in >> m(k / 4, k % 4))) return DataLoss(path + ": expected 16 numbers (a 4x4 matrix)");
  }
  return m;
}

Expected<std::unique_ptr<Dataset>> OpenDataset(const std::string& spec, const DatasetOptions& options) {
  const size_t colon = spec.find(':');
  if (colon == std::string::npos) {
    return InvalidArgument("dataset '" + spec +
                           "' must be KIND:PATH (replica, replica-render, 3dmatch, ply, synthetic)");
  }
  const std::string kind = spec.substr(0, colon);
  const std::string path = spec.substr(colon + 1);
  if (kind == "replica") return ReplicaDataset::Open(path, options);
  if (kind == "3dmatch") return ThreeDMatchDataset::Open(path, options);
  if (kind == "ply") return PlyCloudDataset::Open(path, options);
  if (kind == "synthetic") {
    if (path != "room") return InvalidArgument("unknown synthetic scene '" + path + "' (expected room)");
    return SyntheticRoom(options);
  }
  if (kind == "replica-render") {
    if (!fs::is_directory(path)) return NotFound(path + ": not a directory (replica-render:DIR)");
    float scale = 1.0f;
    CLEARANCE_ASSIGN_OR_RETURN(PinholeCamera camera, ReadReplicaCamera(path + "/cam_params.json", &scale));
    CLEARANCE_ASSIGN_OR_RETURN(std::vector<Mat4d> poses, ReadTrajectory(path + "/traj.txt"));
    std::string mesh_path;
    for (const char* name : {"office0_mesh.ply", "mesh.ply"}) {
      if (fs::exists(path + "/" + name)) mesh_path = path + "/" + name;
    }
    if (mesh_path.empty()) return NotFound(path + ": no mesh to render (office0_mesh.ply or mesh.ply)");
    CLEARANCE_ASSIGN_OR_RETURN(TriangleMesh mesh, ReadPly(mesh_path));
    GroundTruth gt;
    gt.mesh = std::move(mesh);
    return std::unique_ptr<Dataset>(std::make_unique<RenderedDataset>("replica-render:" + path, camera,
                                                                      std::move(poses), std::move(gt), options, 10.0f));
  }
  return InvalidArgument("unknown dataset kind '" + kind +
                         "' (expected replica, replica-render, 3dmatch, ply, synthetic)");
}

}  // namespace clearance::io
