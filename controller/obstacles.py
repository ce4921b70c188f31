"""Obstacle map and footprint collision checks for the local planner (§7).

"Whenever the footsteps are modified, the new resulting footprints must be checked for
collision using a map of the environment" (§7). The map is a set of convex polygons in the world
(x, y in m); footprints are the sole rectangles of footsteps.sole_corners and the carried
object's rectangle. Intersection uses the separating-axis test, with an optional clearance.
Planar pose helpers (x, y, yaw) shared with the planner live here too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.footsteps import convex_hull, sole_corners

Pose = tuple[float, float, float]          # x (m), y (m), yaw (rad) in the world


def wrap_angle(a_rad: float) -> float:
    """The angle in (−π, π]."""
    return math.atan2(math.sin(a_rad), math.cos(a_rad))


def compose_pose(a: Pose, b: Pose) -> Pose:
    """Planar pose ``b`` (given in ``a``'s frame) in the world; yaw wrapped."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap_angle(a[2] + b[2]))


def relative_pose(a: Pose, b: Pose) -> Pose:
    """World pose ``b`` expressed in ``a``'s frame; yaw wrapped."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return (c * dx + s * dy, -s * dx + c * dy, wrap_angle(b[2] - a[2]))


def _finite_points(points: object, what: str) -> np.ndarray:
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 3:
        raise ValueError(f"{what} must be an (n >= 3, 2) array of points; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} has non-finite coordinates")
    return arr


def polygons_intersect(a: np.ndarray, b: np.ndarray, clearance_m: float = 0.0) -> bool:
    """True when convex polygons ``a`` and ``b`` (any vertex order) are closer than
    ``clearance_m`` along every edge normal (touching counts as intersecting when 0)."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
        lengths = np.linalg.norm(normals, axis=1)
        normals = normals[lengths > 1e-12] / lengths[lengths > 1e-12, None]
        pa, pb = a @ normals.T, b @ normals.T          # projections (n, m)
        gap = np.maximum(pb.min(axis=0) - pa.max(axis=0), pa.min(axis=0) - pb.max(axis=0))
        if np.any(gap > clearance_m):
            return False
    return True


def rectangle(x_m: float, y_m: float, yaw_rad: float, length_m: float,
              width_m: float) -> np.ndarray:
    """Corners (4, 2) of a rectangle centred at (x, y), ``length_m`` along its yaw axis."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    hl, hw = length_m / 2.0, width_m / 2.0
    local = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
    return local @ np.array([[c, s], [-s, c]]) + np.array([x_m, y_m])


@dataclass(frozen=True)
class Collision:
    """Which obstacle a footprint hits, and what the footprint was."""

    obstacle: int
    what: str


@dataclass(frozen=True)
class ObstacleMap:
    """Convex obstacles in the world; ``clearance_m`` is kept between them and footprints."""

    polygons: tuple[np.ndarray, ...] = ()
    clearance_m: float = 0.0

    def __post_init__(self) -> None:
        hulls = tuple(convex_hull(_finite_points(p, f"obstacle {i}"))
                      for i, p in enumerate(self.polygons))
        object.__setattr__(self, "polygons", hulls)
        if not (isinstance(self.clearance_m, (int, float)) and math.isfinite(self.clearance_m)
                and 0.0 <= self.clearance_m <= 1.0):
            raise ValueError(f"ObstacleMap.clearance_m must be in [0, 1] m; "
                             f"got {self.clearance_m!r}")

    @classmethod
    def from_boxes(cls, boxes: list[tuple[float, float, float, float]],
                   clearance_m: float = 0.0) -> "ObstacleMap":
        """Axis-aligned boxes given as (x_min, y_min, x_max, y_max) in m."""
        polys = []
        for i, (x0, y0, x1, y1) in enumerate(boxes):
            if not (x0 < x1 and y0 < y1):
                raise ValueError(f"box {i} must have x_min < x_max and y_min < y_max")
            polys.append(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float))
        return cls(tuple(polys), clearance_m)

    def hit(self, footprint: np.ndarray, what: str = "footprint") -> Collision | None:
        """The first obstacle ``footprint`` (convex, (n, 2)) collides with, or None."""
        for i, poly in enumerate(self.polygons):
            if polygons_intersect(footprint, poly, self.clearance_m):
                return Collision(i, what)
        return None

    def sole_hit(self, robot: int, side: str, x_m: float, y_m: float,
                 yaw_rad: float) -> Collision | None:
        """Collision of a sole whose ankle is at (x, y, yaw); robot is 0 or 1."""
        if not self.polygons:
            return None
        return self.hit(sole_corners(x_m, y_m, yaw_rad, side),
                        f"robot {robot + 1} {side} sole at ({x_m:.3f}, {y_m:.3f})")

    def object_hit(self, x_m: float, y_m: float, yaw_rad: float, along_m: float,
                   across_m: float) -> Collision | None:
        """Collision of the carried object's footprint centred at (x, y), axis at yaw."""
        if not self.polygons:
            return None
        return self.hit(rectangle(x_m, y_m, yaw_rad, along_m, across_m),
                        f"object at ({x_m:.3f}, {y_m:.3f})")


EMPTY_MAP = ObstacleMap()
