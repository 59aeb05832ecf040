# An IR-SIM world (not an hqp mission file): one differential-drive robot with a 2D LiDAR crosses to
# a goal past a circular and a square obstacle. Used by hqp.integrations.irsim's tests: with the
# obstacles known from the world, and known only from the LiDAR.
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
    sensors:
      - {name: 'lidar2d', range_min: 0, range_max: 2.0, angle_range: 6.28, number: 360, noise: False, offset: [0, 0, 0]}

obstacle:
  - shape: {name: 'circle', radius: 0.5}
    state: [4, 5.1, 0]
  - shape: {name: 'polygon', vertices: [[6.5, 4.1], [7.3, 4.1], [7.3, 4.9], [6.5, 4.9]]}   # its top corner in the way
    state: [0, 0, 0]
