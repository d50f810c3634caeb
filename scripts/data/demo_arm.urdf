<?xml version="1.0"?>
<!-- A 4-joint arm on a column beside the built-in room's table (demo data of scripts/demo.sh):
     base yaw, shoulder, elbow and wrist pitch; collision spheres along every link. -->
<robot name="demo_arm">
  <link name="world"/>
  <link name="column">
    <collision><origin xyz="0 0 0.25"/><geometry><sphere radius="0.09"/></geometry></collision>
    <collision><origin xyz="0 0 0.45"/><geometry><sphere radius="0.09"/></geometry></collision>
    <collision><origin xyz="0 0 0.65"/><geometry><sphere radius="0.09"/></geometry></collision>
  </link>
  <link name="turret">
    <collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.08"/></geometry></collision>
  </link>
  <link name="upper_arm">
    <collision><origin xyz="0 0 0.12"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0 0 0.25"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0 0 0.38"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="forearm">
    <collision><origin xyz="0 0 0.1"/><geometry><sphere radius="0.05"/></geometry></collision>
    <collision><origin xyz="0 0 0.22"/><geometry><sphere radius="0.05"/></geometry></collision>
    <collision><origin xyz="0 0 0.34"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="hand">
    <collision><origin xyz="0 0 0.06"/><geometry><sphere radius="0.045"/></geometry></collision>
    <collision><origin xyz="0 0 0.14"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <joint name="mount" type="fixed"><parent link="world"/><child link="column"/><origin xyz="2.6 0.2 0"/></joint>
  <joint name="yaw" type="revolute"><parent link="column"/><child link="turret"/><origin xyz="0 0 0.8"/>
    <axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1" effort="10" velocity="1.5"/></joint>
  <joint name="shoulder" type="revolute"><parent link="turret"/><child link="upper_arm"/><origin xyz="0 0 0.1"/>
    <axis xyz="1 0 0"/><limit lower="-2.0" upper="2.0" effort="10" velocity="1.5"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper_arm"/><child link="forearm"/><origin xyz="0 0 0.5"/>
    <axis xyz="1 0 0"/><limit lower="-2.4" upper="2.4" effort="10" velocity="2.0"/></joint>
  <joint name="wrist" type="revolute"><parent link="forearm"/><child link="hand"/><origin xyz="0 0 0.45"/>
    <axis xyz="1 0 0"/><limit lower="-2.0" upper="2.0" effort="10" velocity="2.5"/></joint>
</robot>
