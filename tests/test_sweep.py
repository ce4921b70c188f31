"""`tandem sweep` through the real CLI: a 4-run sweep of a short slip-recover in the kinematic
simulator, killed after its first run and resumed (runs file, summary, heat maps), the same sweep
on a local two-worker Dask cluster, and bad sweeps refused."""

from __future__ import annotations

import json
import os
import signal
import subprocess
from dataclasses import dataclass
from pathlib import Path

import distributed
import numpy as np
import pytest

from server.app import cli
from server.runs.sweep_run import judge
from tests.procs import ROOT, TANDEM, wait_for

# 2 slips × 2 stiffnesses; a 6 cm slip is more than the two arms' 5 cm of range (arm limit)
SHORT = ["slip-recover", "--plant", "sim", "--set", "n_steps=2", "--set", "tail_s=1",
         "--no-progress"]
GRID = ["--grid", "slip_m=0.0:0.06:2", "--grid", "k_eq=40:80:2"]
FIGURES = ("settle_s", "max_abs_rel_disp_true_m", "arm_limit_ticks", "min_zmp_margin_m",
           "mass_est_kg", "fsm_transitions")


def sweep(args: list[str], timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([*TANDEM, "sweep", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout_s)


def lines(path: Path) -> list[dict]:
    return [json.loads(s) for s in path.read_text().splitlines()]


@dataclass
class Resumed:
    """The 4-run sweep, killed after its first run and run again to the end."""
    tmp: Path
    before: list[str]          # the runs file's lines when it was killed
    resumed: subprocess.CompletedProcess


@pytest.fixture(scope="module")
def resumed(tmp_path_factory) -> Resumed:
    tmp = tmp_path_factory.mktemp("sweep")
    runs_file = tmp / "s.runs.jsonl"
    proc = subprocess.Popen([*TANDEM, "sweep", *SHORT, *GRID, "--workers", "1",
                             "--json", str(tmp / "s.json")], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert wait_for(lambda: runs_file.exists() and len(lines(runs_file)) >= 2, 90.0)
        os.killpg(proc.pid, signal.SIGKILL)           # the sweep and its worker, mid-sweep
        proc.wait(10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    before = runs_file.read_text().splitlines()
    with runs_file.open("a") as f:                    # a line cut short by the kill
        f.write('{"key": "3.0", "ind')
    res = sweep([*SHORT, *GRID, "--workers", "2", "--json", str(tmp / "s.json"),
                 "--plot", str(tmp / "s.png")])
    return Resumed(tmp, before, res)


def test_a_killed_sweep_resumes_with_the_missing_runs(resumed, capsys):
    res, before = resumed.resumed, resumed.before
    assert res.returncode == 0, res.stderr[-2000:]
    runs_file = resumed.tmp / "s.runs.jsonl"
    done = len(before) - 1
    assert 1 <= done < 4
    assert f"4 runs, {done} in {runs_file} already, {4 - done} to run" in res.stderr
    after = runs_file.read_text().splitlines()
    assert after[:len(before)] == before                # kept as they were, the cut line gone
    assert sorted(json.loads(s)["key"] for s in after[1:]) == ["0.0", "1.0", "2.0", "3.0"]
    s = json.loads((resumed.tmp / "s.json").read_text())
    assert s["resumed_runs"] == done and s["ran"] == 4 - done and s["complete"]
    assert cli.main(["sweep", *SHORT, *GRID, "--runs", str(runs_file)]) == 0
    assert "0 to run" in capsys.readouterr().err        # nothing left to run
    with runs_file.open("a") as f:
        f.write('{"key": "9')
    kept = runs_file.read_text()
    other = ["sweep", *SHORT, "--grid", "slip_m=-0.02:0.02:2", "--runs", str(runs_file)]
    assert cli.main(other) == 2 and "another sweep" in capsys.readouterr().err
    assert runs_file.read_text() == kept                 # a different sweep changes nothing
    runs_file.write_text("\n".join(after) + "\n")       # as the other tests read it


def test_the_sweep_writes_runs_and_summary(resumed):
    tmp = resumed.tmp
    assert resumed.resumed.returncode == 0, resumed.resumed.stderr[-2000:]
    header, *runs = lines(tmp / "s.runs.jsonl")
    assert header["sweep"]["scenario"] == "slip-recover"
    assert sorted(r["key"] for r in runs) == ["0.0", "1.0", "2.0", "3.0"]
    points = sorted((r["point"]["slip_m"], r["point"]["k_eq"]) for r in runs)
    assert points == [(0.0, 40.0), (0.0, 80.0), (0.06, 40.0), (0.06, 80.0)]
    for r in runs:
        assert r["point"]["n_steps"] == 2 and r["point"]["tail_s"] == 1
        assert r["failed_by"] == judge(r["metrics"], 2.0)
        assert r["success"] == (not r["failed_by"])
        assert r["metrics"]["plant"] == "sim" and r["metrics"]["ended_by"] in ("duration", "observe")
    assert len({r["seed"] for r in runs}) == 4
    by_slip = {r["point"]["slip_m"]: r for r in runs}
    assert by_slip[0.0]["success"]
    assert "arm_limit" in by_slip[0.06]["failed_by"]       # the arms' range ends before 6 cm
    s = json.loads((tmp / "s.json").read_text())
    assert s["runs"] == s["runs_expected"] == 4 and s["complete"]
    assert s["succeeded"] == sum(r["success"] for r in runs)
    assert s["failed_by"]["arm_limit"] == sum("arm_limit" in r["failed_by"] for r in runs)
    assert s["map"]["axes"] == ["slip_m", "k_eq"]
    for row in s["points"]:
        mine = [r for r in runs if r["index"] == row["index"]]
        assert row["success_ratio"] == sum(r["success"] for r in mine) / len(mine)
        iy = s["map"]["values"][0].index(row["point"]["slip_m"])
        ix = s["map"]["values"][1].index(row["point"]["k_eq"])
        assert s["map"]["success_ratio"][iy][ix] == row["success_ratio"]
    assert s["boundary"], "a success region with an edge"
    for edge in s["boundary"]:
        assert edge["axis"] == "slip_m" and edge["inside"]["slip_m"] == 0.0
        assert edge["outside"]["slip_m"] == 0.06 and edge["failed_by"].get("arm_limit")
    assert s["success_extent"]["slip_m"] == [0.0, 0.0]
    assert (tmp / "s.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv, message", [
    (["--grid", "k_eq=40:120"], "name=lo:hi:n"),
    (["--grid", "k_eq=0:120:3"], "sweep.k_eq must be a finite number in [1, 500000]"),
    (["--grid", "stiffness=1:2:2"], "unknown sweep parameter 'stiffness'"),
    (["--grid", "slip_robot=1:2:3"], "whole numbers"),
    (["--sample", "slip_m=-0.01:0.01"], "--samples"),
    (["--grid", "k_eq=40:80:2", "--grid", "k1_n_per_m=50:60:2"], "vary one or the other"),
    (["--grid", "friction=0.5:1:2"], "friction is the physics'"),
    (["--grid", "slip_m=0:0.01:2", "--set", "slip_m=0.02"], "both varied and set"),
])
def test_bad_sweeps_are_refused_before_anything_runs(tmp_path, capsys, argv, message):
    out = tmp_path / "bad.json"
    code = cli.main(["sweep", *SHORT, *argv, "--json", str(out)])
    assert code == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_latin_hypercube_points_are_seeded_and_stratified(tmp_path):
    from server.runs.sweep_space import design, parse_sample
    axes = [parse_sample("slip_m=-0.05:0.05"), parse_sample("load_mass_kg=0.5:2")]
    a, b, c = design(axes, 8, seed=3), design(axes, 8, seed=3), design(axes, 8, seed=4)
    assert a == b and a != c
    for name, lo, hi in (("slip_m", -0.05, 0.05), ("load_mass_kg", 0.5, 2.0)):
        bins = sorted(int((p[name] - lo) / (hi - lo) * 8) for p in a)
        assert bins == list(range(8))                  # one point in each eighth


def test_the_same_sweep_on_a_two_worker_dask_cluster(resumed, tmp_path, capsys):
    tmp = resumed.tmp
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        code = cli.main(["sweep", *SHORT, *GRID, "--cluster", cluster.scheduler_address,
                         "--json", str(tmp_path / "d.json")])
    assert code == 0
    assert "on the Dask cluster at tcp://127.0.0.1:" in capsys.readouterr().err
    local = {r["key"]: r for r in lines(tmp / "s.runs.jsonl")[1:]}
    dask_runs = {r["key"]: r for r in lines(tmp_path / "d.runs.jsonl")[1:]}
    assert dask_runs.keys() == local.keys()
    for key, r in dask_runs.items():                  # the same seeds, the same runs
        assert r["seed"] == local[key]["seed"] and r["failed_by"] == local[key]["failed_by"]
        assert {f: r["metrics"][f] for f in FIGURES} == \
            {f: local[key]["metrics"][f] for f in FIGURES}


def test_latency_delays_what_the_server_receives_and_noise_stays_on_the_encoder_grid():
    from robots.sim_sensors import ENCODER_COUNT_RAD, StateNoise
    from server.runs.pair_loop import scenario_setup
    from server.runs.plants import ModelPlant
    from server.runs.sweep_plant import DisturbedPlant
    setup = scenario_setup("model")
    plain = DisturbedPlant(ModelPlant(setup), StateNoise(), 0, "model")
    late = DisturbedPlant(ModelPlant(setup), StateNoise(latency_s=0.1), 0, "model")
    assert late.delay_ticks == 6
    seqs = []
    for _ in range(10):                       # the loop reads twice a period, as drive_pair
        assert late.states() is late.states() and plain.states() is plain.states()
        seqs.append((plain.states()[0].seq, late.states()[0].seq))
        plain.step()
        late.step()
    now = [a for a, _ in seqs]
    assert len(set(now)) == 10                               # a fresh state every period …
    assert [b for _, b in seqs] == [now[max(0, k - 6)] for k in range(10)]   # … 6 periods old
    noisy = DisturbedPlant(ModelPlant(setup), StateNoise(encoder_noise_counts=3.0,
                                                         force_noise_n=0.5), 7, "model")
    clean = plain.plant.states()[0]
    draws = []
    for _ in range(200):
        draws.append(noisy.states()[0])
        noisy.step()                          # a new period: new noise
    q = np.array([d.joint_pos_rad for d in draws])
    counts = q / ENCODER_COUNT_RAD
    assert np.allclose(counts, np.round(counts)) and np.std(counts) > 1.0
    f = np.array([d.hand_force_z_n for d in draws]) - clean.hand_force_z_n
    assert abs(np.mean(f)) < 0.15 and 0.4 < np.std(f) < 0.6
    with pytest.raises(ValueError, match="latency_s"):
        StateNoise(latency_s=-0.1)
