"""The room the pair carries its object through (Fig. 3's global level): rectangular bounds
(walls) and named obstacles, simple polygons in the world frame (x, y in m).

:func:`parse_world` validates the JSON form of issue 21 (a world file) and :func:`world_to_json`
writes it back; :meth:`World.obstacle_map` gives the local planner's convex-polygon map (§7),
a non-convex obstacle split into convex parts (a constrained triangulation, its triangles
merged while the union stays convex). Geometry is shapely's (GEOS): validity, triangulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely

from controller.obstacles import ObstacleMap

Point = tuple[float, float]
Bounds = tuple[Point, Point]


class WorldError(ValueError):
    """A world that cannot be used; the message names the failing field
    (``bounds``, ``obstacles[2].polygon``, ...)."""


@dataclass(frozen=True)
class Obstacle:
    """A named obstacle: a simple polygon (≥ 3 points, x m, y m, world frame, either winding)."""

    name: str
    polygon: tuple[Point, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "polygon", _check_obstacle(self.name, self.polygon, "obstacle"))

    @property
    def geometry(self) -> shapely.Polygon:
        """The obstacle as a shapely polygon."""
        return shapely.Polygon(self.polygon)

    def convex_parts(self) -> tuple[np.ndarray, ...]:
        """The polygon as convex pieces ((n, 2) arrays, m) whose union is the polygon."""
        return convex_parts(self.geometry)


@dataclass(frozen=True)
class World:
    """Bounds ((x_min, y_min), (x_max, y_max)) in m — walls all round — and obstacles with
    unique names."""

    bounds: Bounds
    obstacles: tuple[Obstacle, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "bounds", _check_bounds(self.bounds))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        seen: set[str] = set()
        for i, ob in enumerate(self.obstacles):
            if not isinstance(ob, Obstacle):
                raise WorldError(f"obstacles[{i}]: must be an Obstacle; got {type(ob).__name__}")
            if ob.name in seen:
                raise WorldError(f"obstacles[{i}].name: {ob.name!r} is used twice; "
                                 f"names must be unique")
            seen.add(ob.name)

    @property
    def size_m(self) -> tuple[float, float]:
        """The room's extent along x and y (m)."""
        (x0, y0), (x1, y1) = self.bounds
        return (x1 - x0, y1 - y0)

    def names(self) -> tuple[str, ...]:
        """The obstacles' names, in order."""
        return tuple(ob.name for ob in self.obstacles)

    def obstacle(self, name: str) -> Obstacle:
        """The obstacle called ``name``; KeyError when there is none."""
        for ob in self.obstacles:
            if ob.name == name:
                return ob
        raise KeyError(f"no obstacle named {name!r} (there are: {', '.join(self.names())})")

    def with_obstacle(self, obstacle: Obstacle) -> "World":
        """This world with ``obstacle`` added, or replacing the one of the same name (in place
        in the order)."""
        if not isinstance(obstacle, Obstacle):
            raise WorldError(f"obstacle: must be an Obstacle; got {type(obstacle).__name__}")
        obs = list(self.obstacles)
        for i, ob in enumerate(obs):
            if ob.name == obstacle.name:
                obs[i] = obstacle
                break
        else:
            obs.append(obstacle)
        return World(self.bounds, tuple(obs))

    def without_obstacle(self, name: str) -> "World":
        """This world without the obstacle called ``name`` (KeyError when there is none)."""
        self.obstacle(name)
        return World(self.bounds, tuple(ob for ob in self.obstacles if ob.name != name))

    def obstacle_map(self, clearance_m: float = 0.0) -> ObstacleMap:
        """The local planner's map (§7): every obstacle as convex polygons, with
        ``clearance_m`` (m) kept between them and the footprints. The bounds are not in it
        (the global planner keeps the path inside them)."""
        return ObstacleMap(tuple(p for ob in self.obstacles for p in ob.convex_parts()),
                           clearance_m)


def convex_parts(poly: shapely.Polygon) -> tuple[np.ndarray, ...]:
    """A simple polygon as convex pieces ((n, 2) arrays, m): itself when convex, else its
    constrained Delaunay triangles, neighbours merged while the union stays convex.

    Args:
        poly: a valid polygon without holes.
    Returns:
        The pieces, counter-clockwise, without the closing point.
    """
    if poly.convex_hull.area - poly.area <= 1e-12 * max(poly.area, 1.0):
        return (_ring(poly),)
    pieces = [t for t in shapely.get_parts(shapely.constrained_delaunay_triangles(poly))
              if t.area > 1e-15]
    merged = True
    while merged:                       # greedy Hertel–Mehlhorn-like merge of neighbours
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                a, b = pieces[i], pieces[j]
                if a.intersection(b).length <= 1e-12:
                    continue            # not sharing an edge
                u = shapely.union(a, b).normalize()
                if u.geom_type == "Polygon" and u.convex_hull.area - u.area <= 1e-12:
                    pieces[i] = shapely.Polygon(u.exterior)
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return tuple(_ring(p) for p in pieces)


def _ring(poly: shapely.Polygon) -> np.ndarray:
    ring = shapely.orient_polygons(poly).exterior
    return np.asarray(ring.coords, dtype=float)[:-1]


def _number(v: object, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise WorldError(f"{field}: must be a number; got {v!r}")
    if not math.isfinite(v):
        raise WorldError(f"{field}: must be finite; got {v!r}")
    return float(v)


def _point(p: object, field: str) -> Point:
    if not isinstance(p, (list, tuple)) or len(p) != 2:
        raise WorldError(f"{field}: must be a point [x, y] in m; got {p!r}")
    return (_number(p[0], f"{field}[0]"), _number(p[1], f"{field}[1]"))


def _check_bounds(b: object) -> Bounds:
    if not isinstance(b, (list, tuple)) or len(b) != 2:
        raise WorldError(f"bounds: must be [[x_min, y_min], [x_max, y_max]] in m; got {b!r}")
    lo, hi = _point(b[0], "bounds[0]"), _point(b[1], "bounds[1]")
    if not (lo[0] < hi[0] and lo[1] < hi[1]):
        raise WorldError(f"bounds: must have x_min < x_max and y_min < y_max; "
                         f"got {[list(lo), list(hi)]}")
    return (lo, hi)


def _check_obstacle(name: object, raw: object, field: str) -> tuple[Point, ...]:
    """The polygon's points, checked (≥ 3 finite points, an area, simple)."""
    if not isinstance(name, str) or not name.strip():
        raise WorldError(f"{field}.name: must be a non-empty string; got {name!r}")
    if not isinstance(raw, (list, tuple)) or len(raw) < 3:
        raise WorldError(f"{field}.polygon: must be a list of at least 3 points [x, y]; "
                         f"got {raw!r}")
    pts = tuple(_point(p, f"{field}.polygon[{k}]") for k, p in enumerate(raw))
    if len(pts) > 3 and pts[0] == pts[-1]:
        pts = pts[:-1]                  # a closed ring written out: drop the repeat
    poly = shapely.Polygon(pts)
    if len(set(pts)) < 3 or poly.convex_hull.area <= 1e-12:
        raise WorldError(f"{field}.polygon: has no area (its points are repeated or on a line)")
    reason = shapely.is_valid_reason(poly)
    if "Self-intersection" in reason or poly.area <= 1e-12:
        raise WorldError(f"{field}.polygon: is not simple (its edges cross: {reason})")
    if not poly.is_valid:
        raise WorldError(f"{field}.polygon: is not a simple polygon ({reason})")
    return pts


def parse_world(data: object) -> World:
    """A world from its JSON form ``{"bounds": [[x_min, y_min], [x_max, y_max]], "obstacles":
    [{"name": ..., "polygon": [[x, y], ...]}, ...]}`` (m, world frame).

    Args:
        data: the decoded JSON.
    Returns:
        The :class:`World`.
    Raises:
        WorldError: naming the failing field (``bounds``, ``obstacles[2].polygon``, ...).
    """
    if not isinstance(data, dict):
        raise WorldError(f"world: must be an object with 'bounds' and 'obstacles'; "
                         f"got {type(data).__name__}")
    unknown = sorted(set(data) - {"bounds", "obstacles"})
    if unknown:
        raise WorldError(f"world: unknown field(s) {', '.join(map(repr, unknown))} "
                         f"(a world has 'bounds' and 'obstacles')")
    if "bounds" not in data:
        raise WorldError("bounds: missing (give [[x_min, y_min], [x_max, y_max]] in m)")
    bounds = _check_bounds(data["bounds"])
    raw = data.get("obstacles", [])
    if not isinstance(raw, list):
        raise WorldError(f"obstacles: must be a list; got {type(raw).__name__}")
    obstacles = []
    for i, item in enumerate(raw):
        field = f"obstacles[{i}]"
        if not isinstance(item, dict):
            raise WorldError(f"{field}: must be an object with 'name' and 'polygon'")
        extra = sorted(set(item) - {"name", "polygon"})
        if extra:
            raise WorldError(f"{field}: unknown field(s) {', '.join(map(repr, extra))}")
        for key in ("name", "polygon"):
            if key not in item:
                raise WorldError(f"{field}.{key}: missing")
        pts = _check_obstacle(item["name"], item["polygon"], field)
        obstacles.append(Obstacle(item["name"], pts))
    return World(bounds, tuple(obstacles))


def world_to_json(world: World) -> dict:
    """The JSON form of ``world`` (what :func:`parse_world` reads)."""
    (x0, y0), (x1, y1) = world.bounds
    return {"bounds": [[x0, y0], [x1, y1]],
            "obstacles": [{"name": ob.name, "polygon": [[x, y] for x, y in ob.polygon]}
                          for ob in world.obstacles]}
