"""`tandem sim` on Zenoh: the simulated pair behind two ordinary bridges, plus the simulator's
own control topic (slip, step-length error, sensor noise, reset) for the console.

``physics="mujoco"``: the rigid-body pair (``robots.physics``) instead of the kinematic
simulator, behind the same bridges (:class:`~robots.backends.mujoco.MujocoBackend`: the bridge's
ComWalker makes the joints) and the same control topic (slip and reset; step-length error and
sensor noise are the kinematic simulator's own disturbances and are refused)."""

from __future__ import annotations

import gc
import logging
import sys
import threading
import time

from robots.backends.sim import SimBackend, SimClock
from robots.bridge import Bridge, BridgeConfig
from robots.nao_pair import nao_pair
from robots.sim import DisturbanceParams, SimPair, SimParams, slip_in_world_m
from robots.sim_obstacles import SimObstacles
from robots.wire import schemas, topics
from server.net import transport

log = logging.getLogger("tandem.sim")
PHYSICS = ("kinematic", "mujoco")
PHYSICS_RATE_HZ = 180.0      # the physics' bridges cycle faster than the 60 Hz server (LoLA: 83)


class SimNode:
    """Owns the SimPair, its clock and the two bridges on one Zenoh node (role ``sim``)."""

    def __init__(self, node: transport.Node, params: SimParams | None = None,
                 rate_hz: float = 60.0, physics: str = "kinematic", world=None):
        if physics not in PHYSICS:
            raise ValueError(f"physics must be one of {', '.join(PHYSICS)}; got {physics!r}")
        self.node = node
        # Joint angles (IK) at 30 Hz; the truth (CoM, feet, springs, ZMP) every tick.
        self.params = params or SimParams(pair=nao_pair(), ik_every_ticks=2)
        self.rate_hz = rate_hz
        self.physics = physics
        self.world = world          # controller.world.World: the obstacles as bodies
        self.obstacles = SimObstacles(_convex_parts(world), (self.params.pair.object_length_m,
                                                             self.params.pair.object_width_m))
        self._contact: str | None = None
        self._build()
        node.subscribe(topics.simctl_key(node.pair), "simctl", self.on_control)
        node.subscribe(topics.world_key(node.pair), "world", self.on_world)

    def _build(self) -> None:
        if self.physics == "mujoco":
            from robots.backends.mujoco import MujocoBackend
            from robots.physics.model import PhysicsParams
            from robots.physics.pair import PhysicsPair
            self.sim = PhysicsPair(PhysicsParams(pair=self.params.pair, obstacles=tuple(
                tuple(map(tuple, p.tolist())) for p in self.obstacles.map.polygons)))
            self.clock = SimClock(self.sim, self.rate_hz)
            # the robot side runs on the physics' time: late steps delay the robots' motion
            # instead of making it faster than the physics can follow
            now = lambda: self.clock.snapshot.t_s   # noqa: E731
            self.bridges = [Bridge(MujocoBackend(self.clock, r, now),
                                   BridgeConfig(robot=r, pair=self.node.pair), self.node, now)
                            for r in (1, 2)]
            return
        self.sim = SimPair(self.params)
        self.clock = SimClock(self.sim, self.rate_hz)
        self.bridges = [Bridge(SimBackend(self.clock, r), BridgeConfig(robot=r, pair=self.node.pair),
                               self.node) for r in (1, 2)]

    def on_control(self, msg: schemas.SimControl) -> None:
        """Disturbances on demand (never reaches a real robot)."""
        robots = (0, 1) if msg.robot == 0 else (msg.robot - 1,)
        try:
            with self.clock.lock:
                if msg.action == "slip":        # in the pair's frame: robot 1's heading
                    d = slip_in_world_m(msg.value, msg.direction,
                                        self.clock.snapshot.robots[0].torso_in_world)
                    for i in robots:
                        self.sim.slip(i, *d)
                elif self.physics == "mujoco" and msg.action in ("step_error", "noise"):
                    raise ValueError(f"{msg.action} is a kinematic-simulator disturbance")
                elif msg.action == "step_error":
                    err = tuple(msg.value if i in robots else 0.0 for i in (0, 1))
                    self.sim.set_disturbances(DisturbanceParams(step_error_m=err))
                elif msg.action == "noise":
                    self.sim.set_sensor_params(self.sim.params.sensors.replace(
                        **{k: v * msg.value for k, v in _noise_fields(self.params.sensors).items()}))
                elif msg.action == "reset":
                    self._reset_requested = True
            log.info("sim control from %s: %s robot %d value %g", msg.operator, msg.action,
                     msg.robot, msg.value)
        except ValueError as exc:
            log.warning("sim control refused: %s", exc)

    def on_world(self, msg: schemas.World) -> None:
        """The server's world: the kinematic simulator's obstacles follow it; the physics'
        are static geoms compiled at start (``--world``), so a change is only logged."""
        from server.live.world_link import world_from_message
        try:
            world = world_from_message(msg)
        except ValueError as exc:
            log.warning("world from the server refused: %s", exc)
            return
        if world == self.world:
            return
        self.world = world
        if self.physics == "mujoco":
            log.warning("world revision %d: the physics keeps the obstacles it started with "
                        "(restart `tandem sim --world FILE` to move them)", msg.revision)
            return
        self.obstacles = SimObstacles(_convex_parts(world), self.obstacles.object_size_m)
        log.info("world revision %d: %d obstacles placed", msg.revision, len(world.obstacles))

    def _check_contact(self) -> None:
        """Log when the pair starts touching an obstacle (the kinematic simulator has no
        contact forces: the obstacle is a body it reports being run into)."""
        if self.physics == "mujoco":
            return
        contact = self.obstacles.contact(self.clock.snapshot)
        if contact and contact != self._contact:
            log.warning("obstacle contact: %s", contact)
        self._contact = contact

    def _reset(self) -> None:
        """Back to the start posture; the clock goes on (:func:`_continue_clock`). The fresh
        kinematic pair is built outside the clock's lock, so the clock never waits on it."""
        t0 = time.perf_counter()
        fresh = None if self.physics == "mujoco" else SimPair(self.params)
        with self.clock.lock:
            t_s, tick = self.sim.t_s, self.sim.tick
            if fresh is None:
                self.sim.reset()
            else:
                self.sim.__dict__.update(fresh.__dict__)
            _continue_clock(self.sim, t_s, tick)
            self.clock.publish_reset()  # the robot sides stop, the server restarts the pair
        log.info("simulation reset in %.0f ms (clock at tick %d)",
                 (time.perf_counter() - t0) * 1e3, tick)

    def run(self, stop: threading.Event, duration_s: float | None = None) -> None:
        sys.setswitchinterval(0.001)    # clock, two bridges and Zenoh share the interpreter
        gc.collect()
        gc.freeze()     # a full collection of the models and meshes loaded so far takes ~50 ms
        self._reset_requested = False
        self.clock.start()
        threads = [threading.Thread(target=b.run, args=(stop,), name=f"bridge{i + 1}", daemon=True)
                   for i, b in enumerate(self.bridges)]
        for t in threads:
            t.start()
        end = None if duration_s is None else time.monotonic() + duration_s
        try:
            while not stop.is_set() and (end is None or time.monotonic() < end):
                if self._reset_requested:
                    self._reset_requested = False
                    self._reset()
                self._check_contact()
                stop.wait(0.05)
        finally:
            stop.set()
            for t in threads:
                t.join(timeout=2.0)
            self.clock.stop()


def _continue_clock(sim, t_s: float, tick: int) -> None:
    """Keep a reset pair's clock running on: the backends read the snapshot after the last
    tick they read (a tick counter back at 0 looks like a stalled simulator until it passes
    the old count), and the physics' robot sides run on its time."""
    sim.t_s, sim.tick = t_s, tick


def _convex_parts(world) -> tuple:
    """A world's obstacles as convex polygons (none without a world)."""
    return () if world is None else world.obstacle_map().polygons


def _noise_fields(sensors) -> dict[str, float]:
    """The scalar noise levels of SensorParams (scaled together by a ``noise`` request)."""
    return {name: getattr(sensors, name) for name in
            ("encoder_noise_counts", "fsr_noise_m", "imu_noise_rad", "force_noise_n")}
