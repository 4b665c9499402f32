<!-- A hand-written USM that the project did not generate ("lamprey"): 5 modules, 4 hinge
     joints (one about an oblique axis), 5 thrusters with asymmetric limits, capsule and
     cylinder hulls, its own names for every frame (mapped to the roles with frames=),
     servos and thrusters interleaved in the actuator list, a thruster with a reaction
     torque in its gear, one whose forcerange is narrower than its ctrlrange, and explicit
     displaced volumes on all but one module (that one uses its capsule's volume). -->
<mujoco model="lamprey">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <default class="hull">
      <geom contype="1" conaffinity="0" rgba="0.6 0.3 0.7 1"/>
    </default>
    <default class="hinge">
      <joint type="hinge" damping="1" armature="0.01"/>
    </default>
  </default>
  <worldbody>
    <body name="hub" pos="0 0 0">
      <freejoint name="float"/>
      <inertial pos="0 0 0" mass="19.34" diaginertia="0.0967 0.62855 0.62855"/>
      <geom name="hub_hull" class="hull" type="cylinder" size="0.1 0.3" zaxis="1 0 0"/>
      <site name="hub_origin" pos="0 0 0"/>
      <site name="hub_port" pos="0 -0.12 0"/>
      <site name="hub_stbd" pos="0 0.12 0"/>
      <body name="stern" pos="-0.3 0 0">
        <joint name="tail_yaw" class="hinge" axis="0 0 1" range="-1 1"/>
        <inertial pos="-0.25 0 0" mass="12.515" diaginertia="0.040048 0.280753 0.280753"/>
        <geom name="stern_hull" class="hull" type="capsule" fromto="0 0 0 -0.5 0 0" size="0.08"/>
        <site name="stern_vert" pos="-0.3 0 0"/>
        <site name="tail_tip" pos="-0.58 0 0"/>
      </body>
      <body name="mid" pos="0.3 0 0">
        <joint name="neck_pitch" class="hinge" axis="0 1 0" range="-1 1"/>
        <inertial pos="0.2 0 0" mass="13.5764303516" diaginertia="0.054983 0.208505 0.208505"/>
        <geom name="mid_hull" class="hull" type="capsule" fromto="0 0 0 0.4 0 0" size="0.09"/>
        <body name="fore" pos="0.4 0 0">
          <joint name="oblique" class="hinge" axis="0 0.6 0.8" range="-0.9 0.9"/>
          <inertial pos="0.2 0 0" mass="10.443" diaginertia="0.042294 0.160387 0.160387"/>
          <geom name="fore_hull" class="hull" type="cylinder" pos="0.2 0 0" zaxis="1 0 0"
                size="0.09 0.2"/>
          <site name="fore_lat" pos="0.2 0 0" quat="0.7071067811865476 0 0 0.7071067811865476"/>
          <body name="head" pos="0.4 0 0">
            <joint name="head_yaw" class="hinge" axis="0 0 1" range="-0.8 0.8"/>
            <inertial pos="0.15 0 0" mass="6.212" diaginertia="0.015219 0.0542 0.0542"/>
            <geom name="head_hull" class="hull" type="capsule" fromto="0 0 0 0.3 0 0" size="0.07"/>
            <site name="head_vert" pos="0.15 0 0"/>
            <site name="nose" pos="0.37 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="tail_servo" joint="tail_yaw" kp="300" kv="15" ctrlrange="-1 1"/>
    <motor name="port_prop" site="hub_port" gear="1 0 0 0 0 0" ctrlrange="-25 50"/>
    <position name="neck_servo" joint="neck_pitch" kp="300" kv="15" ctrlrange="-1 1"/>
    <motor name="stern_prop" site="stern_vert" gear="0 0 1 0 0 0" ctrlrange="-20 35"/>
    <motor name="stbd_prop" site="hub_stbd" gear="1 0 0 0.02 0 0" ctrlrange="-25 50"
           forcerange="-20 45"/>
    <position name="oblique_servo" joint="oblique" kp="300" kv="15" ctrlrange="-0.9 0.9"/>
    <position name="head_servo" joint="head_yaw" kp="300" kv="15" ctrlrange="-0.8 0.8"/>
    <motor name="fore_prop" site="fore_lat" gear="1 0 0 0 0 0" ctrlrange="-30 30"/>
    <motor name="head_prop" site="head_vert" gear="0 0 -1 0 0 0" ctrlrange="-15 40"/>
  </actuator>
  <custom>
    <numeric name="volume_hub" data="0.01884990253411306"/>
    <numeric name="volume_stern" data="0.01219785575048733"/>
    <numeric name="volume_fore" data="0.010178362573099415"/>
    <numeric name="volume_head" data="0.00605458089668616"/>
  </custom>
</mujoco>
