# A robot to a goal beside a wall, in a wind that pushes it toward the wall: the plug-in's task
# type keeps it 5 cm off, the plug-in's world blows. hqp run docs/examples/hqp_windy/mission.yaml
# once `pip install ./docs/examples/hqp_windy` has installed the plug-in.
name: windy_wall
description: To a goal along a wall, against a crosswind.

robot:
  control_point: {type: offset, offset: 0.02}
  pose: [0.0, 0.10, 0.0]
  v_max: 0.2
  omega_max: 3.0

tasks:
  wall: {type: keep_off_wall, point: [0.0, 0.0], normal: [0.0, 1.0], safe_distance: 0.05, gain: 2.0}
  goal: {type: move_to_goal, target: [1.0, 0.02], gain: 1.0}

supervisor:
  initial: go
  states:
    go: {stack: [[wall], [goal]]}

coordination: {method: hqp}

simulation:
  engine: windy
  dt: 0.05
  duration: 20.0
  options: {wind: [0.0, -0.05]}

outputs: {figures: false}
