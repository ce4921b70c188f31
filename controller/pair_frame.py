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

from controller.frame_kernels import rest_headings, rest_offsets
from controller.frozen import frozen
from controller.heading_kernels import turned_soles
from controller.mpc import AxisReference, ControlResult
from controller.planner import LocalPlan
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



def _circular_mean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.arctan2(np.sin(a) + np.sin(b), np.cos(a) + np.cos(b))


def planned_yaw(plan: LocalPlan, times_s: np.ndarray) -> np.ndarray:
    """The pair's heading (rad, unwrapped) the plan makes at ``times_s``: where its robots'
    torsos point, each the mean of its soles' yaws (a swinging sole turning from lift to landing
    along ``swing_fraction``, as the robots' soles do), robot 2's less π; the pair's, their
    circular mean. That is where a NAO's torso
    points and so where the object is carried, half a step behind the planner's object pose."""
    times = np.asarray(times_s, dtype=float)
    yaws = plan.start.sole_yaws_rad
    last = times.max() if len(times) else -math.inf
    steps = [step for step in plan.steps if step.lift_s <= last]   # the others move no sample
    yaws = _turned_soles(steps, times, yaws) if steps else \
        np.broadcast_to(yaws[..., None], (2, 2, len(times))).copy()
    torso = _circular_mean(yaws[:, 0], yaws[:, 1])                  # (2 robots, T)
    return unwrap(_circular_mean(torso[0], torso[1] - np.pi))


def _turned_soles(steps: list, times: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(2 robots, 2 sides, T) the soles' yaws at ``times``: ``start``'s until a step lifts, then
    the last lifted step's (in the plan's order), y0 + swing_fraction · turn (its
    ``sole_turn_rad``; ``heading_kernels.turned_soles``)."""
    lifts = np.array([step.lift_s for step in steps])
    spans = np.array([max(step.land_s - step.lift_s, 1e-9) for step in steps])
    y0 = np.concatenate([step.sole_turn_rad[0] for step in steps], axis=-1)    # (2, 2, steps)
    turn = np.concatenate([step.sole_turn_rad[1] for step in steps], axis=-1)
    return turned_soles(times, lifts, spans, y0, turn, start)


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
    return frozen(PairFrame, yaw_rad=float(yaws[0]), origin_m=np.asarray(origin_m, dtype=float).copy(),
                  rest_m=pos, rest_vel_m_s=vel[0], rest_acc_m_s2=acc[0], next_rest_m=pos[nxt],
                  next_rest_vel_m_s=vel[nxt], next_rest_acc_m_s2=acc[nxt], zmp_shift_m=shift)


def _rotated(x: list[float], y: list[float], yaw: float) -> tuple[list[float], list[float]]:
    """:func:`_rotate_xy` in floats: the x and y components (float lists, e.g. eq. 12's two
    axis states) rotated by ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    return [c * a - s * b for a, b in zip(x, y)], [s * a + c * b for a, b in zip(x, y)]


def _rotated_vectors(x: np.ndarray, y: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_rotate_xy` of two short 1-D float vectors, in floats."""
    rx, ry = _rotated(np.asarray(x, dtype=float).tolist(), np.asarray(y, dtype=float).tolist(), yaw)
    return np.array(rx), np.array(ry)


def state_to_frame(state: dict[str, np.ndarray], frame: PairFrame) -> dict[str, np.ndarray]:
    """A world state (eq. 12 per axis) in ``frame``: about its origin, rotated by −θ₀, robot 2
    at rest."""
    x, y = state["x"].tolist(), state["y"].tolist()
    ox, oy = frame.origin_m.tolist()
    for i in (0, 3):
        x[i] += -ox
        y[i] += -oy
    x, y = _rotated(x, y, -frame.yaw_rad)
    for i, rest in ((4, frame.rest_vel_m_s), (5, frame.rest_acc_m_s2)):
        rx, ry = rest.tolist()
        x[i] -= rx
        y[i] -= ry
    return {"x": np.array(x), "y": np.array(y)}


def next_state_to_world(state: dict[str, np.ndarray], frame: PairFrame) -> dict[str, np.ndarray]:
    """The tick's integrated state (at k = 1, in ``frame``) back in the world."""
    x, y = state["x"].tolist(), state["y"].tolist()
    for i, rest in ((3, frame.next_rest_m), (4, frame.next_rest_vel_m_s),
                    (5, frame.next_rest_acc_m_s2)):
        rx, ry = rest.tolist()
        x[i] += rx
        y[i] += ry
    x, y = _rotated(x, y, frame.yaw_rad)
    ox, oy = frame.origin_m.tolist()
    for i in (0, 3):
        x[i] += ox
        y[i] += oy
    return {"x": np.array(x), "y": np.array(y)}


def _rotate_xy(x: np.ndarray, y: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(yaw), math.sin(yaw)
    return c * x - s * y, s * x + c * y


def references_to_frame(refs: dict[str, AxisReference], frame: PairFrame) -> dict[str, AxisReference]:
    """The horizon's ZMP references in ``frame``: rotated by −θ₀, robot 2's less its rest
    offset at each sample. Support-polygon bounds become the bounding box of each rotated box
    (exact at θ₀ = 0 and for feet aligned with the pair, looser in between)."""
    ox, oy = frame.origin_m
    c, s = math.cos(-frame.yaw_rad), math.sin(-frame.yaw_rad)          # as _rotate_xy's
    x, y = refs["x"].zmp_ref_m - ox, refs["y"].zmp_ref_m - oy
    rx, ry = c * x - s * y, s * x + c * y
    n = rx.shape[0]
    shift = _zmp_shift(frame)[1:n + 1]                       # (n, robot, axis)
    rx, ry = rx - shift[:, :, 0], ry - shift[:, :, 1]
    lo_x, lo_y, hi_x, hi_y = (refs["x"].zmp_min_m, refs["y"].zmp_min_m,
                              refs["x"].zmp_max_m, refs["y"].zmp_max_m)
    if lo_x is None or lo_y is None or hi_x is None or hi_y is None:
        return {"x": AxisReference(rx), "y": AxisReference(ry)}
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

    @functools.cache
    def world() -> tuple[np.ndarray, ...]:
        n = px.predicted_com_m.shape[0]
        rest = np.zeros((n, 2, 2))
        rest[:, 1, :] = frame.rest_m[1:n + 1]
        out = []
        for (ax_arr, ay_arr), add in (((px.predicted_com_m, py.predicted_com_m), rest),
                                      ((px.predicted_zmp_m, py.predicted_zmp_m),
                                       _zmp_shift(frame)[1:n + 1])):
            x, y = _rotate_xy(ax_arr + add[:, :, 0], ay_arr + add[:, :, 1], frame.yaw_rad)
            out += [x + frame.origin_m[0], y + frame.origin_m[1]]
        return tuple(out)           # com x, com y, zmp x, zmp y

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


@functools.cache
def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


def _replaced(obj: T, **changes: object) -> T:
    """``dataclasses.replace(obj, **changes)`` of a frozen dataclass without ``__post_init__``
    (an AxisPlan, a ControlResult) in one step: its fields' values (not a cached property's)."""
    return frozen(type(obj), **{**{f: getattr(obj, f) for f in _field_names(type(obj))}, **changes})
