<!--
  The squeeze test's scene (planner.hand.squeeze, docs/design.md section 7): the hand
  with the contact solver of DexGraspBench's and Dexonomy's MuJoCo evaluators.

  - No gravity: the disturbances are the only external forces.
  - Elliptic friction cones with impratio 10 and 2 no-slip iterations: a contact sticks
    until its tangential force reaches mu times its normal force (MuJoCo's defaults,
    impratio 1 and no no-slip pass, make friction a viscous damper that creeps).
  - The other solver settings are written out so that the protocol does not move
    with MuJoCo's defaults.
  - Class hand_contact: the contact parameters of the hand's collision geoms
    (stiff: the fingertips do not sink millimetres into a light object). MJCF cannot
    re-class the included hand's geoms, so planner.hand.scene.build_scene gives this
    class's solref and solimp to every hand geom named *_collision. MuJoCo averages a
    contact's parameters over its two geoms (equal solmix): hand-object contacts get
    the mean of these and the object's (MuJoCo's defaults).

  The object is added by build_scene (a free body "object").
-->
<mujoco model="salisbury_hand squeeze">
  <include file="salisbury_hand.xml"/>

  <option timestep="0.002" integrator="implicitfast" solver="Newton" iterations="100"
    tolerance="1e-8" ls_iterations="50" cone="elliptic" impratio="10" noslip_iterations="2"
    gravity="0 0 0"/>

  <default>
    <default class="hand_contact">
      <geom solref="0.005 1" solimp="0.5 0.99 0.0001 0.5 2"/>
    </default>
  </default>
</mujoco>
