"""The kernels' ahead-of-time build (controller.compiled, robots.kernel_build): current after
the install step, used by a fresh process without numba, detected stale, and the same bits as
numba's JIT on a scenario, built for this CPU, and the suite's checked mode refusing the arguments
the JIT refuses."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controller import compiled

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = "slip-recover-r1"            # the shortest recovery (~1 s of ticks in the sim plant)
TIMING_KEYS = {"sim_wall_s", "realtime_factor", "solve_ms_median", "solve_ms_p99", "solve_ms_max"}

# a scenario through the kinematic plant, then a MuJoCo plant's first steps; prints what was used
_RUN = """
import json, sys
from controller import compiled
from server.app.cli import main
from server.runs import pair_run
from server.runs.plants import make_plant
main(["scenario", sys.argv[1], "--plant", "sim", "--no-progress", "--json", sys.argv[2]])
plant = make_plant("mujoco", pair_run.scenario_setup("mujoco"), (0.0, 0.0))
for _ in range(2):
    plant.step()
ext = compiled.build()
print(json.dumps(dict(built=ext is not None, numba="numba" in sys.modules,
                      scipy_linalg="scipy.linalg" in sys.modules, missing=[
    k.export_name for k in compiled.KERNELS if k.signature and not hasattr(ext, k.export_name)])))
"""


def _run(tmp: Path, mode: str | None) -> tuple[dict, dict]:
    """(what the process used, the scenario's metrics) of a fresh process in ``mode``."""
    env = {k: v for k, v in os.environ.items() if k != compiled.MODE_ENV}
    env |= {compiled.MODE_ENV: mode} if mode else {}
    env["PYTHONPATH"] = str(ROOT)
    out = tmp / f"{mode or 'default'}.json"
    done = subprocess.run([sys.executable, "-c", _RUN, SCENARIO, str(out)], env=env, cwd=tmp,
                          capture_output=True, text=True, timeout=240, check=True)
    used = json.loads(done.stdout.strip().splitlines()[-1])
    metrics = json.loads(out.read_text())
    return used, {k: v for k, v in metrics.items() if k not in TIMING_KEYS}


def _skip_without_build() -> None:
    """Skip where robots.warm_up built nothing by design: no C compiler, or the JIT forced."""
    if compiled.current_manifest() is None and (shutil.which("cc") is None
                                                or os.environ.get(compiled.MODE_ENV) == compiled.JIT):
        pytest.skip("no ahead-of-time build (no C compiler, or TANDEM_KERNELS=jit): the JIT runs")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[dict, dict]]:
    tmp = tmp_path_factory.mktemp("compiled")
    return {"default": _run(tmp, None), "jit": _run(tmp, "jit")}


def test_the_install_build_is_current_and_a_scenario_runs_without_numba(runs) -> None:
    """… and without ``scipy.linalg``'s package (its BLAS and LAPACK modules loaded alone:
    0.25 s less start-up); the JIT imports it, and the next test finds the same bits."""
    _skip_without_build()
    used, _ = runs["default"]
    assert used == dict(built=True, numba=False, scipy_linalg=False, missing=[])


def test_the_build_and_the_jit_give_the_same_bits(runs) -> None:
    _skip_without_build()
    (aot, aot_metrics), (jit, jit_metrics) = runs["default"], runs["jit"]
    assert aot["built"] and not jit["built"] and jit["numba"]
    assert json.dumps(aot_metrics) == json.dumps(jit_metrics)


@pytest.fixture
def manifest(tmp_path, monkeypatch) -> dict:
    """A current manifest of a build from ``tmp_path / "k.py"``, in place of the install's."""
    monkeypatch.setattr(compiled, "ROOT", tmp_path)
    monkeypatch.setattr(compiled, "MANIFEST", tmp_path / "kernels.json")
    (tmp_path / "k.py").write_text("x = 1\n")
    written = dict(module="m", file="m.so", digest=compiled.source_digest(["k.py"]), sources=["k.py"])
    compiled.MANIFEST.write_text(json.dumps(written))
    assert compiled.current_manifest() == written
    return written


def test_a_changed_source_makes_the_build_stale(tmp_path, manifest) -> None:
    (tmp_path / "k.py").write_text("x = 2\n")
    assert compiled.current_manifest() is None
    (tmp_path / "k.py").unlink()
    assert compiled.current_manifest() is None
    compiled.MANIFEST.write_text("{")
    assert compiled.current_manifest() is None


def test_a_stale_build_falls_back_to_the_jit(tmp_path) -> None:
    _skip_without_build()
    stale = dict(json.loads(compiled.MANIFEST.read_text()), digest="0" * 64)
    (tmp_path / "kernels.json").write_text(json.dumps(stale))
    code = ("import sys; from pathlib import Path; from controller import compiled; "
            f"compiled.MANIFEST = Path({str(tmp_path / 'kernels.json')!r}); "
            "from robots import bridge_kernels as k; "
            "print(compiled.build() is None, 'numba' in sys.modules, type(k.clip_into).__name__)")
    env = {k: v for k, v in os.environ.items() if k != compiled.MODE_ENV} | {"PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, check=True)
    assert done.stdout.split() == ["True", "True", "CPUDispatcher"]


def test_a_build_for_another_cpu_is_stale(manifest, monkeypatch) -> None:
    assert compiled.cpu_identity()
    other = compiled.cpu_identity() + b" avx512f"        # the same model with one more extension
    monkeypatch.setattr(compiled, "cpu_identity", lambda: other)
    assert compiled.current_manifest() is None


def test_the_checked_mode_refuses_what_the_jit_refuses() -> None:
    """A wrong dtype, layout, writability or scalar kind raises TypeError naming the kernel and
    the argument, on the checked build as on numba's JIT; the right types run."""
    _skip_without_build()
    from controller.compiled_check import Checked
    from robots import bridge_kernels as k

    checked = Checked("robots.bridge_kernels.clip_into", "void(f8[::1], f8, f8, f8[::1])",
                      getattr(compiled.build(), "robots__bridge_kernels__clip_into"))
    jitted = compiled._KERNEL_OF[id(k.clip_into)].jitted()
    a, out = np.linspace(-2.0, 2.0, 8), np.zeros(8)
    readonly = np.zeros(8)
    readonly.flags.writeable = False
    wrong = {0: ((a.astype(np.float32), 0.0, 1.0, out), "argument 0 is array(float32"),
             1: ((np.zeros((8, 2))[:, 0], 0.0, 1.0, out), "argument 0 is array(float64, 1d, A)"),
             2: ((a, 0.0, 1.0, readonly), "argument 3 is readonly array"),
             3: ((a, "0", 1.0, out), "argument 1 is unicode_type"),
             4: ((a, 0.0, 1.0), "3 arguments")}
    for args, message in wrong.values():
        with pytest.raises(TypeError, match=f"robots.bridge_kernels.clip_into: {re.escape(message)}"):
            checked(*args)
        with pytest.raises(TypeError):
            jitted(*args)
    for f in (checked, jitted):
        out[:] = 0.0
        f(a, 0.0, 1.0, out)
        assert np.array_equal(out, np.clip(a, 0.0, 1.0))
    if os.environ.get(compiled.MODE_ENV) == compiled.CHECKED:
        assert type(k.clip_into) is Checked         # the suite's own kernels are checked


def test_scipy_linalg_imported_after_the_build_is_whole() -> None:
    """BLAS and LAPACK loaded alone first, ``scipy.linalg`` imported later (the DAQP QP's
    set-up does) is the whole package, with those same modules."""
    _skip_without_build()
    code = ("import sys; from controller import compiled; compiled.build(); "
            "alone = sys.modules.get('scipy.linalg.cython_blas'); "
            "import numpy as np, scipy.linalg; from scipy.linalg import cython_blas; "
            "x = scipy.linalg.solve_triangular(np.array([[2.0, 0.0], [1.0, 4.0]]), [2.0, 9.0], "
            "lower=True); "
            "print(alone is not None and cython_blas is alone, x.tolist())")
    env = {k: v for k, v in os.environ.items() if k != compiled.MODE_ENV} | {"PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=60, check=True)
    assert done.stdout.split() == ["True", "[1.0,", "2.0]"], done.stdout
