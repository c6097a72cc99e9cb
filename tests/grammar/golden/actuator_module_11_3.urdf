<?xml version="1.0" ?>
<!-- configurator assembly from catalog actuator_module: base upright; links attachment_1/shaft_a/r270, attachment_2_elbow_110/both_ends/r0, attachment_2_straight_100@both_ends; lengths [m] -, -, - -->
<robot name="actuator_module_3dof">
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
  <!-- Module stands on a 120 x 120 x 10 mm plate: the shaft is horizontal, the root joint pitches -->
  <joint name="world_to_base" type="fixed">
    <parent link="world"/>
    <child link="base"/>
    <origin rpy="0 0 0" xyz="0.1 -0.2 0.05"/>
  </joint>
  <link name="base">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.005"/>
      <mass value="0.38880000000000003"/>
      <inertia ixx="0.00046980000000000004" ixy="0.0" ixz="0.0" iyy="0.00046980000000000004" iyz="0.0" izz="0.0009331200000000002"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.005"/>
      <geometry>
        <box size="0.12 0.12 0.01"/>
      </geometry>
      <material name="base_mount"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.005"/>
      <geometry>
        <box size="0.12 0.12 0.01"/>
      </geometry>
    </collision>
  </link>
  <!-- Actuator module: T-MOTOR MN2212, self-locking worm 50:1, cycloid 47:1, 10 A EtherCAT driver, encoders, IMU -->
  <joint name="base_to_module_1" type="fixed">
    <parent link="base"/>
    <child link="module_1"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.01"/>
  </joint>
  <link name="module_1">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.05"/>
      <mass value="0.45"/>
      <inertia ixx="0.000705" ixy="0.0" ixz="0.0" iyy="0.000705" iyz="0.0" izz="0.00036750000000000004"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0575"/>
      <geometry>
        <box size="0.07 0.07 0.115"/>
      </geometry>
      <material name="module"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0575"/>
      <geometry>
        <box size="0.07 0.07 0.115"/>
      </geometry>
    </collision>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="module_1"/>
    <child link="module_1_shaft"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.08"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="22.0" lower="-1.5707963267948966" upper="1.5707963267948966" velocity="0.5"/>
  </joint>
  <link name="module_1_shaft">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <!-- Attachment 1: a 70 x 70 x 8 mm flange on one shaft end; the next module stands on it, in line with the shaft -->
  <joint name="module_1_shaft_to_attachment_1" type="fixed">
    <parent link="module_1_shaft"/>
    <child link="attachment_1"/>
    <origin rpy="-1.5707963267948966 0.0 0.0" xyz="0.0 0.035 0.0"/>
  </joint>
  <link name="attachment_1">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.004"/>
      <mass value="0.10584000000000002"/>
      <inertia ixx="4.3782480000000015e-05" ixy="0.0" ixz="0.0" iyy="4.3782480000000015e-05" iyz="0.0" izz="8.643600000000002e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.004"/>
      <geometry>
        <box size="0.07 0.07 0.008"/>
      </geometry>
      <material name="attachment"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.004"/>
      <geometry>
        <box size="0.07 0.07 0.008"/>
      </geometry>
    </collision>
  </link>
  <!-- Actuator module: T-MOTOR MN2212, self-locking worm 50:1, cycloid 47:1, 10 A EtherCAT driver, encoders, IMU -->
  <joint name="attachment_1_to_module_2" type="fixed">
    <parent link="attachment_1"/>
    <child link="module_2"/>
    <origin rpy="0.0 0.0 -1.5707963267948966" xyz="0.0 0.0 0.008"/>
  </joint>
  <link name="module_2">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.05"/>
      <mass value="0.45"/>
      <inertia ixx="0.000705" ixy="0.0" ixz="0.0" iyy="0.000705" iyz="0.0" izz="0.00036750000000000004"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0575"/>
      <geometry>
        <box size="0.07 0.07 0.115"/>
      </geometry>
      <material name="module"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0575"/>
      <geometry>
        <box size="0.07 0.07 0.115"/>
      </geometry>
    </collision>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="module_2"/>
    <child link="module_2_shaft"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.08"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="22.0" lower="-1.5707963267948966" upper="1.5707963267948966" velocity="0.5"/>
  </joint>
  <link name="module_2_shaft">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <!-- Attachment 2, elbow, 110 mm: a U bracket on both shaft ends whose face turns 90 deg; the next module sits on its side, 110 mm out from the shaft axis -->
  <joint name="module_2_shaft_to_attachment_2" type="fixed">
    <parent link="module_2_shaft"/>
    <child link="attachment_2"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.0"/>
  </joint>
  <link name="attachment_2">
    <inertial>
      <origin rpy="0 0 0" xyz="0.005882352941176469 0.0 0.07563725490196078"/>
      <mass value="0.24097500000000005"/>
      <inertia ixx="0.0010129421415441175" ixy="0.0" ixz="-4.87091911764706e-05" iyy="0.00086757890625" iyz="0.0" izz="0.0004010830147058824"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 0.0375 0.0525"/>
      <geometry>
        <box size="0.07 0.005 0.175"/>
      </geometry>
      <material name="attachment"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 0.0375 0.0525"/>
      <geometry>
        <box size="0.07 0.005 0.175"/>
      </geometry>
    </collision>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 -0.0375 0.0525"/>
      <geometry>
        <box size="0.07 0.005 0.175"/>
      </geometry>
      <material name="attachment"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 -0.0375 0.0525"/>
      <geometry>
        <box size="0.07 0.005 0.175"/>
      </geometry>
    </collision>
    <visual>
      <origin rpy="0 0 0" xyz="0.0025 0.0 0.1425"/>
      <geometry>
        <box size="0.075 0.08 0.005"/>
      </geometry>
      <material name="attachment"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0025 0.0 0.1425"/>
      <geometry>
        <box size="0.075 0.08 0.005"/>
      </geometry>
    </collision>
    <visual>
      <origin rpy="0 0 0" xyz="0.0375 0.0 0.1075"/>
      <geometry>
        <box size="0.005 0.08 0.065"/>
      </geometry>
      <material name="attachment"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0375 0.0 0.1075"/>
      <geometry>
        <box size="0.005 0.08 0.065"/>
      </geometry>
    </collision>
  </link>
  <!-- Actuator module: T-MOTOR MN2212, self-locking worm 50:1, cycloid 47:1, 10 A EtherCAT driver, encoders, IMU -->
  <joint name="attachment_2_to_module_3" type="fixed">
    <parent link="attachment_2"/>
    <child link="module_3"/>
    <origin rpy="0.0 1.5707963267948966 0.0" xyz="0.04 0.0 0.11"/>
  </joint>
  <link name="module_3">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.05"/>
      <mass value="0.45"/>
      <inertia ixx="0.000705" ixy="0.0" ixz="0.0" iyy="0.000705" iyz="0.0" izz="0.00036750000000000004"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0575"/>
      <geometry>
        <box size="0.07 0.07 0.115"/>
      </geometry>
      <material name="module"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0575"/>
      <geometry>
        <box size="0.07 0.07 0.115"/>
      </geometry>
    </collision>
  </link>
  <joint name="joint_3" type="revolute">
    <parent link="module_3"/>
    <child link="module_3_shaft"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.08"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="22.0" lower="-1.5707963267948966" upper="1.5707963267948966" velocity="0.5"/>
  </joint>
  <link name="module_3_shaft">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <!-- Attachment 2, straight, 100 mm: a U bracket on both shaft ends; the next module stands on its web, 100 mm out from the shaft axis -->
  <joint name="module_3_shaft_to_attachment_3" type="fixed">
    <parent link="module_3_shaft"/>
    <child link="attachment_3"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.0"/>
  </joint>
  <link name="attachment_3">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.04588235294117647"/>
      <mass value="0.16065000000000002"/>
      <inertia ixx="0.0004979686764705884" ixy="0.0" ixz="0.0" iyy="0.0003703936764705883" iyz="0.0" izz="0.00025877250000000006"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 0.0375 0.03"/>
      <geometry>
        <box size="0.07 0.005 0.13"/>
      </geometry>
      <material name="attachment"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 0.0375 0.03"/>
      <geometry>
        <box size="0.07 0.005 0.13"/>
      </geometry>
    </collision>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 -0.0375 0.03"/>
      <geometry>
        <box size="0.07 0.005 0.13"/>
      </geometry>
      <material name="attachment"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 -0.0375 0.03"/>
      <geometry>
        <box size="0.07 0.005 0.13"/>
      </geometry>
    </collision>
    <visual>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0975"/>
      <geometry>
        <box size="0.07 0.08 0.005"/>
      </geometry>
      <material name="attachment"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0975"/>
      <geometry>
        <box size="0.07 0.08 0.005"/>
      </geometry>
    </collision>
  </link>
  <!-- step 8: end effector on the face of attachment_3 -->
  <joint name="attachment_3_to_end_effector" type="fixed">
    <parent link="attachment_3"/>
    <child link="end_effector"/>
    <origin rpy="0.0 0.0 0.0" xyz="0.0 0.0 0.1"/>
  </joint>
  <link name="end_effector">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.0"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
  <!-- payload: a point mass of 0.3 kg at the end effector -->
  <joint name="end_effector_to_payload" type="fixed">
    <parent link="end_effector"/>
    <child link="payload"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
  </joint>
  <link name="payload">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0.0 0.0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
  </link>
</robot>
