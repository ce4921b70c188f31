"""03 — Drive a running ``tandem serve`` from a Zenoh peer of your own.

Opens a Zenoh session next to a running server (e.g. the one ``make run`` starts: ``tandem
serve`` on ``tcp/127.0.0.1:7447``, pair ``default``), waits for its ``ServerStatus`` on
``tandem/<pair>/server/status``, sends a velocity ``Goal`` on ``tandem/<pair>/server/goal``
(what the console's *Forward* button sends), prints the server's status twice a second while the
pair walks, then sends the stop goal (velocity 0, 0, 0). Every message goes through the same
versioned schemas as the server's own (``robots.wire.schemas``) and is validated on receipt.

Run it from the repository root, with ``make run`` (or ``tandem serve`` + ``tandem sim``)
running in another terminal::

    .venv/bin/python examples/03_zenoh_peer.py                        # 0.03 m/s for 5 s
    .venv/bin/python examples/03_zenoh_peer.py --velocity 0 0 0.1 --seconds 3   # turn
    .venv/bin/python examples/03_zenoh_peer.py --connect tcp/127.0.0.1:7447 --pair default

Exit codes: 0 when the server answered and the goals were sent; 2 (``NO_SERVER``) when no
server status arrived within ``--timeout`` seconds (default 5), with a message saying so —
``--timeout 1`` makes a quick check of whether a server is there. A server that is HALTED or
E-STOP refuses goals (its ``Diag.last_command`` says why): release it in the console first.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time

from robots.wire import schemas, topics
from server.net import transport

NO_SERVER = 2
OPERATOR = "example-03"


class StatusWatch:
    """The latest ``ServerStatus`` and ``Diag`` heard, set from Zenoh's threads."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.status: schemas.ServerStatus | None = None
        self.diag: schemas.Diag | None = None
        self.heard = threading.Event()

    def on_status(self, msg: schemas.ServerStatus) -> None:
        with self.lock:
            self.status = msg
        self.heard.set()

    def on_diag(self, msg: schemas.Diag) -> None:
        with self.lock:
            self.diag = msg

    def line(self) -> str:
        with self.lock:
            s, d = self.status, self.diag
        if s is None:
            return "no status"
        links = ", ".join(f"robot {li.robot} {li.safety or '?'}" for li in s.links)
        text = f"{s.state:8s} fsm {s.fsm_state}  {links}"
        if d is not None:
            text += f"  last command {d.last_command!r} by {d.last_operator or '-'}"
        return text + (f"  ({s.message})" if s.message else "")


def send_goal(node: transport.Node, pair: str, seq: int,
              velocity: tuple[float, float, float]) -> None:
    node.publish(topics.goal_key(pair), schemas.Goal(
        seq=seq, stamp_s=time.time(), operator=OPERATOR, velocity=velocity))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pair", default="default", help="pair name (tandem/<pair>/...)")
    ap.add_argument("--connect", default=f"tcp/127.0.0.1:{transport.DEFAULT_PORT}",
                    help="the server's Zenoh endpoint (loopback)")
    ap.add_argument("--velocity", type=float, nargs=3, default=(0.03, 0.0, 0.0),
                    metavar=("VX", "VY", "WZ"), help="m/s, m/s, rad/s (default 0.03 0 0)")
    ap.add_argument("--seconds", type=float, default=5.0, help="walk this long, then stop")
    ap.add_argument("--timeout", type=float, default=5.0,
                    help=f"wait this long for the server's status; exit {NO_SERVER} if none")
    args = ap.parse_args(argv)

    cfg = transport.default_config(connect=[args.connect])     # a peer on 127.0.0.1
    watch = StatusWatch()
    with transport.Node(args.pair, "example", cfg) as node:
        node.subscribe(topics.status_key(args.pair), "status", watch.on_status)
        node.subscribe(topics.diag_key(args.pair), "diag", watch.on_diag)
        if not watch.heard.wait(args.timeout):
            print(f"no tandem serve answered on {topics.status_key(args.pair)} via "
                  f"{args.connect} within {args.timeout:g} s: start one (`make run`, or "
                  f"`tandem serve` + `tandem sim`) or pass --connect/--pair", file=sys.stderr)
            return NO_SERVER
        print(f"server: {watch.line()}")
        velocity = tuple(args.velocity)
        send_goal(node, args.pair, 1, velocity)
        print(f"sent Goal(velocity={velocity}) as {OPERATOR!r}")
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            time.sleep(0.5)
            print(f"  {watch.line()}")
        send_goal(node, args.pair, 2, (0.0, 0.0, 0.0))
        time.sleep(0.5)
        print(f"sent the stop goal; server: {watch.line()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
