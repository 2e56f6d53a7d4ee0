# Simulated closed-loop trial: the wheelchair approaches a staircase (paper Table VI, "Staircase (stop)"). Street
# seed 1: block 0's staircase in front of a door, x in [4.08, 6.55], 4 steps of 0.155 m from y = 1.33 to the facade
# at y = 2.5.
name: Staircase
type: stop
street_seed: 1
start: {x: 5.3, y: -1.0, yaw: 1.5708}    # on the sidewalk, facing the staircase
start_jitter: {xy: 0.15, yaw: 0.05}
goal:
  # A goal image beyond the staircase's foot: a rollator's camera on the first step, facing the door.
  image: {x: 5.3, y: 1.48, yaw: 1.5708, mount: rollator}
feature_distance: 1.93      # m from the start to where the front casters reach the bottom step
time_limit: 40.0
rest_time: 1.0
