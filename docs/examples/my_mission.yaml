# The tutorial's mission (docs/mission_tutorial.md), as it stands at its end.
name: my_mission
description: Two obstacles, a pause at a midpoint, then the goal.

robot:
  model: unicycle
  preset: khepera_ii
  quantized: true
  control_point: {type: holonomic, heading_gain: 10.0}
  pose: [0.0, 0.0, 0.0]
  v_max: 0.05
  omega_max: 2.2689280275926285

world:
  obstacles:
    - {name: obstacle, center: [0.20, -0.05]}
    - {name: rock, center: [0.32, 0.00]}

tasks:
  obstacle_avoidance:
    type: obstacle_avoidance
    obstacle: obstacle
    safe_distance: 0.08
    detection_distance: 0.10
    gain: 10.0
  avoid_rock:
    type: obstacle_avoidance
    obstacle: rock
    safe_distance: 0.06
    detection_distance: 0.08
    gain: 10.0
  to_midpoint: {type: move_to_goal, target: [0.25, 0.10], gain: 1.0}
  move_to_goal: {type: move_to_goal, target: [0.40, -0.03], gain: 1.0}

coordination:
  method: nsb

supervisor:
  initial: first
  states:
    first: {stack: [[obstacle_avoidance, avoid_rock], [to_midpoint]]}
    pause: {stack: [[to_midpoint]], gains: {to_midpoint: 2.0}}
    second: {stack: [[obstacle_avoidance, avoid_rock], [move_to_goal]]}
  transitions:
    - {from: first, to: pause, when: {reached: {task: to_midpoint, tolerance: 0.01}}}
    - {from: pause, to: second, when: {timer: 2.0}}

simulation:
  dt: 0.05
  duration: 30.0
  seed: 0
