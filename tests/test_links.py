"""The server's view of a robot link: each fault has its code, checked in order (a fall first),
and only a robot side that stopped in SAFE — alive, fresh, upright — lets the pair resume
(issue 23 item 5: link problems as codes, never matched by text)."""

from __future__ import annotations

import msgspec
from test_loop import robot_state

from server.live.links import LinkCode, LinkMonitor, LinkView


def _view(alive=True, fresh=True, **state) -> LinkView:
    st = msgspec.structs.replace(robot_state(1, 5, 0.0, 1.25), **state)
    return LinkView(1, alive, st, 0.05 if fresh else 0.5, fresh)


def test_each_fault_has_its_code_and_a_fall_comes_first() -> None:
    assert _view().fault() is None and _view().problem() is None
    assert LinkView(1, True, None, float("inf"), False).fault().code is LinkCode.NO_STATE
    fell = _view(alive=False, fresh=False, safety="SAFE", fallen=True, stop_reason="fall: tilt")
    assert fell.fault().code is LinkCode.FELL and fell.problem() == "robot 1 fell (fall: tilt)"
    assert _view(alive=False, fresh=False).fault().code is LinkCode.LIVELINESS_LOST
    assert _view(fresh=False).fault().code is LinkCode.STALE
    for safety in ("SAFE", "STOPPING", "DISCONNECTED"):
        fault = _view(safety=safety).fault()
        assert fault.code is LinkCode.STOPPED and safety in fault.message


def test_only_a_safe_upright_live_fresh_robot_side_lets_the_pair_resume() -> None:
    assert _view(safety="SAFE").resume_problem() is None
    assert _view(safety="STOPPING").resume_problem() == "robot 1: robot side is STOPPING"
    assert _view(safety="SAFE", fresh=False).resume_problem().startswith("robot 1: state stale")
    assert _view(safety="SAFE", fallen=True).resume_problem() == "robot 1 fell"
    links = LinkMonitor(stale_after_s=0.2)
    links.on_liveliness("sim", True)
    links.on_state(msgspec.structs.replace(robot_state(2, 1, 0.0, 1.25), safety="SAFE"), 10.0)
    assert links.view(2, 10.1).resume_problem() is None
    assert links.view(2, 10.3).fault().code is LinkCode.STALE
