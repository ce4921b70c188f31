"""The live-tunable parameters, in one table: each :class:`Tunable`'s name, target field, range,
step, unit and label is written once, in :data:`TUNABLES`.

Everything else reads the table: the server validates incoming ``Params`` messages against
:data:`RANGES` (``robots.wire.schemas.check_params``) and applies and reads them with
:func:`apply_values` / :func:`current_values`; the console builds its sliders from it,
checks a value with :func:`problem` before sending and judges a setting on the server's own set-up.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from controller.params import CONTROLLERS, MpcParams, PairParams
from controller.sync_fsm import SyncParams

PARTS = ("pair", "mpc", "sync", "setup")   # where a target field lives (setup: the Setup itself)
KINDS = ("float", "int", "bool", "choice")


@dataclass(frozen=True)
class Tunable:
    """One live parameter: ``name`` on the wire, ``target`` the field it sets
    (``"<part>.<field>"`` or ``"pair.<robot>.<field>"``, part one of :data:`PARTS`), allowed
    [``lo``, ``hi``] in ``unit``, the slider ``step`` and the console ``label``. ``kind``:
    ``float``, ``int``, ``bool`` (0/1) or ``choice`` (an index into :data:`CONTROLLERS`)."""
    name: str
    target: str
    lo: float
    hi: float
    step: float
    unit: str
    label: str
    kind: str = "float"

    def __post_init__(self) -> None:
        if self.kind not in KINDS or self.target.split(".")[0] not in PARTS:
            raise ValueError(f"tunable {self.name}: bad kind {self.kind!r} or target "
                             f"{self.target!r}")

    @property
    def integer(self) -> bool:
        """Only whole numbers are valid (an int, a 0/1 switch or a choice index)."""
        return self.kind != "float"

    def problem(self, value: Any) -> str:
        """'' if ``value`` is a finite number in range (and whole where it must be); else why."""
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            return f"{self.name} is not a finite number"
        if not self.lo <= value <= self.hi:
            return f"{self.name}={value:g} outside [{self.lo:g}, {self.hi:g}] {self.unit}".rstrip()
        if self.integer and value != int(value):
            return f"{self.name} must be an integer; got {value!r}"
        return ""

    def to_field(self, value: float) -> object:
        """The dataclass field's value for a wire value."""
        if self.kind == "int":
            return int(value)
        if self.kind == "bool":
            return bool(int(value))
        if self.kind == "choice":
            return CONTROLLERS[int(value)]
        return float(value)

    def from_field(self, field_value: object) -> float:
        """The wire value of a dataclass field's value."""
        if self.kind == "choice":
            return float(CONTROLLERS.index(field_value))     # type: ignore[arg-type]
        return float(field_value)                            # type: ignore[arg-type]


TUNABLES: tuple[Tunable, ...] = (
    Tunable("k1_n_per_m", "pair.robot1.stiffness_x_n_per_m", 10.0, 1000.0, 1.0, "N/m",
            "K1 arm stiffness, robot 1"),
    Tunable("k2_n_per_m", "pair.robot2.stiffness_x_n_per_m", 10.0, 1000.0, 1.0, "N/m",
            "K2 arm stiffness, robot 2"),
    Tunable("m0_kg", "pair.load_mass_kg", 0.0, 5.0, 0.05, "kg", "carried mass m0"),
    Tunable("q_e", "mpc.q_e", 1e-3, 1e3, 1e-3, "", "Qe (ZMP error weight)"),
    Tunable("q_d", "mpc.q_d", 0.0, 1.0, 1e-5, "", "Qd (relative displacement weight, eq. 19)"),
    Tunable("r", "mpc.r", 1e-9, 1e-3, 1e-9, "", "R (jerk weight)"),
    Tunable("q_x", "mpc.q_x", 0.0, 1.0, 1e-6, "", "Qx (state weight)"),
    Tunable("horizon_steps", "mpc.horizon_steps", 12, 180, 1, "ticks", "horizon N", "int"),
    Tunable("controller", "mpc.controller", 0, len(CONTROLLERS) - 1, 1, "", "controller " +
            " / ".join(f"{i}={c}" for i, c in enumerate(CONTROLLERS)), "choice"),
    Tunable("constrain_rel_disp", "mpc.constrain_rel_disp", 0, 1, 1, "", "eq. 20 bound on (0/1)",
            "bool"),
    Tunable("rel_disp_max_m", "mpc.rel_disp_max_m", 0.005, 0.2, 0.001, "m", "e⁺ (eq. 20)"),
    Tunable("rel_disp_min_m", "mpc.rel_disp_min_m", -0.2, -0.005, 0.001, "m", "e⁻ (eq. 20)"),
    Tunable("constrain_zmp", "mpc.constrain_zmp", 0, 1, 1, "", "ZMP in support polygon (0/1)",
            "bool"),
    Tunable("fsm_eps1_m", "sync.eps1_m", -0.1, -0.001, 0.001, "m", "ε1 too close"),
    Tunable("fsm_eps2_m", "sync.eps2_m", -0.2, -0.002, 0.001, "m", "ε2 arms at limit (close)"),
    Tunable("fsm_eps3_m", "sync.eps3_m", 0.001, 0.1, 0.001, "m", "ε3 too far"),
    Tunable("fsm_eps4_m", "sync.eps4_m", 0.002, 0.2, 0.001, "m", "ε4 arms at limit (far)"),
    Tunable("m0_from_estimate", "setup.mass_from_estimate", 0, 1, 1, "",
            "model m0 from eq. 29's estimate (off: the set m0)", kind="bool"),
)
BY_NAME = {t.name: t for t in TUNABLES}
RANGES: dict[str, tuple[float, float]] = {t.name: (float(t.lo), float(t.hi)) for t in TUNABLES}


def problem(name: str, value: Any) -> str:
    """'' if ``name`` is a tunable and ``value`` valid for it; else the problem."""
    t = BY_NAME.get(name)
    return f"unknown parameter {name!r}" if t is None else t.problem(value)


def _get(obj: object, path: list[str]) -> object:
    for attr in path:
        obj = getattr(obj, attr)
    return obj


def current_values(pair: PairParams, mpc: MpcParams, sync: SyncParams,
                   setup: object | None = None) -> dict[str, float]:
    """Every tunable's current value in these parameter sets (the ``setup`` ones only when a
    ``server.pair.controller.Setup`` is given)."""
    parts = {"pair": pair, "mpc": mpc, "sync": sync, "setup": setup}
    return {t.name: t.from_field(_get(parts[t.target.split(".")[0]], t.target.split(".")[1:]))
            for t in TUNABLES if parts[t.target.split(".")[0]] is not None}


def setup_values(values: Mapping[str, float]) -> dict[str, object]:
    """The ``Setup`` fields that ``values`` set (its ``setup.`` tunables), validated."""
    out: dict[str, object] = {}
    for name, value in values.items():
        t = BY_NAME.get(name)
        if t is not None and t.target.startswith("setup."):
            bad = t.problem(value)
            if bad:
                raise ValueError(bad)
            out[t.target.split(".", 1)[1]] = t.to_field(value)
    return out


def apply_values(pair: PairParams, mpc: MpcParams, sync: SyncParams,
                 values: Mapping[str, float]) -> tuple[PairParams, MpcParams, SyncParams]:
    """New (pair, mpc, sync) with ``values`` applied (``setup.`` tunables: :func:`setup_values`).

    Raises ValueError (naming the parameter) on an unknown name, an out-of-range value or a
    combination the dataclasses reject (e.g. ε2 < ε1 < 0 < ε3 < ε4); nothing is changed then.
    """
    parts: dict[str, Any] = {"pair": pair, "mpc": mpc, "sync": sync}
    changes: dict[str, dict[tuple[str, ...], object]] = {p: {} for p in PARTS}
    for name, value in values.items():
        bad = problem(name, value)
        if bad:
            raise ValueError(bad)
        t = BY_NAME[name]
        part, *path = t.target.split(".")
        if part != "setup":
            changes[part][tuple(path)] = t.to_field(value)
    for part, fields in changes.items():
        if part == "setup":
            continue
        nested: dict[str, dict[str, object]] = {}
        flat: dict[str, object] = {}
        for path, v in fields.items():
            if len(path) == 1:
                flat[path[0]] = v
            else:
                nested.setdefault(path[0], {})[".".join(path[1:])] = v
        for sub, sub_changes in nested.items():        # e.g. both of robot1's fields at once
            flat[sub] = dataclasses.replace(getattr(parts[part], sub), **sub_changes)
        if flat:
            parts[part] = dataclasses.replace(parts[part], **flat)
    return parts["pair"], parts["mpc"], parts["sync"]
