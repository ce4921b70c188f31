"""The operator console in a real headless Chromium against a fake pair on real Zenoh.

:mod:`console_harness` publishes RobotState / ServerStatus / Diag on a loopback Zenoh session
and records what the console publishes; every assertion on a command is made on the Zenoh
topic, not in the page. The browser tests share one browser and one page (module fixtures)
and run in file order.
"""

from __future__ import annotations

import math
import re
import time
import urllib.request
from pathlib import Path

import pytest

import viser
from server import transport
from server.console import Console
from server.console.commands import Commander, ControlArbiter, validate_values
from server.console.gains import assess
from server.console.security import OriginPolicy, check_bind_host

from console_harness import FakePair

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM_ARGS = ["--no-sandbox", "--headless=new", "--disable-gpu",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


# --- no browser ----------------------------------------------------------------------------

def test_origin_policy_same_origin_only() -> None:
    p = OriginPolicy()
    assert p.allows("http://127.0.0.1:8080", "127.0.0.1:8080", 8080)
    assert p.allows("http://localhost:8080", "localhost:8080", 8080)
    assert not p.allows("http://evil.example", "127.0.0.1:8080", 8080)
    assert not p.allows("http://127.0.0.1:3000", "127.0.0.1:8080", 8080)   # another local app
    assert not p.allows("http://evil.example:8080", "evil.example:8080", 8080)   # DNS rebinding
    assert not p.allows(None, "127.0.0.1:8080", 8080)
    proxied = OriginPolicy(extra_origins=("https://console.example.org",))
    assert proxied.allows("https://console.example.org", "console.example.org", 8080)


def test_bind_host_needs_explicit_flag() -> None:
    check_bind_host("127.0.0.1", False)
    with pytest.raises(ValueError, match="console-host"):
        check_bind_host("0.0.0.0", False)
    check_bind_host("0.0.0.0", True)


def test_unstable_settings_are_flagged() -> None:
    assert assess({}).ok
    near = assess({"k1_n_per_m": 159.0, "k2_n_per_m": 159.0})        # K_eq ≈ K_eq* = 79.4
    assert not near.ok and near.valid and near.verdict in ("NEAR CRITICAL", "UNSTABLE")
    unstable = assess({"k1_n_per_m": 140.0, "k2_n_per_m": 140.0, "controller": 0.0})
    assert unstable.verdict == "UNSTABLE"
    assert not assess({"fsm_eps1_m": -0.05}).valid                    # ε2 < ε1 violated
    assert validate_values({"k1_n_per_m": 5.0}) and validate_values({"nope": 1.0})
    assert validate_values({"k1_n_per_m": math.nan})
    assert not validate_values({"k1_n_per_m": 120.0, "horizon_steps": 60.0})


def test_only_the_holder_commands() -> None:
    with FakePair("cmd") as pair, transport.Node(
            "cmd", "console-u", transport.default_config(connect=pair.endpoint)) as node:
        arbiter = ControlArbiter()
        cmd = Commander(node, "console-u", arbiter)
        time.sleep(0.3)
        assert not cmd.velocity(1, 0.05, 0, 0).ok                      # nobody holds control
        arbiter.take(1)
        assert not cmd.velocity(2, 0.05, 0, 0).ok                      # a viewer
        assert cmd.velocity(1, 0.05, 0, 0).ok
        assert cmd.estop(2, True).ok                                   # anyone may stop
        assert not cmd.estop(2, False).ok                              # only the holder resumes
        goal = pair.wait_for("goal")
        assert goal.operator == "console-u.c1" and goal.velocity == (0.05, 0.0, 0.0)
        assert pair.wait_for("estop").operator == "console-u.c2"
        assert len(pair.messages("goal")) == 1


# --- the live console -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def pair():
    with FakePair("tc") as fp:
        yield fp


@pytest.fixture(scope="module")
def console(pair):
    with transport.Node("tc", "console-test", transport.default_config(
            connect=pair.endpoint)) as node:
        c = Console(node, "tc", port=0)
        try:
            c.start()
            yield c
        finally:
            c.close()


@pytest.fixture(scope="module")
def browser(chromium):
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="module")
def page(browser, console):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    try:
        pg = context.new_page()
        pg.goto(console.url)
        pg.get_by_role("button", name="Take control").wait_for(timeout=30000)
        yield pg
    finally:
        context.close()


def field(page, label: str):
    """The text input of the slider/number row labelled ``label`` (exact text)."""
    lab = page.locator("label").filter(has_text=re.compile(f"^{re.escape(label)}$")).first
    fid = lab.get_attribute("for")
    return page.locator(f"xpath=//label[@for='{fid}']/ancestor::div[3]").locator(
        "input[type=text]").first


def client_id(console) -> int:
    ids = list(console.panels)
    assert len(ids) == 1, ids
    return ids[0]


def test_page_connects_and_shows_both_robots(page, console) -> None:
    names = console.scene_node_names()
    for r in (1, 2):
        assert f"/robot{r}" in names
        assert any(n.startswith(f"/robot{r}/") and "torso" in n.lower() for n in names), names
        assert f"/markers{r}/zmp_measured" in names and f"/markers{r}/predicted_zmp" in names
    assert "/table" in names and "/table/load" in names and "/goal_gizmo" in names
    page.get_by_text(re.compile(r"Server: RUNNING")).wait_for(timeout=5000)
    page.get_by_text("robot 1", exact=True).first.wait_for(state="attached", timeout=5000)
    page.get_by_text("robot 2", exact=True).first.wait_for(state="attached", timeout=5000)
    assert page.get_by_role("button", name="Forward").is_disabled()       # not in control yet


def test_forward_publishes_a_velocity_goal(page, console, pair) -> None:
    page.get_by_role("button", name="Take control").click()
    page.get_by_text("In control").wait_for(timeout=5000)
    forward = page.get_by_role("button", name="Forward")
    forward.wait_for(timeout=5000)
    page.wait_for_function("b => !b.disabled", arg=forward.element_handle(), timeout=5000)
    forward.click()
    goal = pair.wait_for("goal", lambda m: m.velocity is not None and m.velocity[0] > 0)
    assert goal.velocity == pytest.approx((0.05, 0.0, 0.0))
    assert goal.operator == f"console-test.c{client_id(console)}"
    page.get_by_text(re.compile(r"velocity \(\+0\.050 m/s")).first.wait_for(timeout=5000)


def test_keq_slider_publishes_params(page, pair) -> None:
    box = field(page, "K_eq [N/m] (sets K1 = K2 = 2 K_eq)")
    box.fill("60")
    box.press("Enter")
    msg = pair.wait_for("params", lambda m: m.values.get("k1_n_per_m") == 120.0)
    assert msg.values["k2_n_per_m"] == 120.0
    page.get_by_text(re.compile(r"K_eq = 60\.0 N/m")).first.wait_for(timeout=5000)


def test_near_critical_keq_needs_confirmation(page, pair) -> None:
    box = field(page, "K_eq [N/m] (sets K1 = K2 = 2 K_eq)")
    box.fill("79.5")
    box.press("Enter")
    page.get_by_text(re.compile(r"NEAR CRITICAL|UNSTABLE")).first.wait_for(timeout=5000)
    confirm = page.get_by_role("button", name="Confirm and apply")
    confirm.wait_for(timeout=5000)
    time.sleep(1.0)
    assert not [m for m in pair.messages("params") if m.values.get("k1_n_per_m") == 159.0]
    confirm.click()
    msg = pair.wait_for("params", lambda m: m.values.get("k1_n_per_m") == 159.0)
    assert msg.values["k2_n_per_m"] == 159.0


def test_estop_within_one_second(page, pair) -> None:
    """From the browser's click event (page clock = wall clock) to the EStop on Zenoh."""
    page.evaluate("() => document.addEventListener('click', () => { window.__clickMs = "
                  "Date.now(); }, {capture: true, once: true})")
    t0 = time.time()
    page.get_by_role("button", name="E-STOP", exact=True).click()
    pair.wait_for("estop", lambda m: m.engage, timeout_s=5.0)
    received = [t for t, m in pair.received["estop"] if m.engage][0]
    clicked = page.evaluate("() => window.__clickMs") / 1000.0
    assert t0 - 0.05 <= clicked <= received
    assert received - clicked < 1.0
    page.get_by_text(re.compile(r"Server: ESTOP")).wait_for(timeout=5000)
    page.get_by_role("button", name="Release E-STOP / resume").click()
    pair.wait_for("estop", lambda m: not m.engage)


def test_second_browser_views_only(browser, console, pair) -> None:
    ctx = browser.new_context()
    try:
        other = ctx.new_page()
        other.goto(console.url)
        other.get_by_text(re.compile("control held by")).wait_for(timeout=30000)
        assert other.get_by_role("button", name="Forward").is_disabled()
        assert other.get_by_role("button", name="E-STOP", exact=True).is_enabled()
    finally:
        ctx.close()


def test_cross_origin_websocket_refused(console) -> None:
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect
    url = f"ws://127.0.0.1:{console.port}"
    proto = [f"viser-v{viser.__version__}"]
    refused = console.policy.refused
    for origin in ("http://evil.example", None):
        with pytest.raises(InvalidStatus) as exc:
            connect(url, origin=origin, subprotocols=proto, open_timeout=5).close()
        assert exc.value.response.status_code == 403
    assert console.policy.refused == refused + 2
    with connect(url, origin=f"http://127.0.0.1:{console.port}", subprotocols=proto,
                 open_timeout=5) as ws:
        assert ws.recv(timeout=5)                      # the console's own origin is served
    with urllib.request.urlopen(console.url) as resp:
        assert resp.headers["X-Frame-Options"] == "DENY"


def test_plots_and_screenshot(page, console, pair) -> None:
    assert len(console.plots.handles) == 5
    assert all(len(h.data[0]) > 10 for h, _ in console.plots.handles.values())
    close = page.locator("button.mantine-Notification-closeButton")
    if close.count():
        close.first.click()
    time.sleep(1.5)
    out = ROOT / "artifacts" / "console.png"
    out.parent.mkdir(exist_ok=True)
    page.screenshot(path=str(out))        # test artifact (README's picture: a live run)
    assert out.stat().st_size > 10_000
    stats = console.draw_stats()
    print("draw", stats)
    assert stats["frames"] > 30 and stats["median_s"] < 1 / 30
