"""``tandem bench console``: the walking pair with and without browsers on the console (issue:
drawing must never delay the control loop, and an operator's browser must not halt the pair).

Starts `tandem serve` (console as its own process) and `tandem sim` on loopback and walks the
pair; phase 1 has no browser, phase 2 has ``--pages`` headless Chromium pages open on the
console (``--pages 0``: phase 1 only); ``--physics mujoco`` runs the simulator on the
rigid-body physics (`tandem sim --physics mujoco`). Each phase reports (``--json``): halts
(server entering HALTED/ESTOP, with reasons — the bench then resumes and walks on, as an
operator would), robot-side safe-stops, the server's
tick p50 / p99 (its own rolling statistics), console scene updates per second (WebSocket
messages each page received), CPU per process (server, simulator, console, browser: % of one
core and CPU seconds, from /proc) and the load averages at the phase's start and end.
``--tuning``: meanwhile the bench moves the K_eq, Q_d and m0 sliders' values as a dragging
operator would, a ``Params`` message every :data:`TUNING_PERIOD_S` (each one a model rebuild on
the server), and reports how many it sent.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from robots.wire import schemas, topics
from server.net import transport

CHROMIUM_ARGS = ["--no-sandbox", "--headless=new", "--disable-gpu",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]
WALK_VELOCITY = (0.03, 0.0, 0.0)
TUNING_PERIOD_S = 0.2          # a slider dragged: a value every 0.2 s
# the values a drag of the K_eq (K1 = K2), Q_d and m0 sliders passes through, around the defaults
TUNING_STEPS = ({"k1_n_per_m": 110.0, "k2_n_per_m": 110.0}, {"q_d": 2e-4},
                {"m0_kg": 1.1, "m0_from_estimate": 0.0}, {"k1_n_per_m": 100.0, "k2_n_per_m": 100.0},
                {"q_d": 1e-4}, {"m0_kg": 1.0})
# animation frames the page renders in 3 s (viser renders a frame per requestAnimationFrame)
FRAME_RATE_JS = """() => new Promise(done => { let n = 0; const t0 = performance.now();
  const f = () => { n += 1; if (performance.now() - t0 < 3000) requestAnimationFrame(f);
                    else done(n / ((performance.now() - t0) / 1000)); };
  requestAnimationFrame(f); })"""
CLK_TCK = os.sysconf("SC_CLK_TCK")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seconds", type=float, default=20.0, help="per phase")
    p.add_argument("--pages", type=int, default=2,
                   help="browser pages in phase 2 (0: phase 1 only, no browser)")
    p.add_argument("--physics", choices=("kinematic", "mujoco"), default="kinematic",
                   help="the simulator's plant (`tandem sim --physics`)")
    p.add_argument("--cpus", default=None, metavar="LIST",
                   help="`--cpus` of the server and the simulator (e.g. 0, off the browser's "
                        "CPU: tests/nice_chromium.sh runs it on the last one)")
    p.add_argument("--chromium", default="/usr/bin/chromium",
                   help="browser binary (the tests use tests/nice_chromium.sh)")
    p.add_argument("--tuning", action="store_true",
                   help="move the K_eq, Q_d and m0 values at slider rate during each phase")


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# --- CPU from /proc ------------------------------------------------------------------------------
def _proc_table() -> dict[int, tuple[int, float]]:
    """pid -> (parent pid, CPU seconds used) for every process."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[int(d.name)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / CLK_TCK)
    return out


def _tree_cpu_s(table: dict[int, tuple[int, float]], root: int, exclude: set[int]) -> float:
    """CPU seconds of ``root`` and its descendants, not descending into ``exclude``."""
    children: dict[int, list[int]] = {}
    for pid, (ppid, _) in table.items():
        children.setdefault(ppid, []).append(pid)
    total, stack = 0.0, [root]
    while stack:
        pid = stack.pop()
        if pid in exclude or pid not in table:
            continue
        total += table[pid][1]
        stack += children.get(pid, [])
    return total


class CpuMeter:
    """CPU per named process tree between :meth:`start` and :meth:`stop` (% of one core)."""

    def __init__(self, roots: dict[str, int]) -> None:
        self.roots = roots
        self._t0 = 0.0
        self._c0: dict[str, float] = {}
        self.seconds: dict[str, float] = {}

    def _sample(self) -> dict[str, float]:
        table = _proc_table()
        pids = set(self.roots.values())
        return {name: _tree_cpu_s(table, pid, pids - {pid}) for name, pid in self.roots.items()}

    def start(self) -> None:
        self._t0, self._c0 = time.monotonic(), self._sample()

    def stop(self) -> dict[str, float]:
        """% of one core per process tree since :meth:`start` (the CPU seconds themselves in
        :attr:`seconds`: less sensitive to a shared machine's load than the %)."""
        dt, c1 = time.monotonic() - self._t0, self._sample()
        self.seconds = {name: round(c1[name] - self._c0.get(name, 0.0), 2) for name in self.roots}
        return {name: round(100.0 * s / dt, 1) for name, s in self.seconds.items()}


def _console_pid(server_pid: int) -> int | None:
    table = _proc_table()
    for pid, (ppid, _) in table.items():
        if ppid == server_pid:
            try:
                if b"console" in Path(f"/proc/{pid}/cmdline").read_bytes():
                    return pid
            except OSError:
                pass
    return None


# --- one phase --------------------------------------------------------------------------------
class Observer:
    """Counts halts and safe-stops and keeps the server's tick statistics; resumes a halted
    pair (EStop release, then the walking goal again) like an operator would."""

    def __init__(self, node: transport.Node, pair: str, tuning: bool = False) -> None:
        self.node, self.pair, self.tuning = node, pair, tuning
        self.params_sent = 0
        self._lock = threading.Lock()
        self.state = ""
        self.reset()
        node.subscribe(topics.status_key(pair), "status", self._status)
        for r in (1, 2):
            node.subscribe(topics.state_key(pair, r), "state", self._state, expect_robot=r)
        node.subscribe(topics.diag_key(pair), "diag", self._diag)
        self._seq = 10

    def reset(self) -> None:
        with self._lock:
            self.states: list[str] = []
            self.tick_p99_s: list[float] = []
            self.tick_p50_s: list[float] = []
            self.overruns: list[int] = []
            self.halts: list[str] = []
            self.safe_stops: list[str] = []
            self._safety: dict[int, str] = {}

    def _status(self, m: schemas.ServerStatus) -> None:
        with self._lock:
            if m.state in ("HALTED", "ESTOP") and self.state not in ("HALTED", "ESTOP"):
                self.halts.append(f"{m.state}: {m.message}")
            self.state = m.state
            self.states.append(m.state)
            self.tick_p99_s.append(m.tick_p99_s)
            self.overruns.append(m.overruns)

    def _state(self, m: schemas.RobotState) -> None:
        with self._lock:
            before = self._safety.get(m.robot)
            if m.safety in ("SAFE", "STOPPING") and before not in (None, "SAFE", "STOPPING"):
                self.safe_stops.append(f"robot {m.robot}: {m.stop_reason or m.safety}")
            self._safety[m.robot] = m.safety

    def _diag(self, m: schemas.Diag) -> None:
        if not m.robots:              # a halted server's Diag: no controller tick
            return
        with self._lock:
            self.tick_p50_s.append(m.tick_s)

    def _publish(self, key: str, msg_type: type, **kw) -> None:
        self._seq += 1
        self.node.publish(key, msg_type(seq=self._seq, stamp_s=time.time(), operator="bench",
                                        **kw))

    def walk(self) -> None:
        self._publish(topics.goal_key(self.pair), schemas.Goal, velocity=WALK_VELOCITY)

    def run(self, seconds: float, sleep=time.sleep) -> None:
        """Keep the pair walking for ``seconds``: a halted pair is resumed and walks on; with
        ``tuning``, a slider value (:data:`TUNING_STEPS`) each :data:`TUNING_PERIOD_S`.
        ``sleep(s)`` waits between checks (a page's wait, so Playwright delivers its events)."""
        end = time.monotonic() + seconds
        resumed_at = 0.0
        while time.monotonic() < end:
            sleep(TUNING_PERIOD_S)
            if self.tuning:
                self._publish(topics.params_key(self.pair), schemas.Params,
                              values=TUNING_STEPS[self.params_sent % len(TUNING_STEPS)])
                self.params_sent += 1
            with self._lock:
                state = self.state
            now = time.monotonic()
            if state in ("HALTED", "ESTOP") and now - resumed_at > 1.0:
                self._publish(topics.estop_key(self.pair), schemas.EStop, engage=False)
                resumed_at = now
            elif state == "RUNNING" and 0 < now - resumed_at < 3.0:
                self.walk()

    def report(self) -> dict:
        with self._lock:
            p99 = np.array(self.tick_p99_s[len(self.tick_p99_s) // 10:] or [np.nan]) * 1e3
            p50 = np.array(self.tick_p50_s[len(self.tick_p50_s) // 10:] or [np.nan]) * 1e3
            running = sum(s == "RUNNING" for s in self.states) / max(1, len(self.states))
            return {"halts": len(self.halts), "halt_reasons": self.halts[:10],
                    "running_fraction": round(running, 3),
                    "safe_stops": len(self.safe_stops), "safe_stop_reasons": self.safe_stops[:10],
                    "tick_p50_ms": float(np.median(p50)), "tick_p99_ms": float(np.median(p99)),
                    "tick_p99_ms_max": float(np.max(p99)),
                    "overruns_added": int(self.overruns[-1] - self.overruns[0])
                    if self.overruns else -1, "params_sent": self.params_sent}


def _phase(obs: Observer, cpu: CpuMeter, seconds: float, pages: list | None = None,
           frames: list[int] | None = None, opening=None) -> dict:
    """One phase, from ``opening()`` (the pages' opening: a halt then counts) to ``seconds``
    after it; ``frames[i]``: WebSocket messages page i received so far (viser sends one
    message per flushed batch of scene/GUI updates)."""
    obs.reset()
    obs.params_sent = 0
    load0 = os.getloadavg()
    cpu.start()
    if opening is not None:
        opening()
    n0 = sum(frames or [])
    t0 = time.monotonic()
    obs.run(seconds, (lambda s: pages[0].wait_for_timeout(1e3 * s)) if pages else time.sleep)
    out = obs.report()
    out["cpu_percent"] = cpu.stop()
    out["cpu_seconds"] = cpu.seconds
    out["load_average"] = {"start": [round(v, 2) for v in load0],
                           "end": [round(v, 2) for v in os.getloadavg()]}
    if pages and frames is not None:
        out["scene_updates_per_s_per_page"] = round(
            (sum(frames) - n0) / (time.monotonic() - t0) / len(pages), 1)
        out["browser_frames_per_s"] = round(pages[0].evaluate(FRAME_RATE_JS), 1)
    return out


def run_bench_console(args: argparse.Namespace) -> dict:
    pair, zport, wport = f"bench{os.getpid()}", _port(), _port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    endpoint = f"tcp/127.0.0.1:{zport}"
    cpus = ["--cpus", args.cpus] if args.cpus is not None else []
    procs = {"server": subprocess.Popen(
                [sys.executable, "-m", "server.app.cli", "serve", "--pair", pair, "--listen",
                 endpoint, "--console-port", str(wport), "--log-level", "WARNING", *cpus], env=env,
                start_new_session=True),
             "simulator": subprocess.Popen(
                [sys.executable, "-m", "server.app.cli", "sim", "--pair", pair, "--connect",
                 endpoint, "--physics", args.physics, "--log-level", "WARNING", *cpus], env=env,
                start_new_session=True)}
    report: dict = {"seconds_per_phase": args.seconds, "pages": args.pages,
                    "physics": args.physics, "cpus": args.cpus, "tuning": args.tuning}
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))     # stop the children too
    try:
        with transport.Node(pair, "bench", transport.default_config(connect=[endpoint])) as node:
            obs = Observer(node, pair, args.tuning)
            end = time.monotonic() + 60
            while time.monotonic() < end and obs.state != "RUNNING":
                time.sleep(0.2)
            obs.walk()
            time.sleep(2.0)
            roots = {"server": procs["server"].pid, "simulator": procs["simulator"].pid}
            console = _console_pid(procs["server"].pid)
            if console is not None:
                roots["console"] = console
            report["no_browser"] = _phase(obs, CpuMeter(roots), args.seconds)
            if args.pages > 0:
                _browser_phase(args, obs, roots, procs, wport, report)
    finally:
        for proc in procs.values():
            os.killpg(proc.pid, signal.SIGTERM)
        for proc in procs.values():
            proc.wait(timeout=10)
    _print(report)
    return report


def _browser_phase(args: argparse.Namespace, obs: Observer, roots: dict[str, int],
                   procs: dict[str, subprocess.Popen], wport: int, report: dict) -> None:
    """Phase 2: ``--pages`` Chromium pages open on the console."""
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
        pages = [browser.new_page() for _ in range(args.pages)]
        frames = [0] * args.pages
        browser_pid = _browser_pid(procs)
        if browser_pid is not None:
            roots["browser"] = browser_pid

        def opening() -> None:
            for i, page in enumerate(pages):
                page.on("websocket", lambda ws, i=i: ws.on(
                    "framereceived",
                    lambda _f, i=i: frames.__setitem__(i, frames[i] + 1)))
                page.goto(f"http://127.0.0.1:{wport}")
            for page in pages:
                page.get_by_role("button", name="Take control").wait_for(timeout=60000)
        report["with_pages"] = _phase(obs, CpuMeter(roots), args.seconds, pages, frames,
                                      opening)
        browser.close()


def _browser_pid(procs: dict[str, subprocess.Popen]) -> int | None:
    """The top Chromium process Playwright launched under this process (its renderers and
    GPU process are its descendants)."""
    table, me = _proc_table(), os.getpid()

    def chromium(pid: int) -> bool:
        try:
            return b"chrom" in Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            return False

    def under_me(pid: int) -> bool:
        for _ in range(16):
            pid = table.get(pid, (0, 0.0))[0]
            if pid == me:
                return True
            if pid <= 1:
                return False
        return False
    for pid, (ppid, _) in table.items():
        if pid not in {p.pid for p in procs.values()} and chromium(pid) and \
                not chromium(ppid) and under_me(pid):
            return pid
    return None


def _print(report: dict) -> None:
    for name in ("no_browser", "with_pages"):
        r = report.get(name)
        if r is None:
            continue
        label = "no browser" if name == "no_browser" else f"{report['pages']} page(s)"
        print(f"{label:11s} halts {r['halts']} (running {100 * r['running_fraction']:.0f}% of the "
              f"time), safe-stops {r['safe_stops']}, server tick p50 "
              f"{r['tick_p50_ms']:.2f} ms p99 {r['tick_p99_ms']:.2f} ms (max "
              f"{r['tick_p99_ms_max']:.2f}), overruns +{r['overruns_added']}"
              + (f", Params sent {r['params_sent']}" if r["params_sent"] else "")
              + (f", scene {r['scene_updates_per_s_per_page']:.1f} updates/s/page"
                 if "scene_updates_per_s_per_page" in r else ""))
        print(f"{'':11s} CPU % of a core: " + ", ".join(f"{k} {v:.0f}"
                                                      for k, v in r["cpu_percent"].items())
              + " · CPU s: " + ", ".join(f"{k} {v:.1f}" for k, v in r["cpu_seconds"].items())
              + f" · load {r['load_average']['start'][0]:.2f} → "
              f"{r['load_average']['end'][0]:.2f}"
              + (f" · browser {r['browser_frames_per_s']:.0f} frames/s"
                 if "browser_frames_per_s" in r else ""))
        for why in r["halt_reasons"] + r["safe_stop_reasons"]:
            print(f"{'':11s}   {why}")
