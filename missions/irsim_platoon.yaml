# The paper's platoon in an IR-SIM world (missions/irsim/platoon.yaml): the mission's own tasks and
# supervisor drive IR-SIM's four differential-drive robots. The robots and the rock are the world's,
# by IR-SIM's names (robot_0 ... robot_3, obstacle_4); distances are between the points 5 cm ahead
# of the robots' centres (controller.offset): a pair's 0.55 m keeps two 0.2 m bodies 5 cm apart,
# the rock's 0.8 m (from its centre) keeps a body 5 cm off its 0.5 m circle. Needs the irsim extra.
name: irsim_platoon
description: Four IR-SIM robots form a 1 m square and take it past a rock, barycenter to [8, 5] m.

simulation:
  engine: irsim
  world: irsim/platoon.yaml
  duration: 30.0

controller:
  offset: 0.05

tasks:
  rock: {type: obstacle_clearance, obstacle: obstacle_4, safe_distance: 0.80, detection_distance: 1.40, gain: 2.0}
  neighbours: {type: robot_clearance, safe_distance: 0.55, detection_distance: 1.60, gain: 2.0}
  square:
    type: formation
    offsets: [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]   # [m] robot_0 ... robot_3
    gain: 1.0
  barycenter: {type: barycenter, goal: [8.0, 5.0], gain: 0.5}

coordination:
  method: hqp

supervisor:
  initial: go
  states:
    go:
      stack:
        - [rock]
        - [neighbours]
        - [square]
        - [barycenter]

outputs:
  figures: true
  goal_tolerance: 0.05
