# Ours: what the paper could not do. A Khepera II, commanded by its wheel speeds, crosses a
# cluttered corridor. Every obstacle is a set-based task (distance >= 8 cm, inequality rows that
# bind only near their bound), the corridor's walls too, all at the top level; move-to-goal is
# below. The wheel-speed limit is a bound of every QP, so the limit never breaks the priorities:
# method hqp, one QP per level (DAQP).
name: corridor
description: Cross a cluttered corridor on wheel-speed control, set-based obstacles, hqp.

robot:
  model: differential_drive
  preset: khepera_ii
  quantized: false
  control_point: {type: wheels, offset: 0.02}
  wheel_speed_max: 12.5          # [rad/s] = 10 cm/s at the rim
  pose: [0.05, 0.20, 0.0]
  v_max: 0.10
  omega_max: 3.0

world:
  field: {x_min: 0.0, x_max: 1.40, y_min: 0.0, y_max: 0.40}   # the corridor
  obstacles:
    - {name: o1, center: [0.30, 0.16]}
    - {name: o2, center: [0.50, 0.30]}
    - {name: o3, center: [0.70, 0.12]}
    - {name: o4, center: [0.90, 0.26]}
    - {name: o5, center: [1.10, 0.14]}

tasks:
  clear_o1: {type: obstacle_clearance, obstacle: o1, safe_distance: 0.08, gain: 2.0}
  clear_o2: {type: obstacle_clearance, obstacle: o2, safe_distance: 0.08, gain: 2.0}
  clear_o3: {type: obstacle_clearance, obstacle: o3, safe_distance: 0.08, gain: 2.0}
  clear_o4: {type: obstacle_clearance, obstacle: o4, safe_distance: 0.08, gain: 2.0}
  clear_o5: {type: obstacle_clearance, obstacle: o5, safe_distance: 0.08, gain: 2.0}
  walls: {type: stay_in_field, margin: 0.04, gain: 2.0}
  move_to_goal: {type: move_to_goal, target: [1.32, 0.20], gain: 0.5}

coordination:
  method: hqp
  solver: daqp

supervisor:
  initial: cross
  states:
    cross:
      stack:
        - [clear_o1, clear_o2, clear_o3, clear_o4, clear_o5, walls]
        - [move_to_goal]

simulation:
  dt: 0.05
  duration: 40.0
  seed: 0

outputs:
  figures: true
  goal_tolerance: 0.005
