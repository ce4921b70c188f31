"""Real `tandem serve` / `tandem sim` processes on loopback for end-to-end tests, and a tester
Zenoh node they both connect to (so the tester keeps hearing one when the other dies)."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

from robots.wire import mailboxes, schemas
from server.net import transport

ROOT = Path(__file__).resolve().parents[1]
TANDEM = [sys.executable, "-m", "server.app.cli"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(cond: Callable[[], object], timeout_s: float, period_s: float = 0.01):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(period_s)
    return cond()


@dataclass
class Pair:
    """A running server + simulator and the tester's node."""

    name: str
    node: transport.Node
    tester_port: int
    server_port: int
    procs: dict[str, subprocess.Popen] = field(default_factory=dict)
    logs: dict[str, Path] = field(default_factory=dict)

    def log(self, which: str) -> str:
        return self.logs[which].read_text(errors="replace")[-3000:]

    def kill(self, which: str, sig: int = signal.SIGKILL) -> float:
        """Send ``sig`` to a process; returns the monotonic time it was sent."""
        t = time.monotonic()
        os.kill(self.procs[which].pid, sig)
        return t


def spawn(args: list[str], log: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(TANDEM + args, cwd=ROOT, env=env, stdout=log.open("w"),
                            stderr=subprocess.STDOUT, start_new_session=True)


@contextlib.contextmanager
def running_pair(tmp: Path, server_args: tuple[str, ...] = ("--headless",),
                 with_sim: bool = True, sim_args: tuple[str, ...] = ()) -> Iterator[Pair]:
    name = "t" + uuid.uuid4().hex[:8]
    tp, sp = free_port(), free_port()
    cfg = transport.default_config(listen=[f"tcp/127.0.0.1:{tp}"])
    with transport.Node(name, "tester", cfg) as node:
        pair = Pair(name, node, tp, sp)
        try:
            pair.logs["server"] = tmp / "server.log"
            pair.procs["server"] = spawn(
                ["serve", *server_args, "--pair", name, "--listen", f"tcp/127.0.0.1:{sp}",
                 "--connect", f"tcp/127.0.0.1:{tp}"], pair.logs["server"])
            if with_sim:
                pair.logs["sim"] = tmp / "sim.log"
                pair.procs["sim"] = spawn(
                    ["sim", *sim_args, "--pair", name, "--connect", f"tcp/127.0.0.1:{sp}",
                     "--connect", f"tcp/127.0.0.1:{tp}"], pair.logs["sim"])
            yield pair
        finally:
            for p in pair.procs.values():
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGCONT)
                    p.terminate()
            for p in pair.procs.values():
                try:
                    p.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=5)


class WireNode:
    """A :class:`transport.Node` without Zenoh, for the server loop in process: each publish
    goes through the wire's encode and decode (what a robot side would receive, and what it
    refuses) into :attr:`sent`; nothing arrives."""

    def __init__(self, pair: str) -> None:
        self.pair = pair
        self.rejects = mailboxes.RejectCounter()
        self.sent: list[tuple[str, object]] = []

    def subscribe(self, *args, **kw) -> None:
        pass

    def liveliness(self, on_change=None) -> None:
        pass

    def publish(self, key: str, msg, *, reliable: bool = True) -> None:
        kind = schemas.kind_of(msg)
        self.sent.append((key, schemas.decode(kind, schemas.encode(msg))))
