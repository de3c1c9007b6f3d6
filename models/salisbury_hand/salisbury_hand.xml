<!--
  Salisbury (Stanford/JPL) three-fingered hand: an approximate, human-scale model.

  No public model or drawing with the original dimensions was found; the kinematic
  structure follows the real hand (three identical 3-joint fingers, the first axis
  orthogonal to two parallel flexion axes, two fingers side by side and an opposing
  thumb), the dimensions are chosen. See README.md for what is approximate.

  Frames: palm frame origin at the centre of the palm's contact face, +z out of the
  palm (toward a grasped object), fingers f1 (+y) and f2 (-y) at +x, thumb th at -x.
  Every finger has the same local frame: +z along the straight finger, +x toward the
  palm centre (the inner side), +y the flexion axis (positive flexion curls inward).

  Naming table (<f> is f1, f2 or th)
  | element   | name                | notes                                         |
  |===========|=====================|===============================================|
  | body      | palm                | base of the hand                              |
  | body      | <f>_proximal        | between j1 and j2, length 0.020 m             |
  | body      | <f>_middle          | between j2 and j3, length 0.050 m             |
  | body      | <f>_distal          | from j3 to the fingertip, length 0.045 m      |
  | joint     | <f>_j1              | roll about the finger axis (local z)          |
  | joint     | <f>_j2, <f>_j3      | flexion, parallel axes (local y)              |
  | actuator  | <f>_a1 .. <f>_a3    | position servos on <f>_j1 .. <f>_j3           |
  | site      | palm_contact        | centre of the palm face                       |
  | site      | <f>_middle_contact  | centre of the middle link's inner face        |
  | site      | <f>_distal_contact  | centre of the distal link's inner face        |
  | site      | <f>_tip_contact     | end of the fingertip                          |

  Contact sites (group 4): the site z-axis points out of the link's contact surface
  toward where a grasped object would be; the object's outward normal there is -z.
-->
<mujoco model="salisbury_hand">
  <compiler angle="radian" autolimits="true"/>

  <option integrator="implicitfast"/>

  <default>
    <default class="salisbury_hand">
      <joint damping="0.05" armature="0.0005"/>
      <position kp="2" forcerange="-2 2"/>
      <site group="4" size="0.003" rgba="1 0.2 0.2 1"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0" material="link"/>
      </default>
      <default class="collision">
        <geom group="3" density="2000" condim="3" friction="0.6 0.005 0.0001"/>
      </default>
      <default class="j1">
        <joint axis="0 0 1" range="-1.5708 1.5708"/>
        <position ctrlrange="-1.5708 1.5708"/>
      </default>
      <default class="j2">
        <joint axis="0 1 0" range="-0.5236 1.7453"/>
        <position ctrlrange="-0.5236 1.7453"/>
      </default>
      <default class="j3">
        <joint axis="0 1 0" range="-0.2618 2.0071"/>
        <position ctrlrange="-0.2618 2.0071"/>
      </default>
      <default class="contact_site">
        <site type="sphere" size="0.003"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="palm" rgba="0.25 0.25 0.28 1"/>
    <material name="link" rgba="0.72 0.74 0.78 1"/>
    <material name="joint" rgba="0.15 0.15 0.15 1"/>
    <material name="tip" rgba="0.35 0.55 0.85 1"/>
  </asset>

  <worldbody>
    <body name="palm" childclass="salisbury_hand">
      <geom name="palm_visual" class="visual" type="box" size="0.052 0.045 0.01" pos="0 0 -0.01"
        material="palm"/>
      <geom name="palm_collision" class="collision" type="box" size="0.052 0.045 0.01"
        pos="0 0 -0.01"/>
      <site name="palm_contact" class="contact_site"/>

      <body name="f1_proximal" pos="0.04 0.024 0" quat="0 0 0 1">
        <joint name="f1_j1" class="j1"/>
        <geom name="f1_proximal_visual" class="visual" type="cylinder" size="0.011 0.01"
          pos="0 0 0.01" material="joint"/>
        <geom name="f1_proximal_collision" class="collision" type="cylinder" size="0.011 0.01"
          pos="0 0 0.01"/>
        <body name="f1_middle" pos="0 0 0.02">
          <joint name="f1_j2" class="j2"/>
          <geom name="f1_middle_visual" class="visual" type="box" size="0.009 0.009 0.025"
            pos="0 0 0.025"/>
          <geom name="f1_middle_collision" class="collision" type="box" size="0.009 0.009 0.025"
            pos="0 0 0.025"/>
          <site name="f1_middle_contact" class="contact_site" pos="0.009 0 0.025"
            quat="0.7071068 0 0.7071068 0"/>
          <body name="f1_distal" pos="0 0 0.05">
            <joint name="f1_j3" class="j3"/>
            <geom name="f1_distal_visual" class="visual" type="box" size="0.009 0.009 0.018"
              pos="0 0 0.018"/>
            <geom name="f1_tip_visual" class="visual" type="sphere" size="0.009" pos="0 0 0.036"
              material="tip"/>
            <geom name="f1_distal_collision" class="collision" type="box"
              size="0.009 0.009 0.018" pos="0 0 0.018"/>
            <geom name="f1_tip_collision" class="collision" type="sphere" size="0.009"
              pos="0 0 0.036"/>
            <site name="f1_distal_contact" class="contact_site" pos="0.009 0 0.018"
              quat="0.7071068 0 0.7071068 0"/>
            <site name="f1_tip_contact" class="contact_site" pos="0 0 0.045"/>
          </body>
        </body>
      </body>

      <body name="f2_proximal" pos="0.04 -0.024 0" quat="0 0 0 1">
        <joint name="f2_j1" class="j1"/>
        <geom name="f2_proximal_visual" class="visual" type="cylinder" size="0.011 0.01"
          pos="0 0 0.01" material="joint"/>
        <geom name="f2_proximal_collision" class="collision" type="cylinder" size="0.011 0.01"
          pos="0 0 0.01"/>
        <body name="f2_middle" pos="0 0 0.02">
          <joint name="f2_j2" class="j2"/>
          <geom name="f2_middle_visual" class="visual" type="box" size="0.009 0.009 0.025"
            pos="0 0 0.025"/>
          <geom name="f2_middle_collision" class="collision" type="box" size="0.009 0.009 0.025"
            pos="0 0 0.025"/>
          <site name="f2_middle_contact" class="contact_site" pos="0.009 0 0.025"
            quat="0.7071068 0 0.7071068 0"/>
          <body name="f2_distal" pos="0 0 0.05">
            <joint name="f2_j3" class="j3"/>
            <geom name="f2_distal_visual" class="visual" type="box" size="0.009 0.009 0.018"
              pos="0 0 0.018"/>
            <geom name="f2_tip_visual" class="visual" type="sphere" size="0.009" pos="0 0 0.036"
              material="tip"/>
            <geom name="f2_distal_collision" class="collision" type="box"
              size="0.009 0.009 0.018" pos="0 0 0.018"/>
            <geom name="f2_tip_collision" class="collision" type="sphere" size="0.009"
              pos="0 0 0.036"/>
            <site name="f2_distal_contact" class="contact_site" pos="0.009 0 0.018"
              quat="0.7071068 0 0.7071068 0"/>
            <site name="f2_tip_contact" class="contact_site" pos="0 0 0.045"/>
          </body>
        </body>
      </body>

      <body name="th_proximal" pos="-0.04 0 0">
        <joint name="th_j1" class="j1"/>
        <geom name="th_proximal_visual" class="visual" type="cylinder" size="0.011 0.01"
          pos="0 0 0.01" material="joint"/>
        <geom name="th_proximal_collision" class="collision" type="cylinder" size="0.011 0.01"
          pos="0 0 0.01"/>
        <body name="th_middle" pos="0 0 0.02">
          <joint name="th_j2" class="j2"/>
          <geom name="th_middle_visual" class="visual" type="box" size="0.009 0.009 0.025"
            pos="0 0 0.025"/>
          <geom name="th_middle_collision" class="collision" type="box" size="0.009 0.009 0.025"
            pos="0 0 0.025"/>
          <site name="th_middle_contact" class="contact_site" pos="0.009 0 0.025"
            quat="0.7071068 0 0.7071068 0"/>
          <body name="th_distal" pos="0 0 0.05">
            <joint name="th_j3" class="j3"/>
            <geom name="th_distal_visual" class="visual" type="box" size="0.009 0.009 0.018"
              pos="0 0 0.018"/>
            <geom name="th_tip_visual" class="visual" type="sphere" size="0.009" pos="0 0 0.036"
              material="tip"/>
            <geom name="th_distal_collision" class="collision" type="box"
              size="0.009 0.009 0.018" pos="0 0 0.018"/>
            <geom name="th_tip_collision" class="collision" type="sphere" size="0.009"
              pos="0 0 0.036"/>
            <site name="th_distal_contact" class="contact_site" pos="0.009 0 0.018"
              quat="0.7071068 0 0.7071068 0"/>
            <site name="th_tip_contact" class="contact_site" pos="0 0 0.045"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="palm" body2="f1_proximal"/>
    <exclude body1="f1_proximal" body2="f1_middle"/>
    <exclude body1="f1_middle" body2="f1_distal"/>
    <exclude body1="palm" body2="f2_proximal"/>
    <exclude body1="f2_proximal" body2="f2_middle"/>
    <exclude body1="f2_middle" body2="f2_distal"/>
    <exclude body1="palm" body2="th_proximal"/>
    <exclude body1="th_proximal" body2="th_middle"/>
    <exclude body1="th_middle" body2="th_distal"/>
  </contact>

  <actuator>
    <position name="f1_a1" joint="f1_j1" class="j1"/>
    <position name="f1_a2" joint="f1_j2" class="j2"/>
    <position name="f1_a3" joint="f1_j3" class="j3"/>
    <position name="f2_a1" joint="f2_j1" class="j1"/>
    <position name="f2_a2" joint="f2_j2" class="j2"/>
    <position name="f2_a3" joint="f2_j3" class="j3"/>
    <position name="th_a1" joint="th_j1" class="j1"/>
    <position name="th_a2" joint="th_j2" class="j2"/>
    <position name="th_a3" joint="th_j3" class="j3"/>
  </actuator>

  <keyframe>
    <!-- qpos/ctrl order: f1_j1..3, f2_j1..3, th_j1..3 -->
    <key name="open"
      qpos="0 -0.2 0.1 0 -0.2 0.1 0 -0.2 0.1"
      ctrl="0 -0.2 0.1 0 -0.2 0.1 0 -0.2 0.1"/>
    <!-- wraps a cylinder of radius 0.025 m, axis along y, resting on the palm -->
    <key name="power_wrap"
      qpos="0 0.442794 1.389833 0 0.442794 1.389833 0 0.442794 1.389833"
      ctrl="0 0.442794 1.389833 0 0.442794 1.389833 0 0.442794 1.389833"/>
    <!-- three fingertips on a sphere of radius 0.018 m centred 0.1 m above the palm -->
    <key name="pinch"
      qpos="0.540420 -0.168062 1.229781 -0.540420 -0.168062 1.229781 0.000000 -0.288552 1.325323"
      ctrl="0.540420 -0.168062 1.229781 -0.540420 -0.168062 1.229781 0.000000 -0.288552 1.325323"/>
  </keyframe>
</mujoco>
