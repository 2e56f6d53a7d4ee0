# Simulated closed-loop trial: the wheelchair drives down a curb cut into the crossing (paper Table VI, "Curb cut
# (traverse)"). Street seed 1 (the sample recording's street): block 0's end ramp x in [28.43, 30.0], y in [-1, 1],
# 1:12 down to the cross street (road 0.131 m below the sidewalk), crosswalk x in [30.5, 37.5].
# Read by scripts/uni_sim_trials (keys: docs/closed-loop-simulation.md); the README's main job runs this one.
name: Curb cut              # the Table VI row
type: traverse              # success: completing traverse_length without intervention (and without a terrain event)
street_seed: 1              # the synthetic street (uni_synth --seed); the world frame is the chair's odom frame
start: {x: 22.0, y: 0.0, yaw: 0.0}       # base_link on the walker's lane, 6.4 m before the top of the ramp
start_jitter: {xy: 0.15, yaw: 0.05}      # trial k > 0 starts up to +-0.15 m / +-0.05 rad off (seeded by k)
goal:
  # The rollator's own route (0.40 m camera: the paper's camera-height change), from where the chair starts, down
  # the ramp, over the crosswalk and up the far ramp: the build's rollator recording of street 1, 29.5..57 s.
  topomap: {recording: rollator, start: 29.5, end: 57.0, spacing_m: 1.0}
traverse_length: 9.0        # m along the path from the start: 1 m past the foot of the ramp, on the crosswalk
time_limit: 60.0            # s from the trial start (the mux first forwarding the policy)
rest_time: 1.0              # s of zero command that make a rest (docs/trial-report.md)
