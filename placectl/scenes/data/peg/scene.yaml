# The peg-in-hole scene: a 12 mm steel peg into a blind hole of 12.5 mm (0.5 mm of diametral clearance), 20 mm
# deep, with a 0.5 mm x 45 deg chamfer at its entry. Unlike the cover there is no snap: the peg has to come down
# straight over the hole. Within about 0.8 mm of its axis the chamfer steers it in with a few newtons; further
# off, its edge lands on the block's top and the arm, pushing on, forces it over the edge (about 50 N at 1 mm,
# and the simulated arm and gripper yield enough that even 2 mm off it goes in below 100 N): hence a force bound
# of 25 N, what a sliding fit may take (the clean insertion peaks at 2 N, a learner's 1 mm press at 8 N).
# Lengths in mm and angles in degrees here; the MJCF files keep MuJoCo's metres.
scene: 1
name: peg
units: {length: mm, angle: deg}
part:
  mjcf: peg.xml            # frame P: the peg's centre, z along its axis
fixture:
  mjcf: block.xml          # frame F: z up, origin at the hole's bottom centre (benchmarks/experiments/peg_block.py)
  pose: {pos: [450, -150, 150], yaw: 0}
  stand: {radius: 15, top: -12}
gripper:
  tcp: [0, 0, 56.5, 0, 0, 0]
  shape: {type: cylinder, radius: 12, mass: 0.3}
grasp:                     # the peg's top face 0.5 mm under the gripper's tip, the peg pointing down
  pos: [0, 0, 20.5]
  rpy: [180, 0, 0]
placed:
  pose: {pos: [0, 0, 20], rpy: [0, 0, 0]}   # the peg's bottom on the hole's bottom
  margins: [13, 13, 13, 2.86, 2.86, 4]
capture:
  - kind: points
    points: [[6, 0, -20], [-6, 0, -20], [0, 6, -20], [0, -6, -20]]   # the peg's bottom rim
    min: [-6.5, -6.5, null]
    max: [6.5, 6.5, 3]
    reason: the peg's bottom is not down in the hole (on the chamfer or the block, or stuck part-way)
force_bound: 25           # N: more means the peg was forced over the hole's edge (or jammed)
operator:
  pivot: [0, 0, -20]       # the peg's bottom centre
  start: {duration: 1, pos: [18, -12, 75], rpy: [6, -8, 25]}
  moves:
    - {duration: 1.8, pause: 0.3, pos: [1.5, -1.0, 30], rpy: [2, -2, 8]}   # approach, still turning
    - {duration: 1.0, pause: 0.4, pos: [0, 0, 22], rpy: [0, 0, 0]}         # align 2 mm over the hole
    - {duration: 1.6, pause: 0.2, pos: [0, 0, 0], rpy: [0, 0, 0]}          # straight down to the bottom
  press: 0.5
search:                    # the search's first goal step: the capture window is +-0.75 mm, appendix E's 10 mm too coarse
  goal_step: [1, 0.5]
