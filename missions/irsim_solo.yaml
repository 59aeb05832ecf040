# One IR-SIM robot (the world of missions/irsim/obstacles.yaml) driven by this mission's own tasks:
# set-based clearance from the world's circle (obstacle_1, from its centre: 0.5 m radius + 0.2 m body
# + 0.05 m offset + 0.05 m margin) and from its square (obstacle_2, a polygon: from its edges), the
# goal below. The IR-SIM names are the world's own. Needs the irsim extra.
name: irsim_solo
description: One IR-SIM robot past a circle and a square by the mission's own tasks, to [9, 5] m.

simulation:
  engine: irsim
  world: irsim/obstacles.yaml
  duration: 30.0

controller:
  offset: 0.05          # the controlled point ahead of the robot's centre [m]

tasks:
  circle: {type: obstacle_clearance, obstacle: obstacle_1, safe_distance: 0.80, detection_distance: 1.40, gain: 2.0}
  square: {type: obstacle_clearance, obstacle: obstacle_2, safe_distance: 0.30, detection_distance: 0.90, gain: 2.0}
  goal: {type: move_to_goal, target: [9.05, 5.0], gain: 1.0}   # the point 5 cm ahead; IR-SIM's goal [9, 5]

coordination:
  method: hqp

supervisor:
  initial: go
  states:
    go:
      stack:
        - [circle, square]
        - [goal]

outputs:
  figures: true
  goal_tolerance: 0.01
