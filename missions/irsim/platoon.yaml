# An IR-SIM world (not an hqp mission file): four differential-drive robots abreast and a circular
# rock ahead; missions/irsim_platoon.yaml drives them with its own tasks (a square, the barycenter
# to a goal past the rock). Their goals here only mark IR-SIM's arrival flags.
world:
  height: 10
  width: 10
  step_time: 0.1
  sample_time: 0.1
  offset: [0, 0]
  collision_mode: 'unobstructed'
  control_mode: 'auto'

robot:
  - number: 4
    distribution: {name: 'manual'}
    kinematics: {name: 'diff'}
    shape: {name: 'circle', radius: 0.2}
    state: [[1, 3.5, 0], [1, 4.5, 0], [1, 5.5, 0], [1, 6.5, 0]]
    goal: [[7.5, 4.5, 0], [8.5, 4.5, 0], [8.5, 5.5, 0], [7.5, 5.5, 0]]   # the square's places at the end
    vel_min: [-1.0, -1.0]
    vel_max: [1.0, 1.0]
    goal_threshold: 0.1
    arrive_mode: position

obstacle:
  - shape: {name: 'circle', radius: 0.5}
    state: [4.5, 5.9, 0]
