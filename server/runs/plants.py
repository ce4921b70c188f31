"""The plants the pair loop (``server.runs.pair_run``) drives, wire states in, wire commands out:
:class:`SimPlant` (the kinematic simulator of `tandem sim` behind two ordinary bridges),
:class:`ModelPlant` (the ideal coupled model) and, by name, ``mujoco``
(:class:`robots.physics.plant.MujocoPlant`, the rigid-body physics behind the same bridges);
:func:`make_plant` builds one by name (:data:`PLANTS`)."""

from __future__ import annotations

import math
import time
from typing import Protocol

import numpy as np

from controller.model import AXES, coupled_zmp_model
from robots.wire import schemas
from server.pair.controller import PairController
from server.pair.setup import Setup

OFFLINE_VALIDITY_S = 30.0     # command validity in-process (the loop is not in real time)
PLANTS = ("model", "sim", "mujoco")


class Plant(Protocol):
    """What the pair loop drives: wire states in, wire commands out, one tick per ``step``."""

    period_s: float

    def states(self) -> tuple[schemas.RobotState, schemas.RobotState]: ...
    def command(self, robot: int, cmd: schemas.RobotCommand) -> None: ...
    def step(self) -> None: ...
    def slip(self, robot: int, dx_m: float, dy_m: float = 0.0) -> None: ...
    def truth(self) -> dict[str, float | bool]: ...


class SimPlant:
    """`tandem sim` in-process: a SimPair behind two Bridges (node None), in lockstep."""

    def __init__(self, setup: Setup, step_error_m: tuple[float, float] = (0.0, 0.0),
                 rate_hz: float = 60.0, initial_zmp_m: np.ndarray | None = None,
                 step_width_m: float | None = None, ik_every_ticks: int = 2):
        from robots.backends.sim import SimBackend, SimClock
        from robots.bridge import Bridge, BridgeConfig
        from robots.sim import DisturbanceParams, SimPair, SimParams
        from robots.sim_estimation import RelativePoseEstimator
        self.period_s = 1.0 / rate_hz
        params = SimParams(pair=setup.pair, ik_every_ticks=ik_every_ticks, period_s=self.period_s,
                           disturbances=DisturbanceParams(step_error_m=step_error_m))
        if step_width_m is not None:
            params = params.replace(step_width_m=step_width_m)
        self.params = params
        self.sim = SimPair(params, initial_zmp_m=initial_zmp_m)
        self.clock = SimClock(self.sim, rate_hz)
        # faster than real time: the robot sides' watchdog (wall clock) must not fire
        self.bridges = [Bridge(SimBackend(self.clock, r),
                               BridgeConfig(robot=r, max_validity_s=OFFLINE_VALIDITY_S))
                        for r in (1, 2)]
        for b in self.bridges:
            b.backend.open()
        self._estimator = RelativePoseEstimator(setup.pair.object_length_m,
                                                setup.pair.object_width_m, params.grip_span_m)
        self._states: tuple | None = None
        self.step()

    def states(self):
        return self._states

    def command(self, robot: int, cmd: schemas.RobotCommand) -> None:
        self.bridges[robot - 1].submit(cmd)

    def step(self) -> None:
        with self.clock.cond:
            self.sim.step(self.period_s)
            self.clock.snapshot = self.sim.state()
        for b in self.bridges:
            b.step()
        self._states = tuple(b.make_state(b._frame) for b in self.bridges)

    def slip(self, robot: int, dx_m: float, dy_m: float = 0.0) -> None:
        self.sim.slip(robot - 1, dx_m, dy_m)

    def truth(self) -> dict[str, float | bool]:
        snap = self.clock.snapshot
        t1, t2 = self.sim.true_torso(0), self.sim.true_torso(1)
        est = self._estimator.estimate(self.sim.measured_joints(0), self.sim.measured_joints(1))
        true_12 = t1[:3, :3].T @ (t2[:3, 3] - t1[:3, 3])
        return {"rel_disp_m": float(snap.rel_disp_m[0]),
                "rel_pose_err_m": float(np.linalg.norm(est.t_r1_r2[:3, 3] - true_12)),
                "zmp_margin_m": min(r.monitor.zmp_margin_m for r in snap.robots),
                "min_zmp_margin_m": min(r.monitor.min_zmp_margin_m for r in snap.robots),
                "arm_limit_ticks": sum(r.monitor.arm_limit_ticks for r in snap.robots),
                "would_have_fallen": bool(snap.would_have_fallen),
                "load_mass_kg": float(snap.load_mass_kg),
                "zmp_margins_m": [float(r.monitor.zmp_margin_m) for r in snap.robots],
                # the simulator's own IK moves the joints (own_motion); the bridges' walker
                # IK counts too, should a backend without own motion stand in
                "ik_failures": sum(r.ik_failures for r in snap.robots)
                + sum(b.ik_failures for b in self.bridges),
                "commands_dropped": sum(r.commands_dropped for r in snap.robots),
                "object_in_world": snap.object_in_world,
                "feet_m_rad": [[(float(f[0, 3]), float(f[1, 3]), math.atan2(f[1, 0], f[0, 0]))
                                for f in r.feet_in_world] for r in snap.robots],
                "com_m": np.array([r.com_pos_m[:2] for r in snap.robots]),
                "zmp_m": np.array([r.zmp_true_m for r in snap.robots]),
                "robots": [(r.monitor.min_zmp_margin_m, r.monitor.would_have_fallen)
                           for r in snap.robots]}


class ModelPlant:
    """The ideal coupled model as a plant: each robot is exactly where its last command puts
    it in its own frame; slips and landing errors move the frame in the world."""

    def __init__(self, setup: Setup, step_error_m: tuple[float, float] = (0.0, 0.0),
                 rate_hz: float = 60.0, start_state: dict[str, np.ndarray] | None = None):
        self.period_s = 1.0 / rate_hz
        self.pair = setup.pair
        self.step_error_m = step_error_m
        self.models = {ax: coupled_zmp_model(setup.pair, ax) for ax in AXES}
        start = start_state or PairController(setup).state     # the standing pair
        self.x = {ax: np.array(start[ax], dtype=float) for ax in AXES}   # own frames
        self.frame = [np.zeros(2), np.zeros(2)]
        # (side, landing time in cs) → (landing time s, the walking direction when announced)
        self._landings: list[dict] = [{}, {}]
        self._landed: list[set] = [set(), set()]
        self.t_s = 0.0
        self.seq = 0
        self.arm_limit_ticks = 0
        self._counted_s = -1.0

    def command(self, robot: int, cmd: schemas.RobotCommand) -> None:
        i = robot - 1
        if cmd.mode != "com" or cmd.com_ref is None:
            return
        ref = cmd.com_ref
        for a, ax in enumerate(AXES):
            self.x[ax][3 * i:3 * i + 3] = (ref.pos_m[a], ref.vel_m_s[a], ref.acc_m_s2[a])
        for f in cmd.footsteps:          # every landing announced, until it happens
            key = (f.side, int(round((self.t_s + f.t_s) * 100)))
            if key not in self._landed[i]:
                self._landings[i][key] = (self.t_s + f.t_s, np.array(cmd.com_ref.vel_m_s))

    def step(self) -> None:
        self.t_s += self.period_s
        for i in (0, 1):
            for key, (land_s, step_dir) in list(self._landings[i].items()):
                if land_s > self.t_s:
                    continue
                del self._landings[i][key]
                self._landed[i].add(key)
                norm = float(np.linalg.norm(step_dir))
                if self.step_error_m[i] and norm > 1e-6:   # a landing error, along the step
                    self.frame[i] = self.frame[i] + self.step_error_m[i] * step_dir / norm

    def _com_world(self, i: int) -> np.ndarray:
        """Robot ``i``'s (0/1) CoM in the world (its command plus its frame's offset)."""
        return np.array([self.x["x"][3 * i], self.x["y"][3 * i]]) + self.frame[i]

    def states(self):
        self.seq += 1
        out = []
        for i in (0, 1):
            c = self._com_world(i)
            m_i = self.pair.carried_mass_kg(i)
            out.append(schemas.RobotState(
                robot=i + 1, seq=self.seq, stamp_s=time.time(), joint_pos_rad=[0.0] * 25,
                joint_stiffness=[0.8] * 25, safety="WALKING", backend="model",
                com_pos_m=(float(c[0]), float(c[1])),
                hand_force_z_n=m_i * self.pair.gravity_m_s2))
        return tuple(out)

    def slip(self, robot: int, dx_m: float, dy_m: float = 0.0) -> None:
        self.frame[robot - 1] = self.frame[robot - 1] + np.array([dx_m, dy_m])

    def true_state(self) -> dict[str, np.ndarray]:
        """The pair's eq. 12 state per axis in the world (commands plus the frames' offsets)."""
        out = {ax: v.copy() for ax, v in self.x.items()}
        for a, ax in enumerate(AXES):
            out[ax][0] += self.frame[0][a]
            out[ax][3] += self.frame[1][a]
        return out

    def truth(self) -> dict[str, float | bool]:
        x = self.true_state()
        c = [self._com_world(i) for i in (0, 1)]
        rel = float(np.linalg.norm(c[1] - c[0])) - self.pair.distance_m   # at any heading
        arm_range = 0.05                           # two NAO arms, ±2.5 cm each
        if self._counted_s != self.t_s:
            self._counted_s = self.t_s
            self.arm_limit_ticks += int(abs(rel) >= arm_range)
        return {"rel_disp_m": rel, "rel_pose_err_m": 0.0, "zmp_margin_m": float("nan"),
                "min_zmp_margin_m": float("nan"),
                "arm_limit_ticks": self.arm_limit_ticks,
                "would_have_fallen": False, "load_mass_kg": self.pair.load_mass_kg,
                "ik_failures": 0, "commands_dropped": 0, "com_m": np.array(c),
                "zmp_m": np.stack([self.models[ax].zmp(x[ax]) for ax in AXES], axis=1),
                "robots": [(float("nan"), False)] * 2}


def make_plant(plant: str, setup: Setup, step_error_m: tuple[float, float]) -> Plant:
    if plant == "sim":
        return SimPlant(setup, step_error_m)
    if plant == "model":
        return ModelPlant(setup, step_error_m)
    if plant == "mujoco":
        from robots.physics.plant import MujocoPlant
        return MujocoPlant.for_setup(setup, step_error_m)
    raise ValueError(f"plant must be one of {', '.join(PLANTS)}; got {plant!r}")
