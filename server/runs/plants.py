"""The plants every scenario drives, by name (:data:`PLANTS`, :func:`make_plant`): ``model``
(:class:`ModelPlant`, the ideal coupled model), ``sim`` (:class:`robots.physics.plant.SimPlant`,
the kinematic simulator of `tandem sim` behind two ordinary bridges) and ``mujoco``
(:class:`robots.physics.plant.MujocoPlant`, the rigid-body physics behind the same bridges).
All three are a :class:`robots.physics.truth.Plant`, whose ``truth()`` is a
:class:`robots.physics.truth.Truth`."""

from __future__ import annotations

import math
import time

import numpy as np

from controller.model import AXES, coupled_zmp_model
from robots.physics.plant import ROBOT_CYCLES, MujocoPlant, SimPlant
from robots.physics.truth import Plant, Truth
from robots.wire import schemas
from server.pair.controller import PairController
from server.pair.setup import Setup

OFFLINE_VALIDITY_S = 30.0     # command validity in-process (the loop is not in real time)
PLANTS = ("model", "sim", "mujoco")   # every command's --plant choices
LOCKSTEP_PLANTS = tuple(p for p in PLANTS if p != "model")   # behind bridges, with metrics()


class ModelPlant:
    """The ideal coupled model as a plant: each robot is exactly where its last command puts
    it in its own frame; slips and landing errors move the frame in the world."""

    physics = False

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
                joint_stiffness=[0.8] * 25, backend="model",
                safety="WALKING" if self._landings[i] else "STANDING",   # a landing to come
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

    def truth(self) -> Truth:
        x = self.true_state()
        c = [self._com_world(i) for i in (0, 1)]
        rel = float(np.linalg.norm(c[1] - c[0])) - self.pair.distance_m   # at any heading
        arm_range = 0.05                           # two NAO arms, ±2.5 cm each
        if self._counted_s != self.t_s:
            self._counted_s = self.t_s
            self.arm_limit_ticks += int(abs(rel) >= arm_range)
        return Truth(
            t_s=self.t_s, com_m=np.array(c), rel_disp_m=rel,
            zmp_m=np.stack([self.models[ax].zmp(x[ax]) for ax in AXES], axis=1),
            zmp_margins_m=None, min_zmp_margins_m=np.full(2, math.nan),
            robots_fell=(False, False), fell=False, rel_pose_err_m=0.0,
            arm_limit_ticks=self.arm_limit_ticks, load_mass_kg=self.pair.load_mass_kg,
            ik_failures=0, commands_dropped=0)


def make_plant(plant: str, setup: Setup, step_error_m: tuple[float, float] = (0.0, 0.0),
               params=None, robot_cycles: int = ROBOT_CYCLES) -> Plant:
    """The plant named ``plant`` (one of :data:`PLANTS`) of ``setup.pair``.

    Args:
        plant: ``model``, ``sim`` or ``mujoco``.
        setup: the controller's setup (its pair: masses, stiffness, sizes, period).
        step_error_m: each robot's landing error (m; ``model`` and ``sim`` only).
        params: ``mujoco``: the :class:`~robots.physics.model.PhysicsParams` (None: of
            ``setup.pair``).
        robot_cycles: ``mujoco``: the bridges' cycles per period.

    Returns:
        The plant, at rest.

    Raises:
        ValueError: an unknown name, or landing errors for the physics.
    """
    if plant == "sim":
        return SimPlant(setup.pair, step_error_m, period_s=setup.pair.sample_period_s)
    if plant == "model":
        return ModelPlant(setup, step_error_m)
    if plant == "mujoco":
        if any(step_error_m):
            raise ValueError("the physics has no imposed landing errors (its feet land where "
                             "they land)")
        from robots.physics.model import PhysicsParams
        return MujocoPlant(params or PhysicsParams(pair=setup.pair),
                           period_s=setup.pair.sample_period_s, robot_cycles=robot_cycles)
    raise ValueError(f"plant must be one of {', '.join(PLANTS)}; got {plant!r}")
