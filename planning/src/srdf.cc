#include "clearance/planning/srdf.h"

#include <tinyxml.h>

#include <algorithm>
#include <functional>
#include <map>
#include <set>

namespace clearance::planning {
namespace {

std::string Line(const TiXmlElement* e) { return "SRDF line " + std::to_string(e->Row()); }

// A group's elements, as the file gives them, before subgroups are resolved.
struct RawGroup {
  std::string name;
  const TiXmlElement* element;
};

}  // namespace

Expected<SrdfModel> SrdfModel::Parse(const RobotModel& model, const std::string& srdf_xml) {
  TiXmlDocument doc;
  doc.Parse(srdf_xml.c_str());
  if (doc.Error()) {
    return InvalidArgument("malformed SRDF at line " + std::to_string(doc.ErrorRow()) + ": " + doc.ErrorDesc());
  }
  const TiXmlElement* robot = doc.RootElement();
  if (robot == nullptr || std::string(robot->Value()) != "robot") return InvalidArgument("SRDF has no <robot> element");
  SrdfModel srdf;
  // Unknown names, each warned about once, in the order met.
  std::vector<std::string> missing_links, missing_joints;
  auto note_missing = [](std::vector<std::string>* list, const std::string& name) {
    if (std::find(list->begin(), list->end(), name) == list->end()) list->push_back(name);
  };
  auto link = [&](const char* name) {
    const int l = model.FindLink(name);
    if (l < 0) note_missing(&missing_links, name);
    return l;
  };

  for (const TiXmlElement* e = robot->FirstChildElement("disable_collisions"); e != nullptr;
       e = e->NextSiblingElement("disable_collisions")) {
    const char* l1 = e->Attribute("link1");
    const char* l2 = e->Attribute("link2");
    if (l1 == nullptr || l2 == nullptr) return InvalidArgument(Line(e) + ": disable_collisions needs link1 and link2");
    const int a = link(l1), b = link(l2);
    if (a >= 0 && b >= 0) srdf.disabled_link_pairs.emplace_back(a, b);
  }

  // Groups: joints, links (their parent joint), chains and subgroups; fixed joints move nothing.
  std::vector<RawGroup> raw;
  std::map<std::string, size_t> by_name;
  for (const TiXmlElement* g = robot->FirstChildElement("group"); g != nullptr; g = g->NextSiblingElement("group")) {
    const char* name = g->Attribute("name");
    if (name == nullptr || *name == '\0') return InvalidArgument(Line(g) + ": a group needs a name");
    by_name[name] = raw.size();
    raw.push_back({name, g});
  }
  struct Resolved {
    std::set<int> joints;
    std::vector<int> chain_tips;
    bool chain{false};
    std::vector<std::string> subgroups;
  };
  std::vector<Resolved> own(raw.size());
  auto parent_joint = [&](int l) { return model.links()[l].joint; };  // -1 when fixed or the root
  for (size_t i = 0; i < raw.size(); ++i) {
    Resolved& r = own[i];
    for (const TiXmlElement* e = raw[i].element->FirstChildElement(); e != nullptr; e = e->NextSiblingElement()) {
      const std::string kind = e->Value();
      if (kind == "joint") {
        const char* name = e->Attribute("name");
        if (name == nullptr) return InvalidArgument(Line(e) + ": group " + raw[i].name + ": <joint> needs a name");
        const int j = model.FindJoint(name);
        if (j >= 0) {
          r.joints.insert(j);
        } else if (!model.HasFixedJoint(name)) {  // a fixed joint moves nothing: no warning
          note_missing(&missing_joints, name);
        }
      } else if (kind == "link") {
        const char* name = e->Attribute("name");
        if (name == nullptr) return InvalidArgument(Line(e) + ": group " + raw[i].name + ": <link> needs a name");
        if (const int l = link(name); l >= 0 && parent_joint(l) >= 0) r.joints.insert(parent_joint(l));
      } else if (kind == "chain") {
        const char* base = e->Attribute("base_link");
        const char* tip = e->Attribute("tip_link");
        if (base == nullptr || tip == nullptr) {
          return InvalidArgument(Line(e) + ": group " + raw[i].name + ": <chain> needs base_link and tip_link");
        }
        const int b = link(base), t = link(tip);
        if (b < 0 || t < 0) continue;
        int l = t;
        std::vector<int> along;
        while (l >= 0 && l != b) {
          if (parent_joint(l) >= 0) along.push_back(parent_joint(l));
          l = model.links()[l].parent;
        }
        if (l != b) {
          return InvalidArgument(Line(e) + ": group " + raw[i].name + ": chain base " + base +
                                 " is not an ancestor of " + tip);
        }
        r.joints.insert(along.begin(), along.end());
        r.chain_tips.push_back(t);
        r.chain = true;
      } else if (kind == "group") {
        const char* name = e->Attribute("name");
        if (name == nullptr) return InvalidArgument(Line(e) + ": group " + raw[i].name + ": <group> needs a name");
        if (by_name.count(name) == 0) {
          srdf.warnings.push_back("SRDF group " + raw[i].name + " names group '" + name +
                                  "', which it does not define: ignored");
        } else {
          r.subgroups.push_back(name);
        }
      }
    }
  }
  // Subgroups, depth first; a group reached again on its own path is a cycle.
  std::vector<int> state(raw.size(), 0);  // 0 new, 1 on the path, 2 done
  std::vector<Resolved> full(raw.size());
  std::vector<std::set<std::string>> members(raw.size());  // the group and its subgroups, by name
  std::function<Status(size_t)> resolve = [&](size_t i) -> Status {
    if (state[i] == 2) return Status::Ok();
    if (state[i] == 1) return InvalidArgument("SRDF group " + raw[i].name + " includes itself through its subgroups");
    state[i] = 1;
    full[i] = own[i];
    members[i] = {raw[i].name};
    for (const std::string& s : own[i].subgroups) {
      const size_t k = by_name.at(s);
      if (Status st = resolve(k); !st.ok()) return st;
      full[i].joints.insert(full[k].joints.begin(), full[k].joints.end());
      full[i].chain_tips.insert(full[i].chain_tips.end(), full[k].chain_tips.begin(), full[k].chain_tips.end());
      members[i].insert(members[k].begin(), members[k].end());
    }
    state[i] = 2;
    return Status::Ok();
  };
  for (size_t i = 0; i < raw.size(); ++i) {
    if (Status st = resolve(i); !st.ok()) return st;
  }

  // End effectors: their parent links are the tips of the groups they hang from.
  struct EndEffector {
    int parent_link;
    std::string parent_group;
  };
  std::vector<EndEffector> effectors;
  for (const TiXmlElement* e = robot->FirstChildElement("end_effector"); e != nullptr;
       e = e->NextSiblingElement("end_effector")) {
    const char* parent = e->Attribute("parent_link");
    if (parent == nullptr) continue;
    const int l = link(parent);
    if (l < 0) continue;
    const char* group = e->Attribute("parent_group");
    effectors.push_back({l, group != nullptr ? group : ""});
  }

  for (size_t i = 0; i < raw.size(); ++i) {
    if (full[i].joints.empty()) continue;  // a gripper of fixed fingers, a sensor: nothing to plan
    PlanningGroup g;
    g.name = raw[i].name;
    g.joints.assign(full[i].joints.begin(), full[i].joints.end());
    g.chain = own[i].chain;
    auto moved = [&](int l) {
      for (int j : g.joints) {
        if (model.Moves(j, l)) return true;
      }
      return false;
    };
    // Each member (the group and its subgroups): its end effector's parent link, else its chain's
    // tip; an end effector that names no group belongs to every group that moves its parent link.
    for (const std::string& member : members[i]) {
      const size_t k = by_name.at(member);
      bool effector = false;
      for (const EndEffector& ee : effectors) {
        if (ee.parent_group == member) g.tip_links.push_back(ee.parent_link), effector = true;
      }
      if (!effector) g.tip_links.insert(g.tip_links.end(), own[k].chain_tips.begin(), own[k].chain_tips.end());
    }
    for (const EndEffector& ee : effectors) {
      if (ee.parent_group.empty() && moved(ee.parent_link)) g.tip_links.push_back(ee.parent_link);
    }
    if (g.tip_links.empty()) {
      // The child links of the group's joints that no other of its joints moves.
      for (int j : g.joints) {
        bool leaf = true;  // no other joint of the group lies below j
        for (int k : g.joints) leaf &= k == j || !model.Moves(j, model.joints()[k].child_link);
        if (leaf) g.tip_links.push_back(model.joints()[j].child_link);
      }
    }
    std::sort(g.tip_links.begin(), g.tip_links.end());
    g.tip_links.erase(std::unique(g.tip_links.begin(), g.tip_links.end()), g.tip_links.end());
    srdf.groups.push_back(std::move(g));
  }

  auto list = [](const std::vector<std::string>& names) {
    std::string out;
    for (const std::string& n : names) out += (out.empty() ? "'" : ", '") + n + "'";
    return out;
  };
  if (!missing_links.empty()) {
    srdf.warnings.push_back("SRDF names " + std::to_string(missing_links.size()) + " links robot " + model.name() +
                            " does not have (ignored): " + list(missing_links));
  }
  if (!missing_joints.empty()) {
    srdf.warnings.push_back("SRDF names " + std::to_string(missing_joints.size()) + " joints robot " + model.name() +
                            " does not have (ignored): " + list(missing_joints));
  }
  return srdf;
}

const PlanningGroup* SrdfModel::Find(std::string_view name) const {
  for (const PlanningGroup& g : groups) {
    if (g.name == name) return &g;
  }
  return nullptr;
}

const PlanningGroup* SrdfModel::Default() const {
  for (const PlanningGroup& g : groups) {
    if (g.chain) return &g;
  }
  return groups.empty() ? nullptr : &groups.front();
}

}  // namespace clearance::planning
