"""The pair's relative pose as the frame observer sees it (§7, eq. 21–24): robot 2 relative to
robot 1 along the pair's axis (the spring elongation Δ) and across it (the lateral offset ℓ),
measured from the robot sides' states or predicted from the MPC's state."""

from __future__ import annotations

import math
from typing import Callable

from robots.sim_estimation import RelativePoseEstimator
from robots.wire import schemas

Vec2 = tuple[float, float]
States = tuple[schemas.RobotState | None, ...]


def in_pair_frame(dx_m: float, dy_m: float, axis_xy: Vec2) -> Vec2:
    """A world vector (m) along and across the pair's axis ``axis_xy`` (unit, robot 1 → 2)."""
    ux, uy = axis_xy
    return dx_m * ux + dy_m * uy, -dx_m * uy + dy_m * ux


def pair_heading_rad(states: States) -> float | None:
    """Where the pair faces (rad): the mean of both torsos' headings (robot 2's less π, from
    ``torso_rpy_rad``); None if either is not reported."""
    st1, st2 = states
    if st1 is None or st2 is None or st1.torso_rpy_rad is None or st2.torso_rpy_rad is None:
        return None
    yaw1 = st1.torso_rpy_rad[2]
    return yaw1 + 0.5 * math.remainder(st2.torso_rpy_rad[2] - math.pi - yaw1, math.tau)


def torso_yaw_error(states: States) -> float:
    """Robot 1's torso yaw less the pair's heading (:func:`pair_heading_rad`), rad; 0 if not
    reported."""
    heading = pair_heading_rad(states)
    return 0.0 if heading is None else states[0].torso_rpy_rad[2] - heading


def measured_rel_pose(states: States, rel_source: str, estimator: Callable[[], RelativePoseEstimator],
                      axis_xy: Vec2, distance_m: float) -> Vec2 | None:
    """Measured (Δ, ℓ) (m): Δ = x_c2 − x_c1 − L along the pair's axis, ℓ robot 2's offset
    across it (+ left); None without both states or with a non-finite result.

    Args:
        states: both robot sides' latest states.
        rel_source: ``"arms"``: robot 2's CoM in robot 1's torso frame from both robots' arm
            encoders and the object's geometry (eq. 21–22), turned by robot 1's torso yaw
            less the pair's heading (:func:`torso_yaw_error`); ``"com"``: from the robots'
            reported world CoMs (the ideal model plant), along the planned axis.
        estimator: the eq. 21–22 estimator (made on first use).
        axis_xy: the planned axis in the world (unit vector).
        distance_m: the reference distance L (m).
    """
    st1, st2 = states
    if st1 is None or st2 is None:
        return None
    if rel_source == "com":
        if any(st.com_pos_m is None for st in states):
            return None
        (x1, y1), (x2, y2) = states[0].com_pos_m[:2], states[1].com_pos_m[:2]
        along, across = in_pair_frame(x2 - x1, y2 - y1, axis_xy)
        return along - distance_m, across
    est = estimator().estimate(st1.joint_pos_rad, st2.joint_pos_rad)
    x, y, _ = est.com_offset_m.tolist()
    err = torso_yaw_error(states)
    c, s = math.cos(err), math.sin(err)
    along, across = c * x - s * y - distance_m, s * x + c * y
    return (along, across) if math.isfinite(along) and math.isfinite(across) else None
