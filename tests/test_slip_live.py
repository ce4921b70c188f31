"""The pair survives a slip, live: real `tandem serve --headless` and `tandem sim` processes on
loopback; the simulator slips one robot by 2 cm over ``SimControl`` (as the console's *Slip
robot N* does) while the pair walks. The server's closed loop (Δ from the arms, the frame
observer, robot 2 commanded in its own frame) must bring the measured Δ back within 5 mm in
6 s, the FSM back to NOMINAL for good, with no halt."""

from __future__ import annotations

import threading
import time

import pytest
from procs import running_pair, wait_for
from test_server_e2e import goal, start

from robots.wire import schemas, topics

SETTLE_S = 6.0
WATCH_S = 10.0          # after the slip


# each robot, each sign once (the in-process slip scenarios run more, faster than real time)
@pytest.mark.parametrize("robot,value", [(2, 0.02), (1, -0.02)])
def test_slip_recovers_live(tmp_path, robot, value):
    with running_pair(tmp_path) as pair:
        w = start(pair)
        lock = threading.Lock()
        diags: list[tuple[float, schemas.Diag]] = []

        def on_diag(m):
            with lock:
                diags.append((time.monotonic(), m))
        pair.node.subscribe(topics.diag_key(pair.name), "diag", on_diag)
        goal(pair, 1, velocity=(0.03, 0.0, 0.0))
        assert wait_for(lambda: diags and diags[-1][1].walking, 10.0), pair.log("server")
        time.sleep(2.0)
        t_slip = time.monotonic()
        pair.node.publish(topics.simctl_key(pair.name), schemas.SimControl(
            seq=1, stamp_s=time.time(), operator="tester", action="slip", robot=robot,
            value=value))
        time.sleep(WATCH_S)
        with lock:
            after = [(t - t_slip, d) for t, d in diags if t >= t_slip]
        with w.lock:
            halted = [m.state for t, m in w.status if t >= t_slip and m.state != "RUNNING"]
        assert not halted, f"{halted[:3]}\n{pair.log('server')}"
        seen = [abs(d.rel_disp_measured_m) for _, d in after if d.rel_disp_measured_m is not None]
        assert max(seen) > 0.01, "the slip never showed in the measured Δ"
        assert max(d.slips_detected for _, d in after) >= 1
        late = [d for dt, d in after if dt >= SETTLE_S]
        assert len(late) > 30, "too few diagnostics after settling"
        worst = max(abs(d.rel_disp_measured_m) for d in late)
        assert worst <= 0.005, f"measured |Δ| {worst * 1000:.1f} mm after {SETTLE_S} s"
        assert all(d.fsm_state == 1 for d in late), sorted({d.fsm_state for d in late})
        assert all(d.walking for d in late)
        assert all(d.mass_est_kg is not None and abs(d.mass_est_kg - 1.0) < 0.15 for d in late)
