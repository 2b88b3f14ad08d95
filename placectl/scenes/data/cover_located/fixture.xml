<!-- The thesis's jig for the cover (placectl/scenes/data/cover/scene.yaml). Frame J: z up, origin on the jig's top
     face under the placed part's centre, y along the part (front -y: a pocket under a lip; back +y: a spring latch).
     - a pocket: a front wall and a roof (the lip) overhanging the part by 4 mm with 0.8 mm of play;
     - side rails with 1 mm of play each side;
     - the latch: a block on a slide joint along y, pushed towards the part by a spring of 1000 N/m preloaded with
       3 N against its stop (springref -3 mm), with a wedge tooth whose slope faces up and forwards. The part's back
       edge, turning down about its hinge, pushes the latch back and passes under the tooth; the latch snaps back.
     Numbers as first built (issues 1-13), so every figure measured on it stays bit for bit the same. -->
<mujoco model="cover_jig">
  <compiler angle="radian"/>
  <default>
    <geom condim="3" solref="0.004 1" solimp="0.95 0.99 0.001 0.5 2" friction="0.3 0.005 0.0001"/>
  </default>
  <asset>
    <mesh name="tooth" vertex="-0.008 -0.0025 0 -0.008 0.0005 0 -0.008 0.0005 0.004 0.008 -0.0025 0 0.008 0.0005 0 0.008 0.0005 0.004"/>
  </asset>
  <worldbody>
    <body name="jig">
      <geom name="base" type="box" size="0.032 0.07 0.006" pos="0 0 -0.006" rgba="0.55 0.55 0.6 1"/>
      <geom name="wall" type="box" size="0.026 0.002 0.0049" pos="0 -0.0425 0.0049" rgba="0.35 0.4 0.75 1"/>
      <geom name="roof" type="box" size="0.026 0.00425 0.0015" pos="0 -0.040249999999999994 0.0083"
            rgba="0.35 0.4 0.75 1"/>
      <geom name="rail_left" type="box" size="0.002 0.028 0.002" pos="-0.023 0 0.002" rgba="0.4 0.6 0.4 1"/>
      <geom name="rail_right" type="box" size="0.002 0.028 0.002" pos="0.023 0 0.002" rgba="0.4 0.6 0.4 1"/>
      <body name="latch" pos="0 0.0405 0">
        <joint name="latch" type="slide" axis="0 1 0" range="0 0.008" limited="true" stiffness="1000"
               springref="-0.003" damping="3" armature="0.005" solreflimit="0.004 1"/>
        <geom name="latch_block" type="box" size="0.008 0.004 0.0034000000000000002" pos="0 0.004 0.0034000000000000002"
              mass="0.020000000000000004" rgba="0.85 0.3 0.3 1"/>
        <geom name="latch_tooth" type="mesh" mesh="tooth" pos="0 0 0.0068000000000000005" mass="0.005000000000000001"
              rgba="0.95 0.45 0.45 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
