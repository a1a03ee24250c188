<?xml version="1.0"?>
<!--
  DIABLO wheeled bipedal robot (Direct Drive Technology), our own description for Drake.

  Dimensions: Table I of the paper (also in diablo_drake/params.py, which derives limits
  from them). Mass properties: the maker's public description, plus our battery; this file
  is the only place they live (the 2D design model lumps them from the plant, and
  tests/maker_facts.py checks them against the published table). The shapes are simple
  primitives. Units: m, kg, s, rad.

  Frames and conventions (see diablo_drake/params.py):
  * head: the robot frame, x forward, y left, z up; origin at the midpoint of the two hip
    axes, which is also where the IMU sits (frame `imu`).
  * Leg links (hip_link, thigh, shin, coupler, wheel) use the maker's convention: x along
    the link from its proximal joint to its distal one, z along the joint axis, which is
    the robot's +y on BOTH sides. Hence every sagittal joint angle is a right-handed
    rotation about the robot's +y. The hip joints carry the one fixed rotation
    rpy = (-pi/4, pi/2, pi/4), which maps link x to robot -z (down) and link z to robot +y.
  * The in-plane (x, y) mass-property numbers apply to both sides as given; the lateral
    (z) CoM component and the products ixz, iyz mirror on the right side, so that
    "inboard" stays inboard.
  * Zeros: hip = 0 hangs the hip-motor link's arm (and the shin, parallel to it) straight
    down with the head level; knee = 0 puts the thigh in line with the shin; the knee
    points forward, so the knee motor angle is negative, limited to
    [-2.8729 (folded, crawling), -0.5851 (standing, leg length 0.268)].
  * Parallelogram per side: hip axis -> arm pin (L1 = 0.09 along the hip-motor link),
    coupler (L3 = 0.14) -> shin pin (L1 from the knee along the shin) -> knee -> thigh
    (L2 = 0.14) -> hip axis. The loop is cut at the shin pin and closed by a
    drake:ball_constraint (needs a discrete plant with the SAP solver). On the loop
    manifold: knee_passive = -knee, coupler = knee, and the shin's absolute angle is
    pitch + hip.
  * All kinematic frames of a leg lie in the plane of its hip joint (y = +-0.18755);
    the wheel plane is 0.0537 m further out. Visual shapes are offset sideways only
    to read well.

  Contact (point contact): the wheels collide as spheres of radius R = 0.0935 (works
  under AutoDiff; a tyre seen from the side), the four crawling rollers as spheres of
  radius 0.0296, and the head as its box. Friction: rubber tyre on concrete
  mu_static 0.9 / mu_dynamic 0.8 (the terrain carries the same, so the pair is 0.9 / 0.8);
  rollers 0.1 / 0.1 (hard plastic casters; against the terrain Drake's combination
  2 mu1 mu2 / (mu1 + mu2) gives 0.18); head shell 0.5 / 0.4. Point stiffness 1e5 N/m
  (about 1.1 mm tyre deflection standing), Hunt-Crossley dissipation 20 s/m (lagged and
  similar approximations) and relaxation time 0.02 s (SAP approximation), both about
  critical for one wheel's share of the mass.

  Tyre width 0.0575 m, chosen so that the outer faces of the wheels are 0.540 m apart
  (Table I width): 2 (0.18755 + 0.0537 + 0.0575 / 2) = 0.540.
  Head box 0.371 m long (Table I length), top 0.1294 m above the hip axis, so that the
  standing (0.491 m) and creeping (0.260 m) heights of Table I hold.
-->
<robot name="diablo" xmlns:drake="http://drake.mit.edu">
  <material name="shell"><color rgba="0.80 0.82 0.88 1"/></material>
  <material name="motor"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="aluminium"><color rgba="0.65 0.66 0.70 1"/></material>
  <material name="tyre"><color rgba="0.08 0.08 0.08 1"/></material>
  <material name="hub"><color rgba="0.45 0.45 0.48 1"/></material>
  <material name="battery"><color rgba="0.15 0.35 0.20 1"/></material>
  <material name="roller"><color rgba="0.95 0.95 0.95 1"/></material>

  <!-- Head: body, hip-motor stators, IMU. Mass properties [maker]. -->
  <link name="head">
    <inertial>
      <origin xyz="0.020214 0 0.0092665" rpy="0 0 0"/>
      <mass value="11.639"/>
      <inertia ixx="0.071628" ixy="0" ixz="-0.00097471" iyy="0.16274" iyz="0" izz="0.14673"/>
    </inertial>
    <visual name="head_shell">
      <origin xyz="0.02135 0 0.0197" rpy="0 0 0"/>
      <geometry><box size="0.371 0.2 0.2194"/></geometry>
      <material name="shell"/>
    </visual>
    <visual name="left_hip_motor_stator">
      <origin xyz="0 0.126275 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.055" length="0.05255"/></geometry>
      <material name="motor"/>
    </visual>
    <visual name="right_hip_motor_stator">
      <origin xyz="0 -0.126275 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.055" length="0.05255"/></geometry>
      <material name="motor"/>
    </visual>
    <collision name="head_box">
      <origin xyz="0.02135 0 0.0197" rpy="0 0 0"/>
      <geometry><box size="0.371 0.2 0.2194"/></geometry>
      <drake:proximity_properties>
        <drake:mu_static value="0.5"/>
        <drake:mu_dynamic value="0.4"/>
        <drake:point_contact_stiffness value="100000"/>
        <drake:hunt_crossley_dissipation value="20"/>
        <drake:relaxation_time value="0.02"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <frame name="imu" link="head" xyz="0 0 0" rpy="0 0 0"/>

  <!-- Battery and electronics: the 1.617 kg that the maker's links miss against the
       paper's 22.90 kg, centred on the head's CoM (an estimate: 0.20 x 0.12 x 0.06 m uniform box; see the README). -->
  <link name="battery">
    <inertial>
      <origin xyz="0.020214 0 0.0092665" rpy="0 0 0"/>
      <mass value="1.617"/>
      <inertia ixx="0.0024255" ixy="0" ixz="0" iyy="0.0058751" iyz="0" izz="0.0073304"/>
    </inertial>
    <visual name="battery_pack">
      <origin xyz="0.020214 0 0.0092665" rpy="0 0 0"/>
      <geometry><box size="0.2 0.12 0.06"/></geometry>
      <material name="battery"/>
    </visual>
  </link>
  <joint name="battery_weld" type="fixed">
    <parent link="head"/>
    <child link="battery"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="front_left_roller">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.065911"/>
      <inertia ixx="1.7479e-05" ixy="0" ixz="0" iyy="2.8907e-05" iyz="0" izz="1.7479e-05"/>
    </inertial>
    <visual name="front_left_roller_visual">
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.0296" length="0.024"/></geometry>
      <material name="roller"/>
    </visual>
    <collision name="front_left_roller_sphere">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0296"/></geometry>
      <drake:proximity_properties>
        <drake:mu_static value="0.1"/>
        <drake:mu_dynamic value="0.1"/>
        <drake:point_contact_stiffness value="100000"/>
        <drake:hunt_crossley_dissipation value="20"/>
        <drake:relaxation_time value="0.02"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <!-- Passive crawling roller, axle along robot y [maker]. -->
  <joint name="front_left_roller_joint" type="continuous">
    <parent link="head"/>
    <child link="front_left_roller"/>
    <origin xyz="0.1562 0.08775 -0.101" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="front_right_roller">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.065911"/>
      <inertia ixx="1.7479e-05" ixy="0" ixz="0" iyy="2.8907e-05" iyz="0" izz="1.7479e-05"/>
    </inertial>
    <visual name="front_right_roller_visual">
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.0296" length="0.024"/></geometry>
      <material name="roller"/>
    </visual>
    <collision name="front_right_roller_sphere">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0296"/></geometry>
      <drake:proximity_properties>
        <drake:mu_static value="0.1"/>
        <drake:mu_dynamic value="0.1"/>
        <drake:point_contact_stiffness value="100000"/>
        <drake:hunt_crossley_dissipation value="20"/>
        <drake:relaxation_time value="0.02"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <!-- Passive crawling roller, axle along robot y [maker]. -->
  <joint name="front_right_roller_joint" type="continuous">
    <parent link="head"/>
    <child link="front_right_roller"/>
    <origin xyz="0.1562 -0.08775 -0.101" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="rear_left_roller">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.065911"/>
      <inertia ixx="1.7479e-05" ixy="0" ixz="0" iyy="2.8907e-05" iyz="0" izz="1.7479e-05"/>
    </inertial>
    <visual name="rear_left_roller_visual">
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.0296" length="0.024"/></geometry>
      <material name="roller"/>
    </visual>
    <collision name="rear_left_roller_sphere">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0296"/></geometry>
      <drake:proximity_properties>
        <drake:mu_static value="0.1"/>
        <drake:mu_dynamic value="0.1"/>
        <drake:point_contact_stiffness value="100000"/>
        <drake:hunt_crossley_dissipation value="20"/>
        <drake:relaxation_time value="0.02"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <!-- Passive crawling roller, axle along robot y [maker]. -->
  <joint name="rear_left_roller_joint" type="continuous">
    <parent link="head"/>
    <child link="rear_left_roller"/>
    <origin xyz="-0.1135 0.08775 -0.101" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="rear_right_roller">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.065911"/>
      <inertia ixx="1.7479e-05" ixy="0" ixz="0" iyy="2.8907e-05" iyz="0" izz="1.7479e-05"/>
    </inertial>
    <visual name="rear_right_roller_visual">
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.0296" length="0.024"/></geometry>
      <material name="roller"/>
    </visual>
    <collision name="rear_right_roller_sphere">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0296"/></geometry>
      <drake:proximity_properties>
        <drake:mu_static value="0.1"/>
        <drake:mu_dynamic value="0.1"/>
        <drake:point_contact_stiffness value="100000"/>
        <drake:hunt_crossley_dissipation value="20"/>
        <drake:relaxation_time value="0.02"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <!-- Passive crawling roller, axle along robot y [maker]. -->
  <joint name="rear_right_roller_joint" type="continuous">
    <parent link="head"/>
    <child link="rear_right_roller"/>
    <origin xyz="-0.1135 -0.08775 -0.101" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <!-- ===================== Left leg ===================== -->
  <link name="left_hip_link">
    <inertial>
      <origin xyz="0.0012043 0 -0.066749" rpy="0 0 0"/>
      <mass value="1.3837"/>
      <inertia ixx="0.003352" ixy="0" ixz="-6.5913e-05" iyy="0.0034908" iyz="0" izz="0.0034856"/>
    </inertial>
    <visual name="left_knee_motor">
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
      <material name="motor"/>
    </visual>
    <visual name="left_arm">
      <origin xyz="0.045 0 0" rpy="0 0 0"/>
      <geometry><box size="0.12 0.03 0.01"/></geometry>
      <material name="aluminium"/>
    </visual>
  </link>
  <!-- Hip motor: head -> hip-motor link (its arm is L1). Zero: arm straight down. -->
  <joint name="left_hip_joint" type="continuous">
    <parent link="head"/>
    <child link="left_hip_link"/>
    <origin xyz="0 0.18755 0" rpy="-0.7853981633974483 1.5707963267948966 0.7853981633974483"/>
    <axis xyz="0 0 1"/>
    <limit effort="17" velocity="23.04"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="left_thigh">
    <inertial>
      <origin xyz="0.056675 -0.014633 -0.0079998" rpy="0 0 0"/>
      <mass value="0.10382"/>
      <inertia ixx="3.6972e-05" ixy="2.4106e-05" ixz="0" iyy="0.00029278" iyz="0" izz="0.00032532"/>
    </inertial>
    <visual name="left_thigh_bar">
      <origin xyz="0.07 0 0.012" rpy="0 0 0"/>
      <geometry><box size="0.17 0.025 0.008"/></geometry>
      <material name="aluminium"/>
    </visual>
  </link>
  <!-- Knee motor (on the hip axis): hip-motor link -> thigh (L2). -->
  <joint name="left_knee_joint" type="revolute">
    <parent link="left_hip_link"/>
    <child link="left_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8729" upper="-0.5851" effort="17" velocity="23.04"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="left_shin">
    <inertial>
      <origin xyz="0.092381 0 0.012349" rpy="0 0 0"/>
      <mass value="0.18218"/>
      <inertia ixx="4.1372e-05" ixy="0" ixz="-7.3659e-06" iyy="0.00048219" iyz="0" izz="0.00050441"/>
    </inertial>
    <visual name="left_shin_bar">
      <origin xyz="0.07 0 0.024" rpy="0 0 0"/>
      <geometry><box size="0.17 0.025 0.008"/></geometry>
      <material name="aluminium"/>
    </visual>
    <visual name="left_wheel_motor_stator">
      <origin xyz="0.14 0 0.01295" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.02"/></geometry>
      <material name="motor"/>
    </visual>
  </link>
  <!-- Passive knee: thigh -> shin (L4). = -knee. -->
  <joint name="left_knee_passive_joint" type="continuous">
    <parent link="left_thigh"/>
    <child link="left_shin"/>
    <origin xyz="0.14 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.9494"/>
      <inertia ixx="0.0069338" ixy="0" ixz="0" iyy="0.006934" iyz="0" izz="0.012567"/>
    </inertial>
    <visual name="left_tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0935" length="0.0575"/></geometry>
      <material name="tyre"/>
    </visual>
    <visual name="left_hub">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.0615"/></geometry>
      <material name="hub"/>
    </visual>
    <collision name="left_wheel_sphere">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0935"/></geometry>
      <drake:proximity_properties>
        <drake:mu_static value="0.9"/>
        <drake:mu_dynamic value="0.8"/>
        <drake:point_contact_stiffness value="100000"/>
        <drake:hunt_crossley_dissipation value="20"/>
        <drake:relaxation_time value="0.02"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <!-- Wheel motor: shin -> wheel, wheel plane 0.0537 m outboard. -->
  <joint name="left_wheel_joint" type="continuous">
    <parent link="left_shin"/>
    <child link="left_wheel"/>
    <origin xyz="0.14 0 0.0537" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="17" velocity="23.04"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="left_coupler">
    <inertial>
      <origin xyz="0.072113 0.016825 -0.008" rpy="0 0 0"/>
      <mass value="0.071103"/>
      <inertia ixx="1.6657e-05" ixy="-5.5246e-06" ixz="0" iyy="0.00017966" iyz="0" izz="0.00019328"/>
    </inertial>
    <visual name="left_coupler_bar">
      <origin xyz="0.07 0 0" rpy="0 0 0"/>
      <geometry><box size="0.16 0.018 0.006"/></geometry>
      <material name="aluminium"/>
    </visual>
  </link>
  <!-- Passive coupler (L3) on the arm's pin. = knee. -->
  <joint name="left_coupler_joint" type="continuous">
    <parent link="left_hip_link"/>
    <child link="left_coupler"/>
    <origin xyz="0.09 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <!-- Left parallelogram closure: coupler's far pin on the shin, L1 from the knee. -->
  <drake:ball_constraint>
    <drake:ball_constraint_body_A name="left_coupler"/>
    <drake:ball_constraint_p_AP value="0.14 0 0"/>
    <drake:ball_constraint_body_B name="left_shin"/>
    <drake:ball_constraint_p_BQ value="0.09 0 0"/>
  </drake:ball_constraint>

  <!-- ===================== Right leg ===================== -->
  <link name="right_hip_link">
    <inertial>
      <origin xyz="0.0012043 0 0.066749" rpy="0 0 0"/>
      <mass value="1.3837"/>
      <inertia ixx="0.003352" ixy="0" ixz="6.5913e-05" iyy="0.0034908" iyz="0" izz="0.0034856"/>
    </inertial>
    <visual name="right_knee_motor">
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
      <material name="motor"/>
    </visual>
    <visual name="right_arm">
      <origin xyz="0.045 0 0" rpy="0 0 0"/>
      <geometry><box size="0.12 0.03 0.01"/></geometry>
      <material name="aluminium"/>
    </visual>
  </link>
  <!-- Hip motor: head -> hip-motor link (its arm is L1). Zero: arm straight down. -->
  <joint name="right_hip_joint" type="continuous">
    <parent link="head"/>
    <child link="right_hip_link"/>
    <origin xyz="0 -0.18755 0" rpy="-0.7853981633974483 1.5707963267948966 0.7853981633974483"/>
    <axis xyz="0 0 1"/>
    <limit effort="17" velocity="23.04"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="right_thigh">
    <inertial>
      <origin xyz="0.056675 -0.014633 0.0079998" rpy="0 0 0"/>
      <mass value="0.10382"/>
      <inertia ixx="3.6972e-05" ixy="2.4106e-05" ixz="0" iyy="0.00029278" iyz="0" izz="0.00032532"/>
    </inertial>
    <visual name="right_thigh_bar">
      <origin xyz="0.07 0 -0.012" rpy="0 0 0"/>
      <geometry><box size="0.17 0.025 0.008"/></geometry>
      <material name="aluminium"/>
    </visual>
  </link>
  <!-- Knee motor (on the hip axis): hip-motor link -> thigh (L2). -->
  <joint name="right_knee_joint" type="revolute">
    <parent link="right_hip_link"/>
    <child link="right_thigh"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8729" upper="-0.5851" effort="17" velocity="23.04"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="right_shin">
    <inertial>
      <origin xyz="0.092381 0 -0.012349" rpy="0 0 0"/>
      <mass value="0.18218"/>
      <inertia ixx="4.1372e-05" ixy="0" ixz="7.3659e-06" iyy="0.00048219" iyz="0" izz="0.00050441"/>
    </inertial>
    <visual name="right_shin_bar">
      <origin xyz="0.07 0 -0.024" rpy="0 0 0"/>
      <geometry><box size="0.17 0.025 0.008"/></geometry>
      <material name="aluminium"/>
    </visual>
    <visual name="right_wheel_motor_stator">
      <origin xyz="0.14 0 -0.01295" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.02"/></geometry>
      <material name="motor"/>
    </visual>
  </link>
  <!-- Passive knee: thigh -> shin (L4). = -knee. -->
  <joint name="right_knee_passive_joint" type="continuous">
    <parent link="right_thigh"/>
    <child link="right_shin"/>
    <origin xyz="0.14 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.9494"/>
      <inertia ixx="0.0069338" ixy="0" ixz="0" iyy="0.006934" iyz="0" izz="0.012567"/>
    </inertial>
    <visual name="right_tyre">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0935" length="0.0575"/></geometry>
      <material name="tyre"/>
    </visual>
    <visual name="right_hub">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.0615"/></geometry>
      <material name="hub"/>
    </visual>
    <collision name="right_wheel_sphere">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.0935"/></geometry>
      <drake:proximity_properties>
        <drake:mu_static value="0.9"/>
        <drake:mu_dynamic value="0.8"/>
        <drake:point_contact_stiffness value="100000"/>
        <drake:hunt_crossley_dissipation value="20"/>
        <drake:relaxation_time value="0.02"/>
      </drake:proximity_properties>
    </collision>
  </link>
  <!-- Wheel motor: shin -> wheel, wheel plane 0.0537 m outboard. -->
  <joint name="right_wheel_joint" type="continuous">
    <parent link="right_shin"/>
    <child link="right_wheel"/>
    <origin xyz="0.14 0 -0.0537" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="17" velocity="23.04"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="right_coupler">
    <inertial>
      <origin xyz="0.072113 0.016825 0.008" rpy="0 0 0"/>
      <mass value="0.071103"/>
      <inertia ixx="1.6657e-05" ixy="-5.5246e-06" ixz="0" iyy="0.00017966" iyz="0" izz="0.00019328"/>
    </inertial>
    <visual name="right_coupler_bar">
      <origin xyz="0.07 0 0" rpy="0 0 0"/>
      <geometry><box size="0.16 0.018 0.006"/></geometry>
      <material name="aluminium"/>
    </visual>
  </link>
  <!-- Passive coupler (L3) on the arm's pin. = knee. -->
  <joint name="right_coupler_joint" type="continuous">
    <parent link="right_hip_link"/>
    <child link="right_coupler"/>
    <origin xyz="0.09 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <!-- Right parallelogram closure: coupler's far pin on the shin, L1 from the knee. -->
  <drake:ball_constraint>
    <drake:ball_constraint_body_A name="right_coupler"/>
    <drake:ball_constraint_p_AP value="0.14 0 0"/>
    <drake:ball_constraint_body_B name="right_shin"/>
    <drake:ball_constraint_p_BQ value="0.09 0 0"/>
  </drake:ball_constraint>

  <!-- Six M1502D direct-drive motors [T2]: stall torque 17 N m, no gearbox. -->
  <transmission name="left_hip_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_hip_joint"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="left_hip"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="left_knee_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_knee_joint"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="left_knee"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="left_wheel_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_wheel_joint"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="left_wheel"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="right_hip_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="right_hip_joint"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="right_hip"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="right_knee_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="right_knee_joint"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="right_knee"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <transmission name="right_wheel_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="right_wheel_joint"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="right_wheel"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
</robot>
