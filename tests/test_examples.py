"""The scripts in examples/ run as documented, each within a small time budget."""

from __future__ import annotations

import subprocess
import sys
import uuid
from pathlib import Path

from procs import free_port

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
BUDGET_S = 20.0


def run_example(name: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=BUDGET_S)


def test_every_example_is_tested_and_documented():
    names = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
    assert names == ["01_mpc_step.py", "02_pair_loop_sim.py", "03_zenoh_peer.py"]
    for name in names:
        text = (EXAMPLES / name).read_text()
        assert text.startswith('"""' + name[:2] + " — "), name     # numbered and titled
        assert f"examples/{name}" in text, f"{name}'s docstring says how to run it"


def test_01_mpc_step():
    r = run_example("01_mpc_step.py")
    assert r.returncode == 0, r.stderr
    assert "status 'closed-form'" in r.stdout
    assert "status 'solved'" in r.stdout            # the eq. 20 bound binds: DAQP solves


def test_02_pair_loop_sim(tmp_path):
    plot = tmp_path / "slip.png"
    r = run_example("02_pair_loop_sim.py", "--seconds", "4", "--plot", str(plot))
    assert r.returncode == 0, r.stderr
    assert "slip-recover over the 'sim' plant: 240 ticks" in r.stdout, r.stdout
    assert plot.stat().st_size > 0


def test_03_zenoh_peer_without_a_server_says_so():
    pair = "x" + uuid.uuid4().hex[:8]         # nobody's pair, on a port nobody listens on
    r = run_example("03_zenoh_peer.py", "--pair", pair,
                    "--connect", f"tcp/127.0.0.1:{free_port()}", "--timeout", "1")
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert f"no tandem serve answered on tandem/{pair}/server/status" in r.stderr
    assert "sent Goal" not in r.stdout
