"""``tandem record --pair ID FILE.mcap``: record a pair's Zenoh topics from any peer.

Ctrl-C, SIGTERM or ``--duration`` end the recording and finish the file (summary and index);
``kill -9`` leaves a file readable up to the last flush (≤ 0.5 s before; ``tandem replay
--recover``).

It subscribes to each key of the pair's topic table by name. A topic a running pair publishes
every tick (both states, both commands, status, diag) that has had no message
:data:`SILENT_AFTER_S` after start is named in a warning, and again in the summary.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import threading
import time
from pathlib import Path
from types import FrameType

SILENT_AFTER_S = 2.0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record a pair's Zenoh topics to MCAP (from any peer)")
    p.add_argument("file", type=Path, help="output .mcap")
    p.add_argument("--pair", required=True, help="pair id (tandem/<pair>/...)")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("--listen", metavar="ENDPOINT", help="Zenoh endpoint to listen on "
                   "(default an ephemeral loopback port)")
    p.add_argument("--allow-remote", action="store_true",
                   help="allow non-loopback Zenoh endpoints (a real deployment)")
    from server.app.process import add_secure_arguments
    add_secure_arguments(p)
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--flush-interval", type=float, default=0.5, metavar="S",
                   help="flush to disk at least every S seconds (default 0.5)")
    p.add_argument("--quiet", action="store_true", help="no progress line every 5 s")
    p.set_defaults(func=run_record)


def run_record(args: argparse.Namespace) -> int:
    from server.app.process import ROBOT_STATES, SERVER, open_node
    from server.net.transport import default_config
    from server.record.recorder import ZenohRecorder

    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    logging.basicConfig(level=logging.INFO,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    deadline = time.monotonic() + args.duration if args.duration else None
    try:
        from server.app.process import identity_of, zenoh_mode
        cfg = default_config(listen=args.listen, connect=args.connect, mode=zenoh_mode(args),
                             identity=identity_of(args, "recorder"),
                             allow_remote=args.allow_remote)
        with open_node(args, f"recorder-{os.getpid()}", cfg, (SERVER, *ROBOT_STATES),
                       role="recorder") as node, \
                ZenohRecorder(node, args.pair, args.file,
                              flush_interval_s=args.flush_interval) as rec:
            print(f"recording pair {args.pair!r} to {args.file} (Ctrl-C to stop)", flush=True)
            started = time.monotonic()
            next_report = started + 5.0
            warned: set[str] = set()
            while not stop.is_set():
                now = time.monotonic()
                if deadline is not None and now >= deadline:
                    break
                if now - started >= SILENT_AFTER_S:
                    warned = _warn_silent(rec.silent(), warned, now - started)
                if not args.quiet and now >= next_report:
                    st = rec.stats()
                    print(f"  {st['written']} messages, {st['bytes'] / 1e3:.0f} kB, "
                          f"{st['dropped']} dropped, {sum(st['malformed'].values())} malformed",
                          flush=True)
                    next_report = now + 5.0
                stop.wait(0.05 if deadline is None else min(0.05, max(0.0, deadline - now)))
        st = rec.stats()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    print(f"wrote {args.file}: {st['written']} messages on {len(st['topics'])} topics, "
          f"{st['bytes'] / 1e3:.0f} kB, {st['dropped']} dropped, "
          f"{sum(st['malformed'].values())} malformed", flush=True)
    if st["silent"]:
        print(f"no message on {len(st['silent'])} expected topics: {', '.join(st['silent'])}",
              flush=True)
    return 0


def _warn_silent(silent: list[str], warned: set[str], after_s: float) -> set[str]:
    """Warn once about the keys newly silent, note those that have spoken since; returns the
    keys now warned about."""
    new = [k for k in silent if k not in warned]
    if new:
        print(f"warning: no message after {after_s:.0f} s on {', '.join(new)}", flush=True)
    spoke = sorted(warned - set(silent))
    if spoke:
        print(f"  now receiving {', '.join(spoke)}", flush=True)
    return set(silent)
