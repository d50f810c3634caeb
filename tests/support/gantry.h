#pragma once

namespace clearance::testing {

/// A probe on an x-y gantry over a post at the origin (post r = 0.15 m; probe r = 0.1 m, with a
/// 0.05 m sphere 0.12 m along x): the probe's spheres against the post's (links two joints apart)
/// are the only self-collision pairs, and straight motions across the gantry pass through the post.
inline constexpr const char* kGantryUrdf = R"(<?xml version="1.0"?>
<robot name="gantry">
  <link name="post"><collision><geometry><sphere radius="0.15"/></geometry></collision></link>
  <link name="carriage"/>
  <link name="probe"><collision><geometry><sphere radius="0.1"/></geometry></collision>
    <collision><origin xyz="0.12 0 0"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <joint name="x" type="prismatic"><parent link="post"/><child link="carriage"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="y" type="prismatic"><parent link="carriage"/><child link="probe"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>)";

}  // namespace clearance::testing
