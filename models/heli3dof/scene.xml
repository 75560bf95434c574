<!-- The 3-DOF helicopter on its laboratory table, with lights and cameras. -->
<mujoco model="heli3dof scene">
  <include file="heli3dof.xml"/>

  <statistic center="0.1 0 0.35" extent="1.3"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="-120" elevation="-20" offwidth="1280" offheight="960"/>
    <quality shadowsize="0"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="tabletop" builtin="checker" mark="edge" rgb1="0.55 0.45 0.35"
      rgb2="0.5 0.4 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="tabletop" texture="tabletop" texuniform="true" texrepeat="5 5" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.5 -1 2.5" dir="-0.2 0.4 -1" directional="true" castshadow="false"/>
    <geom name="table" type="plane" size="1.5 1.5 0.05" material="tabletop" contype="0" conaffinity="1"
      solref="0.005 1"/>
    <camera name="fixed" pos="0.95 -1.5 0.95" xyaxes="0.866 0.5 0 -0.21 0.36 0.91" fovy="45"/>
    <camera name="top" pos="0 0 2.6" xyaxes="1 0 0 0 1 0" fovy="50"/>
  </worldbody>
</mujoco>
