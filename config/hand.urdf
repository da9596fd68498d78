<?xml version="1.0"?>
<!--
  The four-fingered hand of "Synthesis of Stable Grasp by Four-Fingered Robot Hand for
  Pick-and-Place of Assembling Parts" (section 2.1), for ffhand.

  Units are those of URDF: metres, radians, kilograms, newtons, N*m. ffkin converts lengths to
  millimetres when it loads this file.

  Names (DESIGN.md): root link `hand` is the hand frame Sigma_h. Per finger i = 0..3:
  `finger<i>_base` is Sigma_i0, the frame of eq. (1); joints `finger<i>_q<k>`; the link
  `finger<i>_pad` has the origin and axes of the 5th frame of eq. (1) (X5 along the finger,
  Z5 the outward normal of the urethane pad).

  Chain of every finger (ffkin checks exactly this structure and refuses any other):
    q1  prismatic, axis +Z, origin 0                     (fingers 0 and 1 only; ball screw)
    q2  revolute,  axis -Y, origin (0, Z12, 0)
    q3  revolute,  axis -Z, origin 0
    q4  revolute,  axis -Z, origin (Y34, X34, 0)
    q5  prismatic, axis +X of the pad frame, origin (Y45, X45, -Z45), rpy = the pad rotation
  With these frames the product of the joint transforms is exactly eq. (1):
    p = (0, Z12, q1) + Ry(-q2) * (a, h, -Z45),
    a = X34 s3 + Y34 c3 + (X45 + q5) s34 + Y45 c34,   h = X34 c3 - Y34 s3 + (X45 + q5) c34 - Y45 s34.
  Links 3 and 4 therefore carry the paper's (X, Y) offsets as (y, x) in their own frames.

  Fingers 0 and 2 are one type (Y34 = +24, Y45 = -24 mm, Z5 = -X of link 4); fingers 1 and 3
  are their mirror images (Y34 = -24, Y45 = +24 mm, Z5 = +X of link 4, mirrored q2 and q4
  limits) - exactly the x-mirror of fingers 0/2 with q2, q3, q4 negated (PAPER-NOTES).

  Joint limits (section 2.1, PAPER-NOTES item 7): q1 0..110 mm (fingers 0, 1), q2 -26..90 deg
  (0, 2) / -90..26 deg (1, 3), q4 -94..139 deg (0, 2) / -139..94 deg (1, 3), q5 -54..0 mm.
  The coupled limit |q3 + q4| <= pi/2 cannot be said in URDF: it lives in ffkin
  (`FingerLimits::q34_abs_max`, checked by `Finger::within_limits` and the IK). The paper prints
  no limit for q3 alone: the q3 limits below are the ones implied by |q3 + q4| <= pi/2 and the
  q4 limits, so they add no constraint of their own.

  Efforts (PAPER-NOTES item 10): the actuators' maximum torques 1.4 N*m (RSF-5A, joints 1-4) and
  0.3 N*m (RSF-3A, joint 5) times the gear ratios: q2 1.4*2 = 2.8 N*m,
  q3 1.4 * 4 * 2 motors = 11.2 N*m, q4 1.4*4 = 5.6 N*m. q1: ball screw of 1 mm pitch,
  2*pi*1.4 N*m / 1 mm = 8796 N (ideal screw efficiency). q5: rack and pinion 1:4; the paper prints
  no pinion radius, so the force limit of q5 is a configuration value: the default 120 N here
  assumes a 10 mm pinion radius (0.3 N*m * 4 / 0.010 m). Override it here or in the daemon's
  configuration.

  Velocity limits are not printed in the paper; the values below are estimates for the
  controller's and the simulator's speed limits.

  Masses and centres of mass (section 2.1): links 3-5 from the paper, m3 = 0.408, m4 = 0.073,
  m5 = 0.081 kg; (X3c, Y3c) = (22, +-10.5) mm, (X4c, Y4c) = (29.7, +-5.9) mm in the paper's 3rd
  and 4th frames - (y, x) here, see above - and X5c = -124 mm along X5. Their z and their inertia
  tensors are not printed: z = 0 (the plane of joints 3 and 4) and box estimates. Links 1 and 2
  have no printed mass: the values are estimates (simulators refuse a moving link without mass),
  with the centre of mass of link 2 on the q2 axis.

  RECONSTRUCTED BASE LAYOUT (Fig. 5 is missing from the paper; PAPER-NOTES "Reconstructed hand
  layout"). Parameters, named here and used in the `finger<i>_mount` joints below:
    base_half_spacing_x = 0.088 m   fingers 0 and 3 at x = +88 mm, fingers 1 and 2 at x = -88 mm
                                    (L1 = 176 mm between fingers 0 and 1)
    base_z_front        = 0.075 m   z of the base frames of fingers 0 and 1 at q_i1 = 0
    base_z_rear         = -0.008 m  z of the base frames of fingers 2 and 3
    (base spacing along Z at q_i1 = 0: 83 mm. The paper's L2 = 48..158 mm between fingers 0 and
     3 spans exactly the 110 mm of q_i1; taken as the distance between the base frames it makes
     Example 3's contacts unreachable, so 48 mm is read as the clearance between the finger
     housings and the spacing is this named parameter.)
  Base frames of fingers 0 and 1 are parallel to Sigma_h; fingers 2 and 3 are rotated 180 deg
  about Y_h. Fingers point along +Y_h; q_i1 moves fingers 0 and 1 along +Z_h.

  GEOMETRY (for viewers and other simulators; ffkin's closed forms ignore it). Every link has a
  <visual> and a <collision> primitive with the link dimensions of section 2.1: the palm, the
  ball-screw rail and slider of fingers 0 and 1 (the housing of fingers 2 and 3), the knuckle
  of q2/q3 (a cylinder), the proximal link from q3 to q4 (Y34, X34) and the distal link from
  q4 to the pad (X45 = 220 mm). The distal box stays 6 mm behind the pad plane and ends at
  150 mm, short of the pad at its most retracted (q5 = -54 mm puts the pad's back edge at
  156 mm): the pad slides out of it on the rack of q5, so that a finger tilted by up to theta_bar
  against a part (eq. 2) touches it with the pad alone.
  The urethane pad is the box <collision name="finger<i>_pad_box"> of finger<i>_pad: 20 x 12 mm along X5, Y5
  and 5 mm thick, its outer face the plane Z5 = 0 of the 5th frame (the contact point and
  normal of eq. (1)-(2)). It is the one source of the pad's size: ffkin reads it
  (`Finger::pad`) and checks that the face lies on Z5 = 0, and ffsim samples the pad over it.
  The rack of q5 is drawn (visual) but collides with nothing.
-->
<robot name="ffhand_four_fingered_hand">
  <material name="link"><color rgba="0.62 0.64 0.68 1"/></material>
  <material name="urethane"><color rgba="0.95 0.55 0.1 1"/></material>
  <link name="hand">
    <inertial>
      <origin xyz="0 0.03 0.035" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.006" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.006"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.015 0.085" rpy="0 0 0"/>
      <geometry><box size="0.24 0.03 0.23"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="palm">
      <origin xyz="0 -0.015 0.085" rpy="0 0 0"/>
      <geometry><box size="0.24 0.03 0.23"/></geometry>
    </collision>
  </link>

  <!-- ===================== finger 0 (standard type) ===================== -->
  <link name="finger0_base">
    <visual>
      <origin xyz="0 0.01 0.055" rpy="0 0 0"/>
      <geometry><box size="0.03 0.02 0.15"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger0_rail">
      <origin xyz="0 0.01 0.055" rpy="0 0 0"/>
      <geometry><box size="0.03 0.02 0.15"/></geometry>
    </collision>
  </link>
  <joint name="finger0_mount" type="fixed">
    <!-- reconstructed layout: x = +base_half_spacing_x, z = base_z_front -->
    <origin xyz="0.088 0 0.075" rpy="0 0 0"/>
    <parent link="hand"/>
    <child link="finger0_base"/>
  </joint>
  <link name="finger0_link1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="4e-05" ixy="0" ixz="0" iyy="4e-05" iyz="0" izz="4e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0.036 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.044 0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger0_slider">
      <origin xyz="0 0.036 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.044 0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger0_q1" type="prismatic">
    <!-- ball screw, 1 mm pitch: 2*pi*1.4 N*m / 1 mm = 8796 N -->
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="finger0_base"/>
    <child link="finger0_link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.110" effort="8796" velocity="0.010"/>
  </joint>
  <link name="finger0_link2">
    <inertial>
      <origin xyz="0 0.01 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="3.2e-05" ixy="0" ixz="0" iyy="3.2e-05" iyz="0" izz="3.2e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.015" length="0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger0_knuckle">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.015" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger0_q2" type="revolute">
    <!-- Z12 = 62 mm; gear 1:2, 1.4 N*m * 2 = 2.8 N*m -->
    <origin xyz="0 0.062 0" rpy="0 0 0"/>
    <parent link="finger0_link1"/>
    <child link="finger0_link2"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.4537856055185257" upper="1.5707963267948966" effort="2.8" velocity="3.0"/>
  </joint>
  <link name="finger0_link3">
    <!-- paper (X3c, Y3c) = (22, +10.5) mm in its 3rd frame = (y, x) here -->
    <inertial>
      <origin xyz="0.0105 0.022 0" rpy="0 0 0"/>
      <mass value="0.408"/>
      <inertia ixx="0.000159" ixy="0" ixz="0" iyy="6.1e-05" iyz="0" izz="0.000159"/>
    </inertial>
    <visual>
      <origin xyz="0.012 0.03075 0" rpy="0 0 0"/>
      <geometry><box size="0.044 0.0815 0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger0_proximal">
      <origin xyz="0.012 0.03075 0" rpy="0 0 0"/>
      <geometry><box size="0.044 0.0815 0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger0_q3" type="revolute">
    <!-- gear 1:4, two motors: 1.4 N*m * 4 * 2 = 11.2 N*m; limits implied by |q3+q4| <= pi/2 and q4 -->
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="finger0_link2"/>
    <child link="finger0_link3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.9968039870670147" upper="3.2114058236695664" effort="11.2" velocity="1.5"/>
  </joint>
  <link name="finger0_link4">
    <!-- paper (X4c, Y4c) = (29.7, +5.9) mm in its 4th frame = (y, x) here -->
    <inertial>
      <origin xyz="0.0059 0.0297 0" rpy="0 0 0"/>
      <mass value="0.073"/>
      <inertia ixx="1.2e-05" ixy="0" ixz="0" iyy="4.9e-06" iyz="0" izz="1.2e-05"/>
    </inertial>
    <visual>
      <origin xyz="-0.003 0.0675 0.004" rpy="0 0 0"/>
      <geometry><box size="0.03 0.165 0.032"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger0_distal">
      <origin xyz="-0.003 0.0675 0.004" rpy="0 0 0"/>
      <geometry><box size="0.03 0.165 0.032"/></geometry>
    </collision>
  </link>
  <joint name="finger0_q4" type="revolute">
    <!-- (Y34, X34) = (+24, 61.5) mm; gear 1:4, 1.4 N*m * 4 = 5.6 N*m -->
    <origin xyz="0.024 0.0615 0" rpy="0 0 0"/>
    <parent link="finger0_link3"/>
    <child link="finger0_link4"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.6406094968746698" upper="2.426007660272118" effort="5.6" velocity="1.5"/>
  </joint>
  <link name="finger0_pad">
    <!-- the 5th frame; X5c = -124 mm along X5 -->
    <inertial>
      <origin xyz="-0.124 0 0" rpy="0 0 0"/>
      <mass value="0.081"/>
      <inertia ixx="3.4e-06" ixy="0" ixz="0" iyy="0.00042" iyz="0" izz="0.00042"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0025" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.005"/></geometry>
      <material name="urethane"/>
    </visual>
    <collision name="finger0_pad_box">
      <origin xyz="0 0 -0.0025" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.005"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.085 0 -0.008" rpy="0 0 0"/>
      <geometry><box size="0.15 0.008 0.006"/></geometry>
      <material name="link"/>
    </visual>
  </link>
  <joint name="finger0_q5" type="prismatic">
    <!-- (Y45, X45, -Z45) = (-24, 220, +13.9) mm; Z5 = -X of link 4 (fingers 0 and 2).
         Rack and pinion 1:4: 0.3 N*m * 4 / 10 mm (assumed pinion radius) = 120 N -->
    <origin xyz="-0.024 0.220 0.0139" rpy="-1.5707963267948966 0 1.5707963267948966"/>
    <parent link="finger0_link4"/>
    <child link="finger0_pad"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.054" upper="0.0" effort="120" velocity="0.05"/>
  </joint>

  <!-- ===================== finger 1 (mirrored type) ===================== -->
  <link name="finger1_base">
    <visual>
      <origin xyz="0 0.01 0.055" rpy="0 0 0"/>
      <geometry><box size="0.03 0.02 0.15"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger1_rail">
      <origin xyz="0 0.01 0.055" rpy="0 0 0"/>
      <geometry><box size="0.03 0.02 0.15"/></geometry>
    </collision>
  </link>
  <joint name="finger1_mount" type="fixed">
    <!-- reconstructed layout: x = -base_half_spacing_x, z = base_z_front -->
    <origin xyz="-0.088 0 0.075" rpy="0 0 0"/>
    <parent link="hand"/>
    <child link="finger1_base"/>
  </joint>
  <link name="finger1_link1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="4e-05" ixy="0" ixz="0" iyy="4e-05" iyz="0" izz="4e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0.036 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.044 0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger1_slider">
      <origin xyz="0 0.036 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.044 0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger1_q1" type="prismatic">
    <!-- ball screw, 1 mm pitch: 2*pi*1.4 N*m / 1 mm = 8796 N -->
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="finger1_base"/>
    <child link="finger1_link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.110" effort="8796" velocity="0.010"/>
  </joint>
  <link name="finger1_link2">
    <inertial>
      <origin xyz="0 0.01 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="3.2e-05" ixy="0" ixz="0" iyy="3.2e-05" iyz="0" izz="3.2e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.015" length="0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger1_knuckle">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.015" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger1_q2" type="revolute">
    <!-- Z12 = 62 mm; gear 1:2, 1.4 N*m * 2 = 2.8 N*m -->
    <origin xyz="0 0.062 0" rpy="0 0 0"/>
    <parent link="finger1_link1"/>
    <child link="finger1_link2"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5707963267948966" upper="0.4537856055185257" effort="2.8" velocity="3.0"/>
  </joint>
  <link name="finger1_link3">
    <!-- paper (X3c, Y3c) = (22, -10.5) mm in its 3rd frame = (y, x) here -->
    <inertial>
      <origin xyz="-0.0105 0.022 0" rpy="0 0 0"/>
      <mass value="0.408"/>
      <inertia ixx="0.000159" ixy="0" ixz="0" iyy="6.1e-05" iyz="0" izz="0.000159"/>
    </inertial>
    <visual>
      <origin xyz="-0.012 0.03075 0" rpy="0 0 0"/>
      <geometry><box size="0.044 0.0815 0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger1_proximal">
      <origin xyz="-0.012 0.03075 0" rpy="0 0 0"/>
      <geometry><box size="0.044 0.0815 0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger1_q3" type="revolute">
    <!-- gear 1:4, two motors: 1.4 N*m * 4 * 2 = 11.2 N*m; limits implied by |q3+q4| <= pi/2 and q4 -->
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="finger1_link2"/>
    <child link="finger1_link3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.2114058236695664" upper="3.9968039870670147" effort="11.2" velocity="1.5"/>
  </joint>
  <link name="finger1_link4">
    <!-- paper (X4c, Y4c) = (29.7, -5.9) mm in its 4th frame = (y, x) here -->
    <inertial>
      <origin xyz="-0.0059 0.0297 0" rpy="0 0 0"/>
      <mass value="0.073"/>
      <inertia ixx="1.2e-05" ixy="0" ixz="0" iyy="4.9e-06" iyz="0" izz="1.2e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.003 0.0675 0.004" rpy="0 0 0"/>
      <geometry><box size="0.03 0.165 0.032"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger1_distal">
      <origin xyz="0.003 0.0675 0.004" rpy="0 0 0"/>
      <geometry><box size="0.03 0.165 0.032"/></geometry>
    </collision>
  </link>
  <joint name="finger1_q4" type="revolute">
    <!-- (Y34, X34) = (-24, 61.5) mm; gear 1:4, 1.4 N*m * 4 = 5.6 N*m -->
    <origin xyz="-0.024 0.0615 0" rpy="0 0 0"/>
    <parent link="finger1_link3"/>
    <child link="finger1_link4"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.426007660272118" upper="1.6406094968746698" effort="5.6" velocity="1.5"/>
  </joint>
  <link name="finger1_pad">
    <!-- the 5th frame; X5c = -124 mm along X5 -->
    <inertial>
      <origin xyz="-0.124 0 0" rpy="0 0 0"/>
      <mass value="0.081"/>
      <inertia ixx="3.4e-06" ixy="0" ixz="0" iyy="0.00042" iyz="0" izz="0.00042"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0025" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.005"/></geometry>
      <material name="urethane"/>
    </visual>
    <collision name="finger1_pad_box">
      <origin xyz="0 0 -0.0025" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.005"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.085 0 -0.008" rpy="0 0 0"/>
      <geometry><box size="0.15 0.008 0.006"/></geometry>
      <material name="link"/>
    </visual>
  </link>
  <joint name="finger1_q5" type="prismatic">
    <!-- (Y45, X45, -Z45) = (+24, 220, +13.9) mm; Z5 = +X of link 4 (fingers 1 and 3, mirrored).
         Rack and pinion 1:4: 0.3 N*m * 4 / 10 mm (assumed pinion radius) = 120 N -->
    <origin xyz="0.024 0.220 0.0139" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <parent link="finger1_link4"/>
    <child link="finger1_pad"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.054" upper="0.0" effort="120" velocity="0.05"/>
  </joint>

  <!-- ===================== finger 2 (standard type) ===================== -->
  <link name="finger2_base">
    <visual>
      <origin xyz="0 0.031 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.062 0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger2_housing">
      <origin xyz="0 0.031 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.062 0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger2_mount" type="fixed">
    <!-- reconstructed layout: x = -base_half_spacing_x, z = base_z_rear, rotated 180 deg about Y_h -->
    <origin xyz="-0.088 0 -0.008" rpy="0 3.141592653589793 0"/>
    <parent link="hand"/>
    <child link="finger2_base"/>
  </joint>
  <link name="finger2_link2">
    <inertial>
      <origin xyz="0 0.01 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="3.2e-05" ixy="0" ixz="0" iyy="3.2e-05" iyz="0" izz="3.2e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.015" length="0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger2_knuckle">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.015" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger2_q2" type="revolute">
    <!-- Z12 = 62 mm; gear 1:2, 1.4 N*m * 2 = 2.8 N*m -->
    <origin xyz="0 0.062 0" rpy="0 0 0"/>
    <parent link="finger2_base"/>
    <child link="finger2_link2"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.4537856055185257" upper="1.5707963267948966" effort="2.8" velocity="3.0"/>
  </joint>
  <link name="finger2_link3">
    <!-- paper (X3c, Y3c) = (22, +10.5) mm in its 3rd frame = (y, x) here -->
    <inertial>
      <origin xyz="0.0105 0.022 0" rpy="0 0 0"/>
      <mass value="0.408"/>
      <inertia ixx="0.000159" ixy="0" ixz="0" iyy="6.1e-05" iyz="0" izz="0.000159"/>
    </inertial>
    <visual>
      <origin xyz="0.012 0.03075 0" rpy="0 0 0"/>
      <geometry><box size="0.044 0.0815 0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger2_proximal">
      <origin xyz="0.012 0.03075 0" rpy="0 0 0"/>
      <geometry><box size="0.044 0.0815 0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger2_q3" type="revolute">
    <!-- gear 1:4, two motors: 1.4 N*m * 4 * 2 = 11.2 N*m; limits implied by |q3+q4| <= pi/2 and q4 -->
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="finger2_link2"/>
    <child link="finger2_link3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.9968039870670147" upper="3.2114058236695664" effort="11.2" velocity="1.5"/>
  </joint>
  <link name="finger2_link4">
    <!-- paper (X4c, Y4c) = (29.7, +5.9) mm in its 4th frame = (y, x) here -->
    <inertial>
      <origin xyz="0.0059 0.0297 0" rpy="0 0 0"/>
      <mass value="0.073"/>
      <inertia ixx="1.2e-05" ixy="0" ixz="0" iyy="4.9e-06" iyz="0" izz="1.2e-05"/>
    </inertial>
    <visual>
      <origin xyz="-0.003 0.0675 0.004" rpy="0 0 0"/>
      <geometry><box size="0.03 0.165 0.032"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger2_distal">
      <origin xyz="-0.003 0.0675 0.004" rpy="0 0 0"/>
      <geometry><box size="0.03 0.165 0.032"/></geometry>
    </collision>
  </link>
  <joint name="finger2_q4" type="revolute">
    <!-- (Y34, X34) = (+24, 61.5) mm; gear 1:4, 1.4 N*m * 4 = 5.6 N*m -->
    <origin xyz="0.024 0.0615 0" rpy="0 0 0"/>
    <parent link="finger2_link3"/>
    <child link="finger2_link4"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.6406094968746698" upper="2.426007660272118" effort="5.6" velocity="1.5"/>
  </joint>
  <link name="finger2_pad">
    <!-- the 5th frame; X5c = -124 mm along X5 -->
    <inertial>
      <origin xyz="-0.124 0 0" rpy="0 0 0"/>
      <mass value="0.081"/>
      <inertia ixx="3.4e-06" ixy="0" ixz="0" iyy="0.00042" iyz="0" izz="0.00042"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0025" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.005"/></geometry>
      <material name="urethane"/>
    </visual>
    <collision name="finger2_pad_box">
      <origin xyz="0 0 -0.0025" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.005"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.085 0 -0.008" rpy="0 0 0"/>
      <geometry><box size="0.15 0.008 0.006"/></geometry>
      <material name="link"/>
    </visual>
  </link>
  <joint name="finger2_q5" type="prismatic">
    <!-- (Y45, X45, -Z45) = (-24, 220, +13.9) mm; Z5 = -X of link 4 (fingers 0 and 2).
         Rack and pinion 1:4: 0.3 N*m * 4 / 10 mm (assumed pinion radius) = 120 N -->
    <origin xyz="-0.024 0.220 0.0139" rpy="-1.5707963267948966 0 1.5707963267948966"/>
    <parent link="finger2_link4"/>
    <child link="finger2_pad"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.054" upper="0.0" effort="120" velocity="0.05"/>
  </joint>

  <!-- ===================== finger 3 (mirrored type) ===================== -->
  <link name="finger3_base">
    <visual>
      <origin xyz="0 0.031 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.062 0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger3_housing">
      <origin xyz="0 0.031 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.062 0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger3_mount" type="fixed">
    <!-- reconstructed layout: x = +base_half_spacing_x, z = base_z_rear, rotated 180 deg about Y_h -->
    <origin xyz="0.088 0 -0.008" rpy="0 3.141592653589793 0"/>
    <parent link="hand"/>
    <child link="finger3_base"/>
  </joint>
  <link name="finger3_link2">
    <inertial>
      <origin xyz="0 0.01 0" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="3.2e-05" ixy="0" ixz="0" iyy="3.2e-05" iyz="0" izz="3.2e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.015" length="0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger3_knuckle">
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.015" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger3_q2" type="revolute">
    <!-- Z12 = 62 mm; gear 1:2, 1.4 N*m * 2 = 2.8 N*m -->
    <origin xyz="0 0.062 0" rpy="0 0 0"/>
    <parent link="finger3_base"/>
    <child link="finger3_link2"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5707963267948966" upper="0.4537856055185257" effort="2.8" velocity="3.0"/>
  </joint>
  <link name="finger3_link3">
    <!-- paper (X3c, Y3c) = (22, -10.5) mm in its 3rd frame = (y, x) here -->
    <inertial>
      <origin xyz="-0.0105 0.022 0" rpy="0 0 0"/>
      <mass value="0.408"/>
      <inertia ixx="0.000159" ixy="0" ixz="0" iyy="6.1e-05" iyz="0" izz="0.000159"/>
    </inertial>
    <visual>
      <origin xyz="-0.012 0.03075 0" rpy="0 0 0"/>
      <geometry><box size="0.044 0.0815 0.03"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger3_proximal">
      <origin xyz="-0.012 0.03075 0" rpy="0 0 0"/>
      <geometry><box size="0.044 0.0815 0.03"/></geometry>
    </collision>
  </link>
  <joint name="finger3_q3" type="revolute">
    <!-- gear 1:4, two motors: 1.4 N*m * 4 * 2 = 11.2 N*m; limits implied by |q3+q4| <= pi/2 and q4 -->
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="finger3_link2"/>
    <child link="finger3_link3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.2114058236695664" upper="3.9968039870670147" effort="11.2" velocity="1.5"/>
  </joint>
  <link name="finger3_link4">
    <!-- paper (X4c, Y4c) = (29.7, -5.9) mm in its 4th frame = (y, x) here -->
    <inertial>
      <origin xyz="-0.0059 0.0297 0" rpy="0 0 0"/>
      <mass value="0.073"/>
      <inertia ixx="1.2e-05" ixy="0" ixz="0" iyy="4.9e-06" iyz="0" izz="1.2e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.003 0.0675 0.004" rpy="0 0 0"/>
      <geometry><box size="0.03 0.165 0.032"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="finger3_distal">
      <origin xyz="0.003 0.0675 0.004" rpy="0 0 0"/>
      <geometry><box size="0.03 0.165 0.032"/></geometry>
    </collision>
  </link>
  <joint name="finger3_q4" type="revolute">
    <!-- (Y34, X34) = (-24, 61.5) mm; gear 1:4, 1.4 N*m * 4 = 5.6 N*m -->
    <origin xyz="-0.024 0.0615 0" rpy="0 0 0"/>
    <parent link="finger3_link3"/>
    <child link="finger3_link4"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.426007660272118" upper="1.6406094968746698" effort="5.6" velocity="1.5"/>
  </joint>
  <link name="finger3_pad">
    <!-- the 5th frame; X5c = -124 mm along X5 -->
    <inertial>
      <origin xyz="-0.124 0 0" rpy="0 0 0"/>
      <mass value="0.081"/>
      <inertia ixx="3.4e-06" ixy="0" ixz="0" iyy="0.00042" iyz="0" izz="0.00042"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0025" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.005"/></geometry>
      <material name="urethane"/>
    </visual>
    <collision name="finger3_pad_box">
      <origin xyz="0 0 -0.0025" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.005"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.085 0 -0.008" rpy="0 0 0"/>
      <geometry><box size="0.15 0.008 0.006"/></geometry>
      <material name="link"/>
    </visual>
  </link>
  <joint name="finger3_q5" type="prismatic">
    <!-- (Y45, X45, -Z45) = (+24, 220, +13.9) mm; Z5 = +X of link 4 (fingers 1 and 3, mirrored).
         Rack and pinion 1:4: 0.3 N*m * 4 / 10 mm (assumed pinion radius) = 120 N -->
    <origin xyz="0.024 0.220 0.0139" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <parent link="finger3_link4"/>
    <child link="finger3_pad"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.054" upper="0.0" effort="120" velocity="0.05"/>
  </joint>
</robot>
