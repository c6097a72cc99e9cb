<?xml version="1.0"?>
<!-- configurator assembly from catalog actuator_module: base side; links attachment_1/shaft_b/r180, attachment_2_elbow_160/both_ends/r180, attachment_2_elbow_160/both_ends/r90, attachment_1@shaft_a; lengths [m] -, -, -, - -->
<robot name="actuator_module_4dof" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <material name="base_mount"><color rgba="0.3 0.3 0.3 1"/></material>
  <material name="module"><color rgba="0.15 0.15 0.2 1"/></material>
  <material name="attachment"><color rgba="0.75 0.75 0.8 1"/></material>
  <link name="world"/>
  <!-- parts: one macro per catalog part used -->
  <xacro:macro name="base_side" params="name xyz mass_kg:=0">
    <xacro:property name="catalog_id" value="side"/>
    <xacro:property name="catalog_kind" value="base_mount"/>
    <xacro:property name="catalog_description" value="Module lies on its side against an L bracket: the shaft is vertical, the root joint yaws"/>
    <!-- Module lies on its side against an L bracket: the shaft is vertical, the root joint yaws -->
    <joint name="world_to_${name}" type="fixed"><parent link="world"/><child link="${name}"/><origin xyz="${xyz}" rpy="0 0 0"/></joint>
    <link name="${name}">
      <inertial><origin xyz="0.0 0.023947368421052634 0.03973684210526316" rpy="0 0 0"/><mass value="0.6155999999999999"/><inertia ixx="0.0013468452631578945" ixy="0.0" ixz="0.0" iyy="0.0016404773684210526" iyz="0.0004051705263157895" izz="0.001183807894736842"/></inertial>
      <visual><origin xyz="0.0 0.005 0.065" rpy="0 0 0"/><geometry><box size="0.12 0.01 0.11"/></geometry><material name="base_mount"/></visual>
      <collision><origin xyz="0.0 0.005 0.065" rpy="0 0 0"/><geometry><box size="0.12 0.01 0.11"/></geometry></collision>
      <visual><origin xyz="0.0 0.05 0.005" rpy="0 0 0"/><geometry><box size="0.12 0.08 0.01"/></geometry><material name="base_mount"/></visual>
      <collision><origin xyz="0.0 0.05 0.005" rpy="0 0 0"/><geometry><box size="0.12 0.08 0.01"/></geometry></collision>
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
  <xacro:macro name="attachment_2_elbow_160" params="name parent xyz rpy mount:='' mass_kg:=0">
    <xacro:property name="catalog_id" value="attachment_2_elbow_160"/>
    <xacro:property name="catalog_kind" value="attachment"/>
    <xacro:property name="catalog_description" value="Attachment 2, elbow, 160 mm: a U bracket on both shaft ends whose face turns 90 deg; the next module sits on its side, 160 mm out from the shaft axis"/>
    <!-- Attachment 2, elbow, 160 mm: a U bracket on both shaft ends whose face turns 90 deg; the next module sits on its side, 160 mm out from the shaft axis -->
    <joint name="${parent}_shaft_to_${name}" type="fixed"><parent link="${parent}_shaft"/><child link="${name}"/><origin xyz="${xyz}" rpy="${rpy}"/></joint>
    <link name="${name}">
      <inertial><origin xyz="0.004918032786885245 0.0 0.10340163934426229" rpy="0 0 0"/><mass value="0.28822500000000006"/><inertia ixx="0.0018161049052254103" ixy="0.0" ixz="-8.02281762295082e-05" iyy="0.0016248585937500006" iyz="0.0" izz="0.0004882874385245902"/></inertial>
      <visual><origin xyz="0.0 0.0375 0.0775" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.225"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0 0.0375 0.0775" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.225"/></geometry></collision>
      <visual><origin xyz="0.0 -0.0375 0.0775" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.225"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0 -0.0375 0.0775" rpy="0 0 0"/><geometry><box size="0.07 0.005 0.225"/></geometry></collision>
      <visual><origin xyz="0.0025 0.0 0.1925" rpy="0 0 0"/><geometry><box size="0.075 0.08 0.005"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0025 0.0 0.1925" rpy="0 0 0"/><geometry><box size="0.075 0.08 0.005"/></geometry></collision>
      <visual><origin xyz="0.0375 0.0 0.1575" rpy="0 0 0"/><geometry><box size="0.005 0.08 0.065"/></geometry><material name="attachment"/></visual>
      <collision><origin xyz="0.0375 0.0 0.1575" rpy="0 0 0"/><geometry><box size="0.005 0.08 0.065"/></geometry></collision>
    </link>
  </xacro:macro>
  <!-- assembly: one macro call per part instance, in the order of building -->
  <!-- step 1: base mount side at 0.1 -0.2 0.05 m in the world -->
  <xacro:base_side name="base" xyz="0.1 -0.2 0.05" mass_kg="0.6155999999999999"/>
  <!-- step 2: module_1 (actuator_module) on base, carrying joint_1 -->
  <xacro:actuator_module name="module_1" parent="base" joint="joint_1" xyz="0.0 0.0 0.065" rpy="1.5707963267948966 0.0 0.0" mass_kg="0.45"/>
  <!-- step 3: attachment_1 (attachment_1) on shaft_b of module_1 -->
  <xacro:attachment_1 name="attachment_1" parent="module_1" xyz="0.0 -0.035 0.0" rpy="1.5707963267948966 0.0 0.0" mount="shaft_b" mass_kg="0.10584000000000002"/>
  <!-- step 4: module_2 (actuator_module) on the face of attachment_1, connection attachment_1/shaft_b/r180, carrying joint_2 -->
  <xacro:actuator_module name="module_2" parent="attachment_1" joint="joint_2" xyz="0.0 0.0 0.008" rpy="0.0 0.0 3.141592653589793" connection="attachment_1/shaft_b/r180" placement="r180" placement_rpy="0.0 0.0 3.141592653589793" mass_kg="0.45"/>
  <!-- step 5: attachment_2 (attachment_2_elbow_160) on both_ends of module_2 -->
  <xacro:attachment_2_elbow_160 name="attachment_2" parent="module_2" xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" mount="both_ends" mass_kg="0.28822500000000006"/>
  <!-- step 6: module_3 (actuator_module) on the face of attachment_2, connection attachment_2_elbow_160/both_ends/r180, carrying joint_3 -->
  <xacro:actuator_module name="module_3" parent="attachment_2" joint="joint_3" xyz="0.04 0.0 0.16" rpy="-3.141592653589793 -1.5707963267948966 0.0" connection="attachment_2_elbow_160/both_ends/r180" placement="r180" placement_rpy="0.0 0.0 3.141592653589793" mass_kg="0.45"/>
  <!-- step 7: attachment_3 (attachment_2_elbow_160) on both_ends of module_3 -->
  <xacro:attachment_2_elbow_160 name="attachment_3" parent="module_3" xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" mount="both_ends" mass_kg="0.28822500000000006"/>
  <!-- step 8: module_4 (actuator_module) on the face of attachment_3, connection attachment_2_elbow_160/both_ends/r90, carrying joint_4 -->
  <xacro:actuator_module name="module_4" parent="attachment_3" joint="joint_4" xyz="0.04 0.0 0.16" rpy="1.5707963267948966 0.0 1.5707963267948966" connection="attachment_2_elbow_160/both_ends/r90" placement="r90" placement_rpy="0.0 0.0 1.5707963267948966" mass_kg="0.45"/>
  <!-- step 9: attachment_4 (attachment_1) on shaft_a of module_4 -->
  <xacro:attachment_1 name="attachment_4" parent="module_4" xyz="0.0 0.035 0.0" rpy="-1.5707963267948966 0.0 0.0" mount="shaft_a" mass_kg="0.10584000000000002"/>
  <!-- step 10: end effector on the face of attachment_4 -->
  <joint name="attachment_4_to_end_effector" type="fixed"><parent link="attachment_4"/><child link="end_effector"/><origin xyz="0.0 0.0 0.008" rpy="0.0 0.0 0.0"/></joint>
  <link name="end_effector">
    <inertial><origin xyz="0.0 0.0 0.0" rpy="0 0 0"/><mass value="0.0"/><inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/></inertial>
  </link>
</robot>
