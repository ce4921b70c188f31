"""The global planner's search: a hybrid A* over the pair's motion primitives (a lattice of
(x, y, θ) cells whose nodes keep their exact poses), guided by a 2-D cost-to-go, with a direct
connection to the goal tried as the search goes.

Primitives are goal commands the local planner walks (:mod:`controller.global_planner_walk`), in the
pair frame: forward and backward along the object's axis, sideways, turns in place about the
object's centre and forward/backward arcs whose turn and advance saturate the step limits
together. Their cost is walking time (steps × step period).
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt, label
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from controller.global_planner_check import FootprintChecker
from controller.global_planner_walk import interpolate, segment_steps
from controller.obstacles import Pose, compose_pose, wrap_angle
from controller.planner import max_pair_turn_rad
from controller.planner_types import PlannerParams


@dataclass(frozen=True)
class Primitive:
    """One motion primitive from the pair frame's origin: its end pose, its step poses and the
    samples checked along it (pair frame, m, rad), and its walking steps."""

    name: str
    end: Pose
    samples: np.ndarray        # (k, 3), the end last, the start excluded
    steps: int


def make_primitives(planner: PlannerParams, forward_m: float, sideways_m: float,
                    turn_rad: float, max_move_m: float, reach_m: float) -> tuple[Primitive, ...]:
    """The primitive set, sized from the step limits (m, rad; ``max_move_m`` the sampling)."""
    ends: dict[str, Pose] = {
        "forward": (forward_m, 0.0, 0.0), "backward": (-forward_m, 0.0, 0.0),
        "left": (0.0, sideways_m, 0.0), "right": (0.0, -sideways_m, 0.0),
        "turn-left": (0.0, 0.0, turn_rad), "turn-right": (0.0, 0.0, -turn_rad)}
    # an arc that walks at the step limit while it turns at the in-place turn rate
    per_step_turn = turn_steps_rad(planner)
    radius = planner.max_advance_m / per_step_turn
    ax, ay = radius * math.sin(turn_rad), radius * (1.0 - math.cos(turn_rad))
    for sx, fb in ((1.0, "forward"), (-1.0, "backward")):
        for sy, lr in ((1.0, "left"), (-1.0, "right")):
            ends[f"arc-{fb}-{lr}"] = (sx * ax, sy * ay, sx * sy * turn_rad)
    out = []
    for name, end in ends.items():
        steps = segment_steps((0.0, 0.0, 0.0), end, planner)
        samples = interpolate(steps, max_move_m, reach_m)[1:]
        out.append(Primitive(name, tuple(map(float, steps[-1])), samples, len(steps) - 1))
    return tuple(out)


def turn_steps_rad(planner: PlannerParams) -> float:
    """The pair's turn in place per step (rad)."""
    return max_pair_turn_rad(planner)


class CostToGo:
    """A 2-D lower bound of the walking time to the goal: shortest paths over the cells a disc
    the footprint always covers can cross, divided by the fastest walking speed."""

    def __init__(self, checker: FootprintChecker, goal: Pose, resolution_m: float,
                 disc_m: float, fastest_m_per_s: float) -> None:
        (x0, y0), (x1, y1) = checker.world.bounds
        self.x0, self.y0, self.res = x0, y0, resolution_m
        nx = max(2, int(math.ceil((x1 - x0) / resolution_m)) + 1)
        ny = max(2, int(math.ceil((y1 - y0) / resolution_m)) + 1)
        self.nx, self.ny = nx, ny
        xs, ys = np.meshgrid(x0 + resolution_m * np.arange(nx), y0 + resolution_m * np.arange(ny),
                             indexing="ij")
        # a cell is free if the disc, shrunk by the cell's half-diagonal, is: never too strict
        free = checker.disc_free(xs.ravel(), ys.ravel(),
                                 max(0.0, disc_m - 0.75 * resolution_m)).reshape(nx, ny)
        gi, gj = self.cell(goal[0], goal[1])
        free[gi, gj] = True
        idx = -np.ones((nx, ny), dtype=np.int64)
        idx[free] = np.arange(int(free.sum()))
        rows, cols, w = [], [], []
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            a = idx[max(0, -di):nx - max(0, di), max(0, -dj):ny - max(0, dj)]
            b = idx[max(0, di):nx - max(0, -di), max(0, dj):ny - max(0, -dj)]
            m = (a >= 0) & (b >= 0)
            rows.append(a[m])
            cols.append(b[m])
            w.append(np.full(int(m.sum()), math.hypot(di, dj) * resolution_m))
        n = int(free.sum())
        rows, cols, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
        graph = coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
        dist = dijkstra(graph, directed=False, indices=int(idx[gi, gj]))
        self.dist_m = np.full((nx, ny), np.inf)
        self.dist_m[free] = dist
        self.speed = fastest_m_per_s
        self._free, self._idx, self._goal_node = free, idx, int(idx[gi, gj])
        self._edges = (rows, cols, w)
        self._cells = np.column_stack([xs[free], ys[free]])
        self._guide: np.ndarray | None = None
        # how far each cell is from the nearest cell the disc does not fit in (m)
        self.room_m = distance_transform_edt(free) * resolution_m

    def room_at(self, points: np.ndarray) -> np.ndarray:
        """``room_m`` at each point (k, 2) (m; the nearest cell's)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        i = np.clip(np.rint((pts[:, 0] - self.x0) / self.res).astype(int), 0, self.nx - 1)
        j = np.clip(np.rint((pts[:, 1] - self.y0) / self.res).astype(int), 0, self.ny - 1)
        return self.room_m[i, j]

    def guide(self, x: float, y: float, keep_off_m: float = 0.6,
              penalty: float = 10.0) -> np.ndarray | None:
        """A 2-D path (k, 2) of cell centres (m) from (x, y) to the goal that keeps to the
        middle of passages: shortest under a length weighted up to ``1 + penalty`` within
        ``keep_off_m`` of the nearest obstacle or wall. None when there is no way."""
        if not math.isfinite(self.seconds(x, y)):
            return None
        if self._guide is None:
            c = self.room_m[self._free]
            rows, cols, w = self._edges
            near = 0.5 * (c[rows] + c[cols])
            weight = w * (1.0 + penalty * np.clip(1.0 - near / keep_off_m, 0.0, 1.0))
            n = len(c)
            graph = coo_matrix((weight, (rows, cols)), shape=(n, n)).tocsr()
            _, self._guide = dijkstra(graph, directed=False, indices=self._goal_node,
                                      return_predecessors=True)
        node = int(self._idx[self.cell(x, y)])
        out = []
        while node >= 0 and len(out) <= len(self._cells):
            out.append(self._cells[node])
            node = int(self._guide[node])
        return np.array(out)

    def cell(self, x: float, y: float) -> tuple[int, int]:
        """The grid cell nearest (x, y)."""
        i = min(max(int(round((x - self.x0) / self.res)), 0), self.nx - 1)
        j = min(max(int(round((y - self.y0) / self.res)), 0), self.ny - 1)
        return i, j

    def seconds(self, x: float, y: float) -> float:
        """The lower bound of the walking time (s) from (x, y) to the goal; inf: no way."""
        return float(self.dist_m[self.cell(x, y)]) / self.speed


def torsos_connected(checker: FootprintChecker, start: Pose, goal: Pose, distance_m: float,
                     radius_m: float, resolution_m: float) -> bool:
    """A necessary condition for a path: each robot's torso, ``distance_m`` / 2 from the
    object's centre along its axis, finds its goal in the same connected free region for a disc
    of ``radius_m`` (m; the body's half-width and the clearance) — a passage narrower than the
    body is closed (the disc is shrunk by the cells' half-diagonal: never too strict).
    """
    (x0, y0), (x1, y1) = checker.world.bounds
    nx = max(2, int(math.ceil((x1 - x0) / resolution_m)) + 1)
    ny = max(2, int(math.ceil((y1 - y0) / resolution_m)) + 1)
    xs, ys = np.meshgrid(x0 + resolution_m * np.arange(nx), y0 + resolution_m * np.arange(ny),
                         indexing="ij")
    free = checker.disc_free(xs.ravel(), ys.ravel(),
                             max(0.0, radius_m - 0.71 * resolution_m)).reshape(nx, ny)
    labels, _ = label(free, structure=np.ones((3, 3), dtype=int))

    def region(p: Pose, sign: float) -> int:
        x = p[0] + sign * 0.5 * distance_m * math.cos(p[2])
        y = p[1] + sign * 0.5 * distance_m * math.sin(p[2])
        i = min(max(int(round((x - x0) / resolution_m)), 0), nx - 1)
        j = min(max(int(round((y - y0) / resolution_m)), 0), ny - 1)
        return int(labels[i, j])

    return all(region(start, s) == region(goal, s) != 0 for s in (-1.0, 1.0))


@dataclass
class SearchResult:
    """Waypoints found (start first, goal last), or none; nodes expanded; time taken (s);
    ``exhausted`` when every reachable cell was expanded (no way through)."""

    path: list[Pose] | None
    expansions: int
    elapsed_s: float
    exhausted: bool


def hybrid_astar(checker: FootprintChecker, start: Pose, goal: Pose,
                 primitives: tuple[Primitive, ...], cost_to_go: CostToGo,
                 connect: Callable[[Pose], list[Pose] | None], *, weight: float, resolution_m: float,
                 heading_bins: int, step_period_s: float, turn_rate_rad_s: float,
                 deadline: float, connect_every: int = 40) -> SearchResult:
    """Weighted A* from ``start``: expand nodes by the primitives (each checked along its
    samples); try ``connect(pose)`` (the waypoints after ``pose`` to the goal, or None) from
    the start, from a node whose cost-to-go is 30 % below the last tried, and at least every
    ``connect_every`` expansions.

    Returns:
        The :class:`SearchResult`; ``exhausted`` when every reachable cell was expanded.
    """
    t0 = time.perf_counter()
    bin_rad = 2.0 * math.pi / heading_bins

    def key(p: Pose) -> tuple[int, int, int]:
        return (int(round(p[0] / resolution_m)), int(round(p[1] / resolution_m)),
                int(round(wrap_angle(p[2]) / bin_rad)) % heading_bins)

    def h(p: Pose) -> float:
        return max(cost_to_go.seconds(p[0], p[1]),
                   abs(wrap_angle(goal[2] - p[2])) / turn_rate_rad_s)

    all_samples = np.concatenate([pr.samples for pr in primitives])
    bounds = np.cumsum([0] + [len(pr.samples) for pr in primitives])
    poses: list[Pose] = [tuple(map(float, start))]
    g: list[float] = [0.0]
    parent: list[int] = [-1]
    best: dict[tuple[int, int, int], float] = {key(poses[0]): 0.0}
    closed: set[tuple[int, int, int]] = set()
    heap = [(weight * h(poses[0]), 0, 0)]
    expansions = 0
    tried_h, tried_at = math.inf, 0         # the direct connection: last tried at

    def done(node: int, tail: list[Pose]) -> SearchResult:
        chain = []
        while node >= 0:
            chain.append(poses[node])
            node = parent[node]
        return SearchResult(chain[::-1] + list(tail), expansions,
                            time.perf_counter() - t0, False)

    while heap:
        if time.perf_counter() > deadline:
            return SearchResult(None, expansions, time.perf_counter() - t0, False)
        _, _, node = heapq.heappop(heap)
        p = poses[node]
        k = key(p)
        if k in closed:
            continue
        closed.add(k)
        hp = h(p)
        if node == 0 or hp < 0.7 * tried_h or expansions - tried_at >= connect_every:
            tried_h, tried_at = min(tried_h, hp), expansions
            tail = connect(p)
            if tail is not None:
                return done(node, tail)
        expansions += 1
        c, s = math.cos(p[2]), math.sin(p[2])
        world = np.column_stack([p[0] + c * all_samples[:, 0] - s * all_samples[:, 1],
                                 p[1] + s * all_samples[:, 0] + c * all_samples[:, 1],
                                 p[2] + all_samples[:, 2]])
        ok = checker.valid(world)
        for j, pr in enumerate(primitives):
            if not ok[bounds[j]:bounds[j + 1]].all():
                continue
            q = compose_pose(p, pr.end)
            kq = key(q)
            if kq in closed:
                continue
            gq = g[node] + pr.steps * step_period_s
            if gq >= best.get(kq, math.inf):
                continue
            hq = h(q)
            if not math.isfinite(hq):
                continue
            best[kq] = gq
            poses.append(q)
            g.append(gq)
            parent.append(node)
            heapq.heappush(heap, (gq + weight * hq, len(poses) - 1, len(poses) - 1))
    return SearchResult(None, expansions, time.perf_counter() - t0, True)

