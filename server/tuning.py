"""The live-tunable parameters: names, units, ranges, and how a set of values maps onto the
controller's parameter dataclasses. The server validates incoming ``Params`` messages against
:data:`TUNABLES` and the console builds its sliders from it, so both always agree.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Mapping

from controller.params import CONTROLLERS, MpcParams, PairParams


@dataclass(frozen=True)
class Tunable:
    name: str
    lo: float
    hi: float
    step: float
    unit: str
    label: str
    integer: bool = False


TUNABLES: tuple[Tunable, ...] = (
    Tunable("k1_n_per_m", 10.0, 1000.0, 1.0, "N/m", "K1 arm stiffness, robot 1"),
    Tunable("k2_n_per_m", 10.0, 1000.0, 1.0, "N/m", "K2 arm stiffness, robot 2"),
    Tunable("m0_kg", 0.0, 5.0, 0.05, "kg", "carried mass m0"),
    Tunable("q_e", 1e-3, 1e3, 1e-3, "", "Qe (ZMP error weight)"),
    Tunable("q_d", 0.0, 1.0, 1e-5, "", "Qd (relative displacement weight, eq. 19)"),
    Tunable("r", 1e-9, 1e-3, 1e-9, "", "R (jerk weight)"),
    Tunable("q_x", 0.0, 1.0, 1e-6, "", "Qx (state weight)"),
    Tunable("horizon_steps", 12, 180, 1, "ticks", "horizon N", integer=True),
    Tunable("controller", 0, len(CONTROLLERS) - 1, 1, "", "controller " +
            " / ".join(f"{i}={c}" for i, c in enumerate(CONTROLLERS)), integer=True),
    Tunable("constrain_rel_disp", 0, 1, 1, "", "eq. 20 bound on (0/1)", integer=True),
    Tunable("rel_disp_max_m", 0.005, 0.2, 0.001, "m", "e⁺ (eq. 20)"),
    Tunable("rel_disp_min_m", -0.2, -0.005, 0.001, "m", "e⁻ (eq. 20)"),
    Tunable("constrain_zmp", 0, 1, 1, "", "ZMP in support polygon (0/1)", integer=True),
    Tunable("fsm_eps1_m", -0.1, -0.001, 0.001, "m", "ε1 too close"),
    Tunable("fsm_eps2_m", -0.2, -0.002, 0.001, "m", "ε2 arms at limit (close)"),
    Tunable("fsm_eps3_m", 0.001, 0.1, 0.001, "m", "ε3 too far"),
    Tunable("fsm_eps4_m", 0.002, 0.2, 0.001, "m", "ε4 arms at limit (far)"),
)
BY_NAME = {t.name: t for t in TUNABLES}
RANGES: dict[str, tuple[float, float]] = {t.name: (float(t.lo), float(t.hi)) for t in TUNABLES}


def current_values(pair: PairParams, mpc: MpcParams, extra: Mapping[str, float]) -> dict[str, float]:
    """The tunables' current values (``extra`` holds the planner/FSM ones)."""
    out = {
        "k1_n_per_m": pair.robot1.stiffness_x_n_per_m, "k2_n_per_m": pair.robot2.stiffness_x_n_per_m,
        "m0_kg": pair.load_mass_kg, "q_e": mpc.q_e, "q_d": mpc.q_d, "r": mpc.r, "q_x": mpc.q_x,
        "horizon_steps": float(mpc.horizon_steps),
        "controller": float(CONTROLLERS.index(mpc.controller)),
        "constrain_rel_disp": float(mpc.constrain_rel_disp),
        "rel_disp_max_m": mpc.rel_disp_max_m, "rel_disp_min_m": mpc.rel_disp_min_m,
        "constrain_zmp": float(mpc.constrain_zmp),
    }
    out.update({k: float(v) for k, v in extra.items() if k in BY_NAME})
    return out


def apply_values(pair: PairParams, mpc: MpcParams,
                 values: Mapping[str, float]) -> tuple[PairParams, MpcParams, dict[str, float]]:
    """New (pair, mpc) with ``values`` applied, plus the planner/FSM values it does not own.

    Raises ValueError (naming the parameter) on an unknown name, an out-of-range value or a
    combination the dataclasses reject; nothing is changed then.
    """
    rest: dict[str, float] = {}
    robot_changes: dict[str, dict[str, float]] = {"robot1": {}, "robot2": {}}
    pair_changes: dict[str, object] = {}
    mpc_changes: dict[str, object] = {}
    for name, value in values.items():
        t = BY_NAME.get(name)
        if t is None:
            raise ValueError(f"unknown parameter {name!r}")
        if not (t.lo <= value <= t.hi):
            raise ValueError(f"{name}={value!r} outside [{t.lo:g}, {t.hi:g}] {t.unit}".rstrip())
        if t.integer and value != int(value):
            raise ValueError(f"{name} must be an integer; got {value!r}")
        if name == "k1_n_per_m":
            robot_changes["robot1"]["stiffness_x_n_per_m"] = value
        elif name == "k2_n_per_m":
            robot_changes["robot2"]["stiffness_x_n_per_m"] = value
        elif name == "m0_kg":
            pair_changes["load_mass_kg"] = value
        elif name == "horizon_steps":
            mpc_changes[name] = int(value)
        elif name == "controller":
            mpc_changes[name] = CONTROLLERS[int(value)]
        elif name in ("constrain_rel_disp", "constrain_zmp"):
            mpc_changes[name] = bool(int(value))
        elif name in ("q_e", "q_d", "r", "q_x", "rel_disp_max_m", "rel_disp_min_m"):
            mpc_changes[name] = float(value)
        else:
            rest[name] = float(value)
    for rname, changes in robot_changes.items():
        if changes:
            pair_changes[rname] = dataclasses.replace(getattr(pair, rname), **changes)
    return pair.replace(**pair_changes), mpc.replace(**mpc_changes), rest
