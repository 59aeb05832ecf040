# missions/irsim_solo.yaml from the robot's LiDAR alone: its own task keeps the controlled point 0.30 m
# from every return of its 360-beam lidar2d (the nearest of each cluster of neighbouring beams), and
# the world's obstacle list is not read. For nsb: --set tasks.sensed.type=lidar_avoidance
# --set coordination.method=nsb. Needs the irsim extra.
name: irsim_solo_lidar
description: One IR-SIM robot to [9, 5] m past what its LiDAR returns, by the mission's own tasks.

simulation:
  engine: irsim
  world: irsim/obstacles.yaml
  duration: 30.0

controller:
  offset: 0.05

tasks:
  sensed: {type: lidar_clearance, safe_distance: 0.30, within: 0.90, gain: 2.0}   # body + offset + margin
  goal: {type: move_to_goal, target: [9.05, 5.0], gain: 1.0}

coordination:
  method: hqp

supervisor:
  initial: go
  states:
    go:
      stack:
        - [sensed]
        - [goal]

outputs:
  figures: true
  goal_tolerance: 0.01
