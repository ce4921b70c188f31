"""``tandem bridge``: the thin robot-side process for one real NAO (or the mock)."""

from __future__ import annotations

import argparse
import gc
import time


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``bridge`` sub-command."""
    p = subparsers.add_parser(
        "bridge", help="robot-side bridge: Zenoh commands → LoLA / NAOqi / mock, state back",
        description="Subscribes to tandem/<pair>/robot/<N>/cmd, sends joint targets to the "
                    "backend, publishes tandem/<pair>/robot/<N>/state; owns the safe stop.")
    p.add_argument("--robot", type=int, choices=(1, 2), required=True)
    p.add_argument("--backend", choices=("lola", "naoqi", "mock"), default="mock")
    p.add_argument("--lola-socket", default="/tmp/robocup", help="LoLA UNIX socket path")
    p.add_argument("--naoqi-url", default="tcp://127.0.0.1:9559", help="NAOqi address")
    from server.app.process import add_cpus_argument, add_zenoh_arguments
    add_zenoh_arguments(p, None)     # connects to the server, tcp/127.0.0.1:7447 by default
    add_cpus_argument(p)
    p.add_argument("--duration-s", type=float, default=None, help="stop after this many s")
    p.add_argument("--log-level", default="INFO")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the bridge until SIGINT/SIGTERM (or ``--duration-s``); returns an exit code."""
    from robots.backends import make_backend
    from robots.bridge import Bridge, BridgeConfig
    from server.app.process import SERVER, open_node, start_process, zenoh_config
    stop = start_process(args.log_level, "tandem.bridge", args.cpus)
    options = {"lola": {"socket_path": args.lola_socket},
               "naoqi": {"url": args.naoqi_url}, "mock": {}}[args.backend]
    backend = make_backend(args.backend, **options)
    config = zenoh_config(args, None, f"bridge-{args.robot}", robot_side=True)
    with open_node(args, f"bridge{args.robot}", config, (SERVER,),
                   role=f"bridge-{args.robot}") as node:
        bridge = Bridge(backend, BridgeConfig(robot=args.robot, pair=args.pair), node)
        gc.collect()
        gc.freeze()     # no long full-heap collections in the robot-side cycle
        bridge.run(stop, duration_s=args.duration_s)
    if args.backend == "naoqi":
        time.sleep(0.2)         # let libqi's threads wind down (it can abort at a fast exit)
    return 0
