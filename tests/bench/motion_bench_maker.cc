#include "motion_bench_maker.h"

#include <archive.h>
#include <archive_entry.h>
#include <yaml-cpp/yaml.h>

#include <map>

namespace clearance::bench {
namespace {

Expected<std::map<std::string, std::string>> ReadArchive(const std::string& path) {
  archive* a = archive_read_new();
  archive_read_support_filter_all(a);
  archive_read_support_format_all(a);
  if (archive_read_open_filename(a, path.c_str(), 1 << 16) != ARCHIVE_OK) {
    const std::string error = archive_error_string(a) ? archive_error_string(a) : "unknown error";
    archive_read_free(a);
    return NotFound("cannot open problem archive " + path + ": " + error);
  }
  std::map<std::string, std::string> files;
  archive_entry* entry;
  int rc;
  while ((rc = archive_read_next_header(a, &entry)) == ARCHIVE_OK) {
    if (archive_entry_filetype(entry) != AE_IFREG) continue;
    std::string data;
    char buffer[1 << 15];
    la_ssize_t n;
    while ((n = archive_read_data(a, buffer, sizeof(buffer))) > 0) data.append(buffer, static_cast<size_t>(n));
    if (n < 0) break;
    files[archive_entry_pathname(entry)] = std::move(data);
  }
  const bool ok = rc == ARCHIVE_EOF;
  const std::string error = archive_error_string(a) ? archive_error_string(a) : "";
  archive_read_free(a);
  if (!ok) return DataLoss("problem archive " + path + " is corrupt: " + error);
  return files;
}

Transform PoseOf(const YAML::Node& pose) {
  Transform T = Transform::Identity();
  if (!pose) return T;
  const YAML::Node p = pose["position"], o = pose["orientation"];
  if (p && p.size() == 3) T.translation() = Vec3f(p[0].as<float>(), p[1].as<float>(), p[2].as<float>());
  if (o && o.size() == 4) {
    T.linear() = Eigen::Quaternionf(o[3].as<float>(), o[0].as<float>(), o[1].as<float>(), o[2].as<float>())
                     .normalized()
                     .toRotationMatrix();
  }
  return T;
}

}  // namespace

Expected<std::vector<MbmProblem>> ReadMotionBenchMaker(const std::string& archive_path,
                                                       const planning::RobotModel& robot) {
  CLEARANCE_ASSIGN_OR_RETURN(auto files, ReadArchive(archive_path));
  std::vector<MbmProblem> problems;
  for (const auto& [path, text] : files) {
    const size_t slash = path.find_last_of('/');
    const std::string file = path.substr(slash + 1);
    if (file.rfind("request", 0) != 0 || file.size() < 12) continue;
    const std::string dir = path.substr(0, slash);
    const std::string id = file.substr(7, file.size() - 7 - 5);  // requestNNNN.yaml → NNNN
    const auto scene_it = files.find(dir + "/scene" + id + ".yaml");
    if (scene_it == files.end()) return DataLoss(path + " has no scene" + id + ".yaml beside it");
    MbmProblem problem;
    problem.family = dir.substr(dir.find_last_of('/') + 1);
    problem.name = id;
    try {
      const YAML::Node request = YAML::Load(text);
      const YAML::Node scene = YAML::Load(scene_it->second);
      // Start: the request's joint state, by name.
      const YAML::Node js = request["start_state"]["joint_state"];
      problem.start.assign(robot.num_joints(), 0.0);
      std::vector<bool> seen(robot.num_joints(), false);
      for (size_t i = 0; i < js["name"].size(); ++i) {
        const int j = robot.FindJoint(js["name"][i].as<std::string>());
        if (j < 0) continue;  // fingers and the like
        problem.start[j] = js["position"][i].as<double>();
        seen[j] = true;
      }
      if (request["group_name"]) problem.group = request["group_name"].as<std::string>();
      for (int j = 0; j < robot.num_joints(); ++j) {
        if (!seen[j])
          return InvalidArgument(path + ": joint " + robot.joints()[j].name + " is missing from the start state");
      }
      // Goal: the group's joint constraints; the joints outside them stay where they start.
      problem.goal = problem.start;
      for (const YAML::Node& c : request["goal_constraints"][0]["joint_constraints"]) {
        const int j = robot.FindJoint(c["joint_name"].as<std::string>());
        if (j < 0) continue;
        problem.goal[j] = c["position"].as<double>();
      }
      // Limits written with fewer digits than the problems' values (±3.14159 against ±π): a value
      // that far past a limit is taken at the limit, as MoveIt's FixStartStateBounds does.
      constexpr double kLimitSlack = 1e-4;
      for (std::vector<double>* q : {&problem.start, &problem.goal}) {
        for (int j = 0; j < robot.num_joints(); ++j) {
          const planning::Joint& joint = robot.joints()[j];
          double& v = (*q)[j];
          if (v < joint.lower && v > joint.lower - kLimitSlack) v = joint.lower;
          if (v > joint.upper && v < joint.upper + kLimitSlack) v = joint.upper;
        }
      }
      for (const YAML::Node& object : scene["world"]["collision_objects"]) {
        const std::string name = object["id"].as<std::string>();
        const Transform T_W_O = PoseOf(object["pose"]);
        const YAML::Node shapes = object["primitives"], poses = object["primitive_poses"];
        for (size_t k = 0; k < shapes.size(); ++k) {
          const std::string type = shapes[k]["type"].as<std::string>();
          const YAML::Node d = shapes[k]["dimensions"];
          const Transform T = T_W_O * PoseOf(k < poses.size() ? poses[k] : YAML::Node());
          Primitive p;
          p.T_W_P = T;
          if (type == "box" && d.size() == 3) {
            p.type = PrimitiveType::kBox;
            p.half_extents_m = 0.5f * Vec3f(d[0].as<float>(), d[1].as<float>(), d[2].as<float>());
          } else if (type == "sphere" && d.size() >= 1) {
            p.type = PrimitiveType::kSphere;
            p.radius_m = d[0].as<float>();
          } else if (type == "cylinder" && d.size() == 2) {
            p.type = PrimitiveType::kCylinder;
            p.half_height_m = 0.5f * d[0].as<float>();
            p.radius_m = d[1].as<float>();
          } else {
            return InvalidArgument(scene_it->first + ": object " + name + " has an unsupported shape '" + type + "'");
          }
          if (Status s = p.Validate(); !s.ok())
            return InvalidArgument(scene_it->first + ": object " + name + ": " + s.message());
          problem.obstacles.emplace_back(name + (shapes.size() > 1 ? "_" + std::to_string(k) : ""), p);
        }
      }
    } catch (const YAML::Exception& e) {
      return InvalidArgument(path + ": " + e.what());
    }
    problems.push_back(std::move(problem));
  }
  if (problems.empty()) return InvalidArgument("problem archive " + archive_path + " holds no requestNNNN.yaml");
  return problems;
}

}  // namespace clearance::bench
