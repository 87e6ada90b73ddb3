<!-- KUKA KR 5 arc for the binpick twin.
     The kinematic chain is the one of REFERENCE.md (public ROS-Industrial description): body
     origins and rotations are the joint origins xyz/rpy, each joint turns about its body's z, so
     that joint values are KUKA's axis values A1..A6. binpick::hw::Kr5Kinematics has the same chain
     and a test (tests/twin/arm_model_test.cpp) checks that the two agree.
     Link shapes are capsules of roughly the arm's size; masses come from density. -->
<mujoco model="kr5_arc">
  <compiler angle="degree" eulerseq="xyz" autolimits="true"/>
  <option timestep="0.002"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="5" armature="0.1"/>
    <geom type="capsule" density="2700" rgba="1 0.45 0 1"/>
  </default>
  <worldbody>
    <body name="kr5_base" pos="0 0 0">
      <geom name="base_link" type="cylinder" size="0.13 0.09" pos="0 0 0.09" rgba="0.2 0.2 0.2 1"/>
      <body name="link_1" pos="0 0 0.400" euler="180 0 0">
        <joint name="A1" range="-155 155"/>
        <geom name="link_1" fromto="0 0 0.22 0 0 0.02" size="0.10"/>
        <geom name="link_1_shoulder" fromto="0 0 0 0.18 0 0" size="0.08"/>
        <body name="link_2" pos="0.180 0 0" euler="90 0 0">
          <joint name="A2" range="-180 65"/>
          <geom name="link_2" fromto="0 0 0 0.600 0 0" size="0.07"/>
          <body name="link_3" pos="0.600 0 0">
            <joint name="A3" range="-15 158"/>
            <geom name="link_3" fromto="0 0 0 0 -0.12 0" size="0.07"/>
            <body name="link_4" pos="0.620 -0.120 0" euler="0 -90 0">
              <joint name="A4" range="-350 350"/>
              <geom name="link_4" fromto="0 0 0.04 0 0 0.52" size="0.055"/>
              <body name="link_5" pos="0 0 0" euler="0 90 0">
                <joint name="A5" range="-130 130"/>
                <geom name="link_5" fromto="0 0 -0.05 0 0 0.05" size="0.05"/>
                <body name="link_6" pos="0 0 0" euler="0 -90 0">
                  <joint name="A6" range="-350 350"/>
                  <geom name="link_6" fromto="0 0 0 0 0 -0.105" size="0.04"/>
                  <site name="flange" pos="0 0 -0.115" euler="0 -180 0" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
