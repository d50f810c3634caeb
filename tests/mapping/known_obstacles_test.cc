#include "clearance/mapping/known_obstacles.h"

#include <gtest/gtest.h>

#include <atomic>
#include <limits>
#include <random>

#include "clearance/mapping/compact_esdf_field.h"
#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/esdf_integrator.h"
#include "clearance/mapping/sphere_check.h"
#include "support/test_support.h"

namespace clearance {
namespace {

constexpr float kVoxel = 0.05f;

// A sphere in a closed room (so that every ray returns and the space around it is observed),
// fused from 16 views, its ESDF and a field over it.
struct Perceived {
  Scene scene{{Primitive::Sphere({0, 0, 0}, 0.4f)}};
  TsdfLayer tsdf{kVoxel};
  std::shared_ptr<EsdfLayer> esdf = std::make_shared<EsdfLayer>(kVoxel);
  std::shared_ptr<const EsdfField> field;
  Perceived() {
    testing::AddClosedRoom(&scene, 2.3f);
    TsdfConfig c;
    c.truncation_m = 3 * kVoxel;
    c.dropoff_epsilon_m = kVoxel;
    auto integrator = TsdfIntegrator::Create(TsdfIntegratorType::kProjective, c);
    testing::IntegrateViews(scene, testing::SmallCamera(), testing::SphereOfViews({0, 0, 0}, 1.8f, 16),
                            integrator->get(), &tsdf);
    EXPECT_TRUE((*EsdfUpdater::Create(EsdfUpdaterType::kBatch, EsdfConfig{}))->Rebuild(tsdf, esdf.get()).has_value());
    field = std::make_shared<EsdfField>(esdf, 2.0f);
  }
};

const Perceived& World() {
  static const Perceived* w = new Perceived();
  return *w;
}

TEST(KnownObstacles, AddReplaceAndRemoveById) {
  KnownObstacles obstacles;
  EXPECT_TRUE(obstacles.Set("table", Primitive::Box({1, 0, 0}, {0.5f, 0.5f, 0.5f})).ok());
  EXPECT_TRUE(obstacles.Set("post", Primitive::Cylinder({-1, 0, 0}, 0.1f, 1.0f)).ok());
  EXPECT_NEAR(obstacles.SignedDistance({1, 0, 1}), 0.5f, 1e-5f);
  EXPECT_TRUE(obstacles.Set("table", Primitive::Box({1, 0, 0}, {0.5f, 0.5f, 0.8f})).ok());  // replace
  EXPECT_EQ(obstacles.size(), 2u);
  EXPECT_NEAR(obstacles.SignedDistance({1, 0, 1}), 0.2f, 1e-5f);
  EXPECT_TRUE(obstacles.Remove("table").ok());
  EXPECT_EQ(obstacles.Remove("table").code(), StatusCode::kNotFound);
  EXPECT_EQ(obstacles.Find("table"), nullptr);
  EXPECT_NE(obstacles.Find("post"), nullptr);
  const Status bad = obstacles.Set("ball", Primitive::Sphere({0, 0, 0}, -1.0f));
  EXPECT_EQ(bad.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find("radius_m"), std::string::npos);
  EXPECT_EQ(obstacles.Set("", Primitive::Sphere({0, 0, 0}, 1.0f)).code(), StatusCode::kInvalidArgument);
}

TEST(KnownObstacles, CombineWithThePerceivedFieldByMinimum) {
  const Perceived& w = World();
  auto obstacles = std::make_shared<KnownObstacles>();
  ASSERT_TRUE(
      obstacles->Set("wall", Primitive::Box({0.0f, 0.0f, 1.0f}, {2.0f, 2.0f, 0.05f})).ok());  // z ∈ [0.95, 1.05]
  const CombinedField combined(w.field, obstacles);
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-0.9f, 0.9f);
  int checked = 0;
  for (int i = 0; i < 2000; ++i) {
    const Vec3f p(u(rng), u(rng), u(rng));
    const DistanceSample perceived = w.field->Sample(p, Interpolation::kTrilinear);
    const DistanceSample both = combined.Sample(p, Interpolation::kTrilinear);
    if (perceived.state != Observation::kObserved) continue;
    ++checked;
    Vec3f grad;
    const float known = obstacles->SignedDistance(p, &grad);
    ASSERT_EQ(both.state, Observation::kObserved);
    ASSERT_FLOAT_EQ(both.distance_m, std::min(perceived.distance_m, known));
    if (known < perceived.distance_m) {
      ASSERT_TRUE(both.gradient_W.isApprox(grad, 1e-4f));
      ASSERT_NEAR(grad.z(), -1.0f, 1e-3f);  // below the wall its distance grows downward
    }
  }
  EXPECT_GT(checked, 500);
  // Inside a known obstacle in unobserved space: known to be occupied.
  const DistanceSample inside = combined.Sample({1.95f, 1.95f, 1.0f}, Interpolation::kTrilinear);
  EXPECT_EQ(inside.state, Observation::kObserved);
  EXPECT_LT(inside.distance_m, 0.0f);
  // Unobserved and outside every known obstacle: unknown.
  EXPECT_EQ(combined.Sample({9.0f, 9.0f, 9.0f}, Interpolation::kTrilinear).state, Observation::kUnknown);
}

// Sphere checks agree with the analytic geometry except within one voxel of a surface.
// The gradient-free path collision checks take returns the same distances and states as the full
// one, for the ESDF alone and combined with known obstacles, at both interpolations.
TEST(KnownObstacles, DistancesWithoutGradientsMatchTheFullSamples) {
  const Perceived& w = World();
  auto obstacles = std::make_shared<KnownObstacles>();
  ASSERT_TRUE(obstacles->Set("wall", Primitive::Box({0.0f, 0.0f, 1.0f}, {2.0f, 2.0f, 0.05f})).ok());
  const CombinedField combined(w.field, obstacles);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-2.5f, 2.5f);
  std::vector<Vec3f> points(3000);
  for (Vec3f& p : points) p = Vec3f(u(rng), u(rng), u(rng));  // inside, outside, unknown beyond the room
  for (const DistanceField* field :
       {static_cast<const DistanceField*>(w.field.get()), static_cast<const DistanceField*>(&combined)}) {
    for (Interpolation interpolation : {Interpolation::kNearest, Interpolation::kTrilinear}) {
      std::vector<DistanceSample> full(points.size()), fast(points.size());
      field->SampleBatch(points, interpolation, full);
      field->SampleDistances(points, interpolation, fast);
      int observed = 0;
      for (size_t i = 0; i < points.size(); ++i) {
        ASSERT_EQ(fast[i].state, full[i].state) << points[i].transpose();
        ASSERT_EQ(fast[i].distance_m, full[i].distance_m) << points[i].transpose();
        observed += full[i].state == Observation::kObserved;
      }
      EXPECT_GT(observed, 500);
    }
  }
}

// "Above the threshold?" from bounds (the compact copy's regions, the obstacles' bounding balls)
// is decided exactly as from the exact distances, observed or not, for the perceived field with
// obstacles and for obstacles alone (a known map); answers not above are the exact ones.
TEST(KnownObstacles, DistancesAboveDecideAsExactDistancesDo) {
  const Perceived& w = World();
  auto obstacles = std::make_shared<KnownObstacles>();
  ASSERT_TRUE(obstacles
                  ->Set("shelf", Primitive::Box({0.0f, 0.0f, 1.0f}, {1.0f, 0.3f, 0.05f},
                                                Eigen::Quaternionf(Eigen::AngleAxisf(0.4f, Vec3f::UnitZ()))))
                  .ok());
  ASSERT_TRUE(obstacles->Set("post", Primitive::Cylinder({0.8f, -0.8f, 0.0f}, 0.1f, 0.8f)).ok());
  ASSERT_TRUE(obstacles->Set("ball", Primitive::Sphere({-0.9f, 0.7f, -0.5f}, 0.3f)).ok());
  ASSERT_TRUE(obstacles->Set("floor", Primitive::Plane(Vec3f::UnitZ(), -1.5f)).ok());
  const CombinedField perceived(std::make_shared<CompactEsdfField>(*w.esdf, 2.0f), obstacles);
  const CombinedField known(std::make_shared<EsdfField>(std::make_shared<const EsdfLayer>(kVoxel), 2.0f), obstacles);
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> u(-2.5f, 2.5f), offset(-0.3f, 0.3f), unit(0.0f, 1.0f);
  std::vector<Vec3f> points(20000);
  for (Vec3f& p : points) p = Vec3f(u(rng), u(rng), u(rng));
  // The second half in groups of eight within 5 cm of each other, as a robot's spheres are (the
  // batched query culls obstacles per group).
  std::uniform_real_distribution<float> near(-0.05f, 0.05f);
  for (size_t i = points.size() / 2; i < points.size(); ++i) {
    if (i % 8 != 0) points[i] = points[i - i % 8] + Vec3f(near(rng), near(rng), near(rng));
  }
  // The union's distance skips obstacles whose ball is no nearer than the best so far: it is
  // still the minimum over all of them, gradient included.
  for (const Vec3f& p : points) {
    float least = std::numeric_limits<float>::infinity();
    Vec3f least_gradient = Vec3f::Zero();
    for (const auto& [id, primitive] : obstacles->entries()) {
      Vec3f g;
      const float d = primitive.SignedDistance(p, &g);
      if (d < least) least = d, least_gradient = g;
    }
    Vec3f gradient;
    ASSERT_EQ(obstacles->SignedDistance(p, &gradient), least) << p.transpose();
    ASSERT_EQ(gradient, least_gradient) << p.transpose();
  }
  for (const CombinedField* field : {&perceived, &known}) {
    std::vector<DistanceSample> exact(points.size()), above(points.size());
    field->SampleDistances(points, Interpolation::kTrilinear, exact);
    std::vector<float> thresholds(points.size());
    for (size_t i = 0; i < points.size(); ++i) {
      const float d = std::isfinite(exact[i].distance_m) ? exact[i].distance_m : 0.5f;
      const float r = unit(rng);
      thresholds[i] = r < 0.1f ? d : r < 0.6f ? d + offset(rng) : d - unit(rng);
    }
    field->SampleDistancesAbove(points, thresholds, Interpolation::kTrilinear, above);
    size_t bounded = 0;
    for (size_t i = 0; i < points.size(); ++i) {
      const bool want = exact[i].distance_m > thresholds[i];
      ASSERT_EQ(above[i].distance_m > thresholds[i], want) << points[i].transpose() << " threshold " << thresholds[i];
      ASSERT_EQ(above[i].state, exact[i].state) << points[i].transpose();
      if (!want) {
        ASSERT_EQ(above[i].distance_m, exact[i].distance_m) << points[i].transpose();
      } else {
        ASSERT_LE(above[i].distance_m, exact[i].distance_m);
        bounded += above[i].distance_m < exact[i].distance_m;
      }
    }
    // The obstacles evaluated are evaluated exactly; answers above a threshold that are bounds come
    // from the obstacles a group left out (over 150 of the 20,000 points when this was written).
    EXPECT_GT(bounded, 100u) << "too few answers came from the culled obstacles' bounds";
  }
  // A group shorter than the lanes (13 points: one of 8, one of 5), every answer wanted exactly:
  // each is the one-point distance, to the bit.
  const std::vector<float> unbounded(13, std::numeric_limits<float>::infinity());
  std::vector<float> lanes(13);
  obstacles->SignedDistancesAbove(Span<const Vec3f>(points.data() + points.size() / 2, 13), unbounded, lanes);
  for (size_t k = 0; k < 13; ++k) ASSERT_EQ(lanes[k], obstacles->SignedDistance(points[points.size() / 2 + k])) << k;
}

TEST(SphereCheck, AgreesWithAnalyticGeometryAwayFromSurfaces) {
  const Perceived& w = World();
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> u(-0.9f, 0.9f), r(0.02f, 0.3f);
  int compared = 0;
  for (int i = 0; i < 5000; ++i) {
    const Sphere sphere(u(rng), u(rng), u(rng), r(rng));
    const SphereCheck c = CheckSphere(*w.field, sphere, 0.0f, UnknownPolicy::kOccupied);
    const float truth = w.scene.SignedDistance(sphere.head<3>()) - sphere.w();
    if (c.state != Observation::kObserved) {
      EXPECT_FALSE(c.free);
      EXPECT_TRUE(CheckSphere(*w.field, sphere, 0.0f, UnknownPolicy::kFree).free);
      continue;
    }
    if (std::abs(truth) < kVoxel) continue;  // within a voxel of the surface either answer is fair
    ++compared;
    ASSERT_EQ(c.free, truth > 0) << "sphere " << sphere.transpose() << " truth " << truth << " ours " << c.clearance_m;
  }
  EXPECT_GT(compared, 3000);
  // Batch form equals the single form; a margin turns a barely free sphere into a blocked one.
  std::vector<Sphere> spheres = {Sphere(0, 0, 0.8f, 0.1f), Sphere(0, 0, 0, 0.1f), Sphere(0, 0, 0.8f, 0.25f)};
  std::vector<SphereCheck> out(3);
  CheckSpheres(*w.field, spheres, 0.0f, UnknownPolicy::kOccupied, Interpolation::kTrilinear, out);
  EXPECT_TRUE(out[0].free) << out[0].clearance_m << " state " << static_cast<int>(out[0].state);
  EXPECT_FALSE(out[1].free);
  EXPECT_NEAR(out[0].clearance_m, 0.3f, kVoxel);
  EXPECT_FALSE(CheckSphere(*w.field, spheres[0], 0.35f, UnknownPolicy::kOccupied).free);
  EXPECT_EQ(out[2].free, CheckSphere(*w.field, spheres[2], 0.0f, UnknownPolicy::kOccupied).free);
}

TEST(KnownObstacles, CountInUnknownSpaceEvenWhenUnknownIsFree) {
  // An empty map: everything is unknown. A known box still blocks spheres near it under kFree,
  // and under kOccupied nothing unknown is free.
  auto empty = std::make_shared<const EsdfField>(std::make_shared<const EsdfLayer>(kVoxel), 2.0f);
  auto obstacles = std::make_shared<KnownObstacles>();
  ASSERT_TRUE(obstacles->Set("box", Primitive::Box({0, 0, 0}, {0.5f, 0.5f, 0.5f})).ok());
  const CombinedField field(empty, obstacles);
  const Sphere near(0.7f, 0.0f, 0.0f, 0.3f), far(2.0f, 0.0f, 0.0f, 0.3f);
  for (const Interpolation i : {Interpolation::kNearest, Interpolation::kTrilinear}) {
    const SphereCheck n = CheckSphere(field, near, 0.0f, UnknownPolicy::kFree, i);
    EXPECT_FALSE(n.free);
    EXPECT_EQ(n.state, Observation::kUnknown);
    EXPECT_NEAR(n.clearance_m, 0.2f - 0.3f, 1e-5f);
    EXPECT_TRUE(CheckSphere(field, far, 0.0f, UnknownPolicy::kFree, i).free);
    EXPECT_FALSE(CheckSphere(field, far, 0.0f, UnknownPolicy::kOccupied, i).free);
  }
  // Without obstacles an unknown sample bounds nothing: +infinity.
  EXPECT_EQ(empty->Sample({1, 2, 3}, Interpolation::kTrilinear).distance_m, std::numeric_limits<float>::infinity());
  SphereCheck batch[2];
  const Sphere spheres[2] = {near, far};
  CheckSpheres(field, spheres, 0.0f, UnknownPolicy::kFree, Interpolation::kTrilinear, batch);
  EXPECT_FALSE(batch[0].free);
  EXPECT_TRUE(batch[1].free);
}

// The service's batch reads: in chunks over two threads, every item answered once and as the
// plain batch call answers it; past the deadline the rest is left out and the status names it.
TEST(SphereCheck, BatchesInChunksAnswerAsOneBatchAndStopAtTheDeadline) {
  auto empty = std::make_shared<const EsdfField>(std::make_shared<const EsdfLayer>(kVoxel), 2.0f);
  auto obstacles = std::make_shared<KnownObstacles>();
  ASSERT_TRUE(obstacles->Set("box", Primitive::Box({0, 0, 0}, {0.5f, 0.3f, 0.2f})).ok());
  const CombinedField field(empty, obstacles);
  constexpr size_t kN = 70000;  // two parts of more than 16 chunks each
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  std::vector<Vec3f> points(kN);
  std::vector<Sphere> spheres(kN);
  for (size_t i = 0; i < kN; ++i) {
    points[i] = Vec3f(u(rng), u(rng), u(rng));
    spheres[i] = Sphere(points[i].x(), points[i].y(), points[i].z(), 0.1f + 0.05f * u(rng));
  }
  std::vector<DistanceSample> samples(kN);
  field.SampleBatch(points, Interpolation::kTrilinear, samples);
  std::vector<SphereCheck> checks(kN);
  CheckSpheres(field, spheres, 0.05f, UnknownPolicy::kFree, Interpolation::kTrilinear, checks, /*gradients=*/false);

  std::vector<std::atomic<int>> seen(kN);
  std::atomic<size_t> differ{0};
  ASSERT_TRUE(SampleBatchInChunks(field, points, Interpolation::kTrilinear, 2, Deadline::Never(), "q",
                                  [&](size_t first, Span<const DistanceSample> got) {
                                    for (size_t k = 0; k < got.size(); ++k) {
                                      ++seen[first + k];
                                      const DistanceSample& want = samples[first + k];
                                      differ += got[k].distance_m != want.distance_m || got[k].state != want.state ||
                                                got[k].gradient_W != want.gradient_W;
                                    }
                                  })
                  .ok());
  ASSERT_TRUE(CheckSpheresInChunks(field, spheres, 0.05f, UnknownPolicy::kFree, Interpolation::kTrilinear, 2,
                                   Deadline::Never(), "c",
                                   [&](size_t first, Span<const SphereCheck> got) {
                                     for (size_t k = 0; k < got.size(); ++k) {
                                       ++seen[first + k];
                                       const SphereCheck& want = checks[first + k];
                                       differ += got[k].free != want.free || got[k].clearance_m != want.clearance_m ||
                                                 got[k].state != want.state;
                                     }
                                   })
                  .ok());
  EXPECT_EQ(differ.load(), 0u);
  size_t twice = 0;
  for (const auto& s : seen) twice += s.load() == 2;
  EXPECT_EQ(twice, kN);

  std::atomic<size_t> emitted{0};
  const Status late =
      CheckSpheresInChunks(field, spheres, 0.0f, UnknownPolicy::kFree, Interpolation::kTrilinear, 1, Deadline::In(0.0),
                           "CheckSpheres", [&](size_t, Span<const SphereCheck> got) { emitted += got.size(); });
  EXPECT_EQ(late.code(), StatusCode::kDeadlineExceeded) << late.ToString();
  EXPECT_NE(late.message().find("CheckSpheres"), std::string::npos) << late.ToString();
  EXPECT_LT(emitted.load(), kN);
}

}  // namespace
}  // namespace clearance
