"""``tandem replay FILE.mcap``: summary, figures, viser export, or the console in replay mode.

``--plot out.png`` and ``--export out.viser`` work offline. Without them the console opens in
replay mode through ``server.console.replay.run_replay(recording, args)`` (owned by the console);
until that module exists the command says so and exits 2. Nothing here opens a Zenoh session.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from pathlib import Path

CONSOLE_REPLAY = "server.console.replay"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="replay an MCAP recording (summary, plot, viser export, "
                                      "console)")
    p.add_argument("file", type=Path, help="a recording written by tandem (serve --record, "
                                           "record, demos)")
    p.add_argument("--plot", type=Path, metavar="PNG", help="paper-style ZMP/CoM and Δ figure")
    p.add_argument("--export", type=Path, metavar="FILE.viser",
                   help="viser scene recording for a static page (index.html?playbackPath=...)")
    p.add_argument("--fps", type=float, default=30.0, help="frame rate of --export (default 30)")
    p.add_argument("--summary", action="store_true", help="print the summary and exit")
    p.add_argument("--json", action="store_true", help="print the summary as JSON and exit")
    p.add_argument("--recover", action="store_true",
                   help="read what precedes a truncation or corruption (e.g. after kill -9)")
    p.add_argument("--speed", type=float, default=1.0, help="console replay speed")
    p.add_argument("--port", type=int, default=8080, help="console replay web port")
    p.set_defaults(func=run_replay)


def run_replay(args: argparse.Namespace) -> int:
    from server.record.replay import Recording, ReplayError
    try:
        rec = Recording.open(args.file, recover=args.recover)
        if args.json:
            print(rec.to_json())
            return 0
        print(rec.summary())
        if args.summary:
            return 0
        if args.plot or args.export:
            from server.record import replay_export
            if args.plot:
                s = replay_export.plot_recording(rec, args.plot)
                print(f"wrote {args.plot} ({len(s.t_s)} Diag samples)")
            if args.export:
                n = replay_export.export_viser(rec, args.export, fps=args.fps)
                print(f"wrote {args.export} ({n} frames, {args.export.stat().st_size / 1e3:.0f} "
                      "kB); play it with viser's client: "
                      "index.html?playbackPath=" + args.export.name)
            return 0
    except ReplayError as exc:
        print(f"tandem replay: error: {exc}", file=sys.stderr)
        return 1
    if importlib.util.find_spec(CONSOLE_REPLAY.rsplit(".", 1)[0]) is None or \
            importlib.util.find_spec(CONSOLE_REPLAY) is None:
        print("tandem replay: the console's replay mode is not available yet "
              f"({CONSOLE_REPLAY} missing); use --plot, --export or --summary", file=sys.stderr)
        return 2
    return int(importlib.import_module(CONSOLE_REPLAY).run_replay(rec, args) or 0)
