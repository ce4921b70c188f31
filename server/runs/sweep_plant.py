"""A sweep's plant: the named plant built for the :class:`Disturbances` of a run (the object's true mass
and its position on the table, the physics' friction), behind :class:`DisturbedPlant`, which adds
the sensors' extra noise and latency (``robots.sim_sensors.StateNoise``) to what the robot
sides report."""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np

from robots.sim_sensors import StateNoise, noisy_state
from server.pair.setup import Setup
from server.runs.plants import Plant, Truth, make_plant


@dataclass(frozen=True)
class Disturbances:
    """What the plant is, where the controller may think otherwise: the object's true mass
    ``load_mass_kg`` (None: the setup's m0), its CoM ``load_x_m`` from the table's centre towards
    robot 2 (m), the foot–floor ``friction`` (physics; None: the physics' own)."""

    load_mass_kg: float | None = None
    load_x_m: float = 0.0
    friction: float | None = None


class DisturbedPlant:
    """``plant`` with ``noise`` on every state it reports (drawn from a generator seeded
    ``seed``, once per period) and each state delayed by ``round(noise.latency_s / period_s)``
    periods; every other attribute is the plant's. The delay line moves on :meth:`step`: a
    loop may read :meth:`states` as often as it likes within a period."""

    def __init__(self, plant: Plant, noise: StateNoise, seed: int, name: str):
        self.plant = plant
        self.name = name
        self.noise = noise
        self.period_s = plant.period_s
        self.delay_ticks = int(round(noise.latency_s / plant.period_s))
        self.rng = np.random.default_rng(seed)
        self._queue: collections.deque = collections.deque(maxlen=self.delay_ticks + 1)

    def __getattr__(self, attr: str):
        return getattr(self.plant, attr)

    def _read(self) -> tuple:
        return tuple(noisy_state(s, self.noise, self.rng) for s in self.plant.states())

    def states(self):
        """What the server receives now: the robot sides' states of ``delay_ticks`` periods
        ago (the oldest there is, at the start), with the noise."""
        if not self._queue:
            self._queue.append(self._read())
        return self._queue[0]

    def command(self, robot: int, cmd) -> None:
        self.plant.command(robot, cmd)

    def step(self) -> None:
        self.plant.step()
        self._queue.append(self._read())

    def slip(self, robot: int, *d_m: float) -> None:
        self.plant.slip(robot, *d_m)
        if self._queue:                  # this period's reading is of the slipped robot
            self._queue[-1] = self._read()

    def truth(self) -> Truth:
        return self.plant.truth()


def check_world(plant: str, world: Disturbances, step_error_m: tuple[float, float]) -> None:
    """ValueError unless plant ``plant`` can have ``world`` and the landing errors."""
    if world.friction is not None and plant != "mujoco":
        raise ValueError("friction is the physics' (--plant mujoco)")
    if world.load_x_m and plant == "model":
        raise ValueError("load_x_m needs a plant with a table (sim or mujoco)")
    if plant == "mujoco" and any(step_error_m):
        raise ValueError("the physics has no imposed landing errors (step_error_r1_m, "
                         "step_error_r2_m need --plant sim or model)")


def build_plant(plant: str, setup: Setup, world: Disturbances, step_error_m: tuple[float, float],
                noise: StateNoise, seed: int) -> DisturbedPlant:
    """Plant ``plant`` (``model``, ``sim`` or ``mujoco``) of ``setup.pair`` in ``world``, behind
    the noise and latency; the kinematic simulator's own sensors are seeded ``seed`` too.

    Args:
        plant: the plant's name.
        setup: the controller's setup (its pair: masses, stiffnesses, sizes).
        world: what differs in the plant.
        step_error_m: each robot's landing error (m; kinematic plants only).
        noise: the sensors' extra noise and latency.
        seed: the run's seed.

    Returns:
        The plant, ready for ``server.runs.pair_run.run_pair_scenario``.
    """
    check_world(plant, world, step_error_m)
    pair = setup.pair if world.load_mass_kg is None \
        else setup.pair.replace(load_mass_kg=world.load_mass_kg)
    plant_setup = Setup(pair=pair, rel_source=setup.rel_source)
    params = None
    if plant == "mujoco":
        from robots.physics.model import PhysicsParams
        extra = {} if world.friction is None else {"friction": world.friction}
        params = PhysicsParams(pair=pair, load_x_on_table_m=world.load_x_m, **extra)
    p = make_plant(plant, plant_setup, step_error_m, params)
    if plant == "sim":
        p.sim.set_load(pair.load_mass_kg, world.load_x_m)
        for s in p.sim.sensors:
            s.reseed(seed)
    return DisturbedPlant(p, noise, seed, plant)
