# One differential-drive robot with a 2D LiDAR crosses an IR-SIM world to its goal past a circle and
# a square (the world: missions/irsim/obstacles.yaml). `--set controller.sensing=lidar` keeps the
# robot clear of what its LiDAR returns only, not of the world's obstacle list. Needs the irsim extra.
name: irsim_obstacles
description: One robot past a circle and a square in an IR-SIM world, from the world's list or its LiDAR.

simulation:
  engine: irsim
  world: irsim/obstacles.yaml
  duration: 30.0

controller:
  sensing: world
  margin: 0.05

coordination:
  method: hqp
