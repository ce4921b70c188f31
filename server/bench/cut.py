"""``tandem bench cut``: how soon the robot sides are SAFE when the link goes silent mid-walk.

A secured deployment on 127.0.0.1 (``tandem router --secure``, ``serve --headless``, ``sim``,
keys made for the run) walks; then the link is cut, as the robot sides see it: no FIN, no
liveliness change before the 500 ms lease, so only the command deadline can stop them.

* ``--method sigstop``: the router is SIGSTOPped.
* ``--method relay``: the simulator reaches the router through a TCP :class:`Relay` on
  127.0.0.1, which then stops forwarding bytes without closing either socket (packets just
  stop); the router, the server and everyone else go on.

A client with the recorder's identity timestamps every command the router delivered; the
simulator's log gives each robot's STOPPING and SAFE times. Reported per cut: ms from the last
delivered command to STOPPING and to SAFE (the budget: SAFE ≤ 200 ms), and the peak descent
speed of the swing sole (m/s, the sole-to-sole height from the forward kinematics of the joint
targets the robot side reports — the joints it measures for the kinematic simulator, whose own
IK moves them — between the cut and SAFE).
"""

from __future__ import annotations

import argparse
import datetime
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from robots.wire import schemas, topics
from robots.wire.fields import ARMED_SAFETY
from server.app.cmd_run import stop_processes
from server.bench.transport import _free_port
from server.net import keys, transport

PAIR = "cut"
METHODS = ("sigstop", "relay")


class Relay:
    """A TCP relay on 127.0.0.1: each connection accepted on :attr:`port` is joined to
    ``127.0.0.1:target_port``; :meth:`cut` stops forwarding (and reading) bytes in both
    directions while every socket stays open; :meth:`close` ends it."""

    def __init__(self, target_port: int) -> None:
        self.target_port = target_port
        self._listener = socket.create_server(("127.0.0.1", 0))
        self.port = self._listener.getsockname()[1]
        self._peer: dict[socket.socket, socket.socket] = {}
        self._cut = threading.Event()
        self._moving = threading.Lock()       # held while one batch of bytes is forwarded
        self._stop = threading.Event()
        self.forwarded = 0                    # bytes
        self.cut_s: float | None = None       # time.time() of the cut
        self._thread = threading.Thread(target=self._run, name="relay", daemon=True)
        self._thread.start()

    def cut(self) -> None:
        """Stop forwarding: once this returns, no byte crosses (a batch under way ends first)."""
        with self._moving:
            self.cut_s = time.time()
            self._cut.set()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        for s in [self._listener, *self._peer]:
            s.close()

    def _drop(self, s: socket.socket) -> None:
        other = self._peer.pop(s, None)
        s.close()
        if other is not None:
            self._peer.pop(other, None)
            other.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            watch = [self._listener] + ([] if self._cut.is_set() else list(self._peer))
            ready, _, _ = select.select(watch, [], [], 0.02)
            for s in ready:
                if self._cut.is_set() and s is not self._listener:
                    break                     # cut while this batch was pending: nothing moves
                if s is self._listener:
                    conn, _ = s.accept()
                    try:
                        up = socket.create_connection(("127.0.0.1", self.target_port), 5.0)
                    except OSError:
                        conn.close()
                        continue
                    self._peer[conn], self._peer[up] = up, conn
                    continue
                if s not in self._peer:
                    continue
                with self._moving:
                    if self._cut.is_set():
                        break                 # cut since the check above: nothing moves
                    try:
                        data = s.recv(65536)
                        if data:
                            self._peer[s].sendall(data)
                            self.forwarded += len(data)
                            continue
                    except OSError:
                        pass
                self._drop(s)


class StoppedBeforeCut(RuntimeError):
    """The pair was no longer walking when the cut came (a late command under load)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trials", type=int, default=3, help="cuts, each on a fresh deployment")
    p.add_argument("--walk-s", type=float, default=1.5, help="walking time before the cut (s)")
    p.add_argument("--method", choices=METHODS, default="sigstop",
                   help="sigstop: freeze the router; relay: a relay between the simulator and "
                        "the router stops forwarding, its sockets open")
    p.add_argument("--physics", choices=("kinematic", "mujoco"), default="kinematic",
                   help="the simulator behind the bridges (`tandem sim --physics`)")


def _wait(cond, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not cond():
        time.sleep(0.02)
    return bool(cond())


def log_transitions(text: str) -> dict[tuple[int, str], float]:
    """First wall-clock time of each ``robot N: STOPPING|SAFE`` line of a bridge log."""
    out: dict[tuple[int, str], float] = {}
    for line in text.splitlines():
        for r in (1, 2):
            for to in ("STOPPING", "SAFE"):
                if f"robot {r}: {to} " in line and (r, to) not in out:
                    out[(r, to)] = datetime.datetime.strptime(
                        line[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp()
    return out


def peak_descent_m_s(states: list[schemas.RobotState], t0_s: float, t1_s: float) -> float:
    """The fastest fall (m/s) of the sole-to-sole height over ``states`` stamped in
    [t0_s, t1_s]: forward kinematics of the reported joint targets (else the measured joints)."""
    from robots.kinematics import default_kinematics
    kin = default_kinematics()
    samples = []
    for s in states:
        if t0_s <= s.stamp_s <= t1_s:
            fk = kin.forward(np.array(s.joint_target_rad or s.joint_pos_rad))
            rel = np.linalg.inv(fk.pose("r_sole")) @ fk.pose("l_sole")
            samples.append((s.stamp_s, abs(float(rel[2, 3]))))
    return max([(h0 - h1) / (u1 - u0) for (u0, h0), (u1, h1) in zip(samples, samples[1:])
                if u1 > u0] + [0.0])


def apex_stop_descent_m_s(brace_s: float = 0.05, lower_s: float = 0.09,
                          rate_hz: float = 1.0 / 0.012) -> tuple[float, float]:
    """The worst case in-process: a bridge-side walker (robot 1 standing in the mock's pose)
    swings its left foot 4 cm forward (0.4 s, 2 cm apex), is braced at the apex, stopped
    ``brace_s`` later, sampled at ``rate_hz``. (Height at the brace m, peak descent m/s of the
    swing sole above the stance sole, by forward kinematics of the walker's joints.)"""
    from robots.backends.mock import STAND_POSE_RAD
    from robots.com_reference import ComReference
    from robots.com_walker import ComWalker
    from robots.kinematics import default_kinematics
    kin = default_kinematics()

    def ref(steps: list[schemas.Footstep]) -> ComReference:
        return ComReference.from_command(schemas.RobotCommand(
            robot=1, seq=1, stamp_s=0.0, valid_until_s=0.1, mode="com",
            com_ref=schemas.ComRef(pos_m=(0.0, 0.0)), footsteps=steps), 0.0)

    def height(q: np.ndarray) -> float:
        fk = kin.forward(q)
        return float((np.linalg.inv(fk.pose("r_sole")) @ fk.pose("l_sole"))[2, 3])
    walker = ComWalker(STAND_POSE_RAD, ref([]), 0.0)
    x, y, yaw = walker.feet["left"]
    walker.update(ref([schemas.Footstep(side="L", x_m=float(x) + 0.04, y_m=float(y),
                                        yaw_rad=float(yaw), t_s=0.45, lift_t_s=0.05)]))
    period, t = 1.0 / rate_hz, 0.0
    while t < 0.25:                                   # the apex: mid-swing
        walker.joints(t)
        t += period
    walker.brace(t, lower_s)
    t_stop, samples = t + brace_s, []
    while t < 0.25 + brace_s + lower_s + 0.1:
        if t >= t_stop and not walker.stopped:
            walker.stop_in_place(t, lower_s)
        samples.append((t, height(walker.joints(t))))
        t += period
    speed = max((h0 - h1) / (u1 - u0) for (u0, h0), (u1, h1) in zip(samples, samples[1:]))
    return samples[0][1], speed


def _trial(tmp: Path, walk_s: float, method: str, physics: str) -> dict[str, float]:
    router_port = _free_port()
    ep = f"tls/127.0.0.1:{router_port}"
    relay = Relay(router_port) if method == "relay" else None
    sim_ep = ep if relay is None else f"tls/127.0.0.1:{relay.port}"
    sec = ["--secure", str(tmp)]
    cli = [sys.executable, "-m", "server.app.cli"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    logs = {name: tmp / f"{name}.log" for name in ("router", "sim")}
    specs = [["router", "--pair", PAIR, "--listen", ep, "--log-level", "WARNING"],
             ["serve", "--headless", "--pair", PAIR, "--connect", ep, "--log-level", "WARNING"],
             ["sim", "--pair", PAIR, "--connect", sim_ep, "--physics", physics]]
    procs: list[subprocess.Popen] = []
    try:
        for s in specs:
            out = logs[s[0]].open("w") if s[0] in logs else subprocess.DEVNULL
            procs.append(subprocess.Popen(cli + s + sec, env=env, stderr=subprocess.STDOUT,
                                          stdout=out))
            if s[0] == "router" and not _wait(
                    lambda: "tandem router:" in logs["router"].read_text(), 120.0):
                raise RuntimeError(f"the router never came up:\n{logs['router'].read_text()}")
        sim_log = logs["sim"]

        def client(role: str, name: str) -> transport.Node:
            cfg = transport.default_config(connect=ep, mode="client",
                                           identity=keys.Identity.of(tmp, PAIR, role))
            return transport.Node(PAIR, name, cfg)
        with client("console", "console-bench") as console, \
                client("recorder", "recorder-bench") as rec:
            cmd_t: list[float] = []
            states: dict[int, list[schemas.RobotState]] = {1: [], 2: []}
            for r in (1, 2):
                rec.session.declare_subscriber(topics.cmd_key(PAIR, r),
                                               lambda s: cmd_t.append(time.time()))
                rec.subscribe(topics.state_key(PAIR, r), "state", states[r].append)
            status: list[schemas.ServerStatus] = []
            console.subscribe(topics.status_key(PAIR), "status", status.append)
            if not _wait(lambda: status and status[-1].state == "RUNNING" and all(
                    states[r] and states[r][-1].safety in ARMED_SAFETY for r in (1, 2)),
                    120.0):
                raise RuntimeError(f"the pair never came up:\n{sim_log.read_text()[-2000:]}")
            console.publish(topics.goal_key(PAIR), schemas.Goal(
                seq=1, stamp_s=time.time(), operator="bench", velocity=(0.03, 0.0, 0.0)))
            if not _wait(lambda: all(states[r][-1].safety == "WALKING"
                                     and states[r][-1].walking for r in (1, 2)), 30.0):
                raise RuntimeError("the pair never walked")
            time.sleep(walk_s)
            if not all(states[r][-1].safety == "WALKING" for r in (1, 2)):
                raise StoppedBeforeCut(str([states[r][-1].stop_reason for r in (1, 2)]))
            skip = len(sim_log.read_text())
            t_cut = time.time()
            if relay is None:
                os.kill(procs[0].pid, signal.SIGSTOP)        # the cut
            else:
                relay.cut()
            time.sleep(0.02)
            last_cmd = max(t for t in cmd_t if t <= t_cut + (0.02 if relay is None else 0.0))
            _wait(lambda: len(log_transitions(sim_log.read_text()[skip:])) == 4, 3.0)
            time.sleep(0.2)                                  # the states up to SAFE
            tr = log_transitions(sim_log.read_text()[skip:])
            if relay is None:
                os.kill(procs[0].pid, signal.SIGCONT)
        if len(tr) != 4:
            raise RuntimeError(f"not every robot side stopped: {tr}")
        out = {f"robot{r}_{to.lower()}_ms": (tr[(r, to)] - last_cmd) * 1e3
               for r in (1, 2) for to in ("STOPPING", "SAFE")}
        for r in (1, 2):
            out[f"robot{r}_descent_m_s"] = peak_descent_m_s(states[r], t_cut - 0.05,
                                                            tr[(r, "SAFE")] + 0.02)
        return out
    finally:
        stop_processes(procs)
        if relay is not None:
            relay.close()


def run_bench_cut(args: argparse.Namespace) -> dict:
    if not 1 <= args.trials <= 20:
        raise ValueError(f"--trials must be in [1, 20]; got {args.trials}")
    trials = []
    with tempfile.TemporaryDirectory(prefix="tandem-bench-cut-") as tmp:
        keys.init_keys(tmp, [PAIR])
        attempts = 0
        while len(trials) < args.trials:
            attempts += 1
            try:
                t = _trial(Path(tmp), args.walk_s, args.method, args.physics)
            except StoppedBeforeCut as exc:
                print(f"attempt {attempts}: the pair stopped before the cut, repeated: {exc}",
                      flush=True)
                if attempts >= 2 * args.trials:
                    raise
                continue
            trials.append(t)
            k = len(trials) - 1
            print(f"cut {k + 1} ({args.method}, {args.physics}): last command → STOPPING "
                  f"{max(t['robot1_stopping_ms'], t['robot2_stopping_ms']):.0f} ms, → SAFE "
                  f"{t['robot1_safe_ms']:.0f} / {t['robot2_safe_ms']:.0f} ms (robot 1 / 2); "
                  f"peak swing-sole descent {t['robot1_descent_m_s']:.3f} / "
                  f"{t['robot2_descent_m_s']:.3f} m/s", flush=True)
    safe = [max(t["robot1_safe_ms"], t["robot2_safe_ms"]) for t in trials]
    descent = max(max(t["robot1_descent_m_s"], t["robot2_descent_m_s"]) for t in trials)
    report = {"method": args.method, "physics": args.physics, "trials": trials,
              "repeated": attempts - len(trials),
              "safe_ms_median": float(np.median(safe)), "safe_ms_max": float(max(safe)),
              "descent_m_s_max": descent, "targets": {"safe<=200ms": max(safe) <= 200.0}}
    h, v = apex_stop_descent_m_s()
    report["apex_stop"] = {"height_m": h, "descent_m_s": v}
    print(f"worst case in-process (braced at the apex, {h * 1e3:.0f} mm, stopped 50 ms later, "
          f"83 Hz): peak swing-sole descent {v:.3f} m/s")
    print(f"SAFE after the last command: median {report['safe_ms_median']:.0f} ms, "
          f"max {report['safe_ms_max']:.0f} ms (budget 200 ms); peak swing-sole descent "
          f"{descent:.3f} m/s")
    return report
