"""The CPython the install makes ``.venv/`` with: of this machine's interpreters that can (≥ 3.11,
``venv`` with ``ensurepip``, the C headers the kernels' ahead-of-time build compiles against),
the fastest at plain Python code. CPython builds differ there by up to 2× (with or without
profile-guided and link-time optimisation; docs/performance.md), and a scenario's loop is
mostly Python. Standard library only: the Makefile runs this file with any ``python3`` before
the virtual environment exists, and it prints one path (``python3`` if none qualifies).

Usage: ``python3 server/bench/interpreter.py [--report]`` (``--report``: every candidate's
figure on stderr).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

NAMES = ("python3", "python3.11", "python3.12", "python3.13", "python3.14")
SYSTEM_DIRS = ("/usr/bin", "/usr/local/bin")
PROBE_TIMEOUT_S = 20.0

# Run by each candidate: checks what the install needs, then times a fixed piece of plain
# Python (calls, attribute access, floats, small containers; best of 7, seconds), and prints
# its real executable on one line, then "ok <seconds>" or "unfit <reason>" on the next.
PROBE = r"""
import os, sys, sysconfig, time
print(os.path.realpath(sys.executable))
def unfit(why):
    print("unfit", why); raise SystemExit
if sys.version_info < (3, 11):
    unfit("older than 3.11")
try:
    import ensurepip, venv
except ImportError:
    unfit("no venv/ensurepip")
if not os.path.exists(os.path.join(sysconfig.get_paths()["include"], "Python.h")):
    unfit("no Python.h")
class P:
    __slots__ = ("a", "b")
    def __init__(self, a, b):
        self.a, self.b = a, b
def f(p, x):
    return p.a * x + p.b
def work():
    s, out = 0.0, []
    for i in range(20000):
        p = P(i * 0.5, 1.0)
        s += f(p, 0.25)
        out.append({"s": s, "i": i}["s"])
    return s
best = float("inf")
for _ in range(7):
    t = time.perf_counter(); work(); best = min(best, time.perf_counter() - t)
print("ok", best)
"""


def candidates() -> list[str]:
    """The interpreters to try: each name on ``PATH`` and in the system's directories, once."""
    found: list[str] = []
    for name in NAMES:
        for path in (shutil.which(name), *(os.path.join(d, name) for d in SYSTEM_DIRS)):
            if path and os.access(path, os.X_OK) and path not in found:
                found.append(path)
    return found


def probe(path: str) -> tuple[str, float | None, str]:
    """(real executable, seconds of the probe's work or None, why unfit) of interpreter ``path``."""
    try:
        out = subprocess.run([path, "-I", "-c", PROBE], capture_output=True, text=True,
                             timeout=PROBE_TIMEOUT_S, check=False).stdout.splitlines()
    except (OSError, subprocess.TimeoutExpired) as e:
        return path, None, f"did not run ({e.__class__.__name__})"
    if len(out) != 2:
        return path, None, "no answer"
    status, _, value = out[1].partition(" ")
    if status == "ok":
        try:
            return out[0], float(value), ""
        except ValueError:
            return out[0], None, "no answer"
    return out[0], None, value


def fastest(paths: list[str], report: bool = False) -> str | None:
    """The fastest fit interpreter of ``paths`` (its real executable), None if none is fit."""
    best: tuple[float, str] | None = None
    seen: set[str] = set()
    for path in paths:
        exe, seconds, why = probe(path)
        if exe in seen:
            continue
        seen.add(exe)
        if report:
            print(f"{path} -> {exe}: " + (f"{seconds * 1e3:.1f} ms" if seconds is not None
                                          else f"unfit ({why})"), file=sys.stderr)
        if seconds is not None and (best is None or seconds < best[0]):
            best = (seconds, exe)
    return None if best is None else best[1]


if __name__ == "__main__":
    print(fastest(candidates(), report="--report" in sys.argv[1:]) or "python3")
