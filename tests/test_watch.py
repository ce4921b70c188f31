"""The banner is green only when the pair is fine: what turns a running pair amber, and that
each reason clears when it no longer holds (issue 24 item 3)."""

from __future__ import annotations

import time

import pytest
from procs import WireNode

from robots.wire import schemas, topics
from server.console.banner import pair_condition
from server.console.feed import Received, Snapshot
from server.console.watch import FSM_AWAY_S, SLIPS_RECENT_S, PairWatch
from server.live.loop import ServerLoop
from server.pair.setup import Setup

ALIVE = {"server", "console-x"}


def snap(fsm: int = 1, rel_m: float = 0.0, slips: int = 0, warning: str = "",
         missed: tuple[float, float] | None = None) -> Snapshot:
    status = schemas.ServerStatus(seq=1, stamp_s=1.0, state="RUNNING", period_s=1 / 60,
                                  jitter_s=0.0, overruns=0, message="running", warning=warning)
    robots = [schemas.RobotDiag(robot=r, com_ref_m=(0.0, 0.0), zmp_ref_m=(0.0, 0.0),
                                zmp_model_m=(0.0, 0.0)) for r in (1, 2)]
    diag = schemas.Diag(seq=1, stamp_s=1.0, t_s=1.0, tick_s=0.001, controller="mpc-terminal",
                        k_eq_n_per_m=50.0, fsm_state=fsm, rel_disp_m=rel_m,
                        rel_disp_measured_m=rel_m, slips_detected=slips, robots=robots,
                        goal_missed_by=missed,
                        params={"fsm_eps2_m": -0.02, "fsm_eps4_m": 0.02})
    return Snapshot(states={1: None, 2: None}, status=Received(status, 0.05),
                    diag=Received(diag, 0.05))


def level(watch: PairWatch, s: Snapshot, now: float) -> tuple[str, str]:
    c = pair_condition(s, ALIVE, concerns=watch.concerns(s, now))
    return c.level, c.reason


def test_green_only_while_nominal_and_inside_half_the_arms_range():
    w = PairWatch()
    assert level(w, snap(), 0.0) == ("ok", "")
    assert level(w, snap(rel_m=0.009), 0.1)[0] == "ok"
    lvl, why = level(w, snap(rel_m=-0.012), 0.2)
    assert lvl == "warn" and "beyond half the arms' range" in why
    assert level(w, snap(), 0.3) == ("ok", "")                       # cleared


def test_fsm_away_from_nominal_for_two_seconds_and_arms_at_limit_at_once():
    w = PairWatch()
    assert level(w, snap(fsm=2, rel_m=-0.008), 0.0)[0] == "ok"
    assert level(w, snap(fsm=2, rel_m=-0.008), FSM_AWAY_S - 0.1)[0] == "ok"
    lvl, why = level(w, snap(fsm=2, rel_m=-0.008), FSM_AWAY_S + 0.1)
    assert lvl == "warn" and "FSM 2 too close" in why
    assert level(w, snap(fsm=1), FSM_AWAY_S + 0.2)[0] == "ok"
    lvl, why = level(w, snap(fsm=5, rel_m=0.021), FSM_AWAY_S + 0.3)
    assert lvl == "warn" and "arms are at their limit" in why


def test_a_missed_goal_is_amber_with_its_error_until_the_next_command():
    w = PairWatch()
    lvl, why = level(w, snap(missed=(0.012, 0.049)), 0.0)
    assert lvl == "warn" and "goal missed by 12 mm, 49 mrad" in why
    assert level(w, snap(), 0.1) == ("ok", "")        # a new command: the Diag has none


def test_slips_rising_then_quiet():
    w = PairWatch()
    assert level(w, snap(slips=3), 0.0)[0] == "ok"                    # the count so far
    lvl, why = level(w, snap(slips=4), 1.0)
    assert lvl == "warn" and "slips detected rising (4)" in why
    assert level(w, snap(slips=4), 1.0 + SLIPS_RECENT_S + 0.1)[0] == "ok"


def test_a_refused_setting_is_a_warning_for_a_while_and_the_state_message_stays():
    """The server publishes a refused setting as ServerStatus.warning (the console's amber
    reason), not in place of its state's message, and drops it after NOTICE_S."""
    from server.live import loop as loop_module
    node = WireNode("watch")
    loop = ServerLoop(node, Setup())
    loop._halt(loop_module.ServerState.HALTED, "robot 1: state stale (214 ms)")
    loop.inbox.on_params(schemas.Params(seq=1, stamp_s=time.time(), operator="op",
                                        values={"m0_kg": 99.0}))
    loop.tick()
    assert loop.outbox.flush()
    status = [m for k, m in node.sent if k == topics.status_key("watch")][-1]
    assert status.message == "robot 1: state stale (214 ms)"
    assert status.warning.startswith("parameters from op refused") and "m0_kg" in status.warning
    assert PairWatch().concerns(Snapshot({1: None, 2: None}, Received(status, 0.0), None),
                                0.0)[0].reason == status.warning
    loop._notice = (loop._notice[0], True, time.monotonic() - loop_module.NOTICE_S - 1.0)
    assert loop._messages()["warning"] == ""


@pytest.mark.parametrize("state", ["HALTED", "ESTOP"])
def test_a_stopped_pair_is_red_whatever_the_concerns(state):
    s = snap(fsm=5, rel_m=0.03)
    stopped = Snapshot(s.states, Received(schemas.ServerStatus(
        seq=1, stamp_s=1.0, state=state, period_s=1 / 60, jitter_s=0.0, overruns=0,
        message="x"), 0.05), s.diag)
    assert pair_condition(stopped, ALIVE, concerns=PairWatch().concerns(s, 0.0)).level == "stop"


def test_a_walk_planned_in_advance_reads_fsm_off_not_controller_not_running():
    """The demos replay §8.1 walks, which run without the FSM: their Diag says FSM 0 with
    robots in it, which the console shows as the FSM off (issue 24 item 7)."""
    from server.console.plots import fsm_text
    d = snap(fsm=0).diag.msg
    assert fsm_text(d).startswith("off")
    idle = schemas.Diag(seq=1, stamp_s=1.0, t_s=1.0, tick_s=0.0, controller="mpc-terminal",
                        k_eq_n_per_m=50.0)
    assert fsm_text(idle) == "0 (controller not running)"
    assert fsm_text(snap(fsm=3).diag.msg) == "3 arms at limit (close)"
