<?xml version="1.0"?>
<!-- configurator assembly from catalog actuator_module: base upright; links attachment_1/shaft_a/r270, attachment_2_elbow_110/both_ends/r0, attachment_2_straight_100@both_ends; lengths [m] -, -, - -->
<robot name="actuator_module_3dof" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <material name="base_mount"><color rgba="0.3 0.3 0.3 1"/></material>
  <material name="module"><color rgba="0.15 0.15 0.2 1"/></material>
  <material name="attachment"><color rgba="0.75 0.75 0.8 1"/></material>
  <link name="world"/>
  <!-- parts: one macro per catalog part used -->
  <xacro:macro name="base_upright" params="name xyz mass_kg:=0">
    <xacro:property name="catalog_id" value="upright"/>
    <xacro:property name="catalog_kind" value="base_mount"/>
    <xacro:property name="catalog_description" value="Module stands on a 120 x 120 x 10 mm plate: the shaft is horizontal, the root joint pitches"/>
    <!-- Module stands on a 120 x 120 x 10 mm plate: the shaft is horizontal, the root joint pitches -->
    <joint name="world_to_${name}" type="fixed"><parent link="world"/><child link="${name}"/><origin xyz="${xyz}" rpy="0 0 0"/></joint>
    <link name="${name}">
      <inertial><origin xyz="0.0 0.0 0.005" rpy="0 0 0"/><mass value="0.38880000000000003"/><inertia ixx="0.00046980000000000004" ixy="0.0" ixz="0.0" iyy="0.00046980000000000004" iyz="0.0" izz="0.0009331200000000002"/></inertial>
      <visual><origin xyz="0.0 0.0 0.005" rpy="0 0 0"/><geometry><box size="0.12 0.12 0.01"/></geometry><material name="base_mount"/></visual>
      <collision><origin xyz="0.0 0.0 0.005" rpy="0 0 0"/><geometry><box size="0.12 0.12 0.01"/></geometry></collision>
    </link>
  </xacro:macro>
  <xacro:macro name="actuator_module" params="name parent joint xyz rpy connection:='' placement:='' placement_rpy:='' mass_kg:=0">
    <xacro:property name="catalog_id" value="actuator_module"/>
    <xacro:property name="catalog_kind" value="module"/>
    <xacro:property name="catalog_description" value="Actuator module: T-MOTOR MN2212, self-locking worm 50:1, cycloid 47:1, 10 A EtherCAT driver, encoders, IMU"/>
    <!-- Actuator module: T-MOTOR MN2212, self-locking worm 50:1, cycloid 47:1, 10 A EtherCAT driver, encoders, IMU -->
    <joint name="${parent}_to_${name}" type="fixed"><parent link="${parent}"/><child link="${name}"/><origin xyz="${xyz}" rpy="${rpy}"/></joint>
    <link name="${name}">
      <inertial><origin xyz="0.0 0.0 0.05" rpy="0 0 0"/><mass value="0.45"/><inertia ixx="0.000705" ixy="0.0" ixz="0.0" iyy="0.000705" iyz="0.0" izz="0.00036750000000000004"/></inertial>
      <visual><origin xyz="0.0 0.0 0.0575" rpy="0 0 0"/><geometry><box size="0.07 0.07 0.115"/></geometry><material name="module"/></visual>
      <collision><origin xyz="0.0 0.0 0.0575" rpy="0 0 0"/><geometry><box size="0.07 0.07 0.115"/></geometry></collision>
    </link>
    <joint name="${joint}" type="revolute"><parent link="${name}"/><child link="${name}_shaft"/><origin xyz="0.0 0.0 0.08" rpy="0.0 0.0 0.0"/><axis xyz="0.0 1.0 0.0"/><limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="22.0" velocity="0.5"/></joint>
    <link name="${name}_shaft">
      <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.0"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
    </link>
  </xacro:macro>
  <xacro:macro name="attachment_1" params="name parent xyz rpy mount:='' mass_kg:=0">
    <xacro:property name="catalog_id" value="attachment_1"/>
    <xacro:property name="catalog_kind" value="attachment"/>
    <xacro:property name="catalog_description" value="Attachment 1: a 70 x 70 x 8 mm flange on one shaft end; the next module stands on it, in line with the shaft"/>
    <!-- Attachment 1: a 70 x 70 x 8 mm flange on one shaft end; the next module stands on it, in line with the shaft -->
    <joint name="${parent}_shaft_to_${name}" type="fixed"><parent link="${parent}_shaft"/><child link="${name}"/><origin xyz="${xyz}" rpy="${rpy}"/></joint>
    <link name="${name}">
      <inertial><origin xyz="0.0 0.0 0.004" rpy="0 0 0"/><mass value="0.10584000000000002"/><inertia ixx="4.3782480000000015e-05" ixy="0.0" ixz="0.0" iyy="4.3782480000000015e-05" iyz="0.0" izz="8.643600000000002e-05"/></inertial>
      <visual><origin xyz="0.0 0.0 0.004" rpy="0 0 0"/><geometry><box size="0.07 0.07 0.008"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0 0.0 0.004" rpy="0 0 0"/><geometry><box size="0.07 0.07 0.008"/></geometry></collision>
    </link>
  </xacro:macro>
  <xacro:macro name="attachment_2_elbow_110" params="name parent xyz rpy mount:='' mass_kg:=0">
    <xacro:property name="catalog_id" value="attachment_2_elbow_110"/>
    <xacro:property name="catalog_kind" value="attachment"/>
    <xacro:property name="catalog_description" value="Attachment 2, elbow, 110 mm: a U bracket on both shaft ends whose face turns 90 deg; the next module sits on its side, 110 mm out from the shaft axis"/>
    <!-- Attachment 2, elbow, 110 mm: a U bracket on both shaft ends whose face turns 90 deg; the next module sits on its side, 110 mm out from the shaft axis -->
    <joint name="${parent}_shaft_to_${name}" type="fixed"><parent link="${parent}_shaft"/><child link="${name}"/><origin xyz="${xyz}" rpy="${rpy}"/></joint>
    <link name="${name}">
      <inertial><origin xyz="0.005882352941176469 0.0 0.07563725490196078" rpy="0 0 0"/><mass value="0.24097500000000005"/><inertia ixx="0.0010129421415441175" ixy="0.0" ixz="-4.87091911764706e-05" iyy="0.00086757890625" iyz="0.0" izz="0.0004010830147058824"/></inertial>
      <visual><origin xyz="0.0 0.0375 0.0525" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.175"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0 0.0375 0.0525" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.175"/></geometry></collision>
      <visual><origin xyz="0.0 -0.0375 0.0525" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.175"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0 -0.0375 0.0525" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.175"/></geometry></collision>
      <visual><origin xyz="0.0025 0.0 0.1425" rpy="0 0 0"/><geometry><box size="0.075 0.08 0.005"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0025 0.0 0.1425" rpy="0 0 0"/><geometry><box size="0.075 0.08 0.005"/></geometry></collision>
      <visual><origin xyz="0.0375 0.0 0.1075" rpy="0 0 0"/><geometry><box size="0.005 0.08 0.065"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0375 0.0 0.1075" rpy="0 0 0"/><geometry><box size="0.005 0.08 0.065"/></geometry></collision>
    </link>
  </xacro:macro>
  <xacro:macro name="attachment_2_straight_100" params="name parent xyz rpy mount:='' mass_kg:=0">
    <xacro:property name="catalog_id" value="attachment_2_straight_100"/>
    <xacro:property name="catalog_kind" value="attachment"/>
    <xacro:property name="catalog_description" value="Attachment 2, straight, 100 mm: a U bracket on both shaft ends; the next module stands on its web, 100 mm out from the shaft axis"/>
    <!-- Attachment 2, straight, 100 mm: a U bracket on both shaft ends; the next module stands on its web, 100 mm out from the shaft axis -->
    <joint name="${parent}_shaft_to_${name}" type="fixed"><parent link="${parent}_shaft"/><child link="${name}"/><origin xyz="${xyz}" rpy="${rpy}"/></joint>
    <link name="${name}">
      <inertial><origin xyz="0.0 0.0 0.04588235294117647" rpy="0 0 0"/><mass value="0.16065000000000002"/><inertia ixx="0.0004979686764705884" ixy="0.0" ixz="0.0" iyy="0.0003703936764705883" iyz="0.0" izz="0.00025877250000000006"/></inertial>
      <visual><origin xyz="0.0 0.0375 0.03" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.13"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0 0.0375 0.03" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.13"/></geometry></collision>
      <visual><origin xyz="0.0 -0.0375 0.03" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.13"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0 -0.0375 0.03" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.13"/></geometry></collision>
      <visual><origin xyz="0.0 0.0 0.0975" rpy="0 0 0"/><geometry><box size="0.07 0.08 0.005"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0 0.0 0.0975" rpy="0 0 0"/><geometry><box size="0.07 0.08 0.005"/></geometry></collision>
    </link>
  </xacro:macro>
  <!-- assembly: one macro call per part instance, in the order of building -->
  <!-- step 1: base mount upright at 0.1 -0.2 0.05 m in the world -->
  <xacro:base_upright name="base" xyz="0.1 -0.2 0.05" mass_kg="0.38880000000000003"/>
  <!-- step 2: module_1 (actuator_module) on base, carrying joint_1 -->
  <xacro:actuator_module name="module_1" parent="base" joint="joint_1" xyz="0.0 0.0 0.01" rpy="0.0 0.0 0.0" mass_kg="0.45"/>
  <!-- step 3: attachment_1 (attachment_1) on shaft_a of module_1 -->
  <xacro:attachment_1 name="attachment_1" parent="module_1" xyz="0.0 0.035 0.0" rpy="-1.5707963267948966 0.0 0.0" mount="shaft_a" mass_kg="0.10584000000000002"/>
  <!-- step 4: module_2 (actuator_module) on the face of attachment_1, connection attachment_1/shaft_a/r270, carrying joint_2 -->
  <xacro:actuator_module name="module_2" parent="attachment_1" joint="joint_2" xyz="0.0 0.0 0.008" rpy="0.0 0.0 -1.5707963267948966" connection="attachment_1/shaft_a/r270" placement="r270" placement_rpy="0.0 0.0 -1.5707963267948966" mass_kg="0.45"/>
  <!-- step 5: attachment_2 (attachment_2_elbow_110) on both_ends of module_2 -->
  <xacro:attachment_2_elbow_110 name="attachment_2" parent="module_2" xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" mount="both_ends" mass_kg="0.24097500000000005"/>
  <!-- step 6: module_3 (actuator_module) on the face of attachment_2, connection attachment_2_elbow_110/both_ends/r0, carrying joint_3 -->
  <xacro:actuator_module name="module_3" parent="attachment_2" joint="joint_3" xyz="0.04 0.0 0.11" rpy="0.0 1.5707963267948966 0.0" connection="attachment_2_elbow_110/both_ends/r0" placement="r0" placement_rpy="0.0 0.0 0.0" mass_kg="0.45"/>
  <!-- step 7: attachment_3 (attachment_2_straight_100) on both_ends of module_3 -->
  <xacro:attachment_2_straight_100 name="attachment_3" parent="module_3" xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" mount="both_ends" mass_kg="0.16065000000000002"/>
  <!-- step 8: end effector on the face of attachment_3 -->
  <joint name="attachment_3_to_end_effector" type="fixed"><parent link="attachment_3"/><child link="end_effector"/><origin xyz="0.0 0.0 0.1" rpy="0.0 0.0 0.0"/></joint>
  <link name="end_effector">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.0"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
  </link>
  <!-- payload: a point mass of 0.3 kg at the end effector -->
  <joint name="end_effector_to_payload" type="fixed"><parent link="end_effector"/><child link="payload"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>
  <link name="payload">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.3"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
  </link>
</robot>
