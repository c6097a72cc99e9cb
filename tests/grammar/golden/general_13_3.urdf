<?xml version="1.0" ?>
<!-- configurator assembly from catalog general: base axis_z180; links link_nz/origin/axis_x180, link_px/origin/axis_y90, link_ny@origin; lengths [m] 0.527651, 0.230723, 0.1386 -->
<robot name="general_3dof">
  <material name="base_mount">
    <color rgba="0.3 0.3 0.3 1"/>
  </material>
  <material name="module">
    <color rgba="0.15 0.15 0.2 1"/>
  </material>
  <material name="attachment">
    <color rgba="0.75 0.75 0.8 1"/>
  </material>
  <link name="world"/>
  <!-- R_1: root joint axis along world z, frame turned 180 deg about it: a yaw (vertical axis) root -->
  <joint name="world_to_base" type="fixed">
    <parent link="world"/>
    <child link="base"/>
    <origin rpy="0 0 0" xyz="0.1 -0.2 0.05"/>
  </joint>
  <link name="base">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <!-- A bare revolute joint: the paper's general configuration has no actuator housing -->
  <joint name="base_to_module_1" type="fixed">
    <parent link="base"/>
    <child link="module_1"/>
    <origin rpy="0.0 0.0 3.141592653589793" xyz="0.0 0.0 0.0"/>
  </joint>
  <link name="module_1">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="module_1"/>
    <child link="module_1_shaft"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="5000.0" lower="-1.5707963267948966" upper="1.5707963267948966" velocity="0.5"/>
  </joint>
  <link name="module_1_shaft">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <joint name="module_1_shaft_to_attachment_1" type="fixed">
    <parent link="module_1_shaft"/>
    <child link="attachment_1"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.0"/>
  </joint>
  <link name="attachment_1">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 -0.26382562873301474"/>
      <mass value="11.872153292985663"/>
      <inertia ixx="0.29770992446817407" ixy="-0.0" ixz="-0.0" iyy="0.29770992446817407" iyz="-0.0" izz="0.04452057484869624"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 0.0 -0.26382562873301474"/>
      <geometry>
        <box size="0.15 0.15 0.5276512574660295"/>
      </geometry>
      <material name="attachment"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 0.0 -0.26382562873301474"/>
      <geometry>
        <box size="0.15 0.15 0.5276512574660295"/>
      </geometry>
    </collision>
  </link>
  <!-- A bare revolute joint: the paper's general configuration has no actuator housing -->
  <joint name="attachment_1_to_module_2" type="fixed">
    <parent link="attachment_1"/>
    <child link="module_2"/>
    <origin rpy="-3.141592653589793 -1.5707963267948966 0.0" xyz="0.0 0.0 -0.5276512574660295"/>
  </joint>
  <link name="module_2">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="module_2"/>
    <child link="module_2_shaft"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="5000.0" lower="-1.5707963267948966" upper="1.5707963267948966" velocity="0.5"/>
  </joint>
  <link name="module_2_shaft">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <joint name="module_2_shaft_to_attachment_2" type="fixed">
    <parent link="module_2_shaft"/>
    <child link="attachment_2"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.0"/>
  </joint>
  <link name="attachment_2">
    <inertial>
      <origin rpy="0 0 0" xyz="0.11536159035411915 0.0 0.0"/>
      <mass value="5.191271565935361"/>
      <inertia ixx="0.019467268372257603" ixy="-0.0" ixz="-0.0" iyy="0.032762627973528136" iyz="-0.0" izz="0.032762627973528136"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0.11536159035411915 0.0 0.0"/>
      <geometry>
        <box size="0.2307231807082383 0.15 0.15"/>
      </geometry>
      <material name="attachment"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.11536159035411915 0.0 0.0"/>
      <geometry>
        <box size="0.2307231807082383 0.15 0.15"/>
      </geometry>
    </collision>
  </link>
  <!-- A bare revolute joint: the paper's general configuration has no actuator housing -->
  <joint name="attachment_2_to_module_3" type="fixed">
    <parent link="attachment_2"/>
    <child link="module_3"/>
    <origin rpy="-1.5707963267948966 1.5707963267948966 0.0" xyz="0.2307231807082383 0.0 0.0"/>
  </joint>
  <link name="module_3">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <joint name="joint_3" type="revolute">
    <parent link="module_3"/>
    <child link="module_3_shaft"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="5000.0" lower="-1.5707963267948966" upper="1.5707963267948966" velocity="0.5"/>
  </joint>
  <link name="module_3_shaft">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <joint name="module_3_shaft_to_attachment_3" type="fixed">
    <parent link="module_3_shaft"/>
    <child link="attachment_3"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.0"/>
  </joint>
  <link name="attachment_3">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 -0.06929986442960535 0.0"/>
      <mass value="3.118493899332241"/>
      <inertia ixx="0.010839335117909361" ixy="-0.0" ixz="-0.0" iyy="0.011694352122495904" iyz="-0.0" izz="0.010839335117909361"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 -0.06929986442960535 0.0"/>
      <geometry>
        <box size="0.15 0.1385997288592107 0.15"/>
      </geometry>
      <material name="attachment"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 -0.06929986442960535 0.0"/>
      <geometry>
        <box size="0.15 0.1385997288592107 0.15"/>
      </geometry>
    </collision>
  </link>
  <!-- step 8: end effector on the face of attachment_3 -->
  <joint name="attachment_3_to_end_effector" type="fixed">
    <parent link="attachment_3"/>
    <child link="end_effector"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 -0.1385997288592107 0.0"/>
  </joint>
  <link name="end_effector">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <!-- payload: a point mass of 0.5 kg at the end effector -->
  <joint name="end_effector_to_payload" type="fixed">
    <parent link="end_effector"/>
    <child link="payload"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
  </joint>
  <link name="payload">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
</robot>
