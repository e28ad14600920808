<?xml version="1.0"?>
<!--
  KUKA LWR 4+ (7 revolute joints), written by hand for robobench.

  Kinematics: the published standard Denavit-Hartenberg table of the LWR 4+
  (C. Gaz, F. Flacco, A. De Luca, "Identifying the dynamic model used by the KUKA LWR:
  a reverse engineering approach", ICRA 2014, Table I; also P. Corke's Robotics Toolbox
  model mdl_lwr, which cites it):

      i   a_i   alpha_i   d_i       theta_i
      1   0     +pi/2     0         q1
      2   0     -pi/2     0         q2
      3   0     -pi/2     0.4       q3      (upper arm: shoulder J2 to elbow J4)
      4   0     +pi/2     0         q4
      5   0     +pi/2     0.39      q5      (forearm: elbow J4 to wrist J6)
      6   0     -pi/2     0         q6
      7   0      0        0.078     q7      (wrist centre to tool flange)

  plus the base offset d0 = 0.3105 m from the mounting plate to the shoulder (axis J2),
  i.e. a total height of 0.3105 + 0.4 + 0.39 = 1.1005 m from the base to the wrist centre
  in the stretched (zero) posture, as in KUKA's data sheet. The DH frames give, at q = 0,
  joint axes z, -y, z, y, z, -y, z in the base frame with every link along +z; the URDF
  below reproduces exactly that (link frames keep the base orientation at q = 0). The
  0.3105 m are split as 0.11 m (plate to the J1 motor, as in the usual ROS description) +
  0.2005 m (J1 to J2); only the sum matters for the kinematics since J1 is vertical.
  J7 is placed at the wrist centre, and the tool frame lwr_ee 0.078 m further, at the
  flange.

  Position limits: KUKA LWR 4+ specification, +-170 deg for A1, A3, A5, A7 and +-120 deg
  for A2, A4, A6. Effort and velocity limits are the data sheet's (176/176/100/100/100/38/38 N m;
  110/110/128/128/204/184/184 deg/s) and are not used by robobench.

  Dynamics: plausible approximations, not identified values (KUKA does not publish them).
  Masses follow the magnitudes reported by Gaz et al. (4, 4, 3, 2.7, 1.7, 1.8, 0.3 kg,
  about 17.5 kg in motion, the arm weighs about 16 kg); each centre of mass sits on or near
  the link axis, slightly off-axis so that rotations about the link axis move it; inertias
  are those of solid cylinders of radius 0.06 m and the link's length (at least 0.1 m) about
  the centre of mass. They are only used for the centre of mass.
  No meshes: robobench needs kinematics and mass properties only.
-->
<robot name="lwr4">
  <link name="lwr_link_0">
    <inertial>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0038" ixy="0" ixz="0" iyy="0.0038" iyz="0" izz="0.0036"/>
    </inertial>
  </link>

  <joint name="lwr_joint_1" type="revolute">
    <parent link="lwr_link_0"/>
    <child link="lwr_link_1"/>
    <origin xyz="0 0 0.11" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="176" velocity="1.9198621771937625"/>
  </joint>
  <link name="lwr_link_1">
    <inertial>
      <origin xyz="0 -0.01 0.12" rpy="0 0 0"/>
      <mass value="4.0"/>
      <!-- cylinder r = 0.06, L = 0.2005: I_xx = I_yy = m (3 r^2 + L^2) / 12, I_zz = m r^2 / 2 -->
      <inertia ixx="0.016999" ixy="0" ixz="0" iyy="0.016999" iyz="0" izz="0.0072"/>
    </inertial>
  </link>

  <joint name="lwr_joint_2" type="revolute">
    <parent link="lwr_link_1"/>
    <child link="lwr_link_2"/>
    <origin xyz="0 0 0.2005" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="176" velocity="1.9198621771937625"/>
  </joint>
  <link name="lwr_link_2">
    <inertial>
      <origin xyz="0 0.01 0.07" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.016933" ixy="0" ixz="0" iyy="0.016933" iyz="0" izz="0.0072"/>
    </inertial>
  </link>

  <joint name="lwr_joint_3" type="revolute">
    <parent link="lwr_link_2"/>
    <child link="lwr_link_3"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="100" velocity="2.234021442552742"/>
  </joint>
  <link name="lwr_link_3">
    <inertial>
      <origin xyz="0 0.01 0.13" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0127" ixy="0" ixz="0" iyy="0.0127" iyz="0" izz="0.0054"/>
    </inertial>
  </link>

  <joint name="lwr_joint_4" type="revolute">
    <parent link="lwr_link_3"/>
    <child link="lwr_link_4"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="100" velocity="2.234021442552742"/>
  </joint>
  <link name="lwr_link_4">
    <inertial>
      <origin xyz="0 -0.01 0.07" rpy="0 0 0"/>
      <mass value="2.7"/>
      <inertia ixx="0.01143" ixy="0" ixz="0" iyy="0.01143" iyz="0" izz="0.00486"/>
    </inertial>
  </link>

  <joint name="lwr_joint_5" type="revolute">
    <parent link="lwr_link_4"/>
    <child link="lwr_link_5"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="100" velocity="3.560471674068432"/>
  </joint>
  <link name="lwr_link_5">
    <inertial>
      <origin xyz="0 0.01 0.12" rpy="0 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.006645" ixy="0" ixz="0" iyy="0.006645" iyz="0" izz="0.00306"/>
    </inertial>
  </link>

  <joint name="lwr_joint_6" type="revolute">
    <parent link="lwr_link_5"/>
    <child link="lwr_link_6"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="38" velocity="3.211405823669566"/>
  </joint>
  <link name="lwr_link_6">
    <inertial>
      <origin xyz="0 0.005 0.0" rpy="0 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.00312" ixy="0" ixz="0" iyy="0.00312" iyz="0" izz="0.00324"/>
    </inertial>
  </link>

  <joint name="lwr_joint_7" type="revolute">
    <parent link="lwr_link_6"/>
    <child link="lwr_link_7"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="38" velocity="3.211405823669566"/>
  </joint>
  <link name="lwr_link_7">
    <inertial>
      <origin xyz="0.002 0 0.04" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.00052" ixy="0" ixz="0" iyy="0.00052" iyz="0" izz="0.00054"/>
    </inertial>
  </link>

  <!-- tool flange: 0.078 m from the wrist centre along the last axis (DH d7) -->
  <joint name="lwr_ee_joint" type="fixed">
    <parent link="lwr_link_7"/>
    <child link="lwr_ee"/>
    <origin xyz="0 0 0.078" rpy="0 0 0"/>
  </joint>
  <link name="lwr_ee"/>
</robot>
