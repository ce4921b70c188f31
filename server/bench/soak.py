"""``tandem bench soak --minutes M --pages N --json F``: the pair walking back and forth for a
long time, watched for what a long run wears down.

Starts `tandem serve` (its console a process of its own) and `tandem sim` on loopback, opens
``--pages`` headless Chromium pages on the console, and walks the pair through
:data:`GOALS` (pose goals in the world, one leg every ``--leg-s``), over and over, for
``--minutes``. A halt is counted, released as an operator would and the leg's goal re-sent.
Every ``--sample-s`` it reads, per process (server, simulator, console, browser with its
children): resident memory, open file descriptors and threads, from /proc. Reported
(``--json``): halts (the server's, with reasons), safe-stops (the robot sides'), and per
process the memory at start, maximum and end and its growth after the first minute (or after
the first half of a shorter run), the descriptors' and threads' first, maximum and last, and
robot 1's CoM x range (that the pair went back and forth).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

from robots.wire import schemas, topics
from server.bench.console import CHROMIUM_ARGS, Observer, _browser_pid, _console_pid, _port
from server.net import transport

GOALS = ((0.4, 0.0, 0.0), (0.0, 0.0, 0.0))    # forward 40 cm, then back to the start
PAGE_KB = os.sysconf("SC_PAGE_SIZE") / 1024


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--minutes", type=float, default=60.0, help="how long to walk")
    p.add_argument("--pages", type=int, default=1, help="console pages open (0: none)")
    p.add_argument("--leg-s", type=float, default=20.0,
                   help="seconds per goal of the sequence before the next is sent")
    p.add_argument("--sample-s", type=float, default=5.0, help="seconds between samples")
    p.add_argument("--chromium", default="/usr/bin/chromium", help="browser binary")


def _children(pid: int) -> list[int]:
    """``pid`` and all its descendants."""
    parents: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            parents.setdefault(ppid, []).append(int(d.name))
    out, stack = [], [pid]
    while stack:
        p = stack.pop()
        out.append(p)
        stack += parents.get(p, [])
    return out


def sample(pid: int, tree: bool = False) -> dict[str, float] | None:
    """Resident memory (MB), open descriptors and threads of ``pid`` (with ``tree``: summed
    over it and its descendants); None when it is gone."""
    rss_kb = fds = threads = 0.0
    for p in (_children(pid) if tree else [pid]):
        try:
            rss_kb += int(Path(f"/proc/{p}/statm").read_text().split()[1]) * PAGE_KB
            fds += len(os.listdir(f"/proc/{p}/fd"))
            threads += len(os.listdir(f"/proc/{p}/task"))
        except (OSError, IndexError, ValueError):
            if p == pid:
                return None
    return {"rss_mb": rss_kb / 1024, "fds": fds, "threads": threads}


def summarize(samples: list[tuple[float, dict[str, float]]], warmup_s: float) -> dict:
    """Start, max and end of each quantity over ``samples`` ((t s, sample)), and the memory
    growth from the first sample at or after ``warmup_s`` to the end (%)."""
    if not samples:
        return {}
    values = [s for _, s in samples]
    after = next((s for t, s in samples if t >= warmup_s), values[-1])
    out: dict = {}
    for k in ("rss_mb", "fds", "threads"):
        series = [v[k] for v in values]
        out.update({f"{k}_start": round(series[0], 2), f"{k}_max": round(max(series), 2),
                    f"{k}_end": round(series[-1], 2)})
    out["rss_mb_after_warmup"] = round(after["rss_mb"], 2)
    out["rss_growth_after_warmup_percent"] = round(
        100.0 * (values[-1]["rss_mb"] - after["rss_mb"]) / after["rss_mb"], 2)
    out["fds_growth_after_warmup"] = values[-1]["fds"] - after["fds"]
    out["threads_growth_after_warmup"] = values[-1]["threads"] - after["threads"]
    return out


def run_bench_soak(args: argparse.Namespace) -> dict:
    if not (0 < args.minutes <= 24 * 60) or args.pages < 0 or args.leg_s <= 0 or \
            args.sample_s <= 0:
        raise ValueError("--minutes in (0, 1440], --pages >= 0, --leg-s and --sample-s > 0")
    pair, zport, wport = f"soak{os.getpid()}", _port(), _port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    endpoint = f"tcp/127.0.0.1:{zport}"
    tandem = [sys.executable, "-m", "server.app.cli"]
    procs = {"server": subprocess.Popen(
                [*tandem, "serve", "--pair", pair, "--listen", endpoint, "--console-port",
                 str(wport), "--log-level", "WARNING"], env=env, start_new_session=True),
             "simulator": subprocess.Popen(
                [*tandem, "sim", "--pair", pair, "--connect", endpoint, "--log-level",
                 "WARNING"], env=env, start_new_session=True)}
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))     # stop the children too
    try:
        with transport.Node(pair, "soak", transport.default_config(connect=[endpoint])) as node:
            obs = Observer(node, pair)
            end = time.monotonic() + 120
            while time.monotonic() < end and obs.state != "RUNNING":
                time.sleep(0.2)
            if obs.state != "RUNNING":
                raise RuntimeError("the pair did not start within 120 s")
            _wait_for_console(wport, 120.0)     # a process of its own: sampled once it serves
            if args.pages:
                report = _with_pages(args, obs, procs, wport)
            else:
                report = _soak(args, obs, procs, sleep=time.sleep)
    finally:
        for proc in procs.values():
            os.killpg(proc.pid, signal.SIGTERM)
        for proc in procs.values():
            proc.wait(timeout=10)
    _print(report)
    return report


def _wait_for_console(port: int, timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    while True:
        try:                   # an HTTP request: a bare connect makes its server log a traceback
            urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2.0).close()
            return
        except OSError:
            if time.monotonic() > end:
                raise RuntimeError(f"the console did not serve on port {port} within "
                                   f"{timeout_s:.0f} s") from None
            time.sleep(0.5)


def _with_pages(args, obs, procs, wport) -> dict:
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
        pages = [browser.new_page() for _ in range(args.pages)]
        for page in pages:
            page.goto(f"http://127.0.0.1:{wport}")
        for page in pages:
            page.get_by_role("button", name="Take control").wait_for(timeout=60000)
        report = _soak(args, obs, procs, sleep=lambda s: pages[0].wait_for_timeout(1e3 * s),
                       browser=_browser_pid(procs))
        browser.close()
    return report


def _soak(args, obs: Observer, procs, sleep, browser: int | None = None) -> dict:
    roots = {"server": procs["server"].pid, "simulator": procs["simulator"].pid}
    console = _console_pid(procs["server"].pid)
    if console is not None:
        roots["console"] = console
    if browser is not None:
        roots["browser"] = browser
    series: dict[str, list] = {name: [] for name in roots}
    com_x: list[float] = []                 # robot 1's CoM x: the pair went back and forth
    obs.node.subscribe(topics.state_key(obs.pair, 1), "state",
                       lambda m: m.com_pos_m is not None and com_x.append(m.com_pos_m[0]),
                       expect_robot=1)
    obs.reset()
    t0 = time.monotonic()
    duration = 60.0 * args.minutes
    next_sample, next_leg, leg, resumed_at, resend = t0, t0, -1, 0.0, False
    seq = 1000

    def goal(pose) -> None:
        nonlocal seq
        seq += 1
        obs.node.publish(topics.goal_key(obs.pair), schemas.Goal(
            seq=seq, stamp_s=time.time(), operator="soak", pose=pose))
    while (now := time.monotonic()) - t0 < duration:
        if now >= next_sample:
            for name, pid in roots.items():
                s = sample(pid, tree=name == "browser")
                if s is not None:
                    series[name].append((now - t0, s))
            next_sample += args.sample_s
        state = obs.state
        if state in ("HALTED", "ESTOP") and now - resumed_at > 1.0:
            seq += 1                                   # released as an operator would
            obs.node.publish(topics.estop_key(obs.pair), schemas.EStop(
                seq=seq, stamp_s=time.time(), operator="soak", engage=False))
            resumed_at, resend, next_leg = now, True, now + 1.0
        elif state == "RUNNING" and now >= next_leg:
            if not resend:
                leg += 1
            goal(GOALS[leg % len(GOALS)])               # the next leg, or this one again
            resend, next_leg = False, now + args.leg_s
        sleep(0.2)
    seen = obs.report()
    warmup = min(60.0, duration / 2)
    return {"minutes": args.minutes, "pages": args.pages, "leg_s": args.leg_s,
            "legs": leg + 1, "warmup_s": warmup, "load_average_end": os.getloadavg(),
            "robot1_com_x_m": [round(min(com_x), 3), round(max(com_x), 3)] if com_x else None,
            "halts": seen["halts"], "halt_reasons": seen["halt_reasons"],
            "safe_stops": seen["safe_stops"], "safe_stop_reasons": seen["safe_stop_reasons"],
            "processes": {name: summarize(s, warmup) for name, s in series.items()}}


def _print(r: dict) -> None:
    print(f"soak {r['minutes']:g} min, {r['pages']} page(s), {r['legs']} legs: halts "
          f"{r['halts']}, safe-stops {r['safe_stops']}, robot 1 CoM x "
          f"{r['robot1_com_x_m']} m")
    for why in r["halt_reasons"] + r["safe_stop_reasons"]:
        print(f"  {why}")
    for name, s in r["processes"].items():
        if s:
            print(f"  {name:9s} RSS {s['rss_mb_start']:.0f}/{s['rss_mb_max']:.0f}/"
                  f"{s['rss_mb_end']:.0f} MB (start/max/end; "
                  f"{s['rss_growth_after_warmup_percent']:+.1f} % after {r['warmup_s']:.0f} s), "
                  f"fds {s['fds_start']:.0f}/{s['fds_max']:.0f}/{s['fds_end']:.0f}, threads "
                  f"{s['threads_start']:.0f}/{s['threads_max']:.0f}/{s['threads_end']:.0f}")
