#!/usr/bin/env python3
"""The robot models in urdf/: well-formed plain URDF (no xacro), one tree rooted at base_link on the ground, simple
visual geometry with defined materials, no camera frame (camera_mount.py owns it), and the dimensions the rest of
the suite assumes. check_urdf (Debian liburdfdom-tools) validates them too where it is installed.

usage: check_urdf_models.py URDF_DIR"""
import math
import os
import shutil
import subprocess
import sys
import unittest
import xml.etree.ElementTree as ET

URDF_DIR = sys.argv.pop(1) if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "urdf")


def vec(text, n=3):
    v = [float(x) for x in (text or " ".join(["0"] * n)).split()]
    assert len(v) == n, text
    return v


def rot(rpy):
    """3x3 rotation of fixed-axis roll, pitch, yaw (URDF)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]]


def apply(pose, point):
    R, t = pose
    return [sum(R[i][k] * point[k] for k in range(3)) + t[i] for i in range(3)]


def compose(a, b):
    Ra, ta = a
    Rb, tb = b
    R = [[sum(Ra[i][k] * Rb[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return R, apply(a, tb)


IDENTITY = ([[1, 0, 0], [0, 1, 0], [0, 0, 1]], [0.0, 0.0, 0.0])


class Model:
    def __init__(self, path):
        self.path = path
        self.root = ET.parse(path).getroot()
        self.links = {l.get("name"): l for l in self.root.findall("link")}
        self.joints = self.root.findall("joint")
        self.materials = {m.get("name") for m in self.root.findall("material")}
        self.parent_of = {j.find("child").get("link"): j for j in self.joints}

    def pose(self, link):
        """Pose of `link` in base_link."""
        chain = []
        while link in self.parent_of:
            j = self.parent_of[link]
            o = j.find("origin")
            chain.append((rot(vec(o.get("rpy") if o is not None else None)),
                          vec(o.get("xyz") if o is not None else None)))
            link = j.find("parent").get("link")
        pose = IDENTITY
        for p in reversed(chain):
            pose = compose(pose, p)
        return pose

    def corners(self, link):
        """Corners (in base_link) of the visual geometry's bounding box of `link`."""
        out = []
        for v in self.links[link].findall("visual"):
            o = v.find("origin")
            local = (rot(vec(o.get("rpy") if o is not None else None)), vec(o.get("xyz") if o is not None else None))
            pose = compose(self.pose(link), local)
            g = v.find("geometry")[0]
            if g.tag == "box":
                hx, hy, hz = [s / 2 for s in vec(g.get("size"))]
            elif g.tag == "cylinder":
                hx = hy = float(g.get("radius"))
                hz = float(g.get("length")) / 2
            else:
                raise AssertionError("%s: unexpected geometry %s" % (link, g.tag))
            out += [apply(pose, (sx * hx, sy * hy, sz * hz)) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        return out

    def extent(self):
        pts = [p for l in self.links for p in self.corners(l)]
        return [(min(p[i] for p in pts), max(p[i] for p in pts)) for i in range(3)]


class UrdfModelsTest(unittest.TestCase):
    def check_common(self, name):
        path = os.path.join(URDF_DIR, name + ".urdf")
        with open(path) as f:
            text = f.read()
        self.assertNotIn("xacro", text.replace("no xacro", ""), "plain URDF only")
        m = Model(path)
        self.assertEqual(m.root.tag, "robot")
        self.assertEqual(m.root.get("name"), name)
        self.assertIn("base_link", m.links)
        # One tree: every joint names known links, every link but base_link has exactly one parent.
        children = [j.find("child").get("link") for j in m.joints]
        self.assertEqual(len(children), len(set(children)), "a link with two parents")
        for j in m.joints:
            self.assertIn(j.find("parent").get("link"), m.links, j.get("name"))
            self.assertIn(j.find("child").get("link"), m.links, j.get("name"))
            self.assertEqual(j.get("type"), "fixed", "%s: no joint states are published" % j.get("name"))
        self.assertEqual(set(m.links) - set(children), {"base_link"}, "base_link must be the only root")
        for link in m.links:
            m.pose(link)  # reachable from base_link without loops (parent_of walk ends)
        # No camera frame: scripts/camera_mount.py publishes it from parameters.
        self.assertFalse([l for l in m.links if "camera" in l or "optical" in l])
        # Visuals: simple geometry with a defined material.
        for link, el in m.links.items():
            for v in el.findall("visual"):
                self.assertIn(v.find("geometry")[0].tag, ("box", "cylinder"), link)
                mat = v.find("material")
                self.assertIsNotNone(mat, link)
                self.assertIn(mat.get("name"), m.materials, link)
        # base_link on the ground: nothing below z = 0 (within a millimetre), wheels touch it.
        (x0, x1), (y0, y1), (z0, z1) = m.extent()
        self.assertAlmostEqual(z0, 0.0, delta=1e-3)
        return m

    def wheel_bottom(self, m, link):
        return min(p[2] for p in m.corners(link))

    def test_wheelchair(self):
        m = self.check_common("wheelchair")
        (x0, x1), (y0, y1), (z0, z1) = m.extent()
        self.assertAlmostEqual(x1 - x0, 1.10, delta=0.05)
        self.assertAlmostEqual(y1 - y0, 0.65, delta=0.03)
        self.assertAlmostEqual(y0, -y1, delta=1e-6)
        # Mid-wheel drive: base_link midway between the drive wheels, on the ground.
        left, right = m.pose("left_drive_wheel")[1], m.pose("right_drive_wheel")[1]
        self.assertAlmostEqual(left[0], 0.0)
        self.assertAlmostEqual(right[0], 0.0)
        self.assertAlmostEqual(left[1], -right[1])
        self.assertAlmostEqual(self.wheel_bottom(m, "left_drive_wheel"), 0.0, delta=1e-6)
        casters = [l for l in m.links if l.endswith("_caster")]
        self.assertEqual(len(casters), 4)
        for c in casters:
            self.assertAlmostEqual(self.wheel_bottom(m, c), 0.0, delta=1e-6, msg=c)
        self.assertEqual(sorted(m.pose(c)[1][0] > 0 for c in casters), [False, False, True, True])
        for link in ("seat", "backrest", "phone_mount_pole", "phone_holder"):
            self.assertIn(link, m.links)
        # The phone holder's centre: where camera_mount.py puts the camera by default.
        holder = m.pose("phone_holder")[1]
        for got, want in zip(holder, (0.45, 0.0, 0.80)):
            self.assertAlmostEqual(got, want)

    def test_rollator(self):
        m = self.check_common("rollator")
        wheels = [l for l in m.links if l.endswith("_wheel")]
        self.assertEqual(len(wheels), 4)
        for w in wheels:
            self.assertAlmostEqual(self.wheel_bottom(m, w), 0.0, delta=1e-6, msg=w)
        rl, rr = m.pose("rear_left_wheel")[1], m.pose("rear_right_wheel")[1]
        self.assertAlmostEqual(rl[0], 0.0)
        self.assertAlmostEqual(rl[1], -rr[1])
        holder = m.pose("phone_holder")[1]
        for got, want in zip(holder, (0.42, 0.0, 0.40)):
            self.assertAlmostEqual(got, want)

    @unittest.skipUnless(shutil.which("check_urdf"), "check_urdf not installed (Debian liburdfdom-tools)")
    def test_check_urdf(self):
        for name in ("wheelchair", "rollator"):
            p = subprocess.run(["check_urdf", os.path.join(URDF_DIR, name + ".urdf")], capture_output=True, text=True)
            self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
            self.assertIn("root Link: base_link", p.stdout)


if __name__ == "__main__":
    unittest.main(verbosity=2)
