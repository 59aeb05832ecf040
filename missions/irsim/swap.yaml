# An IR-SIM world (not an hqp mission file): 20 differential-drive robots on a circle of 5 m, each
# to the antipodal point (IR-SIM's circle distribution sets those goals). Used by
# hqp.integrations.irsim's tests and docs/irsim.md; robots are 0.2 m discs at up to 1 m/s, 1 rad/s.
world:
  height: 12
  width: 12
  step_time: 0.1
  sample_time: 0.1
  offset: [-6, -6]
  collision_mode: 'unobstructed'   # count collisions, do not stop the robots
  control_mode: 'auto'

robot:
  - number: 20
    distribution: {name: 'circle', radius: 5.0, center: [0, 0]}
    kinematics: {name: 'diff'}
    shape: {name: 'circle', radius: 0.2}
    vel_min: [-1.0, -1.0]
    vel_max: [1.0, 1.0]
    goal_threshold: 0.1
    arrive_mode: position
