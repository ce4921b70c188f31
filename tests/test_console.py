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

import numpy as np
import pytest
import viser
from console_harness import FakePair
from console_page import browser, console, field, in_control, page, text_field  # noqa: F401 - fixtures

ROOT = Path(__file__).resolve().parents[1]
# --- the live console -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def pair():
    with FakePair("tc") as fp:
        yield fp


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
        assert f"/markers{r}/zmp_measured/label" in names      # visible through the feet
    assert "/table" in names and "/table/load" in names and "/goal_gizmo" in names
    page.get_by_text(re.compile(r"Server: RUNNING")).wait_for(timeout=5000)
    page.get_by_text("robot 1", exact=True).first.wait_for(state="attached", timeout=5000)
    page.get_by_text("robot 2", exact=True).first.wait_for(state="attached", timeout=5000)
    assert page.get_by_role("button", name="Forward").is_disabled()       # not in control yet
    page.get_by_text("RUNNING", exact=True).wait_for(timeout=5000)        # the banner
    assert page.get_by_role("button", name="Release E-STOP / resume").is_disabled()


def test_page_frame_rate_is_capped_and_markers_show(page, console, pair) -> None:
    """Item 1 and 6: the page renders at most frame_cap.MAX_FPS frames a second (its frames
    still run); both ZMP markers (measured and reference) are shown where the Diag puts them
    (their labels are WebGL text, not page text); the table sits at the hands."""
    from robots.kinematics import hand_transforms
    from server.console.frame_cap import MAX_FPS
    assert page.evaluate("() => window.__tandemMaxFps") == MAX_FPS
    frames = page.evaluate("() => new Promise(done => { let n = 0; const f = () => { n += 1; "
                           "if (n < 5) requestAnimationFrame(f); else done(n); }; "
                           "requestAnimationFrame(f); })")
    assert frames == 5
    _updates(console, 3)
    scene = console.scene
    d = console.feed.snapshot().diag.msg
    for rd in d.robots:
        layer = scene.robots[rd.robot]
        assert layer.zmp.visible and layer.zmp_ref.visible
        assert abs(layer.zmp.position[0] - rd.zmp_measured_m[0]) < 0.01      # standing: fixed x
        assert abs(layer.zmp_ref.position[0] - rd.zmp_ref_m[0]) < 0.01
    hands = []
    for r in (1, 2):
        st = console.feed.snapshot().states[r].msg
        left, right = hand_transforms(np.asarray(st.joint_pos_rad))
        yaw = st.torso_rpy_rad[2]
        mid = 0.5 * (left[:3, 3] + right[:3, 3])
        hands.append(np.asarray(st.torso_xyz_m) + (math.cos(yaw) * mid[0] - math.sin(yaw) * mid[1],
                                                   math.sin(yaw) * mid[0] + math.cos(yaw) * mid[1],
                                                   mid[2]))
    table = np.asarray(scene.table.position)
    assert np.allclose(table[:2], 0.5 * (hands[0][:2] + hands[1][:2]), atol=0.01)
    assert abs(table[2] - 0.5 * (hands[0][2] + hands[1][2])) < 0.02      # the hands hold it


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


def test_a_typed_goal_is_previewed_and_sent_only_on_start(page, console, pair) -> None:
    """Type a world goal, preview it: its footsteps are drawn and the gizmo moves there, but
    nothing is sent; *Start walking to goal* sends it (the draft is done, the gizmo goes back
    to the pair); *Cancel goal* sends a stop."""
    goals_before = len(pair.messages("goal"))
    for label, value in (("x [m]", "1.2"), ("y [m]", "0.3"), ("yaw [deg]", "90")):
        box = text_field(page, label)
        box.fill(value)
        box.press("Enter")
    text_field(page, "frame").click()
    page.get_by_role("option", name="world").click()
    page.get_by_role("button", name="Preview typed goal").click()
    page.get_by_text(re.compile(r"goal \(\+1\.20 m, \+0\.30 m, \+90°\): \d+ steps")).wait_for(
        timeout=10000)
    assert console.goal.pose == pytest.approx((1.2, 0.3, math.pi / 2))
    assert console.goal.preview is not None and console.goal.preview.reached
    assert console.scene.preview.visible
    assert tuple(console.scene.gizmo.position[:2]) == pytest.approx((1.2, 0.3))
    time.sleep(0.5)
    assert len(pair.messages("goal")) == goals_before            # a preview sends nothing
    page.get_by_role("button", name="Start walking to goal").click()
    goal = pair.wait_for("goal", lambda m: m.pose is not None)
    assert goal.pose == pytest.approx((1.2, 0.3, math.pi / 2))
    page.get_by_text("no goal composed").wait_for(timeout=5000)
    assert console.goal.pose is None and not console.scene.preview.visible
    page.get_by_role("button", name="Cancel goal").click()
    pair.wait_for("goal", lambda m: m.velocity == (0.0, 0.0, 0.0))


def test_a_shift_click_on_the_floor_composes_a_goal_there(page, console, pair) -> None:
    """Shift+click the floor in the middle of the view: a goal is composed where the page's
    ray meets the floor (z = 0), at the pair's heading, previewed and not sent. A plain click
    composes nothing (it is the camera's)."""
    goals_before = len(pair.messages("goal"))
    canvas = page.locator("canvas").first
    box = canvas.bounding_box()
    x, y = box["x"] + 0.45 * box["width"], box["y"] + 0.7 * box["height"]
    page.mouse.click(x, y)
    time.sleep(0.5)
    assert console.goal.pose is None
    page.keyboard.down("Shift")
    page.mouse.click(x, y)
    page.keyboard.up("Shift")
    page.get_by_text(re.compile(r"goal \([+-]\d\.\d\d m, [+-]\d\.\d\d m, [+-]0°\): \d+ steps")
                     ).wait_for(timeout=10000)
    gx, gy, gyaw = console.goal.pose
    assert gyaw == pytest.approx(0.0, abs=1e-6)     # the fake pair faces +x
    assert -2.0 < gx < 3.0 and -2.0 < gy < 2.0, (gx, gy)   # on the floor in view, near the pair
    assert tuple(console.scene.gizmo.position[:2]) == pytest.approx((gx, gy))
    time.sleep(0.3)
    assert len(pair.messages("goal")) == goals_before
    page.get_by_role("button", name="Cancel goal").click()
    pair.wait_for("goal", lambda m: m.velocity == (0.0, 0.0, 0.0))


def test_the_banner_turns_amber_while_the_arms_are_at_their_limit(page, pair) -> None:
    """Issue 24 item 3 in the page: the Diag says FSM 5 (arms at their limit, far): the banner
    turns amber with the reason and the next action; back to nominal, it is green again."""
    pair.fsm = 5
    page.get_by_text("RUNNING — CHECK THE PAIR").wait_for(timeout=10000)
    page.get_by_text(re.compile(r"FSM 5 arms at limit \(far\): the arms are at their limit"))\
        .wait_for(timeout=5000)
    page.get_by_text(re.compile(r"Next:.*Stop")).first.wait_for(timeout=5000)
    pair.fsm = 1
    page.get_by_text("RUNNING — CHECK THE PAIR").wait_for(state="detached", timeout=10000)
    page.get_by_text("RUNNING", exact=True).wait_for(timeout=5000)


def test_keq_slider_publishes_params(page, pair) -> None:
    box = field(page, "K_eq [N/m] (sets K1 = K2 = 2 K_eq)")
    box.fill("60")
    box.press("Enter")
    page.get_by_text(re.compile(r"Predicted Δ \(sim, 1 cm slip while walking\): worst")).first \
        .wait_for(timeout=20000)                  # predicted first, then sent
    msg = pair.wait_for("params", lambda m: m.values.get("k1_n_per_m") == 120.0, timeout_s=20.0)
    assert msg.values["k2_n_per_m"] == 120.0
    page.get_by_text(re.compile(r"K_eq = 60\.0 N/m")).first.wait_for(timeout=5000)


def test_near_critical_keq_needs_confirmation(page, pair) -> None:
    box = field(page, "K_eq [N/m] (sets K1 = K2 = 2 K_eq)")
    box.fill("100")                          # NAO pair, Q_d 1e-4: |λ| ≈ 0.996
    box.press("Enter")
    page.get_by_text(re.compile(r"NEAR CRITICAL|UNSTABLE")).first.wait_for(timeout=5000)
    confirm = page.get_by_role("button", name="Confirm and apply")
    confirm.wait_for(timeout=5000)
    assert not [m for m in pair.messages("params") if m.values.get("k1_n_per_m") == 200.0]
    confirm.click()
    msg = pair.wait_for("params", lambda m: m.values.get("k1_n_per_m") == 200.0)
    assert msg.values["k2_n_per_m"] == 200.0
    page.get_by_text(re.compile("confirmed and sent")).wait_for(timeout=5000)
    page.get_by_text(re.compile("needs confirmation")).wait_for(state="detached", timeout=5000)
    box.fill("50")                           # back to the server's default (stable)
    box.press("Enter")
    pair.wait_for("params", lambda m: m.values.get("k1_n_per_m") == 100.0, timeout_s=20.0)


def _updates(console, n: int, timeout_s: float = 15.0) -> None:
    """Wait until every panel has shown ``n`` more snapshots (no fixed sleep)."""
    start = {c: p.updates for c, p in console.panels.items()}
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if all(console.panels[c].updates >= u + n for c, u in start.items() if c in console.panels):
            return
        time.sleep(0.02)
    raise AssertionError(f"the panels did not update {n} times in {timeout_s} s")


def test_estop_click_reaches_zenoh(page, pair) -> None:
    """From the browser's click event (page clock = wall clock) to the EStop on Zenoh, in
    order (the latency is printed, not asserted: timing belongs to benchmarks); then the
    latched look, the banner's next action, resume, and "press Forward"."""
    page.evaluate("() => document.addEventListener('click', () => { window.__clickMs = "
                  "Date.now(); }, {capture: true, once: true})")
    t0 = time.time()
    page.get_by_role("button", name="E-STOP", exact=True).click()
    pair.wait_for("estop", lambda m: m.engage, timeout_s=5.0)
    received = [t for t, m in pair.received["estop"] if m.engage][0]
    clicked = page.evaluate("() => window.__clickMs") / 1000.0
    assert t0 - 0.05 <= clicked <= received
    print(f"e-stop click → EStop on Zenoh: {(received - clicked) * 1000:.0f} ms")
    page.get_by_text(re.compile(r"Server: ESTOP")).wait_for(timeout=5000)
    page.get_by_role("button", name="E-STOP LATCHED").wait_for(timeout=5000)
    page.get_by_text(re.compile(r"Next:.*Release E-STOP / resume")).wait_for(timeout=5000)
    resume = page.get_by_role("button", name="Release E-STOP / resume")
    page.wait_for_function("b => !b.disabled", arg=resume.element_handle(), timeout=5000)
    resume.click()
    pair.wait_for("estop", lambda m: not m.engage)
    page.get_by_text(re.compile("press Forward")).wait_for(timeout=5000)
    page.get_by_role("button", name="E-STOP", exact=True).wait_for(timeout=5000)
    page.wait_for_function("b => b.disabled", arg=resume.element_handle(), timeout=5000)


def test_halted_slider_is_applied_not_reverted(page, console, pair) -> None:
    pair.halt("robot 1: state stale (214 ms)")
    page.get_by_text(re.compile(r"Reason: robot 1: state stale")).wait_for(timeout=5000)
    box = field(page, "carried mass m0 [kg]")
    box.fill("0.7")
    box.press("Enter")
    pair.wait_for("params", lambda m: m.values.get("m0_kg") == 0.7, timeout_s=20.0)
    page.get_by_text(re.compile("the pair is HALTED: the server applies it now")).wait_for(
        timeout=5000)
    _updates(console, 10)                    # 2 s of the panel following the halted Diag
    assert float(box.input_value()) == 0.7
    assert console.panels[client_id(console)].tuning.awaiting == {}   # confirmed while halted
    assert "did not apply" not in console.panels[client_id(console)].feedback.content, \
        console.panels[client_id(console)].feedback.content
    resume = page.get_by_role("button", name="Release E-STOP / resume")
    page.wait_for_function("b => !b.disabled", arg=resume.element_handle(), timeout=5000)
    resume.click()
    page.get_by_text("RUNNING", exact=True).wait_for(timeout=5000)
    _updates(console, 10)
    assert float(box.input_value()) == 0.7
    assert console.panels[client_id(console)].tuning.awaiting == {}   # the Diag confirmed it


def test_camera_follows_the_pair(page, console, pair) -> None:
    panel = console.panels[client_id(console)]
    page.get_by_role("button", name="Forward").click()
    x0 = float(panel.client.camera.look_at[0])
    deadline = time.monotonic() + 15.0
    while float(panel.client.camera.look_at[0]) < x0 + 0.03:
        assert time.monotonic() < deadline, "the camera did not follow the walking pair"
        time.sleep(0.05)
    page.get_by_label("Camera follows the pair").uncheck()
    _updates(console, 2)
    held, walked = float(panel.client.camera.look_at[0]), pair.x[0]
    _updates(console, 10)
    assert pair.x[0] - walked > 0.02 and abs(float(panel.client.camera.look_at[0]) - held) < 1e-9
    page.get_by_role("button", name="Stop", exact=True).click()
    page.get_by_label("Camera follows the pair").check()
    page.get_by_role("button", name="Recentre view").click()
    centre_x = (pair.x[0] + pair.x[1]) / 2
    deadline = time.monotonic() + 10.0
    while abs(float(panel.client.camera.look_at[0]) - centre_x) > 0.05:
        assert time.monotonic() < deadline, "Recentre view did not look at the pair"
        time.sleep(0.05)


def test_second_browser_views_only(browser, page, console, pair) -> None:
    in_control(page)
    ctx = browser.new_context()
    try:
        other = ctx.new_page()
        other.goto(console.url)
        other.get_by_text(re.compile("control held by")).wait_for(timeout=30000)
        assert other.get_by_role("button", name="Forward").is_disabled()
        assert other.get_by_role("button", name="E-STOP", exact=True).is_enabled()
        box = field(other, "carried mass m0 [kg]")
        before = float(box.input_value())           # the server's m0, whichever test set it
        box.fill("2.5")
        box.press("Enter")
        other.get_by_text(re.compile("view only: take control")).wait_for(timeout=5000)
        other.wait_for_function("([e, v]) => +e.value === v", arg=[box.element_handle(), before])
        assert not [m for m in pair.messages("params") if m.values.get("m0_kg") == 2.5]
        other.get_by_role("button", name="Take control").click()        # handover is told
        page.get_by_text(re.compile(r"took control from you")).wait_for(timeout=10000)
        page.get_by_role("button", name="Take control").click()
        other.get_by_text(re.compile("control held by")).wait_for(timeout=10000)
    finally:
        ctx.close()


def test_take_over_tells_the_holder_who_took_it_by_name(browser, page, console, pair) -> None:
    """Item 7: operators name themselves; a take-over notifies the holder with the taker's
    name, every page shows who holds control, and the taker's commands carry its name."""
    page.get_by_role("button", name="Take control").click()
    page.get_by_text("In control").wait_for(timeout=15000)
    mine = text_field(page, "Your name")
    assert mine.input_value() == f"console-test.c{client_id(console)}"     # default: tab id
    mine.fill("Alice")  # a readable name
    mine.press("Enter")
    page.get_by_text(re.compile(r"In control as Alice:console-test\.c\d+")).wait_for(
        timeout=15000)
    ctx = browser.new_context()
    try:
        other = ctx.new_page()
        other.goto(console.url)
        other.get_by_text(re.compile(r"control held by Alice:")).wait_for(timeout=30000)
        name = text_field(other, "Your name")
        name.fill("Bob")
        name.press("Enter")
        other.get_by_text(re.compile(r"Viewing as Bob:")).wait_for(timeout=15000)
        other.get_by_role("button", name="Take control").click()
        page.get_by_text(re.compile(r"Bob:console-test\.c\d+ took control from you")
                         ).wait_for(timeout=15000)
        page.get_by_text(re.compile(r"control held by Bob:")).wait_for(timeout=15000)
        assert page.get_by_role("button", name="Forward").is_disabled()
        forward = other.get_by_role("button", name="Forward")
        other.wait_for_function("b => !b.disabled", arg=forward.element_handle(), timeout=15000)
        forward.click()
        other.get_by_text(re.compile(r"sent Bob:")).first.wait_for(timeout=15000)
        goal = pair.wait_for("goal", lambda m: m.operator.startswith("Bob:"), timeout_s=15.0)
        assert goal.operator == f"Bob:console-test.c{max(console.panels)}"
        other.get_by_role("button", name="Stop", exact=True).click()
        pair.wait_for("goal", lambda m: m.operator.startswith("Bob:") and m.velocity == (
            0.0, 0.0, 0.0))
        page.get_by_role("button", name="Take control").click()
        other.get_by_text(re.compile(r"Alice:console-test\.c\d+ took control from "
                                     "you")).wait_for(timeout=15000)
        mine.fill("")                                  # back to the tab id
        mine.press("Enter")
        page.get_by_text(re.compile(r"In control as console-test\.c\d+$")).wait_for(
            timeout=15000)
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
    compute, cols = console.plots.handles["Compute per tick [ms]"]
    assert np.allclose(compute.data[1 + cols.index("tick_ms")], 1.0)      # Diag.tick_s 1 ms
    zmp, cols = console.plots.handles["ZMP − CoM ref, robot 1 [cm]"]
    assert np.allclose(zmp.data[1 + cols.index("zmp1_x")], 0.4)           # 4 mm ahead, in cm
    force, cols = console.plots.handles["Interaction force [N]"]          # ±1 N at least,
    lo, hi = force.scales["y"]["range"]                                    # and all the data
    assert lo <= -1.0 and hi >= 1.0
    assert lo <= min(force.data[1:][i].min() for i in range(2)) and \
        hi >= max(force.data[1:][i].max() for i in range(2))
    page.get_by_text(re.compile(r"slips detected 2")).wait_for(timeout=5000)
    page.get_by_text(re.compile(r"m0 est 0\.75 kg")).wait_for(timeout=5000)
    page.get_by_text(re.compile(r"m0:.*set 0\.70 kg · estimated \(eq\. 29\) 0\.75 kg · the model "
                                r"uses the estimate")).wait_for(timeout=5000)
    page.get_by_text(re.compile(r"QP 0\.\d\d ms")).wait_for(timeout=5000)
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


def test_server_stop_is_announced(page, console) -> None:
    """Last in the file: stops the console's drawing."""
    console.announce_stopped(linger_s=0.1)
    page.get_by_text("SERVER STOPPED", exact=True).wait_for(timeout=5000)
    page.get_by_text(re.compile(r"Next:.*make run")).wait_for(timeout=5000)
