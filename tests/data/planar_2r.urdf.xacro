<?xml version="1.0"?>
<!--
  robots/planar_2r.urdf written as xacro (tests/model/test_ecosystem_inputs.py):
  link lengths and masses are xacro properties, the gear ratio is the
  required argument gear_ratio (pass gear_ratio:=120 for the bundled arm),
  and the drive macro comes from the package ptpopt_test_arm through
  $(find ptpopt_test_arm) (tests/data/packages).
-->
<robot name="planar_2r" xmlns:xacro="http://www.ros.org/wiki/xacro"
       xmlns:ptpopt="urn:ptpopt:drive">
  <xacro:property name="l1" value="0.3"/>
  <xacro:property name="l2" value="0.2"/>
  <xacro:property name="mass" value="10"/>
  <xacro:property name="v_max" value="3.490658503988659"/>
  <xacro:include filename="$(find ptpopt_test_arm)/urdf/drive.xacro"/>

  <xacro:macro name="bar" params="name length radius width hub">
    <link name="${name}">
      <inertial>
        <origin xyz="${length/2} 0 0"/>
        <mass value="${mass}"/>
        <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/>
      </inertial>
      <visual>
        <origin xyz="${length/2} 0 0"/>
        <geometry><box size="${length} ${width} ${width}"/></geometry>
      </visual>
      <visual>
        <origin xyz="0 0 0" rpy="${pi/2} 0 0"/>
        <geometry><cylinder radius="${radius}" length="${hub}"/></geometry>
      </visual>
    </link>
  </xacro:macro>

  <link name="base_link"/>
  <xacro:bar name="link1" length="${l1}" radius="0.035" width="0.04" hub="0.08"/>
  <xacro:bar name="link2" length="${l2}" radius="0.03" width="0.03" hub="0.07"/>
  <link name="tool"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="${-pi}" upper="${pi}" effort="0" velocity="${v_max}"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="${l1} 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="${-pi}" upper="${pi}" effort="0" velocity="${v_max}"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="${l2} 0 0" rpy="0 0 0"/>
  </joint>

  <xacro:drive joint="joint1" reduction="$(arg gear_ratio)"/>
  <xacro:drive joint="joint2" reduction="$(arg gear_ratio)"/>
</robot>
