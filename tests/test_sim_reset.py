"""Reset simulation (issue 11, item 8): `tandem serve --headless` + `tandem sim` as processes on
real Zenoh; the console's SimControl "reset", five times in a row, each time after walking and
an E-STOP (a RUNNING server's CoM commands would move the robots straight back). The robots' state comes back at the start pose without the robot sides seeing a stalled simulator
(a clock whose tick count restarted at 0), and the pair resumes and walks again. The time from
the reset to the first state back is printed (run with -s), not asserted."""

from __future__ import annotations

import time

from procs import running_pair, wait_for
from test_server_e2e import goal, start

from robots.wire import schemas, topics

RESETS = 5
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
            assert all(w.last_state(r).safety in ("IDLE", "WALKING") for r in (1, 2))
        assert "stalled" not in pair.log("sim"), pair.log("sim")   # the clock never paused
        print("reset -> state back at the start pose, s:", [round(b, 3) for b in backs])
