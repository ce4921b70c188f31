"""A cut link, not a killed process: the server reaches the bridges' Zenoh session through a TCP
relay on 127.0.0.1 that stops forwarding bytes mid-walk without closing its sockets (packets
just stop: no FIN, no liveliness change within the lease). Only the command deadline can stop
the robot sides. No timing assertions: `tandem bench cut --method relay` prints the numbers."""

from __future__ import annotations

import time

from procs import free_port
from test_bridge import Streamer, all_finite
from test_bridge_com import ForwardWalk
from test_transport import wait_until

from robots.backends.mock import MockBackend
from robots.bridge import Bridge, BridgeConfig, Safety
from robots.wire import topics
from server.bench.cut import Relay
from server.net.transport import Node, default_config


def test_a_cut_link_mid_walk_brings_both_robot_sides_to_safe() -> None:
    port = free_port()
    with Node("cut", "server", default_config(listen=f"tcp/127.0.0.1:{port}")) as server:
        relay = Relay(port)
        live = server.liveliness()
        try:
            cfg = default_config(connect=f"tcp/127.0.0.1:{relay.port}", mode="client")
            with Node("cut", "sim", cfg) as robots:
                mocks = {r: MockBackend() for r in (1, 2)}
                bridges = {r: Bridge(mocks[r], BridgeConfig(robot=r, pair="cut"), robots)
                           for r in (1, 2)}
                for b in bridges.values():
                    b.start()
                try:
                    assert wait_until(lambda: "sim" in live.alive(), 10.0)
                    assert wait_until(lambda: all(b.state is Safety.IDLE
                                                  for b in bridges.values()))
                    walks = {1: ForwardWalk(1, com0=(0.1, 0.02)),
                             2: ForwardWalk(2, com0=(0.8, 0.0))}
                    streams = [Streamer(lambda c, r=r: server.publish(
                        topics.cmd_key("cut", r), c), make=walks[r].command) for r in (1, 2)]
                    for s in streams:
                        s.__enter__()
                    try:
                        assert wait_until(lambda: all(b.state is Safety.WALKING
                                                      for b in bridges.values()), 5.0)
                        time.sleep(max(0.0, 0.65 - (time.monotonic() - walks[1].t0)))
                        assert all(b.state is Safety.WALKING for b in bridges.values())
                        sent = relay.forwarded
                        relay.cut()                   # mid-swing: the left foot is up
                        assert wait_until(lambda: all(b.state is Safety.SAFE
                                                      for b in bridges.values()), 3.0)
                        assert relay.forwarded == sent     # nothing crossed the cut
                    finally:
                        for s in streams:
                            s.stop()
                    for r, b in bridges.items():
                        seq = [s for _, s, _ in b.transitions]
                        assert seq == [Safety.IDLE, Safety.STANDING, Safety.WALKING,
                                       Safety.STOPPING, Safety.SAFE], (r, b.transitions)
                        assert "watchdog" in b.stop_reason, b.stop_reason
                        assert b.ik_failures == 0
                    assert bridges[1].drive.braces >= 1   # it braced, then stopped
                finally:
                    for b in bridges.values():
                        b.stop()
                for m in mocks.values():
                    assert len(m.writes) > 50 and all_finite(m.writes)
        finally:
            relay.close()
