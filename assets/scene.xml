<!-- FLLWR on a Kelvin-Voigt lunar ground. Written by fllwr_gym.fllwr.model.scene_xml; see assets/README.md.
     Contact pairs use solref = (-K_g Â, -B_g Â) with the foot's inverse inertia Â for the default payload;
     fllwr_gym.fllwr.model.set_ground / set_payload recompute them when the payload or ground changes. -->
<mujoco model="fllwr scene">
  <include file="fllwr.xml"/>

  <option timestep="0.00025" gravity="0.0 0.0 -1.633" cone="elliptic"/>

  <statistic center="0 0 0.8" extent="2.5"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-15" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.05 0.05 0.08" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="regolith" builtin="checker" mark="edge" rgb1="0.42 0.41 0.40" rgb2="0.36 0.35 0.34" markrgb="0.5 0.5 0.5" width="300" height="300"/>
    <material name="regolith" texture="regolith" texuniform="true" texrepeat="4 4" reflectance="0"/>
  </asset>

  <worldbody>
    <!-- the shadow comes from a spotlight that follows the robot: the overhead directional light's shadow
         map, spread over the whole scene, leaves acne on the body's faces -->
    <light name="overhead" pos="0 0 6" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.5 0.5 0.5"/>
    <light name="key" pos="0 0 5" dir="0 0 -1" mode="trackcom" cutoff="35" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="regolith" contype="0" conaffinity="0"/>
    <geom name="leg1_step" type="box" size="0.3 0.3 0.2" pos="0.0 0.0 -10.0" material="regolith" contype="0" conaffinity="0"/>
    <geom name="leg2_step" type="box" size="0.3 0.3 0.2" pos="0.0 0.0 -10.0" material="regolith" contype="0" conaffinity="0"/>
    <geom name="leg3_step" type="box" size="0.3 0.3 0.2" pos="0.0 0.0 -10.0" material="regolith" contype="0" conaffinity="0"/>
    <geom name="leg4_step" type="box" size="0.3 0.3 0.2" pos="0.0 0.0 -10.0" material="regolith" contype="0" conaffinity="0"/>
    <camera name="side" pos="0 -5.5 1.2" xyaxes="1 0 0 0 0.2 1" mode="trackcom"/>
    <camera name="front" pos="5.5 0 1.2" xyaxes="0 1 0 -0.2 0 1" mode="trackcom"/>
  </worldbody>

  <contact>
    <pair name="leg1_ground" geom1="leg1_foot" geom2="floor" condim="3" friction="0.8 0.8 0.005 0.0001 0.0001" solref="-7383.774960010061 -1230.6291600016768" solimp="0.0001 0.0001 0.001 0.5 2.0"/>
    <pair name="leg2_ground" geom1="leg2_foot" geom2="floor" condim="3" friction="0.8 0.8 0.005 0.0001 0.0001" solref="-7383.774960010061 -1230.6291600016768" solimp="0.0001 0.0001 0.001 0.5 2.0"/>
    <pair name="leg3_ground" geom1="leg3_foot" geom2="floor" condim="3" friction="0.8 0.8 0.005 0.0001 0.0001" solref="-7383.774960010061 -1230.6291600016768" solimp="0.0001 0.0001 0.001 0.5 2.0"/>
    <pair name="leg4_ground" geom1="leg4_foot" geom2="floor" condim="3" friction="0.8 0.8 0.005 0.0001 0.0001" solref="-7383.774960010061 -1230.6291600016768" solimp="0.0001 0.0001 0.001 0.5 2.0"/>
    <pair name="leg1_step" geom1="leg1_foot" geom2="leg1_step" condim="3" friction="0.8 0.8 0.005 0.0001 0.0001" solref="-7383.774960010061 -1230.6291600016768" solimp="0.0001 0.0001 0.001 0.5 2.0"/>
    <pair name="leg2_step" geom1="leg2_foot" geom2="leg2_step" condim="3" friction="0.8 0.8 0.005 0.0001 0.0001" solref="-7383.774960010061 -1230.6291600016768" solimp="0.0001 0.0001 0.001 0.5 2.0"/>
    <pair name="leg3_step" geom1="leg3_foot" geom2="leg3_step" condim="3" friction="0.8 0.8 0.005 0.0001 0.0001" solref="-7383.774960010061 -1230.6291600016768" solimp="0.0001 0.0001 0.001 0.5 2.0"/>
    <pair name="leg4_step" geom1="leg4_foot" geom2="leg4_step" condim="3" friction="0.8 0.8 0.005 0.0001 0.0001" solref="-7383.774960010061 -1230.6291600016768" solimp="0.0001 0.0001 0.001 0.5 2.0"/>
    <pair name="body_ground" geom1="body" geom2="floor" condim="3" friction="0.8 0.8 0.005 0.0001 0.0001"/>
  </contact>

  <keyframe>
    <key name="release" qpos="0.0 0.0 2.25 1.0 0.0 0.0 0.0 0.0 2.750826218152567 -1.1722193382030466 0.0 2.750826218152567 -1.1722193382030466 0.0 2.750826218152567 -1.1722193382030466 0.0 2.750826218152567 -1.1722193382030466"/>
  </keyframe>
</mujoco>
