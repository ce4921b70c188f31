"""Console panels for recording the pair's topics to MCAP and for opening the demo replays."""

from __future__ import annotations

import logging
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from server import ASSETS_DIR, ROOT_DIR
from server.net import transport

log = logging.getLogger("tandem.console")

ROOT = ROOT_DIR
DEMO_DIR = ASSETS_DIR / "demos"
RECORD_DIR = Path("recordings")


class RecordPanel:
    """A record button: every message on ``tandem/<pair>/**`` into ``recordings/<time>.mcap``
    through a :class:`~server.record.recorder.ZenohRecorder` on the console's node (its writer thread
    is off every control path)."""

    def __init__(self, gui: Any, node: transport.Node, pair: str, folder: Path = RECORD_DIR):
        self.node, self.pair, self.folder = node, pair, folder
        self._lock = threading.Lock()
        self.recorder = None
        self.path: Path | None = None
        with gui.add_folder("Recording", expand_by_default=False):
            self.button = gui.add_button("● Record")
            self.info = gui.add_markdown("not recording")
        self.button.on_click(lambda _: self.toggle())

    def toggle(self) -> Path | None:
        from server.record.recorder import ZenohRecorder
        with self._lock:
            if self.recorder is None:
                self.folder.mkdir(parents=True, exist_ok=True)
                self.path = self.folder / time.strftime(f"{self.pair}-%Y%m%d-%H%M%S.mcap")
                self.recorder = ZenohRecorder(self.node, self.pair, self.path)
                self.button.label = "■ Stop recording"
                self.info.content = f"recording to `{self.path}`"
                return self.path
            rec, self.recorder = self.recorder, None
        rec.close()
        self.button.label = "● Record"
        self.info.content = f"saved `{self.path}` — replay: `tandem replay {self.path}`"
        return None

    def close(self) -> None:
        with self._lock:
            rec, self.recorder = self.recorder, None
        if rec is not None:
            rec.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class DemoMenu:
    """The demos shipped in ``assets/demos``: pick one, open its replay console (a separate
    `tandem replay` process on a free loopback port, which holds no Zenoh session)."""

    def __init__(self, gui: Any, demo_dir: Path = DEMO_DIR):
        self.demos = sorted(p.stem for p in demo_dir.glob("*.mcap"))
        self.demo_dir = demo_dir
        self.procs: list[subprocess.Popen] = []
        with gui.add_folder("Demos", expand_by_default=True):
            if not self.demos:
                gui.add_markdown("no demo recordings found (`tandem demos` makes them)")
                return
            self.choice = gui.add_dropdown("Demo", tuple(self.demos), initial_value=self.demos[0])
            self.button = gui.add_button("Open replay")
            self.link = gui.add_markdown("")
        self.button.on_click(lambda _: self.open(self.choice.value))

    def open(self, name: str) -> str:
        if name not in self.demos:
            raise ValueError(f"unknown demo {name!r}")
        port = _free_port()
        self.procs.append(subprocess.Popen(
            [sys.executable, "-m", "server.app.cli", "replay", str(self.demo_dir / f"{name}.mcap"),
             "--port", str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            cwd=ROOT))
        url = f"http://127.0.0.1:{port}"
        self.link.content = f"**{name}** replay: [{url}]({url}) (opens in a few seconds)"
        return url

    def close(self) -> None:
        for p in self.procs:
            p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=3)
            except subprocess.TimeoutExpired:
                p.kill()
