# Recording profile of our phone recorder (the default; defaultProfile() in src/recording/profile.cpp holds the same
# values, and a test checks that they agree). docs/recording-profile.md explains every key.
#
# streams.<name>.topics:  candidate topics, first present (with a usable channel) wins
# streams.<name>.schemas: accepted schema names (optional; absent = any)
# A stream that is not listed is not read. Unknown keys are errors.
name: uni_nav phone recorder

streams:
  rgb:                      # foxglove.CompressedImage, protobuf: JPEG 1280x720, frame_id "camera", 30 Hz
    topics: [/camera/rgb/compressed]
    schemas: [foxglove.CompressedImage]
  rgb_calibration:          # foxglove.CameraCalibration, protobuf: once at start and whenever it changes
    topics: [/camera/rgb/calibration]
    schemas: [foxglove.CameraCalibration]
  depth:                    # foxglove.RawImage, protobuf: 32FC1 metres, 256x192, 30 Hz
    topics: [/camera/depth/image]
    schemas: [foxglove.RawImage]
    unit: auto              # auto (32FC1 metres, 16UC1 millimetres) | metres | millimetres | metres per raw unit
    invalid_values: [0, nan]  # raw values that mean "no depth" (NaN and infinity are always invalid)
    min_range: 0.1          # m, nearer = invalid
    max_range: 5.0          # m, farther = invalid
    min_confidence: 1       # confidence below this = invalid (0 low, 1 medium, 2 high); 0 ignores confidence
    confidence_max_dt: 0.02 # s, confidence image = the one nearest in log_time, at most this far
  depth_calibration:        # foxglove.CameraCalibration, protobuf: intrinsics of the 256x192 depth image
    topics: [/camera/depth/calibration]
    schemas: [foxglove.CameraCalibration]
  confidence:               # foxglove.RawImage mono8 (0, 1, 2), protobuf, 256x192
    topics: [/camera/depth/confidence]
    schemas: [foxglove.RawImage]
  pose:                     # foxglove.PoseInFrame, protobuf: camera in world, ARKit axes
    topics: [/arkit/pose]
    schemas: [foxglove.PoseInFrame]
    convention: arkit       # arkit (world y up, camera x right, y up, z backward) | rep103
    frame_id: arkit_world   # the recording's world frame ("" = any)
    child_frame_id: ""      # FrameTransform only: the device frame to use ("" = any)
  imu:                      # sensor_msgs/Imu, ros1, 100 Hz, frame_id "imu", device axes = ARKit camera axes
    topics: [/imu]
    schemas: [sensor_msgs/Imu, uni_nav.Imu]
    convention: arkit
    linear_acceleration_scale: 1.0  # m/s^2 specific force already (-9.80665 for CoreMotion g units)
  gps:                      # foxglove.LocationFix, protobuf, 1 Hz
    topics: [/gps]
    schemas: [foxglove.LocationFix]
  audio:                    # foxglove.RawAudio pcm-s16, protobuf (optional)
    topics: [/audio]
    schemas: [foxglove.RawAudio]

frames:                     # frame names of the outputs (ROS side)
  world: odom               # the VIO world in REP-103 axes (x forward at start, y left, z up)
  camera: camera            # camera body: x forward, y left, z up
  camera_optical: camera_optical  # x right, y down, z forward (RGB image and rgb_calibration)
  depth_optical: depth_optical    # depth, confidence and depth_calibration (same pose as camera_optical)
  imu: imu                  # IMU samples, camera body axes
  gps: gps                  # LocationFix
  base: base_link           # training bags: base frame on the ground below the camera (REP-105), x = heading, z up

mount:                      # how the phone was carried
  camera_height: 0.40       # m above the ground (0.40 rollator, 0.80 wheelchair holder): training bags' base frame
