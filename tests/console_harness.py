"""A stand-in for ``tandem serve`` + the robot sides, for console tests.

:class:`FakePair` opens a real Zenoh session listening on ``tcp/127.0.0.1:<free port>``,
publishes real RobotState (both robots), ServerStatus and Diag messages at ``rate_hz`` and
records every Goal / Params / EStop / SimControl message the console publishes (validated by
the real decoder). It reacts like a server would: an engaged e-stop turns the status to ESTOP,
a velocity goal moves both robots, Params values show up in Diag.params. ``halt(reason)`` makes
it behave like a halted server (status HALTED with the reason; a Diag with the parameters and
no robots) until an e-stop release, as the real one does.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from typing import Any

from robots.wire import schemas, topics
from server.console.gains import default_values
from server.net import transport
from server.pair.tuning import RANGES

ZERO_JOINTS = [0.0] * schemas.N_JOINTS
STIFF = [1.0] * schemas.N_JOINTS
ARMS_FORWARD = list(ZERO_JOINTS)
for _name, _q in (("LShoulderPitch", 0.2), ("RShoulderPitch", 0.2), ("LElbowRoll", -0.4),
                  ("RElbowRoll", 0.4), ("LHipPitch", -0.3), ("RHipPitch", -0.3),
                  ("LKneePitch", 0.6), ("RKneePitch", 0.6), ("LAnklePitch", -0.3),
                  ("RAnklePitch", -0.3)):
    ARMS_FORWARD[schemas.LOLA_JOINTS.index(_name)] = _q


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class FakePair:
    """Publishes a plausible pair and records what operators send. Use as a context manager."""

    KINDS = {"goal": topics.goal_key, "params": topics.params_key,
             "estop": topics.estop_key, "simctl": topics.simctl_key}

    def __init__(self, pair: str = "t", rate_hz: float = 30.0) -> None:
        self.pair = pair
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.rate_hz = rate_hz
        self.node = transport.Node(pair, "server", transport.default_config(listen=self.endpoint))
        self.received: dict[str, list[tuple[float, Any]]] = {k: [] for k in self.KINDS}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.params = default_values()
        self.x = [0.0, 0.20]
        self.velocity = (0.0, 0.0, 0.0)
        self.estop = False
        self.halted = ""                 # the reason while halted
        self.fsm = 1                     # the §7 FSM state the Diag reports
        self.last_operator = ""
        self.last_command = ""

    def __enter__(self) -> FakePair:
        self.node.__enter__()
        for kind, key in self.KINDS.items():
            self.node.subscribe(key(self.pair), kind, lambda m, k=kind: self._got(k, m),
                                **({"param_ranges": RANGES} if kind == "params" else {}))
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        self.node.close()

    # --- what the console sent -------------------------------------------------------------
    def _got(self, kind: str, msg: Any) -> None:
        with self._lock:
            self.received[kind].append((time.time(), msg))      # wall clock, as a page sees
            self.last_operator = msg.operator
            self.last_command = kind
            if kind == "estop":
                self.estop = msg.engage
                self.halted = ""
                if msg.engage:
                    self.velocity = (0.0, 0.0, 0.0)
            elif kind == "goal" and msg.velocity is not None and not self.estop:
                self.velocity = msg.velocity
            elif kind == "params":
                self.params.update(msg.values)

    def halt(self, reason: str) -> None:
        with self._lock:
            self.halted = reason
            self.velocity = (0.0, 0.0, 0.0)

    def messages(self, kind: str) -> list[Any]:
        with self._lock:
            return [m for _, m in self.received[kind]]

    def wait_for(self, kind: str, pred: Any = lambda m: True, timeout_s: float = 5.0) -> Any:
        """The first recorded ``kind`` message satisfying ``pred`` (AssertionError on timeout)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for m in self.messages(kind):
                if pred(m):
                    return m
            time.sleep(0.01)
        raise AssertionError(f"no {kind} message matching within {timeout_s} s; got "
                             f"{self.messages(kind)}")

    # --- what the console sees -------------------------------------------------------------
    def _run(self) -> None:
        seq, t0, dt = 0, time.monotonic(), 1.0 / self.rate_hz
        while not self._stop.wait(dt):
            seq += 1
            t = time.monotonic() - t0
            with self._lock:
                vx = self.velocity[0]
                self.x = [x + vx * dt for x in self.x]
                x, estop, params = list(self.x), self.estop, dict(self.params)
                last = (self.last_operator, self.last_command)
                halted, walking = self.halted, any(self.velocity)
            try:
                self._publish(seq, t, x, estop, params, last, halted, walking)
            except Exception:      # noqa: BLE001 - the session may be closing
                if not self._stop.is_set():
                    raise

    def _publish(self, seq: int, t: float, x: list[float], estop: bool,
                 params: dict[str, float], last: tuple[str, str], halted: str,
                 walking: bool) -> None:
        now = time.time()
        sway = 0.02 * math.sin(2 * math.pi * 0.8 * t)
        for rid in (1, 2):
            self.node.publish(topics.state_key(self.pair, rid), schemas.RobotState(
                robot=rid, seq=seq, stamp_s=now, joint_pos_rad=ARMS_FORWARD,
                joint_stiffness=STIFF, safety="SAFE" if estop else "WALKING", backend="sim",
                torso_xyz_m=(x[rid - 1], 0.0, 0.31),
                torso_rpy_rad=(0.0, 0.0, 0.0 if rid == 1 else math.pi),
                com_pos_m=(x[rid - 1], sway), estop=estop), reliable=False)
        links = [schemas.LinkInfo(robot=r, alive=True, state_age_s=0.01, last_seq=seq,
                                  safety="WALKING") for r in (1, 2)]
        self.node.publish(topics.status_key(self.pair), schemas.ServerStatus(
            seq=seq, stamp_s=now, state="ESTOP" if estop else "HALTED" if halted else "RUNNING",
            period_s=1 / 60, jitter_s=1e-4, overruns=0, tick_p99_s=0.002, links=links,
            fsm_state=1, message=halted or ("e-stop" if estop else "running")), reliable=False)
        keq = params["k1_n_per_m"] * params["k2_n_per_m"] / (params["k1_n_per_m"]
                                                            + params["k2_n_per_m"])
        if halted or estop:              # like the server: parameters only, no robots
            self.node.publish(topics.diag_key(self.pair), schemas.Diag(
                seq=seq, stamp_s=now, t_s=t, tick_s=0.0, controller="mpc-terminal",
                k_eq_n_per_m=keq, params=params, last_operator=last[0],
                last_command=last[1]), reliable=False)
            return
        robots = []
        for rid in (1, 2):
            xi, side = x[rid - 1], (1 if rid == 1 else -1)
            poly = [(xi + 0.08, sway + 0.1), (xi - 0.08, sway + 0.1), (xi - 0.08, sway - 0.1),
                    (xi + 0.08, sway - 0.1)]
            robots.append(schemas.RobotDiag(
                robot=rid, com_ref_m=(xi, sway), zmp_ref_m=(xi, 2 * sway),
                zmp_model_m=(xi + 0.002, 2 * sway), zmp_measured_m=(xi + 0.004, 1.8 * sway),
                predicted_zmp_m=[(xi + side * 0.01 * k, 2 * sway) for k in range(10)],
                predicted_com_m=[(xi + side * 0.01 * k, sway) for k in range(10)],
                support_polygon_m=poly, footsteps=[schemas.Footstep(
                    side="L", x_m=xi + side * 0.04, y_m=0.05, yaw_rad=0.0, t_s=0.4)],
                interaction_force_n=3.0 * side * sway / 0.02))
        self.node.publish(topics.diag_key(self.pair), schemas.Diag(
            seq=seq, stamp_s=now, t_s=t, tick_s=0.001, controller="mpc-terminal",
            solver_status=["solved", "solved"], iterations=12,
            solver_time_s=0.0005 + 0.0002 * abs(sway) / 0.02, rel_disp_m=x[1] - x[0] - 0.2,
            rel_disp_bounds_m=(params["rel_disp_min_m"], params["rel_disp_max_m"]),
            fsm_state=self.fsm, k_eq_n_per_m=keq, params=params,
            last_operator=last[0], last_command=last[1], robots=robots, walking=walking,
            rel_disp_measured_m=x[1] - x[0] - 0.2 + 0.001, mass_est_kg=params["m0_kg"] + 0.05,
            load_share_est_robot1=0.5, slips_detected=2), reliable=False)
