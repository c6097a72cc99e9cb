<?xml version="1.0"?>
<!-- configurator assembly from catalog general: base axis_z180; links link_nz/origin/axis_x180, link_px/origin/axis_y90, link_ny@origin; lengths [m] 0.527651, 0.230723, 0.1386 -->
<robot name="general_3dof" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <material name="base_mount"><color rgba="0.3 0.3 0.3 1"/></material>
  <material name="module"><color rgba="0.15 0.15 0.2 1"/></material>
  <material name="attachment"><color rgba="0.75 0.75 0.8 1"/></material>
  <link name="world"/>
  <!-- parts: one macro per catalog part used -->
  <xacro:macro name="base_axis_z180" params="name xyz mass_kg:=0">
    <xacro:property name="catalog_id" value="axis_z180"/>
    <xacro:property name="catalog_kind" value="base_mount"/>
    <xacro:property name="catalog_description" value="R_1: root joint axis along world z, frame turned 180 deg about it: a yaw (vertical axis) root"/>
    <!-- R_1: root joint axis along world z, frame turned 180 deg about it: a yaw (vertical axis) root -->
    <joint name="world_to_${name}" type="fixed"><parent link="world"/><child link="${name}"/><origin xyz="${xyz}" rpy="0 0 0"/></joint>
    <link name="${name}">
      <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.0"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    </link>
  </xacro:macro>
  <xacro:macro name="joint" params="name parent joint xyz rpy connection:='' placement:='' placement_rpy:='' mass_kg:=0">
    <xacro:property name="catalog_id" value="joint"/>
    <xacro:property name="catalog_kind" value="module"/>
    <xacro:property name="catalog_description" value="A bare revolute joint: the paper's general configuration has no actuator housing"/>
    <!-- A bare revolute joint: the paper's general configuration has no actuator housing -->
    <joint name="${parent}_to_${name}" type="fixed"><parent link="${parent}"/><child link="${name}"/><origin xyz="${xyz}" rpy="${rpy}"/></joint>
    <link name="${name}">
      <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.0"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    </link>
    <joint name="${joint}" type="revolute"><parent link="${name}"/><child link="${name}_shaft"/><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><axis xyz="0.0 0.0 1.0"/><limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="5000.0" velocity="0.5"/></joint>
    <link name="${name}_shaft">
      <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.0"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    </link>
  </xacro:macro>
  <xacro:macro name="link_nz" params="name parent xyz rpy length mount:='' mass_kg:=0">
    <xacro:property name="catalog_id" value="link_nz"/>
    <xacro:property name="catalog_kind" value="attachment"/>
    <xacro:property name="catalog_description" value="Box link 0.15 x 0.15 x l m along -z of the joint frame"/>
    <!-- Box link 0.15 x 0.15 x l m along -z of the joint frame -->
    <xacro:property name="s0x" value="${0.15}"/>
    <xacro:property name="c0x" value="${0.0}"/>
    <xacro:property name="s0y" value="${0.15}"/>
    <xacro:property name="c0y" value="${0.0}"/>
    <xacro:property name="s0z" value="${1.0*length}"/>
    <xacro:property name="c0z" value="${-0.5*length}"/>
    <xacro:property name="v0" value="${s0x*s0y*s0z}"/>
    <xacro:property name="volume" value="${v0}"/>
    <xacro:property name="mass" value="${1000.0*volume}"/>
    <xacro:property name="com_x" value="${(v0*c0x)/volume}"/>
    <xacro:property name="com_y" value="${(v0*c0y)/volume}"/>
    <xacro:property name="com_z" value="${(v0*c0z)/volume}"/>
    <xacro:property name="m0" value="${mass*v0/volume}"/>
    <xacro:property name="d0x" value="${c0x - com_x}"/>
    <xacro:property name="d0y" value="${c0y - com_y}"/>
    <xacro:property name="d0z" value="${c0z - com_z}"/>
    <xacro:property name="ixx" value="${m0*((s0y**2 + s0z**2)/12.0 + d0y**2 + d0z**2)}"/>
    <xacro:property name="iyy" value="${m0*((s0x**2 + s0z**2)/12.0 + d0x**2 + d0z**2)}"/>
    <xacro:property name="izz" value="${m0*((s0x**2 + s0y**2)/12.0 + d0x**2 + d0y**2)}"/>
    <xacro:property name="ixy" value="${-m0*d0x*d0y}"/>
    <xacro:property name="ixz" value="${-m0*d0x*d0z}"/>
    <xacro:property name="iyz" value="${-m0*d0y*d0z}"/>
    <joint name="${parent}_shaft_to_${name}" type="fixed"><parent link="${parent}_shaft"/><child link="${name}"/><origin xyz="${xyz}" rpy="${rpy}"/></joint>
    <link name="${name}">
      <inertial><origin xyz="${com_x} ${com_y} ${com_z}" rpy="0 0 0"/><mass value="${mass}"/><inertia ixx="${ixx}" ixy="${ixy}" ixz="${ixz}" iyy="${iyy}" iyz="${iyz}" izz="${izz}"/></inertial>
      <visual><origin xyz="${c0x} ${c0y} ${c0z}" rpy="0 0 0"/><geometry><box size="${s0x} ${s0y} ${s0z}"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="${c0x} ${c0y} ${c0z}" rpy="0 0 0"/><geometry><box size="${s0x} ${s0y} ${s0z}"/></geometry></collision>
    </link>
  </xacro:macro>
  <xacro:macro name="link_px" params="name parent xyz rpy length mount:='' mass_kg:=0">
    <xacro:property name="catalog_id" value="link_px"/>
    <xacro:property name="catalog_kind" value="attachment"/>
    <xacro:property name="catalog_description" value="Box link 0.15 x 0.15 x l m along +x of the joint frame"/>
    <!-- Box link 0.15 x 0.15 x l m along +x of the joint frame -->
    <xacro:property name="s0x" value="${1.0*length}"/>
    <xacro:property name="c0x" value="${0.5*length}"/>
    <xacro:property name="s0y" value="${0.15}"/>
    <xacro:property name="c0y" value="${0.0}"/>
    <xacro:property name="s0z" value="${0.15}"/>
    <xacro:property name="c0z" value="${0.0}"/>
    <xacro:property name="v0" value="${s0x*s0y*s0z}"/>
    <xacro:property name="volume" value="${v0}"/>
    <xacro:property name="mass" value="${1000.0*volume}"/>
    <xacro:property name="com_x" value="${(v0*c0x)/volume}"/>
    <xacro:property name="com_y" value="${(v0*c0y)/volume}"/>
    <xacro:property name="com_z" value="${(v0*c0z)/volume}"/>
    <xacro:property name="m0" value="${mass*v0/volume}"/>
    <xacro:property name="d0x" value="${c0x - com_x}"/>
    <xacro:property name="d0y" value="${c0y - com_y}"/>
    <xacro:property name="d0z" value="${c0z - com_z}"/>
    <xacro:property name="ixx" value="${m0*((s0y**2 + s0z**2)/12.0 + d0y**2 + d0z**2)}"/>
    <xacro:property name="iyy" value="${m0*((s0x**2 + s0z**2)/12.0 + d0x**2 + d0z**2)}"/>
    <xacro:property name="izz" value="${m0*((s0x**2 + s0y**2)/12.0 + d0x**2 + d0y**2)}"/>
    <xacro:property name="ixy" value="${-m0*d0x*d0y}"/>
    <xacro:property name="ixz" value="${-m0*d0x*d0z}"/>
    <xacro:property name="iyz" value="${-m0*d0y*d0z}"/>
    <joint name="${parent}_shaft_to_${name}" type="fixed"><parent link="${parent}_shaft"/><child link="${name}"/><origin xyz="${xyz}" rpy="${rpy}"/></joint>
    <link name="${name}">
      <inertial><origin xyz="${com_x} ${com_y} ${com_z}" rpy="0 0 0"/><mass value="${mass}"/><inertia ixx="${ixx}" ixy="${ixy}" ixz="${ixz}" iyy="${iyy}" iyz="${iyz}" izz="${izz}"/></inertial>
      <visual><origin xyz="${c0x} ${c0y} ${c0z}" rpy="0 0 0"/><geometry><box size="${s0x} ${s0y} ${s0z}"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="${c0x} ${c0y} ${c0z}" rpy="0 0 0"/><geometry><box size="${s0x} ${s0y} ${s0z}"/></geometry></collision>
    </link>
  </xacro:macro>
  <xacro:macro name="link_ny" params="name parent xyz rpy length mount:='' mass_kg:=0">
    <xacro:property name="catalog_id" value="link_ny"/>
    <xacro:property name="catalog_kind" value="attachment"/>
    <xacro:property name="catalog_description" value="Box link 0.15 x 0.15 x l m along -y of the joint frame"/>
    <!-- Box link 0.15 x 0.15 x l m along -y of the joint frame -->
    <xacro:property name="s0x" value="${0.15}"/>
    <xacro:property name="c0x" value="${0.0}"/>
    <xacro:property name="s0y" value="${1.0*length}"/>
    <xacro:property name="c0y" value="${-0.5*length}"/>
    <xacro:property name="s0z" value="${0.15}"/>
    <xacro:property name="c0z" value="${0.0}"/>
    <xacro:property name="v0" value="${s0x*s0y*s0z}"/>
    <xacro:property name="volume" value="${v0}"/>
    <xacro:property name="mass" value="${1000.0*volume}"/>
    <xacro:property name="com_x" value="${(v0*c0x)/volume}"/>
    <xacro:property name="com_y" value="${(v0*c0y)/volume}"/>
    <xacro:property name="com_z" value="${(v0*c0z)/volume}"/>
    <xacro:property name="m0" value="${mass*v0/volume}"/>
    <xacro:property name="d0x" value="${c0x - com_x}"/>
    <xacro:property name="d0y" value="${c0y - com_y}"/>
    <xacro:property name="d0z" value="${c0z - com_z}"/>
    <xacro:property name="ixx" value="${m0*((s0y**2 + s0z**2)/12.0 + d0y**2 + d0z**2)}"/>
    <xacro:property name="iyy" value="${m0*((s0x**2 + s0z**2)/12.0 + d0x**2 + d0z**2)}"/>
    <xacro:property name="izz" value="${m0*((s0x**2 + s0y**2)/12.0 + d0x**2 + d0y**2)}"/>
    <xacro:property name="ixy" value="${-m0*d0x*d0y}"/>
    <xacro:property name="ixz" value="${-m0*d0x*d0z}"/>
    <xacro:property name="iyz" value="${-m0*d0y*d0z}"/>
    <joint name="${parent}_shaft_to_${name}" type="fixed"><parent link="${parent}_shaft"/><child link="${name}"/><origin xyz="${xyz}" rpy="${rpy}"/></joint>
    <link name="${name}">
      <inertial><origin xyz="${com_x} ${com_y} ${com_z}" rpy="0 0 0"/><mass value="${mass}"/><inertia ixx="${ixx}" ixy="${ixy}" ixz="${ixz}" iyy="${iyy}" iyz="${iyz}" izz="${izz}"/></inertial>
      <visual><origin xyz="${c0x} ${c0y} ${c0z}" rpy="0 0 0"/><geometry><box size="${s0x} ${s0y} ${s0z}"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="${c0x} ${c0y} ${c0z}" rpy="0 0 0"/><geometry><box size="${s0x} ${s0y} ${s0z}"/></geometry></collision>
    </link>
  </xacro:macro>
  <!-- assembly: one macro call per part instance, in the order of building -->
  <!-- step 1: base mount axis_z180 at 0.1 -0.2 0.05 m in the world -->
  <xacro:base_axis_z180 name="base" xyz="0.1 -0.2 0.05" mass_kg="0.0"/>
  <!-- step 2: module_1 (joint) on base, carrying joint_1 -->
  <xacro:joint name="module_1" parent="base" joint="joint_1" xyz="0.0 0.0 0.0" rpy="0.0 0.0 3.141592653589793" mass_kg="0.0"/>
  <!-- step 3: attachment_1 (link_nz) on origin of module_1, length 0.527651 m -->
  <xacro:link_nz name="attachment_1" parent="module_1" xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" length="0.5276512574660295" mount="origin" mass_kg="11.872153292985663"/>
  <!-- step 4: module_2 (joint) on the face of attachment_1, connection link_nz/origin/axis_x180, carrying joint_2 -->
  <xacro:joint name="module_2" parent="attachment_1" joint="joint_2" xyz="0.0 0.0 -0.5276512574660295" rpy="-3.141592653589793 -1.5707963267948966 0.0" connection="link_nz/origin/axis_x180" placement="axis_x180" placement_rpy="-3.141592653589793 -1.5707963267948966 0.0" mass_kg="0.0"/>
  <!-- step 5: attachment_2 (link_px) on origin of module_2, length 0.230723 m -->
  <xacro:link_px name="attachment_2" parent="module_2" xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" length="0.2307231807082383" mount="origin" mass_kg="5.191271565935361"/>
  <!-- step 6: module_3 (joint) on the face of attachment_2, connection link_px/origin/axis_y90, carrying joint_3 -->
  <xacro:joint name="module_3" parent="attachment_2" joint="joint_3" xyz="0.2307231807082383 0.0 0.0" rpy="-1.5707963267948966 1.5707963267948966 0.0" connection="link_px/origin/axis_y90" placement="axis_y90" placement_rpy="-1.5707963267948966 1.5707963267948966 0.0" mass_kg="0.0"/>
  <!-- step 7: attachment_3 (link_ny) on origin of module_3, length 0.1386 m -->
  <xacro:link_ny name="attachment_3" parent="module_3" xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" length="0.1385997288592107" mount="origin" mass_kg="3.118493899332241"/>
  <!-- step 8: end effector on the face of attachment_3 -->
  <joint name="attachment_3_to_end_effector" type="fixed"><parent link="attachment_3"/><child link="end_effector"/><origin xyz="0.0 -0.1385997288592107 0.0" rpy="0.0 0.0 0.0"/></joint>
  <link name="end_effector">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.0"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
  </link>
  <!-- payload: a point mass of 0.5 kg at the end effector -->
  <joint name="end_effector_to_payload" type="fixed"><parent link="end_effector"/><child link="payload"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>
  <link name="payload">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.5"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
  </link>
</robot>
