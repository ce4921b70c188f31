"""End to end: a real ``tandem serve`` (with its console) and ``tandem sim`` as subprocesses on
loopback Zenoh, driven from headless Chromium. Observations are made on the Zenoh topics with
an independent session, never in the page alone.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from console_harness import free_port
from console_page import CHROMIUM_ARGS, field, text_field
from e2e_probe import PeakLateral, lateral_m, position, rendered_hands

from robots.wire import topics
from server.net import transport
from server.pair.setup import Setup

ROOT = Path(__file__).resolve().parents[1]
TANDEM = [sys.executable, "-m", "server.app.cli"]
PAIR = "e2e"


LOGS: dict[str, Path] = {}           # the stack's processes' logs (serve, sim), for failures


def _log_tail(name: str, lines: int = 12) -> str:
    path = LOGS.get(name)
    if path is None or not path.exists():
        return ""
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])


def _debug(page, boxes) -> str:
    d, st = boxes["diag"].get()[0], boxes["status"].get()[0]
    return (f"diag: last {d.last_operator!r} {d.last_command!r} walking={d.walking} "
            f"goal_v={d.goal_velocity} k1={d.params.get('k1_n_per_m')}; status {st.state} "
            f"{st.message!r} rejected={st.rejected}; page: "
            f"{page.get_by_text(re.compile('^(sent|.*NOT SENT)')).all_inner_texts()}\n"
            f"--- tandem sim's log, last lines:\n{_log_tail('sim')}\n"
            f"--- tandem serve's log, last lines:\n{_log_tail('serve')}")


def _http_ok(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=1.0) as resp:
            return resp.status == 200
    except OSError:
        return False


def _ensure_running(page, boxes) -> None:
    """A starved machine (software WebGL on 2 CPUs) can make the server HALT on a stale state;
    leaving HALTED takes an operator action, as on the real pair."""
    if boxes["status"].get()[0].state != "RUNNING":
        resume = page.get_by_role("button", name="Release E-STOP / resume")
        _wait(lambda: boxes["status"].get()[0].state == "RUNNING" or resume.is_enabled(), 10.0,
              "RUNNING or resume enabled")
        if boxes["status"].get()[0].state != "RUNNING":
            resume.click()
        _wait(lambda: boxes["status"].get()[0].state == "RUNNING", 10.0, "RUNNING again")


def _wait(pred, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        out = pred()
        if out:
            return out
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")

# The server and the simulator off the last CPU, where tests/nice_chromium.sh runs the browser:
# a page's fresh-memory faults stall the virtual CPU they happen on (docs/console.md, `--cpus`).
_N_CPUS = len(os.sched_getaffinity(0))
REAL_TIME_CPUS = ["--cpus", f"0-{_N_CPUS - 2}"] if _N_CPUS >= 2 else []


@pytest.fixture(scope="module")
def stack(nice_chromium, tmp_path_factory):
    zport, cport = free_port(), free_port()
    log_dir = tmp_path_factory.mktemp("e2e_logs")
    LOGS.update(serve=log_dir / "serve.log", sim=log_dir / "sim.log")
    logs = {name: path.open("w") for name, path in LOGS.items()}
    endpoint = f"tcp/127.0.0.1:{zport}"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    procs = []
    try:
        procs.append(subprocess.Popen(
            TANDEM + ["serve", "--pair", PAIR, "--listen", endpoint, "--console-port", str(cport),
                      *REAL_TIME_CPUS],
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=logs["serve"]))
        procs.append(subprocess.Popen(
            TANDEM + ["sim", "--pair", PAIR, "--connect", endpoint, *REAL_TIME_CPUS],
            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=logs["sim"]))
        with transport.Node(PAIR, "probe", transport.default_config(connect=endpoint)) as node:
            boxes = {
                "state1": node.latest(topics.state_key(PAIR, 1), "state", expect_robot=1),
                "state2": node.latest(topics.state_key(PAIR, 2), "state", expect_robot=2),
                "status": node.latest(topics.status_key(PAIR), "status"),
                "diag": node.latest(topics.diag_key(PAIR), "diag"),
            }
            _wait(lambda: all(b.get() for b in boxes.values())
                  and boxes["status"].get()[0].state == "RUNNING", 30.0, "a running pair")
            url = f"http://127.0.0.1:{cport}"
            try:    # the console is a niced child of the server: slow to start beside other jobs
                _wait(lambda: _http_ok(url), 60.0, "the console's web server")
            except AssertionError as exc:
                raise AssertionError(f"{exc}\n--- tandem serve's log:\n{_log_tail('serve', 40)}") \
                    from None
            yield url, boxes
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for f in logs.values():
            f.close()


@pytest.fixture(scope="module")
def page(stack, nice_chromium):
    from playwright.sync_api import sync_playwright
    url, _ = stack
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=nice_chromium, args=CHROMIUM_ARGS)
        try:
            pg = browser.new_page(viewport={"width": 1100, "height": 700})
            pg.goto(url)
            pg.get_by_role("button", name="Take control").wait_for(timeout=30000)
            pg.get_by_role("button", name="Take control").click()
            pg.get_by_text("In control").wait_for(timeout=10000)
            yield pg
        finally:
            browser.close()


def test_forward_moves_both_robots_together(page, stack) -> None:
    _, boxes = stack
    failures = []
    for _attempt in range(3):
        _ensure_running(page, boxes)
        start = [position(boxes["state1"]), position(boxes["state2"])]
        assert None not in start
        page.get_by_role("button", name="Forward").click()
        try:
            _wait(lambda: position(boxes["state1"])[0] - start[0][0] > 0.03
                  and position(boxes["state2"])[0] - start[1][0] > 0.03, 15.0,
                  "both robots to advance 3 cm")
            break
        except AssertionError as exc:
            failures.append(f"{exc}; {_debug(page, boxes)}")
            if boxes["status"].get()[0].state == "RUNNING":
                raise AssertionError(failures[-1]) from None
    else:
        raise AssertionError(" | ".join(failures))
    now = [position(boxes["state1"]), position(boxes["state2"])]
    d1, d2 = now[0][0] - start[0][0], now[1][0] - start[1][0]
    assert abs(d1 - d2) < 0.03, (d1, d2)
    page.get_by_role("button", name="Stop", exact=True).click()


def test_keq_slider_changes_the_server_parameter(page, stack) -> None:
    _, boxes = stack
    _ensure_running(page, boxes)
    box = field(page, "K_eq [N/m] (sets K1 = K2 = 2 K_eq)")
    box.fill("60")
    box.press("Enter")
    # sent once the console's prediction walk (server/console/prediction.py, a few seconds of
    # the kinematic pair in the console's niced process) has run: slow beside other jobs
    try:
        _wait(lambda: boxes["diag"].get()[0].params.get("k1_n_per_m") == 120.0
              and abs(boxes["diag"].get()[0].k_eq_n_per_m - 60.0) < 1e-6, 30.0,
              "Diag.params k1 = 120 N/m and K_eq = 60 N/m")
    except AssertionError as exc:
        raise AssertionError(f"{exc}; {_debug(page, boxes)}") from None
    # one truth: the tuning panel's pole (its own computation) is the server's Diag value
    pole = f"{boxes['diag'].get()[0].dominant_pole_abs:.5f}"
    page.get_by_text(re.compile(rf"dominant pole \|λ\| = {pole}")).wait_for(timeout=10000)
    page.get_by_text(re.compile(rf"Server runs:.*\|λ\| {pole}")).wait_for(timeout=10000)


def test_estop_halts_the_pair(page, stack) -> None:
    """A click on E-STOP puts the server in ESTOP (or HALTED); the page shows it latched and
    the next action."""
    _, boxes = stack
    _ensure_running(page, boxes)
    page.get_by_role("button", name="E-STOP", exact=True).click()
    _wait(lambda: (lambda m: m if m.state in ("ESTOP", "HALTED") else None)(
        boxes["status"].get()[0]), 5.0, "status ESTOP/HALTED")
    page.get_by_text(re.compile(r"Server: (ESTOP|HALTED)")).wait_for(timeout=5000)
    page.get_by_role("button", name="E-STOP LATCHED").wait_for(timeout=5000)
    page.get_by_text(re.compile(r"Next:.*Release E-STOP / resume")).wait_for(timeout=5000)


def test_release_after_estop_leaves_the_pair_standing(page, stack) -> None:
    """Walking, E-STOP: the motion buttons grey out and a motion hotkey is refused on the page;
    *Release E-STOP / resume* brings the pair back RUNNING and standing; it walks again only
    on a Forward pressed after the release."""
    _, boxes = stack
    _ensure_running(page, boxes)
    forward = page.get_by_role("button", name="Forward")
    forward.click()
    _wait(lambda: boxes["diag"].get()[0].walking, 10.0, "walking")
    page.get_by_role("button", name="E-STOP", exact=True).click()
    _wait(lambda: boxes["status"].get()[0].state in ("ESTOP", "HALTED"), 5.0, "ESTOP")
    _wait(forward.is_disabled, 5.0, "Forward greyed while latched")
    assert page.get_by_role("button", name="Start walking to goal").is_disabled()
    page.keyboard.press("ArrowUp")                  # Forward's hotkey: refused, with the reason
    page.get_by_text(re.compile(r"NOT SENT.*refused.*release it")).wait_for(timeout=5000)
    page.get_by_role("button", name="Release E-STOP / resume").click()
    _wait(lambda: boxes["status"].get()[0].state == "RUNNING", 10.0, "RUNNING after release")
    start = [position(boxes["state1"]), position(boxes["state2"])]
    safety = set()
    end = time.monotonic() + 2.0
    while time.monotonic() < end:             # no step: neither robot side ever WALKING
        safety |= {boxes[f"state{r}"].get()[0].safety for r in (1, 2)}
        assert not boxes["diag"].get()[0].walking, _debug(page, boxes)
        time.sleep(0.02)
    now = [position(boxes["state1"]), position(boxes["state2"])]
    assert safety <= {"IDLE", "STANDING"}, safety
    # standing where the stop left the feet (one came down mid-step), the CoMs may move over
    # the middle of both feet (half a step across and along, at most), but no robot walks off
    gait = Setup().planner_params().gait
    reach = math.hypot(0.5 * gait.step_width_m, 0.5 * gait.step_length_m) + 0.01
    assert all(math.dist(n, s0) < reach for n, s0 in zip(now, start)), (start, now, reach)
    _wait(forward.is_enabled, 5.0, "Forward enabled after the release")
    forward.click()
    _wait(lambda: position(boxes["state1"])[0] - now[0][0] > 0.03, 15.0,
          f"a walk on Forward after the release ({_debug(page, boxes)})")
    page.get_by_role("button", name="Stop", exact=True).click()


def test_slip_across_from_the_console_is_corrected(page, stack) -> None:
    """Standing, *Slip direction* across, *Slip robot 2* (2 cm): the pair sees it (slips
    detected rises, on the page too; the banner says so) and robot 2 comes back in line with
    robot 1, within 5 mm of its heading, the FSM nominal (issue 24 items 6, 8)."""
    _, boxes = stack
    _ensure_running(page, boxes)
    page.get_by_role("button", name="Stop", exact=True).click()
    _wait(lambda: not boxes["diag"].get()[0].walking, 15.0, "standing")
    time.sleep(1.0)
    assert abs(lateral_m(boxes)) <= 0.005, lateral_m(boxes)
    slips0 = boxes["diag"].get()[0].slips_detected
    text_field(page, "Slip direction").click()
    page.get_by_role("option", name="across").click()
    _wait(lambda: text_field(page, "Slip direction").input_value() == "across", 5.0,
          "the dropdown showing across")
    time.sleep(1.0)                     # the choice reaches the console before the click
    with PeakLateral(boxes) as peak:
        page.get_by_role("button", name="Slip robot 2").click()
        try:
            # 15 s: in one suite run beside the other worker the simulator had logged nothing
            # of the slip 5 s after the console sent it (its log is in the message)
            _wait(lambda: peak.peak_m >= 0.015, 15.0, "the slip across the axis")
        except AssertionError as exc:
            raise AssertionError(f"{exc} (peak {peak.peak_m * 1e3:.1f} mm); "
                                 f"{_debug(page, boxes)}") from None
    _wait(lambda: boxes["diag"].get()[0].slips_detected > slips0, 3.0, "the slip detected")
    # the banner first (it shows for SLIPS_RECENT_S), then the count (it stays) past the one
    # before; 15 s: with the other worker's tests beside it the page took more than 5 s to show
    # the count the server had (two suite runs of 2026-12-25)
    page.get_by_text(re.compile("slips detected rising")).first.wait_for(timeout=15000)

    def shown() -> list[int]:
        return [int(n) for n in re.findall(r"slips detected (\d+)", page.inner_text("body"))]
    try:
        _wait(lambda: any(n > slips0 for n in shown()), 15.0, "the page's count")
    except AssertionError as exc:
        raise AssertionError(f"{exc}: the page shows {shown()}, the server "
                             f"{boxes['diag'].get()[0].slips_detected}, before {slips0}") from None

    seen: list[tuple[float, int, bool]] = []        # (lateral m, FSM state, walking) per poll

    def in_line() -> bool:
        d = boxes["diag"].get()[0]
        seen.append((lateral_m(boxes), d.fsm_state, d.walking))
        return abs(seen[-1][0]) <= 0.005 and d.fsm_state == 1 and not d.walking
    try:
        _wait(in_line, 10.0, "robot 2 back in line")
    except AssertionError as exc:
        trace = sorted({(round(la * 1e3, 1), s, w) for la, s, w in seen[-200:]})
        raise AssertionError(f"{exc}: last (lateral mm, FSM, walking) {seen[-1]}, lately seen "
                             f"{trace[:20]}; {_debug(page, boxes)}") from None
    end = time.monotonic() + 1.0
    while time.monotonic() < end:            # and it stays there
        assert abs(lateral_m(boxes)) <= 0.005, lateral_m(boxes)
        time.sleep(0.05)
    assert boxes["status"].get()[0].state == "RUNNING"


def _hands_at_the_table_ends(shot: bytes) -> tuple[int, int]:
    """(table pixels, robot pixels touching its ends) in a screenshot: the table's brown and the
    robots' meshes (robot 1 blue, robot 2 pink; server.console.scene's colours, shaded), the
    robot pixels counted within 6 px of the table's outer sixths, one robot at each end (the
    fewer of the two ends' counts)."""
    from io import BytesIO

    from matplotlib.image import imread
    rgb = (imread(BytesIO(shot), format="png")[..., :3] * 255).astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    table = (g - b > 25) & (r - g > 15) & (r - g < 75) & (r > 60)
    blue = (b - r > 40) & (g - r > 15) & (r > 60)
    pink = (r - g > 70) & (abs(g - b) < 35) & (r > 150)
    ys, xs = np.nonzero(table)
    if len(xs) == 0:
        return 0, 0
    lo, hi = np.percentile(xs, 1), np.percentile(xs, 99)

    def near(end: np.ndarray) -> np.ndarray:
        grown = np.zeros_like(table)
        for dy in range(-6, 7, 2):
            for dx in range(-6, 7, 2):
                grown[np.clip(ys[end] + dy, 0, table.shape[0] - 1),
                      np.clip(xs[end] + dx, 0, table.shape[1] - 1)] = True
        return grown
    left, right = near(xs < lo + (hi - lo) / 6), near(xs > hi - (hi - lo) / 6)
    count = lambda m, c: int((m & c).sum())           # noqa: E731
    return int(table.sum()), max(min(count(left, blue), count(right, pink)),
                                 min(count(left, pink), count(right, blue)))


def test_reset_after_walking_keeps_the_hands_on_the_table(page, stack) -> None:
    """Walk, then *Reset simulation* from the console: the robots' hands, as the console draws
    them, are where they were at the start (holding the table's ends: the same distance apart,
    the same height), and a screenshot of the scene shows the table with one robot's mesh at
    each of its ends (issue 24 items 2, 8)."""
    _, boxes = stack
    _ensure_running(page, boxes)
    page.get_by_role("button", name="Reset simulation").click()     # the start, as a reference
    _ensure_running(page, boxes)
    _wait(lambda: not boxes["diag"].get()[0].walking, 10.0, "standing")
    time.sleep(2.0)
    h0 = rendered_hands(boxes)
    page.get_by_role("button", name="Forward").click()
    _wait(lambda: boxes["diag"].get()[0].walking, 10.0, "walking")
    time.sleep(4.0)
    page.get_by_role("button", name="Reset simulation").click()
    time.sleep(1.0)
    _ensure_running(page, boxes)
    _wait(lambda: not boxes["diag"].get()[0].walking, 20.0, "standing after the reset")
    time.sleep(2.0)
    h = rendered_hands(boxes)
    span0, span = np.linalg.norm(h0[1] - h0[0]), np.linalg.norm(h[1] - h[0])
    assert abs(span - span0) <= 0.01, (span0, span)            # still holding its ends
    assert all(abs(a[2] - b[2]) <= 0.01 for a, b in zip(h, h0)), (h0, h)
    page.set_viewport_size({"width": 1800, "height": 1000})   # the pair clear of the panels
    try:
        page.get_by_role("button", name="Recentre view").click()
        page.wait_for_timeout(2000)
        shot = page.screenshot(clip={"x": 600, "y": 250, "width": 600, "height": 500})
    finally:
        page.set_viewport_size({"width": 1100, "height": 700})
    n_table, n_touching = _hands_at_the_table_ends(shot)
    assert n_table > 200 and n_touching > 20, (n_table, n_touching)


def test_console_process_runs_below_the_loop(stack) -> None:
    """`tandem serve` raises its own priority; the console it starts must be niced (≥ 10,
    absolute), not back at 0 next to the loop and the simulator."""
    nice = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")
            stat = (d / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if b"server.app.cli" in cmd and PAIR.encode() in cmd and len(cmd) > 3:
            nice[cmd[cmd.index(b"server.app.cli") + 1].decode()] = int(stat[16])
    assert nice.get("console", -99) >= 10, nice
    assert nice["console"] > nice["serve"], nice
