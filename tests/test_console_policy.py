"""The console's parts that need no browser: the web origin and bind-host policies, the tuning
panel's verdict on settings, the banner's pair condition, control arbitration over real Zenoh
(a fake pair on loopback, :mod:`console_harness`) and operator names."""

from __future__ import annotations

import math
import time

import pytest
from console_harness import FakePair

from server.console.commands import Commander, ControlArbiter, validate_values
from server.console.gains import assess
from server.console.security import OriginPolicy, check_bind_host
from server.net import transport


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
    crit = assess({}).report.k_eq_critical_n_per_m                    # ≈ 96.2 N/m (NAO pair)
    near = assess({"k1_n_per_m": 2 * crit, "k2_n_per_m": 2 * crit, "q_d": 0.0})   # K_eq = K_eq*
    assert not near.ok and near.valid and near.verdict in ("NEAR CRITICAL", "UNSTABLE")
    unstable = assess({"k1_n_per_m": 1.8 * crit, "k2_n_per_m": 1.8 * crit, "controller": 0.0})
    assert unstable.verdict == "UNSTABLE", unstable.report
    assert not assess({"fsm_eps1_m": -0.05}).valid                    # ε2 < ε1 violated
    assert validate_values({"k1_n_per_m": 5.0}) and validate_values({"nope": 1.0})
    assert validate_values({"k1_n_per_m": math.nan})
    assert not validate_values({"k1_n_per_m": 120.0, "horizon_steps": 60.0})


def test_the_panel_judges_the_plant_the_server_runs() -> None:
    """One truth: the panel's pole for the server's defaults is what the server computes."""
    from controller.stability import stability_report
    from server.console.gains import default_values
    from server.pair.setup import Setup
    rep = stability_report(Setup().pair, Setup().mpc)       # what ServerLoop() starts with
    a = assess(default_values())
    assert a.report.magnitude == pytest.approx(rep.magnitude, abs=1e-12)
    assert a.k_eq_n_per_m == pytest.approx(Setup().pair.k_eq_n_per_m("x"))


def test_pair_condition_says_state_reason_and_next_action() -> None:
    from robots.wire import schemas
    from server.console.banner import pair_condition
    from server.console.feed import Received, Snapshot

    def snap(state: str, message: str, age_s: float = 0.05, estop: bool = False) -> Snapshot:
        st = schemas.ServerStatus(seq=1, stamp_s=1.0, state=state, period_s=1 / 60,
                                  jitter_s=0.0, overruns=0, message=message)
        robot = schemas.RobotState(robot=1, seq=1, stamp_s=1.0, joint_pos_rad=[0.0] * 25,
                                   joint_stiffness=[1.0] * 25, safety="IDLE", estop=estop)
        return Snapshot(states={1: Received(robot, 0.01), 2: None},
                        status=Received(st, age_s), diag=None)
    alive = {"server", "console-x"}
    run = pair_condition(snap("RUNNING", "running"), alive)
    assert run.level == "ok" and not run.stopped and not run.latched
    halt = pair_condition(snap("HALTED", "robot 1: state stale (214 ms)"), alive)
    assert halt.headline == "HALTED" and halt.stopped and "state stale" in halt.reason
    assert "Release E-STOP / resume" in halt.action and "Forward" in halt.action
    est = pair_condition(snap("ESTOP", "e-stop by console.c1"), alive)
    assert est.latched and est.stopped and est.headline == "E-STOP LATCHED"
    side = pair_condition(snap("RUNNING", "running", estop=True), alive)
    assert side.latched and side.stopped
    lost = pair_condition(snap("RUNNING", "running", age_s=2.5), alive)
    assert lost.headline.startswith("SERVER STOPPED") and "2.5 s" in lost.reason
    gone = pair_condition(snap("RUNNING", "running"), {"console-x"})
    assert gone.headline.startswith("SERVER STOPPED") and "Zenoh session is gone" in gone.reason
    assert pair_condition(Snapshot({1: None, 2: None}, None, None), alive).level == "warn"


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


def test_operator_names_are_readable_and_fit_the_wire() -> None:
    from robots.wire import schemas
    cmd = Commander(None, "console-u", ControlArbiter())
    assert cmd.operator(3) == "console-u.c3"                              # default: the tab id
    assert cmd.set_name(3, "  Alice Smith ") == "Alice_Smith:console-u.c3"
    assert cmd.set_name(4, "Zoë <script>") == "Zo___script:console-u.c4"
    for op in (cmd.operator(3), cmd.operator(4)):                         # valid operator ids
        schemas.decode("goal", schemas.encode(schemas.Goal(seq=1, stamp_s=1.0, operator=op,
                                                           velocity=(0.0, 0.0, 0.0))))
    assert cmd.set_name(3, "") == "console-u.c3" and cmd.set_name(4, "console-u.c4") == \
        "console-u.c4"


def test_a_floor_click_is_where_its_ray_meets_the_floor_at_the_pairs_heading() -> None:
    from server.console.goal import floor_goal
    assert floor_goal((1.0, -2.0, 2.0), (0.0, 1.0, -1.0), (0.4, 0.0, 0.7)) == \
        pytest.approx((1.0, 0.0, 0.7))
    assert floor_goal((0.0, 0.0, 1.0), (0.5, 0.0, -0.5), None) == pytest.approx((1.0, 0.0, 0.0))
    for origin, direction in (((0, 0, 1.0), (1.0, 0.0, 0.2)),        # the sky
                              ((0, 0, -0.1), (0.0, 0.0, -1.0)),      # under the floor
                              ((0, 0, 1.0), (math.nan, 0.0, -1.0))):
        with pytest.raises(ValueError):
            floor_goal(origin, direction, None)
