"""Tiny model-ready folders with known positions for the training and evaluation tests (written with numpy + Pillow).

write_dataset(root, name, trajectories, spacing, splits) writes
  root/<name>/<traj>/{0..N-1}.jpg + traj_data.pkl, root/data_splits/<name>/<split>/traj_names.txt,
  root/data_config.yaml ({name: {metric_waypoint_spacing: spacing}})
`trajectories` maps a name to (positions (N, 2), yaw (N,)); the images are drawn from the pose so that a model can
learn something: a ground texture that scrolls with the position and turns with the yaw, plus a per-trajectory tint.
"""
import os
import pickle

import numpy as np


def render(x, y, yaw, tint, size=(64, 48)):
    from PIL import Image
    w, h = size
    u = np.linspace(-1, 1, w)[None, :]
    v = np.linspace(0.1, 1, h)[:, None]
    # ground points ahead of the camera: forward f = 1/v, lateral l = u/v, in the world through the pose
    f = 1.0 / v
    lat = u * f
    c, s = np.cos(yaw), np.sin(yaw)
    gx = x + c * f - s * lat
    gy = y + s * f + c * lat
    pat = 0.5 + 0.25 * np.sin(3.0 * gx) + 0.25 * np.cos(2.0 * gy)
    img = np.stack([pat * (0.6 + 0.4 * tint[0]), pat * (0.6 + 0.4 * tint[1]), pat * (0.6 + 0.4 * tint[2])], -1)
    sky = np.zeros((h // 3, w, 3)) + np.array([0.5, 0.7, 0.9])
    img = np.concatenate([sky, img[h // 3:]], 0) if h >= 3 else img
    return Image.fromarray(np.clip(img * 255, 0, 255).astype(np.uint8))


def write_trajectory(folder, positions, yaw, tint=(0.5, 0.5, 0.5), size=(64, 48), protocol=4):
    os.makedirs(folder, exist_ok=True)
    positions = np.asarray(positions, dtype=np.float64)
    yaw = np.asarray(yaw, dtype=np.float64)
    for i in range(positions.shape[0]):
        render(positions[i, 0], positions[i, 1], yaw[i], tint, size).save(os.path.join(folder, f"{i}.jpg"),
                                                                            quality=90)
    with open(os.path.join(folder, "traj_data.pkl"), "wb") as f:
        pickle.dump({"position": positions, "yaw": yaw}, f, protocol=protocol)


def write_dataset(root, name, trajectories, spacing, splits, size=(64, 48)):
    rng = np.random.default_rng(7)
    for tn, (pos, yaw) in trajectories.items():
        write_trajectory(os.path.join(root, name, tn), pos, yaw, tuple(rng.random(3)), size)
    for split, names in splits.items():
        d = os.path.join(root, "data_splits", name, split)
        os.makedirs(d, exist_ok=True)
        with open(os.path.join(d, "traj_names.txt"), "w") as f:
            f.write("\n".join(names) + "\n")
    with open(os.path.join(root, "data_config.yaml"), "a") as f:
        f.write(f"{name}:\n  metric_waypoint_spacing: {spacing}\n")
    return os.path.join(root, name)


def walk(n, speed_m, turn_rate=0.0, stop=None, x0=0.0, y0=0.0, yaw0=0.0):
    """A walk of n 4 Hz steps: speed_m metres per step, heading changing by turn_rate per step; stop=(a, b): no
    motion for steps in [a, b)."""
    pos = np.zeros((n, 2))
    yaw = np.zeros(n)
    x, y, th = x0, y0, yaw0
    for i in range(n):
        pos[i] = (x, y)
        yaw[i] = th
        moving = not (stop and stop[0] <= i < stop[1])
        if moving:
            x += speed_m * np.cos(th)
            y += speed_m * np.sin(th)
            th += turn_rate
    return pos, yaw


class Checks:
    """ok/FAIL lines and a summary, for the script-style tests."""

    def __init__(self):
        self.failures = []

    def __call__(self, cond, what):
        print(("ok   " if cond else "FAIL ") + what, flush=True)
        if not cond:
            self.failures.append(what)

    def finish(self):
        print(f"\n{len(self.failures)} failure(s)")
        for f in self.failures:
            print("  " + f)
        return 1 if self.failures else 0
