<?xml version="1.0"?>
<!-- The paper's cart-pole (docs/protocol.md, systems; /work/shared/SPEC.md section 2), written for
     metampc.plants.pybullet: a cart of 1.0 kg on a frictionless rail along x, a uniform pole of
     0.1 kg and half length 0.5 m (length 1.0 m) on a frictionless hinge about y at the cart.
     The pole's inertia about its centre is m L^2 / 12 = 0.1 / 12 kg m^2 (a thin rod), so about
     the hinge it is (4/3) m l^2, the model of the nominal equations. No collision shapes: the
     dynamics are the multibody's alone. Positive hinge angle tilts the pole towards +x
     (th > 0 falls further), the convention of our equations. -->
<robot name="metampc_cartpole">
  <link name="rail"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="cart">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry><box size="0.5 0.25 0.2"/></geometry>
    </visual>
  </link>
  <link name="pole">
    <inertial>
      <origin xyz="0 0 0.5"/>
      <mass value="0.1"/>
      <inertia ixx="0.008333333333333333" ixy="0" ixz="0" iyy="0.008333333333333333" iyz="0" izz="1e-9"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.5"/>
      <geometry><cylinder length="1.0" radius="0.02"/></geometry>
    </visual>
  </link>
  <joint name="slider" type="prismatic">
    <parent link="rail"/>
    <child link="cart"/>
    <axis xyz="1 0 0"/>
    <limit lower="-100" upper="100" effort="1000" velocity="1000"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="hinge" type="continuous">
    <parent link="cart"/>
    <child link="pole"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0" friction="0"/>
  </joint>
</robot>
