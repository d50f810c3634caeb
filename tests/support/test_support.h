#pragma once

#include <string>
#include <vector>

#include "clearance/mapping/distance_field.h"
#include "clearance/mapping/mapper.h"
#include "clearance/mapping/scene.h"
#include "clearance/mapping/sensor.h"
#include "clearance/mapping/tsdf_integrator.h"

namespace clearance::testing {

/// The project's shared data folder ($CLEARANCE_SHARED_DIR, else ../shared beside the checkout),
/// or "" when absent: a user's clone has none, and tests that need it skip.
std::string SharedDir();

/// Skips the current test, saying which shared file is missing, when `path` does not exist.
#define CLEARANCE_REQUIRE_SHARED(rel_path)                                                         \
  do {                                                                                             \
    if (::clearance::testing::SharedDir().empty() ||                                               \
        !::clearance::testing::Exists(::clearance::testing::SharedDir() + "/" + (rel_path))) {     \
      GTEST_SKIP() << "shared data " << (rel_path) << " not found beside the project (../shared);" \
                   << " a user's clone has none, so this test is skipped";                         \
    }                                                                                              \
  } while (0)

bool Exists(const std::string& path);

/// True in a sanitizer build (-DCLEARANCE_SANITIZE=...), where code runs 5–30× slower: the few
/// heaviest tests then run a share of their cases (named where they do), so that the whole suite
/// fits a CI pass; the Release suite runs every case.
#ifndef CLEARANCE_UNDER_SANITIZER
#define CLEARANCE_UNDER_SANITIZER 0
#endif
inline constexpr bool kUnderSanitizer = CLEARANCE_UNDER_SANITIZER != 0;

/// A small camera for tests: 160×120, 60° horizontal field of view.
PinholeCamera SmallCamera();

/// Renders `scene` from each of `views` with SmallCamera and integrates the scan into every
/// mapper; after each view, `update_each` (may be null) updates its ESDF. The first error stops it.
Status ScanInto(const Scene& scene, const std::vector<Transform>& views, const std::vector<Mapper*>& mappers,
                Mapper* update_each = nullptr);

/// Camera poses on a ring of `count` views at `radius_m` around `center_W` at height `height_m`
/// above it, all looking at the centre.
std::vector<Transform> RingOfViews(const Vec3f& center_W, float radius_m, float height_m, int count);

/// `count` camera poses spread evenly over a sphere of `radius_m` around `center_W` (a Fibonacci
/// lattice), all looking at the centre: every surface of a compact object is seen head-on by some.
std::vector<Transform> SphereOfViews(const Vec3f& center_W, float radius_m, int count);

/// Adds six walls (boxes 0.2 m thick) enclosing the cube of half size `half_size_m` around the
/// origin, so that every ray from inside returns and the space inside gets observed.
void AddClosedRoom(Scene* scene, float half_size_m);

/// Fuses depth renders of `scene` from every pose with `integrator` into `layer`.
void IntegrateViews(const Scene& scene, const PinholeCamera& camera, const std::vector<Transform>& poses,
                    TsdfIntegrator* integrator, TsdfLayer* layer);

/// A point near an object's surface and the field's error there (trilinear − exact distance).
struct SurfaceSample {
  Vec3f point_W;
  double error_m;
};

/// Draws points uniformly in the cube [−half_box_m, half_box_m]³ (seeded) until `count` of them
/// lie min_m to max_m outside `object`, with `field`'s error at each. An error when one of them is
/// unobserved, unless `skip_unobserved` (then such points are drawn again).
Expected<std::vector<SurfaceSample>> ErrorsNearSurface(const DistanceField& field, const Primitive& object,
                                                       float half_box_m, float min_m, float max_m, int count,
                                                       uint32_t seed, bool skip_unobserved = false);

/// The whole file at `path`; "" (and a test failure naming the path) when it cannot be read.
std::string ReadFile(const std::string& path);

/// A fresh temporary directory (removed by the OS's tmp cleaning, not by the test).
std::string TempDir(const std::string& tag);

}  // namespace clearance::testing
