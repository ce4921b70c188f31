"""A world's obstacles as bodies in the kinematic simulator (issue 21): the simulator has no
contacts, so the obstacles stand on its floor as convex polygons (world frame, m) that each
snapshot's true soles, torsos and table are checked against (:meth:`SimObstacles.contact`).
The MuJoCo physics has them as static geoms (``robots.physics.world_bodies``)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from controller.obstacles import ObstacleMap, rectangle
from robots.sim import SimSnapshot

TORSO_BOX_M = (0.10, 0.14)          # a NAO torso's footprint (depth, width), m


def _yaw(t: np.ndarray) -> float:
    return math.atan2(float(t[1, 0]), float(t[0, 0]))


class SimObstacles:
    """The obstacles on the kinematic simulator's floor (convex polygons, (n, 2) m each)."""

    def __init__(self, polygons: Sequence[np.ndarray] = (), object_size_m: tuple[float, float]
                 = (0.10, 0.60)) -> None:
        self.map = ObstacleMap(tuple(np.asarray(p, dtype=float) for p in polygons))
        self.object_size_m = object_size_m

    def contact(self, snap: SimSnapshot) -> str | None:
        """What of the pair touches an obstacle in ``snap`` ("robot 1 left sole …", "the
        table …"), or None."""
        m = self.map
        if not m.polygons:
            return None
        for i, r in enumerate(snap.robots):
            for side, f in zip(("left", "right"), r.feet_in_world):
                hit = m.sole_hit(i, side, float(f[0, 3]), float(f[1, 3]), _yaw(f))
                if hit:
                    return f"{hit.what} touches obstacle {hit.obstacle}"
            t = r.torso_in_world
            hit = m.hit(rectangle(float(t[0, 3]), float(t[1, 3]), _yaw(t), *TORSO_BOX_M),
                        f"robot {i + 1} torso")
            if hit:
                return f"{hit.what} touches obstacle {hit.obstacle}"
        o = snap.object_in_world
        hit = m.object_hit(float(o[0, 3]), float(o[1, 3]), _yaw(o), *self.object_size_m)
        return None if hit is None else f"the table touches obstacle {hit.obstacle}"
