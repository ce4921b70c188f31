"""Running a sweep's runs: in worker processes on this machine (one run at a time in each) or on
an existing Dask cluster (``distributed.Client(address)``: its scheduler places the runs), each
result appended to a JSON-lines file as the run ends, so that a killed sweep resumes where it
stopped (:func:`pending` skips what the file holds).

The file: a header line ``{"sweep": …}`` (the sweep's definition; a resume checks it is the
same sweep), then one line per finished run (``server.runs.sweep_run.run_job``'s record).
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from server.runs.sweep_run import prepare, run_job
from server.runs.sweep_space import Axis, design, run_seed


@dataclass(frozen=True)
class Sweep:
    """A sweep's definition: ``scenario`` through ``plant`` over the points of ``axes`` (a grid
    and/or ``samples`` Latin-hypercube points seeded ``seed``), each with the ``fixed`` values,
    ``repeat`` times (seeds from :func:`~server.runs.sweep_space.run_seed`); a run succeeds
    unless it failed a criterion (``settle_s`` against ``settle_target_s``, s)."""

    scenario: str
    plant: str
    axes: tuple[Axis, ...]
    fixed: tuple[tuple[str, float], ...] = ()
    samples: int = 0
    seed: int = 0
    repeat: int = 1
    settle_target_s: float = 2.0

    def header(self) -> dict:
        """The definition as JSON (the runs file's first line)."""
        return {"scenario": self.scenario, "plant": self.plant,
                "axes": [a.as_dict() for a in self.axes], "fixed": dict(self.fixed),
                "samples": self.samples, "seed": self.seed, "repeat": self.repeat,
                "settle_target_s": self.settle_target_s}

    def points(self) -> list[dict[str, float]]:
        """Every point, fixed values included."""
        return [{**dict(self.fixed), **p} for p in design(list(self.axes), self.samples, self.seed)]

    def jobs(self) -> list[dict]:
        """Every run of the sweep, validated (ValueError on a bad point before anything runs)."""
        if not 1 <= self.repeat <= 1000:
            raise ValueError(f"--repeat must be in [1, 1000]; got {self.repeat}")
        names = {a.name for a in self.axes}
        twice = names & {n for n, _ in self.fixed}
        if twice:
            raise ValueError(f"{', '.join(sorted(twice))} is both varied and set")
        out = []
        for i, point in enumerate(self.points()):
            prepare(self.scenario, self.plant, point)
            for r in range(self.repeat):
                out.append({"key": f"{i}.{r}", "index": i, "repeat": r,
                            "seed": run_seed(self.seed, i, r), "scenario": self.scenario,
                            "plant": self.plant, "point": point,
                            "settle_target_s": self.settle_target_s})
        return out


def read_runs(path: Path, header: dict) -> dict[str, dict]:
    """The runs ``path`` holds (key → record), after checking its header is ``header``; a
    missing file holds none. A last line cut short by a kill is dropped from the file.

    Raises:
        ValueError: the file is another sweep's, or not a runs file.
    """
    if not path.exists() or path.stat().st_size == 0:
        return {}
    text = path.read_text()
    try:
        first = json.loads(text.split("\n", 1)[0])
    except json.JSONDecodeError:
        first = {}
    if not isinstance(first, dict) or first.get("sweep") != header:
        raise ValueError(f"{path} holds another sweep's runs (or is not a runs file); "
                         f"remove it or choose another file")
    if not text.endswith("\n"):                     # killed while writing a line
        text = text[:text.rfind("\n") + 1]
        path.write_text(text)
    return {rec["key"]: rec for rec in map(json.loads, text.splitlines()[1:])}


def pending(jobs: list[dict], done: dict[str, dict]) -> list[dict]:
    """The jobs whose runs are not in ``done``."""
    return [j for j in jobs if j["key"] not in done]


def start_file(path: Path, header: dict) -> None:
    """Write the header line, unless the file has it (a resume)."""
    if not path.exists() or path.stat().st_size == 0:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"sweep": header}) + "\n")


def append_run(path: Path, record: dict) -> None:
    """Append one run's line and flush it to disk (a kill after this keeps it)."""
    with path.open("a") as f:
        f.write(json.dumps(record) + "\n")
        f.flush()
        os.fsync(f.fileno())


def run_local(jobs: list[dict], workers: int) -> Iterator[dict]:
    """Each job's record as its run ends, ``workers`` processes running one job each at a time.
    Forked where the system can (the workers start with this process's imports, not their own),
    before any thread of the pool's starts; spawned elsewhere."""
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    ctx = multiprocessing.get_context(method)
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        futures = [pool.submit(run_job, j) for j in jobs]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            for fut in futures:
                fut.cancel()


def run_cluster(jobs: list[dict], address: str) -> Iterator[dict]:
    """Each job's record as its run ends, on the Dask cluster whose scheduler is ``address``."""
    from distributed import Client
    from distributed import as_completed as dask_completed
    with Client(address) as client:
        futures = client.map(run_job, jobs, key=[_task_key(j) for j in jobs], pure=False)
        try:
            for fut in dask_completed(futures):
                yield fut.result()
        finally:
            client.cancel(futures)


def _task_key(job: dict) -> str:
    """The job's Dask key: its whole content hashed (equal jobs, equal results), so that
    sweeps sharing a cluster never mistake one another's runs."""
    digest = hashlib.sha1(json.dumps(job, sort_keys=True).encode()).hexdigest()[:20]
    return f"tandem-sweep-{job['key']}-{digest}"


def execute(jobs: list[dict], path: Path, workers: int = 0, cluster: str | None = None,
            on_run: Callable[[dict], None] | None = None) -> Iterable[dict]:
    """Run ``jobs``, appending each record to ``path`` as it ends; ``on_run(record)`` after.

    Args:
        jobs: what :meth:`Sweep.jobs` gave, less what is done.
        path: the runs file (its header written already, :func:`start_file`).
        workers: local processes (0: one per core); ignored with ``cluster``.
        cluster: a Dask scheduler's address (``tcp://host:port``), or None for this machine.
        on_run: called with each record.

    Returns:
        The records, in the order the runs ended.
    """
    if not jobs:
        return []
    n = workers or os.cpu_count() or 1
    source = run_cluster(jobs, cluster) if cluster else run_local(jobs, min(n, len(jobs)))
    out = []
    for rec in source:
        append_run(path, rec)
        out.append(rec)
        if on_run is not None:
            on_run(rec)
    return out
