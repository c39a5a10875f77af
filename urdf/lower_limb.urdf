<?xml version="1.0"?>
<!-- fesknee lower limb (issue 12): pelvis, two thighs and two shank-foot segments. Hips and
     knees revolute, ankles fixed (foot perpendicular to the shank, pointing forward).
     Frames: x forward, y left, z up; pelvis at the origin, hips 0.18 m apart. At joint angle 0
     each thigh is horizontal along +x (seated) and each shank hangs along -z from its thigh.
     Every hip and knee axis is -y, so a positive hip angle raises the thigh (hip flexion) and
     a positive knee angle extends the knee (SPEC §1).
     Lengths and inertials are the default subject's (scenes/subjects/s1.toml, de Leva 1996
     for the pelvis and thighs at 80 kg); fesknee scales the segments to the subject's lengths
     and overrides the inertials (thighs: de Leva; shank-foot: the subject's or the model's). -->
<robot name="fesknee_lower_limb">
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="8.94"/>
      <inertia ixx="0.08" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.06"/>
      <geometry><box size="0.16 0.30 0.14"/></geometry>
    </visual>
  </link>

  <joint name="left_hip" type="revolute">
    <parent link="pelvis"/>
    <child link="left_thigh"/>
    <origin xyz="0 0.09 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.1" upper="3.1" effort="1000" velocity="100"/>
  </joint>

  <link name="left_thigh">
    <inertial>
      <origin xyz="0.1736 0 0"/>
      <mass value="11.33"/>
      <inertia ixx="0.0451" ixy="0" ixz="0" iyy="0.2204" iyz="0" izz="0.2204"/>
    </inertial>
    <visual>
      <origin xyz="0.21195 0 0"/>
      <geometry><box size="0.4239 0.12 0.12"/></geometry>
    </visual>
  </link>

  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shank"/>
    <origin xyz="0.4239 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.1" upper="3.1" effort="1000" velocity="100"/>
  </joint>

  <link name="left_shank">
    <inertial>
      <origin xyz="0 0 -0.213"/>
      <mass value="3.42"/>
      <inertia ixx="0.45" ixy="0" ixz="0" iyy="0.45" iyz="0" izz="0.45"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2128"/>
      <geometry><box size="0.09 0.09 0.4256"/></geometry>
    </visual>
  </link>

  <joint name="left_ankle" type="fixed">
    <parent link="left_shank"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -0.4256"/>
  </joint>

  <link name="left_foot">
    <inertial>
      <origin xyz="0.084 0 0"/>
      <mass value="1.06"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.064 0 -0.03"/>
      <geometry><box size="0.168 0.09 0.06"/></geometry>
    </visual>
  </link>

  <joint name="right_hip" type="revolute">
    <parent link="pelvis"/>
    <child link="right_thigh"/>
    <origin xyz="0 -0.09 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.1" upper="3.1" effort="1000" velocity="100"/>
  </joint>

  <link name="right_thigh">
    <inertial>
      <origin xyz="0.1736 0 0"/>
      <mass value="11.33"/>
      <inertia ixx="0.0451" ixy="0" ixz="0" iyy="0.2204" iyz="0" izz="0.2204"/>
    </inertial>
    <visual>
      <origin xyz="0.21195 0 0"/>
      <geometry><box size="0.4239 0.12 0.12"/></geometry>
    </visual>
  </link>

  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shank"/>
    <origin xyz="0.4239 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.1" upper="3.1" effort="1000" velocity="100"/>
  </joint>

  <link name="right_shank">
    <inertial>
      <origin xyz="0 0 -0.213"/>
      <mass value="3.42"/>
      <inertia ixx="0.45" ixy="0" ixz="0" iyy="0.45" iyz="0" izz="0.45"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2128"/>
      <geometry><box size="0.09 0.09 0.4256"/></geometry>
    </visual>
  </link>

  <joint name="right_ankle" type="fixed">
    <parent link="right_shank"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -0.4256"/>
  </joint>

  <link name="right_foot">
    <inertial>
      <origin xyz="0.084 0 0"/>
      <mass value="1.06"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.064 0 -0.03"/>
      <geometry><box size="0.168 0.09 0.06"/></geometry>
    </visual>
  </link>
</robot>
