"""The §8.1 validation scenarios (Fig. 9–14), run closed loop on the ideal coupled model.

Each scenario is a :class:`ScenarioSpec` (pair, weights, gait and what goes wrong); `run` steps
the centralized controller through the walk and returns the time series and the metrics the
paper discusses. Pure: the caller injects a clock (to time the solver) and a progress callback.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from controller.footsteps import GaitParams, ReferenceTrack, WalkPlan, plan_pace_walk, sample_plan
from controller.model import AXES, coupled_zmp_model
from controller.mpc import AxisReference, CentralizedController, ControlResult
from controller.params import MpcParams, PairParams, RobotParams

SCENARIOS = ("symmetric", "planned-offset", "planned-offset-qd", "slip", "slip-offset")


@dataclass(frozen=True)
class ScenarioSpec:
    """One simulation of §8.1. Step lengths in m; the slip is added to robot 2's CoM x."""

    name: str
    pair: PairParams = field(default_factory=PairParams)
    mpc: MpcParams = field(default_factory=lambda: MpcParams(q_d=0.0))
    gait: GaitParams = field(default_factory=GaitParams)
    n_steps: int = 6
    robot2_extra_step_m: float = 0.0      # added to robot 2's steps listed below
    robot2_extra_steps: tuple[int, ...] = ()
    slip_m: float = 0.0
    slip_time_s: float = 0.0
    tail_s: float = 1.0                   # run on after the walk plan ends


def scenario(name: str) -> ScenarioSpec:
    """The paper's scenario ``name`` with its §8.1 parameters (Q_e = 1, R = 1e-6, Q_x = 0)."""
    base = ScenarioSpec(name=name)
    if name == "symmetric":
        return base
    if name in ("planned-offset", "planned-offset-qd"):
        spec = dataclasses.replace(base, robot2_extra_step_m=0.01, robot2_extra_steps=(2, 3))
        if name == "planned-offset-qd":
            spec = dataclasses.replace(spec, mpc=spec.mpc.replace(q_d=1e-3))
        return spec
    if name in ("slip", "slip-offset"):
        spec = dataclasses.replace(base, slip_m=0.02, slip_time_s=2.0)
        if name == "slip-offset":
            spec = dataclasses.replace(spec, mpc=spec.mpc.replace(zmp_ref_offset_on_error=True))
        return spec
    raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")


# --- `--set key=value` overrides ---------------------------------------------------------------
def _coerce(text: str, current: object) -> object:
    if isinstance(current, bool):
        if text.lower() in ("1", "true", "yes", "on"):
            return True
        if text.lower() in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"expected a boolean, got {text!r}")
    if isinstance(current, int):
        return int(text)
    if isinstance(current, float):
        return float(text)
    return text


def settable_keys(spec: ScenarioSpec) -> list[str]:
    keys = [f.name for f in dataclasses.fields(PairParams) if f.name not in ("robot1", "robot2")]
    keys += [f"robot{i}.{f.name}" for i in (1, 2) for f in dataclasses.fields(RobotParams)]
    keys += [f.name for f in dataclasses.fields(MpcParams)]
    keys += [f.name for f in dataclasses.fields(GaitParams)]
    keys += ["n_steps", "robot2_extra_step_m", "slip_m", "slip_time_s", "tail_s", "k_eq_n_per_m"]
    return keys


def apply_overrides(spec: ScenarioSpec, overrides: dict[str, str]) -> ScenarioSpec:
    """Apply ``key=value`` overrides; unknown keys and bad values raise ValueError."""
    pair, mpc, gait, top = spec.pair, spec.mpc, spec.gait, {}
    for key, text in overrides.items():
        if key == "k_eq_n_per_m":
            pair = pair.with_k_eq(float(text))
        elif key.startswith(("robot1.", "robot2.")):
            rname, attr = key.split(".", 1)
            robot = getattr(pair, rname)
            if attr not in {f.name for f in dataclasses.fields(RobotParams)}:
                raise ValueError(f"unknown key {key!r}")
            pair = pair.replace(**{rname: robot.replace(**{attr: _coerce(text, getattr(robot, attr))})})
        elif key in {f.name for f in dataclasses.fields(PairParams)}:
            pair = pair.replace(**{key: _coerce(text, getattr(pair, key))})
        elif key in {f.name for f in dataclasses.fields(MpcParams)}:
            mpc = mpc.replace(**{key: _coerce(text, getattr(mpc, key))})
        elif key in {f.name for f in dataclasses.fields(GaitParams)}:
            gait = dataclasses.replace(gait, **{key: _coerce(text, getattr(gait, key))})
        elif key in ("n_steps", "robot2_extra_step_m", "slip_m", "slip_time_s", "tail_s"):
            top[key] = _coerce(text, getattr(spec, key))
        else:
            raise ValueError(f"unknown key {key!r}; valid keys: {', '.join(settable_keys(spec))}")
    spec = dataclasses.replace(spec, pair=pair, mpc=mpc, gait=gait, **top)
    if not 1 <= spec.n_steps <= 200:
        raise ValueError(f"n_steps must be in [1, 200]; got {spec.n_steps}")
    return spec


# --- running --------------------------------------------------------------------------------
@dataclass(frozen=True)
class ScenarioResult:
    spec: ScenarioSpec
    t_s: np.ndarray              # (K,)
    com_m: np.ndarray            # (K, 2 robots, 2 axes)
    zmp_m: np.ndarray            # (K, 2, 2) model ZMP
    zmp_ref_m: np.ndarray        # (K, 2, 2) reference used (after any Fig. 14 offset)
    zmp_ref_planned_m: np.ndarray  # (K, 2, 2) the walk as planned, before any disturbance
    rel_disp_m: np.ndarray       # (K,) x_c2 − x_c1 − L
    solve_s: np.ndarray          # (K−1,) controller wall time per tick (nan without a clock)
    iterations: np.ndarray       # (K−1,)
    fallbacks: int
    metrics: dict[str, object]


def initial_state(pair: PairParams) -> dict[str, np.ndarray]:
    """Standing still at Δ = 0: robot 1's CoM at the origin, robot 2's at (L, L_y)."""
    return {"x": np.array([0.0, 0, 0, pair.distance_m, 0, 0]),
            "y": np.array([0.0, 0, 0, pair.distance_y_m, 0, 0])}


def walk_plan(spec: ScenarioSpec) -> tuple[WalkPlan, ReferenceTrack]:
    """The scenario's pace walk (footsteps and support phases) around the pair's standing ZMPs,
    and its ZMP reference sampled on the controller grid."""
    state = initial_state(spec.pair)
    zx = coupled_zmp_model(spec.pair, "x").zmp(state["x"])
    zy = coupled_zmp_model(spec.pair, "y").zmp(state["y"])
    lengths1 = [spec.gait.step_length_m] * spec.n_steps
    lengths2 = [spec.gait.step_length_m + (spec.robot2_extra_step_m if j in spec.robot2_extra_steps
                                           else 0.0) for j in range(spec.n_steps)]
    plan = plan_pace_walk(spec.gait, ((zx[0], zy[0]), (zx[1], zy[1])), (lengths1, lengths2))
    return plan, sample_plan(plan, spec.pair.sample_period_s, spec.gait.zmp_style,
                             extra_s=spec.tail_s)


def reference_track(spec: ScenarioSpec) -> ReferenceTrack:
    return walk_plan(spec)[1]


def disturbed_track(spec: ScenarioSpec, track: ReferenceTrack) -> ReferenceTrack:
    """Fig. 13: after a slip without the Fig. 14 offset, the re-planned foot positions enter
    the reference only beyond the preview window."""
    if spec.slip_m and not spec.mpc.zmp_ref_offset_on_error:
        k_slip = int(round(spec.slip_time_s / spec.pair.sample_period_s))
        return track.shifted(1, spec.slip_m, k_slip + spec.mpc.horizon_steps)
    return track


class ControlLog:
    """One controller tick per call on a sampled walk, with the bookkeeping every plant
    (ideal model, simulator) reports: solve time per tick (with an injected clock),
    iterations, fallbacks; a controller error raises with the time it happened."""

    def __init__(self, ctrl: CentralizedController, track: ReferenceTrack,
                 clock: Callable[[], float] | None = None):
        self.ctrl, self.track, self.clock = ctrl, track, clock
        ticks = track.n_samples - 1
        self.solve_s = np.full(ticks, np.nan)
        self.iterations = np.zeros(ticks, dtype=int)
        self.fallbacks = 0

    def step(self, k: int, state: dict[str, np.ndarray]) -> "ControlResult":
        window = self.track.window(k, self.ctrl.horizon_steps)
        refs = {ax: AxisReference(*window[ax]) for ax in AXES}
        t0 = self.clock() if self.clock else 0.0
        result = self.ctrl.step(state, refs)
        if self.clock:
            self.solve_s[k] = self.clock() - t0
        if not result.ok:
            period = self.track.period_s
            raise RuntimeError(f"controller error at t = {k * period:.3f} s: {result.error}")
        self.fallbacks += int(result.fallback)
        self.iterations[k] = result.iterations
        return result


def run(spec: ScenarioSpec, clock: Callable[[], float] | None = None,
        progress: Callable[[int, int], None] | None = None) -> ScenarioResult:
    planned = reference_track(spec)
    ctrl = CentralizedController(spec.pair, spec.mpc)
    period = spec.pair.sample_period_s
    k_total = planned.n_samples
    k_slip = int(round(spec.slip_time_s / period)) if spec.slip_m else -1
    track = disturbed_track(spec, planned)
    state = initial_state(spec.pair)
    com = np.empty((k_total, 2, 2))
    zmp = np.empty((k_total, 2, 2))
    zref = np.empty((k_total, 2, 2))
    log = ControlLog(ctrl, track, clock)
    models = ctrl.models
    offset = {ax: np.zeros(2) for ax in AXES}

    def record(k: int) -> None:
        for a, ax in enumerate(AXES):
            com[k, :, a] = state[ax][[0, 3]]
            zmp[k, :, a] = models[ax].zmp(state[ax])
            zref[k, :, a] = track.zmp_ref_m[k, :, a] + offset[ax]

    record(0)
    wall0 = clock() if clock else 0.0
    for k in range(k_total - 1):
        if k == k_slip:
            state["x"] = state["x"].copy()
            state["x"][3] += spec.slip_m
        result = log.step(k, state)
        offset = result.zmp_ref_offset_m
        state = {ax: result.axes[ax].next_state for ax in AXES}
        record(k + 1)
        if progress and (k % 30 == 0 or k == k_total - 2):
            progress(k + 1, k_total - 1)
    sim_wall_s = (clock() - wall0) if clock else float("nan")
    t = np.arange(k_total) * period
    rel = com[:, 1, 0] - com[:, 0, 0] - spec.pair.distance_m
    res = ScenarioResult(spec, t, com, zmp, zref, planned.zmp_ref_m, rel, log.solve_s,
                         log.iterations, log.fallbacks, {})
    nominal_x2 = None
    if spec.slip_m:
        nominal_x2 = run(dataclasses.replace(spec, slip_m=0.0)).com_m[:, 1, 0]
    m = metrics(res, k_slip, nominal_x2)
    m["sim_wall_s"] = sim_wall_s
    m["realtime_factor"] = m["duration_s"] / sim_wall_s if sim_wall_s > 0 else float("nan")
    return dataclasses.replace(res, metrics=m)


def metrics(res: ScenarioResult, k_slip: int = -1,
            nominal_x2: np.ndarray | None = None) -> dict[str, object]:
    """The §8.1 figures of merit. ``robot2_backward_m`` is the largest retreat of robot 2
    after the slip relative to its undisturbed walk (``nominal_x2``; Fig. 13 vs 14)."""
    rel = np.abs(res.rel_disp_m)
    err = np.abs(res.zmp_m - res.zmp_ref_m)          # (K, robot, axis)
    k0 = max(k_slip, 0) + 1
    x2 = res.com_m[k0:, 1, 0] - (0.0 if nominal_x2 is None else nominal_x2[k0:])
    backward = float(np.max(np.maximum.accumulate(x2) - x2)) if len(x2) else 0.0
    out: dict[str, object] = {
        "max_rel_disp_m": float(rel.max()),
        "final_rel_disp_m": float(rel[-1]),
        "peak_minus_final_m": float(rel.max() - rel[-1]),
        "robot2_backward_m": backward,
        "fallbacks": int(res.fallbacks),
        "duration_s": float(res.t_s[-1]),
        "ticks": int(len(res.t_s) - 1),
        "iterations_max": int(res.iterations.max()) if len(res.iterations) else 0,
    }
    for i in (0, 1):
        out[f"robot{i + 1}"] = {"zmp_err_max_m": float(err[:, i, 0].max()),
                                "zmp_err_final_m": float(err[-1, i, 0]),
                                "zmp_err_y_max_m": float(err[:, i, 1].max())}
    solve = res.solve_s[np.isfinite(res.solve_s)] * 1e3
    if len(solve):
        out["solve_ms_median"] = float(np.median(solve))
        out["solve_ms_p99"] = float(np.percentile(solve, 99))
        out["solve_ms_max"] = float(solve.max())
    return out
