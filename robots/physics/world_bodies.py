"""A world's obstacles in the MuJoCo model of the pair (issue 21): each convex polygon (world
frame, x and y in m) a static prism standing on the floor, a mesh geom of the world body that
the robots' soles and torso boxes and the table collide with (contact type of the floor).

A non-convex obstacle is given as its convex parts (``controller.world.World.obstacle_map``):
MuJoCo collides with a mesh's convex hull.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

OBSTACLE_HEIGHT_M = 0.75          # taller than a NAO (0.574 m): a wall, a bench's side
OBSTACLE_RGBA = (0.45, 0.5, 0.6, 1.0)

Polygon = Sequence[Sequence[float]]


def prism_vertices(polygon: Polygon, height_m: float = OBSTACLE_HEIGHT_M) -> np.ndarray:
    """The prism over ``polygon`` ((n ≥ 3, 2), m) from the floor up to ``height_m``: (2n, 3).

    Raises:
        ValueError: fewer than 3 points, non-finite coordinates or a height outside (0, 10] m.
    """
    p = np.asarray(polygon, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 3 or not np.all(np.isfinite(p)):
        raise ValueError(f"an obstacle polygon needs at least 3 finite points [x, y]; "
                         f"got shape {p.shape}")
    if not 0.0 < height_m <= 10.0:
        raise ValueError(f"obstacle height must be in (0, 10] m; got {height_m!r}")
    n = len(p)
    return np.concatenate([np.c_[p, np.zeros(n)], np.c_[p, np.full(n, height_m)]])


def add_obstacles(spec: mujoco.MjSpec, polygons: Sequence[Polygon],
                  height_m: float = OBSTACLE_HEIGHT_M) -> list[str]:
    """Add each convex polygon of ``polygons`` to ``spec``'s world body as a static prism.

    Args:
        spec: the pair's model before compiling (``robots.physics.model.build_spec``).
        polygons: convex polygons, (n, 2) points each (world frame, m).
        height_m: the prisms' height (m).
    Returns:
        The geoms' names (``obstacle0``, ``obstacle1``, …).
    """
    names = []
    for k, poly in enumerate(polygons):
        name = f"obstacle{k}"
        mesh = spec.add_mesh(name=name)
        mesh.uservert = prism_vertices(poly, height_m).ravel().tolist()
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name,
                                contype=1, conaffinity=2, rgba=list(OBSTACLE_RGBA))
        names.append(name)
    return names
