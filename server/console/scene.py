"""The 3D scene: ground grid, both NAOs from our URDF, the table and load, and per robot (in its
colour) measured and reference ZMP, CoM ground projection, support polygon, next footsteps,
interaction-force arrow and the MPC's predicted ZMP and CoM over the horizon; the goal (marker
and draggable gizmo).

:class:`PairScene` is shared by every client (``server.scene``); :meth:`PairScene.update` is
called by the console's draw thread inside ``server.atomic()`` and only redraws what changed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import viser
from viser.extras import ViserUrdf

from robots.kinematics import hand_transforms
from robots.nao_model import URDF_PATH
from robots.wire import schemas
from server.console.feed import Snapshot
from server.console.urdf_pose import FastUrdfPose

COLORS = {1: (60, 120, 230), 2: (220, 70, 60)}                  # robot 1 blue, robot 2 red
MESH_RGB = {1: (0.45, 0.6, 0.95), 2: (0.95, 0.5, 0.45)}
TABLE_SIZE_M = (0.60, 0.20, 0.02)            # along the pair axis x, across y, thickness
LOAD_SIZE_M = 0.08
FOOT_SIZE_M = (0.16, 0.088)
DEFAULT_TORSO_Z_M = 0.33
FORCE_SCALE_M_PER_N = 0.02
GROUND_Z_M = 0.002                           # markers sit just above the grid
GEOMETRY_PERIOD_S = 0.2                      # polylines (polygon, footsteps, predictions)
GROUND_SIZE_M = 12.0                         # the floor grid, kept under the pair
GIZMO_SCALE = 0.5                            # the goal gizmo's handles (m)
PREVIEW_RGB = (40, 160, 80)                  # a goal's previewed footsteps
JOINT_TOL_RAD = 1e-3                         # a joint frame is re-sent when it moved more
POSE_TOL = 2e-4                              # m, or quaternion units (~0.02°): below a pixel
MARKER_TOL_M = 1e-3                          # ground markers (the measured ZMP carries noise)


def moved(old: Any, new: Any, tol: float) -> bool:
    """Whether ``new`` differs from ``old`` (scalars, short vectors or arrays) by more than
    ``tol`` in any component (or in shape or type)."""
    if isinstance(new, np.ndarray) or isinstance(old, np.ndarray):
        a, b = np.asarray(old, dtype=float), np.asarray(new, dtype=float)
        return a.shape != b.shape or bool(np.abs(a - b).max(initial=0.0) > tol)
    if isinstance(new, (tuple, list)) and isinstance(old, (tuple, list)):   # a pose: ~1 µs
        return len(old) != len(new) or any(abs(a - b) > tol for a, b in zip(old, new))
    if isinstance(new, float) and isinstance(old, float):
        return abs(old - new) > tol
    return bool(old != new)          # text, colours, icons, flags


def set_if_changed(handle: Any, attr: str, value: Any, tol: float = POSE_TOL) -> None:
    """Assign ``handle.attr = value`` only if it moved more than ``tol`` from the value last
    sent (each assignment is a message to every browser and a frame for its renderer)."""
    cache = handle.__dict__.setdefault("_tandem_last", {})
    if attr in cache and not moved(cache[attr], value, tol):
        return
    if isinstance(value, np.ndarray) and value.size <= 4:
        value = tuple(float(v) for v in value)
    cache[attr] = value
    setattr(handle, attr, value)


def rpy_to_wxyz(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def wxyz_to_yaw(wxyz: Any) -> float:
    w, x, y, z = (float(v) for v in wxyz)
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def polyline_segments(points: list[tuple[float, float]], z: float, closed: bool = False
                      ) -> np.ndarray:
    """(N, 2, 3) segments joining consecutive xy points at height z."""
    pts = np.array([(x, y, z) for x, y in points], dtype=np.float32).reshape(-1, 3)
    if closed and len(pts) > 2:
        pts = np.vstack([pts, pts[:1]])
    if len(pts) < 2:
        return np.zeros((0, 2, 3), dtype=np.float32)
    return np.stack([pts[:-1], pts[1:]], axis=1)


def footstep_segments(steps: list[schemas.Footstep]) -> np.ndarray:
    segs = []
    lx, ly = FOOT_SIZE_M[0] / 2, FOOT_SIZE_M[1] / 2
    for s in steps:
        c, si = math.cos(s.yaw_rad), math.sin(s.yaw_rad)
        corners = [(s.x_m + c * dx - si * dy, s.y_m + si * dx + c * dy)
                   for dx, dy in ((lx, ly), (-lx, ly), (-lx, -ly), (lx, -ly))]
        segs.append(polyline_segments(corners, GROUND_Z_M, closed=True))
    return np.concatenate(segs) if segs else np.zeros((0, 2, 3), dtype=np.float32)


def torso_pose(state: schemas.RobotState, robot: int, distance_m: float
               ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(xyz, rpy) of the torso; what the robot side cannot tell defaults to the start pose."""
    if state.torso_xyz_m is not None:
        xyz = tuple(state.torso_xyz_m)
    elif state.com_pos_m is not None:
        xyz = (state.com_pos_m[0], state.com_pos_m[1], DEFAULT_TORSO_Z_M)
    else:
        xyz = (0.0 if robot == 1 else distance_m, 0.0, DEFAULT_TORSO_Z_M)
    rpy = tuple(state.torso_rpy_rad) if state.torso_rpy_rad is not None else (
        0.0, 0.0, 0.0 if robot == 1 else math.pi)
    return xyz, rpy  # type: ignore[return-value]


class RobotLayer:
    """One NAO and its markers, under ``/robot<r>``."""

    def __init__(self, scene: Any, server: viser.ViserServer, robot: int) -> None:
        self.robot = robot
        rgb = COLORS[robot]
        self.base = scene.add_frame(f"/robot{robot}", show_axes=False)
        self.urdf = ViserUrdf(server, URDF_PATH, root_node_name=f"/robot{robot}",
                              mesh_color_override=MESH_RGB[robot])
        self._fast = FastUrdfPose(self.urdf)     # ViserUrdf.update_cfg costs ~10 ms a call
        self.label = scene.add_label(f"/robot{robot}/label", f"robot {robot}",
                                     position=(0.0, 0.0, 0.28), anchor="bottom-center")
        m = f"/markers{robot}"
        self.zmp = scene.add_icosphere(f"{m}/zmp_measured", 0.012, rgb, visible=False)
        self.zmp_ref = scene.add_icosphere(f"{m}/zmp_ref", 0.016, rgb, wireframe=True,
                                           visible=False)
        # the feet hide the ground markers: a label (drawn without depth test) marks the ZMP
        scene.add_label(f"{m}/zmp_measured/label", f"ZMP {robot}", font_screen_scale=0.6,
                        anchor="top-center")
        self.com = scene.add_cylinder(f"{m}/com_ground", 0.02, 0.003, rgb, opacity=0.6,
                                      wxyz=(math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0),
                                      visible=False)
        empty = np.zeros((1, 2, 3), dtype=np.float32)
        self.polygon = scene.add_line_segments(f"{m}/support", empty, rgb, thickness=0.004,
                                               visible=False)
        self.steps = scene.add_line_segments(f"{m}/footsteps", empty, rgb, thickness=0.003,
                                             visible=False)
        self.pred_zmp = scene.add_line_segments(f"{m}/predicted_zmp", empty, rgb,
                                                thickness=0.003, visible=False)
        self.pred_com = scene.add_line_segments(f"{m}/predicted_com", empty,
                                                tuple(int(0.6 * c) for c in rgb),
                                                thickness=0.003, visible=False)
        self.force = scene.add_arrows(f"{m}/force", np.zeros((1, 2, 3), dtype=np.float32), rgb,
                                      shaft_radius=0.006, head_radius=0.014, head_length=0.03,
                                      visible=False)
        self._q: np.ndarray | None = None
        self._hands_mid = np.array([0.1, 0.0, 0.0])      # torso frame, from the joint angles
        self.hand_xyz = np.array([0.1, 0.0, 0.2])
        self.yaw = 0.0
        self.xyz = np.zeros(3)

    def pose(self, state: schemas.RobotState, distance_m: float) -> None:
        xyz, rpy = torso_pose(state, self.robot, distance_m)
        set_if_changed(self.base, "position", xyz)
        set_if_changed(self.base, "wxyz", rpy_to_wxyz(*rpy))
        q = np.asarray(state.joint_pos_rad, dtype=float)
        if self._q is None or moved(self._q, q, JOINT_TOL_RAD):
            self._q = q
            self._fast.update(q, JOINT_TOL_RAD)
            left, right = hand_transforms(q)
            self._hands_mid = 0.5 * (left[:3, 3] + right[:3, 3])
        mid = self._hands_mid
        c, s = math.cos(rpy[2]), math.sin(rpy[2])
        self.xyz = np.asarray(xyz, dtype=float)
        self.yaw = rpy[2]
        self.hand_xyz = self.xyz + np.array([c * mid[0] - s * mid[1], s * mid[0] + c * mid[1],
                                             mid[2]])

    def diag(self, d: schemas.RobotDiag, geometry: bool = True) -> None:
        """Markers from one tick's diagnostics; ``geometry`` also redraws the polylines (costly
        for a browser: the console does it at :data:`GEOMETRY_PERIOD_S`)."""
        zmp = d.zmp_measured_m if d.zmp_measured_m is not None else d.zmp_model_m
        set_if_changed(self.zmp, "position", (zmp[0], zmp[1], GROUND_Z_M), MARKER_TOL_M)
        set_if_changed(self.zmp_ref, "position", (d.zmp_ref_m[0], d.zmp_ref_m[1], GROUND_Z_M),
                       MARKER_TOL_M)
        com = d.com_measured_m if d.com_measured_m is not None else d.com_ref_m
        set_if_changed(self.com, "position", (com[0], com[1], GROUND_Z_M), MARKER_TOL_M)
        for h in (self.zmp, self.zmp_ref, self.com):
            set_if_changed(h, "visible", True)
        if geometry:
            self._geometry(d)
        f = float(d.interaction_force_n)
        length = max(-0.3, min(0.3, f * FORCE_SCALE_M_PER_N))
        if abs(length) > 1e-3:
            start = self.hand_xyz
            set_if_changed(self.force, "points",
                           np.array([[start, start + (length, 0.0, 0.0)]], dtype=np.float32),
                           tol=2e-3)
            set_if_changed(self.force, "visible", True)
        else:
            set_if_changed(self.force, "visible", False)

    def _geometry(self, d: schemas.RobotDiag) -> None:
        self._lines(self.polygon, polyline_segments(list(d.support_polygon_m), GROUND_Z_M, True))
        self._lines(self.steps, footstep_segments(list(d.footsteps)))
        self._lines(self.pred_zmp, polyline_segments(list(d.predicted_zmp_m), GROUND_Z_M + 0.002))
        self._lines(self.pred_com, polyline_segments(list(d.predicted_com_m), GROUND_Z_M + 0.004))

    @staticmethod
    def _lines(handle: Any, segs: np.ndarray) -> None:
        if len(segs):
            set_if_changed(handle, "points", segs, tol=1e-3)
            set_if_changed(handle, "visible", True)
        else:
            set_if_changed(handle, "visible", False)


class PairScene:
    """Everything in the shared 3D scene and its per-frame update."""

    def __init__(self, server: viser.ViserServer, distance_m: float) -> None:
        scene = server.scene
        self.distance_m = distance_m
        scene.set_up_direction("+z")
        # no shadows, no HDRI: cheap to render (a software-WebGL browser stays responsive)
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        scene.configure_environment_map(None)
        scene.add_light_hemisphere("/light", intensity=1.5)
        self.ground = scene.add_grid("/ground", width=GROUND_SIZE_M, height=GROUND_SIZE_M,
                                     cell_size=0.1, section_size=1.0)
        self.robots = {r: RobotLayer(scene, server, r) for r in (1, 2)}
        self.table = scene.add_box("/table", (150, 110, 70), TABLE_SIZE_M,
                                   position=(distance_m / 2, 0.0, 0.2))
        self.load = scene.add_box("/table/load", (230, 180, 40), (LOAD_SIZE_M,) * 3,
                                  position=(0.0, 0.0, (TABLE_SIZE_M[2] + LOAD_SIZE_M) / 2))
        self.goal_marker = scene.add_frame("/goal", axes_length=0.12, axes_radius=0.006,
                                           visible=False)
        self.goal_label = scene.add_label("/goal/label", "goal", anchor="bottom-center")
        # in the ground plane only (x, y and yaw), with handles big enough to grab
        self.gizmo = scene.add_transform_controls(
            "/goal_gizmo", scale=GIZMO_SCALE, line_width=5.0, active_axes=(True, True, False),
            position=(distance_m / 2, 0.0, 0.0), depth_test=False)
        scene.add_label("/goal_gizmo/label", "drag: goal pose", anchor="bottom-center")
        self.preview = scene.add_line_segments("/goal_preview", np.zeros((0, 2, 3), np.float32),
                                               PREVIEW_RGB, thickness=0.003, visible=False)
        self._seen: dict[str, int] = {}
        self._geometry_t = -1e9

    def gizmo_pose(self) -> tuple[float, float, float]:
        """Goal (x m, y m, yaw rad) of the draggable gizmo."""
        p = self.gizmo.position
        return float(p[0]), float(p[1]), wxyz_to_yaw(self.gizmo.wxyz)

    def place_gizmo(self, pose: tuple[float, float, float]) -> None:
        """Put the gizmo at ``pose`` (x m, y m, yaw rad): a typed goal, or the pair itself."""
        position, wxyz = (pose[0], pose[1], 0.0), rpy_to_wxyz(0.0, 0.0, pose[2])
        # against the handle's own pose, which a drag changes too (not set_if_changed's cache)
        if moved(tuple(self.gizmo.position), position, POSE_TOL):
            self.gizmo.position = position
        if moved(tuple(self.gizmo.wxyz), wxyz, POSE_TOL):
            self.gizmo.wxyz = wxyz

    def show_preview(self, landings: tuple | None) -> None:
        """Draw a goal's previewed landings (``controller.footsteps.Footstep``; None: none)."""
        if landings:
            set_if_changed(self.preview, "points", footstep_segments(list(landings)), tol=1e-4)
        set_if_changed(self.preview, "visible", bool(landings))

    def follow_ground(self, centre: tuple[float, float]) -> None:
        """Keep the floor grid under the pair (moved by whole metres, so its lines stay put)."""
        set_if_changed(self.ground, "position", (round(centre[0]), round(centre[1]), 0.0))

    def _new(self, key: str, seq: int) -> bool:
        if self._seen.get(key) == seq:
            return False
        self._seen[key] = seq
        return True

    def update(self, snap: Snapshot, now: float = 0.0) -> None:
        """Redraw from a snapshot (only parts whose message changed); ``now`` (monotonic s)
        paces the polylines."""
        moved = False
        for rid, rec in snap.states.items():
            if rec is not None and self._new(f"state{rid}", rec.msg.seq):
                self.robots[rid].pose(rec.msg, self.distance_m)
                moved = True
        if moved:
            self._table(snap)
        if snap.diag is not None and self._new("diag", snap.diag.msg.seq):
            d: schemas.Diag = snap.diag.msg
            geometry = now - self._geometry_t >= GEOMETRY_PERIOD_S
            if geometry:
                self._geometry_t = now
            for rd in d.robots:
                self.robots[rd.robot].diag(rd, geometry)
            if d.goal_pose is not None:
                set_if_changed(self.goal_marker, "position",
                               (d.goal_pose[0], d.goal_pose[1], GROUND_Z_M))
                set_if_changed(self.goal_marker, "wxyz", rpy_to_wxyz(0.0, 0.0, d.goal_pose[2]))
                set_if_changed(self.goal_marker, "visible", True)
            m0 = d.params.get("m0_kg")
            if m0 is not None:
                side = LOAD_SIZE_M * max(0.3, min(2.0, (max(m0, 0.0) / 1.0) ** (1 / 3)))
                set_if_changed(self.load, "dimensions", (side, side, side))
                set_if_changed(self.load, "position", (0.0, 0.0, (TABLE_SIZE_M[2] + side) / 2))
                set_if_changed(self.load, "visible", bool(m0 > 0))

    def _table(self, snap: Snapshot) -> None:
        r1, r2 = self.robots[1], self.robots[2]
        if snap.states.get(1) is None or snap.states.get(2) is None:
            return
        centre = 0.5 * (r1.hand_xyz + r2.hand_xyz)
        yaw = math.atan2(r2.xyz[1] - r1.xyz[1], r2.xyz[0] - r1.xyz[0])
        set_if_changed(self.table, "position", tuple(centre - (0.0, 0.0, TABLE_SIZE_M[2] / 2)))
        set_if_changed(self.table, "wxyz", rpy_to_wxyz(0.0, 0.0, yaw))
