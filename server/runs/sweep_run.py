"""One run of a sweep: a recovery scenario (``server.runs.pair_run``) with a point's overrides
(:class:`RunOverrides`: tunables, K_eq, the scenario's disturbances, the world, the sensors),
its acceptance figures and whether it succeeded (:func:`judge`).

:func:`run_job` is what a worker process (local or a Dask worker) executes: JSON in, JSON out.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

from robots.physics.truth import Truth
from robots.sim_sensors import StateNoise
from server.pair import tuning
from server.pair.setup import Setup
from server.runs.pair_loop import scenario_setup
from server.runs.pair_run import PAIR_SCENARIOS, PairScenario, pair_scenario, run_pair_scenario
from server.runs.sweep_plant import Disturbances, build_plant, check_world
from server.runs.sweep_space import PARAMETERS, SETTLE_TARGET_S, parameter

SCENARIOS = PAIR_SCENARIOS + ("symmetric",)
CRITERIA = ("error", "fell", "arm_limit", "settle")
_SCENARIO_FIELDS = ("slip_m", "slip_robot", "slip_time_s", "speed_m_s", "turn_rad_s", "n_steps",
                    "stand_s", "tail_s")


@dataclass(frozen=True)
class RunOverrides:
    """A point of a sweep, sorted by what it sets: ``tunables`` (wire name → value, as the
    console sends them), ``k_eq_n_per_m`` (None: the setup's), ``scenario`` (PairScenario field →
    value, the step errors included), ``world``, ``noise`` and the run's ``seed``."""

    tunables: tuple[tuple[str, float], ...] = ()
    k_eq_n_per_m: float | None = None
    scenario: tuple[tuple[str, object], ...] = ()
    world: Disturbances = field(default_factory=Disturbances)
    noise: StateNoise = field(default_factory=StateNoise)
    seed: int = 0

    @classmethod
    def from_point(cls, point: dict[str, float], seed: int = 0) -> "RunOverrides":
        """Sort ``point`` (sweep parameter → value) into overrides; ValueError on an unknown
        name or a value out of its range."""
        tun, scen, world, noise, k_eq = [], {}, {}, {}, None
        err = [0.0, 0.0]
        for name, value in point.items():
            p = parameter(name)
            value = p.check(value)
            if p.group == "tunable":
                tun.append((name, float(value)))
            elif p.group == "k_eq":
                k_eq = float(value)
            elif name in ("step_error_r1_m", "step_error_r2_m"):
                err[int(name[len("step_error_r")]) - 1] = float(value)
            elif p.group == "scenario":
                scen[name] = int(value) if p.integer else float(value)
            elif p.group in ("load", "physics"):
                world[name] = float(value)
            else:
                noise[name] = float(value)
        if any(err):
            scen["step_error_m"] = tuple(err)
        return cls(tuple(tun), k_eq, tuple(scen.items()), Disturbances(**world), StateNoise(**noise),
                   seed)

    def setup(self, plant: str) -> Setup:
        """The controller's set-up: the scenarios' (``scenario_setup``) with K_eq and the
        tunables applied (ValueError as the server's on a bad combination)."""
        base = scenario_setup(plant)
        pair = base.pair if self.k_eq_n_per_m is None else base.pair.with_k_eq(self.k_eq_n_per_m)
        values = dict(self.tunables)
        pair, mpc, sync = tuning.apply_values(pair, base.mpc, base.sync, values)
        return dataclasses.replace(base, pair=pair, mpc=mpc, sync=sync,
                                   **tuning.setup_values(values))

    def spec(self, scenario: str) -> PairScenario:
        """Scenario ``scenario`` with the overrides' fields."""
        spec = PairScenario("symmetric") if scenario == "symmetric" else pair_scenario(scenario)
        spec = dataclasses.replace(spec, **dict(self.scenario))
        if spec.slip_m and spec.slip_robot not in (1, 2):
            raise ValueError(f"{scenario}: slip_robot must be 1 or 2 for a slip")
        return spec


def judge(metrics: dict, settle_target_s: float) -> list[str]:
    """Which of :data:`CRITERIA` a run failed: it ended on an ``error``, a robot ``fell``,
    ``arm_limit`` (an arm at the end of its range for a tick, ``arm_limit_ticks`` > 0) or
    ``settle`` (``settle_s`` None or past ``settle_target_s``)."""
    failed = []
    if metrics.get("error"):
        failed.append("error")
    if metrics.get("fell"):
        failed.append("fell")
    if (metrics.get("arm_limit_ticks") or 0) > 0:
        failed.append("arm_limit")
    settle = metrics.get("settle_s")
    if settle is None or settle > settle_target_s:
        failed.append("settle")
    return failed


def prepare(scenario: str, plant: str, point: dict[str, float], seed: int = 0
            ) -> tuple[RunOverrides, Setup, PairScenario]:
    """The overrides, set-up and scenario of ``point``, all validated (ValueError), nothing run."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
    ov = RunOverrides.from_point(point, seed)
    spec = ov.spec(scenario)
    check_world(plant, ov.world, spec.step_error_m)
    return ov, ov.setup(plant), spec


def run_job(job: dict) -> dict:
    """One run: ``job`` = {``key``, ``index``, ``repeat``, ``seed``, ``scenario``, ``plant``,
    ``point``, ``settle_target_s``}; returns it with ``metrics``, ``failed_by``, ``success`` and
    ``wall_s`` (s). A controller error or a stopped robot side is a failed run, not an
    exception. ``metrics["fell"]``: a robot fell — the physics' fall, the kinematic monitors'
    ``would_have_fallen`` or a robot side's fall detector (``RobotState.fallen``)."""
    wall0 = time.perf_counter()
    ov, setup, spec = prepare(job["scenario"], job["plant"], job["point"], job["seed"])
    plant = build_plant(job["plant"], setup, ov.world, spec.step_error_m, ov.noise, ov.seed)

    def fallen(p, truth: Truth) -> bool:
        return truth.fell
    try:
        res = run_pair_scenario(spec, plant, setup, observe=fallen, raise_on_error=False)
        metrics = res.metrics
    except RuntimeError as exc:            # failed before its first tick
        metrics = {"error": str(exc), "ended_by": "controller"}
    metrics["fell"] = bool(metrics.get("fell") or metrics.get("would_have_fallen")
                           or any(st.fallen for st in plant.plant.states()))
    if metrics["fell"] and metrics.get("ended_by") == "robot":
        metrics["error"] = None            # the robot side stopped for its fall: not an error
    metrics = {k: _jsonable(v) for k, v in metrics.items()}
    failed = judge(metrics, job["settle_target_s"])
    return {**job, "metrics": metrics, "failed_by": failed, "success": not failed,
            "wall_s": time.perf_counter() - wall0}


def _jsonable(v: object) -> object:
    """Plain JSON: numpy scalars as Python numbers, non-finite floats as None."""
    if hasattr(v, "item") and not isinstance(v, (list, dict)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


__all__ = ["CRITERIA", "PARAMETERS", "RunOverrides", "SCENARIOS", "SETTLE_TARGET_S", "judge",
           "prepare", "run_job"]
