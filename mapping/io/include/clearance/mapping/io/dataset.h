#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "clearance/mapping/scene.h"
#include "clearance/mapping/sensor.h"
#include "clearance/mapping/status.h"
#include "clearance/mapping/triangle_mesh.h"

namespace clearance::io {

/// One scan of a sequence: a depth image with its camera, or a point cloud.
struct Frame {
  int index{0};                            // position in the sequence
  Transform T_W_S{Transform::Identity()};  // sensor pose, already validated
  bool has_depth{false};                   // true: depth + camera; false: cloud
  DepthImage depth;                        // depth in metres along the optical axis
  PinholeCamera camera;                    // intrinsics of depth
  PointCloud cloud;                        // points in the sensor frame
};

/// Ground truth that comes with a sequence, when it has any.
struct GroundTruth {
  std::optional<TriangleMesh> mesh;  // the true surface (Replica: office0_mesh.ply)
  std::optional<Scene> scene;        // exact primitives (synthetic scenes)
};

/// A sequence of scans read (or rendered) on demand. Not thread-safe.
class Dataset {
 public:
  virtual ~Dataset() = default;
  /// "replica:PATH", "3dmatch:PATH", ...
  virtual std::string name() const = 0;
  virtual int num_frames() const = 0;
  /// Frame i. Errors: i out of range; a missing or corrupt file (named); a pose that is not a
  /// rigid transform (the frame must then be skipped, never fused).
  virtual Expected<Frame> LoadFrame(int i) = 0;
  /// The ground truth, loaded on first call (may be empty).
  virtual Expected<GroundTruth> LoadGroundTruth() = 0;
};

struct DatasetOptions {
  int max_frames{0};      // 0 = all frames; otherwise at most this many
  int frame_stride{1};    // use every n-th pose (rendered and synthetic sequences); >= 1
  int render_threads{1};  // threads for rendered datasets
};

/// Opens a dataset from a spec:
/// - `replica:DIR` — cam_params.json, traj.txt, depth PNGs in DIR/results/depthNNNNNN.png or
///   DIR/depth/depthNNNNNN.png (value / scale = metres);
/// - `replica-render:DIR` — the same camera and trajectory, depth ray-cast from DIR's mesh
///   (office0_mesh.ply or mesh.ply) at every pose of traj.txt;
/// - `3dmatch:DIR` — camera-intrinsics.txt (3×3 K), frame-NNNNNN.depth.png in millimetres
///   (0 = invalid), frame-NNNNNN.pose.txt (4×4 camera-to-world); frames in DIR or DIR/seq-01;
/// - `ply:DIR` — frame-NNNNNN.ply point clouds (sensor frame) with frame-NNNNNN.pose.txt;
/// - `synthetic:room` — the built-in room rendered by a 640×480 camera along a loop.
Expected<std::unique_ptr<Dataset>> OpenDataset(const std::string& spec, const DatasetOptions& options = {});

/// Reads "w h fx fy cx cy scale" from a Replica cam_params.json.
Expected<PinholeCamera> ReadReplicaCamera(const std::string& path, float* depth_scale);
/// Reads a trajectory file: one row-major 4×4 matrix (16 numbers) per line. Poses that are not
/// rigid stay in the list as raw matrices; the loader of each frame rejects them.
Expected<std::vector<Mat4d>> ReadTrajectory(const std::string& path);
/// Reads a 4×4 matrix written as 4 rows of 4 numbers (3DMatch pose files).
Expected<Mat4d> ReadMatrix4(const std::string& path);

}  // namespace clearance::io
