#include "clearance/mapping/occupancy/octree_checkers.h"

#include <fcl/geometry/octree/octree.h>
#include <fcl/geometry/shape/sphere.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <limits>

namespace clearance::occupancy {
namespace {

Observation CentreState(const octomap::OcTree& tree, const Vec3f& c) {
  return tree.search(c.x(), c.y(), c.z()) == nullptr ? Observation::kUnknown : Observation::kObserved;
}

}  // namespace

OctreeSphereChecker::OctreeSphereChecker(std::shared_ptr<const octomap::OcTree> tree) : tree_(std::move(tree)) {}

SphereCheck OctreeSphereChecker::Check(const Sphere& sphere, float margin_m, UnknownPolicy unknown) const {
  const Vec3f c = sphere.head<3>();
  const float reach = sphere.w() + std::max(0.0f, margin_m);
  SphereCheck out;
  out.state = CentreState(*tree_, c);
  float nearest = std::numeric_limits<float>::infinity();
  const octomap::point3d lo(c.x() - reach, c.y() - reach, c.z() - reach),
      hi(c.x() + reach, c.y() + reach, c.z() + reach);
  for (auto it = tree_->begin_leafs_bbx(lo, hi), end = tree_->end_leafs_bbx(); it != end; ++it) {
    if (!tree_->isNodeOccupied(*it)) continue;
    const float half = static_cast<float>(it.getSize()) * 0.5f;
    const octomap::point3d q = it.getCoordinate();
    const Vec3f gap = ((c - Vec3f(q.x(), q.y(), q.z())).cwiseAbs() - Vec3f::Constant(half)).cwiseMax(0.0f);
    nearest = std::min(nearest, gap.norm());
  }
  const bool hit = nearest <= reach;
  out.clearance_m = (hit ? nearest : reach) - sphere.w();
  if (hit) {
    out.state = Observation::kObserved;  // an occupied leaf is known
    out.free = false;
  } else {
    out.free = out.state == Observation::kObserved || unknown == UnknownPolicy::kFree;
  }
  return out;
}

FclOctreeSphereChecker::FclOctreeSphereChecker(std::shared_ptr<const octomap::OcTree> tree)
    : tree_(std::move(tree)), fcl_tree_(std::make_shared<fcl::OcTree<double>>(tree_)) {}

FclOctreeSphereChecker::~FclOctreeSphereChecker() = default;

SphereCheck FclOctreeSphereChecker::Check(const Sphere& sphere, float margin_m, UnknownPolicy unknown) const {
  const Vec3f c = sphere.head<3>();
  const fcl::Sphere<double> geometry(static_cast<double>(sphere.w()) + std::max(0.0f, margin_m));
  fcl::Transform3<double> pose = fcl::Transform3<double>::Identity();
  pose.translation() = c.cast<double>();
  fcl::CollisionRequest<double> request;
  fcl::CollisionResult<double> result;
  fcl::collide(&geometry, pose, fcl_tree_.get(), fcl::Transform3<double>::Identity(), request, result);
  SphereCheck out;
  out.state = CentreState(*tree_, c);
  out.clearance_m = std::numeric_limits<float>::quiet_NaN();  // capabilities().clearance is false
  if (result.isCollision()) {
    out.state = Observation::kObserved;
    out.free = false;
  } else {
    out.free = out.state == Observation::kObserved || unknown == UnknownPolicy::kFree;
  }
  return out;
}

float FclOctreeSphereChecker::Clearance(const Sphere& sphere) const {
  const fcl::Sphere<double> geometry(sphere.w());
  fcl::Transform3<double> pose = fcl::Transform3<double>::Identity();
  pose.translation() = sphere.head<3>().cast<double>();
  fcl::DistanceRequest<double> request;
  fcl::DistanceResult<double> result;
  fcl::distance(&geometry, pose, fcl_tree_.get(), fcl::Transform3<double>::Identity(), request, result);
  return static_cast<float>(result.min_distance);
}

}  // namespace clearance::occupancy
