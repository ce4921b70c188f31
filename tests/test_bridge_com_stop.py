"""Com mode's stop and brace on the LoLA robot-end fake: a safe stop puts the swinging foot
down before SAFE (a walker failing meanwhile holds the last targets), and a brace that fresh
commands release resumes the walk without a jump. Checked on every target the bridge sent, by
forward kinematics (the walk itself: test_bridge_com.py)."""

from __future__ import annotations

import time

import numpy as np
from test_bridge import SAFE_BUDGET_S, Streamer, time_entered
from test_bridge_com import END_S, KIN, ForwardWalk, lola_bridge
from test_transport import wait_until

from robots.bridge import ARM_JOINTS, Bridge, Safety
from robots.wire import schemas


def sole_height_m(q: np.ndarray, swing: str = "l_sole", stance: str = "r_sole") -> np.ndarray:
    """(3,) the ``swing`` sole's position in the (flat, on the floor) ``stance`` sole's frame."""
    fk = KIN.forward(np.asarray(q))
    return (np.linalg.inv(fk.pose(stance)) @ fk.pose(swing))[:3, 3]


def recorded_sends(bridge: Bridge) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Every (monotonic s, 25 targets, 25 stiffnesses) ``bridge`` sends from now on."""
    sent: list[tuple[float, np.ndarray, np.ndarray]] = []
    send = bridge.backend.send

    def record(q: np.ndarray, k: np.ndarray) -> None:
        sent.append((time.monotonic(), np.array(q), np.array(k)))
        send(q, k)
    bridge.backend.send = record                 # type: ignore[method-assign]
    return sent


def test_a_safe_stop_in_com_mode_puts_the_swinging_foot_down_before_safe() -> None:
    with lola_bridge() as (fake, bridge):
        sent = recorded_sends(bridge)
        walk = ForwardWalk(1, com0=(0.1, 0.02))
        with Streamer(bridge.submit, make=walk.command):
            assert wait_until(lambda: bridge.state is Safety.WALKING)
            time.sleep(0.6 - (time.monotonic() - walk.t0))   # the left foot lifts at 0.5 s
        assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
        t_stop, t_safe = time_entered(bridge, Safety.STOPPING), time_entered(bridge, Safety.SAFE)
        assert "watchdog" in bridge.stop_reason
        assert t_safe - bridge.cmd_deadline <= SAFE_BUDGET_S
        time.sleep(0.15)
        # the late stream braced the walker before the deadline: the descent began there
        assert bridge.drive.braces == 1 and bridge.drive.releases == 0
        t_brace = bridge.drive.brace_times_s[0]
        assert t_brace < t_stop
        stopping = [(q, k) for t, q, k in sent if t_brace <= t < t_safe]
        assert len(stopping) >= 5 and all(np.isfinite(q).all() and np.isfinite(k).all()
                                          for _, q, k in sent)
        first, last = sole_height_m(stopping[0][0]), sole_height_m(stopping[-1][0])
        assert first[2] > 0.01, first                # it was in the air when the brace began …
        assert abs(last[2]) < 1e-3, last             # … and is on the floor before SAFE
        assert np.linalg.norm(last[:2] - first[:2]) < 2e-3     # straight down
        heights = [sole_height_m(q)[2] for q, _ in stopping]
        assert all(b <= a + 2e-4 for a, b in zip(heights, heights[1:])), heights
        final = np.array(fake.received[-1]["Position"])
        assert abs(sole_height_m(final)[2]) < 1e-3 and np.isfinite(final).all()
        arm_stiffness = np.array(fake.received[-1]["Stiffness"])[ARM_JOINTS]
        assert arm_stiffness.max() <= bridge.cfg.arm_safe_stiffness + 1e-6
        assert bridge.ik_failures == 0 and bridge._walker is None    # dropped at SAFE


def test_a_walker_failing_during_the_stop_holds_the_last_targets(caplog) -> None:
    with lola_bridge() as (fake, bridge):
        sent = recorded_sends(bridge)
        walk = ForwardWalk(1, com0=(0.1, 0.02))
        with Streamer(bridge.submit, make=walk.command):
            assert wait_until(lambda: bridge.state is Safety.WALKING)
            walker = bridge._walker
            stop_in_place = walker.stop_in_place

            def failing_stop(t_s: float, duration_s: float) -> str | None:
                side = stop_in_place(t_s, duration_s)
                calls = []

                def joints(t: float) -> np.ndarray:   # the first stop cycle works, then raises
                    calls.append(t)
                    if len(calls) > 1:
                        raise RuntimeError("walker broke")
                    return type(walker).joints(walker, t)
                walker.joints = joints                # type: ignore[method-assign]
                return side
            walker.stop_in_place = failing_stop       # type: ignore[method-assign]
            time.sleep(0.6 - (time.monotonic() - walk.t0))
        assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
        t_stop, t_safe = time_entered(bridge, Safety.STOPPING), time_entered(bridge, Safety.SAFE)
        assert t_safe - bridge.cmd_deadline <= SAFE_BUDGET_S
        time.sleep(0.05)
        after = [q for t, q, _ in sent if t >= t_stop]
        assert len(after) >= 5 and all(np.isfinite(q).all() for q in after)
        legs = slice(7, 18)
        assert all(np.allclose(q[legs], after[1][legs], atol=1e-9) for q in after[1:])  # held
        # the brace had begun lowering it; from the failure on it stays up (a working walker
        # puts it within 1 mm of the floor, see above): nothing to lower with
        assert sole_height_m(after[-1])[2] > 2e-3
        assert bridge._walker is None
        assert "lowering the foot failed" in caplog.text and "walker broke" in caplog.text


def test_a_brace_that_fresh_commands_release_resumes_the_walk_without_a_jump() -> None:
    """Commands late by more than ``brace_after_s`` but fresh again before the deadline: the
    walker braced (the swing foot began coming down) and was released — no stop, the swing
    resumes and lands, the walk ends where it should, and the swing sole never moves faster
    than the stop's own descent (a smoothstep of the step height over ``stop_lower_s``)."""
    with lola_bridge() as (fake, bridge):
        sent = recorded_sends(bridge)
        walk, marks, paused = ForwardWalk(1, com0=(0.1, 0.02)), [], []

        def make(seq: int) -> schemas.RobotCommand:
            u = time.monotonic() - walk.t0
            if u > 0.6 and not paused:               # mid-swing of the first (left) step
                paused.append(u)
                # + the stream's 1/60 s: a gap of 67 ms, braced at 50 ms (a 12 ms LoLA cycle
                # falls in between), released 33 ms before the 100 ms deadline
                time.sleep(bridge.cfg.brace_after_s)
            marks.append((time.monotonic() - walk.t0, len(fake.received)))
            return walk.command(seq)
        with Streamer(bridge.submit, make=make):
            assert wait_until(lambda: bridge.state is Safety.WALKING)
            time.sleep(END_S - (time.monotonic() - walk.t0))
            # the walk is over (its last step landed at 2.7 s): standing, never stopped
            assert bridge.transitions[-1][1] is Safety.STANDING, bridge.transitions
        received = list(fake.received)
        assert wait_until(lambda: bridge.state is Safety.SAFE, 2.0)
        assert Safety.STOPPING not in [s for _, s, _ in bridge.transitions[:-2]]
        assert bridge.drive.braces >= 1 and bridge.drive.releases >= 1, bridge.drive.brace_times_s
        assert bridge.ik_failures == 0 and bridge.rejects.total == 0
        m = walk.check([(u, received[n - 1]["Position"]) for u, n in marks if n > 0])
        assert m["finite"] and m["in_limits"] and m["leg_range_rad"] > 0.05, m
        assert all(abs(a - 0.02) < 0.003 for a in m["apex_m"][1:]), m   # later steps as planned
        assert m["apex_m"][0] > 0.012, m             # the braced step still swung up
        assert m["com_err_final_m"] < 0.0015 and abs(m["com_z_final_m"] - 0.26) < 0.002, m
        swing = [(t, sole_height_m(q)[2]) for t, q, _ in sent
                 if 0.5 < t - walk.t0 < 1.0]         # the braced left swing, all cycles
        speed = max(abs(z1 - z0) / (t1 - t0) for (t0, z0), (t1, z1) in zip(swing, swing[1:]))
        stop_peak = 1.5 * bridge.cfg.walker.step_height_m / bridge.cfg.stop_lower_s
        assert speed <= 1.1 * stop_peak, (speed, stop_peak)
        assert all(np.isfinite(q).all() for _, q, _ in sent)
