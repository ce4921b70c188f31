"""The global planner's collision check: the pair's footprint (:mod:`controller.footprint`)
against a world's obstacles and walls, for many poses at once (shapely's vectorised GEOS).

``valid`` answers "does every pose keep ``required_m``" against obstacles grown by it (one
prepared geometry, ~1 µs a pose); ``clearances`` gives the exact clearance of each pose (m,
negative when colliding) for what the plan reports and for the start and goal.
"""

from __future__ import annotations

import numpy as np
import shapely

from controller.footprint import FootprintParams, penetration_m, place_many
from controller.obstacles import Pose
from controller.world import World

WALL = "wall"


class FootprintChecker:
    """The footprint of ``footprint`` in ``world``, checked against ``required_m`` (m) of
    clearance."""

    def __init__(self, world: World, footprint: FootprintParams, required_m: float) -> None:
        self.world = world
        self.footprint = footprint
        self.required_m = float(required_m)
        self.outline = footprint.local_outline()
        self.reach_m = footprint.radius_m
        self._shapes = [ob.geometry for ob in world.obstacles]
        self._union = shapely.union_all(self._shapes) if self._shapes else None
        self._grown = (shapely.buffer(self._union, self.required_m, quad_segs=16)
                       if self._union is not None else None)
        if self._grown is not None:
            shapely.prepare(self._grown)
        (x0, y0), (x1, y1) = world.bounds
        r = self.required_m
        self._inner = (x0 + r, y0 + r, x1 - r, y1 - r)

    def corners(self, poses: np.ndarray) -> np.ndarray:
        """The footprint outline at each pose: (m, n, 2) world points (m)."""
        return place_many(self.outline, poses)

    def valid(self, poses: np.ndarray) -> np.ndarray:
        """Whether each pose (m, 3) keeps ``required_m`` to every obstacle and wall: (m,) bool."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        pts = self.corners(poses)
        x0, y0, x1, y1 = self._inner
        ok = ((pts[..., 0] >= x0) & (pts[..., 0] <= x1)
              & (pts[..., 1] >= y0) & (pts[..., 1] <= y1)).all(axis=1)
        if self._grown is not None and ok.any():
            idx = np.flatnonzero(ok)
            hit = shapely.intersects(self._grown, shapely.polygons(pts[idx]))
            ok[idx[hit]] = False
        return ok

    def clearances(self, poses: np.ndarray) -> np.ndarray:
        """The exact clearance (m) of each pose (m, 3): the least distance of the footprint to
        an obstacle or a wall; negative when it collides (how deep)."""
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        pts = self.corners(poses)
        (x0, y0), (x1, y1) = self.world.bounds
        wall = np.minimum(np.minimum(pts[..., 0] - x0, x1 - pts[..., 0]),
                          np.minimum(pts[..., 1] - y0, y1 - pts[..., 1])).min(axis=1)
        if self._union is None:
            return wall
        polys = shapely.polygons(pts)
        dist = shapely.distance(self._union, polys)
        for k in np.flatnonzero(dist <= 0.0):
            dist[k] = -penetration_m(polys[k], self._union)
        return np.minimum(wall, dist)

    def clearance(self, pose: Pose) -> float:
        """The exact clearance (m) at one pose."""
        return float(self.clearances(np.array([pose]))[0])

    def blame(self, pose: Pose, required_m: float) -> str:
        """What is nearer than ``required_m`` (m) to the footprint at ``pose``: the closest
        obstacle's name, or ``wall``; empty when nothing is."""
        pts = self.corners(np.array([pose]))[0]
        poly = shapely.Polygon(pts)
        (x0, y0), (x1, y1) = self.world.bounds
        wall = float(np.minimum(np.minimum(pts[:, 0] - x0, x1 - pts[:, 0]),
                                np.minimum(pts[:, 1] - y0, y1 - pts[:, 1])).min())
        best, name = wall, WALL
        for ob, shape in zip(self.world.obstacles, self._shapes):
            d = float(shapely.distance(shape, poly))
            if d <= 0.0:
                d = -penetration_m(poly, shape)
            if d < best:
                best, name = d, ob.name
        return name if best < required_m else ""

    def in_bounds(self, pose: Pose) -> bool:
        """Whether the object's centre at ``pose`` lies inside the bounds."""
        (x0, y0), (x1, y1) = self.world.bounds
        return x0 <= pose[0] <= x1 and y0 <= pose[1] <= y1

    def disc_free(self, xs: np.ndarray, ys: np.ndarray, radius_m: float) -> np.ndarray:
        """Whether a disc of ``radius_m`` (m) at each point (x, y) keeps clear of every
        obstacle and wall: the cells the object's centre may cross at any heading."""
        (x0, y0), (x1, y1) = self.world.bounds
        ok = (xs >= x0 + radius_m) & (xs <= x1 - radius_m) & \
             (ys >= y0 + radius_m) & (ys <= y1 - radius_m)
        if self._union is not None:
            grown = shapely.buffer(self._union, radius_m, quad_segs=8)
            shapely.prepare(grown)
            ok &= ~shapely.contains_xy(grown, xs, ys)
        return ok
