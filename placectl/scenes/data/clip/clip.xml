<!-- The part of the clip-on-rail scene (scene.yaml): a spring clip that snaps onto the rail (rail.xml).

     Part frame P (z up when placed): origin at the middle of the bridge's underside, y along the rail. The
     bridge is 36 mm across the rail (x), 30 mm along it and 6 mm thick (20 g). Two arms (3.5 g each, with
     their hooks) hang from hinges at the bridge's top outer edges (x = +-19 mm, z = 6 mm), axes along the
     rail, turned so that a positive angle opens either arm. Each arm is a 2 mm plate, 20 mm along the rail,
     down to z = -5.8 mm, ending in a hook that points inwards: a flat top at z = -1.8 mm (0.3 mm under the
     rail's flanges when seated: the click comes 0.3 mm before the seat), its tip at |x| = 16 mm (1.5 mm under
     the flange), a 2 mm vertical land at the tip, then a 45 degree chamfer on the underside down to the arm's
     inner face. The chamfers ride over the rail's edges and spread the arms (by about 10 degrees); past the
     edges the springs snap them back onto their stops: the click. A press that stops short leaves the lands
     against the edges: the arms held open, the clip held by their friction.

     Spring of each hinge: stiffness 0.06 N m/rad, springref -0.155 rad (a preload of 0.0093 N m, about 1 N at the
     hook, against the range stop at 0: the arm's rest), damping 0.0005 N m s/rad (about half critical),
     armature 5e-6 kg m^2 (keeps the light arm's spring, about 110 rad/s, well inside the 2 ms timestep).
     Pressed by the simulated UR5 the snap takes about 12 N; with stiffer springs (0.17 N m/rad, about 30 N)
     the UR5 lagged its command by 2 mm and the clip tipped. Units: metres, radians. -->
<mujoco model="clip">
  <compiler angle="radian"/>
  <default>
    <default class="clip">
      <geom condim="3" solref="0.004 1" solimp="0.95 0.99 0.001 0.5 2" friction="0.3 0.005 0.0001"
            rgba="0.2 0.5 0.85 1"/>
      <joint type="hinge" axis="0 -1 0" range="0 0.5" limited="true" stiffness="0.06" springref="-0.155"
             damping="0.0005" armature="5e-6" solreflimit="0.004 1" solimplimit="0.95 0.99 0.001 0.5 2"/>
    </default>
  </default>
  <asset>
    <!-- the hook's cross-section in its arm's frame (x, z) [mm]: top inner (-3, -7.8), top outer (-1, -7.8),
         bottom outer (-1, -11.8), tip bottom (-3, -9.8); a prism 20 mm along y -->
    <mesh name="hook" vertex="-0.003 -0.01 -0.0078  -0.001 -0.01 -0.0078  -0.001 -0.01 -0.0118  -0.003 -0.01 -0.0098
                              -0.003  0.01 -0.0078  -0.001  0.01 -0.0078  -0.001  0.01 -0.0118  -0.003  0.01 -0.0098"/>
  </asset>
  <worldbody>
    <body name="clip" childclass="clip">
      <geom name="bridge" type="box" size="0.018 0.015 0.003" pos="0 0 0.003" mass="0.02"/>
      <body name="arm_right" pos="0.019 0 0.006">
        <joint name="arm_right"/>
        <geom name="arm_right" type="box" size="0.001 0.01 0.0059" pos="0 0 -0.0059" mass="0.003"/>
        <geom name="hook_right" type="mesh" mesh="hook" mass="0.0005" rgba="0.15 0.4 0.75 1"/>
      </body>
      <body name="arm_left" pos="-0.019 0 0.006" quat="0 0 0 1">
        <joint name="arm_left"/>
        <geom name="arm_left" type="box" size="0.001 0.01 0.0059" pos="0 0 -0.0059" mass="0.003"/>
        <geom name="hook_left" type="mesh" mesh="hook" mass="0.0005" rgba="0.15 0.4 0.75 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
