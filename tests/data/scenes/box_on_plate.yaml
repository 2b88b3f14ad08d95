# A part and a fixture made of meshes (tests/test_scene_check.py): a 40 x 20 x 10 mm box (binary STL) of 30 g
# laid on a 60 x 60 x 10 mm plate (OBJ). Lengths in mm, angles in deg.
scene: 1
name: box-on-plate
units: {length: mm, angle: deg}
part:
  meshes: [{file: box_part.stl}]
  mass: 0.03
fixture:
  meshes: [{file: plate.obj}]
  pose: {pos: [450, -150, 150], yaw: 0}
  stand: {radius: 15, top: -10}
gripper:
  tcp: [0, 0, 56.5, 0, 0, 0]
  shape: {type: cylinder, radius: 12}
grasp: {pos: [0, 0, 5.5], rpy: [180, 0, 0]}      # the box hangs under the cup, turned over
placed:
  pose: {pos: [0, 0, 5], rpy: [0, 0, 0]}           # resting on the plate
  margins: [13, 13, 13, 3, 3, 4]
capture:
  - kind: points                                   # the box's bottom corners on the plate
    points: [[-20, -10, -5], [20, 10, -5]]
    max: [null, null, 0.5]
operator:                                          # down from 60 mm above, turned 10 deg, onto the plate
  pivot: [0, 0, -5]
  start: {duration: 1, pos: [0, 0, 60], rpy: [0, 0, 10]}
  moves:
    - {duration: 2, pause: 0.3, pos: [0, 0, 10], rpy: [0, 0, 0]}
    - {duration: 1, pos: [0, 0, 0], rpy: [0, 0, 0]}
  press: 0.5
