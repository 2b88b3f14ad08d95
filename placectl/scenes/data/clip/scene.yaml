# A spring clip pushed straight down onto a DIN-like top-hat rail (issue 14): the snap feature is on the part. The
# clip's two arms hang on spring hinges; their hooks' chamfered undersides ride over the rail's edges, the arms
# spread and snap back under the edges: the click. Unlike the cover (a hook and a turn, the latch on the fixture)
# and the peg (no spring): a straight press. Written in mm and deg (the MJCF files in metres and radians).
scene: 1
name: clip
units: {length: mm, angle: deg}
part:
  mjcf: clip.xml                                 # 27 g: a 20 g bridge and two 3.5 g spring arms with hooks
fixture:
  mjcf: rail.xml                                 # static: the rail (along F's y) on its base block
  pose: {pos: [450, -150, 150], yaw: 0}          # the rail's top face centre in the UR5's base frame
  stand: {radius: 15, top: -12}                  # a post under the base block
gripper:
  tcp: [0, 0, 56.5, 0, 0, 0]                     # the cylinder's tip, 56.5 mm below the flange
  shape: {type: cylinder, radius: 12, mass: 0.3}
grasp:                                           # the clip under the gripper's tip, turned over (its z up, the TCP's down)
  pos: [0, 0, 6.5]                               # the 6 mm bridge and 0.5 mm of gap
  rpy: [180, 0, 0]
placed:
  pose: {pos: [0, 0, 0], rpy: [0, 0, 0]}         # the bridge seated on the rail's flanges
  margins: [13, 13, 13, 2.86, 2.86, 4]           # as Table 7-1
capture:
  - kind: joint                                  # snapped: each arm back within 2 deg of its stop
    joint: arm_left
    rest: 0
    above: 2
    reason: left arm held open (its hook not past the rail's edge)
  - kind: joint
    joint: arm_right
    rest: 0
    above: 2
    reason: right arm held open (its hook not past the rail's edge)
  - kind: points                                 # the hooks' tips (top inner corners) under the flanges
    points: [[-16, -10, -1.8], [-16, 10, -1.8], [16, -10, -1.8], [16, 10, -1.8]]
    min: [-17, -35, null]                        # x: at least 0.5 mm inside the edges (|x| = 17.5 mm); y: on the rail
    max: [17, 35, -1.5]                          # z: under the flanges' underside
    reason: hooks not under the rail's edges
force_bound: 100
operator:                                        # start above, approach with a small yaw and tilt, align, press
  pivot: [0, 0, -2]                              # the clip's centre between the hooks, near their tops' height
  start: {duration: 1, pos: [10, -15, 60], rpy: [4, -3, 12]}
  moves:
    - {duration: 2.0, pause: 0.3, pos: [1, -3, 12], rpy: [1.5, -1, 4]}    # approach, still turned and tilted a little
    - {duration: 1.0, pause: 0.35, pos: [0, 0, 4.5], rpy: [0, 0, 0]}      # aligned over the rail, hooks 1.2 mm above its edges
    - {duration: 1.2, pos: [0, 0, -2], rpy: [0, 0, 0]}                    # straight down: the click 0.3 mm before seating
  press: 0.7                                     # 0.7 mm past the seat (1 mm past the click)
