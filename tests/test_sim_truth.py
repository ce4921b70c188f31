"""The kinematic pair's compiled truth pass gives the very floats of the general code
(robots/sim_truth.py against robots/sim_physics.py's series_springs and true_zmp)."""

from __future__ import annotations

import math

import numpy as np

from robots.sim_physics import series_springs, true_zmp
from robots.sim_truth import truth_pass


def _same(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _reference(com, offset, yaw, hand_offset, hand_ref, k, masses, com_height, carried, rest,
               lim, k_rigid, g, z_hand, half):
    """The truth with numpy and the general functions, one robot and one axis at a time."""
    y1, y2 = float(yaw[0]), float(yaw[1]) - math.pi
    yaw_o = math.atan2(math.sin(y1) + math.sin(y2), math.cos(y1) + math.cos(y2))
    c_o, s_o = math.cos(yaw_o), math.sin(yaw_o)
    rot = np.array([[c_o, -s_o], [s_o, c_o]])
    cw = []
    for i in (0, 1):
        world = com[i].copy()
        world[0] += offset[i]
        cw.append(world @ rot)
    h = hand_ref + hand_offset[:, :2]
    spring, rel, d, zmp = np.zeros(2), np.zeros(2), np.zeros((2, 2)), np.zeros((2, 2))
    acc_object = 0.0
    for a in (0, 1):
        x = np.array([cw[0][0, a], cw[1][0, a]])
        acc = np.array([cw[0][2, a], cw[1][2, a]])
        delta = x[1] - x[0] - (rest[a] + h[0, a] - h[1, a])
        spr = series_springs(float(delta), float(k[0, a]), float(k[1, a]), lim, k_rigid)
        spring[a], rel[a], d[:, a] = spr.force_n, delta, spr.disp_m
        acc0 = acc[0] + spr.weight1 * (acc[1] - acc[0])
        zmp[:, a] = true_zmp(x, acc, h[:, a] + d[:, a], spr.force_n, float(acc0), masses,
                             carried, com_height, g)
        if a == 0:
            acc_object = float(acc0)
    obj = rot @ np.array([cw[0][0, 0] + h[0, 0] + d[0, 0] + 0.5 * rest[0],
                          cw[0][0, 1] + h[0, 1] + d[0, 1]])
    hands = np.zeros((2, 2, 3))
    for i in (0, 1):
        cx, cy = rot @ (cw[i][0] + h[i] + d[i])
        lx, ly = -math.sin(float(yaw[i])) * half, math.cos(float(yaw[i])) * half
        cz = z_hand + float(hand_offset[i, 2])
        hands[i] = [[cx + lx, cy + ly, cz], [cx - lx, cy - ly, cz]]
    return (yaw_o, spring, rel, d, zmp @ rot.T, acc_object, np.array([*obj, z_hand]), hands)


def test_the_truth_pass_is_the_general_code_to_the_bit() -> None:
    rng = np.random.default_rng(17)
    lim, k_rigid, g = 0.025, 5000.0, 9.81
    for n in range(4000):
        com = rng.normal(size=(2, 3, 2)) * np.array([0.5, 0.2, 1.0])[None, :, None]
        com[:, 0] *= rng.choice([0.02, 1.0])             # inside the arms' range, and past it
        com[1, 0, 0] += 0.3
        offset = rng.normal(size=(2, 2)) * 0.05 * (n % 3 > 0)
        yaw = np.array([0.0, math.pi]) + (rng.normal(size=2) * 0.6 if n % 4 else 0.0)
        hand_offset = rng.normal(size=(2, 3)) * 0.01 * (n % 5 == 0)
        hand_ref = rng.uniform(0.1, 0.2, (2, 2)) * (1.0, 0.1)
        k = rng.choice([80.0, 100.0, float(rng.uniform(20.0, 400.0))], (2, 2))
        masses, com_height = rng.uniform(4.0, 6.0, 2), rng.uniform(0.2, 0.3, 2)
        carried = rng.uniform(0.0, 2.0, 2)
        rest = np.array([0.3, 0.0]) + rng.normal(size=2) * 0.1
        args = (com, offset, yaw, hand_offset, hand_ref, k, masses, com_height, carried, rest,
                lim, k_rigid, g, 0.25, 0.15)
        new_args = (com[0], com[1], offset, float(yaw[0]), float(yaw[1]), *args[3:])
        for new, ref in zip(truth_pass(*new_args), _reference(*args)):
            assert _same(new, ref)

