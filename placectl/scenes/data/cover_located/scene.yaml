# The thesis's cover and jig (as scenes/data/cover, whose files these are), with two touch-offs before the
# placement: the held part, flat, 1.5 mm above the jig's base, is moved slowly against the outer face of the left
# side rail (x) and of the front wall (y) until it feels 5 N; the program is shifted by how far each stopped from
# where it stops in the nominal cell (placectl/sim/locate.py). docs/experiments.md, "Locating the jig".
scene: 1
name: cover_located
units: {length: m, angle: rad}
part:
  mjcf: part.xml
fixture:
  mjcf: fixture.xml
  pose: {pos: [0.45, -0.15, 0.15], yaw: 0.0}     # the jig's top face centre in the UR5's base frame
  stand: {radius: 0.015, top: -0.012}            # the carousel post under the jig
gripper:
  tcp: [0, 0, 0.056499999999999995, 0, 0, 0]     # the suction cup's tip: 60 mm to the part's centre less 3.5 mm
  shape: {type: cylinder, radius: 0.012, mass: 0.3}
grasp:                                           # the part hangs under the cup, turned over (its z down)
  pos: [0, 0, 0.0035]                            # half the part's thickness and 0.5 mm of gap
  rpy: [3.141592653589793, 0, 0]
placed:
  pose: {pos: [0, 0, 0.003], rpy: [0, 0, 0]}     # resting on the jig's face
  margins: [0.013, 0.013, 0.013, 0.05, 0.05, 0.07]   # Table 7-1
capture:
  - kind: joint                                  # the latch snapped back: at most 0.5 mm off its stop
    joint: latch
    rest: 0
    above: 0.0005
    reason: latch held open
  - kind: points                                 # the part's back top corners under the latch tooth
    points: [[-0.02, 0.04, 0.003], [0.02, 0.04, 0.003]]
    min: [null, 0.0385, null]                    # 0.5 mm of overlap under the 2.5 mm tooth
    max: [null, null, 0.0071]                    # below its underside (6.8 mm) with 0.3 mm of contact softness
    reason: part not under the latch tooth
force_bound: 100
operator:                                        # the thesis's operator: a yaw change, a roll change, the hook, the turn
  pivot: [0, -0.037, 0]                          # the hinge
  start: {duration: 1, pos: [0, -0.019, 0.063], rpy: [0.4886921905584123, 0, 0.2617993877991494]}   # tilted 28 deg, turned 15 deg
  moves:
    - {duration: 2.2, pause: 0.35, pos: [0, -0.031, 0.015], rpy: [0.4886921905584123, 0, 0]}    # approach
    - {duration: 1.0, pause: 0.3, pos: [0, -0.031, 0.0033], rpy: [0.4886921905584123, 0, 0]}    # down behind the lip
    - {duration: 1.0, pause: 0.35, pos: [0, -0.037, 0.0033], rpy: [0.4886921905584123, 0, 0]}   # the hook
    - {duration: 1.8, pos: [0, -0.037, 0.003], rpy: [0, 0, 0]}                                 # the turning click
  press: 0.0005
locate:                                          # touch-offs (schemas/scene_file.py Probe), in the jig's frame
  lift: 0.03                                     # each probe comes down from 30 mm above its start
  probes:
    - axis: x                                    # the part turned -90 deg: its flat back end against the left rail's outer face (x -25 mm)
      start: {pos: [-0.072, 0, 0.0045], rpy: [0, 0, -1.5707963267948966]}
      direction: 1
      travel: 0.016
      speed: 0.01
      force: 5
    - axis: y                                    # the part's back edge against the front wall's outer face (y -44.5 mm)
      start: {pos: [0, -0.0915, 0.0045], rpy: [0, 0, 0]}
      direction: 1
      travel: 0.016
      speed: 0.01
      force: 5
