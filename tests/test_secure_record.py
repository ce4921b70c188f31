"""Every permitted topic reaches every recorder and subscriber, on every deployment: peer to
peer, a plain router and a secured router (mutual TLS, the access control of server.net.acl).

A wildcard subscription reaches no publisher through a secured router (the access control
passes a subscription to a publisher only inside a key the publisher was granted), so the
recorder subscribes to each key by name; these tests would fail with ``tandem/<pair>/**``.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import time
import uuid
from collections import Counter
from pathlib import Path
from typing import Iterator

import msgspec
import pytest
import zenoh
from mcap.reader import make_reader
from procs import ROOT, TANDEM, free_port, wait_for
from test_schemas import examples
from test_secure import STARTUP_S, lab, log, processes, router  # noqa: F401 - lab: a fixture

from robots.wire import schemas, topics
from server.net import acl, keys, transport
from server.record.recorder import ZenohRecorder, expected_keys, pair_keys

DEPLOYMENTS = ("peer", "router", "secure")
NODE_NAMES = {"bridge-1": "bridge1", "bridge-2": "bridge2", "console": "console-t",
              "recorder": "recorder-t"}


@contextlib.contextmanager
def deployment(kind: str, pair: str, tmp: Path) -> Iterator:
    """``open(role)``: an unopened Node of ``pair`` as ``role`` in deployment ``kind``."""
    port = free_port()
    router_session = None
    if kind == "secure":
        keys.init_keys(tmp / "keys", [pair])
        ep = f"tls/127.0.0.1:{port}"
        cfg = transport.default_config(listen=ep, mode="router",
                                       identity=keys.Identity.router(tmp / "keys"))
        cfg.insert_json5("access_control", json.dumps(acl.access_control([pair])))
        router_session = zenoh.open(cfg)
    elif kind == "router":
        ep = f"tcp/127.0.0.1:{port}"
        router_session = zenoh.open(transport.default_config(listen=ep, mode="router"))
    first = []

    def open_node(role: str) -> transport.Node:
        name = NODE_NAMES.get(role, role)
        if kind == "peer":      # the first listens (the server), the others connect to it
            cfg = transport.default_config(connect=None if not first else f"tcp/127.0.0.1:{port}",
                                           listen=f"tcp/127.0.0.1:{port}" if not first else None)
            first.append(role)
            return transport.Node(pair, name, cfg)
        identity = keys.Identity.of(tmp / "keys", pair, role) if kind == "secure" else None
        return transport.Node(pair, name, transport.default_config(
            connect=ep, mode="client", identity=identity))
    try:
        yield open_node
    finally:
        if router_session is not None:
            router_session.close()


def _message(key: str, kind: str, robot: int | None, seq: int) -> bytes:
    msg = examples()[kind]
    if robot is not None:
        msg = msgspec.structs.replace(msg, robot=robot)
    return schemas.encode(msgspec.structs.replace(msg, seq=seq))


@pytest.mark.parametrize("kind", DEPLOYMENTS)
def test_every_permitted_topic_reaches_every_recorder_and_subscriber(kind, tmp_path) -> None:
    pair = "r" + uuid.uuid4().hex[:8]
    table = pair_keys(pair)
    full = lambda rel: f"tandem/{pair}/{rel}"          # noqa: E731
    with deployment(kind, pair, tmp_path) as open_node, contextlib.ExitStack() as stack:
        nodes = {role: stack.enter_context(open_node(role)) for role in keys.ROLES}
        heard: dict[str, Counter] = {role: Counter() for role in keys.ROLES}
        for role, grant in acl.POLICY.items():
            if role == "recorder":
                continue
            for rel in (*grant.subscribe, *acl.EVERYONE_SUBSCRIBE):
                nodes[role].session.declare_subscriber(
                    full(rel), lambda s, c=heard[role]: c.update([str(s.key_expr)]))
        rec = stack.enter_context(ZenohRecorder(nodes["recorder"], pair, tmp_path / "r.mcap"))
        watch = nodes["server"].liveliness()
        assert wait_for(lambda: len(watch.alive()) == len(keys.ROLES), STARTUP_S, 0.05), \
            watch.alive()
        time.sleep(0.5)                     # let every subscription reach every publisher
        sent = set()
        for seq in range(1, 6):
            for role in ("server", "sim", "console"):
                for rel in acl.POLICY[role].put:
                    key = full(rel)
                    nodes[role].publish_encoded(key, _message(key, *table[key], seq))
                    sent.add(key)
            time.sleep(0.02)
        assert sent == set(table)           # the publishers above cover the whole table
        wanted = {role: {full(k) for k in (*g.subscribe, *acl.EVERYONE_SUBSCRIBE)}
                  for role, g in acl.POLICY.items() if role != "recorder"}

        def complete() -> bool:
            return (all(set(heard[r]) >= keys_ for r, keys_ in wanted.items())
                    and set(rec.stats()["received"]) == set(table))
        wait_for(complete, 5.0, 0.05)
        missing = {r: sorted(k - set(heard[r])) for r, k in wanted.items() if k - set(heard[r])}
        assert not missing, missing
        assert sorted(set(table) - set(rec.stats()["received"])) == []
        assert rec.silent() == [] and rec.stats()["malformed"] == {}


def test_a_wildcard_subscription_grant_is_refused() -> None:
    policy = {**acl.POLICY, "recorder": acl.Grant(subscribe=("**",))}
    with pytest.raises(ValueError, match="wildcard"):
        acl.access_control(["a"], policy)
    every = {r["id"]: r for r in acl.access_control(["a"])["rules"]}["a/recorder subscribe"]
    assert sorted(every["key_exprs"]) == sorted(pair_keys("a"))


def _read(path: Path, window_s: float) -> tuple[dict[str, float], list[str]]:
    """Messages per second on each channel over the recording's last ``window_s``, and the
    messages of the statuses in it that were not RUNNING."""
    with path.open("rb") as f:
        msgs = [(ch.topic, m.log_time, m.data) for _, ch, m in make_reader(f).iter_messages()]
    if not msgs:
        return {}, []
    end = max(t for _, t, _ in msgs) - window_s * 1e9
    recent = [(topic, data) for topic, t, data in msgs if t >= end]
    stopped = [st["message"] for topic, data in recent if topic.endswith("/server/status")
               and (st := json.loads(data))["state"] != "RUNNING"]
    return {k: n / window_s for k, n in Counter(t for t, _ in recent).items()}, stopped


def test_recorder_alone_on_a_secured_router_records_all_six_topics_at_their_rates(lab) -> None:
    p, ep = lab["pair"], lab["endpoint"]
    watch_cfg = transport.default_config(
        connect=ep, mode="client", identity=keys.Identity.of(lab["keys"], p, "console"))
    with processes(lab, router(lab),
                   ("server", ["serve", "--headless", "--pair", p, "--connect", ep]),
                   ("sim", ["sim", "--pair", p, "--connect", ep])), \
            transport.Node(p, "console-watch", watch_cfg) as watcher:
        alive = watcher.liveliness()         # liveliness and puts only: no data subscription
        assert wait_for(lambda: {"server", "sim"} <= alive.alive(), STARTUP_S, 0.05), \
            f"{log(lab, 'server')}\n{log(lab, 'sim')}"
        time.sleep(1.0)                      # STARTING → RUNNING once both states arrive
        halts = []
        for attempt in range(3):
            out = subprocess.run([*TANDEM, "record", str(lab["tmp"] / "run.mcap"), "--pair", p,
                                  "--connect", ep, "--secure", str(lab["keys"]),
                                  "--duration", "4", "--quiet"],
                                 capture_output=True, text=True, cwd=ROOT, timeout=60)
            assert out.returncode == 0, out.stderr
            rates, stopped = _read(lab["tmp"] / "run.mcap", 2.5)
            if not stopped:
                break
            # a watchdog halt (this VM can stall a virtual CPU; the README): commands stop, as
            # they should; release it as an operator would and record again
            halts.append(stopped[-1])
            watcher.publish(topics.estop_key(p), schemas.EStop(
                seq=attempt + 1, stamp_s=time.time(), operator="tester", engage=False))
            time.sleep(1.0)
    assert not stopped, halts
    assert "no message" not in out.stdout, out.stdout
    assert set(rates) == set(expected_keys(p)), (rates, out.stdout)
    slow = {k: r for k, r in rates.items() if r < 40.0}     # 60 Hz each; a noisy 2-core VM
    assert not slow, rates
    assert f"on {len(expected_keys(p))} topics" in out.stdout, out.stdout


def test_tandem_record_names_the_silent_topics(tmp_path) -> None:
    """Only robot 1's side is there: the recorder names the five others, in a warning after
    2 s and in its summary."""
    pair = "q" + uuid.uuid4().hex[:8]
    port = free_port()
    with transport.Node(pair, "bridge1", transport.default_config(
            listen=f"tcp/127.0.0.1:{port}")) as node:
        live = node.liveliness()
        proc = subprocess.Popen([*TANDEM, "record", str(tmp_path / "q.mcap"), "--pair", pair,
                                 "--connect", f"tcp/127.0.0.1:{port}", "--duration", "4",
                                 "--quiet"], cwd=ROOT, stdout=subprocess.PIPE, text=True)
        try:
            assert wait_for(lambda: any(r.startswith("recorder-") for r in live.alive()), 20,
                            0.02)
            key = topics.state_key(pair, 1)
            seq = 0
            while proc.poll() is None:
                seq += 1
                node.publish_encoded(key, _message(key, "state", 1, seq))
                time.sleep(1 / 60)
            out = proc.stdout.read()
        finally:
            proc.kill()
            proc.wait()
    silent = [k for k in expected_keys(pair) if k != topics.state_key(pair, 1)]
    warning = [ln for ln in out.splitlines() if ln.startswith("warning: no message after 2 s")]
    assert len(warning) == 1 and all(k in warning[0] for k in silent), out
    assert topics.state_key(pair, 1) not in warning[0], out
    summary = [ln for ln in out.splitlines() if ln.startswith("no message on 5 expected topics")]
    assert summary and all(k in summary[0] for k in silent), out
