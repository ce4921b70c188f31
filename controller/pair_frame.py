"""The frame the coupled model holds in: the pair along x, even while it turns.

The coupled ZMP model (eq. 2–14) and the MPC (eq. 15–20) take the pair's axis as x: the
object's rest length L lies along x and the eq. 20 bound is on Δ along it. A turning pair
breaks that in the world's axes: at heading θ the rest separation is L·(cos θ, sin θ), and a
model with L along world x pulls the robots back into line with x. Each tick therefore runs in
the *pair frame*:

- rotated by the pair's heading now, θ₀, about the pair's centre now, so that x is the pair's
  axis at this tick (about the centre, not the world's origin, so that the frames of two
  ticks differ by millimetres, not by the pair's distance from the origin times ω·dt);
- with robot 2 in *rest coordinates*: minus its rest offset o(δ) = L·(cos δ − 1, sin δ) for the
  heading change δ = θ − θ₀ the plan makes by then (zero now, growing over the horizon), so
  that the model's coupling K(p₂ − p₁ − L·eₓ) is the true K(p₂ − p₁ − L·u(θ)) at every sample.
  Robot 2's velocity and acceleration lose ȯ and ö, the offset's own motion at the heading rate.
- with the ZMP references less what the offset adds to each robot's ZMP (eq. 8–9): o to robot
  2's through its position, and C_i,ö·ö to robot i's through robot 2's acceleration (the ZMP's
  −z/g·ẍ term, and the carried mass's share of it in robot 1's). Without the latter the model
  would mistake the ZMP of a turning pair by (z/g)·L·θ̈, centimetres while a step turns the
  torsos.

The transform is exact for an isotropic arm stiffness (the paper's K_x = K_y); with different
K_x, K_y the gains are those of the frame at θ₀. The remaining approximation, the fictitious
(Coriolis) terms of a frame turning at ω, is of order (z/g)·L·ω² (0.2 mm at 0.1 rad/s).
Pure functions; angles in rad, positions in m; state blocks are eq. 12's (pos, vel, acc) per
robot, robot 1 in ``[0:3]`` and robot 2 in ``[3:6]`` of each axis.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from controller.frame_conversion_kernels import (
    references_in_frame,
    rotated,
    state_in_frame,
    state_in_world,
)
from controller.frame_kernels import rest_headings, rest_offsets
from controller.frozen import frozen
from controller.heading_kernels import pair_sums, spread_headings, turned_soles
from controller.model import NX
from controller.mpc import AxisPlan, AxisReference, ControlResult
from controller.planner import LocalPlan, PairStep
from controller.series import gradient, unwrap

T = TypeVar("T")


@dataclass(frozen=True)
class PairFrame:
    """One tick's pair frame: heading ``yaw_rad`` (θ₀), origin, and robot 2's rest offsets.

    ``rest_m`` (N + 1, 2): o at now and at each horizon sample k = 1 … N (o[0] = 0);
    ``rest_vel_m_s``, ``rest_acc_m_s2`` (2,): ȯ and ö now; ``next_*``: o, ȯ, ö at k = 1, where the
    tick's integrated state lands; ``zmp_shift_m`` (N + 1, 2 robots, 2 axes): what the offset
    adds to each robot's ZMP at each sample."""

    yaw_rad: float
    origin_m: np.ndarray          # (2,) the frame's origin in the world (the pair's centre)
    rest_m: np.ndarray
    rest_vel_m_s: np.ndarray
    rest_acc_m_s2: np.ndarray
    next_rest_m: np.ndarray
    next_rest_vel_m_s: np.ndarray
    next_rest_acc_m_s2: np.ndarray
    zmp_shift_m: np.ndarray | None = None



SoleTurns = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def sole_turns(steps: tuple[PairStep, ...]) -> SoleTurns:
    """A plan's steps as :func:`planned_yaw` reads them: their lift times (steps,), swing
    spans (steps,) s, and their soles' yaws before them and turns (2 robots, 2 sides, steps)
    rad (each step's ``sole_turn_rad``)."""
    if not steps:
        return np.zeros(0), np.zeros(0), np.zeros((2, 2, 0)), np.zeros((2, 2, 0))
    lifts = np.array([step.lift_s for step in steps])
    spans = np.array([max(step.land_s - step.lift_s, 1e-9) for step in steps])
    y0 = np.concatenate([step.sole_turn_rad[0] for step in steps], axis=-1)
    turn = np.concatenate([step.sole_turn_rad[1] for step in steps], axis=-1)
    return lifts, spans, y0, turn


def planned_yaw(plan: LocalPlan, times_s: np.ndarray, turns: SoleTurns | None = None
                ) -> np.ndarray:
    """The pair's heading (rad, unwrapped) the plan makes at ``times_s``: where its robots'
    torsos point, each the mean of its soles' yaws (a swinging sole turning from lift to landing
    along ``swing_fraction``, as the robots' soles do), robot 2's less π; the pair's, their
    circular mean. That is where a NAO's torso
    points and so where the object is carried, half a step behind the planner's object pose.
    ``turns``: :func:`sole_turns` of the plan's steps, when the caller keeps them.

    Each distinct soles' yaw is turned into a heading once (``heading_kernels.turned_soles``)."""
    times = np.asarray(times_s, dtype=float)
    soles, index = turned_soles(times, *(sole_turns(plan.steps) if turns is None else turns),
                                plan.start.sole_yaws_rad)                 # (M, robot, side)
    sin, cos = np.sin(soles), np.cos(soles)
    m = len(soles)
    torso = np.arctan2(*pair_sums(sin.reshape(2 * m, 2), cos.reshape(2 * m, 2)))
    torso = torso.reshape(m, 2)
    torso[:, 1] -= np.pi                                                   # robot 2 faces back
    heading = np.arctan2(*pair_sums(np.sin(torso), np.cos(torso)))
    yaws, jump_free = spread_headings(heading, index)
    return yaws if jump_free else unwrap(heading[index])


def _columns(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, 2): the 1-D series ``a`` and ``b`` side by side (``np.stack([a, b], axis=-1)``)."""
    out = np.empty((len(a), 2))
    out[:, 0], out[:, 1] = a, b
    return out


def _offset(distance_m: float, delta: np.ndarray, rate: np.ndarray, accel: np.ndarray):
    """o, ȯ, ö (n, 2) of the rest offset L·(u(δ) − eₓ) for the heading changes δ (n,), at the
    rates ω and ω̇ (n,)."""
    c, s = np.cos(delta), np.sin(delta)
    rate, accel = rate[:, None], accel[:, None]
    normal = _columns(-s, c)                      # d u(δ)/dδ
    pos = distance_m * _columns(c - 1.0, s)
    vel = distance_m * rate * normal
    acc = distance_m * (accel * normal - rate**2 * _columns(c, s))
    return pos, vel, acc


def pair_frame(yaw_now_rad: float, horizon_yaw_rad: np.ndarray, distance_m: float,
               sample_period_s: float, origin_m: np.ndarray,
               zmp_acc_gain_s2: np.ndarray | None = None) -> PairFrame:
    """The frame of a tick from the plan's heading now and at the N horizon samples (rad),
    about ``origin_m`` (2,) in the world (eq. 8–9 in rest coordinates).

    The heading rate and its change come from the samples' differences (ω at now from the
    first sample, ω̇ from the first two).

    Args:
        zmp_acc_gain_s2: (2 axes, 2 robots) robot 2's acceleration's coefficient in each
            robot's ZMP, the model's C[:, 5] per axis (s²; ``MpcParams``' models); None: 0
            (the offset's acceleration left out of the ZMP).
    Returns:
        The :class:`PairFrame`.
    """
    horizon = np.asarray(horizon_yaw_rad, dtype=float)
    gain = None if zmp_acc_gain_s2 is None else np.asarray(zmp_acc_gain_s2, dtype=float)
    if gain is not None and gain.shape == (2, 2) and horizon.ndim == 1 and len(horizon) >= 2:
        yaws, delta, jump_free = rest_headings(float(yaw_now_rad), horizon)
        if jump_free:       # the compiled pass (the same floats; numpy's cos and sin)
            offsets = rest_offsets(delta, np.cos(delta), np.sin(delta), float(sample_period_s),
                                   float(distance_m), gain)
            return _frame(yaws, origin_m, *offsets)
    return _numpy_frame(yaw_now_rad, horizon, distance_m, sample_period_s, origin_m,
                        zmp_acc_gain_s2)


def _numpy_frame(yaw_now_rad: float, horizon: np.ndarray, distance_m: float,
                 sample_period_s: float, origin_m: np.ndarray,
                 zmp_acc_gain_s2: np.ndarray | None) -> PairFrame:
    """:func:`pair_frame` in numpy (any horizon, jumps and NaNs too)."""
    yaws = unwrap(np.concatenate([[yaw_now_rad], horizon]))
    delta = yaws - yaws[0]
    rate = gradient(delta, sample_period_s) if len(delta) > 1 else np.zeros(1)
    accel = gradient(rate, sample_period_s) if len(delta) > 2 else np.zeros_like(rate)
    pos, vel, acc = _offset(distance_m, delta, rate, accel)
    shift = np.zeros((len(pos), 2, 2))
    shift[:, 1, :] = pos
    if zmp_acc_gain_s2 is not None:
        gain = np.asarray(zmp_acc_gain_s2, dtype=float)        # (axis, robot)
        shift += acc[:, None, :] * gain.T[None, :, :]
    return _frame(yaws, origin_m, pos, vel, acc, shift)


def _frame(yaws: np.ndarray, origin_m: np.ndarray, pos: np.ndarray, vel: np.ndarray,
           acc: np.ndarray, shift: np.ndarray) -> PairFrame:
    """The :class:`PairFrame` of the unwrapped headings and the rest offsets' o, ȯ, ö and ZMP
    shifts over the samples."""
    nxt = min(1, len(pos) - 1)
    return frozen(PairFrame, yaw_rad=float(yaws[0]), origin_m=np.array(origin_m, dtype=float),
                  rest_m=pos, rest_vel_m_s=vel[0], rest_acc_m_s2=acc[0], next_rest_m=pos[nxt],
                  next_rest_vel_m_s=vel[nxt], next_rest_acc_m_s2=acc[nxt], zmp_shift_m=shift)


def _rotated_vectors(x: np.ndarray, y: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_rotate_xy` of two short 1-D float vectors (compiled, ``math``'s cosine and
    sine)."""
    return rotated(np.asarray(x, dtype=float), np.asarray(y, dtype=float), math.cos(yaw),
                   math.sin(yaw))


def _axes(state: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """A state's x and y axes as float (6,) arrays (eq. 12); ValueError for another shape."""
    x, y = np.asarray(state["x"], dtype=float), np.asarray(state["y"], dtype=float)
    if x.shape != (NX,) or y.shape != (NX,):
        raise ValueError(f"a state's axes must be of shape ({NX},); got {x.shape}, {y.shape}")
    return x, y


def state_to_frame(state: dict[str, np.ndarray], frame: PairFrame) -> dict[str, np.ndarray]:
    """A world state (eq. 12 per axis) in ``frame``: about its origin, rotated by −θ₀, robot 2
    at rest."""
    ox, oy = frame.origin_m.tolist()
    x, y = state_in_frame(*_axes(state), ox, oy, math.cos(-frame.yaw_rad),
                          math.sin(-frame.yaw_rad), frame.rest_vel_m_s, frame.rest_acc_m_s2)
    return {"x": x, "y": y}


def next_state_to_world(state: dict[str, np.ndarray], frame: PairFrame) -> dict[str, np.ndarray]:
    """The tick's integrated state (at k = 1, in ``frame``) back in the world."""
    ox, oy = frame.origin_m.tolist()
    x, y = state_in_world(*_axes(state), ox, oy, math.cos(frame.yaw_rad), math.sin(frame.yaw_rad),
                          frame.next_rest_m, frame.next_rest_vel_m_s, frame.next_rest_acc_m_s2)
    return {"x": x, "y": y}


def _rotate_xy(x: np.ndarray, y: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(yaw), math.sin(yaw)
    return c * x - s * y, s * x + c * y


def references_to_frame(refs: dict[str, AxisReference], frame: PairFrame) -> dict[str, AxisReference]:
    """The horizon's ZMP references in ``frame``: rotated by −θ₀, robot 2's less its rest
    offset at each sample. Support-polygon bounds become the bounding box of each rotated box
    (exact at θ₀ = 0 and for feet aligned with the pair, looser in between)."""
    ox, oy = frame.origin_m.tolist()
    c, s = math.cos(-frame.yaw_rad), math.sin(-frame.yaw_rad)          # as _rotate_xy's
    ref_x = np.asarray(refs["x"].zmp_ref_m, dtype=float)
    ref_y = np.asarray(refs["y"].zmp_ref_m, dtype=float)
    full = _zmp_shift(frame)
    n = len(ref_x) if ref_x.ndim else 0
    if ref_x.ndim != 2 or ref_x.shape != ref_y.shape or ref_x.shape[1] != 2 or len(full) < n + 1:
        raise ValueError(f"references_to_frame: the ZMP references must be (n, 2) each, n < "
                         f"{len(full)}; got {ref_x.shape}, {ref_y.shape}")
    rx, ry = references_in_frame(ref_x, ref_y, ox, oy, c, s, full)
    lo_x, lo_y, hi_x, hi_y = (refs["x"].zmp_min_m, refs["y"].zmp_min_m,
                              refs["x"].zmp_max_m, refs["y"].zmp_max_m)
    if lo_x is None or lo_y is None or hi_x is None or hi_y is None:
        return {"x": frozen(AxisReference, zmp_ref_m=rx, zmp_min_m=None, zmp_max_m=None),
                "y": frozen(AxisReference, zmp_ref_m=ry, zmp_min_m=None, zmp_max_m=None)}
    shift = full[1:n + 1]                                    # (n, robot, axis)
    xs, ys = (lo_x - ox, hi_x - ox), (lo_y - oy, hi_y - oy)        # each corner's products once
    cx, sx, cy, sy = ([k * v for v in vs] for k, vs in ((c, xs), (s, xs), (c, ys), (s, ys)))
    bx = np.stack([cx[i] - sy[j] for i in (0, 1) for j in (0, 1)])
    by = np.stack([sx[i] + cy[j] for i in (0, 1) for j in (0, 1)])
    lo = [bx.min(axis=0), by.min(axis=0)]
    hi = [bx.max(axis=0), by.max(axis=0)]
    for a in (0, 1):
        lo[a] = lo[a] - shift[:, :, a]
        hi[a] = hi[a] - shift[:, :, a]
    return {"x": AxisReference(rx, lo[0], hi[0]), "y": AxisReference(ry, lo[1], hi[1])}


def _zmp_shift(frame: PairFrame) -> np.ndarray:
    """(N + 1, robot, axis): what the rest offset adds to each robot's ZMP (o to robot 2's
    without a frame's own shift)."""
    if frame.zmp_shift_m is not None:
        return frame.zmp_shift_m
    shift = np.zeros((len(frame.rest_m), 2, 2))
    shift[:, 1, :] = frame.rest_m
    return shift


def result_to_world(result: ControlResult, frame: PairFrame) -> ControlResult:
    """A tick's result (inputs, next state, Fig. 14 offsets, and the predictions, converted on
    first use like the MPC's own) back in the world."""
    if not result.ok or not result.axes:
        return result
    px, py = result.axes["x"], result.axes["y"]
    made: list[tuple[np.ndarray, ...]] = []

    def world() -> tuple[np.ndarray, ...]:
        if not made:
            made.append(_world_trajectories(px, py, frame))
        return made[0]

    jerk_x, jerk_y = _rotated_vectors(px.jerk_m_s3, py.jerk_m_s3, frame.yaw_rad)
    nxt = next_state_to_world({"x": px.next_state, "y": py.next_state}, frame)
    axes = {
        "x": _replaced(px, jerk_m_s3=jerk_x, next_state=nxt["x"],
                       trajectories=lambda: (world()[0], world()[2])),
        "y": _replaced(py, jerk_m_s3=jerk_y, next_state=nxt["y"],
                       trajectories=lambda: (world()[1], world()[3])),
    }
    offsets = result.zmp_ref_offset_m
    if offsets:
        ox, oy = _rotated_vectors(offsets["x"], offsets["y"], frame.yaw_rad)
        offsets = {"x": ox, "y": oy}
    return _replaced(result, axes=axes, zmp_ref_offset_m=offsets)


def _world_trajectories(px: AxisPlan, py: AxisPlan, frame: PairFrame) -> tuple[np.ndarray, ...]:
    """The frame plans' predicted CoMs and ZMPs (N, 2) in the world: com x, com y, zmp x,
    zmp y."""
    n = px.predicted_com_m.shape[0]
    rest = np.zeros((n, 2, 2))
    rest[:, 1, :] = frame.rest_m[1:n + 1]
    out = []
    for (ax_arr, ay_arr), add in (((px.predicted_com_m, py.predicted_com_m), rest),
                                  ((px.predicted_zmp_m, py.predicted_zmp_m),
                                   _zmp_shift(frame)[1:n + 1])):
        x, y = _rotate_xy(ax_arr + add[:, :, 0], ay_arr + add[:, :, 1], frame.yaw_rad)
        out += [x + frame.origin_m[0], y + frame.origin_m[1]]
    return tuple(out)


@functools.cache
def _field_names(cls: type) -> frozenset[str]:
    return frozenset(f.name for f in dataclasses.fields(cls))


def _replaced(obj: T, **changes: object) -> T:
    """``dataclasses.replace(obj, **changes)`` of a frozen dataclass without ``__post_init__``
    (an AxisPlan, a ControlResult) in one step, its ``__dict__`` filled as
    :func:`controller.frozen.frozen` fills one: its fields' values (not a cached property's)."""
    held = obj.__dict__
    new = object.__new__(type(obj))
    values = new.__dict__
    values.update(held)
    for name in held.keys() - _field_names(type(obj)):       # a cached property's value
        del values[name]
    values.update(changes)
    return new
