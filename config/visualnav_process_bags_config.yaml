# The entry that makes visualnav-transformer's train/process_bags.py read our training bags (mcap_to_bag --trajectory).
# Add it to train/vint_train/process_data/process_bags_config.yaml of a visualnav-transformer checkout, then
#   cd train && python process_bags.py --dataset-name uni --input-dir /path/to/bags --output-dir ../datasets/uni
# Keys as upstream reads them (HEAD dca7981); docs/training-data.md says what its sampler and cutting rule do with
# our bags (uni_export does the same job keeping stops, at exactly 4 Hz, split by outing). test/check_training_data.py
# checks these topics and types against a training bag.
uni:
  odomtopics: "/odom"                           # nav_msgs/Odometry, odom -> base_link (the camera's x, y, heading)
  imtopics: "/camera/rgb/image_raw/compressed"  # sensor_msgs/CompressedImage, the recorded JPEG bytes
  ang_offset: 0.0                               # base_link's x axis is the camera's viewing direction already
  img_process_func: "process_scand_img"         # CompressedImage -> PIL, 4:3 centre crop, resize to 160x120
  odom_process_func: "nav_to_xy_yaw"            # pose x, y and the quaternion's yaw, plus ang_offset
