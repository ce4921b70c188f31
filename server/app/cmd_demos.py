"""``tandem demos``: regenerate ``assets/demos/<scenario>.mcap`` for every §8.1 scenario.

Each demo is a recording of what the live server would publish at 60 Hz while driving the
ideal coupled model through the scenario (:func:`controller.scenarios.run`): a Diag per tick
(CoM, ZMP and ZMP reference per robot, Δ, K_eq Δ), a RobotState per robot (standing joint pose,
CoM and its velocity) and, for the slips, the SimControl that caused it. Written offline with
the :class:`~server.record.recorder.Recorder` (no Zenoh); fixed stamps, so regenerating gives the same
bytes on the same machine.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from controller import scenarios
from robots.wire import schemas
from server import ASSETS_DIR

DEMO_DIR = ASSETS_DIR / "demos"
DEMO_PAIR = "demo"
DEMO_EPOCH_S = 1_700_000_000.0          # stamps of the first tick (fixed: reproducible files)
MAX_DEMO_BYTES = 5_000_000


def _xy(a: np.ndarray) -> tuple[float, float]:
    return float(a[0]), float(a[1])


def demo_messages(name: str, plant: str = "sim") -> Iterator[tuple[str, str, Any, float]]:
    """``(topic, kind, message, receive time s)`` of scenario ``name`` in publication order.

    ``plant``: what the controller drove: ``"sim"`` (the kinematic simulator: real joint
    angles, torso poses, measured ZMPs, its monitors) or ``"model"`` (the ideal coupled model,
    a standing joint pose). Positions are in the simulator's world frame for both.
    """
    from robots.backends.mock import STAND_POSE_RAD
    from robots.wire import topics as T
    if plant not in ("sim", "model"):
        raise ValueError(f"unknown plant {plant!r} (sim or model)")
    spec = scenarios.scenario(name)
    snaps: dict[int, Any] = {}
    if plant == "sim":
        from robots.sim import SimParams
        from server.runs.paper_run import run_paper_scenario
        res = run_paper_scenario(spec, "sim", on_tick=lambda k, snap: snaps.__setitem__(k, snap))
        off = np.array([SimParams(pair=spec.pair).rest_distance_m - spec.pair.distance_m, 0.0])
    else:
        res = scenarios.run(spec)
        off = np.zeros(2)
    period = spec.pair.sample_period_s
    k_eq = spec.pair.k_eq_n_per_m()
    vel = np.gradient(res.com_m, period, axis=0)
    moving = np.abs(vel).max(axis=(1, 2)) > 1e-4
    pose = [float(q) for q in STAND_POSE_RAD]
    stiffness = [0.8] * schemas.N_JOINTS
    k_slip = int(round(spec.slip_time_s / period)) if spec.slip_m else -1
    diag_key, state_keys = T.diag_key(DEMO_PAIR), [T.state_key(DEMO_PAIR, i) for i in (1, 2)]
    shift = [np.zeros(2), off]
    for k, t in enumerate(res.t_s):
        stamp = DEMO_EPOCH_S + float(t)
        if k == k_slip:
            yield T.simctl_key(DEMO_PAIR), "simctl", schemas.SimControl(
                seq=0, stamp_s=stamp, operator="demo", action="slip", robot=2,
                value=spec.slip_m), stamp
        snap = snaps.get(k)
        for i in (0, 1):
            extra: dict[str, Any] = {}
            q = pose
            if snap is not None:
                r = snap.robots[i]
                q = [float(x) for x in np.clip(r.joint_angles_meas_rad, -6.28, 6.28)]
                torso = r.torso_in_world
                extra = {"torso_xyz_m": tuple(float(x) for x in torso[:3, 3]),
                         "torso_rpy_rad": (0.0, 0.0, float(np.arctan2(torso[1, 0], torso[0, 0])))}
            yield state_keys[i], "state", schemas.RobotState(
                robot=i + 1, seq=k, stamp_s=stamp, joint_pos_rad=q, joint_stiffness=stiffness,
                safety="WALKING" if moving[k] else "STANDING", backend=plant,
                com_pos_m=_xy(res.com_m[k, i] + shift[i]), com_vel_m_s=_xy(vel[k, i]),
                walking=bool(moving[k]), **extra), stamp + 0.0005
        force = k_eq * float(res.rel_disp_m[k])
        robots = [schemas.RobotDiag(
            robot=i + 1, com_ref_m=_xy(res.com_m[k, i] + shift[i]),
            zmp_ref_m=_xy(res.zmp_ref_m[k, i] + shift[i]),
            zmp_model_m=_xy(res.zmp_m[k, i] + shift[i]),
            zmp_measured_m=_xy(snap.robots[i].zmp_meas_m) if snap is not None else None,
            com_measured_m=_xy(res.com_m[k, i] + shift[i]),
            support_polygon_m=np.asarray(snap.robots[i].support_polygon_m)[:16].tolist()
            if snap is not None else [],
            interaction_force_n=force if i == 0 else -force) for i in (0, 1)]
        yield diag_key, "diag", schemas.Diag(
            seq=k, stamp_s=stamp + 0.001, t_s=float(t), tick_s=0.0, controller=spec.mpc.controller,
            rel_disp_m=float(res.rel_disp_m[k]), k_eq_n_per_m=k_eq, walking=bool(moving[k]),
            params={"q_d": spec.mpc.q_d}, last_command=f"{name} ({plant})",
            robots=robots), stamp + 0.001


def write_demo(name: str, out_dir: Path = DEMO_DIR, plant: str = "sim") -> Path:
    """Write ``out_dir/<name>.mcap``; ValueError if it exceeds :data:`MAX_DEMO_BYTES`."""
    from server.record.recorder import Recorder
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.mcap"
    with Recorder(path, DEMO_PAIR, flush_interval_s=float("inf"), start_s=DEMO_EPOCH_S) as rec:
        for topic, kind, msg, recv_s in demo_messages(name, plant):
            rec.record(topic, kind, msg, recv_s, block=True)
    if rec.dropped or rec.failed or rec.invalid:
        raise RuntimeError(f"{path}: {rec.stats()}")
    size = path.stat().st_size
    if size > MAX_DEMO_BYTES:
        raise ValueError(f"{path} is {size} bytes > {MAX_DEMO_BYTES}")
    return path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demos", help="regenerate the demo recordings in assets/demos/")
    p.add_argument("names", nargs="*", metavar="SCENARIO",
                   help=f"only these of {', '.join(scenarios.SCENARIOS)} (default: all)")
    p.add_argument("--out", type=Path, default=DEMO_DIR, help="output folder")
    p.add_argument("--plant", choices=("sim", "model"), default="sim",
                   help="what the controller drives: the kinematic simulator (default) or "
                        "the ideal coupled model")
    p.set_defaults(func=run_demos)


def run_demos(args: argparse.Namespace) -> int:
    for name in args.names:
        scenarios.scenario(name)          # ValueError naming the valid ones
    for name in args.names or scenarios.SCENARIOS:
        path = write_demo(name, args.out, args.plant)
        print(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB)")
    return 0
