"""The world in the console (issue 21 item 4) in a real headless Chromium: a fake pair on real
Zenoh publishes a room (``server/world``) and a followed path (``server/path``); the page draws
them, a typed goal previews its global path around the bench before anything is sent, and the
control holder's *Add obstacle* reaches the server as a ``WorldEdit``."""

from __future__ import annotations

import re
import threading
import time

import pytest
from console_harness import FakePair
from console_page import browser, console, page, text_field  # noqa: F401 - the shared fixtures

from controller.world import Obstacle, World
from robots.wire import schemas, topics
from server.live.world_link import world_message

BENCH = Obstacle("bench", ((1.2, -0.5), (1.5, -0.5), (1.5, 0.5), (1.2, 0.5)))
ROOM = World(((-1.5, -2.0), (4.0, 2.0)), (BENCH,))
GOAL = (2.6, 0.0, 0.0)                 # behind the bench: the straight way is blocked
PAIR = "tc"                            # the pair console_page's console fixture serves


def wait(cond, timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while not cond() and time.monotonic() < end:
        time.sleep(0.05)
    return bool(cond())


@pytest.fixture(scope="module")
def pair():
    """The fake pair, also publishing the room and, once asked, a followed path; it records
    the console's world edits."""
    with FakePair(PAIR) as fp:
        fp.edits = []
        fp.path = None
        stop = threading.Event()
        fp.node.subscribe(topics.world_edit_key(PAIR), "world_edit", fp.edits.append)

        def publish() -> None:
            seq = 0
            while not stop.wait(0.2):
                seq += 1
                fp.node.publish(topics.world_key(PAIR), world_message(ROOM, seq, "server", 1))
                if fp.path is not None:
                    fp.node.publish(topics.path_key(PAIR), schemas.PathInfo(
                        seq=seq, stamp_s=time.time(), **fp.path))
        t = threading.Thread(target=publish, daemon=True)
        t.start()
        try:
            yield fp
        finally:
            stop.set()
            t.join(2.0)


def test_the_room_is_drawn_and_a_goal_previews_its_path(page, console, pair) -> None:
    """The bench is drawn; a viewer cannot add an obstacle; the holder's typed goal behind
    the bench previews a path around it (length, planning time) in green, and sends nothing
    until *Start walking to goal*."""
    page.get_by_text(re.compile(r"server: no path yet")).first.wait_for(timeout=10000)
    assert wait(lambda: "/world/obstacles/bench" in console.scene_node_names())
    page.get_by_role("button", name="Add obstacle").click()        # a viewer: refused
    page.get_by_text(re.compile(r"not added.*do not hold control")).first.wait_for(timeout=5000)
    assert not pair.edits
    page.get_by_role("button", name="Take control").click()
    for label, value in (("x [m]", str(GOAL[0])), ("y [m]", "0"), ("yaw [deg]", "0")):
        box = text_field(page, label)
        box.fill(value)
        box.press("Enter")
    text_field(page, "frame").click()
    page.get_by_role("option", name="world").click()
    goals_before = len(pair.messages("goal"))
    page.get_by_role("button", name="Preview typed goal").click()
    page.get_by_text(re.compile(r"preview: path \d+\.\d+ m, .* planned in \d+\.\d+ s"))\
        .first.wait_for(timeout=20000)
    plan = console.world_view.preview
    assert plan.found and plan.path[-1] == pytest.approx(GOAL)
    assert max(abs(p[1]) for p in plan.path) > 0.3             # around the bench, not through
    assert console.world_view.preview_line.visible
    assert not console.scene.preview.visible       # the straight footsteps are not the walk
    page.get_by_text(re.compile(r"planned around the room's obstacles")).first.wait_for(
        timeout=5000)
    assert len(pair.messages("goal")) == goals_before


def test_a_goal_into_the_bench_says_no_path(page, console) -> None:
    box = text_field(page, "x [m]")
    box.fill("1.35")
    box.press("Enter")
    page.get_by_role("button", name="Preview typed goal").click()
    page.get_by_text(re.compile(r"\*?no path\*?: goal in collision \(bench\)|no path: goal in "
                                r"collision \(bench\)")).first.wait_for(timeout=20000)
    assert not console.world_view.preview_line.visible


def test_the_servers_path_is_drawn(page, console, pair) -> None:
    pair.path = {"state": "following", "goal_pose": GOAL, "found": True,
                 "poses": [(0.1, 0.0, 0.0), (0.6, 0.9, 0.0), (2.6, 0.0, 0.0)],
                 "length_m": 3.1, "plan_time_s": 0.12, "waypoint": 1}
    page.get_by_text(re.compile(r"server: following; path 3\.10 m, waypoint 1 of 2"))\
        .first.wait_for(timeout=10000)
    assert console.world_view.path.visible


def test_the_holder_adds_an_obstacle(page, console, pair) -> None:
    page.get_by_role("button", name="Add obstacle").click()
    page.get_by_text(re.compile(r"added box1: sent to the server")).first.wait_for(timeout=5000)
    assert wait(lambda: pair.edits)
    edit = pair.edits[-1]
    assert [o.name for o in edit.obstacles] == ["bench", "box1"]
    assert edit.bounds == ROOM.bounds
