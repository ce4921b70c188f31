"""Turns in place, live: `tandem serve --headless` + `tandem sim --physics mujoco` on loopback
Zenoh, a goal pose a quarter turn about the object's centre (issue 20 item 5). The pair gets
there with no fall and no halt, upright all along, and where the goal says: the soles creep
while the feet turn (docs/omnidirectional.md), so the plan alone ends short of the goal; the
server closes the goal on the measured pose (``controller.goal_closure``). The half turn and
the other turning goals are walked in both plants by ``tandem scenario goals``
(docs/goal-suite.md): one live quarter turn is what the live processes add to them."""

from __future__ import annotations

import math
import time

from procs import running_pair, wait_for
from test_server_e2e import goal, start

from robots.wire import topics

START = (0.4, 0.0, 0.0)
TRUE_YAW_TOL_RAD = 0.05          # issue 20's yaw_err_rad target
CENTRE_TOL_M = 0.02              # issue 20's centre_err_m target (here: the torsos' midpoint)


def _pair_pose(w) -> tuple[float, float, float]:
    (x1, y1, _), (x2, y2, _) = (w.last_state(r).torso_xyz_m for r in (1, 2))
    return 0.5 * (x1 + x2), 0.5 * (y1 + y2), math.atan2(y2 - y1, x2 - x1)


def test_quarter_turn_in_place_in_physics(tmp_path):
    with running_pair(tmp_path, server_args=("--headless",),
                      sim_args=("--physics", "mujoco")) as pair:
        w = start(pair)
        diag = pair.node.latest(topics.diag_key(pair.name), "diag")
        assert [w.last_state(r).backend for r in (1, 2)] == ["mujoco", "mujoco"]
        t0 = time.monotonic()
        for seq, yaw in ((1, math.pi / 2),):
            goal(pair, seq, pose=(START[0], START[1], yaw))
            assert wait_for(lambda: (d := diag.get()) is not None and d[0].walking, 10.0, 0.05)

            def arrived() -> bool:              # closed on the measured pose too
                d = diag.get()[0]
                return d.goal_reached or d.goal_missed_by is not None \
                    or w.last_status().state != "RUNNING"
            assert wait_for(arrived, 240.0, 0.1), pair.log("server")
            print(f"closure: missed by {diag.get()[0].goal_missed_by} (m, rad; None: reached)")
            status = w.last_status()
            assert status.state == "RUNNING", f"{status.message}\n{pair.log('server')}"
            x, y, heading = _pair_pose(w)
            err = math.remainder(heading - yaw, 2 * math.pi)
            centre = math.hypot(x - START[0], y - START[1])
            print(f"goal yaw {yaw:.3f} rad: true heading error {err * 1000:+.0f} mrad, "
                  f"torsos' midpoint {centre * 1000:.0f} mm off")
            assert abs(err) < TRUE_YAW_TOL_RAD and centre < CENTRE_TOL_M, (yaw, x, y, heading)
        with w.lock:
            states = [m for r in (1, 2) for t, m in w.states[r] if t >= t0]
            halted = [m for t, m in w.status if t >= t0 and m.state != "RUNNING"]
        assert not any(m.fallen for m in states)
        assert min(m.torso_xyz_m[2] for m in states) > 0.28       # upright all along
        assert not halted, halted[0].message
