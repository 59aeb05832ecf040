world:
  height: 12
  width: 12
  step_time: 0.1
  sample_time: 0.1
  offset: [-6, -6]
  collision_mode: 'unobstructed'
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
