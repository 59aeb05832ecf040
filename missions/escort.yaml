# Escorting (ours, after the NSB entrapment/escorting tasks of the same authors): six Khepera II
# catch up with a target moving at 1 cm/s, in a line abreast, then switch formation and surround
# it on a hexagon, which they keep about the moving target past an obstacle. The target is the
# barycenter's goal (its velocity is fed forward); the supervisor switches formations when the
# barycenter has caught up. NSB, priorities highest first.
name: escort
description: Six robots catch up with a moving target in a line, then surround it on a hexagon past an obstacle.

team:
  robot:
    model: unicycle
    preset: khepera_ii
    control_point: {type: holonomic, heading_gain: 10.0}
    v_max: 0.05
    omega_max: 2.2689280275926285
  pattern: {shape: line, size: 6, spacing: 0.12, center: [-0.40, 0.0]}

world:
  obstacles:
    - {name: rock, center: [0.75, 0.16]}

tasks:
  avoid_rock: {type: obstacle_avoidance, obstacle: rock, safe_distance: 0.08, detection_distance: 0.11, gain: 10.0}
  apart: {type: robot_avoidance, safe_distance: 0.07, detection_distance: 0.09, gain: 10.0}
  line: {type: formation, pattern: {shape: line, spacing: 0.12}, gain: 1.0}
  ring: {type: formation, pattern: {shape: polygon, spacing: 0.15}, gain: 1.0}   # a hexagon, radius 15 cm
  target: {type: barycenter, goal: [0.20, 0.0], velocity: [0.01, 0.0], gain: 0.5}

coordination:
  method: nsb

supervisor:
  initial: catch_up
  states:
    catch_up:
      stack: [[avoid_rock], [apart], [line], [target]]
    surround:
      stack: [[avoid_rock], [apart], [ring], [target]]
  transitions:
    - {from: catch_up, to: surround, when: {reached: {task: target, tolerance: 0.03}}}

simulation:
  dt: 0.05
  duration: 90.0
  seed: 0

outputs:
  figures: true
  goal_tolerance: 0.01
