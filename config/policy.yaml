# policy_node (README.md, "ROS API"; model files: docs/policy-export.md). Every default shown.
model_file: ""              # required: TorchScript file from scripts/export_policy.py (gnm, vint or nomad)
image_transport: compressed # compressed: camera/image_raw/compressed | raw: camera/image_raw
base_frame: base_link       # frame of the published waypoints (REP-105)
camera_frame: ""            # "" = the image header's frame_id; tf must connect it to base_frame
rate: 4.0                   # Hz policy steps (the models were trained at 4 Hz)
device: cpu                 # cpu | cuda | cuda:N (when the LibTorch build has CUDA)
intra_op_threads: 1         # torch intra-op threads per batch worker; OpenBLAS, if torch uses it, is pinned to 1
batch_workers: 2            # threads sharing each batch (goals of the map window, new frames, NoMaD samples); on 2
                            # cores 2 workers x 1 thread ran about 2x faster than 1 worker x 2 threads
optimize: auto              # auto | on | off | freeze: freeze + optimize_for_inference at load (on), freeze only
                            # (freeze: BatchNorm folded into the convolutions), neither (off); auto: on for GNM and
                            # ViNT, off for NoMaD
mode: navigate              # navigate | explore (NoMaD only: goal masked)
goal_image: ""              # a goal image file at start-up (or call ~set_goal)
topomap_dir: ""             # a topological map directory at start-up (uni_topomap; or call ~load_topomap)
goal_node: -1               # topological map goal node; -1 = the last
start_node: 0               # topological map node localisation starts from
context_mode: timestamp     # timestamp: context frames context_spacing apart by capture time | camera_rate: the
                            # reference's last C+1 arrivals (train/deploy mismatch, for A/B comparisons)
context_spacing: 0.25       # s between context frames (the training rate)
context_tolerance: -1.0     # s: a context slot accepts a frame this far from its target time; < 0: spacing / 2
center_crop: false          # 4:3 centre crop before resizing (on in training, off in the reference deployment)
waypoint_index: 2           # which predicted waypoint the controller tracks (Waypoints.track_index)
waypoint_scaling: spacing   # spacing: metres = normalised * waypoint_spacing | max_v_over_rate: * max_v / frame_rate
waypoint_spacing: 0.0       # m per normalised unit; 0 = the model file's metric_waypoint_spacing (export default 0.25)
max_v: 0.30                 # m/s, max_v_over_rate only (the reference deployment used 0.2 m/s at 4 Hz = 0.05 m)
frame_rate: 4.0             # Hz, max_v_over_rate only
close_threshold: 3.0        # distance (policy steps) at which a goal / map node counts as reached
radius: 4                   # topological map: localisation window = closest node +- radius (9 nodes)
switch_margin: 1.0          # topological map hysteresis: a new closest node is taken at once only if its distance
                            # beats the current node's by this much (0: the reference's rule)
confirm_steps: 2            # ... otherwise once it stays the candidate this many consecutive steps (1: reference)
max_backward_jump: 1        # most nodes localisation may move back per step; -1: no limit (reference)
num_samples: 8              # NoMaD samples per step (one batch)
seed: 0                     # NoMaD noise seed
stale_timeout: 0.5          # s: the newest frame older than this at a step -> no waypoints
