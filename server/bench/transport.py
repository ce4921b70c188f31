"""``tandem bench transport``: server → robot-side command latency over Zenoh on loopback,
against a raw loopback TCP socket measured in the same run, plus the server tick time.

The bench process runs the server's real per-tick work (:class:`PairController` walking the
pair, then one :class:`RobotCommand` per robot handed to the server's outbox thread,
:class:`~server.live.outbox.Outbox`, which validates, encodes and publishes them) at 60 Hz. A
receiver subprocess, standing in for the robot side, decodes and validates each command on
arrival and records ``arrival − stamp`` (both processes read the same system clock). Every tick
the same bytes also go, from the same outbox thread and in alternating order with the Zenoh
put, over a plain TCP connection to the same receiver: the reference. The server tick is
reported as wall time, as its thread's CPU time (what the OS gave other processes left out)
and per stage (``Diag.stage_s``'s estimation, plan, MPC and compliance, and ``commands``: the
two commands built and handed over). The latency is from the command's stamp (made on the
tick) to its arrival, so it includes the hand-over to the outbox thread, on both paths.

``--secure`` adds a third path in the same run: the same command from a client with the
server's certificate, over mutual TLS through a secured ``tandem router`` (keys made for the
run, the access control of :mod:`server.net.acl`), to a client with bridge-1's certificate; it is
compared with the plain Zenoh TCP peer-to-peer path.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator

import numpy as np

from robots.wire import schemas, topics
from server.net import transport


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--messages", type=int, default=10_000, help="commands per robot link")
    p.add_argument("--rate", type=float, default=60.0, help="Hz")
    p.add_argument("--record", default=None, metavar="FILE.mcap",
                   help="also record every message to this file during the run (to compare "
                        "the server tick with and without recording)")
    p.add_argument("--secure", action="store_true",
                   help="also send each command over mutual TLS through a secured router")
    p.add_argument("--keys", default=None, help=argparse.SUPPRESS)
    p.add_argument("--router", default=None, help=argparse.SUPPRESS)
    p.add_argument("--role", choices=("bench", "receiver"), default="bench",
                   help=argparse.SUPPRESS)
    p.add_argument("--zenoh-port", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--tcp-port", type=int, default=0, help=argparse.SUPPRESS)
    p.add_argument("--pair", default="bench", help=argparse.SUPPRESS)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _secure_config(args: argparse.Namespace, role: str):
    from server.net.keys import Identity
    return transport.default_config(connect=[args.router], mode="client",
                                    identity=Identity.of(args.keys, args.pair, role))


def _receiver(args: argparse.Namespace) -> dict:
    lat: dict[str, list[float]] = {"zenoh": [], "tls": []}
    seqs: dict[str, set[int]] = {"zenoh": set(), "tls": set()}
    tcp_lat: list[float] = []
    lock = threading.Lock()
    srv = socket.create_server(("127.0.0.1", args.tcp_port))
    cfg = transport.default_config(connect=[f"tcp/127.0.0.1:{args.zenoh_port}"])
    with contextlib.ExitStack() as stack:
        nodes = {"zenoh": stack.enter_context(transport.Node(args.pair, "bench-receiver", cfg))}
        if args.router:
            nodes["tls"] = stack.enter_context(
                transport.Node(args.pair, "bridge1", _secure_config(args, "bridge-1")))
        for path, node in nodes.items():
            def on_cmd(msg: schemas.RobotCommand, path: str = path) -> None:
                now = time.time()
                with lock:
                    lat[path].append(now - msg.stamp_s)
                    seqs[path].add(msg.seq)
            node.subscribe(topics.cmd_key(args.pair, 1), "cmd", on_cmd, expect_robot=1)
        print("ready", flush=True)
        conn, _ = srv.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        buf = b""
        while True:
            chunk = conn.recv(65536)
            if not chunk:
                break
            buf += chunk
            while len(buf) >= 4:
                (n,) = struct.unpack("!I", buf[:4])
                if len(buf) < 4 + n:
                    break
                payload, buf = buf[4:4 + n], buf[4 + n:]
                msg = schemas.decode("cmd", payload)
                tcp_lat.append(time.time() - msg.stamp_s)
        time.sleep(0.5)             # let the last Zenoh samples land
    with lock:
        return {"zenoh_s": lat["zenoh"], "zenoh_seqs": len(seqs["zenoh"]), "tcp_s": tcp_lat,
                "tls_s": lat["tls"], "tls_seqs": len(seqs["tls"])}


@contextlib.contextmanager
def _secured_router(pair: str) -> Iterator[tuple[str, str]]:
    """A secured ``tandem router`` on a free loopback port with keys made for this run;
    yields (keys dir, endpoint)."""
    from server.net.keys import init_keys
    with tempfile.TemporaryDirectory(prefix="tandem-bench-keys-") as keys_dir:
        init_keys(keys_dir, [pair])
        endpoint = f"tls/127.0.0.1:{_free_port()}"
        proc = subprocess.Popen([sys.executable, "-m", "server.app.cli", "router", "--secure",
                                 keys_dir, "--pair", pair, "--listen", endpoint,
                                 "--log-level", "WARNING"], stdout=subprocess.DEVNULL)
        try:
            yield keys_dir, endpoint
        finally:
            proc.terminate()
            proc.wait(timeout=10)


class _WithRawTcp:
    """The bench's Zenoh node as the outbox sees it: robot 1's command, encoded once, goes both
    as a Zenoh put and over the raw TCP reference, in alternating order (neither path always
    waits for the other)."""

    def __init__(self, node: transport.Node, sock: socket.socket, key: str):
        self.node, self.sock, self.key = node, sock, key
        self.count = 0

    def publish(self, key: str, msg, *, reliable: bool = True) -> None:
        data = schemas.encode(msg)
        if key != self.key:
            self.node.publish_encoded(key, data, reliable=reliable)
            return
        self.count += 1
        framed = struct.pack("!I", len(data)) + data
        if self.count % 2:
            self.sock.sendall(framed)
        self.node.publish_encoded(key, data, reliable=reliable)
        if not self.count % 2:
            self.sock.sendall(framed)


def _stats_ms(x: list[float]) -> dict[str, float]:
    a = np.array(x) * 1e3
    return {"p50_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)),
            "max_ms": float(a.max()), "count": int(len(a))}


def _timed_publish(node: transport.Node, key: str, msg: schemas.RobotCommand
                   ) -> tuple[float, float]:
    """(wall s, thread CPU s) of one publish."""
    start, c_start = time.perf_counter(), time.thread_time()
    node.publish(key, msg)
    return time.perf_counter() - start, time.thread_time() - c_start


def run_bench_transport(args: argparse.Namespace) -> dict:
    if args.role == "receiver":
        print(json.dumps(_receiver(args)), flush=True)
        return {}
    from controller import planner as lp
    from server.live.loop import COMMAND_VALIDITY_S
    from server.live.outbox import Outbox
    from server.live.rate import RateLimiter
    from server.pair.controller import PairController, make_command
    from server.pair.setup import Setup
    zport, tport = _free_port(), _free_port()
    cfg = transport.default_config(listen=[f"tcp/127.0.0.1:{zport}"])
    with contextlib.ExitStack() as stack:
        node = stack.enter_context(transport.Node(args.pair, "server", cfg))
        receiver = ["--zenoh-port", str(zport), "--tcp-port", str(tport), "--pair", args.pair]
        secure_node = None
        if args.secure:
            args.keys, args.router = stack.enter_context(_secured_router(args.pair))
            secure_node = stack.enter_context(
                transport.Node(args.pair, "server", _secure_config(args, "server")))
            receiver += ["--keys", args.keys, "--router", args.router]
        proc = subprocess.Popen(
            [sys.executable, "-m", "server.app.cli", "bench", "transport", "--role", "receiver",
             *receiver],
            stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        assert proc.stdout.readline().strip() == "ready"
        sock = socket.create_connection(("127.0.0.1", tport))
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        recorder = None
        if args.record:
            from server.record.recorder import ZenohRecorder
            recorder = ZenohRecorder(node, args.pair, args.record)
        time.sleep(1.0)             # Zenoh subscription propagation
        seq = 0
        ctrl = PairController(Setup())
        ctrl.set_command(lp.VelocityCommand(0.03))
        rate = RateLimiter(args.rate)
        key = topics.cmd_key(args.pair, 1)
        outbox = Outbox(_WithRawTcp(node, sock, key), args.pair)     # as ServerLoop's
        outbox.start()
        # as ServerLoop.run does: a 1 ms GIL switch interval, and what is built so far frozen
        # out of the collector's way (a full pass over it takes ~50 ms)
        sys.setswitchinterval(0.001)
        gc.collect()
        gc.freeze()
        ticks: list[float] = []
        cpu: list[float] = []       # the tick thread's CPU time: leaves out what the OS gave others
        stages: dict[str, list[float]] = {}     # Diag.stage_s of each tick, and the rest
        t0 = time.monotonic()
        for k in range(args.messages):
            rate.tick_started()
            start, c_start = time.perf_counter(), time.thread_time()
            out = ctrl.tick(time.monotonic() - t0, rate.period_s, (None, None))
            seq += 2
            cmd1 = make_command(1, seq - 1, "com", out.robots[0], validity_s=COMMAND_VALIDITY_S)
            extra = extra_cpu = 0.0     # the TLS path's publish, not part of a server tick
            if secure_node is not None and k % 2:       # alternate which path goes first
                extra, extra_cpu = _timed_publish(secure_node, key, cmd1)
            outbox.send(1, cmd1)
            if secure_node is not None and not k % 2:
                extra, extra_cpu = _timed_publish(secure_node, key, cmd1)
            outbox.send(2, make_command(2, seq, "com", out.robots[1],
                                        validity_s=COMMAND_VALIDITY_S))
            ticks.append(time.perf_counter() - start - extra)
            cpu.append(time.thread_time() - c_start - extra_cpu)
            for name, v in (*out.stage_s.items(),
                            ("commands", ticks[-1] - sum(out.stage_s.values()))):
                stages.setdefault(name, []).append(v)
            rate.sleep()
            if k % 600 == 0:
                print(f"  {k}/{args.messages} commands", file=sys.stderr, flush=True)
        outbox.flush()
        outbox.close()
        superseded = outbox.superseded
        sock.close()
        if recorder is not None:
            recorder.close()
        res = json.loads(proc.communicate(timeout=30)[0].strip().splitlines()[-1])
    z, t = _stats_ms(res["zenoh_s"]), _stats_ms(res["tcp_s"])
    tick = _stats_ms(ticks)
    tick_cpu = _stats_ms(cpu)
    report = {
        "messages": args.messages, "rate_hz": args.rate, "recording": bool(args.record),
        "zenoh": z, "raw_tcp": t, "lost": args.messages - res["zenoh_seqs"],
        "superseded": superseded,
        "server_tick": tick, "server_tick_cpu": tick_cpu,
        "server_tick_stages": {name: _stats_ms(v) for name, v in stages.items()},
        "ratio_p99_zenoh_over_tcp": z["p99_ms"] / t["p99_ms"],
        "targets": {"p50_ms<=1": z["p50_ms"] <= 1.0,
                    "p99_within_1.5x_tcp": z["p99_ms"] <= 1.5 * t["p99_ms"],
                    "lost==0": args.messages == res["zenoh_seqs"],
                    "tick_p99_ms<=1": tick["p99_ms"] <= 1.0},
    }
    if args.secure:
        s_ = _stats_ms(res["tls_s"]) if res["tls_s"] else {"p99_ms": float("nan"), "count": 0}
        report["zenoh_tls_router"] = s_
        report["lost_tls"] = args.messages - res["tls_seqs"]
        report["ratio_p99_tls_router_over_plain"] = s_["p99_ms"] / z["p99_ms"]
        report["targets"]["tls_p99_within_1.5x_plain"] = s_["p99_ms"] <= 1.5 * z["p99_ms"]
        report["targets"]["tls_lost==0"] = report["lost_tls"] == 0
    print(f"zenoh   p50 {z['p50_ms']:.3f} ms  p99 {z['p99_ms']:.3f} ms  max {z['max_ms']:.3f} ms"
          f"  ({z['count']} received, {report['lost']} lost, {superseded} superseded)")
    print(f"raw tcp p50 {t['p50_ms']:.3f} ms  p99 {t['p99_ms']:.3f} ms  max {t['max_ms']:.3f} ms")
    print(f"server tick p50 {tick['p50_ms']:.3f} ms  p99 {tick['p99_ms']:.3f} ms  "
          f"max {tick['max_ms']:.3f} ms; p99 ratio zenoh/tcp {report['ratio_p99_zenoh_over_tcp']:.2f}")
    print(f"server tick CPU (its thread) p50 {tick_cpu['p50_ms']:.3f} ms  p99 "
          f"{tick_cpu['p99_ms']:.3f} ms  max {tick_cpu['max_ms']:.3f} ms")
    print("server tick stages p50 / p99 ms: " + ", ".join(
        f"{name} {st['p50_ms']:.3f} / {st['p99_ms']:.3f}"
        for name, st in report["server_tick_stages"].items()))
    if args.secure:
        s_ = report["zenoh_tls_router"]
        print(f"tls via router p50 {s_.get('p50_ms', float('nan')):.3f} ms  p99 "
              f"{s_['p99_ms']:.3f} ms  ({s_['count']} received, {report['lost_tls']} lost); "
              f"p99 ratio tls-router/plain {report['ratio_p99_tls_router_over_plain']:.2f}")
    return report
