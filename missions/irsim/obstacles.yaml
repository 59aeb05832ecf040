# An IR-SIM world (not an hqp mission file): one differential-drive robot crosses to a goal past a
# circular and a square obstacle. Used by hqp.integrations.irsim's tests.
world:
  height: 10
  width: 10
  step_time: 0.1
  sample_time: 0.1
  offset: [0, 0]
  collision_mode: 'unobstructed'
  control_mode: 'auto'

robot:
  - kinematics: {name: 'diff'}
    shape: {name: 'circle', radius: 0.2}
    state: [1, 5, 0]
    goal: [9, 5, 0]
    vel_min: [-1.0, -1.0]
    vel_max: [1.0, 1.0]
    goal_threshold: 0.1
    arrive_mode: position

obstacle:
  - shape: {name: 'circle', radius: 0.5}
    state: [4, 5.1, 0]
  - shape: {name: 'polygon', vertices: [[6.5, 4.1], [7.3, 4.1], [7.3, 4.9], [6.5, 4.9]]}   # its top corner in the way
    state: [0, 0, 0]
