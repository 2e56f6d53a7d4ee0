#!/usr/bin/env python3
"""Makes the recorded bag of the policy_node rostest: 12 s of the sample recording (from 20 s) converted by
mcap_to_bag (camera, camera_info, VIO tf; no depth, IMU, GPS, audio), plus one message 3 s after the last frame so
that `rosbag play --clock` keeps the clock running while the frames have stopped (the stale case).
usage: make_policy_bag.py MCAP_TO_BAG RECORDING OUT.bag"""
import os
import subprocess
import sys

import rosbag
import rospy
from std_msgs.msg import Empty


def main():
    if len(sys.argv) != 4:
        print(__doc__)
        return 2
    tool, recording, out = sys.argv[1:]
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    tmp = out + ".tmp.bag"
    # uni_synth's recording clock starts at 123456 s: 20 s .. 32 s into the sample.
    subprocess.run([tool, recording, tmp, "--start", "123476", "--end", "123488", "--quiet",
                    "--exclude", "/camera/depth/image,/camera/depth/calibration,/camera/depth/confidence,/imu,/gps,/audio"],
                   check=True)
    with rosbag.Bag(tmp, "a") as bag:
        end = bag.get_end_time()
        bag.write("/uni_nav_test/end", Empty(), rospy.Time.from_sec(end + 3.0))
    os.replace(tmp, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
