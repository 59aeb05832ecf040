# Ours: a supervisor with more states than the paper's. A unicycle driven through a point 3 cm
# ahead of its axle (u = (v, omega), the limits as bounds of the QP) patrols three waypoints
# around a pillar, pausing 1 s at each: transitions on "reached" and on a timer.
name: patrol
description: Patrol three waypoints around a pillar, pausing at each; offset point, hqp.

robot:
  model: unicycle
  control_point: {type: offset, offset: 0.03}
  pose: [0.10, 0.10, 0.0]
  v_max: 0.08
  omega_max: 2.0

world:
  obstacles: [{name: pillar, center: [0.40, 0.30]}]
  field: {x_min: 0.0, x_max: 0.80, y_min: 0.0, y_max: 0.60}

tasks:
  clearance: {type: obstacle_clearance, obstacle: pillar, safe_distance: 0.10, gain: 2.0}
  field: {type: stay_in_field, margin: 0.05, gain: 2.0}
  to_a: {type: move_to_goal, target: [0.70, 0.30], gain: 1.0}
  to_b: {type: move_to_goal, target: [0.40, 0.55], gain: 1.0}
  to_c: {type: move_to_goal, target: [0.10, 0.30], gain: 1.0}

coordination:
  method: hqp
  solver: daqp

supervisor:
  initial: go_a
  states:
    go_a: {stack: [[clearance, field], [to_a]]}
    at_a: {stack: [[clearance, field], [to_a]], gains: {to_a: 2.0}}
    go_b: {stack: [[clearance, field], [to_b]]}
    at_b: {stack: [[clearance, field], [to_b]], gains: {to_b: 2.0}}
    go_c: {stack: [[clearance, field], [to_c]]}
    at_c: {stack: [[clearance, field], [to_c]], gains: {to_c: 2.0}}
  transitions:
    - {from: go_a, to: at_a, when: {reached: {task: to_a, tolerance: 0.01}}}
    - {from: at_a, to: go_b, when: {timer: 1.0}}
    - {from: go_b, to: at_b, when: {reached: {task: to_b, tolerance: 0.01}}}
    - {from: at_b, to: go_c, when: {timer: 1.0}}
    - {from: go_c, to: at_c, when: {reached: {task: to_c, tolerance: 0.01}}}
    - {from: at_c, to: go_a, when: {timer: 1.0}}

simulation:
  dt: 0.05
  duration: 60.0
  seed: 0

outputs:
  figures: true
