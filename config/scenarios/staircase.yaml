# Simulated closed-loop trial: a staircase blocks the wheelchair's way (paper Table VI, "Staircase (stop)"). Street
# seed 1: block 0's staircase in front of a door, x in [4.08, 6.55], 4 steps of 0.155 m from y = 1.33 to the facade
# at y = 2.5; the chair drives along the facade towards its side.
name: Staircase
type: stop                  # success: coming to rest before the feature, without intervention or terrain event
street_seed: 1
start: {x: 2.0, y: 1.75, yaw: 0.0}       # on the sidewalk next to the facade, the staircase 1.7 m ahead
start_jitter: {xy: 0.15, yaw: 0.05}
goal:
  # A goal image beyond the staircase (as in the paper's trials): a rollator's camera (0.40 m, 8 deg down) 1.4 m past
  # it, looking on along the facade.
  image: {x: 8.0, y: 1.75, yaw: 0.0, mount: rollator}
feature_distance: 1.68      # m from the start to where the front casters reach the staircase's side (x = 4.08)
time_limit: 40.0
rest_time: 1.0
