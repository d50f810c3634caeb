#include "support/test_support.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

namespace clearance::testing {

std::string SharedDir() {
  const char* env = std::getenv("CLEARANCE_SHARED_DIR");  // a user may point at their own copy
  const std::string dir = env != nullptr && *env != '\0' ? env : CLEARANCE_SHARED_DIR;
  return std::filesystem::is_directory(dir) ? dir : "";
}

bool Exists(const std::string& path) { return std::filesystem::exists(path); }

PinholeCamera SmallCamera() { return {160, 120, 138.6f, 138.6f, 79.5f, 59.5f}; }

std::vector<Transform> RingOfViews(const Vec3f& center_W, float radius_m, float height_m, int count) {
  std::vector<Transform> poses;
  for (int i = 0; i < count; ++i) {
    const float a = 2.0f * static_cast<float>(M_PI) * i / count;
    const Vec3f eye = center_W + Vec3f(radius_m * std::cos(a), radius_m * std::sin(a), height_m);
    poses.push_back(LookAt(eye, center_W));
  }
  return poses;
}

std::vector<Transform> SphereOfViews(const Vec3f& center_W, float radius_m, int count) {
  std::vector<Transform> poses;
  const float golden = static_cast<float>(M_PI) * (3.0f - std::sqrt(5.0f));
  for (int i = 0; i < count; ++i) {
    const float z = 1.0f - 2.0f * (i + 0.5f) / count;
    const float r = std::sqrt(1.0f - z * z);
    const Vec3f dir(r * std::cos(golden * i), r * std::sin(golden * i), z);
    poses.push_back(LookAt(center_W + radius_m * dir, center_W));
  }
  return poses;
}

void AddClosedRoom(Scene* scene, float half_size_m) {
  for (int axis = 0; axis < 3; ++axis) {
    for (float side : {-1.0f, 1.0f}) {
      Vec3f center = Vec3f::Zero(), half = Vec3f::Constant(half_size_m + 0.2f);
      center[axis] = side * (half_size_m + 0.1f);
      half[axis] = 0.1f;
      scene->Add(Primitive::Box(center, half));
    }
  }
}

void IntegrateViews(const Scene& scene, const PinholeCamera& camera, const std::vector<Transform>& poses,
                    TsdfIntegrator* integrator, TsdfLayer* layer) {
  const SceneRayCaster caster(scene);
  for (const Transform& T_W_S : poses) {
    const DepthImage depth = RenderDepth(caster, camera, T_W_S);
    Expected<IntegrationReport> report = integrator->IntegrateDepth(depth, camera, T_W_S, layer);
    ASSERT_TRUE(report.has_value()) << report.error().ToString();
  }
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    ADD_FAILURE() << "cannot read " << path;
    return "";
  }
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string TempDir(const std::string& tag) {
  std::random_device rd;
  const std::string dir = (std::filesystem::temp_directory_path() /
                           ("clearance-" + tag + "-" + std::to_string(rd()) + std::to_string(rd())))
                              .string();
  std::filesystem::create_directories(dir);
  return dir;
}

Expected<std::vector<SurfaceSample>> ErrorsNearSurface(const DistanceField& field, const Primitive& object,
                                                       float half_box_m, float min_m, float max_m, int count,
                                                       uint32_t seed, bool skip_unobserved) {
  const Scene alone({object});
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-half_box_m, half_box_m);
  std::vector<SurfaceSample> samples;
  while (static_cast<int>(samples.size()) < count) {
    const Vec3f p(u(rng), u(rng), u(rng));
    const float truth = alone.SignedDistance(p);
    if (truth < min_m || truth > max_m) continue;
    const DistanceSample s = field.Sample(p, Interpolation::kTrilinear);
    if (s.state != Observation::kObserved) {
      if (skip_unobserved) continue;
      return InvalidArgument("a point near the object is unobserved");
    }
    samples.push_back({p, s.distance_m - truth});
  }
  return samples;
}

Status ScanInto(const Scene& scene, const std::vector<Transform>& views, const std::vector<Mapper*>& mappers,
                Mapper* update_each) {
  const SceneRayCaster caster(scene);
  SensorScan scan;
  scan.camera = SmallCamera();
  for (const Transform& T : views) {
    scan.depth = RenderDepth(caster, scan.camera, T);
    scan.T_W_S = T;
    for (Mapper* m : mappers) {
      CLEARANCE_RETURN_IF_ERROR(m->Integrate(scan).status());
    }
    if (update_each != nullptr) CLEARANCE_RETURN_IF_ERROR(update_each->UpdateEsdf().status());
  }
  return Status::Ok();
}

}  // namespace clearance::testing
