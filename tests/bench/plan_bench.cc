// clearance-bench plan: MotionBenchMaker problems for the Panda, planned through the RobotChecker
// on a known or a perceived map with the ESDF or the occupancy checker, and every returned path
// verified against the exact primitives (dense interpolation, exact sphere–primitive distances).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <random>
#include <sstream>

#include "bench_common.h"
#include "clearance/mapping/compact_esdf_field.h"
#include "clearance/mapping/esdf_field.h"
#include "clearance/mapping/known_obstacles.h"
#include "clearance/mapping/occupancy/octree_checkers.h"
#include "clearance/mapping/occupancy/perceive.h"
#include "clearance/planning/pipeline.h"
#include "clearance/planning/robot_loader.h"
#include "motion_bench_maker.h"
#include "robot_reach.h"

namespace clearance::bench {
namespace {

struct PlanOptions {
  std::string problems{"../shared/robots/franka_panda/vamp/problems.tar.bz2"};
  std::string robot;  // empty: panda_spherized.urdf beside the archive
  std::string srdf;   // empty: panda.srdf beside the archive, when there
  std::string map{"known"};
  std::vector<std::string> checkers{"esdf"};
  std::string planner{"RRTConnect"};
  double time_limit_s{1.0};
  std::string unknown;  // empty: occupied on perceived maps, free on known ones
  double voxel_m{0.02};
  double margin_m{NAN};  // NaN: half a voxel on perceived maps, 0 on known ones
  bool no_escape_endpoints{false};
  double escape_depth_m{0.02};
  uint64_t seed{0};
  double range{0.0};
  int per_family{0};
  std::vector<std::string> families, names;
  double floor_z{NAN};  // NaN: below the robot's reach and the obstacles
  std::string wrist_link;
  bool map_errors{false};
  bool json{false}, log{false};
  // Experiments: not the daemon's or the planning service's defaults.
  double truncation_voxels{3.0}, dropoff_voxels{1.0};
  SiteFlags sites;
  double preferred_margin_m{0.0}, preferred_fraction{0.5};
  bool octomap_exact{false};
};

double MsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

struct Tally {
  int problems{0}, solved{0}, gt_free{0};
  std::vector<double> plan_ms, length;
  std::vector<double> solved_ms, ompl_ms, simplify_ms, chomp_ms;  // solved problems only
  std::vector<double> chomp_evaluations;  // solved problems whose chomp ran: its objective evaluations
  int chomp_used{0};                      // solved problems whose path is chomp's (it passed the re-check)
  double checks{0}, check_ms{0};
  std::map<std::string, int> codes;
  // Why endpoints were refused: some sphere centre unobserved (unknown counts as occupied), else
  // the smallest clearance within the margin, penetrating, or self-collision; and the endpoint's
  // true clearance.
  int endpoint_unobserved{0}, endpoint_within_margin{0}, endpoint_penetrating{0}, endpoint_self{0};
  std::vector<double> endpoint_true_clearance_mm;
  std::vector<double> gt_penetration_mm;  // returned paths that touch the primitives: how deep, at worst
  int detoured{0};                        // solved problems with a segment the final check refused, detoured
  int escaped{0}, escaped_gt_free{0};     // solved problems whose path leaves or reaches an endpoint by an escape
  int escape_touches{0};                  // of those, paths whose escape segments themselves touch the primitives
  int true_endpoint_touches{0};           // solved problems whose start or goal itself touches the primitives
  int at_preferred{0};                    // solved problems whose path clears the preferred margin
  double range{0.0};                      // the OMPL planner's range, as it ran (0: none)
  // Problems whose start and goal are both free of the primitives (exact check): the ones a
  // collision-free path can exist for.
  int free_endpoints{0}, free_endpoints_solved{0}, free_endpoints_gt_free{0};
  // Problems whose start and goal are both valid by the exact check (free of the primitives and
  // of self-collision): VAMP's count of valid problems.
  int valid{0}, valid_solved{0}, valid_gt_free{0};
};

void AddTally(JsonObject* json, const std::string& prefix, const Tally& t) {
  json->Add(prefix + "problems", t.problems);
  json->Add(prefix + "success_rate", t.problems ? double(t.solved) / t.problems : 0.0);
  if (t.solved > 0) {
    json->Add(prefix + "gt_collision_free_rate", double(t.gt_free) / t.solved);
  } else {
    json->AddNull(prefix + "gt_collision_free_rate");  // no path to verify
  }
  if (!t.gt_penetration_mm.empty()) {
    json->Add(prefix + "gt_penetration_mm_median", Median(t.gt_penetration_mm));
    json->Add(prefix + "gt_penetration_mm_max", Percentile(t.gt_penetration_mm, 100));
  }
  json->Add(prefix + "plan_ms_median", Median(t.plan_ms));
  json->Add(prefix + "plan_ms_p95", Percentile(t.plan_ms, 95));
  json->Add(prefix + "path_length_rad", Median(t.length));
  if (t.endpoint_unobserved + t.endpoint_within_margin + t.endpoint_penetrating + t.endpoint_self > 0) {
    json->Add(prefix + "refused_endpoint_unobserved", t.endpoint_unobserved);
    json->Add(prefix + "refused_endpoint_within_margin", t.endpoint_within_margin);
    json->Add(prefix + "refused_endpoint_penetrating", t.endpoint_penetrating);
    json->Add(prefix + "refused_endpoint_self_collision", t.endpoint_self);
    json->Add(prefix + "refused_endpoint_true_clearance_mm_median", Median(t.endpoint_true_clearance_mm));
  }
  if (t.detoured > 0) json->Add(prefix + "solved_with_detour", t.detoured);
  if (t.escaped > 0) {
    json->Add(prefix + "solved_with_escape", t.escaped);
    json->Add(prefix + "solved_with_escape_gt_collision_free_rate", double(t.escaped_gt_free) / t.escaped);
    json->Add(prefix + "escape_segments_touching", t.escape_touches);
  }
  if (t.true_endpoint_touches > 0)
    json->Add(prefix + "solved_with_endpoint_touching_primitives", t.true_endpoint_touches);
  if (t.at_preferred > 0) json->Add(prefix + "solved_at_preferred_margin", t.at_preferred);
  if (t.free_endpoints < t.problems) {
    // Some start or goal itself touches the primitives (a spherized robot's pose in a scene made
    // for its meshes): no path to it can be free. The rates over the others.
    json->Add(prefix + "problems_with_free_endpoints", t.free_endpoints);
    json->Add(prefix + "success_rate_free_endpoints",
              t.free_endpoints ? double(t.free_endpoints_solved) / t.free_endpoints : 0.0);
    if (t.free_endpoints_solved > 0) {
      json->Add(prefix + "gt_collision_free_rate_free_endpoints",
                double(t.free_endpoints_gt_free) / t.free_endpoints_solved);
    }
  }
  json->Add(prefix + "problems_valid", t.valid);
  json->Add(prefix + "success_rate_valid", t.valid ? double(t.valid_solved) / t.valid : 0.0);
  if (t.valid_solved > 0) {
    json->Add(prefix + "gt_collision_free_rate_valid", double(t.valid_gt_free) / t.valid_solved);
  } else {
    json->AddNull(prefix + "gt_collision_free_rate_valid");
  }
  if (!t.solved_ms.empty()) {
    json->Add(prefix + "solved_plan_ms_median", Median(t.solved_ms));
    json->Add(prefix + "solved_ompl_ms_median", Median(t.ompl_ms));
    json->Add(prefix + "solved_simplify_ms_median", Median(t.simplify_ms));
    json->Add(prefix + "solved_chomp_ms_median", Median(t.chomp_ms));
    if (!t.chomp_evaluations.empty()) {
      json->Add(prefix + "solved_chomp_evaluations_median", Median(t.chomp_evaluations));
      json->Add(prefix + "solved_chomp_used_rate", double(t.chomp_used) / t.solved);
    }
  }
  json->Add(prefix + "state_checks_per_s", t.check_ms > 0 ? t.checks / (t.check_ms / 1000.0) : 0.0);
}

// Which of a primitive's bounds a point lies beyond, in the primitive's frame: a box's faces
// (0–3 axes), a cylinder's caps (|z| past half its height) and side (past its radius).
struct PastBounds {
  Vec3f local;
  int box_axes{0};
  bool cap{false}, side{false};
};
PastBounds Past(const Primitive& prim, const Vec3f& p_W) {
  PastBounds b;
  b.local = prim.T_W_P.inverse() * p_W;
  if (prim.type == PrimitiveType::kBox) {
    for (int a = 0; a < 3; ++a) b.box_axes += std::abs(b.local[a]) > prim.half_extents_m[a];
  } else if (prim.type == PrimitiveType::kCylinder) {
    b.cap = std::abs(b.local.z()) > prim.half_height_m;
    b.side = b.local.head<2>().norm() > prim.radius_m;
  }
  return b;
}

// Where a point outside a primitive lies: past one face of a box, an edge or a corner; beside a
// cylinder's side, over a cap or past its rim; or by a sphere.
std::string Region(const Primitive& prim, const Vec3f& p_W) {
  const PastBounds b = Past(prim, p_W);
  switch (prim.type) {
    case PrimitiveType::kBox:
      return b.box_axes <= 1 ? "box_face" : b.box_axes == 2 ? "box_edge" : "box_corner";
    case PrimitiveType::kCylinder:
      return b.cap && b.side ? "cylinder_rim" : b.cap ? "cylinder_cap" : "cylinder_side";
    case PrimitiveType::kSphere:
      return "sphere";
    case PrimitiveType::kPlane:
      return "plane";
  }
  return "other";
}

// The worst point's story: the voxels between it and the nearest true surface point (TSDF value
// and weight, ESDF distance and site), for --log.
std::string DescribeWorst(const Vec3f& p_W, const Primitive& prim, const TsdfLayer& tsdf, const EsdfLayer& esdf) {
  Vec3f grad;
  const float d = prim.SignedDistance(p_W, &grad);
  const Vec3f q = p_W - d * grad;
  const Vec3f local = prim.T_W_P.inverse() * p_W;
  std::ostringstream o;
  o << "  point " << p_W.transpose() << " true " << 1000 * d << " mm, surface at " << q.transpose() << " local "
    << local.transpose() << " half " << prim.half_extents_m.transpose() << " r " << prim.radius_m << " hh "
    << prim.half_height_m << '\n';
  const float vs = tsdf.voxel_size_m();
  for (int k = -1; k <= 4; ++k) {
    const Vec3f x = q + grad * (0.5f * vs * k);
    const GlobalVoxelIndex g = GlobalVoxelFromPoint(x, tsdf.inv_voxel_size());
    const TsdfVoxel* t = tsdf.GetVoxel(g);
    const EsdfVoxel* e = esdf.GetVoxel(g);
    o << "    +" << 0.5f * k << " vox: voxel " << g.x << ',' << g.y << ',' << g.z << " true "
      << 1000 * prim.SignedDistance(VoxelCenter(g, vs)) << " tsdf " << (t ? 1000 * t->distance_m : NAN) << " w "
      << (t ? t->weight : -1.0f);
    if (e) {
      o << " esdf " << 1000 * e->distance_m << (e->observed() ? "" : " unobs") << (e->is_site() ? " SITE" : "");
      if (e->has_site() && !e->is_site()) {
        const GlobalVoxelIndex sg{g.x + e->site_offset[0], g.y + e->site_offset[1], g.z + e->site_offset[2]};
        const Vec3f sc = VoxelCenter(sg, vs);
        o << " site@" << sc.transpose() << " (true " << 1000 * prim.SignedDistance(sc) << ")";
      }
    }
    o << '\n';
  }
  return o.str();
}

// The perceived map's distance errors near the primitives: for each primitive, up to 400 random
// observed points whose true distance to it is 1–4 cm and which are nearer to it than to any other,
// by region (map − true, mm). With `seen`, the worst point over 1.2 cm (about the margin) is described on stderr.
void AddMapErrors(const MbmProblem& p, const DistanceField& field, uint64_t seed,
                  std::map<std::string, std::vector<double>>* over_mm, const occupancy::PerceivedMap* seen = nullptr) {
  float worst = 0.0f;
  Vec3f worst_p = Vec3f::Zero();
  const Primitive* worst_prim = nullptr;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (const auto& [id, prim] : p.obstacles) {
    const float reach = 0.04f;
    const Vec3f half = prim.type == PrimitiveType::kBox        ? prim.half_extents_m
                       : prim.type == PrimitiveType::kCylinder ? Vec3f(prim.radius_m, prim.radius_m, prim.half_height_m)
                                                               : Vec3f::Constant(prim.radius_m);
    const Vec3f box = half + Vec3f::Constant(reach);
    int kept = 0;
    for (int tries = 0; tries < 20000 && kept < 400; ++tries) {
      const Vec3f p_W = prim.T_W_P * Vec3f(u(rng) * box.x(), u(rng) * box.y(), u(rng) * box.z());
      const float d = prim.SignedDistance(p_W);
      if (d < 0.01f || d > reach) continue;
      bool nearest = true;
      for (const auto& other : p.obstacles) nearest &= &other.second == &prim || other.second.SignedDistance(p_W) > d;
      if (!nearest) continue;
      const DistanceSample s = field.Sample(p_W, Interpolation::kTrilinear);
      if (s.state != Observation::kObserved) continue;
      ++kept;
      (*over_mm)[Region(prim, p_W)].push_back(1000.0 * (s.distance_m - d));
      if (s.distance_m - d > worst) worst = s.distance_m - d, worst_p = p_W, worst_prim = &prim;
    }
  }
  if (seen != nullptr && worst_prim != nullptr && worst > 0.012f) {
    std::cerr << p.family << ' ' << p.name << " worst over " << 1000 * worst << " mm (" << Region(*worst_prim, worst_p)
              << ")\n"
              << DescribeWorst(worst_p, *worst_prim, *seen->tsdf, *seen->esdf);
  }
}

// "sphere i (link, r R mm) at x,y,z": how the log names a robot sphere.
std::string DescribeSphere(const planning::RobotModel& robot, int index, const Sphere& sphere) {
  std::ostringstream o;
  o << "sphere " << index << " (" << robot.links()[robot.spheres()[index].link].name << ", r " << 1000.0 * sphere.w()
    << " mm) at " << sphere.x() << ',' << sphere.y() << ',' << sphere.z();
  return o.str();
}

// How much of a sphere's ball `field` has not observed, on a 9³ lattice over its bounding cube
// (the distances bound observed surfaces only).
std::string BallUnobserved(const DistanceField& field, const Sphere& sphere) {
  int inside = 0, unobserved = 0;
  for (int k = -4; k <= 4; ++k) {
    for (int j = -4; j <= 4; ++j) {
      for (int i = -4; i <= 4; ++i) {
        const Vec3f d(i / 4.0f, j / 4.0f, k / 4.0f);
        if (d.squaredNorm() > 1.0f) continue;
        ++inside;
        unobserved +=
            field.Sample(sphere.head<3>() + d * sphere.w(), Interpolation::kTrilinear).state != Observation::kObserved;
      }
    }
  }
  return std::to_string(unobserved) + " of " + std::to_string(inside) + " points of its ball unobserved";
}

// The world box a primitive occupies (planes: none, they are unbounded).
Eigen::AlignedBox3f PrimitiveBox(const Primitive& prim) {
  Vec3f half = Vec3f::Zero();  // every type sets it or returns; the compiler cannot see that
  switch (prim.type) {
    case PrimitiveType::kBox:
      half = prim.half_extents_m;
      break;
    case PrimitiveType::kCylinder:
      half = Vec3f(prim.radius_m, prim.radius_m, prim.half_height_m);
      break;
    case PrimitiveType::kSphere:
      return {prim.T_W_P.translation() - Vec3f::Constant(prim.radius_m),
              prim.T_W_P.translation() + Vec3f::Constant(prim.radius_m)};
    case PrimitiveType::kPlane:
      return {};
  }
  const Vec3f reach = prim.T_W_P.linear().cwiseAbs() * half;
  return {prim.T_W_P.translation() - reach, prim.T_W_P.translation() + reach};
}

// The world box the robot's spheres sweep over `samples` uniformly sampled states (its reach).
Eigen::AlignedBox3f ReachBox(const planning::RobotModel& robot, int samples, uint64_t seed) {
  Eigen::AlignedBox3f box;
  ForSampledStates(robot, samples, seed, [&](const planning::Kinematics& k, int) { box.extend(SphereBox(k)); });
  return box;
}

// Where the cameras of a perceived map stand, from the robot and the scene (for any robot):
// - a ring of 8 cameras at three heights around the focus box (the obstacles the robot can reach,
//   and the robot at its start and goal), far enough to see all of it;
// - 8 cameras on a mast over the robot's base looking out and down (they see the free space around
//   the robot inside cages and boxes, which cameras outside cannot);
// - a floor slab under everything the robot reaches and every obstacle.
struct CameraRig {
  std::vector<Transform> views;
  float floor_top_z{0.0f};
  Eigen::AlignedBox3f focus, reach;
};
CameraRig RigFor(const Eigen::AlignedBox3f& reach, const std::vector<Eigen::AlignedBox3f>& obstacles,
                 const std::vector<Eigen::AlignedBox3f>& robot_at_ends) {
  CameraRig rig;
  rig.reach = reach;
  Eigen::AlignedBox3f within = reach;
  within.min() -= Vec3f::Constant(0.1f);
  within.max() += Vec3f::Constant(0.1f);
  float lowest = reach.min().z();
  for (const Eigen::AlignedBox3f& o : obstacles) {
    if (o.isEmpty()) continue;
    lowest = std::min(lowest, o.min().z());
    const Eigen::AlignedBox3f near = o.intersection(within);
    if (!near.isEmpty()) rig.focus.extend(near);
  }
  for (const Eigen::AlignedBox3f& r : robot_at_ends) rig.focus.extend(r);
  const Vec3f c = rig.focus.center(), size = rig.focus.sizes();
  const float ring = std::max(1.8f, 0.5f * size.head<2>().norm() + 1.0f);
  // Level with its middle, level with its top, and half its height above, looking down into it.
  rig.views = occupancy::ViewsAround(c, ring, {c.z(), rig.focus.max().z(), rig.focus.max().z() + 0.5f * size.z()}, 8);
  // The mast: above the middle of the robot's reach, looking out at its rim.
  const Vec3f base = reach.center();
  const float out = 0.5f * reach.sizes().head<2>().maxCoeff() + 0.6f;
  for (int i = 0; i < 8; ++i) {
    const float a = 2.0f * static_cast<float>(M_PI) * static_cast<float>(i) / 8.0f;
    rig.views.push_back(LookAt({base.x(), base.y(), base.z() + 0.5f},
                               {base.x() + out * std::cos(a), base.y() + out * std::sin(a), base.z() - 0.1f}));
  }
  rig.floor_top_z = lowest - 0.02f;
  return rig;
}

// One checker's environment for one problem.
struct Environment {
  std::shared_ptr<const SphereChecker> checker;
  std::shared_ptr<const DistanceField> field;  // ESDF only (chomp)
};

}  // namespace

int RunPlan(const PlanOptions& o) {
  auto fail = [](const Status& s) { return Fail("plan", s); };
  const std::string& archive = o.problems;
  const std::string dir = archive.substr(0, archive.find_last_of('/') + 1);
  const std::string& map = o.map;
  const std::vector<std::string>& checkers = o.checkers;
  const std::string& planner = o.planner;
  Expected<planning::PlannerPipeline> pipeline = planning::ParsePlannerId(planner);
  if (!pipeline) return fail(pipeline.error());
  for (const std::string& c : checkers) {
    if (pipeline->chomp && c == "occupancy") {
      return fail(InvalidArgument("--planner " + planner + " needs distance gradients: not with --checker occupancy"));
    }
  }
  const std::string unknown_name = !o.unknown.empty() ? o.unknown : map == "perceived" ? "occupied" : "free";
  const double time_limit = o.time_limit_s, voxel = o.voxel_m;
  // Perceived distances are off by up to about half a voxel near surfaces: that much margin keeps
  // returned paths clear of the true primitives.
  const double margin = !std::isnan(o.margin_m) ? o.margin_m : map == "perceived" ? 0.5 * voxel : 0.0;
  const double escape_depth = o.escape_depth_m, truncation = o.truncation_voxels, dropoff = o.dropoff_voxels;
  const double preferred_margin = o.preferred_margin_m, preferred_fraction = o.preferred_fraction;
  const bool escape_endpoints = !o.no_escape_endpoints;
  // The robot as the daemon loads it (planning::LoadRobot): the SRDF's pairs and groups, its warnings.
  planning::RobotSpec spec;
  const std::string urdf_path = !o.robot.empty() ? o.robot : dir + "panda_spherized.urdf";
  spec.urdf_xml = ReadFile(urdf_path);
  if (spec.urdf_xml.empty()) return fail(NotFound("cannot read URDF file " + urdf_path));
  const std::string srdf_path = !o.srdf.empty() ? o.srdf : dir + "panda.srdf";
  spec.srdf_xml = ReadFile(srdf_path);
  if (spec.srdf_xml.empty() && !o.srdf.empty()) return fail(NotFound("cannot read SRDF file " + srdf_path));
  Expected<planning::LoadedRobot> loaded = planning::LoadRobot(spec);
  if (!loaded) return fail(loaded.error());
  for (const std::string& w : loaded->warnings) std::cerr << "clearance-bench plan: warning: " << w << '\n';
  auto problems = ReadMotionBenchMaker(archive, *loaded->model);
  if (!problems) return fail(problems.error());

  planning::CheckerConfig config;
  config.unknown = unknown_name == "free" ? UnknownPolicy::kFree : UnknownPolicy::kOccupied;
  config.margin_m = static_cast<float>(margin);
  planning::CheckerConfig truth_config;
  truth_config.unknown = UnknownPolicy::kFree;  // the truth knows every obstacle: the rest is free
  occupancy::PerceiveConfig perceive;
  perceive.voxel_size_m = static_cast<float>(voxel);
  perceive.truncation_voxels = static_cast<float>(truncation);
  ApplySiteFlags(o.sites, &perceive.edge_sites, &perceive.frontier_sites, &perceive.return_sites);
  perceive.dropoff_voxels = static_cast<float>(dropoff);
  perceive.occupancy = std::find(checkers.begin(), checkers.end(), "occupancy") != checkers.end();
  perceive.esdf = std::find(checkers.begin(), checkers.end(), "esdf") != checkers.end();
  perceive.occupancy_discretize = !o.octomap_exact;
  // 160 × 120 pixels over 60°: 1.2 cm per pixel at 1.8 m, finer than the voxels, and OctoMap's
  // ray insertion (its cost grows with pixels × range) stays within seconds per problem.
  perceive.camera = PinholeCamera{160, 120, 138.5f, 138.5f, 80.0f, 60.0f};

  // Eye-in-hand views: a camera on each of the group's tips at the start and the goal (a robot
  // looks where it reaches: the insides of boxes and shelves are seen by no camera around the
  // cell), 15 cm back from the tip, looking along the way its end effector extends.
  const std::string& wrist_name = o.wrist_link;
  if (!wrist_name.empty() && wrist_name != "none" && loaded->model->FindLink(wrist_name) < 0) {
    return fail(InvalidArgument("--wrist-link: the robot has no link " + wrist_name));
  }
  auto wrist_views = [&](const planning::RobotModel& robot, const std::vector<int>& tips, const MbmProblem& p,
                         const std::vector<double>& start, const std::vector<double>& goal) {
    std::vector<Transform> out;
    if (wrist_name == "none") return out;
    std::vector<int> links = tips;
    if (!wrist_name.empty()) links = {robot.FindLink(wrist_name)};
    planning::Kinematics k(std::make_shared<planning::RobotModel>(robot));
    for (const std::vector<double>* q : {&start, &goal}) {
      k.Update(q->data());
      for (int tip : links) {
        // The camera sits on the end effector's body: the tip link, or (a flange without spheres)
        // its first child link that has spheres, rigidly attached.
        int body = tip;
        auto has_spheres = [&](int l) {
          for (const planning::LinkSphere& sphere : robot.spheres()) {
            if (sphere.link == l) return true;
          }
          return false;
        };
        if (!has_spheres(tip)) {
          for (size_t l = 0; l < robot.links().size(); ++l) {
            if (robot.links()[l].parent == tip && robot.links()[l].joint < 0 && has_spheres(static_cast<int>(l))) {
              body = static_cast<int>(l);
              break;
            }
          }
        }
        // The way the end effector extends: the centroid of the spheres of the tip link and of
        // the links below it, taken along the body frame's axis nearest to it.
        Vec3f centroid = Vec3f::Zero();
        int n = 0;
        for (size_t i = 0; i < robot.spheres().size(); ++i) {
          int l = robot.spheres()[i].link;
          while (l >= 0 && l != tip) l = robot.links()[l].parent;
          if (l == tip) centroid += k.sphere(static_cast<int>(i)).head<3>(), ++n;
        }
        const Eigen::Isometry3f T = k.link_pose(body).cast<float>();
        Vec3f along = n > 0 ? Vec3f(centroid / n - T.translation()) : Vec3f::Zero();
        if (along.norm() < 0.02f) {  // no end effector to speak of: on along the arm
          const int parent = robot.links()[tip].parent;
          along =
              parent >= 0 ? Vec3f(T.translation() - k.link_pose(parent).translation().cast<float>()) : Vec3f::UnitZ();
        }
        int axis = 0;
        for (int a = 1; a < 3; ++a) {
          if (std::abs(T.linear().col(a).dot(along)) > std::abs(T.linear().col(axis).dot(along))) axis = a;
        }
        along = T.linear().col(axis) * (T.linear().col(axis).dot(along) >= 0.0f ? 1.0f : -1.0f);
        const Vec3f up = std::abs(along.z()) > 0.9f ? Vec3f(T.linear().col((axis + 1) % 3)) : Vec3f::UnitZ();
        out.push_back(LookAt(T.translation() - 0.15f * along, T.translation() + 0.25f * along, up));
      }
    }
    (void)p;
    return out;
  };

  std::map<std::string, std::map<std::string, Tally>> families;  // checker → family → tally
  std::map<std::string, Tally> all;
  const bool map_errors = o.map_errors;
  if (map_errors && map != "perceived") return fail(InvalidArgument("--map-errors needs --map perceived"));
  std::map<std::string, std::vector<double>> over_mm;  // --map-errors: region (and family_region) → map − true, mm
  std::vector<double> perceive_ms, occupancy_ms;
  int views_moved = 0;
  size_t views_used = 0, wrist_used = 0;  // perceived maps: the last problem's cameras
  // How far from every obstacle a camera stands: beyond the fusion's shortest return (0.1 m).
  constexpr float kCameraClearance = 0.15f;
  std::map<std::string, int> taken;
  for (const MbmProblem& p : *problems) {
    if (!o.families.empty()) {
      bool wanted = false;
      for (const std::string& f : o.families) wanted |= !f.empty() && p.family.find(f) != std::string::npos;
      if (!wanted) continue;
    }
    if (!o.names.empty() && std::find(o.names.begin(), o.names.end(), p.name) == o.names.end()) continue;
    if (o.per_family > 0 && taken[p.family]++ >= o.per_family) continue;
    // The robot as the request's group plans it: the group's joints, the others where they start.
    Expected<planning::LoadedRobot> group = planning::ForGroup(*loaded, p.group, p.start);
    if (!group) return fail(Status(group.error().code(), p.family + "/" + p.name + ": " + group.error().message()));
    const std::shared_ptr<const planning::RobotModel>& robot = group->model;
    const std::shared_ptr<const planning::SelfCollision>& self = group->self;
    std::vector<double> start, goal;
    for (const planning::Joint& j : robot->joints()) {
      start.push_back(p.start[loaded->model->FindJoint(j.name)]);
      goal.push_back(p.goal[loaded->model->FindJoint(j.name)]);
    }
    // The exact primitives: the truth every returned path is verified against.
    auto obstacles = std::make_shared<KnownObstacles>();
    for (const auto& [id, primitive] : p.obstacles) {
      if (Status s = obstacles->Set(id, primitive); !s.ok()) return fail(s);
    }
    auto exact = std::make_shared<CombinedField>(
        std::make_shared<EsdfField>(std::make_shared<const EsdfLayer>(0.02f), 2.0f), obstacles);
    auto truth =
        planning::RobotChecker::Create(robot, self, std::make_shared<DistanceFieldSphereChecker>(exact), truth_config);
    if (!truth) return fail(truth.error());
    // The problem's own endpoints against the primitives (a sphere model can touch where the
    // problem's meshes did not): a path that reaches such a goal cannot be collision-free.
    auto truth_scratch = (*truth)->NewScratch();
    const planning::StateReport true_start_report = (*truth)->CheckState(start.data(), truth_scratch.get());
    const planning::StateReport true_goal_report = (*truth)->CheckState(goal.data(), truth_scratch.get());
    const float true_start = true_start_report.min_clearance_m, true_goal = true_goal_report.min_clearance_m;
    // Valid: free of the primitives and of self-collision (the robot's spheres and SRDF).
    const bool valid_ends = true_start_report.valid() && true_goal_report.valid();

    std::map<std::string, Environment> environments;
    std::unique_ptr<occupancy::OccupancyMap> keep_octomap;
    if (map == "known") {
      environments["esdf"] = {std::make_shared<DistanceFieldSphereChecker>(exact), exact};
      if (perceive.occupancy) {
        occupancy::OccupancyConfig oc;
        oc.resolution_m = perceive.voxel_size_m;
        auto octomap = occupancy::OccupancyMap::Create(oc);
        if (!octomap) return fail(octomap.error());
        for (const auto& [id, primitive] : p.obstacles) {
          if (auto marked = (*octomap)->InsertSolid(primitive); !marked) return fail(marked.error());
        }
        keep_octomap = std::move(*octomap);
        environments["occupancy"] = {std::make_shared<occupancy::FclOctreeSphereChecker>(keep_octomap->shared_tree()),
                                     nullptr};
      }
    } else {
      Scene scene;
      for (const auto& [id, primitive] : p.obstacles) scene.Add(primitive);
      // The cameras also see a floor slab below the robot's base (a real cell has one): rays
      // through the workspace that hit nothing would leave it unobserved. Paths are still verified
      // against the problem's primitives only.
      std::vector<Eigen::AlignedBox3f> boxes, ends;
      for (const auto& [id, primitive] : p.obstacles) boxes.push_back(PrimitiveBox(primitive));
      {
        planning::Kinematics k(robot);
        for (const std::vector<double>* q : {&start, &goal}) {
          k.Update(q->data());
          ends.push_back(SphereBox(k));
        }
      }
      const CameraRig rig = RigFor(ReachBox(*robot, 1000, 1), boxes, ends);
      const float floor_top = !std::isnan(o.floor_z) ? static_cast<float>(o.floor_z) : rig.floor_top_z;
      const Vec3f floor_centre = rig.focus.center();
      const float floor_half = std::max(1.5f, 0.5f * rig.focus.sizes().head<2>().maxCoeff() + 1.0f);
      scene.Add(
          Primitive::Box({floor_centre.x(), floor_centre.y(), floor_top - 0.05f}, {floor_half, floor_half, 0.05f}));
      std::vector<Transform> problem_views = rig.views;
      const planning::PlanningGroup* planned = group->srdf.Default();
      const std::vector<Transform> wrists =
          wrist_views(*robot, planned ? planned->tip_links : std::vector<int>{}, p, start, goal);
      for (const Transform& v : wrists) problem_views.push_back(v);
      views_used = rig.views.size();
      wrist_used = wrists.size();
      if (o.log) {
        std::cerr << p.family << ' ' << p.name << " rig: focus " << rig.focus.min().transpose() << " .. "
                  << rig.focus.max().transpose() << " reach " << rig.reach.min().transpose() << " .. "
                  << rig.reach.max().transpose() << " floor " << floor_top << ", " << wrists.size() << " wrist views\n";
      }
      // A camera stands in free space: one the scene puts inside an obstacle (a ring camera inside
      // a tall shelf's board) would see no returns, and clearing along them would carve the
      // obstacle. Such a camera steps back along its optical axis until it is clear. (One merely
      // close to an obstacle is fine: returns nearer than the fusion's shortest are skipped.)
      for (Transform& v : problem_views) {
        if (scene.SignedDistance(v.translation()) > 0.0f) continue;
        const Vec3f back = -v.linear().col(2);
        int steps = 0;
        while (scene.SignedDistance(v.translation()) < kCameraClearance && steps < 60) {
          v.translation() += 0.025f * back;
          ++steps;
        }
        views_moved += steps > 0;
      }
      Expected<occupancy::PerceivedMap> seen = occupancy::PerceiveScene(SceneRayCaster(scene), problem_views, perceive);
      if (!seen) return fail(seen.error());
      perceive_ms.push_back(seen->integrate_ms);
      occupancy_ms.push_back(seen->occupancy_ms);
      if (seen->esdf != nullptr) {
        auto field =
            std::make_shared<CompactEsdfField>(*seen->esdf, perceive.max_distance_m);  // as the service reads it
        environments["esdf"] = {std::make_shared<DistanceFieldSphereChecker>(field), field};
      }
      if (seen->occupancy != nullptr) {
        keep_octomap = std::move(seen->occupancy);
        environments["occupancy"] = {std::make_shared<occupancy::FclOctreeSphereChecker>(keep_octomap->shared_tree()),
                                     nullptr};
      }
      if (map_errors) {
        if (seen->esdf == nullptr) return fail(InvalidArgument("--map-errors needs --checker esdf"));
        std::map<std::string, std::vector<double>> here;
        AddMapErrors(p, *environments.at("esdf").field, std::hash<std::string>{}(p.family + p.name), &here,
                     o.log ? &*seen : nullptr);
        for (auto& [region, values] : here) {
          for (const std::string& key : {std::string("all"), region, p.family + "_" + region}) {
            over_mm[key].insert(over_mm[key].end(), values.begin(), values.end());
          }
          if (o.log) {
            std::cerr << p.family << ' ' << p.name << ' ' << region << " n " << values.size() << " max over "
                      << Percentile(values, 100) << " mm\n";
          }
        }
        continue;
      }
    }

    for (const std::string& name : checkers) {
      const Environment& env = environments.at(name);
      auto checker = planning::RobotChecker::Create(robot, self, env.checker, config);
      if (!checker) return fail(checker.error());
      planning::PlanRequest request;
      request.start = start;
      request.goal = goal;
      request.time_limit_s = time_limit;
      request.certified_motions = (*checker)->can_certify();
      request.escape_endpoints = escape_endpoints;
      request.range = o.range;
      request.seed = o.seed;
      request.preferred_margin_m = preferred_margin;
      request.preferred_fraction = preferred_fraction;
      request.escape.max_depth_m = static_cast<float>(escape_depth);
      const auto t0 = std::chrono::steady_clock::now();
      const planning::PipelineResult result =
          planning::PlanPipeline(*checker, env.field, *pipeline, request, planning::OptimizerConfig{});
      const double ms = MsSince(t0);
      const planning::PlanResult& r = result.plan;
      const float gt_clearance = r.ok() ? planning::MinClearanceAlongPath(**truth, r.waypoints, 0.002) : 0.0f;
      const bool gt_free = r.ok() && gt_clearance > 0.0f;
      // Where a touching path with escapes touches: in an escape, or in the searched part.
      bool escape_touches = false;
      if (r.ok() && !gt_free && r.start_escape + r.goal_escape > 0) {
        const auto& w = r.waypoints;
        const std::vector<std::vector<double>> leave(w.begin(), w.begin() + r.start_escape + 1),
            reach(w.end() - r.goal_escape - 1, w.end());
        for (const auto* part : {&leave, &reach}) {
          escape_touches |= part->size() > 1 && planning::MinClearanceAlongPath(**truth, *part, 0.0005) <= 0.0f;
        }
      }
      // A refused endpoint: what the map says about it, and what the primitives say.
      std::string refused_sphere;
      int refusal = -1;  // 0 unobserved, 1 within the margin, 2 penetrating
      double true_clearance_mm = 0.0;
      if ((r.code == planning::PlanCode::kStartStateInCollision || r.code == planning::PlanCode::kGoalInCollision) &&
          env.checker->capabilities().clearance) {  // an octree reports occupied leaves, no clearances
        const std::vector<double>& q = r.code == planning::PlanCode::kGoalInCollision ? goal : start;
        auto scratch = (*checker)->NewScratch();
        scratch->kinematics.Update(q.data());
        const auto& spheres = scratch->kinematics.spheres();
        env.checker->CheckClearances(spheres, config.margin_m, config.unknown, scratch->checks);
        float least = std::numeric_limits<float>::infinity();
        bool unobserved = false;
        size_t least_sphere = 0;
        for (size_t i = 0; i < scratch->checks.size(); ++i) {
          const SphereCheck& c = scratch->checks[i];
          const bool counts = c.state == Observation::kObserved || config.unknown == UnknownPolicy::kFree;
          unobserved |= !counts;
          if (counts && c.clearance_m < least) least = c.clearance_m, least_sphere = i;
        }
        refusal = unobserved ? 0 : least > config.margin_m ? 3 : least >= 0.0f ? 1 : 2;
        true_clearance_mm = 1000.0 * (&q == &goal ? true_goal : true_start);
        if (o.log && refusal > 0 && env.field != nullptr) {
          // Which sphere the map refuses, and how much of its ball it has not observed.
          const Sphere& sphere = spheres[least_sphere];
          std::ostringstream o;
          o << " refused: " << DescribeSphere(*robot, least_sphere, sphere) << " map " << 1000.0 * least << " mm, "
            << BallUnobserved(*env.field, sphere);
          const DistanceSample at = env.field->Sample(sphere.head<3>(), Interpolation::kTrilinear);
          const Vec3f site = sphere.head<3>() - at.distance_m * at.gradient_W;
          o << ", the map's nearest obstacle near " << site.x() << ',' << site.y() << ',' << site.z();
          refused_sphere = o.str();
        }
      }
      // A touching path's deepest state: which sphere, where, and what the map made of it there.
      std::string worst;
      if (o.log && r.ok() && !gt_free && env.checker->capabilities().clearance) {
        std::vector<double> deepest;
        const planning::StateReport least = planning::LeastClearanceAlongPath(**truth, r.waypoints, 0.0005, &deepest);
        if (least.worst_sphere >= 0) {
          auto ts = (*truth)->NewScratch();
          ts->kinematics.Update(deepest.data());
          const Sphere& sphere = ts->kinematics.spheres()[least.worst_sphere];
          SphereCheck c[1];
          env.checker->CheckClearances(Span<const Sphere>(&sphere, 1), config.margin_m, config.unknown, c);
          std::ostringstream o;
          o << " worst: " << DescribeSphere(*robot, least.worst_sphere, sphere) << " true "
            << 1000.0 * least.min_clearance_m << " mm, map " << 1000.0 * c[0].clearance_m << " mm"
            << (c[0].state == Observation::kObserved ? "" : " (unobserved)");
          // The nearest primitive, and whether the centre lies past one face, an edge or a corner of it.
          const Vec3f centre = sphere.head<3>();
          const std::pair<std::string, Primitive>* nearest = nullptr;
          for (const auto& entry : p.obstacles) {
            if (nearest == nullptr || entry.second.SignedDistance(centre) < nearest->second.SignedDistance(centre)) {
              nearest = &entry;
            }
          }
          if (nearest != nullptr) {
            const Primitive& prim = nearest->second;
            const PastBounds b = Past(prim, centre);
            const Vec3f& local = b.local;
            const int past = b.box_axes;
            o << "; nearest " << nearest->first << " at " << 1000.0 * prim.SignedDistance(centre) << " mm";
            if (prim.type == PrimitiveType::kBox) {
              o << " (box " << 2000.0 * prim.half_extents_m.x() << 'x' << 2000.0 * prim.half_extents_m.y() << 'x'
                << 2000.0 * prim.half_extents_m.z() << " mm, centre past "
                << (past == 1   ? "a face"
                    : past == 2 ? "an edge"
                    : past == 3 ? "a corner"
                                : "no face")
                << ", local " << local.x() << ',' << local.y() << ',' << local.z() << ", z axis "
                << prim.T_W_P.linear()(2, 2) << ')';
            } else if (prim.type == PrimitiveType::kCylinder) {
              const bool past_cap = b.cap, past_side = b.side;
              o << " (cylinder r " << 1000.0 * prim.radius_m << " mm, h " << 2000.0 * prim.half_height_m
                << " mm, centre past "
                << (past_cap && past_side ? "the rim"
                    : past_cap            ? "a cap"
                                          : "the side")
                << ", local " << local.x() << ',' << local.y() << ',' << local.z() << ", z axis "
                << prim.T_W_P.linear()(2, 2) << ')';
            }
          }
          if (env.field != nullptr) o << ", " << BallUnobserved(*env.field, sphere);
          worst = o.str();
        }
      }
      if (o.log) {
        std::cerr << p.family << ' ' << p.name << ' ' << name << ' ' << planning::PlanCodeName(r.code) << ' ' << ms
                  << " ms gt " << (r.ok() ? std::to_string(1000.0 * gt_clearance) + " mm" : std::string("-"))
                  << " true ends " << 1000.0 * true_start << '/' << 1000.0 * true_goal << " mm escapes "
                  << r.start_escape << '/' << r.goal_escape << (escape_touches ? " (an escape touches)" : "")
                  << (r.detoured_segments > 0 ? " detoured " + std::to_string(r.detoured_segments) : std::string())
                  << (r.ok() && r.margin_m > config.margin_m ? " at the preferred margin" : "") << worst
                  << refused_sphere << (r.message.empty() ? "" : ": ") << r.message << '\n';
      }
      for (Tally* t : {&families[name][p.family], &all[name]}) {
        if (refusal >= 0) {
          (refusal == 0   ? t->endpoint_unobserved
           : refusal == 1 ? t->endpoint_within_margin
           : refusal == 2 ? t->endpoint_penetrating
                          : t->endpoint_self) += 1;
          t->endpoint_true_clearance_mm.push_back(true_clearance_mm);
        }
        ++t->problems;
        const bool free_ends = std::min(true_start, true_goal) > 0.0f;
        t->free_endpoints += free_ends;
        if (free_ends && r.ok()) {
          ++t->free_endpoints_solved;
          t->free_endpoints_gt_free += gt_free;
        }
        t->valid += valid_ends;
        if (valid_ends && r.ok()) {
          ++t->valid_solved;
          t->valid_gt_free += gt_free;
        }
        ++t->codes[planning::PlanCodeName(r.code)];
        t->plan_ms.push_back(ms);
        t->checks += static_cast<double>(r.state_checks);
        t->check_ms += ms;
        if (r.range > 0.0) t->range = r.range;
        if (!r.ok()) continue;
        ++t->solved;
        t->gt_free += gt_free;
        t->true_endpoint_touches += std::min(true_start, true_goal) <= 0.0f;
        t->at_preferred += r.margin_m > config.margin_m;
        t->detoured += r.detoured_segments > 0;
        if (r.start_escape + r.goal_escape > 0) {
          ++t->escaped;
          t->escaped_gt_free += gt_free;
          t->escape_touches += escape_touches;
        }
        if (!gt_free) t->gt_penetration_mm.push_back(-1000.0 * gt_clearance);
        t->length.push_back(r.path_length);
        t->solved_ms.push_back(ms);
        t->ompl_ms.push_back(r.planning_ms);
        t->simplify_ms.push_back(r.simplify_ms);
        t->chomp_ms.push_back(result.optimize_ran ? result.optimize.optimize_ms : 0.0);
        if (result.optimize_ran) t->chomp_evaluations.push_back(result.optimize.iterations);
        t->chomp_used += result.optimize_used;
      }
    }
  }
  // How the perceived maps were made (both reports).
  auto add_perception = [&](JsonObject* json) {
    json->Add("voxel_size_m", voxel);
    json->Add("truncation_voxels", truncation);
    json->Add("edge_sites", perceive.edge_sites);
    json->Add("frontier_sites", perceive.frontier_sites);
    json->Add("return_sites", perceive.return_sites);
  };
  if (map_errors) {
    JsonObject json;
    json.Add("benchmark", "plan_map_errors");
    json.Add("problems_file", archive);
    add_perception(&json);
    json.Add("map_build_ms_median", Median(perceive_ms));
    json.Add("views_stepped_back", views_moved);
    json.Add("points", "observed, 1-4 cm outside the nearest primitive; over = map distance - true distance");
    if (over_mm.count("all")) {  // the esdf bench's keys, over every point
      json.Add("sdf_overstatement_p999_cm", 0.1 * Percentile(over_mm["all"], 99.9));
      json.Add("sdf_overstatement_max_cm", 0.1 * Percentile(over_mm["all"], 100));
    }
    for (auto& [key, values] : over_mm) {
      json.Add(key + "_n", values.size());
      json.Add(key + "_over_mm_median", Median(values));
      json.Add(key + "_over_mm_p99", Percentile(values, 99));
      json.Add(key + "_over_mm_p999", Percentile(values, 99.9));
      json.Add(key + "_over_mm_max", Percentile(values, 100));
      json.Add(key + "_under_mm_max", -Percentile(values, 0));
      json.Add(key + "_over_margin_rate",
               double(std::count_if(values.begin(), values.end(), [&](double v) { return v > 1000.0 * margin; })) /
                   values.size());
    }
    std::cout << (o.json ? json.ToJson() : json.ToTable()) << std::endl;
    return 0;
  }
  for (const std::string& name : checkers) {
    JsonObject json;
    json.Add("benchmark", "plan");
    json.Add("problems_file", archive);
    json.Add("map", map);
    json.Add("checker", name);
    json.Add("planner", planner);
    json.Add("time_limit_s", time_limit);
    json.Add("unknown", unknown_name);
    json.Add("margin_m", margin);
    json.Add("motions", name == "esdf" ? "certified" : "discrete");
    json.Add("escape_endpoints", escape_endpoints);
    if (all[name].range > 0.0) json.Add("range", all[name].range);
    if (preferred_margin > 0.0) {
      json.Add("preferred_margin_m", preferred_margin);
      json.Add("preferred_fraction", preferred_fraction);
    }
    if (escape_endpoints) json.Add("escape_depth_m", escape_depth);
    if (map == "perceived") {
      add_perception(&json);
      json.Add("dropoff_voxels", dropoff);
      json.Add("views", views_used);
      json.Add("wrist_views", wrist_used);
      json.Add("views_stepped_back", views_moved);
      if (perceive.esdf) json.Add("map_build_ms_median", Median(perceive_ms));
      if (name == "occupancy") {
        json.Add("octomap_insert_ms_median", Median(occupancy_ms));
        json.Add("octomap_insertion", perceive.occupancy_discretize ? "discretized" : "exact");
      }
    }
    AddTally(&json, "", all[name]);
    for (const auto& [code, count] : all[name].codes) json.Add("code_" + code, count);
    for (const auto& [family, t] : families[name]) AddTally(&json, family + "_", t);
    std::cout << (o.json ? json.ToJson() : json.ToTable()) << std::endl;
  }
  return 0;
}

Run AddPlan(CLI::App* app) {
  auto o = std::make_shared<PlanOptions>();
  CLI::App* c =
      app->add_subcommand("plan", "MotionBenchMaker problems planned and verified against the exact primitives.");
  c->add_option("--problems", o->problems, "the problem archive (TAR)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  c->add_option("--robot", o->robot,
                "robot with collision spheres (URDF; default panda_spherized.urdf beside the archive)")
      ->check(CLI::ExistingFile);
  c->add_option("--srdf", o->srdf,
                "disabled self-collision pairs and planning groups (default panda.srdf beside the archive); each "
                "problem plans its request's group, the other joints held where they start")
      ->check(CLI::ExistingFile);
  c->add_option("--map", o->map,
                "known: the primitives as known obstacles (ESDF) / voxelised (OctoMap); perceived: 160x120 depth "
                "images of the primitives (and a floor) fused at --voxel-size from cameras placed from the robot's "
                "reach and the scene: 24 around, 8 on a mast over the robot looking out, and one on each of the "
                "group's tips at the start and the goal (the OctoMap gets the same images)")
      ->check(CLI::IsMember({"known", "perceived"}))
      ->capture_default_str();
  c->add_option("--checker", o->checkers, "esdf, occupancy or esdf,occupancy (the same map for both)")
      ->delimiter(',')
      ->check(CLI::IsMember({"esdf", "occupancy"}))
      ->capture_default_str();
  c->add_option("--planner", o->planner, "RRTConnect, RRTstar, PRM, LazyPRM, BITstar, KPIECE1, chomp, <planner>+chomp")
      ->capture_default_str();
  c->add_option("--time-limit", o->time_limit_s, "whole budget per problem, seconds")
      ->check(Positive())
      ->capture_default_str();
  c->add_option("--unknown", o->unknown, "unknown space (default: occupied on perceived maps, free on known ones)")
      ->check(CLI::IsMember({"occupied", "free"}));
  c->add_option("--voxel-size", o->voxel_m, "perceived map resolution, metres")
      ->check(Positive())
      ->capture_default_str();
  c->add_option("--margin", o->margin_m,
                "clearance every sphere must exceed, metres (default: half a voxel on perceived maps, else 0)")
      ->check(NonNegative());
  c->add_flag("--no-escape-endpoints", o->no_escape_endpoints,
              "a start or goal the map alone refuses is refused (by default it is left along a path up the "
              "clearance gradients on which no sphere comes closer to an obstacle: RobotChecker::Escape)");
  c->add_option("--escape-depth", o->escape_depth_m,
                "how deep inside an obstacle (by the map) an escaped endpoint's spheres may be, metres")
      ->check(NonNegative())
      ->capture_default_str();
  c->add_option("--seed", o->seed,
                "plan every problem with generators seeded from N: the same run twice, the same paths "
                "(PlanRequest::seed; default unseeded)")
      ->check(cli::Seed());
  c->add_option("--range", o->range,
                "the OMPL planner's longest edge (its \"range\"; default: the joint-space step along which no sphere "
                "moves more than 0.5 m, planning::DefaultRange)")
      ->check(Positive());
  c->add_option("--per-family", o->per_family, "at most N problems of each family (default all)")->check(Count());
  c->add_option("--family", o->families, "only the families whose name contains one of these (comma-separated)")
      ->delimiter(',');
  c->add_option("--names", o->names, "only the problems with these names (comma-separated, e.g. 0037,0051)")
      ->delimiter(',');
  c->add_option("--floor-z", o->floor_z,
                "perceived maps: the rendered floor's top, metres (default: below the robot's reach and the obstacles)")
      ->check(Finite());
  c->add_option("--wrist-link", o->wrist_link,
                "perceived maps: the eye-in-hand views from this link instead of the group's tips (none: no "
                "eye-in-hand views)");
  c->add_flag("--map-errors", o->map_errors,
              "perceived maps: no planning; the ESDF's distance minus the true one at random observed points 1-4 cm "
              "outside the primitives, by where they lie (box face, edge, corner; cylinder side, cap, rim; sphere)");
  c->add_flag("--log", o->log,
              "one line per problem and checker on stderr: family, name, code, ms, gt clearance, message");
  AddJsonFlag(c, &o->json);
  // What earlier work measured against the defaults (docs/decisions.md); none of it is a default.
  const std::string experiments = "Experiments (perceived maps; not the defaults)";
  c->add_option("--truncation-voxels", o->truncation_voxels, "the TSDF's truncation, in voxels")
      ->check(Positive())
      ->capture_default_str()
      ->group(experiments);
  c->add_option("--dropoff-voxels", o->dropoff_voxels,
                "where the TSDF's weights begin to fall behind a surface, voxels")
      ->check(NonNegative())
      ->capture_default_str()
      ->group(experiments);
  const size_t before = c->get_options().size();
  AddSiteFlags(c, &o->sites);
  for (size_t i = before; i < c->get_options().size(); ++i) c->get_options()[i]->group(experiments);
  c->add_option("--preferred-margin", o->preferred_margin_m,
                "the search first asks this clearance (above --margin) for a share of the budget, then grows the "
                "same trees under --margin (PlanRequest::preferred_margin_m; 0: off)")
      ->check(NonNegative())
      ->group(experiments);
  c->add_option("--preferred-fraction", o->preferred_fraction, "... for this share of --time-limit")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str()
      ->group(experiments);
  c->add_flag("--octomap-exact", o->octomap_exact, "OctoMap's exact (not discretised) insertion (slow)")
      ->group(experiments);
  return [o] { return RunPlan(*o); };
}

}  // namespace clearance::bench
