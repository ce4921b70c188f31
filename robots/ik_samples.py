"""Random walking-like targets for :class:`robots.ik.NaoIK` and its warm-started timing.

``python -m robots.ik_samples`` prints the IK's per-robot cost at 60 Hz (median, p99, cold).
"""

from __future__ import annotations

import time
from math import cos, pi, sin

import numpy as np

from robots import nao_urdf as geo
from robots.ik import IKTarget, NaoIK
from robots.kinematics import rot_y as _ry
from robots.kinematics import rot_z as _rz


def sample_walking_target(rng: np.random.Generator, com_height_m: tuple[float, float] = (0.26, 0.30),
                          foot_yaw_spread_rad: float = 0.0, torso_pitch_max_rad: float = 0.0) -> IKTarget:
    """A random walking-like target: flat feet within +-5 cm of nominal (swing foot up to 3 cm
    up), foot yaws +-``foot_yaw_spread_rad`` about the torso yaw, torso pitch
    +-``torso_pitch_max_rad`` (both make the shared hip yaw-pitch inexact), CoM between the feet at the
    given height above the floor, hands in front of the shoulders within the arms' reach."""
    yaw, spread = rng.uniform(-0.3, 0.3), rng.uniform(-1.0, 1.0) * foot_yaw_spread_rad
    soles = []
    for side in (1.0, -1.0):
        T = np.eye(4)
        T[:3, :3] = _rz(yaw + side * spread)
        T[:3, 3] = [rng.uniform(-0.05, 0.05), side * geo.HIP_OFFSET_Y + rng.uniform(-0.02, 0.03) * side, 0.0]
        soles.append(T)
    soles[int(rng.integers(2))][2, 3] = rng.uniform(0.0, 0.03)
    mid = (soles[0][:3, 3] + soles[1][:3, 3]) / 2.0
    com = np.array([mid[0] + rng.uniform(-0.02, 0.02), mid[1] + rng.uniform(-0.02, 0.02), rng.uniform(*com_height_m)])
    hands = []
    for side in (1.0, -1.0):  # within the arm's reach shell, in front of the shoulder
        az, el, reach = rng.uniform(-0.25, 0.15), rng.uniform(-0.9, 0.1), rng.uniform(0.17, 0.21)
        u = np.array([cos(el) * cos(az), side * cos(el) * sin(az), sin(el)])
        hands.append(np.array([0.0, side * geo.SHOULDER_OFFSET_Y, geo.SHOULDER_OFFSET_Z]) + reach * u)
    return IKTarget(l_sole_in_world=soles[0], r_sole_in_world=soles[1], l_hand_in_torso_m=hands[0],
                    r_hand_in_torso_m=hands[1], com_in_world_m=com,
                    torso_rot_in_world=_rz(yaw) @ _ry(rng.uniform(-1.0, 1.0) * torso_pitch_max_rad))


def bench(n_ticks: int = 2000, seed: int = 0) -> dict[str, float]:
    """Warm-started IK timing (s) over a slowly moving CoM: one solve per 60 Hz tick."""
    ik, rng = NaoIK(), np.random.default_rng(seed)
    base = sample_walking_target(rng, (0.26, 0.27))
    result, times = None, []
    for k in range(n_ticks):
        phase = 2 * pi * k / 60.0  # a 1 s sway of +-3 cm sideways, +-5 mm forward
        com = base.com_in_world_m + np.array([0.005 * sin(phase), 0.03 * sin(phase), 0.0])
        target = IKTarget(base.l_sole_in_world, base.r_sole_in_world, base.l_hand_in_torso_m,
                          base.r_hand_in_torso_m, com_in_world_m=com, torso_rot_in_world=base.torso_rot_in_world)
        t0 = time.perf_counter()
        result = ik.solve(target, warm_start=result)
        times.append(time.perf_counter() - t0)
    arr = np.array(times[10:])
    return {"median_s": float(np.median(arr)), "p99_s": float(np.percentile(arr, 99)),
            "cold_s": float(times[0]), "reachable": float(result.reachable)}


if __name__ == "__main__":
    stats = bench()
    print(f"IK per robot, warm-started: median {stats['median_s'] * 1e3:.3f} ms, p99 {stats['p99_s'] * 1e3:.3f} ms "
          f"(first, cold: {stats['cold_s'] * 1e3:.3f} ms)")
