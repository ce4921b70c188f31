"""MCAP recorder: channels carry schemas, never blocks, kill -9 leaves a readable file, and the
Zenoh recorder records what a real Node publishes on 127.0.0.1."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import msgspec
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from test_schemas import examples
from test_transport import node_pair, wait_until

from robots.fakes import free_port
from robots.wire import schemas, topics
from server.net import transport as T
from server.record.recorder import Recorder, ZenohRecorder
from server.record.replay import Recording, ReplayError

ROOT = Path(__file__).resolve().parents[1]
PAIR = "rec"


def key_for(kind: str, msg: msgspec.Struct) -> str:
    """The pair's topic a message of ``kind`` travels on."""
    robot = getattr(msg, "robot", 1) or 1
    if kind in ("world", "world_edit", "path"):
        return topics.key(PAIR, kind)
    return {"state": topics.state_key(PAIR, robot), "cmd": topics.cmd_key(PAIR, robot),
            "params": topics.params_key(PAIR), "goal": topics.goal_key(PAIR), "estop": topics.estop_key(PAIR),
            "status": topics.status_key(PAIR), "diag": topics.diag_key(PAIR),
            "simctl": topics.simctl_key(PAIR)}[kind]


def test_channels_carry_json_schemas_readable_by_mcap(tmp_path: Path) -> None:
    path = tmp_path / "all.mcap"
    ex = examples()
    with Recorder(path, PAIR) as rec:
        for kind, msg in ex.items():
            assert rec.record(key_for(kind, msg), kind, msg, msg.stamp_s + 0.01)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes, "chunked, with a summary"
        kinds = {}
        for ch in summary.channels.values():
            sch = summary.schemas[ch.schema_id]
            assert sch.encoding == "jsonschema" and ch.message_encoding == "json"
            assert json.loads(sch.data) == json.loads(json.dumps(schemas.json_schema(sch.name)))
            kinds[ch.topic] = sch.name
        assert sorted(kinds.values()) == sorted(ex)
        n = 0
        for sch, ch, m in reader.iter_messages():
            data = json.loads(m.data)          # plain JSON: Foxglove can show it
            assert data["stamp_s"] == ex[sch.name].stamp_s
            assert m.publish_time == round(ex[sch.name].stamp_s * 1e9)
            assert m.log_time == round((ex[sch.name].stamp_s + 0.01) * 1e9)
            n += 1
        assert n == len(ex)


def test_record_refuses_wrong_kind_and_counts_drops(tmp_path: Path) -> None:
    ex = examples()
    with Recorder(tmp_path / "q.mcap", PAIR, queue_size=4) as rec:
        assert not rec.record(topics.diag_key(PAIR), "diag", ex["state"])     # not a Diag
        t0 = time.perf_counter()
        ok = sum(rec.record(topics.diag_key(PAIR), "diag", ex["diag"]) for _ in range(5000))
        per_call = (time.perf_counter() - t0) / 5000
    st = rec.stats()
    assert st["invalid"] == 1
    assert st["written"] == ok and st["dropped"] == 5000 - ok and st["dropped"] > 0
    assert per_call < 1e-3, f"record() took {per_call * 1e6:.0f} µs: it must not block"


KILL_SCRIPT = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, {root!r}); sys.path.insert(0, {tests!r})
    from test_schemas import examples
    from server.record.recorder import Recorder
    msg = examples()["diag"]
    rec = Recorder({path!r}, "rec", flush_interval_s=0.5)
    t_end = time.time() + 30
    k = 0
    while time.time() < t_end:
        rec.record("tandem/rec/server/diag", "diag", msg)
        k += 1
        if k == 60:
            print("recording", flush=True)
        time.sleep(1 / 120)
""")


def test_kill_9_leaves_file_readable_up_to_1s_before(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    script = KILL_SCRIPT.format(root=str(ROOT), tests=str(ROOT / "tests"), path=str(path))
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "recording"
        time.sleep(1.7)
    finally:
        t_kill = time.time()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(5)
        proc.stdout.close()     # type: ignore[union-attr]
    last_ns, n = 0, 0
    with open(path, "rb") as f:           # mcap's own reader, tolerant of the missing end
        try:
            for rec in StreamReader(f).records:
                if type(rec).__name__ == "Message":
                    last_ns, n = max(last_ns, rec.log_time), n + 1
        except EndOfFile:
            pass
    assert n > 100
    assert t_kill - last_ns / 1e9 <= 1.0, f"last readable message {t_kill - last_ns / 1e9:.2f} s"
    try:
        Recording.open(path)
        raise AssertionError("a killed recording must not open silently")
    except ReplayError as exc:
        assert "truncated" in str(exc) or "runs past the end" in str(exc)
    recovered = Recording.open(path, recover=True)
    assert len(recovered) == n and recovered.problem
    assert t_kill - recovered.end_s <= 1.0


def test_zenoh_recorder_records_a_real_node(tmp_path: Path) -> None:
    path = tmp_path / "live.mcap"
    ex = examples()
    with node_pair(PAIR, "server", "peer") as (a, b, _port):
        with ZenohRecorder(a, PAIR, path) as zrec:
            time.sleep(0.3)                    # let the subscription reach the peer
            sent = []
            for kind, msg in ex.items():
                b.publish(key_for(kind, msg), msg)
                sent.append((key_for(kind, msg), msg))
            b.put_raw(topics.state_key(PAIR, 1), b"\x00garbage")           # malformed
            b.put_raw(topics.state_key(PAIR, 2), schemas.encode(ex["state"]))  # robot 1 on 2's topic
            b.put_raw(f"tandem/{PAIR}/other/thing", b"x")    # not in the table: not subscribed
            assert wait_until(lambda: zrec.stats()["written"] == len(ex)
                              and sum(zrec.stats()["malformed"].values()) == 2, 5.0), zrec.stats()
        st = zrec.stats()
    assert st["malformed"] == {topics.state_key(PAIR, 1): 1, topics.state_key(PAIR, 2): 1}
    assert f"tandem/{PAIR}/other/thing" not in st["received"]
    rec = Recording.open(path)
    got = {(m.topic, schemas.kind_of(m.msg)): m.msg for m in rec.messages()}
    assert got == {(k, schemas.kind_of(m)): m for k, m in sent}


def test_tandem_record_cli_sigterm_closes_file(tmp_path: Path) -> None:
    path = tmp_path / "cli.mcap"
    port = free_port()
    ex = examples()
    with T.Node(PAIR, "server", T.default_config(listen=f"tcp/127.0.0.1:{port}")) as node:
        live = node.liveliness()
        proc = subprocess.Popen(
            [sys.executable, "-c", "import sys; from server.app.cmd_record import register; "
             "import argparse; p = argparse.ArgumentParser(); register(p.add_subparsers()); "
             "a = p.parse_args(sys.argv[1:]); sys.exit(a.func(a))",
             "record", "--pair", PAIR, str(path), "--connect", f"tcp/127.0.0.1:{port}",
             "--quiet"], cwd=ROOT, stdout=subprocess.PIPE, text=True)
        try:
            assert wait_until(lambda: any(r.startswith("recorder-") for r in live.alive()), 10)
            time.sleep(0.3)
            for k in range(30):
                node.publish(topics.status_key(PAIR), msgspec.structs.replace(ex["status"], seq=k))
                time.sleep(0.005)
            time.sleep(0.3)
        finally:
            proc.send_signal(signal.SIGTERM)
            out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0, out
    rec = Recording.open(path)                # strict: the file was finished properly
    assert [m.msg.seq for m in rec.messages()] == list(range(30))
    assert rec.stats["dropped"] == "0"
