<?xml version="1.0"?>
<!-- The paper's planar quadrotor (docs/protocol.md, systems; /work/shared/SPEC.md section 2),
     written for metampc.plants.pybullet: a body of m = 0.027 kg and I_yy = 1.4e-5 kg m^2 moving
     in the x-z plane (a slider along x, a slider along z, a hinge about y through the centre of
     mass; the two slider links are massless). The two rotor links sit at +-d = +-L / sqrt(2) =
     +-0.0397 / sqrt(2) m along the body's x axis (the X-configuration arm): rotor 1 at +d and
     rotor 2 at -d, so that thrusts T1, T2 along the body's z axis give
     th'' = (T2 - T1) d / I_yy and x'' = sin(th) (T1 + T2) / m, the convention of our equations.
     No collision shapes. -->
<robot name="metampc_quadrotor_2d">
  <link name="world"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="slider_x"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="slider_z"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="body">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.027"/>
      <inertia ixx="1.4e-5" ixy="0" ixz="0" iyy="1.4e-5" iyz="0" izz="2.17e-5"/>
    </inertial>
    <visual>
      <geometry><box size="0.08 0.02 0.01"/></geometry>
    </visual>
  </link>
  <link name="rotor_1"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="rotor_2"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="x" type="prismatic">
    <parent link="world"/>
    <child link="slider_x"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000" upper="1000" effort="1000" velocity="1000"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="z" type="prismatic">
    <parent link="slider_x"/>
    <child link="slider_z"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000" upper="1000" effort="1000" velocity="1000"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="pitch" type="continuous">
    <parent link="slider_z"/>
    <child link="body"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="arm_1" type="fixed">
    <parent link="body"/>
    <child link="rotor_1"/>
    <origin xyz="0.028072139213105935 0 0"/>
  </joint>
  <joint name="arm_2" type="fixed">
    <parent link="body"/>
    <child link="rotor_2"/>
    <origin xyz="-0.028072139213105935 0 0"/>
  </joint>
</robot>
