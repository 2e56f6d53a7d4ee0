#!/usr/bin/env python3
"""Makes the bag of the policy_replay rostest (live policy_node vs offline uni_predict): DIR/replay.bag with 8 s of
160x120 JPEG frames at 10 Hz on /camera/image_raw/compressed (header stamp = bag time, 30 ms off the 4 Hz step grid
so that no frame arrives at a step time), /tf_static base_link -> camera_optical with the camera turned 0.35 rad to
the left and 0.3 m ahead, 0.1 m left, 0.9 m up, and one message after the last frame so that `rosbag play --clock`
runs the clock past the last step; and DIR/goal.png.
usage: make_replay_bag.py DIR"""
import io
import math
import os
import random
import sys

import rosbag
import rospy
from geometry_msgs.msg import TransformStamped
from PIL import Image
from sensor_msgs.msg import CompressedImage
from std_msgs.msg import Empty
from tf2_msgs.msg import TFMessage

CAMERA_YAW = 0.35


def image(rnd, size=(160, 120)):
    # A coarse random pattern (a few blocks) blown up: natural-ish, cheap, different every frame.
    small = Image.frombytes("RGB", (16, 12), bytes(rnd.getrandbits(8) for _ in range(16 * 12 * 3)))
    return small.resize(size, Image.BILINEAR)


def main():
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    rnd = random.Random(14)
    image(rnd).save(os.path.join(out, "goal.png"))
    tmp = os.path.join(out, "replay.bag.partial")
    with rosbag.Bag(tmp, "w") as bag:
        t = TransformStamped()
        t.header.stamp = rospy.Time.from_sec(100.0)
        t.header.frame_id = "base_link"
        t.child_frame_id = "camera_optical"
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = 0.3, 0.1, 0.9
        # The forward-looking optical frame (-0.5, 0.5, -0.5, 0.5) turned by CAMERA_YAW about the base's z.
        cz, sz = math.cos(CAMERA_YAW / 2), math.sin(CAMERA_YAW / 2)
        ax, ay, az, aw = -0.5, 0.5, -0.5, 0.5
        r = t.transform.rotation
        r.x, r.y, r.z, r.w = cz * ax - sz * ay, cz * ay + sz * ax, cz * az + sz * aw, cz * aw - sz * az
        bag.write("/tf_static", TFMessage([t]), t.header.stamp)
        for i in range(80):
            m = CompressedImage()
            m.header.stamp = rospy.Time.from_sec(100.03 + 0.1 * i)
            m.header.frame_id = "camera_optical"
            m.format = "jpeg"
            buf = io.BytesIO()
            image(rnd).save(buf, format="JPEG", quality=90)
            m.data = buf.getvalue()
            bag.write("/camera/image_raw/compressed", m, m.header.stamp)
        bag.write("/uni_nav_test/end", Empty(), rospy.Time.from_sec(109.0))
    os.replace(tmp, os.path.join(out, "replay.bag"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
