# Case study 5.2 in MuJoCo: the same mission as kick_to_goal.yaml, the ball a rubber sphere the robot
# kicks by contact (no impact rule), the robot on servoed wheels that grip the floor. One number differs:
# the kick's speed along the line, gain_along, is half the paper's. At the paper's 0.30 m/s the robot meets
# the ball before its heading has settled on the ball-goal line (its inertia and the wheel servos' lag,
# which the kinematic world has not) and kicks it off the line: it scored in 1 of seeds 0-5 within the
# 40 s (8 kicks on average); at 0.15 m/s in all six (docs/physics.md, docs/physics_figures.py).
# Case study 5.2 of Antonelli, Arrichiello, Chiaverini (2008): kick a ball into a goal.
# The paper's numbers: the goal [1.20, 0.40] m, the rest position [0.80, 0.30] m, the safe and
# detection distances, the gains (lambda_a = 1, Lambda_b = I, lambda_c1 = 3, lambda_c2 = 30 cm/s,
# alpha = 0.8), 100 ms control sampling, saturations 23 cm/s and 100 deg/s, vision at 60 ms with
# errors up to 0.5 cm and 1 deg, 95 % of packets in ~70 ms. Ours (not in the paper): the field,
# the goal mouth's width, the start poses, the ball model, the kick distance, the tolerances of the
# transitions, the wait-state gain. In SI, lambda_c2 = 30 cm/s is gain_along = 0.30 m/s.
name: mujoco_kick_to_goal
description: In MuJoCo physics, kick the ball into the goal, then hold the rest position (paper, Sect. 5.2).

robot:
  model: unicycle
  preset: khepera_ii
  quantized: true
  control_point: {type: holonomic, heading_gain: 10.0, dead_speed: 0.004}  # below half a speed unit: stand still
  pose: [0.25, 0.10, 0.0]      # ours
  v_max: 0.23                  # [m/s]
  omega_max: 1.7453292519943295  # [rad/s] 100 deg/s
  radius: 0.04                 # [m] the Khepera II is ~8 cm across

world:
  field: {x_min: 0.0, x_max: 1.20, y_min: 0.0, y_max: 0.80}   # ours
  goal: {center: [1.20, 0.40], width: 0.30}                   # centre: the paper's; width: ours
  ball: {position: [0.60, 0.30], radius: 0.02, rolling_deceleration: 0.08, restitution: 0.6}
  rest: [0.80, 0.30]

tasks:
  obstacle_avoidance:          # task a: keep away from the ball while getting ready
    type: obstacle_avoidance
    obstacle: ball
    safe_distance: 0.08
    detection_distance: 0.10
    gain: 1.0
  move_to_goal:                # task b: to the kick point behind the ball on the ball-goal line
    type: move_to_goal
    target: kick_point
    kick_distance: 0.12        # [m] ours
    gain: 1.0
  move_to_rest:                # task b again, to the rest position
    type: move_to_goal
    target: rest
    gain: 1.0
  execute_kick:                # task c
    type: execute_kick
    gain_line: 3.0             # lambda_c1 [1/s]
    gain_along: 0.15           # [m/s] half the paper's lambda_c2: physics needs a slower kick (docs/physics.md)
    alpha: 0.8

coordination:
  method: nsb

supervisor:
  initial: prepare_kick
  states:
    prepare_kick:
      stack: [[obstacle_avoidance], [move_to_goal]]
    execute_kick:
      stack: [[execute_kick]]
    wait:
      stack: [[obstacle_avoidance], [move_to_goal]]
      gains: {move_to_goal: 0.3}   # slow: follow the ball from behind, wait to see
    hold_rest_position:
      stack: [[obstacle_avoidance], [move_to_rest]]
      gains: {move_to_rest: 0.5}   # lower gains at rest (paper)
  transitions:
    - {from: prepare_kick, to: hold_rest_position, when: {any: [{ball_in_goal: true}, {ball_out_of_field: true}]}}
    - {from: prepare_kick, to: execute_kick, when: {reached: {task: move_to_goal, tolerance: 0.02}}}
    - {from: execute_kick, to: wait, when: {not: {ball_stopped: true}}}
    - {from: execute_kick, to: prepare_kick, when: {timer: 5.0}}
    - {from: wait, to: hold_rest_position, when: {any: [{ball_in_goal: true}, {ball_out_of_field: true}]}}
    - {from: wait, to: prepare_kick, when: {ball_stopped: true}}

simulation:
  engine: mujoco               # rigid-body physics (pip install 'hqp-control[mujoco]'), docs/physics.md
  options: {timestep: 0.002}   # [s]
  dt: 0.1
  duration: 40.0
  seed: 0
  sensors: {period: 0.06, position_noise: 0.005, heading_noise: 0.017453292519943295}
  link: {delay: 0.07, late_fraction: 0.05, late_delay: 0.7}

outputs:
  figures: true
  goal_tolerance: 0.02
