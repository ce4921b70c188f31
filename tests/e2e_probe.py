"""What the browser tests' independent Zenoh probe reads off the robots' own states: positions,
the lateral offset (and its peak, sampled on a thread), the hands as the console draws them."""

from __future__ import annotations

import math
import threading

import numpy as np

from robots.kinematics import hand_transforms
from robots.wire import mailboxes
from server.console.scene import torso_pose


def position(box: mailboxes.Latest) -> tuple[float, float] | None:
    """A robot's reported CoM (x, y, m; its torso's if it reports no CoM), None before any."""
    item = box.get()
    if item is None:
        return None
    m = item[0]
    if m.com_pos_m is not None:
        return m.com_pos_m
    return None if m.torso_xyz_m is None else m.torso_xyz_m[:2]


def lateral_m(boxes) -> float:
    """Robot 2's CoM across robot 1's heading from robot 1's (m, + left), as the robots report."""
    s1 = boxes["state1"].get()[0]
    (x1, y1), (x2, y2) = position(boxes["state1"]), position(boxes["state2"])
    yaw = s1.torso_rpy_rad[2] if s1.torso_rpy_rad is not None else 0.0
    return -(x2 - x1) * math.sin(yaw) + (y2 - y1) * math.cos(yaw)


class PeakLateral:
    """The largest |lateral offset| (m) the robots report while it runs, sampled every 5 ms on
    its own thread: the standing pair's realignment step takes a 2 cm slip back under 1.5 cm
    within ~0.3 s, sooner than a click returns on a loaded machine."""

    def __init__(self, boxes) -> None:
        self.peak_m = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(boxes,), daemon=True)

    def _run(self, boxes) -> None:
        while not self._stop.wait(0.005):
            self.peak_m = max(self.peak_m, abs(lateral_m(boxes)))

    def __enter__(self) -> "PeakLateral":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)


def rendered_hands(boxes) -> list[np.ndarray]:
    """Each robot's hands' midpoint in the world as the console draws it (its torso pose and
    FK of its reported joints, server.console.scene.RobotLayer.pose), m."""
    out = []
    for r in (1, 2):
        st = boxes[f"state{r}"].get()[0]
        xyz, rpy = torso_pose(st, r, 0.0)
        left, right = hand_transforms(np.asarray(st.joint_pos_rad, dtype=float))
        mid = 0.5 * (left[:3, 3] + right[:3, 3])
        c, s = math.cos(rpy[2]), math.sin(rpy[2])
        out.append(np.asarray(xyz) + (c * mid[0] - s * mid[1], s * mid[0] + c * mid[1], mid[2]))
    return out
