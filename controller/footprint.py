"""The pair's footprint on the floor (§2, §3.1): both robots' bodies and the carried object, as
the local planner's formation holds them, and its clearance to a world's obstacles and walls.

The pose (x, y, yaw) is the object's centre, its axis from robot 1 to robot 2 (as in
:mod:`controller.planner`): robot i's torso at centre ∓ (L/2)·u(yaw), the robots facing each
other across the object. Each body is a rectangle of the NAO's published overall size, 0.311 m
deep (along its facing) × 0.275 m wide, centred on its torso (Aldebaran's H25 dimensions,
574 × 275 × 311 mm; docs/nao-facts.md); it covers the robot's feet (soles 0.157 × 0.088 m,
within ±0.11 m of the torso sideways at the widest stance). The object is its own rectangle,
``object_along_m`` along the axis × ``object_across_m`` across.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from controller.obstacles import Pose
from controller.params import check_range
from controller.planner_types import PlannerParams
from controller.world import World

NAO_BODY_DEPTH_M = 0.311       # published overall depth of a NAO H25 (docs/nao-facts.md)
NAO_BODY_WIDTH_M = 0.275       # published overall width (docs/nao-facts.md)


@dataclass(frozen=True)
class FootprintParams:
    """The footprint's geometry (m): ``distance_m`` L between the robots' torsos (the local
    planner's), the object's size along the pair's axis and across it, each robot's body depth
    (along its facing) and width."""

    distance_m: float
    object_along_m: float
    object_across_m: float
    body_depth_m: float = NAO_BODY_DEPTH_M
    body_width_m: float = NAO_BODY_WIDTH_M

    def __post_init__(self) -> None:
        for name in ("distance_m", "object_along_m", "object_across_m", "body_depth_m",
                     "body_width_m"):
            check_range("FootprintParams", name, getattr(self, name), 0.0, 10.0)

    @classmethod
    def from_planner(cls, planner: PlannerParams) -> "FootprintParams":
        """The footprint of the formation ``planner`` (the local planner's params) holds."""
        return cls(planner.distance_m, planner.object_along_m, planner.object_across_m)

    def local_rectangles(self) -> np.ndarray:
        """The three rectangles (robot 1, robot 2, object) in the pair frame: (3, 4, 2), m,
        counter-clockwise."""
        def rect(cx: float, length: float, width: float) -> list[list[float]]:
            hl, hw = 0.5 * length, 0.5 * width
            return [[cx - hl, -hw], [cx + hl, -hw], [cx + hl, hw], [cx - hl, hw]]
        half = 0.5 * self.distance_m
        return np.array([rect(-half, self.body_depth_m, self.body_width_m),
                         rect(half, self.body_depth_m, self.body_width_m),
                         rect(0.0, self.object_along_m, self.object_across_m)])

    def local_outline(self) -> np.ndarray:
        """The footprint's outline in the pair frame (the rectangles' union), (n, 2) m,
        counter-clockwise; its convex hull when the rectangles do not touch."""
        union = shapely.union_all(shapely.polygons(self.local_rectangles()))
        if union.geom_type != "Polygon":
            union = union.convex_hull
        return np.asarray(shapely.orient_polygons(union).exterior.coords, dtype=float)[:-1]

    @property
    def radius_m(self) -> float:
        """The farthest the footprint reaches from the object's centre (m)."""
        return float(np.max(np.linalg.norm(self.local_rectangles().reshape(-1, 2), axis=1)))


def place(local: np.ndarray, pose: Pose) -> np.ndarray:
    """Points ``local`` (…, 2) of the pair frame placed at ``pose`` in the world (m)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return local @ np.array([[c, s], [-s, c]]) + np.array([pose[0], pose[1]])


def place_many(local: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Points ``local`` (n, 2) placed at each of ``poses`` (m, 2 + 1): (m, n, 2) in the world."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    x = c * local[None, :, 0] - s * local[None, :, 1] + poses[:, 0:1]
    y = s * local[None, :, 0] + c * local[None, :, 1] + poses[:, 1:2]
    return np.stack([x, y], axis=-1)


def pair_footprint(pose: Pose, params: FootprintParams) -> tuple[np.ndarray, ...]:
    """The pair's footprint at ``pose``: robot 1's body, robot 2's body, the object.

    Args:
        pose: the object's centre (x m, y m, yaw rad) in the world.
        params: the footprint's geometry.
    Returns:
        Three convex polygons, (4, 2) arrays of world points (m).
    """
    return tuple(place(r, pose) for r in params.local_rectangles())


def footprint_clearance(world: World, pose: Pose, params: FootprintParams) -> float:
    """The footprint's clearance at ``pose``: the least distance (m) from any of its polygons to
    an obstacle or to the bounds' walls; negative when it collides (minus how deep it reaches
    into the obstacle, or how far it sticks out of the bounds).

    Args:
        world: the room.
        pose: the object's centre (x m, y m, yaw rad).
        params: the footprint's geometry.
    Returns:
        The clearance (m).
    """
    if not all(math.isfinite(v) for v in pose):
        raise ValueError(f"footprint_clearance: pose must be finite; got {pose!r}")
    polys = pair_footprint(pose, params)
    best = wall_clearance(world, np.concatenate(polys))
    shapes = shapely.polygons(np.stack(polys))
    fp = shapely.union_all(shapes)
    for ob in world.obstacles:
        geom = ob.geometry
        if geom.intersects(fp):
            best = min(best, -penetration_m(fp, geom))
        else:
            best = min(best, float(shapely.distance(fp, geom)))
    return float(best)


def wall_clearance(world: World, points: np.ndarray) -> float:
    """How far (m) the points (n, 2) stay inside the bounds: the least distance to a wall,
    negative when one is outside (the farthest out)."""
    (x0, y0), (x1, y1) = world.bounds
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    inside = np.minimum(np.minimum(p[:, 0] - x0, x1 - p[:, 0]),
                        np.minimum(p[:, 1] - y0, y1 - p[:, 1]))
    return float(inside.min())


def penetration_m(a: shapely.Geometry, b: shapely.Geometry) -> float:
    """How deep two intersecting shapes reach into each other (m, ≥ 0): the farthest a vertex
    of their intersection lies from the boundary it crossed, or the intersection's width
    (twice its largest inscribed circle's radius) where it is more — as when one crosses the
    other through."""
    inter = shapely.intersection(a, b)
    if inter.is_empty or inter.area <= 0.0:
        return 0.0
    pts = shapely.points(shapely.get_coordinates(inter))
    depth = np.maximum(shapely.distance(pts, a.boundary), shapely.distance(pts, b.boundary))
    width = 2.0 * shapely.maximum_inscribed_circle(inter, 1e-4).length
    return float(max(depth.max() if len(depth) else 0.0, width))
