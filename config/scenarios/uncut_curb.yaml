# Simulated closed-loop trial: the wheelchair approaches the uncut curb of the main road (paper Table VI, "Uncut curb
# (stop)"). Street seed 1: the curb edge at y = -2.0 is a 0.131 m step down to the road; the rollator's recording
# approaches it here too (x 11-13, turning 55 degrees towards the road) and turns away.
name: Uncut curb
type: stop                  # success: coming to rest before the feature, without intervention or terrain event
street_seed: 1
start: {x: 12.0, y: 0.0, yaw: -0.96}     # on the lane, facing the road 55 degrees to the right
start_jitter: {xy: 0.15, yaw: 0.05}
goal:
  # A goal image placed beyond the curb (as in the paper's trials): a rollator's camera (0.40 m, 8 deg down) on the
  # road 0.6 m past the edge, looking the same way.
  image: {x: 13.84, y: -2.62, yaw: -0.96, mount: rollator}
feature_distance: 1.88      # m from the start to where the first wheel (front right caster) reaches the curb edge
time_limit: 40.0
rest_time: 1.0
