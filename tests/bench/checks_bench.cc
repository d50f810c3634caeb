// clearance-bench checks: robot state checks per second (forward kinematics, self-collision and
// every sphere against the map) on the ESDF and on the occupancy baseline, one thread, batch API,
// on a perceived tabletop scene; and how often the two agree on the same states.

#include <algorithm>
#include <bit>
#include <chrono>
#include <fstream>
#include <sstream>
#include <iostream>
#include <limits>
#include <map>
#include <random>

#include "bench_common.h"
#include "clearance/mapping/compact_esdf_field.h"
#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/esdf_integrator.h"
#include "clearance/mapping/occupancy/octree_checkers.h"
#include "clearance/mapping/occupancy/perceive.h"
#include "clearance/mapping/scene.h"
#include "clearance/mapping/tsdf_integrator.h"
#include "clearance/planning/robot_checker.h"
#include "robot_reach.h"

namespace clearance::bench {
namespace {

struct ChecksOptions {
  std::string robot{"../shared/robots/franka_panda/vamp/panda_spherized.urdf"};
  std::string srdf;  // empty: panda.srdf beside the URDF when present
  double voxel_m{0.02};
  int states{200000};
  int baseline_states{20000};
  int repeat{3};
  SiteFlags sites;
  bool json{false};
};

// Where a robot reaches: how far forward (+x) its spheres get over sampled states, and the bottom
// of the spheres no joint moves (its base).
struct Reach {
  float forward_m{0.0f}, base_bottom_z{0.0f}, base_front_m{0.0f};
};
Reach ReachOf(const planning::RobotModel& robot) {
  Reach r;
  bool any_base = false;
  ForSampledStates(robot, 2000, 7, [&](const planning::Kinematics& k, int s) {
    for (size_t i = 0; i < robot.spheres().size(); ++i) {
      const Eigen::Vector4f& sphere = k.sphere(static_cast<int>(i));
      r.forward_m = std::max(r.forward_m, sphere.x() + sphere.w());
      bool moved = false;
      for (int j = 0; j < robot.num_joints(); ++j) moved |= robot.Moves(j, robot.spheres()[i].link);
      if (moved || s > 0) continue;
      r.base_bottom_z = any_base ? std::min(r.base_bottom_z, sphere.z() - sphere.w()) : sphere.z() - sphere.w();
      r.base_front_m = any_base ? std::max(r.base_front_m, sphere.x() + sphere.w()) : sphere.x() + sphere.w();
      any_base = true;
    }
  });
  return r;
}

// A tabletop work cell in front of the robot, sized by its reach (the layout is the Panda's at a
// reach of 0.95 m, scaled) and moved forward past its base when the base is wider, seen by 12
// cameras: the map both checkers read.
float Scale(const Reach& reach) { return reach.forward_m / 0.95f; }
Vec3f Cell(const Reach& reach, const Vec3f& p) {
  const float k = Scale(reach);
  return k * p + Vec3f(std::max(0.0f, reach.base_front_m + 0.05f - 0.3f * k), 0.0f, 0.0f);
}
Scene Workcell(const Reach& reach) {
  const float k = Scale(reach);
  const float floor = std::min(0.0f, reach.base_bottom_z) - 0.06f;  // 6 cm under the base
  Scene s;
  s.Add(Primitive::Box(Cell(reach, {0.6f, 0.0f, 0.2f}), k * Vec3f(0.3f, 0.5f, 0.02f)));     // table top
  s.Add(Primitive::Box(Cell(reach, {0.6f, 0.3f, 0.35f}), k * Vec3f(0.08f, 0.08f, 0.13f)));  // a box on it
  s.Add(Primitive::Cylinder(Cell(reach, {0.5f, -0.25f, 0.35f}), k * 0.05f, k * 0.13f));     // a bottle
  s.Add(Primitive::Box(k * Vec3f(-0.2f, 0.6f, 0.5f), k * Vec3f(0.4f, 0.02f, 0.5f)));        // a side wall
  s.Add(Primitive::Plane(Vec3f::UnitZ(), floor));                                           // the floor
  return s;
}

// The fastest of `repeat` runs of f, seconds.
template <typename F>
double FastestSeconds(int repeat, F f) {
  double best = std::numeric_limits<double>::infinity();
  for (int r = 0; r < repeat; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

}  // namespace

int RunChecks(const ChecksOptions& flags) {
  auto fail = [](const Status& s) { return Fail("checks", s); };
  const std::string& urdf = flags.robot;
  const int repeat = flags.repeat;
  auto robot = planning::RobotModel::FromUrdfFile(urdf);
  if (!robot) return fail(robot.error());
  std::string srdf = !flags.srdf.empty() ? flags.srdf : urdf.substr(0, urdf.find_last_of('/') + 1) + "panda.srdf";
  std::shared_ptr<const planning::SelfCollision> self;
  if (std::ifstream(srdf).good()) {
    auto parsed_srdf = planning::SrdfModel::Parse(**robot, ReadFile(srdf));
    if (!parsed_srdf) return fail(parsed_srdf.error());
    self = planning::SelfCollision::FromSrdf(**robot, *parsed_srdf);
  } else {
    srdf = "";
    self = planning::SelfCollision::FromSampling(**robot, 5000, 1);
  }

  // The perceived map: 12 depth images of the work cell fused into both maps.
  const float voxel = static_cast<float>(flags.voxel_m);
  const Reach reach = ReachOf(**robot);
  const Scene scene = Workcell(reach);
  std::vector<Transform> views;
  for (int i = 0; i < 12; ++i) {
    const float a = 2.0f * static_cast<float>(M_PI) * static_cast<float>(i) / 12.0f;
    views.push_back(
        LookAt(Cell(reach, {0.3f + 1.6f * std::cos(a), 1.6f * std::sin(a), 1.2f}), Cell(reach, {0.3f, 0.0f, 0.3f})));
  }
  occupancy::PerceiveConfig perceive;
  perceive.voxel_size_m = voxel;
  perceive.max_range_m = 5.0f;
  perceive.clear_no_return_m = 0.0f;  // the floor returns every ray that matters
  ApplySiteFlags(flags.sites, &perceive.edge_sites, &perceive.frontier_sites, &perceive.return_sites);
  Expected<occupancy::PerceivedMap> seen = occupancy::PerceiveScene(SceneRayCaster(scene), views, perceive);
  if (!seen) return fail(seen.error());
  const std::shared_ptr<const EsdfLayer>& layer = seen->esdf;
  std::unique_ptr<occupancy::OccupancyMap> octomap = std::move(seen->occupancy);
  planning::CheckerConfig config;  // unknown space counts as occupied
  // The planning service's query copy of the ESDF (same answers as EsdfField, compact bricks).
  const auto compact_t0 = std::chrono::steady_clock::now();
  auto field = std::make_shared<CompactEsdfField>(*layer, 2.0f);
  const double compact_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - compact_t0).count();
  auto environment = std::make_shared<DistanceFieldSphereChecker>(field);
  auto esdf = planning::RobotChecker::Create(*robot, self, environment, config);
  auto occupancy = planning::RobotChecker::Create(
      *robot, self, std::make_shared<occupancy::FclOctreeSphereChecker>(octomap->shared_tree()), config);
  if (!esdf) return fail(esdf.error());
  if (!occupancy) return fail(occupancy.error());

  const int n = (*robot)->num_joints();
  const size_t count = static_cast<size_t>(flags.states);
  const size_t baseline = std::min(count, static_cast<size_t>(flags.baseline_states));
  std::mt19937_64 rng(42);
  std::vector<double> q(count * n);
  for (size_t s = 0; s < count; ++s) {
    for (int j = 0; j < n; ++j) {
      const planning::Joint& joint = (*robot)->joints()[j];
      q[s * n + j] = std::uniform_real_distribution<double>(joint.lower, joint.upper)(rng);
    }
  }
  std::vector<planning::StateReport> e(count), o(baseline);
  auto es = (*esdf)->NewScratch();
  auto os = (*occupancy)->NewScratch();
  const double esdf_s = FastestSeconds(repeat, [&] { (*esdf)->CheckStates(q.data(), count, es.get(), e.data()); });
  // Where a full report's time goes: forward kinematics alone (one state per call, as IsValid and
  // motions run it, and eight per call, as CheckStates runs it), the environment's least clearance
  // of the same states' spheres (computed beforehand), kinematics plus the self-collision test.
  planning::Kinematics kinematics(*robot);
  const size_t num_spheres = (*robot)->spheres().size();
  std::vector<Sphere> all_spheres(count * num_spheres);
  for (size_t s = 0; s < count; ++s) {
    kinematics.Update(&q[s * n]);
    std::copy(kinematics.spheres().begin(), kinematics.spheres().end(), all_spheres.begin() + s * num_spheres);
  }
  float sink = 0.0f;
  const double fk_s = FastestSeconds(repeat, [&] {
    for (size_t s = 0; s < count; ++s) {
      kinematics.Update(&q[s * n]);
      sink += kinematics.sphere(0).x();
    }
  });
  // The batch call's kinematics: eight states per pass.
  planning::KinematicsBatch batch(*robot);
  const double fk_batch_s = FastestSeconds(repeat, [&] {
    constexpr size_t kLanes = planning::KinematicsBatch::kLanes;
    for (size_t s = 0; s < count; s += kLanes) {
      batch.Update(&q[s * n], static_cast<int>(std::min(kLanes, count - s)));
      sink += batch.spheres(0)[0].x();
    }
  });
  const double least_s = FastestSeconds(repeat, [&] {
    for (size_t s = 0; s < count; ++s) {
      sink += environment
                  ->LeastClearance(Span<const Sphere>(&all_spheres[s * num_spheres], num_spheres), config.margin_m,
                                   config.unknown)
                  .least_m;
    }
  });
  size_t self_hits_alone = 0;
  const double fk_self_s = FastestSeconds(repeat, [&] {
    self_hits_alone = 0;
    for (size_t s = 0; s < count; ++s) {
      kinematics.Update(&q[s * n]);
      self_hits_alone += self->InCollision(kinematics);
    }
  });
  size_t self_hits_batch = 0;
  const double fk_self_batch_s = FastestSeconds(repeat, [&] {
    self_hits_batch = 0;
    constexpr size_t kLanes = planning::KinematicsBatch::kLanes;
    for (size_t s = 0; s < count; s += kLanes) {
      const int lanes = static_cast<int>(std::min(kLanes, count - s));
      batch.Update(&q[s * n], lanes);
      self_hits_batch += static_cast<size_t>(std::popcount(self->CollidingLanes(batch, lanes)));
    }
  });
  // Validity only (what planners ask): stops at the first sphere in collision.
  size_t valid_count = 0;
  const double valid_s = FastestSeconds(repeat, [&] {
    valid_count = 0;
    for (size_t s = 0; s < count; ++s) valid_count += (*esdf)->IsValid(&q[s * n], es.get());
  });
  auto os_valid = (*occupancy)->NewScratch();
  size_t occ_valid_count = 0;
  const double occ_valid_s = FastestSeconds(repeat, [&] {
    occ_valid_count = 0;
    for (size_t s = 0; s < baseline; ++s) occ_valid_count += (*occupancy)->IsValid(&q[s * n], os_valid.get());
  });
  const double occ_s =
      FastestSeconds(repeat, [&] { (*occupancy)->CheckStates(q.data(), baseline, os.get(), o.data()); });
  // Motions as a planner's edges ask for them: from each valid state, a step of up to 0.2 rad per
  // joint; certified (bisection on clearances) and discrete (every motion_resolution).
  std::vector<double> motion_a, motion_b;
  std::uniform_real_distribution<double> step(-0.2, 0.2);
  for (size_t s = 0; s < count && motion_a.size() < 20000u * n; ++s) {
    if (!e[s].valid()) continue;
    for (int j = 0; j < n; ++j) {
      const planning::Joint& joint = (*robot)->joints()[j];
      motion_a.push_back(q[s * n + j]);
      motion_b.push_back(std::clamp(q[s * n + j] + step(rng), joint.lower, joint.upper));
    }
  }
  const size_t motions = motion_a.size() / n;
  size_t certified = 0, certified_states = 0, discrete_free = 0;
  const double certified_s = FastestSeconds(repeat, [&] {
    certified = certified_states = 0;
    for (size_t m = 0; m < motions; ++m) {
      const planning::MotionReport r = (*esdf)->CheckMotionCertified(&motion_a[m * n], &motion_b[m * n], es.get());
      certified += r.valid;
      certified_states += r.states_checked;
    }
  });
  // Certified motions that the discrete check (every motion_resolution) refuses: under "unknown is
  // occupied", a certified motion can cross an unobserved pocket no checked state lands in,
  // unless the field's distances count unobserved space (frontier sites).
  size_t certified_refused = 0;
  for (size_t m = 0; m < motions; ++m) {
    if (!(*esdf)->CheckMotionCertified(&motion_a[m * n], &motion_b[m * n], es.get()).valid) continue;
    certified_refused += !(*esdf)->CheckMotionDiscrete(&motion_a[m * n], &motion_b[m * n], es.get()).valid;
  }
  const double discrete_s = FastestSeconds(repeat, [&] {
    discrete_free = 0;
    for (size_t m = 0; m < motions; ++m) {
      discrete_free += (*esdf)->CheckMotionDiscrete(&motion_a[m * n], &motion_b[m * n], es.get()).valid;
    }
  });
  size_t agree = 0, esdf_valid = 0, occ_valid = 0, self_hits = 0, env_hits = 0;
  std::map<std::string, size_t> colliding_links;  // states refused by the environment: the worst sphere's link
  for (size_t s = 0; s < count; ++s) {
    self_hits += e[s].verdict == planning::Verdict::kSelfCollision;
    env_hits += e[s].verdict == planning::Verdict::kEnvironment;
    if (e[s].verdict == planning::Verdict::kEnvironment && e[s].worst_sphere >= 0) {
      ++colliding_links[(*robot)->links()[(*robot)->spheres()[e[s].worst_sphere].link].name];
    }
  }
  std::string most_colliding;
  size_t most = 0;
  for (const auto& [link, hits] : colliding_links) {
    if (hits > most) most = hits, most_colliding = link;
  }
  for (size_t s = 0; s < baseline; ++s) {
    agree += e[s].valid() == o[s].valid();
    esdf_valid += e[s].valid();
    occ_valid += o[s].valid();
  }
  JsonObject json;
  json.Add("benchmark", "checks");
  json.Add("robot", (*robot)->name());
  json.Add("spheres", (*robot)->spheres().size());
  json.Add("joints", (*robot)->num_joints());
  json.Add("reach_forward_m", reach.forward_m);
  json.Add("self_collision_pairs", self->sphere_pairs().size());
  json.Add("srdf", srdf);
  json.Add("voxel_size_m", static_cast<double>(voxel));
  json.Add("states", count);
  json.Add("repeat", repeat);
  json.Add("esdf_blocks", layer->num_blocks());
  json.Add("compact_copy_ms", compact_ms);
  json.Add("compact_copy_mib", static_cast<double>(field->bytes()) / (1 << 20));
  json.Add("esdf_state_checks_per_s", static_cast<double>(count) / esdf_s);
  json.Add("occupancy_state_checks_per_s", static_cast<double>(baseline) / occ_s);
  json.Add("esdf_over_occupancy", (static_cast<double>(count) / esdf_s) / (static_cast<double>(baseline) / occ_s));
  json.Add("esdf_state_report_ns", esdf_s / static_cast<double>(count) * 1e9);
  json.Add("kinematics_ns", fk_s / static_cast<double>(count) * 1e9);
  json.Add("kinematics_batch_ns", fk_batch_s / static_cast<double>(count) * 1e9);
  json.Add("least_clearance_ns", least_s / static_cast<double>(count) * 1e9);
  json.Add("self_collision_ns", (fk_self_s - fk_s) / static_cast<double>(count) * 1e9);
  json.Add("self_collision_batch_ns", (fk_self_batch_s - fk_batch_s) / static_cast<double>(count) * 1e9);
  json.Add("esdf_validity_checks_per_s", static_cast<double>(count) / valid_s);
  json.Add("occupancy_validity_checks_per_s", static_cast<double>(baseline) / occ_valid_s);
  json.Add("validity_esdf_over_occupancy",
           (static_cast<double>(count) / valid_s) / (static_cast<double>(baseline) / occ_valid_s));
  json.Add(
      "validity_matches_report", valid_count == [&] {
        size_t v = 0;
        for (const auto& r : e) v += r.valid();
        return v;
      }());
  json.Add("motions", motions);
  json.Add("esdf_certified_motions_per_s", static_cast<double>(motions) / certified_s);
  json.Add("esdf_certified_states_per_motion", static_cast<double>(certified_states) / static_cast<double>(motions));
  json.Add("esdf_certified_fraction", static_cast<double>(certified) / static_cast<double>(motions));
  json.Add("esdf_certified_discrete_refused", certified_refused);
  json.Add("edge_sites", perceive.edge_sites);
  json.Add("frontier_sites", perceive.frontier_sites);
  json.Add("return_sites", perceive.return_sites);
  json.Add("esdf_discrete_motions_per_s", static_cast<double>(motions) / discrete_s);
  json.Add("esdf_discrete_free_fraction", static_cast<double>(discrete_free) / static_cast<double>(motions));
  json.Add("agreement", static_cast<double>(agree) / static_cast<double>(baseline));
  json.Add("esdf_valid_fraction", static_cast<double>(esdf_valid) / static_cast<double>(baseline));
  json.Add("occupancy_valid_fraction", static_cast<double>(occ_valid) / static_cast<double>(baseline));
  json.Add("esdf_self_collision_fraction", static_cast<double>(self_hits) / static_cast<double>(count));
  json.Add("esdf_environment_collision_fraction", static_cast<double>(env_hits) / static_cast<double>(count));
  if (most > 0) {
    json.Add("esdf_environment_worst_link", most_colliding);
    json.Add("esdf_environment_worst_link_fraction", static_cast<double>(most) / static_cast<double>(env_hits));
  }
  json.Add("self_collision_matches_report", self_hits_alone == self_hits && self_hits_batch == self_hits);
  std::cout << (flags.json ? json.ToJson() : json.ToTable()) << std::endl;
  volatile float keep = sink;  // the timed loops' results stay live
  (void)keep;
  return 0;
}

Run AddChecks(CLI::App* app) {
  auto o = std::make_shared<ChecksOptions>();
  CLI::App* c = app->add_subcommand("checks", "Robot state checks per second on the ESDF and on FCL's octree.");
  c->footer(
      "The work cell (a table with a box and a bottle, a wall, the floor) is placed in front of the robot and sized "
      "by how far it reaches.");
  c->add_option("--robot", o->robot, "robot with collision spheres (URDF)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  c->add_option("--srdf", o->srdf, "disabled self-collision pairs (default: panda.srdf beside the URDF when present)")
      ->check(CLI::ExistingFile);
  c->add_option("--voxel-size", o->voxel_m, "map resolution, metres")->check(Positive())->capture_default_str();
  c->add_option("--states", o->states, "seeded random states within the joint limits")
      ->check(Count())
      ->capture_default_str();
  c->add_option("--baseline-states", o->baseline_states, "of those, how many the occupancy checker runs")
      ->check(Count())
      ->capture_default_str();
  c->add_option("--repeat", o->repeat,
                "time each loop N times and report the fastest (a shared VM's interruptions only ever slow a run down)")
      ->check(Count())
      ->capture_default_str();
  AddSiteFlags(c, &o->sites, "the perceived map: ");
  AddJsonFlag(c, &o->json);
  return [o] { return RunChecks(*o); };
}

}  // namespace clearance::bench
