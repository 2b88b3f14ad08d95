<!-- The thesis's cover part (placectl/scenes/data/cover/scene.yaml): an 80 x 40 x 6 mm plate of 50 g whose front
     edge is a capsule that acts as a hinge. Frame: the plate's centre, x across, y along (front: -y), z up.
     Numbers are written as the floats the scene was first built with (issues 1-13, placectl/sim/jig.py of then),
     so the physics and every figure measured on it are bit for bit the same. -->
<mujoco model="cover_part">
  <compiler angle="radian"/>
  <default>
    <geom condim="3" solref="0.004 1" solimp="0.95 0.99 0.001 0.5 2" friction="0.3 0.005 0.0001"/>
  </default>
  <worldbody>
    <body name="cover">
      <geom name="plate" type="box" size="0.02 0.0385 0.003" pos="0 0.0015 0" mass="0.045000000000000005"
            rgba="0.9 0.8 0.2 1"/>
      <geom name="hinge" type="capsule" size="0.003" fromto="-0.02 -0.037 0 0.02 -0.037 0" mass="0.0049999999999999975"
            rgba="0.9 0.65 0.1 1"/>
    </body>
  </worldbody>
</mujoco>
