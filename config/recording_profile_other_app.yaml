# Recording profile of "another app": a ROS-minded recorder that writes JSON channels (Foxglove JSON schemas),
# depth as 16UC1 millimetres, the pose as a /tf FrameTransform world -> phone in REP-103 axes, and sensor_msgs/Imu
# in ros1 (or its JSON twin uni_nav.Imu). docs/recording-profile.md, "Another app".
name: other app (JSON channels, 16UC1 depth, /tf poses)

streams:
  rgb:
    topics: [/rgb, /camera/image/compressed]
    schemas: [foxglove.CompressedImage]
  rgb_calibration:
    topics: [/camera_info]
    schemas: [foxglove.CameraCalibration]
  depth:
    topics: [/depth]
    schemas: [foxglove.RawImage]
    unit: auto              # 16UC1 -> millimetres
    invalid_values: [0, 65535]
    min_range: 0.1
    max_range: 5.0
    min_confidence: 1
    confidence_max_dt: 0.02
  depth_calibration:
    topics: [/depth/camera_info]
    schemas: [foxglove.CameraCalibration]
  confidence:
    topics: [/depth_confidence]
    schemas: [foxglove.RawImage]
  pose:
    topics: [/tf]
    schemas: [foxglove.FrameTransform, foxglove.FrameTransforms, tf2_msgs/TFMessage]
    convention: rep103      # world x forward, y left, z up; phone = camera body (x forward, y left, z up)
    frame_id: world
    child_frame_id: phone   # other transforms on /tf are ignored
  imu:
    topics: [/imu]
    schemas: [sensor_msgs/Imu, uni_nav.Imu]
    convention: rep103      # already in the phone's body axes
    linear_acceleration_scale: 1.0
  gps:
    topics: [/location]
    schemas: [foxglove.LocationFix]
  audio:
    topics: [/microphone]
    schemas: [foxglove.RawAudio]

frames:
  world: odom
  camera: camera
  camera_optical: camera_optical
  depth_optical: depth_optical
  imu: imu
  gps: gps
