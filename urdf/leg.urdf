<?xml version="1.0"?>
<!-- fesknee seated leg (SPEC §2.3): thigh fixed to the seat and horizontal, revolute knee,
     shank, and the foot on a fixed ankle at 0 deg (perpendicular to the shank, forward).
     Frames: x forward, y left, z up; hip at the origin. The knee axis is -y, so a positive
     knee angle extends the knee (SPEC §1). Inertials are the default subject's nominal
     values (scenes/subjects/s1.toml); fesknee overrides them from the subject file. -->
<robot name="fesknee_leg">
  <link name="thigh">
    <inertial>
      <origin xyz="0.18 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.12"/>
    </inertial>
    <visual>
      <origin xyz="0.21195 0 0"/>
      <geometry><box size="0.4239 0.12 0.12"/></geometry>
    </visual>
  </link>

  <joint name="knee" type="revolute">
    <parent link="thigh"/>
    <child link="shank"/>
    <origin xyz="0.4239 0 0"/>
    <axis xyz="0 -1 0"/>
    <!-- The knee's end stop (rad): 10 deg of hyperextension past full extension (100 deg). A
         leg driven harder stops here, as a knee does, instead of swinging over the top.
         Flexion is left free (-178 deg): the seat stops a real shank, and a stop there changed
         stage 1's search where a candidate swung that far. -->
    <limit lower="-3.1" upper="1.7453" effort="1000" velocity="100"/>
  </joint>

  <link name="shank">
    <inertial>
      <!-- m1 at r1 along the shank; I1 about the COM -->
      <origin xyz="0 0 -0.213"/>
      <mass value="3.42"/>
      <inertia ixx="0.45" ixy="0" ixz="0" iyy="0.45" iyz="0" izz="0.45"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2128"/>
      <geometry><box size="0.09 0.09 0.4256"/></geometry>
    </visual>
  </link>

  <joint name="ankle" type="fixed">
    <parent link="shank"/>
    <child link="foot"/>
    <!-- q2 = shank length -->
    <origin xyz="0 0 -0.4256"/>
  </joint>

  <link name="foot">
    <inertial>
      <!-- m2 at r2 along the foot; own inertia ~0 (SPEC §2.1) -->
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
