# Case study 5.1 in MuJoCo: the same mission as move_to_goal.yaml, the Khepera II a rigid body on two
# servoed wheels that grip the floor (hqp/worlds/mujoco_model.py). Only the world differs.
# Case study 5.1 of Antonelli, Arrichiello, Chiaverini (2008): move to a goal past an
# obstacle, Khepera II as a unicycle, 50 ms sampling. SI units throughout.
# The paper's numbers: goal, obstacle, safe and detection distances, gains, sampling time,
# saturations, quantisation. Ours (the paper does not give them): the start pose, the
# heading controller's gain, the motor-schema alphas (those of the paper's Fig. 7).
name: mujoco_move_to_goal
description: In MuJoCo physics, move to the goal [0.40, -0.03] m past an obstacle at [0.20, -0.05] m (paper, Sect. 5.1).

robot:
  model: unicycle
  preset: khepera_ii
  quantized: true              # ~0.8 cm/s and ~9 deg/s steps of the Khepera II's wheel speeds
  control_point:
    type: holonomic            # u = desired velocity of the robot's centre, as in the paper
    heading_gain: 10.0         # [1/s] our heading controller (the paper's ref. [16] is not given)
  pose: [0.0, 0.0, 0.0]        # [m, m, rad] ours
  v_max: 0.05                  # [m/s] 5 cm/s
  omega_max: 2.2689280275926285  # [rad/s] 130 deg/s

world:
  obstacles:
    - name: obstacle
      center: [0.20, -0.05]    # [m]

tasks:
  obstacle_avoidance:
    type: obstacle_avoidance
    obstacle: obstacle
    safe_distance: 0.08        # d [m]
    detection_distance: 0.10   # [m]
    gain: 10.0                 # lambda_1 [1/s]
  move_to_goal:
    type: move_to_goal
    target: [0.40, -0.03]      # [m]
    gain: 1.0                  # Lambda_2 [1/s]

coordination:
  method: nsb                  # nsb | strict | hqp | weighted | layered | motor_schema
  alphas:                      # alpha_i for motor_schema and weighted (paper, Fig. 7)
    obstacle_avoidance: 1.2
    move_to_goal: 0.4

supervisor:
  initial: go
  states:
    go:
      stack:
        - [obstacle_avoidance]
        - [move_to_goal]

simulation:
  engine: mujoco               # rigid-body physics (pip install 'hqp-control[mujoco]'), docs/physics.md
  options: {timestep: 0.002}   # [s] 25 physics steps a control step
  dt: 0.05                     # [s]
  duration: 20.0               # [s]
  seed: 0

outputs:
  figures: true
  animation: false
