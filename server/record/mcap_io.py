"""What a Tandem MCAP recording is: constants shared by the recorder and the replay, the map from
a Zenoh key to its message kind, and a tolerant record scan. Imports no Zenoh (the replay must
not hold a session)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, BinaryIO

from mcap.exceptions import EndOfFile
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk

PROFILE = "tandem"                     # MCAP header profile of our recordings
METADATA_NAME = "tandem"               # metadata record: pair, schema version, start time
STATS_NAME = "tandem.stats"            # metadata record written on close: counts and drops
SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
MCAP_MAGIC = b"\x89MCAP0\r\n"


class _Counting:
    """A read-only file wrapper that counts the bytes read (the offset of the next record)."""

    def __init__(self, f: BinaryIO) -> None:
        self._f = f
        self.pos = 0

    def read(self, n: int = -1) -> bytes:
        data = self._f.read(n)
        self.pos += len(data)
        return data


@dataclass
class Scan:
    """What :func:`scan_records` found; ``problem`` (and its byte ``offset``) if it stopped early."""
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[tuple[Message, int]] = field(default_factory=list)   # (message, chunk offset)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    problem: str | None = None
    offset: int | None = None


def _stopped(exc: Exception, offset: int, pos: int, size: int, n: int) -> str:
    if isinstance(exc, EndOfFile):
        return (f"truncated at byte {offset} of {size}: the recording did not finish (no footer: "
                f"process killed?); {n} messages before it")
    if pos >= size:
        return (f"the record at byte {offset} runs past the end of the file ({size} bytes): "
                f"truncated, or a corrupt length; {n} messages before it")
    if isinstance(exc, CRCValidationError):
        return (f"data section CRC mismatch (checked at the DataEnd record): a record before byte "
                f"{offset} that is not a chunk (chunk CRCs passed: a message index or metadata) "
                "is corrupt")
    return f"corrupt record: {type(exc).__name__}: {exc}"


def scan_records(f: BinaryIO, size: int) -> Scan:
    """Read every record of the MCAP stream ``f`` (``size`` bytes) with mcap's StreamReader,
    checking chunk and data-section CRCs; never raises on bad input: it stops at the first
    truncation or corruption and says where in :attr:`Scan.problem` / :attr:`Scan.offset`."""
    counting = _Counting(f)
    reader = StreamReader(counting, emit_chunks=True, validate_crcs=True,  # type: ignore[arg-type]
                          record_size_limit=max(size, 1))
    out = Scan()
    offset = len(MCAP_MAGIC)
    it = reader.records
    while True:
        try:
            rec = next(it)
        except StopIteration:
            break
        except Exception as exc:      # noqa: BLE001 - mcap raises many types on bad input
            out.problem = _stopped(exc, offset, counting.pos, size, len(out.messages))
            break
        here, offset = offset, counting.pos
        records: Iterable[Any] = (rec,)
        if isinstance(rec, Chunk):
            try:
                records = breakup_chunk(rec, validate_crc=True)
            except Exception as exc:      # noqa: BLE001 - zstd, CRC and parse errors alike
                out.problem = f"corrupt chunk starting at byte {here}: {type(exc).__name__}: {exc}"
                offset = here
                break
        for r in records:
            if isinstance(r, Header):
                out.header = r
            elif isinstance(r, Schema):
                out.schemas[r.id] = r
            elif isinstance(r, Channel):
                out.channels[r.id] = r
            elif isinstance(r, Message):
                out.messages.append((r, here))
            elif isinstance(r, Metadata):
                out.metadata[r.name] = dict(r.metadata)
        if isinstance(rec, Footer):
            break
    if out.problem is not None:
        out.offset = offset
    return out
