"""A parameter change's model rebuild (the MPC's condensed QP and its stability report) in a
worker process at a lower CPU priority, so that rebuilding never competes with the 60 Hz tick
for the server's interpreter (its GIL) or, on a busy machine, for a CPU: an operator dragging a
slider asks for several rebuilds a second.

The worker (``python -m server.pair.rebuild``: pickled ``(pair, mpc)`` in on stdin, the pickled
result out on stdout) starts on the first rebuild; until it is up, and should it die, rebuilds
run in the calling thread as before (the next rebuild starts a new worker).
"""

from __future__ import annotations

import os
import pickle
import select
import struct
import subprocess
import sys
import threading

from controller.mpc import CentralizedController
from controller.params import MpcParams, PairParams
from controller.stability import StabilityReport, stability_report

WORKER_NICE = 5             # the worker's niceness: the tick's process always goes first
_HEADER = struct.Struct("<Q")


def build_here(pair: PairParams, mpc: MpcParams) -> tuple[CentralizedController, StabilityReport]:
    """The rebuild itself: the controller for ``pair`` and ``mpc`` and its stability report."""
    return CentralizedController(pair, mpc), stability_report(pair, mpc)


def _send(stream, obj: object) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def _receive(stream) -> object:
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        raise EOFError("the rebuild worker closed its pipe")
    (n,) = _HEADER.unpack(head)
    return pickle.loads(stream.read(n))


class _Worker:
    """One worker process; ``ready`` once it said so (its imports done)."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "server.pair.rebuild"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, preexec_fn=lambda: os.nice(WORKER_NICE))
        self.ready = False

    def poll_ready(self) -> bool:
        if not self.ready and self.proc.poll() is None and \
                select.select([self.proc.stdout], [], [], 0.0)[0]:
            self.ready = _receive(self.proc.stdout) == "ready"
        return self.ready

    def build(self, pair: PairParams, mpc: MpcParams):
        _send(self.proc.stdin, (pair, mpc))
        ok, value = _receive(self.proc.stdout)
        if not ok:
            raise value
        return value


_lock = threading.Lock()          # one rebuild at a time through the worker
_worker: _Worker | None = None


def build(pair: PairParams, mpc: MpcParams) -> tuple[CentralizedController, StabilityReport]:
    """:func:`build_here` in the worker process (the calling thread waits, the GIL is free).

    Args:
        pair: the pair's parameters.
        mpc: the MPC's parameters.
    Returns:
        The controller and its stability report.
    Raises:
        ValueError: the parameters are refused (as :func:`build_here` would).
    """
    global _worker
    with _lock:
        if _worker is None or _worker.proc.poll() is not None:
            _worker = _Worker()
        if not _worker.poll_ready():                  # still starting: here, as before
            return build_here(pair, mpc)
        try:
            return _worker.build(pair, mpc)
        except (EOFError, OSError, pickle.UnpicklingError):
            _worker.proc.kill()
            _worker = None
    return build_here(pair, mpc)


def _serve() -> None:
    """The worker's loop: a request in, its result (or its exception) out, until EOF."""
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    _send(out, "ready")
    while True:
        try:
            pair, mpc = _receive(inp)
        except EOFError:
            return
        try:
            _send(out, (True, build_here(pair, mpc)))
        except Exception as exc:      # noqa: BLE001 - the caller re-raises it
            _send(out, (False, exc))


if __name__ == "__main__":
    _serve()
