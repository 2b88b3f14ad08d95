<mujoco model="peg">
  <!-- The part of the peg-in-hole scene: a steel peg 12 mm across and 40 mm long, 35 g.
       Frame P: at the peg's centre, z along its axis (the gripper holds its top face, the bottom goes in
       first). Lengths in metres. -->
  <default>
    <default class="peg">
      <geom solref="0.004 1" solimp="0.95 0.99 0.001 0.5 2" friction="0.3 0.005 0.0001" condim="3"
            rgba="0.75 0.76 0.8 1"/>
    </default>
  </default>
  <worldbody>
    <body name="peg" childclass="peg">
      <geom name="peg" type="cylinder" size="0.006 0.02" mass="0.035"/>
    </body>
  </worldbody>
</mujoco>
