"""Open, validate and play back a Tandem MCAP recording (written by :mod:`server.record.recorder`).

:meth:`Recording.open` reads the whole file with the ``mcap`` stream reader (chunk CRCs checked)
and refuses, with a :class:`ReplayError` naming the file and the byte offset or channel, anything
that is not MCAP, is truncated or corrupt, or is not ours (no ``tandem`` metadata, a channel whose
schema is not one of our kinds, a topic outside the pair). ``recover=True`` instead keeps every
complete chunk before a truncation or corruption (a recording cut by ``kill -9``) and says so in
:attr:`Recording.problem`.

Messages decode back to the msgspec structs of :mod:`robots.wire.schemas`. :class:`ReplayPlayer` is a
clock over a recording (play, pause, speed, seek) that yields :meth:`Recording.snapshot_at`
snapshots. Nothing here imports Zenoh: a replay cannot publish anything, let alone a command.
Times in the API are seconds on the recording's clock (``time.time()`` of the recorder).
"""

from __future__ import annotations

import bisect
import json
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import msgspec
from mcap.records import Channel, Header, Message, Schema

from robots.wire import schemas
from robots.wire.topics import parse as parse_key
from server.record.mcap_io import (
    MCAP_MAGIC,
    MESSAGE_ENCODING,
    METADATA_NAME,
    PROFILE,
    SCHEMA_ENCODING,
    STATS_NAME,
    scan_records,
)


class ReplayError(Exception):
    """A recording cannot be replayed; ``str()`` says which file and what is wrong, and where
    (``offset`` in bytes, ``channel`` topic) when known."""

    def __init__(self, path: Path | str, what: str, *, offset: int | None = None,
                 channel: str | None = None) -> None:
        self.path, self.what, self.offset, self.channel = Path(path), what, offset, channel
        where = "".join([f" at byte {offset}" if offset is not None else "",
                         f" on channel {channel!r}" if channel else ""])
        super().__init__(f"{path}{where}: {what}")


@dataclass(frozen=True)
class ChannelInfo:
    """One recorded topic."""
    topic: str
    kind: str
    count: int
    start_s: float
    end_s: float


@dataclass(frozen=True)
class RecordedMessage:
    """One message as recorded: receive (log) time, sender stamp (publish) time, the struct."""
    topic: str
    kind: str
    log_s: float
    publish_s: float
    msg: Any


@dataclass
class _Topic:
    kind: str
    log_ns: list[int] = field(default_factory=list)
    pub_ns: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)
    file_order: list[int] = field(default_factory=list)      # index in the file (ties)


class Recording:
    """A validated recording held in memory (raw JSON per message; decoded on demand)."""

    def __init__(self, path: Path, pair: str, meta: dict[str, dict[str, str]],
                 topics: dict[str, _Topic], problem: str | None) -> None:
        self.path = path
        self.pair = pair
        self.metadata = meta
        self.problem = problem               # None, or what `recover` skipped
        self._topics = topics
        self._decoders = {k: msgspec.json.Decoder(t) for k, t in schemas.KINDS.items()}
        order = sorted((ns, tp.file_order[i], name, i) for name, tp in topics.items()
                       for i, ns in enumerate(tp.log_ns))
        self._order = [(name, i) for _, _, name, i in order]
        self._order_ns = [ns for ns, _, _, _ in order]

    # --- opening -----------------------------------------------------------------------------
    @classmethod
    def open(cls, path: str | Path, *, recover: bool = False) -> Recording:
        """Read and validate ``path``; raise :class:`ReplayError` on anything we did not write or
        cannot read. ``recover``: keep what precedes a truncation or a corrupt chunk."""
        path = Path(path)
        try:
            f = open(path, "rb")        # noqa: SIM115 - closed below
        except OSError as exc:
            raise ReplayError(path, f"cannot open: {exc.strerror}") from None
        with f:
            size = path.stat().st_size
            head = f.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
                raise ReplayError(path, f"not an MCAP file (starts with {head[:8]!r}, expected "
                                        f"{MCAP_MAGIC!r})", offset=0)
            f.seek(0)
            return cls._read(path, f, size, recover)

    @classmethod
    def _read(cls, path: Path, f: BinaryIO, size: int, recover: bool) -> Recording:
        scan = scan_records(f, size)
        if scan.problem is not None and not recover:
            raise ReplayError(path, scan.problem + "; `tandem replay --recover` reads what "
                                                    "precedes it", offset=scan.offset)
        return cls._build(path, scan.header, scan.schemas, scan.channels, scan.messages,
                          scan.metadata, scan.problem)

    @classmethod
    def _build(cls, path: Path, header: Header | None, schema_recs: dict[int, Schema],
               channels: dict[int, Channel], messages: list[tuple[Message, int]],
               meta: dict[str, dict[str, str]], problem: str | None) -> Recording:
        topics_seen = sorted(c.topic for c in channels.values())
        ours = meta.get(METADATA_NAME)
        if ours is None or (header is not None and header.profile != PROFILE):
            profile = header.profile if header is not None else "?"
            raise ReplayError(path, f"not a Tandem recording (profile {profile!r}, no "
                                    f"{METADATA_NAME!r} metadata; topics: "
                                    f"{', '.join(topics_seen[:8]) or 'none'})")
        pair = ours.get("pair", "")
        if ours.get("schema_version") != str(schemas.SCHEMA_VERSION):
            raise ReplayError(path, f"schema version {ours.get('schema_version')!r}; this Tandem "
                                    f"reads version {schemas.SCHEMA_VERSION}")
        kinds: dict[int, str] = {}
        for cid, ch in channels.items():
            sch = schema_recs.get(ch.schema_id)
            if sch is None or sch.name not in schemas.KINDS or sch.encoding != SCHEMA_ENCODING:
                what = "no schema" if sch is None else \
                    f"schema {sch.name!r} ({sch.encoding}) is not a Tandem message kind"
                raise ReplayError(path, what, channel=ch.topic)
            if ch.message_encoding != MESSAGE_ENCODING:
                raise ReplayError(path, f"message encoding {ch.message_encoding!r}, expected "
                                        f"{MESSAGE_ENCODING!r}", channel=ch.topic)
            key_kind = parse_key(pair, ch.topic)
            if key_kind is None or key_kind[0] != sch.name:
                raise ReplayError(path, f"topic is not a {sch.name!r} topic of pair {pair!r}",
                                  channel=ch.topic)
            kinds[cid] = sch.name
        topics: dict[str, _Topic] = {}
        for j, (m, off) in enumerate(messages):
            ch = channels.get(m.channel_id)
            if ch is None:
                raise ReplayError(path, f"message on unknown channel id {m.channel_id}", offset=off)
            tp = topics.setdefault(ch.topic, _Topic(kinds[m.channel_id]))
            tp.log_ns.append(m.log_time)
            tp.pub_ns.append(m.publish_time)
            tp.data.append(bytes(m.data))
            tp.file_order.append(j)
        for tp in topics.values():       # chunks are in write order; keep each topic sorted
            if any(a > b for a, b in zip(tp.log_ns, tp.log_ns[1:])):
                idx = sorted(range(len(tp.log_ns)), key=tp.log_ns.__getitem__)
                for name in ("log_ns", "pub_ns", "data", "file_order"):
                    vals = getattr(tp, name)
                    setattr(tp, name, [vals[i] for i in idx])
        return cls(path, pair, meta, topics, problem)

    # --- contents ----------------------------------------------------------------------------
    @property
    def channels(self) -> dict[str, ChannelInfo]:
        """Recorded topics (with at least one message) and their kinds, counts and time spans."""
        return {name: ChannelInfo(name, tp.kind, len(tp.log_ns), tp.log_ns[0] / 1e9,
                                  tp.log_ns[-1] / 1e9)
                for name, tp in sorted(self._topics.items()) if tp.log_ns}

    @property
    def start_s(self) -> float:
        return self._order_ns[0] / 1e9 if self._order_ns else 0.0

    @property
    def end_s(self) -> float:
        return self._order_ns[-1] / 1e9 if self._order_ns else 0.0

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def __len__(self) -> int:
        return len(self._order)

    @property
    def stats(self) -> dict[str, str]:
        """The recorder's own counts (written, dropped, invalid); empty if it never closed."""
        return self.metadata.get(STATS_NAME, {})

    def _decode(self, topic: str, i: int) -> RecordedMessage:
        tp = self._topics[topic]
        try:
            msg = self._decoders[tp.kind].decode(tp.data[i])
        except (msgspec.DecodeError, msgspec.ValidationError) as exc:
            raise ReplayError(self.path, f"message {i} (log time {tp.log_ns[i] / 1e9:.6f} s) "
                                         f"does not decode as {tp.kind!r}: {exc}",
                              channel=topic) from None
        return RecordedMessage(topic, tp.kind, tp.log_ns[i] / 1e9, tp.pub_ns[i] / 1e9, msg)

    def messages(self, start_s: float | None = None, end_s: float | None = None, *,
                 topics: Iterable[str] | None = None,
                 kinds: Iterable[str] | None = None) -> Iterator[RecordedMessage]:
        """Messages with ``start_s ≤ log time ≤ end_s`` in log-time order, decoded and validated,
        optionally only on ``topics`` / of ``kinds``."""
        lo = 0 if start_s is None else bisect.bisect_left(self._order_ns, round(start_s * 1e9))
        hi = len(self._order_ns) if end_s is None else \
            bisect.bisect_right(self._order_ns, round(end_s * 1e9))
        want_t = set(topics) if topics is not None else None
        want_k = set(kinds) if kinds is not None else None
        for name, i in self._order[lo:hi]:
            if want_t is not None and name not in want_t:
                continue
            if want_k is not None and self._topics[name].kind not in want_k:
                continue
            yield self._decode(name, i)

    def snapshot_at(self, t_s: float) -> dict[str, RecordedMessage]:
        """The latest message per topic with log time ≤ ``t_s`` (topics not yet seen absent)."""
        t_ns = round(t_s * 1e9)
        out: dict[str, RecordedMessage] = {}
        for name, tp in self._topics.items():
            i = bisect.bisect_right(tp.log_ns, t_ns) - 1
            if i >= 0:
                out[name] = self._decode(name, i)
        return out

    def summary(self) -> str:
        """A human-readable description: pair, span, per-topic counts and rates, problems."""
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(self.start_s))
        lines = [f"{self.path}: pair {self.pair!r}, " + (
            f"{len(self)} messages, {self.duration_s:.2f} s from {when}" if len(self)
            else "no messages")]
        for ch in self.channels.values():
            span = ch.end_s - ch.start_s
            rate = (ch.count - 1) / span if span > 0 else 0.0
            lines.append(f"  {ch.topic:<32} {ch.kind:<7} {ch.count:>7} msgs  {rate:6.1f} Hz")
        if self.stats:
            lines.append("  recorder: " + ", ".join(f"{k} {v}" for k, v in self.stats.items()))
        if self.problem:
            lines.append(f"  recovered: {self.problem}")
        return "\n".join(lines)

    def to_json(self) -> str:
        """:meth:`summary` as JSON (for scripts)."""
        return json.dumps({"path": str(self.path), "pair": self.pair, "messages": len(self),
                           "start_s": self.start_s, "end_s": self.end_s, "problem": self.problem,
                           "stats": self.stats,
                           "channels": {k: {"kind": c.kind, "count": c.count}
                                        for k, c in self.channels.items()}}, indent=1)


class ReplayPlayer:
    """A play head over a :class:`Recording`: play, pause, speed, seek; holds no session.

    ``position_s`` is the offset from the recording's start (0 … duration). While playing it
    advances at ``speed`` × the injected ``clock`` (``time.monotonic`` by default) and stops at
    the end (or wraps if ``loop``).
    """

    def __init__(self, recording: Recording, *, clock: Callable[[], float] = time.monotonic,
                 speed: float = 1.0, loop: bool = False) -> None:
        self.recording = recording
        self.loop = loop
        self._clock = clock
        self._speed = 1.0
        self._pos = 0.0
        self._t0 = clock()
        self._playing = False
        self.set_speed(speed)

    @property
    def duration_s(self) -> float:
        return self.recording.duration_s

    @property
    def playing(self) -> bool:
        self.position_s  # noqa: B018 - updates `playing` at the end of the recording
        return self._playing

    @property
    def speed(self) -> float:
        return self._speed

    @property
    def position_s(self) -> float:
        """Current offset from the start, s."""
        if not self._playing:
            return self._pos
        pos = self._pos + (self._clock() - self._t0) * self._speed
        d = self.duration_s
        if self.loop and d > 0:
            return pos % d
        if pos >= d:
            self._pos, self._playing = d, False
            return d
        return max(pos, 0.0)

    def _rebase(self) -> None:
        self._pos, self._t0 = self.position_s, self._clock()

    def play(self) -> None:
        """Start or resume (from the start again if at the end)."""
        if self.position_s >= self.duration_s and not self.loop:
            self._pos = 0.0
        self._rebase()
        self._playing = True

    def pause(self) -> None:
        self._rebase()
        self._playing = False

    def set_speed(self, speed: float) -> None:
        """Playback rate (1 = real time); must be in (0, 100]."""
        if not 0.0 < speed <= 100.0:
            raise ValueError(f"speed must be in (0, 100], got {speed}")
        self._rebase()
        self._speed = float(speed)

    def seek(self, position_s: float) -> None:
        """Jump to ``position_s`` from the start (clamped to the recording)."""
        self._pos = min(max(float(position_s), 0.0), self.duration_s)
        self._t0 = self._clock()

    @property
    def time_s(self) -> float:
        """Current time on the recording's clock."""
        return self.recording.start_s + self.position_s

    def snapshot(self) -> dict[str, RecordedMessage]:
        """The latest message per topic at the play head."""
        return self.recording.snapshot_at(self.time_s)

    def frames(self, fps: float = 30.0, *, sleep: Callable[[float], None] = time.sleep
               ) -> Iterator[tuple[float, dict[str, RecordedMessage]]]:
        """Yield ``(position_s, snapshot)`` at ``fps`` while playing; returns at the end."""
        period = 1.0 / fps
        self.play()
        while True:
            pos = self.position_s
            playing = self._playing          # as of ``pos``: the end's frame is yielded too
            yield pos, self.recording.snapshot_at(self.recording.start_s + pos)
            if not playing:
                return
            sleep(period)
