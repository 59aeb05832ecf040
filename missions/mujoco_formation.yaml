# The paper's platoon in MuJoCo: the same mission as formation.yaml, four rigid Khepera II on servoed
# wheels, their bodies able to touch (contacts reported in summary.json's world section).
# The paper's platoon (Sect. 3, "with reference to a generic platoon"): four Khepera II keep a
# square about their barycenter and take it to a goal past an obstacle. The robot is case 5.1's
# (limits, quantisation, the holonomic control point); the mission is ours: the numbers of issue 11.
# Priorities, highest first: each robot's obstacle avoidance, inter-robot avoidance, the square,
# the barycenter to the goal. Near the obstacle the square gives way (it is below both avoidance
# tasks) and is recovered once the obstacle is behind. SI units throughout.
name: mujoco_formation
description: In MuJoCo physics, four Khepera II keep a 0.20 m square, get round an obstacle at [0.60, 0.03] m, barycenter to [1.20, 0].

team:
  robot:
    model: unicycle
    preset: khepera_ii
    quantized: true
    control_point: {type: holonomic, heading_gain: 10.0}
    v_max: 0.05                      # [m/s]
    omega_max: 2.2689280275926285    # [rad/s] 130 deg/s
  pattern: {shape: polygon, size: 4, spacing: 0.20, center: [0.0, 0.0], heading: 0.0}   # r1..r4, from bottom left

world:
  obstacles:
    - {name: obstacle, center: [0.60, 0.03]}

tasks:
  obstacle_avoidance: {type: obstacle_avoidance, obstacle: obstacle, safe_distance: 0.08, detection_distance: 0.10, gain: 10.0}
  robot_avoidance: {type: robot_avoidance, safe_distance: 0.06, detection_distance: 0.08, gain: 10.0}
  square:
    type: formation
    offsets: [[-0.10, -0.10], [0.10, -0.10], [0.10, 0.10], [-0.10, 0.10]]   # [m] from the barycenter
    gain: 1.0
  barycenter: {type: barycenter, goal: [1.20, 0.0], gain: 0.5}

coordination:
  method: nsb
  alphas: {obstacle_avoidance: 1.2, robot_avoidance: 1.2, square: 0.6, barycenter: 0.4}    # motor_schema

supervisor:
  initial: go
  states:
    go:
      stack:
        - [obstacle_avoidance]
        - [robot_avoidance]
        - [square]
        - [barycenter]

simulation:
  engine: mujoco               # rigid-body physics (pip install 'hqp-control[mujoco]'), docs/physics.md
  options: {timestep: 0.002}   # [s]
  dt: 0.05
  duration: 60.0
  seed: 0

outputs:
  figures: true
  goal_tolerance: 0.02
