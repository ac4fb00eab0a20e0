<!-- FLLWR: four-legged landing and walking robot (Yin et al. 2022, seed 000).
     Written by fllwr_gym.fllwr.model.robot_xml from RobotParams; provenance of every value: assets/README.md.
     Joint coordinates: side = θs, thigh = θt, knee = θr − θt; tendon leg*_rocker = θr (the parallelogram). -->
<mujoco model="fllwr">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="fllwr">
      <joint type="hinge" armature="0.1"/>
      <geom contype="0" conaffinity="0" density="0" group="2"/>
      <site group="4" size="0.01"/>
      <motor forcerange="-200.0 200.0"/>
      <default class="side">
        <joint axis="1 0 0" range="-0.6 0.6"/>
      </default>
      <default class="thigh">
        <joint axis="0 0 1" range="0.3 3.4"/>
      </default>
      <default class="knee">
        <joint axis="0 0 1" range="-3.0 -0.08" armature="0"/>
      </default>
      <default class="hip">
        <geom type="sphere" size="0.08" rgba="0.35 0.35 0.38 1"/>
      </default>
      <default class="link">
        <geom type="capsule" size="0.025" rgba="0.75 0.75 0.78 1" contype="2" condim="3" friction="0.8 0.005 0.0001" solref="-7383.774960010061 -1230.6291600016768" solimp="0.0001 0.0001 0.001 0.5 2.0"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.02" rgba="0.15 0.15 0.15 1" group="3" contype="2" condim="3" friction="0.8 0.005 0.0001" solref="-7383.774960010061 -1230.6291600016768" solimp="0.0001 0.0001 0.001 0.5 2.0"/>
      </default>
      <default class="spring">
        <tendon stiffness="8000.0" springlength="0.1999" width="0.008" rgba="0.9 0.6 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 2.25" childclass="fllwr">
      <freejoint name="root"/>
      <inertial pos="0.0 0.0 0.12125" mass="21.6" diaginertia="1.6880512500000002 1.6880512500000002 2.9160000000000004"/>
      <geom name="body" type="box" pos="0.0 0.0 0.12125" size="0.45 0.45 0.17875" rgba="0.8 0.68 0.3 1" group="3" contype="2" condim="3" friction="0.8 0.005 0.0001"/>
      <site name="imu" pos="0 0 0"/>
      <body name="payload">
        <inertial pos="0 0 0" mass="140.0" diaginertia="1.9833333333333336 1.9833333333333336 3.7333333333333343"/>
        <geom name="payload" type="box" size="0.2 0.2 0.05" rgba="0.3 0.45 0.7 1"/>
      </body>
      <body name="leg1_hip" pos="0.45 0.45 0.0" quat="-0.27059805007309845 -0.27059805007309845 0.6532814824381882 0.6532814824381883">
        <inertial pos="0 0 0" mass="2.5" diaginertia="0.0064 0.0064 0.0064"/>
        <joint name="leg1_side" class="side"/>
        <geom name="leg1_hip" class="hip"/>
        <body name="leg1_thigh">
          <inertial pos="0.2625 0.0 0.0" mass="0.9" diaginertia="0.0002812500000000001 0.020671875000000003 0.020671875000000003"/>
          <joint name="leg1_thigh" class="thigh"/>
          <geom name="leg1_thigh" class="link" fromto="0 0 0 0.525 0 0"/>
          <site name="leg1_spring_thigh" pos="0.405 0.0 0.0"/>
          <body name="leg1_shank" pos="0.525 0.0 0.0">
            <inertial pos="-0.475 0.0 0.0" mass="1.1" diaginertia="0.0003437500000000001 0.08272916666666667 0.08272916666666667"/>
            <joint name="leg1_knee" class="knee"/>
            <geom name="leg1_shank" class="link" fromto="0.12 0 0 -0.9049999999999999 0 0"/>
            <site name="leg1_spring_shank" pos="0.12 0.0 0.0"/>
            <body name="leg1_foot" pos="-0.95 0.0 0.0">
              <inertial pos="0 0 0" mass="0.1" diaginertia="1.6000000000000003e-05 1.6000000000000003e-05 1.6000000000000003e-05"/>
              <geom name="leg1_foot" class="foot"/>
              <site name="leg1_tiptoe"/>
            </body>
          </body>
        </body>
      </body>
      <body name="leg2_hip" pos="-0.45 0.45 0.0" quat="0.6532814824381883 0.6532814824381882 -0.27059805007309845 -0.27059805007309845">
        <inertial pos="0 0 0" mass="2.5" diaginertia="0.0064 0.0064 0.0064"/>
        <joint name="leg2_side" class="side"/>
        <geom name="leg2_hip" class="hip"/>
        <body name="leg2_thigh">
          <inertial pos="0.2625 0.0 0.0" mass="0.9" diaginertia="0.0002812500000000001 0.020671875000000003 0.020671875000000003"/>
          <joint name="leg2_thigh" class="thigh"/>
          <geom name="leg2_thigh" class="link" fromto="0 0 0 0.525 0 0"/>
          <site name="leg2_spring_thigh" pos="0.405 0.0 0.0"/>
          <body name="leg2_shank" pos="0.525 0.0 0.0">
            <inertial pos="-0.475 0.0 0.0" mass="1.1" diaginertia="0.0003437500000000001 0.08272916666666667 0.08272916666666667"/>
            <joint name="leg2_knee" class="knee"/>
            <geom name="leg2_shank" class="link" fromto="0.12 0 0 -0.9049999999999999 0 0"/>
            <site name="leg2_spring_shank" pos="0.12 0.0 0.0"/>
            <body name="leg2_foot" pos="-0.95 0.0 0.0">
              <inertial pos="0 0 0" mass="0.1" diaginertia="1.6000000000000003e-05 1.6000000000000003e-05 1.6000000000000003e-05"/>
              <geom name="leg2_foot" class="foot"/>
              <site name="leg2_tiptoe"/>
            </body>
          </body>
        </body>
      </body>
      <body name="leg3_hip" pos="-0.45 -0.45 0.0" quat="0.6532814824381883 0.6532814824381882 0.27059805007309845 0.27059805007309845">
        <inertial pos="0 0 0" mass="2.5" diaginertia="0.0064 0.0064 0.0064"/>
        <joint name="leg3_side" class="side"/>
        <geom name="leg3_hip" class="hip"/>
        <body name="leg3_thigh">
          <inertial pos="0.2625 0.0 0.0" mass="0.9" diaginertia="0.0002812500000000001 0.020671875000000003 0.020671875000000003"/>
          <joint name="leg3_thigh" class="thigh"/>
          <geom name="leg3_thigh" class="link" fromto="0 0 0 0.525 0 0"/>
          <site name="leg3_spring_thigh" pos="0.405 0.0 0.0"/>
          <body name="leg3_shank" pos="0.525 0.0 0.0">
            <inertial pos="-0.475 0.0 0.0" mass="1.1" diaginertia="0.0003437500000000001 0.08272916666666667 0.08272916666666667"/>
            <joint name="leg3_knee" class="knee"/>
            <geom name="leg3_shank" class="link" fromto="0.12 0 0 -0.9049999999999999 0 0"/>
            <site name="leg3_spring_shank" pos="0.12 0.0 0.0"/>
            <body name="leg3_foot" pos="-0.95 0.0 0.0">
              <inertial pos="0 0 0" mass="0.1" diaginertia="1.6000000000000003e-05 1.6000000000000003e-05 1.6000000000000003e-05"/>
              <geom name="leg3_foot" class="foot"/>
              <site name="leg3_tiptoe"/>
            </body>
          </body>
        </body>
      </body>
      <body name="leg4_hip" pos="0.45 -0.45 0.0" quat="0.27059805007309845 0.27059805007309845 0.6532814824381882 0.6532814824381883">
        <inertial pos="0 0 0" mass="2.5" diaginertia="0.0064 0.0064 0.0064"/>
        <joint name="leg4_side" class="side"/>
        <geom name="leg4_hip" class="hip"/>
        <body name="leg4_thigh">
          <inertial pos="0.2625 0.0 0.0" mass="0.9" diaginertia="0.0002812500000000001 0.020671875000000003 0.020671875000000003"/>
          <joint name="leg4_thigh" class="thigh"/>
          <geom name="leg4_thigh" class="link" fromto="0 0 0 0.525 0 0"/>
          <site name="leg4_spring_thigh" pos="0.405 0.0 0.0"/>
          <body name="leg4_shank" pos="0.525 0.0 0.0">
            <inertial pos="-0.475 0.0 0.0" mass="1.1" diaginertia="0.0003437500000000001 0.08272916666666667 0.08272916666666667"/>
            <joint name="leg4_knee" class="knee"/>
            <geom name="leg4_shank" class="link" fromto="0.12 0 0 -0.9049999999999999 0 0"/>
            <site name="leg4_spring_shank" pos="0.12 0.0 0.0"/>
            <body name="leg4_foot" pos="-0.95 0.0 0.0">
              <inertial pos="0 0 0" mass="0.1" diaginertia="1.6000000000000003e-05 1.6000000000000003e-05 1.6000000000000003e-05"/>
              <geom name="leg4_foot" class="foot"/>
              <site name="leg4_tiptoe"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="leg1_rocker" armature="0.1">
      <joint joint="leg1_thigh" coef="1"/>
      <joint joint="leg1_knee" coef="1"/>
    </fixed>
    <spatial name="leg1_spring" class="spring">
      <site site="leg1_spring_thigh"/>
      <site site="leg1_spring_shank"/>
    </spatial>
    <fixed name="leg2_rocker" armature="0.1">
      <joint joint="leg2_thigh" coef="1"/>
      <joint joint="leg2_knee" coef="1"/>
    </fixed>
    <spatial name="leg2_spring" class="spring">
      <site site="leg2_spring_thigh"/>
      <site site="leg2_spring_shank"/>
    </spatial>
    <fixed name="leg3_rocker" armature="0.1">
      <joint joint="leg3_thigh" coef="1"/>
      <joint joint="leg3_knee" coef="1"/>
    </fixed>
    <spatial name="leg3_spring" class="spring">
      <site site="leg3_spring_thigh"/>
      <site site="leg3_spring_shank"/>
    </spatial>
    <fixed name="leg4_rocker" armature="0.1">
      <joint joint="leg4_thigh" coef="1"/>
      <joint joint="leg4_knee" coef="1"/>
    </fixed>
    <spatial name="leg4_spring" class="spring">
      <site site="leg4_spring_thigh"/>
      <site site="leg4_spring_shank"/>
    </spatial>
  </tendon>

  <actuator>
    <motor name="leg1_side_idu" class="fllwr" joint="leg1_side"/>
    <motor name="leg1_thigh_idu" class="fllwr" joint="leg1_thigh"/>
    <motor name="leg1_rocker_idu" class="fllwr" tendon="leg1_rocker"/>
    <motor name="leg2_side_idu" class="fllwr" joint="leg2_side"/>
    <motor name="leg2_thigh_idu" class="fllwr" joint="leg2_thigh"/>
    <motor name="leg2_rocker_idu" class="fllwr" tendon="leg2_rocker"/>
    <motor name="leg3_side_idu" class="fllwr" joint="leg3_side"/>
    <motor name="leg3_thigh_idu" class="fllwr" joint="leg3_thigh"/>
    <motor name="leg3_rocker_idu" class="fllwr" tendon="leg3_rocker"/>
    <motor name="leg4_side_idu" class="fllwr" joint="leg4_side"/>
    <motor name="leg4_thigh_idu" class="fllwr" joint="leg4_thigh"/>
    <motor name="leg4_rocker_idu" class="fllwr" tendon="leg4_rocker"/>
  </actuator>

  <sensor>
    <jointpos name="leg1_side_angle" joint="leg1_side"/>
    <jointpos name="leg1_thigh_angle" joint="leg1_thigh"/>
    <tendonpos name="leg1_rocker_angle" tendon="leg1_rocker"/>
    <jointpos name="leg2_side_angle" joint="leg2_side"/>
    <jointpos name="leg2_thigh_angle" joint="leg2_thigh"/>
    <tendonpos name="leg2_rocker_angle" tendon="leg2_rocker"/>
    <jointpos name="leg3_side_angle" joint="leg3_side"/>
    <jointpos name="leg3_thigh_angle" joint="leg3_thigh"/>
    <tendonpos name="leg3_rocker_angle" tendon="leg3_rocker"/>
    <jointpos name="leg4_side_angle" joint="leg4_side"/>
    <jointpos name="leg4_thigh_angle" joint="leg4_thigh"/>
    <tendonpos name="leg4_rocker_angle" tendon="leg4_rocker"/>
    <jointvel name="leg1_side_speed" joint="leg1_side"/>
    <jointvel name="leg1_thigh_speed" joint="leg1_thigh"/>
    <tendonvel name="leg1_rocker_speed" tendon="leg1_rocker"/>
    <jointvel name="leg2_side_speed" joint="leg2_side"/>
    <jointvel name="leg2_thigh_speed" joint="leg2_thigh"/>
    <tendonvel name="leg2_rocker_speed" tendon="leg2_rocker"/>
    <jointvel name="leg3_side_speed" joint="leg3_side"/>
    <jointvel name="leg3_thigh_speed" joint="leg3_thigh"/>
    <tendonvel name="leg3_rocker_speed" tendon="leg3_rocker"/>
    <jointvel name="leg4_side_speed" joint="leg4_side"/>
    <jointvel name="leg4_thigh_speed" joint="leg4_thigh"/>
    <tendonvel name="leg4_rocker_speed" tendon="leg4_rocker"/>
    <actuatorfrc name="leg1_side_torque" actuator="leg1_side_idu"/>
    <actuatorfrc name="leg1_thigh_torque" actuator="leg1_thigh_idu"/>
    <actuatorfrc name="leg1_rocker_torque" actuator="leg1_rocker_idu"/>
    <actuatorfrc name="leg2_side_torque" actuator="leg2_side_idu"/>
    <actuatorfrc name="leg2_thigh_torque" actuator="leg2_thigh_idu"/>
    <actuatorfrc name="leg2_rocker_torque" actuator="leg2_rocker_idu"/>
    <actuatorfrc name="leg3_side_torque" actuator="leg3_side_idu"/>
    <actuatorfrc name="leg3_thigh_torque" actuator="leg3_thigh_idu"/>
    <actuatorfrc name="leg3_rocker_torque" actuator="leg3_rocker_idu"/>
    <actuatorfrc name="leg4_side_torque" actuator="leg4_side_idu"/>
    <actuatorfrc name="leg4_thigh_torque" actuator="leg4_thigh_idu"/>
    <actuatorfrc name="leg4_rocker_torque" actuator="leg4_rocker_idu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <contact name="leg1_foot_contact" geom1="leg1_foot" data="force" reduce="maxforce" num="3"/>
    <contact name="leg2_foot_contact" geom1="leg2_foot" data="force" reduce="maxforce" num="3"/>
    <contact name="leg3_foot_contact" geom1="leg3_foot" data="force" reduce="maxforce" num="3"/>
    <contact name="leg4_foot_contact" geom1="leg4_foot" data="force" reduce="maxforce" num="3"/>
    <contact name="body_contact" geom1="body" data="found"/>
  </sensor>
</mujoco>
