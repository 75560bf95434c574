<!--
  Quanser 3-DOF helicopter: the rig (travel, elevation and pitch hinges, counterweight,
  two propeller pods with thrust actuators).

  Numbers here are the `paper` profile of heli_twin.params.HeliParams (Table 1 of Zhang,
  Cheng & Zhu); heli_twin.model.load_spec() overwrites every physical number from a
  HeliParams, and tests/heli_twin/test_model.py checks that this file agrees with `paper`.
  The lead-screw ADS is an add-on: heli_twin.model adds it when HeliParams.ads_installed.

  Conventions: x along the arm towards the helicopter body, z up.  elevation > 0 lifts the
  body (axis -y), pitch > 0 when the front thrust exceeds the back (axis +x, front pod on +y),
  travel about +z.  Point masses: moving bodies carry a 1e-9 kg placeholder at their joint
  axis because MuJoCo refuses massless moving bodies.
-->
<mujoco model="heli3dof">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <option timestep="0.001" integrator="RK4"/>

  <default>
    <default class="heli3dof">
      <joint damping="0" armature="0" frictionloss="0" solreflimit="0.005 1"/>
      <general ctrlrange="-24 24" gear="0 0 0.1188 0 0 0"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="collision">
        <geom contype="1" conaffinity="0" group="3" solref="0.005 1" rgba="0.9 0.2 0.2 0.3"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="metal" rgba="0.55 0.57 0.6 1"/>
    <material name="dark" rgba="0.12 0.12 0.14 1"/>
    <material name="body" rgba="0.95 0.55 0.1 1"/>
    <material name="weight" rgba="0.25 0.27 0.3 1"/>
    <material name="front" rgba="0.15 0.45 0.85 1"/>
    <material name="back" rgba="0.85 0.2 0.2 1"/>
  </asset>

  <worldbody>
    <body name="base" childclass="heli3dof">
      <geom name="base_plate" class="visual" type="cylinder" size="0.12 0.01" pos="0 0 0.01" material="dark"/>
      <geom name="post" class="visual" type="cylinder" size="0.018 0.18238" pos="0 0 0.18238" material="metal"/>
      <body name="yoke" pos="0 0 0.36475408">
        <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/>
        <joint name="travel" type="hinge" axis="0 0 1"/>
        <geom name="yoke" class="visual" type="box" size="0.03 0.035 0.025" material="dark"/>
        <camera name="follow" pos="0.33 -1.6 0.55" xyaxes="1 0 0 0 0.3 1" fovy="50"/>
        <body name="arm">
          <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/>
          <joint name="elevation" type="hinge" axis="0 -1 0" range="-0.47996554 1.57079633"/>
          <geom name="arm" class="visual" type="capsule" size="0.008" fromto="-0.47 0 0 0.66 0 0" material="metal"/>
          <site name="pivot" pos="0 0 0" size="0.01"/>
          <body name="counterweight" pos="-0.47 0 0">
            <inertial pos="0 0 0" mass="1.87" diaginertia="1e-12 1e-12 1e-12"/>
            <geom name="counterweight" class="visual" type="cylinder" size="0.045 0.04" euler="0 1.5707963 0" material="weight"/>
          </body>
          <body name="heli" pos="0.66 0 0">
            <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/>
            <joint name="pitch" type="hinge" axis="1 0 0"/>
            <geom name="fuselage" class="visual" type="box" size="0.03 0.178 0.012" material="body"/>
            <site name="body" pos="0 0 0" size="0.01"/>
            <body name="front_pod" pos="0 0.178 0">
              <inertial pos="0 0 0" mass="0.713" diaginertia="1e-12 1e-12 1e-12"/>
              <geom name="front_shroud" class="visual" type="cylinder" size="0.06 0.02" material="front"/>
              <geom name="front_motor" class="visual" type="cylinder" size="0.018 0.04" pos="0 0 -0.03" material="dark"/>
              <geom name="front_collision" class="collision" type="sphere" size="0.06"/>
              <site name="thrust_front" pos="0 0 0" size="0.01"/>
            </body>
            <body name="back_pod" pos="0 -0.178 0">
              <inertial pos="0 0 0" mass="0.713" diaginertia="1e-12 1e-12 1e-12"/>
              <geom name="back_shroud" class="visual" type="cylinder" size="0.06 0.02" material="back"/>
              <geom name="back_motor" class="visual" type="cylinder" size="0.018 0.04" pos="0 0 -0.03" material="dark"/>
              <geom name="back_collision" class="collision" type="sphere" size="0.06"/>
              <site name="thrust_back" pos="0 0 0" size="0.01"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="motor_front" class="heli3dof" site="thrust_front"/>
    <general name="motor_back" class="heli3dof" site="thrust_back"/>
  </actuator>

  <sensor>
    <jointpos name="travel_pos" joint="travel"/>
    <jointpos name="elevation_pos" joint="elevation"/>
    <jointpos name="pitch_pos" joint="pitch"/>
    <jointvel name="travel_vel" joint="travel"/>
    <jointvel name="elevation_vel" joint="elevation"/>
    <jointvel name="pitch_vel" joint="pitch"/>
  </sensor>

  <keyframe>
    <key name="rest" qpos="0 -0.47996554 0" ctrl="0 0"/>
    <key name="hover" qpos="0 0 0" ctrl="3.89482323 3.89482323"/>
  </keyframe>
</mujoco>
