# Priorities against RVO, in IR-SIM: 20 differential-drive robots on a circle of 5 m swap to the
# antipodal points (the world: missions/irsim/swap.yaml, IR-SIM's own circle distribution and
# goals). hqp drives every robot from one hierarchy: every pair's clearance (bodies 5 cm apart) on
# top, each robot's own goal below; IR-SIM steps the world and flags collisions and arrivals.
# Needs the irsim extra: pip install 'hqp-control[irsim]'. docs/irsim.md compares it with RVO.
name: irsim_swap
description: 20 robots swap across a circle in an IR-SIM world, hqp against collisions.

simulation:
  engine: irsim
  world: irsim/swap.yaml     # relative to this file
  duration: 60.0             # [s] at most; the run ends when every robot has arrived
  seed: 0

controller:
  sensing: world             # the world's obstacles (none here); lidar: only what each robot senses
  offset: 0.05               # [m] the controlled point ahead of each robot's centre
  margin: 0.05               # [m] kept between bodies
  gain: 2.0                  # [1/s] the clearance rows
  goal_gain: 1.0             # [1/s] each robot to its goal

coordination:
  method: hqp
