# sim_camera_node parameters (private, ~name). Every value here is the default. Invalid values make the node refuse
# to start, naming the parameter; unknown keys are refused too (misspellings). See README.md, "sim_camera_node".
# The street and the image (the pixels of a uni_synth recording of the same seed and size):
seed: 1                    # the synthetic street (uni_synth --seed), >= 0; sim_chair_node's ~street_seed
street_length: 500.0       # m of street laid out along x from the origin (as sim_chair_node's ~street_length)
width: 640                 # px; the intrinsics scale with the width (the recordings' field of view, fx ~ 455 at 640)
height: 360                # px
render_scale: 0.5          # the image is ray cast at this fraction of its size and resized bilinearly, (0, 1]
jpeg_quality: 85           # [1, 100], as uni_synth
rate: 10.0                 # Hz, frames rendered and sent, (0, 60]; a frame that cannot be made in time is skipped
# Where the camera is: tf world_frame -> camera_frame (sim_chair_node's odom -> base_link + camera_mount.py):
world_frame: odom          # the street's world frame is the simulated chair's odometry frame
camera_frame: camera_optical
pose_timeout: 1.0          # s: a camera pose older than this is still rendered, with a warning (is the chair running?)
# The phone protocol (docs/phone-protocol.md), to phone_receiver_node:
host: 127.0.0.1
port: 5600
key_file: ""               # the receiver's pre-shared key file (required)
client_id: sim_camera      # sent in AUTH
clock_offset: 1000.0       # s, the simulated phone clock - this machine's monotonic clock
jitter_ms: 0.0             # standard deviation of every phone clock reading, ms, >= 0
intrinsics: true           # send the intrinsics with every frame (the receiver's camera_info)
