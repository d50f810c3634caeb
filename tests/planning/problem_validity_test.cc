// The MotionBenchMaker problem sets of three robots, judged as a planner must judge them: a
// problem is valid when its start and its goal are free of the scene's primitives and of
// self-collision by the robot's spheres and its SRDF. The cross-check is VAMP's count of valid
// problems for the same models and problem sets (its resources/README): where ours differs, the
// test names the states and what they touch.

#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "../bench/motion_bench_maker.h"
#include "clearance/planning/robot_checker.h"
#include "clearance/planning/robot_loader.h"
#include "support/scene_sphere_checker.h"
#include "support/test_support.h"

namespace clearance::planning {
namespace {

struct Count {
  int problems{0}, valid{0}, self_collision{0}, environment{0};
  std::map<std::string, int> touching;  // what invalid endpoints touch: "link" (the scene) or "link-link"
  std::vector<double> depth_mm;         // how deep endpoints that touch the scene are in it
};

std::string Worst(const std::map<std::string, int>& touching) {
  std::vector<std::pair<int, std::string>> sorted;
  for (const auto& [what, n] : touching) sorted.emplace_back(-n, what);
  std::sort(sorted.begin(), sorted.end());
  std::string out;
  for (size_t i = 0; i < sorted.size() && i < 8; ++i)
    out += " " + sorted[i].second + " " + std::to_string(-sorted[i].first);
  return out;
}

Count JudgeProblems(const std::string& dir, const std::string& urdf, const std::string& srdf,
                    const std::string& archive) {
  Count count;
  RobotSpec spec;
  spec.urdf_xml = testing::ReadFile(dir + urdf);
  spec.srdf_xml = testing::ReadFile(dir + srdf);
  auto robot = LoadRobot(spec);
  EXPECT_TRUE(robot.has_value()) << robot.error().ToString();
  if (!robot) return count;
  auto problems = bench::ReadMotionBenchMaker(dir + archive, *robot->model);
  EXPECT_TRUE(problems.has_value()) << problems.error().ToString();
  if (!problems) return count;
  for (const bench::MbmProblem& p : *problems) {
    auto group = ForGroup(*robot, p.group, p.start);
    EXPECT_TRUE(group.has_value()) << p.family << "/" << p.name << ": " << group.error().ToString();
    if (!group) continue;
    Scene scene;
    for (const auto& [id, primitive] : p.obstacles) scene.Add(primitive);
    auto checker = RobotChecker::Create(group->model, group->self, std::make_shared<testing::SceneSphereChecker>(scene),
                                        CheckerConfig{});
    EXPECT_TRUE(checker.has_value());
    if (!checker) continue;
    auto scratch = (*checker)->NewScratch();
    ++count.problems;
    bool valid = true;
    for (const std::vector<double>* full : {&p.start, &p.goal}) {
      std::vector<double> q;
      for (const Joint& j : group->model->joints()) q.push_back((*full)[robot->model->FindJoint(j.name)]);
      const StateReport r = (*checker)->CheckState(q.data(), scratch.get());
      if (r.valid()) continue;
      valid = false;
      const RobotModel& m = *group->model;
      if (r.verdict == Verdict::kEnvironment && r.worst_sphere >= 0) {
        ++count.touching[m.links()[m.spheres()[r.worst_sphere].link].name];
        count.depth_mm.push_back(-1000.0 * r.min_clearance_m);
      } else if (r.verdict == Verdict::kSelfCollision) {
        Kinematics k(group->model);
        k.Update(q.data());
        std::map<std::string, int> pairs;
        for (const auto& [a, b] : group->self->sphere_pairs()) {
          if ((k.sphere(a).head<3>() - k.sphere(b).head<3>()).norm() < k.sphere(a).w() + k.sphere(b).w()) {
            pairs[m.links()[m.spheres()[a].link].name + "-" + m.links()[m.spheres()[b].link].name] = 1;
          }
        }
        for (const auto& [pair, one] : pairs) ++count.touching[pair];
      }
      count.self_collision += r.verdict == Verdict::kSelfCollision;
      count.environment += r.verdict == Verdict::kEnvironment;
    }
    count.valid += valid;
  }
  return count;
}

TEST(MotionBenchMaker, ValidProblemsAsVampCountsThem) {
  CLEARANCE_REQUIRE_SHARED("robots/baxter/problems.tar.bz2");
  const std::string robots = testing::SharedDir() + "/robots/";
  const Count panda =
      JudgeProblems(robots + "franka_panda/vamp/", "panda_spherized.urdf", "panda.srdf", "problems.tar.bz2");
  const Count fetch = JudgeProblems(robots + "fetch/", "fetch_spherized.urdf", "fetch.srdf", "problems.tar.bz2");
  const Count baxter = JudgeProblems(robots + "baxter/", "baxter_spherized.urdf", "baxter.srdf", "problems.tar.bz2");
  for (const auto& [name, c] : std::map<std::string, Count>{{"panda", panda}, {"fetch", fetch}, {"baxter", baxter}}) {
    std::vector<double> d = c.depth_mm;
    std::sort(d.begin(), d.end());
    std::printf(
        "%s: %d of %d valid; endpoints in self-collision %d, touching the scene %d (depth median %.2f mm, "
        "max %.2f mm); most often:%s\n",
        name.c_str(), c.valid, c.problems, c.self_collision, c.environment, d.empty() ? 0.0 : d[d.size() / 2],
        d.empty() ? 0.0 : d.back(), Worst(c.touching).c_str());
  }
  EXPECT_EQ(panda.problems, 700);
  EXPECT_EQ(fetch.problems, 700);
  EXPECT_EQ(baxter.problems, 1800);
  EXPECT_EQ(panda.valid, 699);  // VAMP: 699
  EXPECT_EQ(fetch.valid, 679);  // VAMP: 679
  // VAMP: 1593. By the spheres of baxter_spherized.urdf and baxter.srdf 330 problems have an
  // invalid endpoint: 166 endpoints press a fingertip sphere into the scene (17 mm deep at the
  // median: the URDF fixes the fingers where the problems' grasps close on an object), 164 overlap
  // the two arms' forearm and elbow spheres (up to 22 mm; the SRDF enables those pairs). These
  // overlaps are real for the shared model, so the count here is the model's, not VAMP's.
  EXPECT_EQ(baxter.valid, 1470);
}

}  // namespace
}  // namespace clearance::planning
