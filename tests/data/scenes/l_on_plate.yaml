# An L-shaped bracket (OBJ, not convex: its hull is 64 % larger) on the plate: refused as it is.
# tests/test_scene_check.py accepts it with non_convex: hull.
scene: 1
name: l-on-plate
units: {length: mm, angle: deg}
part:
  meshes: [{file: l_bracket.obj}]
  mass: 0.03
fixture:
  meshes: [{file: plate.obj}]
  pose: {pos: [450, -150, 150], yaw: 0}
  stand: {radius: 15, top: -10}
gripper:
  tcp: [0, 0, 56.5, 0, 0, 0]
  shape: {type: cylinder, radius: 12}
grasp: {pos: [0, 0, 5.5], rpy: [180, 0, 0]}      # the L hangs under the cup, turned over
placed:
  pose: {pos: [0, 0, 5], rpy: [0, 0, 0]}           # resting on the plate
  margins: [13, 13, 13, 3, 3, 4]
capture:
  - kind: points                                   # two corners of the L on the plate
    points: [[-20, -20, -5], [20, -20, -5]]
    max: [null, null, 0.5]
