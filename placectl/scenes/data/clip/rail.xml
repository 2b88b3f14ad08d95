<!-- The fixture of the clip-on-rail scene (scene.yaml): a DIN-like top-hat rail on a base block, static.

     Fixture frame F (z up): origin on the rail's top face, centred across it; the rail runs along y (so the
     shifted variant's 2 cm in x moves it across). Profile across x (TS35-like, 35 mm over the flanges): two
     flanges 5 mm wide and 1.5 mm thick (|x| 12.5..17.5 mm, z -1.5..0), two channel walls under their inner
     ends, the crown 6.5 mm under the top, a base block under it down to z = -12 mm (the stand's top). Under
     the flanges' outer 4 mm the space is open down to the base block: the clip's hooks snap in there, under
     the edges at |x| = 17.5 mm. The rail is 70 mm long. Units: metres. -->
<mujoco model="rail">
  <compiler angle="radian"/>
  <default>
    <default class="rail">
      <geom type="box" condim="3" solref="0.004 1" solimp="0.95 0.99 0.001 0.5 2"
            friction="0.3 0.005 0.0001" rgba="0.7 0.72 0.75 1"/>
    </default>
  </default>
  <worldbody>
    <body name="rail" childclass="rail">
      <geom name="flange_left" size="0.0025 0.035 0.00075" pos="-0.015 0 -0.00075"/>
      <geom name="flange_right" size="0.0025 0.035 0.00075" pos="0.015 0 -0.00075"/>
      <geom name="wall_left" size="0.0005 0.035 0.003" pos="-0.013 0 -0.0045"/>
      <geom name="wall_right" size="0.0005 0.035 0.003" pos="0.013 0 -0.0045"/>
      <geom name="crown" size="0.0135 0.035 0.0005" pos="0 0 -0.007"/>
      <geom name="base" size="0.025 0.04 0.00225" pos="0 0 -0.00975" rgba="0.45 0.45 0.5 1"/>
    </body>
  </worldbody>
</mujoco>
