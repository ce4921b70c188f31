"""Reset simulation: `tandem serve --headless` + `tandem sim` as processes on real Zenoh.

Under a latched e-stop (three times): the robots' state comes back at the start pose without
the robot sides seeing a stalled simulator (a clock whose tick count restarted at 0), and the
pair resumes and walks again. From any state (issue 24 item 2, twenty times): the server
restarts the pair with the simulator (``RobotState.world_epoch``). The time from the reset to
the first state back is printed (run with -s), not asserted."""

from __future__ import annotations

import time

from procs import running_pair, wait_for
from test_server_e2e import goal, start

from robots.wire import schemas, topics

RESETS = 3
WALK = (0.05, 0.0, 0.0)


def _x(w, robot: int = 1) -> float:
    return w.last_state(robot).com_pos_m[0]


def _fresh_state_near(w, t0: float, x: float, tol_m: float) -> float | None:
    """Seconds from ``t0`` to the first state of robot 1 received after it within ``tol_m`` of
    ``x`` (None: none yet)."""
    with w.lock:
        for t, m in w.states[1]:
            if t > t0 and m.com_pos_m is not None and abs(m.com_pos_m[0] - x) < tol_m:
                return t - t0
    return None


def test_reset_simulation_five_times_state_returns_and_pair_resumes(tmp_path) -> None:
    with running_pair(tmp_path) as pair:
        w = start(pair)
        assert wait_for(lambda: all(w.last_state(r) is not None and w.last_state(r).com_pos_m
                                    is not None for r in (1, 2)), 10.0)
        time.sleep(1.0)                  # the standing pose, not a first state before it
        x0 = _x(w)
        seq = 10
        backs = []
        for i in range(RESETS):
            seq += 1
            goal(pair, seq, velocity=WALK)
            assert wait_for(lambda: _x(w) > x0 + 0.02, 30.0), (
                f"reset {i}: the pair did not walk (x {_x(w):.3f} from {x0:.3f}; "
                f"{w.last_status().state}: {w.last_status().message})\n{pair.log('sim')}")
            seq += 1                     # stop the pair first: a running server's CoM
            pair.node.publish(topics.estop_key(pair.name), schemas.EStop(  # commands
                seq=seq, stamp_s=time.time(), operator="tester", engage=True))  # move it on
            assert wait_for(lambda: w.last_status().state == "ESTOP" and all(
                w.last_state(r).safety == "SAFE" for r in (1, 2)), 10.0)
            t0 = time.monotonic()
            pair.node.publish(topics.simctl_key(pair.name), schemas.SimControl(
                seq=seq, stamp_s=time.time(), operator="tester", action="reset"))
            back = wait_for(lambda t0=t0: _fresh_state_near(w, t0, x0, 0.01), 10.0)
            assert back is not None, (f"reset {i}: no state back at the start pose (robot 1 "
                                      f"x {_x(w):.3f}, start {x0:.3f})\n{pair.log('sim')}")
            backs.append(back)
            with w.lock:
                stalls = [m.stop_reason for r in (1, 2) for t, m in w.states[r]
                          if t > t0 and "stalled" in (m.stop_reason or "")]
            assert not stalls, f"reset {i}: the robot sides saw a stalled simulator: {stalls[:2]}"
            seq += 1
            pair.node.publish(topics.estop_key(pair.name), schemas.EStop(
                seq=seq, stamp_s=time.time(), operator="tester", engage=False))
            assert wait_for(lambda: w.last_status().state == "RUNNING", 10.0), (
                f"reset {i}: could not resume: {w.last_status().message}\n{pair.log('server')}")
            assert all(w.last_state(r).safety in ("IDLE", "STANDING", "WALKING") for r in (1, 2))
        assert "stalled" not in pair.log("sim"), pair.log("sim")   # the clock never paused
        print("reset -> state back at the start pose, s:", [round(b, 3) for b in backs])


RESETS_ANY_STATE = 20
SETTLE_S = 2.0
REL_BAND_M = 0.005


def test_reset_from_any_state_restarts_the_pair_standing(tmp_path) -> None:
    """Issue 24 item 2: Reset simulation while walking, turning, just after a slip and after a
    tuning change, 20 times in a row, with no e-stop: the server restarts with the simulator
    (planner pose, MPC state, FSM, observer, mass filter), so within 2 s the measured |Δ| is
    ≤ 5 mm with the FSM nominal, the pair is RUNNING standing at its start pose, and the next
    walk goes as from a fresh start."""
    with running_pair(tmp_path) as pair:
        w = start(pair)
        diag = pair.node.latest(topics.diag_key(pair.name), "diag")
        trace: list = []
        pair.node.subscribe(topics.diag_key(pair.name), "diag", lambda m: trace.append(
            (time.monotonic(), m.last_command[:12], m.fsm_state, m.rel_disp_measured_m,
             m.slips_detected, bool(m.robots))))
        assert wait_for(lambda: all(w.last_state(r) is not None and w.last_state(r).com_pos_m
                                    is not None for r in (1, 2)), 10.0)
        time.sleep(1.0)
        x0 = _x(w)
        seq = 100
        assert wait_for(lambda: diag.get() is not None, 5.0)
        fresh_slips = diag.get()[0].slips_detected           # what a fresh start counts

        def send(key, msg_type, **kw):
            nonlocal seq
            seq += 1
            pair.node.publish(key, msg_type(seq=seq, stamp_s=time.time(), operator="tester", **kw))

        def settled(epoch: int) -> bool:
            d = diag.get()
            if d is None or w.last_status().state != "RUNNING" or any(
                    w.last_state(r).world_epoch != epoch for r in (1, 2)):
                return False
            m = d[0]
            rel = m.rel_disp_measured_m
            return m.last_command == "simulation reset" and m.fsm_state == 1 and rel is not None and abs(rel) <= REL_BAND_M \
                and abs(_x(w) - x0) < 0.01

        for i in range(RESETS_ANY_STATE):
            kind = ("walk", "turn", "slip", "tune")[i % 4]
            if kind == "tune":
                k = 100.0 + 20.0 * (i % 8 == 3)
                send(topics.params_key(pair.name), schemas.Params,
                     values={"k1_n_per_m": k, "k2_n_per_m": k})
            send(topics.goal_key(pair.name), schemas.Goal,
                 velocity=(0.05, 0.0, 0.3) if kind == "turn" else WALK)
            assert wait_for(lambda: abs(_x(w) - x0) > 0.01 or kind == "turn", 20.0), (
                f"reset {i} ({kind}): the pair did not walk from the start pose "
                f"({w.last_status().state}: {w.last_status().message})")
            time.sleep(0.5)                  # mid-walk (or mid-turn): a step or two under way
            if kind == "slip":
                send(topics.simctl_key(pair.name), schemas.SimControl, action="slip",
                     robot=2, value=0.02)
                time.sleep(0.3)
            t0 = time.monotonic()
            send(topics.simctl_key(pair.name), schemas.SimControl, action="reset")
            dt = wait_for(lambda: settled(i + 1) and time.monotonic() - t0, 10.0, 0.02)
            d = diag.get()[0]
            assert dt is not None and dt <= SETTLE_S, (
                f"reset {i} ({kind}): not settled {dt} s after the reset: status "
                f"{w.last_status().state} {w.last_status().message!r}, FSM {d.fsm_state}, "
                f"Δ_meas {d.rel_disp_measured_m}, x {_x(w):.3f} (start {x0:.3f})\n"
                f"{pair.log('server')}")
            assert not d.walking and d.goal_velocity is None and \
                d.slips_detected <= fresh_slips, (
                f"reset {i} ({kind}): walking {d.walking}, goal {d.goal_velocity}, slips "
                f"{d.slips_detected} (fresh start {fresh_slips}); Diag after the reset (s, "
                "last command, FSM, Δ_meas, slips, robots):\n" + "\n".join(
                    str((round(t - t0, 3), *rest)) for t, *rest in trace if t > t0)[:4000])
        send(topics.goal_key(pair.name), schemas.Goal, velocity=WALK)     # as from a fresh start
        assert wait_for(lambda: all(w.last_state(r).com_pos_m[0] > x for r, x in
                                    ((1, x0 + 0.03), (2, x0 + 0.8 + 0.03))), 20.0), \
            [w.last_state(r).com_pos_m for r in (1, 2)]
        assert abs(diag.get()[0].rel_disp_measured_m) < 0.01
