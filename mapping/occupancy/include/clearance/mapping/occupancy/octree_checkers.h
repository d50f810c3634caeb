#pragma once

#include <memory>

#include "clearance/mapping/occupancy/occupancy_map.h"
#include "clearance/mapping/sphere_check.h"

namespace fcl {
template <typename S>
class OcTree;
}  // namespace fcl

namespace clearance::occupancy {

/// Sphere checks on the OctoMap itself: a sphere (with margin) collides when any occupied leaf
/// cube intersects it (leaf iteration over the sphere's bounding box); its clearance is the
/// distance to the nearest occupied leaf found within that box minus the radius (capped at the
/// margin when none is). The state is the centre leaf's: unknown when OctoMap has no node there.
/// Holds the tree it was built on; thread-safe while that tree is not modified.
class OctreeSphereChecker final : public SphereChecker {
 public:
  explicit OctreeSphereChecker(std::shared_ptr<const octomap::OcTree> tree);
  SphereCheck Check(const Sphere& sphere, float margin_m, UnknownPolicy unknown) const override;
  SphereCheckerCapabilities capabilities() const override { return {false, false}; }

 private:
  std::shared_ptr<const octomap::OcTree> tree_;
};

/// Sphere checks with FCL: an fcl::Sphere against an fcl::OcTree of the same OctoMap (collision
/// for the free flag; FCL treats unknown cells as free, so the centre's state comes from OctoMap).
/// Thread-safe while the tree is not modified.
class FclOctreeSphereChecker final : public SphereChecker {
 public:
  explicit FclOctreeSphereChecker(std::shared_ptr<const octomap::OcTree> tree);
  ~FclOctreeSphereChecker() override;
  SphereCheck Check(const Sphere& sphere, float margin_m, UnknownPolicy unknown) const override;
  /// The distance from the sphere's surface to the nearest occupied cell (FCL's distance query).
  float Clearance(const Sphere& sphere) const;
  SphereCheckerCapabilities capabilities() const override { return {false, false}; }

 private:
  std::shared_ptr<const octomap::OcTree> tree_;
  std::shared_ptr<fcl::OcTree<double>> fcl_tree_;
};

}  // namespace clearance::occupancy
