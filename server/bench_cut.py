"""``tandem bench cut``: how soon the robot sides are SAFE when the link goes silent mid-walk.

A secured deployment on 127.0.0.1 (``tandem router --secure``, ``serve --headless``, ``sim``,
keys made for the run) walks; then the router is SIGSTOPped: a cut link as the robot sides see
it (no FIN, no liveliness change before the 500 ms lease: only the command deadline can stop
them). A client with the recorder's identity timestamps every command the router delivered;
the simulator's log gives each robot's STOPPING and SAFE times. Reported per trial: ms from
the last delivered command to STOPPING and to SAFE (the budget: SAFE ≤ 200 ms).
"""

from __future__ import annotations

import argparse
import datetime
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from server import keys, schemas, transport
from server.bench_transport import _free_port
from server.cmd_run import stop_processes

PAIR = "cut"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--trials", type=int, default=3, help="cuts, each on a fresh deployment")
    p.add_argument("--walk-s", type=float, default=1.5, help="walking time before the cut (s)")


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


def _trial(tmp: Path, walk_s: float) -> dict[str, float]:
    ep = f"tls/127.0.0.1:{_free_port()}"
    sec = ["--secure", str(tmp)]
    cli = [sys.executable, "-m", "server.cli"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    sim_log = tmp / "sim.log"
    specs = [["router", "--pair", PAIR, "--listen", ep, "--log-level", "WARNING"],
             ["serve", "--headless", "--pair", PAIR, "--connect", ep, "--log-level", "WARNING"],
             ["sim", "--pair", PAIR, "--connect", ep]]
    procs = [subprocess.Popen(cli + s + sec, env=env, stderr=subprocess.STDOUT,
                              stdout=(sim_log.open("w") if s[0] == "sim" else subprocess.DEVNULL))
             for s in specs]
    try:
        def client(role: str, name: str) -> transport.Node:
            cfg = transport.default_config(connect=ep, mode="client",
                                           identity=keys.Identity.of(tmp, PAIR, role))
            return transport.Node(PAIR, name, cfg)
        with client("console", "console-bench") as console, \
                client("recorder", "recorder-bench") as rec:
            cmd_t: list[float] = []
            states: dict[int, list[schemas.RobotState]] = {1: [], 2: []}
            for r in (1, 2):
                rec.session.declare_subscriber(transport.cmd_key(PAIR, r),
                                               lambda s: cmd_t.append(time.time()))
                rec.subscribe(transport.state_key(PAIR, r), "state", states[r].append)
            if not _wait(lambda: all(states[r] and states[r][-1].safety in ("IDLE", "WALKING")
                                     for r in (1, 2)), 120.0):
                raise RuntimeError(f"the pair never came up:\n{sim_log.read_text()[-2000:]}")
            console.publish(transport.goal_key(PAIR), schemas.Goal(
                seq=1, stamp_s=time.time(), operator="bench", velocity=(0.03, 0.0, 0.0)))
            if not _wait(lambda: all(states[r][-1].safety == "WALKING" for r in (1, 2)), 20.0):
                raise RuntimeError("the pair never walked")
            time.sleep(walk_s)
            skip = len(sim_log.read_text())
            os.kill(procs[0].pid, signal.SIGSTOP)            # the cut
            time.sleep(0.02)
            last_cmd = cmd_t[-1]
            time.sleep(1.0)
            tr = log_transitions(sim_log.read_text()[skip:])
            os.kill(procs[0].pid, signal.SIGCONT)
        if len(tr) != 4:
            raise RuntimeError(f"not every robot side stopped: {tr}")
        return {f"robot{r}_{to.lower()}_ms": (tr[(r, to)] - last_cmd) * 1e3
                for r in (1, 2) for to in ("STOPPING", "SAFE")}
    finally:
        stop_processes(procs)


def run_bench_cut(args: argparse.Namespace) -> dict:
    if not 1 <= args.trials <= 20:
        raise ValueError(f"--trials must be in [1, 20]; got {args.trials}")
    trials = []
    with tempfile.TemporaryDirectory(prefix="tandem-bench-cut-") as tmp:
        keys.init_keys(tmp, [PAIR])
        for k in range(args.trials):
            t = _trial(Path(tmp), args.walk_s)
            trials.append(t)
            print(f"cut {k + 1}: last command → STOPPING "
                  f"{max(t['robot1_stopping_ms'], t['robot2_stopping_ms']):.0f} ms, → SAFE "
                  f"{t['robot1_safe_ms']:.0f} / {t['robot2_safe_ms']:.0f} ms (robot 1 / 2)",
                  flush=True)
    safe = [max(t["robot1_safe_ms"], t["robot2_safe_ms"]) for t in trials]
    report = {"trials": trials, "safe_ms_median": float(np.median(safe)),
              "safe_ms_max": float(max(safe)), "targets": {"safe<=200ms": max(safe) <= 200.0}}
    print(f"SAFE after the last command: median {report['safe_ms_median']:.0f} ms, "
          f"max {report['safe_ms_max']:.0f} ms (budget 200 ms)")
    return report
