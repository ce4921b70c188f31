"""The simulators' fast paths give the very floats of the numpy code they replace."""

from __future__ import annotations

import dataclasses

import numpy as np

from controller.footsteps import convex_hull as reference_hull
from controller.footsteps import sole_corners
from robots.physics.pair import PhysicsPair
from robots.sim_physics import convex_hull


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def test_the_compiled_hull_is_the_reference_hull_to_the_bit() -> None:
    rng = np.random.default_rng(7)
    for _ in range(2000):
        k = int(rng.integers(3, 12))
        x, y, yaw = rng.normal(size=3) * (0.1, 0.1, 1.0)
        dx = rng.choice([0.0, 0.05, float(rng.normal() * 0.1)])     # collinear edges, too
        yaw2 = yaw if rng.random() < 0.5 else yaw + float(rng.normal() * 0.01)
        feet = np.vstack([sole_corners(x, y, yaw, "left"),
                          sole_corners(x + dx, y - 0.1, yaw2, "right")])
        for pts in (rng.normal(size=(k, 2)), np.round(rng.normal(size=(k, 2)), 1),
                    rng.integers(-2, 3, size=(k, 2)).astype(float), feet, feet[:4]):
            assert _same(convex_hull(pts), reference_hull(pts))


def test_the_support_polygon_is_the_soles_hull() -> None:
    pair = PhysicsPair()
    for _ in range(5):
        pair.step(1.0 / 120.0)
    r = pair.snapshot().robots[0]
    corners = np.vstack([sole_corners(*r.sole_pose[s], side)
                         for s, side in enumerate(("left", "right"))])
    assert _same(r.support_polygon_m, reference_hull(corners))
    lifted = dataclasses.replace(r, foot_force_n=np.array([50.0, 0.0]))
    assert _same(lifted.support_polygon_m, reference_hull(corners[:4]))
