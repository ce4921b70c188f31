r"""Estimation from the robots' own sensors: the carried mass (eq. 29) and the relative pose (§7).

Mass (§8.2.2). Each robot's force observer gives F_z,i, the downward force (N, positive) the
load puts on its hands; robot i carries m_i = F_z,i / g (eq. 29 per robot; m0 = Σ m_i, and
m0 = F_z/g when one robot sees the whole load). A centred load gives m_i = m0/2; an off-centre
one is recovered as the share m_1/m0 (``PairParams.load_share_robot1``). The per-robot filter
is a first-order low-pass or a running mean, with two robustness options against the
observer's faults: a tare (its no-load bias, §8.2.2 reads 6 N for 5.54 N) subtracted from
every sample, and an innovation clip that bounds the pull of outliers such as lost foot
contacts (§8.2.1).

Relative pose (§7, eq. 21–24). ``T_a_b`` is the pose of frame b in frame a (4×4). With that
convention eq. 21 reads T_ri_ob = midpoint(T_ri_hr T_hr_ob, T_ri_hl T_hl_ob) and eq. 22
T_r1_r2 = T_r1_ob (T_r2_ob)⁻¹, the pose of robot 2's torso in robot 1's torso frame; the
paper's printed sub/superscripts are swapped between eq. 21 and 22, the products are not.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from controller.frozen import frozen_from
from controller.params import GRAVITY_M_S2, check_range, check_ranges
from controller.se3 import check_transform, inverse, make_transform, midpoint, rot_z

# ---------------------------------------------------------------- mass, eq. 29

FILTER_MODES = ("lowpass", "mean")


def mass_from_vertical_force(force_z_n: float, gravity_m_s2: float = GRAVITY_M_S2
                             ) -> float:
    """Eq. 29: m = F_z / g (kg) from the downward hand force F_z (N)."""
    check_range("mass_from_vertical_force", "force_z_n", force_z_n, -1e4, 1e4)
    check_range("mass_from_vertical_force", "gravity_m_s2", gravity_m_s2, 0.0, 100.0,
                lo_open=True)
    return float(force_z_n) / gravity_m_s2


@dataclass(frozen=True)
class MassFilterParams:
    """Filter of one robot's F_z before eq. 29.

    ``mode``: "lowpass" (first order, ``time_constant_s``) or "mean" (running mean of all
    samples); ``bias_n``: observer tare subtracted from every sample (see :func:`tare`);
    ``outlier_clip_n``: bound on |sample − estimate| per update (0 = off).
    """

    mode: str = "lowpass"
    time_constant_s: float = 1.0
    bias_n: float = 0.0
    outlier_clip_n: float = 0.0
    gravity_m_s2: float = GRAVITY_M_S2

    def __post_init__(self) -> None:
        if self.mode not in FILTER_MODES:
            raise ValueError(f"MassFilterParams.mode must be one of {FILTER_MODES}; "
                             f"got {self.mode!r}")
        check_ranges(self, {
            "time_constant_s": (0.0, 1e3, True),
            "bias_n": (-1e3, 1e3, False),
            "outlier_clip_n": (0.0, 1e4, False),
            "gravity_m_s2": (0.0, 100.0, True),
        })

    def replace(self, **changes: object) -> "MassFilterParams":
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class MassFilterState:
    """Filtered force F̂_z (N) and the number of samples seen."""

    force_z_n: float = 0.0
    samples: int = 0

    def mass_kg(self, params: MassFilterParams) -> float:
        """Eq. 29 on the filtered force, floored at 0 kg (a negative mass is only noise)."""
        return max(0.0, self.force_z_n / params.gravity_m_s2)


def mass_filter_step(state: MassFilterState, force_z_n: float, params: MassFilterParams,
                     dt_s: float) -> tuple[MassFilterState, float]:
    """Fold one F_z sample (N) into the filter; returns (new state, mass estimate in kg)."""
    check_range("mass_filter_step", "force_z_n", force_z_n, -1e4, 1e4)
    check_range("mass_filter_step", "dt_s", dt_s, 0.0, 1.0, lo_open=True)
    sample = float(force_z_n) - params.bias_n
    if state.samples == 0:
        new = frozen_from(MassFilterState, {"force_z_n": sample, "samples": 1})
    else:
        innovation = sample - state.force_z_n
        if params.outlier_clip_n > 0.0:
            innovation = min(max(innovation, -params.outlier_clip_n), params.outlier_clip_n)
        if params.mode == "mean":
            gain = 1.0 / (state.samples + 1)
        else:
            gain = 1.0 - math.exp(-dt_s / params.time_constant_s)
        new = frozen_from(MassFilterState, {"force_z_n": state.force_z_n + gain * innovation,
                                            "samples": state.samples + 1})
    return new, new.mass_kg(params)


def tare(unloaded_force_z_n: np.ndarray) -> float:
    """Observer bias (N): the median F_z over samples taken before the load is placed."""
    f = np.asarray(unloaded_force_z_n, dtype=float).reshape(-1)
    if f.size == 0 or not np.all(np.isfinite(f)):
        raise ValueError("tare needs at least one sample, all finite")
    return float(np.median(f))


@dataclass(frozen=True)
class LoadEstimate:
    """Per-robot masses m_i (kg), total m0 (kg) and robot 1's share m_1/m0 (0.5 if m0 = 0)."""

    mass_robot1_kg: float
    mass_robot2_kg: float
    total_kg: float
    share_robot1: float


def split_load(mass_robot1_kg: float, mass_robot2_kg: float) -> LoadEstimate:
    """Combine the two robots' eq. 29 estimates: m0 = m_1 + m_2, share = m_1/m0 (§5).

    Negative inputs (noise around an empty table) count as 0 kg.
    """
    check_range("split_load", "mass_robot1_kg", mass_robot1_kg, -1e3, 1e3)
    check_range("split_load", "mass_robot2_kg", mass_robot2_kg, -1e3, 1e3)
    m1, m2 = max(0.0, float(mass_robot1_kg)), max(0.0, float(mass_robot2_kg))
    total = m1 + m2
    return frozen_from(LoadEstimate, {"mass_robot1_kg": m1, "mass_robot2_kg": m2,
                                      "total_kg": total,
                                      "share_robot1": m1 / total if total > 0.0 else 0.5})


# ---------------------------------------------------------------- relative pose, eq. 21–24


def object_in_torso(t_torso_hl: np.ndarray, t_torso_hr: np.ndarray,
                    t_hl_ob: np.ndarray, t_hr_ob: np.ndarray) -> np.ndarray:
    """Eq. 21: T_ri_ob = midpoint(T_ri_hr T_hr_ob, T_ri_hl T_hl_ob), the object in torso i."""
    via_right = check_transform(t_torso_hr, "T_torso_hr") @ check_transform(t_hr_ob, "T_hr_ob")
    via_left = check_transform(t_torso_hl, "T_torso_hl") @ check_transform(t_hl_ob, "T_hl_ob")
    return midpoint(via_right, via_left)


def relative_pose(t_r1_ob: np.ndarray, t_r2_ob: np.ndarray) -> np.ndarray:
    """Eq. 22 as printed: T_r1_ob (T_r2_ob)⁻¹ = T_r1_r2, robot 2's torso pose in robot 1's frame."""
    return check_transform(t_r1_ob, "T_r1_ob") @ inverse(t_r2_ob)


def hands_midpoint(t_torso_hl: np.ndarray, t_torso_hr: np.ndarray) -> np.ndarray:
    """Eq. 23: T_ri_h = midpoint(T_ri_hr, T_ri_hl), the mean hand pose in torso i."""
    return midpoint(t_torso_hr, t_torso_hl)


def hand_errors(t_ref: np.ndarray, t_meas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 24: R_e = R^{h,ref} (R^h)ᵀ and P_e = P^{h,ref} − P^h (m), both in the torso frame."""
    t_ref = check_transform(t_ref, "T_ref")
    t_meas = check_transform(t_meas, "T_meas")
    return t_ref[:3, :3] @ t_meas[:3, :3].T, t_ref[:3, 3] - t_meas[:3, 3]


def grasp_transforms(object_length_m: float, object_width_m: float, robot: int = 1,
                     hand_separation_m: float | None = None, handle_inset_m: float = 0.0,
                     grip_height_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(T_hl_ob, T_hr_ob): the object's centre frame seen from each hand of one robot.

    The table (x along its length, y across, z up, origin at its centre) is held at its two
    short edges: robot 1 at x = −length/2 facing +x, robot 2 at +length/2 facing −x. Each hand
    grips the edge ``handle_inset_m`` inside it, at y = ±``hand_separation_m``/2 (default: the
    corners, ± width/2) and ``grip_height_m`` below the table's frame; a hand frame is level
    with the robot's torso axes (x towards the table, z up), as in the Fig. 15 pose.
    """
    owner = "grasp_transforms"
    check_range(owner, "object_length_m", object_length_m, 0.0, 10.0, lo_open=True)
    check_range(owner, "object_width_m", object_width_m, 0.0, 10.0, lo_open=True)
    sep = object_width_m if hand_separation_m is None else hand_separation_m
    check_range(owner, "hand_separation_m", sep, 0.0, 10.0)
    check_range(owner, "handle_inset_m", handle_inset_m, 0.0, 0.5 * object_length_m)
    check_range(owner, "grip_height_m", grip_height_m, -1.0, 1.0)
    if robot not in (1, 2):
        raise ValueError(f"{owner}.robot must be 1 or 2; got {robot!r}")
    yaw = 0.0 if robot == 1 else math.pi
    r = rot_z(yaw)
    edge = r @ np.array([-0.5 * object_length_m + handle_inset_m, 0.0, -grip_height_m])
    left = r @ np.array([0.0, 0.5 * sep, 0.0])  # the robot's left, in the object frame
    t_ob_hl = make_transform(r, edge + left)
    t_ob_hr = make_transform(r, edge - left)
    return inverse(t_ob_hl), inverse(t_ob_hr)
