"""The install's choice of interpreter (server/bench/interpreter.py): a fit CPython is timed and
chosen by its real executable; what cannot make the venv, or does not run, is passed over."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from server.bench import interpreter

ROOT = Path(__file__).resolve().parents[1]


def test_this_interpreter_is_fit_and_chosen_by_its_real_path():
    exe, seconds, why = interpreter.probe(sys.executable)
    assert why == "" and seconds is not None and 0 < seconds < 5
    assert exe == os.path.realpath(sys.executable)
    assert interpreter.fastest([sys.executable]) == exe


def test_what_does_not_answer_or_run_is_passed_over(tmp_path):
    silent = tmp_path / "python3"
    silent.write_text("#!/bin/sh\nexit 0\n")
    silent.chmod(0o755)
    assert interpreter.probe(str(silent))[1:] == (None, "no answer")
    missing = str(tmp_path / "no-such-python")
    assert interpreter.probe(missing)[1] is None
    assert interpreter.fastest([str(silent), missing]) is None
    assert interpreter.fastest([str(silent), sys.executable, missing]) == os.path.realpath(sys.executable)


def test_an_interpreter_without_venv_is_unfit(tmp_path):
    # the same interpreter, but with a `venv` module that fails to import first on its path
    (tmp_path / "venv.py").write_text("raise ImportError('no venv here')\n")
    wrapper = tmp_path / "python3"
    wrapper.write_text(f"#!/bin/sh\ncd {tmp_path} && exec {sys.executable} -c \"$3\"\n")
    wrapper.chmod(0o755)
    exe, seconds, why = interpreter.probe(str(wrapper))
    assert seconds is None and why == "no venv/ensurepip"


def test_the_script_prints_one_interpreter_with_the_standard_library_only():
    out = subprocess.run([sys.executable, "-I", str(ROOT / "server/bench/interpreter.py")],
                         capture_output=True, text=True, timeout=120, check=True).stdout.split()
    assert len(out) == 1 and (out[0] == "python3" or os.access(out[0], os.X_OK))
    assert all(os.access(p, os.X_OK) for p in interpreter.candidates())
    assert len(set(interpreter.candidates())) == len(interpreter.candidates())
