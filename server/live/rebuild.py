"""The model rebuild of a parameter change, in a process of its own.

A rebuild (:meth:`PairController.build`: the condensed MPC of eq. 15–20 for each axis and the
closed-loop poles) costs about half a second of CPU. In a thread it shared the interpreter and
the cores with the 60 Hz tick, and a dragged slider kept it busy; in a child process at a lower
priority (``nice`` :data:`NICE`) the operating system gives the tick the CPU first and nothing
holds the tick's GIL. The child is ``python -m server.live.rebuild``: set-ups go down its stdin
and built controllers come back on its stdout, pickled (a few MB of matrices); the loop
installs one at a tick boundary (:meth:`PairController.swap`). The child exits when its stdin
closes (the server stopped or died).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import fcntl
import os
import pickle
import queue
import subprocess
import sys
import threading
from typing import Any, BinaryIO

NICE = 10          # the rebuild yields to the tick, the simulator and the bridges
F_SETPIPE_SZ = 1031        # Linux fcntl: a pipe's capacity
PIPE_BYTES = 1 << 20       # the default /proc/sys/fs/pipe-max-size


class Rebuilder:
    """One rebuild at a time, off the tick: :meth:`start` a set-up, :meth:`take` the result.

    The tick only queues the set-up: a thread of this object's own (started once) writes it to
    the child and waits for the reply, so no process or thread starts and nothing is pickled in
    the tick.
    """

    def __init__(self) -> None:
        self._child: subprocess.Popen | None = None
        self._future: concurrent.futures.Future | None = None
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._worker: threading.Thread | None = None
        self.building: Any = None          # the set-up being built (None: none)

    @property
    def busy(self) -> bool:
        """A rebuild is running (its result not yet taken)."""
        return self._future is not None and not self._future.done()

    def prepare(self) -> None:
        """Start the child and the thread that talks to it now (the child's start costs the
        caller ~20 ms: a loop calls this before its first tick, not in the first rebuild's)."""
        if self._worker is None:
            self._child = self._spawn()
            self._worker = threading.Thread(target=self._work, name="tandem-rebuild",
                                            daemon=True)
            self._worker.start()

    def start(self, setup: Any) -> None:
        """Queue ``setup`` (a :class:`~server.pair.setup.Setup`) for the child to build; one
        rebuild at a time."""
        if self.busy:
            raise RuntimeError("a rebuild is already running")
        self.prepare()
        self.building = setup
        self._future = concurrent.futures.Future()
        self._jobs.put((setup, self._future))

    def take(self) -> tuple[Any, Any] | None:
        """``(setup, built)`` once the running rebuild is done (None before, or if none ran).

        Raises:
            Exception: what the build raised (the old model stays; the caller reports it).
        """
        if self._future is None or not self._future.done():
            return None
        future, self._future, self.building = self._future, None, None
        return future.result()

    def close(self) -> None:
        """Stop the thread and the child process (a running rebuild is abandoned)."""
        if self._worker is not None:
            self._jobs.put(None)
            self._worker.join(timeout=2.0)
            self._worker = None
        self._end_child()
        self._future = self.building = None

    # --- the thread and the child ----------------------------------------------------------------
    @staticmethod
    def _spawn() -> subprocess.Popen:
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
        child = subprocess.Popen([sys.executable, "-m", "server.live.rebuild"],
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env,
                                 close_fds=True)
        with contextlib.suppress(OSError):    # a reply in a few reads, not ~65 of 64 KiB
            fcntl.fcntl(child.stdout.fileno(), F_SETPIPE_SZ, PIPE_BYTES)
        return child

    def _end_child(self) -> None:
        child, self._child = self._child, None
        if child is None:
            return
        try:
            child.stdin.close()
        except OSError:
            pass
        try:
            child.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
        child.stdout.close()

    def _work(self) -> None:
        while (job := self._jobs.get()) is not None:
            setup, future = job
            try:
                if self._child is None or self._child.poll() is not None:
                    self._end_child()
                    self._child = self._spawn()      # it died: a new one for this rebuild
                pickle.dump(setup, self._child.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                self._child.stdin.flush()
                kind, payload = pickle.load(self._child.stdout)
            except (EOFError, OSError, pickle.PickleError) as exc:
                future.set_exception(RuntimeError(f"the rebuild process failed: {exc!r}"))
                continue
            if kind == "ok":
                future.set_result(payload)
            else:
                future.set_exception(ValueError(payload))


def serve(stdin: BinaryIO, stdout: BinaryIO) -> None:
    """The child's loop: build each set-up read from ``stdin``; ``("ok", (setup, built))`` or
    ``("error", message)`` back on ``stdout``; returns when ``stdin`` closes."""
    from server.pair.controller import PairController
    while True:
        try:
            setup = pickle.load(stdin)
        except EOFError:
            return
        try:
            reply: tuple[str, Any] = ("ok", (setup, PairController.build(setup.pair, setup.mpc)))
        except Exception as exc:    # noqa: BLE001 - reported to the server, which keeps its model
            reply = ("error", f"{type(exc).__name__}: {exc}")
        pickle.dump(reply, stdout, protocol=pickle.HIGHEST_PROTOCOL)
        stdout.flush()


if __name__ == "__main__":
    os.nice(NICE)
    replies = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())    # a stray print cannot corrupt a reply
    serve(sys.stdin.buffer, replies)
