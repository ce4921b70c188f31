"""Replay: round trip to equal structs, snapshots, the player, clear errors on bad files, no
publishing, and the shipped demos."""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import time
from pathlib import Path

import msgspec
import pytest
from mcap.writer import Writer
from test_record import PAIR, key_for
from test_schemas import examples
from test_transport import node_pair, wait_until

from robots.wire import schemas
from robots.wire import topics as T
from server.app.cmd_demos import DEMO_DIR, MAX_DEMO_BYTES
from server.record.recorder import Recorder
from server.record.replay import Recording, ReplayError, ReplayPlayer

ROOT = Path(__file__).resolve().parents[1]
T0 = 1.7e9


def write_run(path: Path, n: int = 300, chunk_size: int = 1 << 20) -> list[tuple[str, object]]:
    """``n`` ticks at 60 Hz of every kind (fresh seq/stamps); returns (topic, msg) in order."""
    ex = examples()
    sent = []
    with Recorder(path, PAIR, chunk_size=chunk_size) as rec:
        for k in range(n):
            for kind, msg in ex.items():
                t = T0 + k / 60
                upd = {"seq": k, "stamp_s": t}
                if kind == "cmd":
                    upd["valid_until_s"] = t + 0.1
                m = msgspec.structs.replace(msg, **upd)
                assert rec.record(key_for(kind, m), kind, m, t + 0.002, block=True)
                sent.append((key_for(kind, m), m))
    return sent


def test_round_trip_every_message_equal(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    sent = write_run(path)
    rec = Recording.open(path)
    got = [(m.topic, m.msg) for m in rec.messages()]
    assert got == sent
    assert rec.pair == PAIR and len(rec) == len(sent)
    assert abs(rec.start_s - (T0 + 0.002)) < 1e-6 and abs(rec.duration_s - 299 / 60) < 1e-6
    assert {c.kind for c in rec.channels.values()} == set(schemas.KINDS)
    for _, m in sent:                          # each also passes the wire validation
        schemas.encode(m)    # type: ignore[arg-type]
    part = list(rec.messages(T0 + 1.0, T0 + 2.0, kinds=["diag"]))
    assert [m.msg.seq for m in part] == list(range(60, 120))


def test_snapshot_is_latest_per_topic(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path, n=120)
    rec = Recording.open(path)
    assert rec.snapshot_at(T0) == {}
    snap = rec.snapshot_at(T0 + 1.0 + 0.0025)     # tick 60 logged at T0 + 1.002
    assert {m.msg.seq for m in snap.values()} == {60}
    assert set(snap) == set(rec.channels)
    assert {m.msg.seq for m in rec.snapshot_at(T0 + 100).values()} == {119}


def test_player_play_pause_speed_seek(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path, n=120)
    now = [0.0]
    player = ReplayPlayer(Recording.open(path), clock=lambda: now[0])
    assert player.position_s == 0.0 and not player.playing
    player.play()
    now[0] = 0.5
    assert player.position_s == pytest.approx(0.5)
    player.set_speed(2.0)
    now[0] = 0.7
    assert player.position_s == pytest.approx(0.9)
    player.pause()
    now[0] = 5.0
    assert player.position_s == pytest.approx(0.9)
    assert player.snapshot()[T.diag_key(PAIR)].msg.seq == 54          # 0.9 s × 60 Hz
    player.seek(0.26)
    assert player.snapshot()[T.diag_key(PAIR)].msg.seq == 15
    player.play()
    now[0] = 100.0
    assert player.position_s == pytest.approx(player.duration_s) and not player.playing
    with pytest.raises(ValueError):
        player.set_speed(0.0)
    frames = list(ReplayPlayer(Recording.open(path), speed=100.0).frames(fps=200.0))
    assert frames[-1][0] == pytest.approx(119 / 60) and len(frames) >= 3


def _expect(path: Path, *words: str, recover: bool = False) -> ReplayError:
    with pytest.raises(ReplayError) as info:
        Recording.open(path, recover=recover)
    text = str(info.value)
    assert str(path) in text
    for w in words:
        assert w in text, text
    return info.value


def test_not_mcap_empty_missing(tmp_path: Path) -> None:
    (tmp_path / "a.mcap").write_bytes(b"PK\x03\x04 this is a zip")
    _expect(tmp_path / "a.mcap", "not an MCAP file")
    (tmp_path / "e.mcap").write_bytes(b"")
    _expect(tmp_path / "e.mcap", "not an MCAP file")
    _expect(tmp_path / "missing.mcap", "cannot open")


def test_truncated_names_offset_and_recovers(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path, n=300, chunk_size=8192)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    err = _expect(cut, "truncated", "byte")
    assert err.offset is not None and 0 < err.offset < len(data) // 2
    rec = Recording.open(cut, recover=True)
    full = Recording.open(path)
    assert 0 < len(rec) < len(full) and "truncated" in (rec.problem or "")
    assert list(m.msg for m in rec.messages()) == [m.msg for m in full.messages()][: len(rec)]


def test_corrupt_chunk_names_offset(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_run(path, n=100, chunk_size=8192)
    clean = path.read_bytes()
    bad = tmp_path / "bad.mcap"
    for pos, words in ((400, ("corrupt chunk starting at byte",)), (len(clean) // 4, ("corrupt",))):
        data = bytearray(clean)
        data[pos] ^= 0xFF
        bad.write_bytes(bytes(data))
        err = _expect(bad, *words)
        assert err.offset is not None and 0 < err.offset < len(clean)
        if pos == 400:
            assert err.offset <= 400


def _foreign(path: Path, topic: str, schema_name: str, tandem_meta: bool) -> None:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="tandem" if tandem_meta else "ros2")
        if tandem_meta:
            w.add_metadata("tandem", {"pair": PAIR, "schema_version": "1"})
        sid = w.register_schema(schema_name, "jsonschema", b"{}")
        cid = w.register_channel(topic, "json", sid)
        w.add_message(cid, log_time=1, publish_time=1, data=b"{}")
        w.finish()


def test_foreign_files_rejected_clearly(tmp_path: Path) -> None:
    _foreign(tmp_path / "ros.mcap", "/chatter", "std_msgs/String", tandem_meta=False)
    _expect(tmp_path / "ros.mcap", "not a Tandem recording", "/chatter")
    _foreign(tmp_path / "s.mcap", T.state_key(PAIR, 1), "Pose", tandem_meta=True)
    err = _expect(tmp_path / "s.mcap", "'Pose'", "not a Tandem message kind")
    assert err.channel == T.state_key(PAIR, 1)
    _foreign(tmp_path / "k.mcap", T.diag_key(PAIR), "state", tandem_meta=True)
    _expect(tmp_path / "k.mcap", "not a 'state' topic", T.diag_key(PAIR))
    _foreign(tmp_path / "d.mcap", T.state_key(PAIR, 1), "state", tandem_meta=True)
    rec = Recording.open(tmp_path / "d.mcap")                    # valid container, bad data
    with pytest.raises(ReplayError, match="does not decode as 'state'"):
        list(rec.messages())


REPLAY_SCRIPT = """
import sys
from server.record.replay import Recording, ReplayPlayer
from server.record import replay_export
from server.app import cmd_replay
rec = Recording.open(sys.argv[1])
p = ReplayPlayer(rec, speed=100.0)
n = sum(len(s) for _, s in p.frames(fps=500.0))
replay_export.plot_recording(rec, __import__("pathlib").Path(sys.argv[2]))
assert "zenoh" not in sys.modules, "replay must not even import zenoh"
print(n)
"""


def test_replay_publishes_nothing(tmp_path: Path) -> None:
    demo = DEMO_DIR / "slip.mcap"
    player = ReplayPlayer(Recording.open(demo))
    held = [type(v).__module__ for v in vars(player).values()] + \
        [type(v).__module__ for v in vars(player.recording).values()]
    assert not any(m.startswith("zenoh") for m in held)
    seen: list[str] = []
    with node_pair("demo", "listener", "probe") as (listener, probe, port):
        listener.session.declare_subscriber("tandem/demo/**",
                                            lambda s: seen.append(str(s.key_expr)))
        time.sleep(0.2)
        probe.publish(T.estop_key("demo"), examples()["estop"])      # the listener does hear
        assert wait_until(lambda: len(seen) == 1)
        out = subprocess.run([sys.executable, "-c", REPLAY_SCRIPT, str(demo),
                              str(tmp_path / "p.png")], cwd=ROOT, capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        assert int(out.stdout) > 0
        time.sleep(0.3)
    assert seen == [T.estop_key("demo")]


def test_demos_exist_small_and_plot(tmp_path: Path) -> None:
    from controller.scenarios import SCENARIOS
    from server.app.cmd_replay import run_replay
    for name in SCENARIOS:
        path = DEMO_DIR / f"{name}.mcap"
        assert path.stat().st_size <= MAX_DEMO_BYTES
        rec = Recording.open(path)
        assert {c.kind for c in rec.channels.values()} >= {"diag", "state"}
        assert rec.channels[T.diag_key("demo")].count > 300
    args = argparse.Namespace(file=DEMO_DIR / "slip.mcap", plot=tmp_path / "slip.png",
                              export=tmp_path / "slip.viser", fps=10.0, summary=False,
                              json=False, recover=False, speed=1.0, port=0)
    assert run_replay(args) == 0
    assert (tmp_path / "slip.png").stat().st_size > 10_000
    assert (tmp_path / "slip.viser").stat().st_size > 1_000
    args.plot = args.export = None
    if importlib.util.find_spec("server.console") is None or \
            importlib.util.find_spec("server.console.replay") is None:
        assert run_replay(args) == 2
    args.file = tmp_path / "slip.png"
    assert run_replay(args) == 1
