"""Record the pair's messages to MCAP, off the caller's thread.

:class:`Recorder` writes one MCAP channel per Zenoh topic (the key expression), each with the JSON
Schema of its message kind (schema name = kind, schema encoding ``jsonschema``, message encoding
``json``), so Foxglove opens the file as it is. ``log_time`` is the receive time, ``publish_time``
the message's ``stamp_s`` (both ns since the epoch).

:meth:`Recorder.record` only puts a reference on a bounded queue and never blocks; a writer thread
encodes JSON, writes zstd chunks and flushes them at least every ``flush_interval_s`` (default
0.5 s), so a process killed with ``kill -9`` leaves a file readable up to that long before the
kill. Messages that do not fit in the queue are dropped and counted (:attr:`Recorder.dropped`).
Do not mutate a message after recording it (the server builds fresh messages every tick).

:class:`ZenohRecorder` feeds a Recorder from one exact subscription per key of the pair's topic
table (:data:`robots.wire.topics.TOPICS`), never a wildcard: a secured router's access control
passes a subscription on to a publisher only when one of the publisher's granted keys *includes*
the subscription's key expression, so a ``tandem/<pair>/**`` subscription reaches no publisher
and hears only what some other, exact subscriber happened to pull through the router
(docs/deployment-security.md). :func:`expected_keys` are the topics a running pair publishes
every tick; :meth:`ZenohRecorder.silent` names those that have had no message.
"""

from __future__ import annotations

import json
import logging
import os
import queue
import threading
import time
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Any

import msgspec
from mcap.writer import CompressionType, Writer

from robots.wire import schemas, topics
from server.record.mcap_io import MESSAGE_ENCODING, METADATA_NAME, PROFILE, SCHEMA_ENCODING, STATS_NAME

if TYPE_CHECKING:                      # only annotations: recording offline needs no Zenoh
    import zenoh

    from server.net.transport import Node

log = logging.getLogger("tandem.recorder")

FLUSH_INTERVAL_S = 0.5
QUEUE_SIZE = 20_000                    # ≈ 2 min of the server's topics at 60 Hz
_STOP = object()
# published every tick by a running pair (server and both robot sides); the others (goal,
# params, estop, sim/ctl) only when an operator acts
EXPECTED_KINDS = ("state", "cmd", "status", "diag")


def pair_keys(pair: str) -> dict[str, tuple[str, int | None]]:
    """Every key of ``pair``'s topic table → its ``(kind, robot)`` (robot None for pair-wide
    kinds)."""
    out: dict[str, tuple[str, int | None]] = {}
    for kind in topics.TOPICS:
        for robot in (topics.ROBOTS if kind in topics.ROBOT_KINDS else (None,)):
            out[topics.key(pair, kind, robot)] = (kind, robot)
    return out


def expected_keys(pair: str) -> list[str]:
    """The keys of ``pair`` a running pair publishes every tick (:data:`EXPECTED_KINDS`)."""
    return [k for k, (kind, _) in pair_keys(pair).items() if kind in EXPECTED_KINDS]


def _ns(seconds: float) -> int:
    return max(0, int(round(seconds * 1e9)))


class Recorder:
    """An MCAP file being recorded for pair ``pair``; a context manager (``close`` on exit).

    ``record(topic, kind, msg, recv_s)`` is safe from any thread and never blocks.
    """

    def __init__(self, path: str | Path, pair: str, *, flush_interval_s: float = FLUSH_INTERVAL_S,
                 queue_size: int = QUEUE_SIZE, chunk_size: int = 1 << 20,
                 start_s: float | None = None) -> None:
        self.path = Path(path)
        self.pair = pair
        self.flush_interval_s = float(flush_interval_s)
        self.dropped = 0                      # queue full: not written
        self.written = 0
        self.invalid = 0                      # record() given something that is not a `kind`
        self.failed = 0                       # could not be encoded or written
        self.flushes = 0
        self.max_flush_gap_s = 0.0            # longest time between two flushes (measured)
        self.counts: Counter[str] = Counter()
        self.error: BaseException | None = None
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=queue_size)
        self._closed = False
        self._lock = threading.Lock()
        self._file = open(self.path, "wb")   # noqa: SIM115 - closed by close()
        self._writer = Writer(self._file, chunk_size=chunk_size,
                              compression=CompressionType.ZSTD, enable_data_crcs=True)
        self._writer.start(profile=PROFILE, library=f"tandem-recorder; {os.uname().sysname}")
        self._writer.add_metadata(METADATA_NAME, {
            "pair": pair, "schema_version": str(schemas.SCHEMA_VERSION),
            "start_s": repr(time.time() if start_s is None else start_s)})
        self._writer.flush()
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._encoder = msgspec.json.Encoder(enc_hook=schemas.enc_hook)
        self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
        self._thread.start()

    # --- caller side -----------------------------------------------------------------------
    def record(self, topic: str, kind: str, msg: msgspec.Struct, recv_s: float | None = None, *,
               block: bool = False) -> bool:
        """Queue ``msg`` (a validated ``kind`` message received on ``topic`` at ``recv_s``,
        ``time.time()`` s; now if None). Returns False if it was dropped (queue full or closed).
        ``block``: wait for room instead of dropping (offline writers only, never a live loop)."""
        if self._closed:
            return False
        if schemas.KINDS.get(kind) is not type(msg):
            with self._lock:
                self.invalid += 1
            return False
        try:
            self._queue.put((topic, kind, msg, time.time() if recv_s is None else recv_s),
                            block=block)
        except queue.Full:
            with self._lock:
                self.dropped += 1
                n = self.dropped
            if n == 1 or n % 1000 == 0:
                log.warning("recorder queue full: %d messages dropped so far", n)
            return False
        return True

    def stats(self) -> dict[str, Any]:
        """Counts so far: written, dropped, invalid, per-topic messages, flushes, bytes on disk."""
        with self._lock:
            return {"written": self.written, "dropped": self.dropped, "invalid": self.invalid,
                    "failed": self.failed,
                    "queued": self._queue.qsize(), "flushes": self.flushes,
                    "max_flush_gap_s": self.max_flush_gap_s, "topics": dict(self.counts),
                    "bytes": self.path.stat().st_size if self.path.exists() else 0}

    def close(self, timeout_s: float = 10.0) -> dict[str, Any]:
        """Write what is queued, the stats metadata and the summary/index; close the file.
        Idempotent. Returns :meth:`stats`."""
        if not self._closed:
            self._closed = True
            self._queue.put(_STOP)           # may wait for room: the writer is draining
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                log.error("recorder writer thread did not finish within %.1f s", timeout_s)
            try:
                with self._lock:
                    meta = {"written": str(self.written), "dropped": str(self.dropped),
                            "invalid": str(self.invalid), "failed": str(self.failed)}
                self._writer.add_metadata(STATS_NAME, meta)
                self._writer.finish()
            finally:
                self._file.close()
            if self.dropped:
                log.warning("recording %s: %d messages dropped", self.path, self.dropped)
            if self.error is not None:
                log.error("recording %s: writer failed: %r", self.path, self.error)
        return self.stats()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- writer thread ---------------------------------------------------------------------
    def _channel(self, topic: str, kind: str) -> int:
        cid = self._channel_ids.get(topic)
        if cid is None:
            sid = self._schema_ids.get(kind)
            if sid is None:
                data = json.dumps(schemas.json_schema(kind), sort_keys=True).encode()
                sid = self._schema_ids[kind] = self._writer.register_schema(
                    kind, SCHEMA_ENCODING, data)
            cid = self._channel_ids[topic] = self._writer.register_channel(
                topic, MESSAGE_ENCODING, sid,
                {"kind": kind, "schema_version": str(schemas.SCHEMA_VERSION)})
        return cid

    def _write(self, item: tuple[str, str, msgspec.Struct, float]) -> None:
        topic, kind, msg, recv_s = item
        cid = self._channel(topic, kind)
        stamp = getattr(msg, "stamp_s", recv_s)
        seq = getattr(msg, "seq", 0) & 0xFFFFFFFF
        self._writer.add_message(cid, log_time=_ns(recv_s), data=self._encoder.encode(msg),
                                 publish_time=_ns(stamp), sequence=seq)
        with self._lock:
            self.written += 1
            self.counts[topic] += 1

    def _flush(self, last: float) -> float:
        self._writer.flush()
        now = time.monotonic()
        with self._lock:
            self.flushes += 1
            self.max_flush_gap_s = max(self.max_flush_gap_s, now - last)
        return now

    def _run(self) -> None:
        last_flush = time.monotonic()
        pending = False
        while True:
            wait = min(1.0, max(0.0, self.flush_interval_s - (time.monotonic() - last_flush)))
            try:
                item = self._queue.get(timeout=wait if wait > 0 else 1e-3)
            except queue.Empty:
                item = None
            if item is _STOP:
                return
            try:
                if item is not None:
                    self._write(item)
                    pending = True
                if time.monotonic() - last_flush >= self.flush_interval_s:
                    if pending:
                        last_flush = self._flush(last_flush)
                        pending = False
                    else:
                        last_flush = time.monotonic()
            except Exception as exc:      # noqa: BLE001 - keep draining; report on close
                with self._lock:
                    self.failed += 1
                if self.error is None:
                    log.exception("recorder writer failed")
                self.error = exc


class ZenohRecorder:
    """Record every message of ``pair``'s topic table seen by ``node`` into ``path``.

    One exact subscription per key (:func:`pair_keys`); the kind comes from the key
    (``robot/N/state`` → state, ``robot/N/cmd`` → cmd, ``server/{status,diag,params,goal,estop}``,
    ``sim/ctl`` → simctl). Payloads that fail validation are counted in :attr:`malformed` (and
    ``node.rejects``) and not recorded; :attr:`received` counts every sample per key. A context
    manager; ``close`` stops the subscriptions then finishes the file.
    """

    def __init__(self, node: Node, pair: str, path: str | Path, **recorder_kw: Any) -> None:
        self.node = node
        self.pair = pair
        self.malformed: Counter[str] = Counter()
        self.received: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._subs: list[Any] = []
        self.recorder = Recorder(path, pair, **recorder_kw)
        try:
            for key, (kind, robot) in pair_keys(pair).items():
                self._subs.append(node.session.declare_subscriber(
                    key, lambda s, key=key, kind=kind, robot=robot:
                    self._on_sample(s, key, kind, robot)))
        except BaseException:
            self.close()
            raise

    def _on_sample(self, sample: zenoh.Sample, key: str, kind: str, robot: int | None) -> None:
        recv_s = time.time()
        with self._lock:
            self.received[key] += 1
        try:
            msg = schemas.decode(kind, sample.payload.to_bytes(), expect_robot=robot)
        except schemas.MessageRejected as exc:
            with self._lock:
                self.malformed[key] += 1
            self.node.rejects.count(key, exc)
            return
        self.recorder.record(key, kind, msg, recv_s)

    def silent(self, keys: list[str] | None = None) -> list[str]:
        """Those of ``keys`` (default :func:`expected_keys`) with no sample received yet."""
        keys = expected_keys(self.pair) if keys is None else keys
        with self._lock:
            return [k for k in keys if not self.received[k]]

    def stats(self) -> dict[str, Any]:
        """The recorder's :meth:`Recorder.stats` plus per key: samples received, malformed ones,
        and the expected keys still silent."""
        out = self.recorder.stats()
        with self._lock:
            out["received"] = dict(self.received)
            out["malformed"] = dict(self.malformed)
        out["silent"] = self.silent()
        return out

    def close(self) -> dict[str, Any]:
        """Undeclare the subscribers, finish the file; returns :meth:`stats`. Idempotent."""
        for sub in self._subs:
            try:
                sub.undeclare()
            except Exception:      # noqa: BLE001 - closing must finish
                log.debug("undeclare failed", exc_info=True)
        self._subs.clear()
        self.recorder.close()
        return self.stats()

    def __enter__(self) -> ZenohRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
