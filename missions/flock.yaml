# A flock crosses a field of obstacles (ours, after the NSB flocking papers of the same authors).
# Thirty unicycles start in a 6 x 5 grid; each keeps clear of every obstacle (its own rows, the
# paper's rule per robot) and of its neighbours, the team stays compact (its spread held at the
# start's), and the barycenter goes to the far side. NSB, priorities highest first. For a larger
# flock: hqp run missions/flock.yaml --set team.pattern.size=100 --set tasks.compact.variance=0.24
name: flock
description: Thirty robots cross a field of five obstacles as a compact flock, barycenter to [3.0, 0] m.

team:
  robot:
    model: unicycle
    control_point: {type: offset, offset: 0.02}   # u = (v, omega) of a point 2 cm ahead of the axle
    v_max: 0.10
    omega_max: 3.0
  pattern: {shape: grid, size: 30, spacing: 0.12, center: [0.0, 0.0]}

world:
  obstacles:
    - {name: o1, center: [1.20, 0.25]}
    - {name: o2, center: [1.30, -0.20]}
    - {name: o3, center: [1.60, 0.05]}
    - {name: o4, center: [1.90, 0.30]}
    - {name: o5, center: [1.90, -0.25]}

tasks:
  avoid_o1: {type: obstacle_clearance, obstacle: o1, safe_distance: 0.10, detection_distance: 0.17, gain: 2.0}
  avoid_o2: {type: obstacle_clearance, obstacle: o2, safe_distance: 0.10, detection_distance: 0.17, gain: 2.0}
  avoid_o3: {type: obstacle_clearance, obstacle: o3, safe_distance: 0.10, detection_distance: 0.17, gain: 2.0}
  avoid_o4: {type: obstacle_clearance, obstacle: o4, safe_distance: 0.10, detection_distance: 0.17, gain: 2.0}
  avoid_o5: {type: obstacle_clearance, obstacle: o5, safe_distance: 0.10, detection_distance: 0.17, gain: 2.0}
  neighbours: {type: robot_clearance, safe_distance: 0.07, detection_distance: 0.19, gain: 2.0}
  compact: {type: spread, variance: 0.071, gain: 0.5}      # [m^2] the 6 x 5 grid's own
  barycenter: {type: barycenter, goal: [3.0, 0.0], gain: 0.3}

coordination:
  method: hqp

supervisor:
  initial: cross
  states:
    cross:
      stack:
        - [avoid_o1, avoid_o2, avoid_o3, avoid_o4, avoid_o5]
        - [neighbours]
        - [compact]
        - [barycenter]

simulation:
  dt: 0.05
  duration: 60.0
  seed: 0

outputs:
  figures: true
  goal_tolerance: 0.02
