"""``tandem bench console``: the server's control tick with and without two browsers on the
console (issue: drawing must never delay the control loop).

Starts `tandem serve` (console as its own process) and `tandem sim` on loopback, walks the
pair, reads the server's own tick statistics from its status topic for ``--seconds`` with no
browser, then again with two headless Chromium pages open on the console.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np

from server import schemas, transport

CHROMIUM_ARGS = ["--no-sandbox", "--headless=new", "--disable-gpu",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seconds", type=float, default=20.0, help="per phase")
    p.add_argument("--chromium", default="/usr/bin/chromium",
                   help="browser binary (the tests use tests/nice_chromium.sh)")


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _phase(node: transport.Node, pair: str, seconds: float) -> dict[str, float]:
    ticks: list[float] = []
    periods: list[float] = []
    states: list[str] = []
    overruns: list[int] = []

    def on_status(m: schemas.ServerStatus) -> None:
        ticks.append(m.tick_p99_s)
        periods.append(m.period_s)
        states.append(m.state)
        overruns.append(m.overruns)
    node.subscribe(transport.status_key(pair), "status", on_status)
    time.sleep(seconds)
    t = np.array(ticks[len(ticks) // 10:]) * 1e3      # the server's rolling 10 s window
    return {"tick_p99_ms_median": float(np.median(t)), "tick_p99_ms_max": float(t.max()),
            "period_ms_mean": float(np.mean(periods) * 1e3),
            "overruns_added": int(overruns[-1] - overruns[0]) if overruns else -1,
            "halted": any(s != "RUNNING" for s in states)}


def run_bench_console(args: argparse.Namespace) -> dict:
    from playwright.sync_api import sync_playwright
    pair, zport, wport = f"bench{os.getpid()}", _port(), _port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    endpoint = f"tcp/127.0.0.1:{zport}"
    procs = [subprocess.Popen([sys.executable, "-m", "server.cli", "serve", "--pair", pair,
                               "--listen", endpoint, "--console-port", str(wport),
                               "--log-level", "WARNING"], env=env, start_new_session=True),
             subprocess.Popen([sys.executable, "-m", "server.cli", "sim", "--pair", pair,
                               "--connect", endpoint, "--log-level", "WARNING"], env=env,
                              start_new_session=True)]
    report: dict = {"seconds_per_phase": args.seconds}
    try:
        with transport.Node(pair, "bench", transport.default_config(connect=[endpoint])) as node:
            status = node.latest(transport.status_key(pair), "status")
            end = time.monotonic() + 60
            while time.monotonic() < end and not (
                    (s := status.get()) is not None and s[0].state == "RUNNING"):
                time.sleep(0.2)
            node.publish(transport.goal_key(pair), schemas.Goal(
                seq=1, stamp_s=time.time(), operator="bench", velocity=(0.03, 0.0, 0.0)))
            time.sleep(2.0)
            report["no_browser"] = _phase(node, pair, args.seconds)
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
                pages = [browser.new_page() for _ in range(2)]
                for page in pages:
                    page.goto(f"http://127.0.0.1:{wport}")
                time.sleep(3.0)
                report["two_browsers"] = _phase(node, pair, args.seconds)
                browser.close()
    finally:
        for proc in procs:
            os.killpg(proc.pid, signal.SIGTERM)
        for proc in procs:
            proc.wait(timeout=10)
    a, b = report["no_browser"], report["two_browsers"]
    report["ratio_tick_p99"] = b["tick_p99_ms_median"] / a["tick_p99_ms_median"]
    for name, r in (("no browser", a), ("two browsers", b)):
        print(f"{name:13s} server tick p99 {r['tick_p99_ms_median']:.2f} ms (max {r['tick_p99_ms_max']:.2f})"
              f", period {r['period_ms_mean']:.2f} ms, overruns +{r['overruns_added']}"
              f"{', HALTED' if r['halted'] else ''}")
    print(f"ratio with/without browsers: ×{report['ratio_tick_p99']:.2f}")
    return report
