"""What a sweep varies: the parameters it knows (:data:`PARAMETERS`: every live tunable, K_eq,
and the disturbances), the axes of a grid (``--grid name=lo:hi:n``) or of a Latin-hypercube
sample (``--sample name=lo:hi``), and the points they span (:func:`design`)."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from controller.params import check_range
from server.pair.tuning import TUNABLES

GROUPS = ("tunable", "k_eq", "scenario", "load", "physics", "sensors")
SETTLE_TARGET_S = 2.0     # default: |Δ| back within 5 mm for good this soon after the slip (s)


@dataclass(frozen=True)
class SweepParameter:
    """One name a sweep can vary: allowed [``lo``, ``hi``] in ``unit``, whole numbers only if
    ``integer``; ``group`` says what it sets (one of :data:`GROUPS`)."""

    name: str
    group: str
    lo: float
    hi: float
    unit: str
    what: str
    integer: bool = False

    def check(self, value: float) -> float:
        """``value`` as this parameter takes it (a whole number if ``integer``); ValueError
        naming the range if it is not a finite number in it, or not whole where it must be."""
        check_range("sweep", self.name, value, self.lo, self.hi)
        if self.integer and value != round(value):
            raise ValueError(f"sweep.{self.name} takes whole numbers; got {value:g}")
        return float(round(value)) if self.integer else float(value)


_OWN: tuple[SweepParameter, ...] = (
    SweepParameter("k_eq", "k_eq", 1.0, 5e5, "N/m", "K_eq of eq. 6, with K1 = K2 = 2 K_eq (Fig. 5)"),
    SweepParameter("slip_m", "scenario", -0.1, 0.1, "m", "the slip along the pair's axis"),
    SweepParameter("slip_robot", "scenario", 1, 2, "", "which robot slips", integer=True),
    SweepParameter("slip_time_s", "scenario", 0.0, 60.0, "s", "when it slips, from the walk's start"),
    SweepParameter("step_error_r1_m", "scenario", -0.05, 0.05, "m", "robot 1's landing error, every step"),
    SweepParameter("step_error_r2_m", "scenario", -0.05, 0.05, "m", "robot 2's landing error, every step"),
    SweepParameter("speed_m_s", "scenario", -0.1, 0.1, "m/s", "walking speed"),
    SweepParameter("turn_rad_s", "scenario", -0.5, 0.5, "rad/s", "turn rate while walking"),
    SweepParameter("n_steps", "scenario", 0, 200, "", "pair steps walked", integer=True),
    SweepParameter("stand_s", "scenario", 0.0, 60.0, "s", "standing before the walk"),
    SweepParameter("tail_s", "scenario", 0.0, 60.0, "s", "standing after the walk"),
    SweepParameter("load_mass_kg", "load", 0.0, 5.0, "kg",
                   "the object's true mass (the model's m0 is m0_kg)"),
    SweepParameter("load_x_m", "load", -0.2, 0.2, "m",
                   "the object's CoM from its centre towards robot 2 (sim, mujoco)"),
    SweepParameter("friction", "physics", 0.05, 5.0, "", "foot–floor Coulomb coefficient (mujoco)"),
    SweepParameter("encoder_noise_counts", "sensors", 0.0, 100.0, "counts",
                   "joint encoder noise, 1σ"),
    SweepParameter("force_noise_n", "sensors", 0.0, 100.0, "N", "hand force noise (eq. 29's F_z), 1σ"),
    SweepParameter("latency_s", "sensors", 0.0, 1.0, "s", "added latency of the robots' states"),
)
PARAMETERS: dict[str, SweepParameter] = {
    **{t.name: SweepParameter(t.name, "tunable", float(t.lo), float(t.hi), t.unit, t.label,
                              t.integer) for t in TUNABLES},
    **{p.name: p for p in _OWN}}


def parameter(name: str) -> SweepParameter:
    """The parameter ``name``; ValueError naming the known ones otherwise."""
    p = PARAMETERS.get(name)
    if p is None:
        raise ValueError(f"unknown sweep parameter {name!r}; known: {', '.join(PARAMETERS)}")
    return p


@dataclass(frozen=True)
class Axis:
    """One varied parameter: a grid of ``values`` or, with ``values`` empty, a sampled range
    [``lo``, ``hi``]."""

    name: str
    lo: float
    hi: float
    values: tuple[float, ...] = ()

    @property
    def sampled(self) -> bool:
        return not self.values

    def as_dict(self) -> dict:
        return {"name": self.name, "lo": self.lo, "hi": self.hi, "values": list(self.values)}


def _numbers(text: str, flag: str, n_parts: int) -> list[str]:
    parts = text.split(":")
    if len(parts) != n_parts:
        form = "lo:hi:n" if n_parts == 3 else "lo:hi"
        raise ValueError(f"{flag} expects name={form}; got {text!r}")
    return parts


def _split(item: str, flag: str) -> tuple[SweepParameter, str]:
    name, sep, rest = item.partition("=")
    if not sep or not name.strip():
        raise ValueError(f"{flag} expects name=…; got {item!r}")
    return parameter(name.strip()), rest.strip()


def parse_grid(item: str) -> Axis:
    """``name=lo:hi:n``: n evenly spaced values from lo to hi (n = 1: lo alone)."""
    p, rest = _split(item, "--grid")
    lo_t, hi_t, n_t = _numbers(rest, "--grid", 3)
    lo, hi = p.check(float(lo_t)), p.check(float(hi_t))
    if not n_t.strip().isdigit() or not 1 <= int(n_t) <= 1000:
        raise ValueError(f"--grid {p.name}: n must be a whole number in [1, 1000]; got {n_t!r}")
    n = int(n_t)
    values = [lo] if n == 1 else np.linspace(lo, hi, n).tolist()
    values = [p.check(v) for v in values]
    if len(set(values)) != len(values):
        raise ValueError(f"--grid {p.name}: {n} values from {lo:g} to {hi:g} repeat "
                         f"(it takes whole numbers)")
    return Axis(p.name, lo, hi, tuple(values))


def parse_sample(item: str) -> Axis:
    """``name=lo:hi``: a range the Latin hypercube samples."""
    p, rest = _split(item, "--sample")
    lo_t, hi_t = _numbers(rest, "--sample", 2)
    lo, hi = p.check(float(lo_t)), p.check(float(hi_t))
    if hi <= lo:
        raise ValueError(f"--sample {p.name}: hi must exceed lo; got {lo:g}:{hi:g}")
    return Axis(p.name, lo, hi)


def parse_fixed(item: str) -> tuple[str, float]:
    """``name=value``: a parameter every run of the sweep sets."""
    p, rest = _split(item, "--set")
    try:
        value = float(rest)
    except ValueError:
        raise ValueError(f"--set {p.name}: expected a number; got {rest!r}") from None
    return p.name, p.check(value)


def design(axes: list[Axis], samples: int = 0, seed: int = 0) -> list[dict[str, float]]:
    """The points of a sweep: every combination of the grid axes' values, times ``samples``
    Latin-hypercube points over the sampled axes (``scipy.stats.qmc``, seeded by ``seed``).

    Args:
        axes: the varied parameters, each once.
        samples: how many points the hypercube draws (needs a sampled axis, and only then).
        seed: the hypercube's seed.

    Returns:
        One ``{name: value}`` per point, in a fixed order (grid axes vary last-fastest).
    """
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise ValueError(f"a parameter is varied twice: {', '.join(names)}")
    if "k_eq" in names and {"k1_n_per_m", "k2_n_per_m"} & set(names):
        raise ValueError("k_eq sets K1 and K2 (K1 = K2 = 2 K_eq); vary one or the other")
    grid = [a for a in axes if not a.sampled]
    sampled = [a for a in axes if a.sampled]
    if bool(sampled) != (samples > 0):
        raise ValueError("--sample needs --samples N > 0, and --samples needs a --sample")
    grid_points = [dict(zip((a.name for a in grid), vs))
                   for vs in itertools.product(*(a.values for a in grid))]
    if not sampled:
        return grid_points
    from scipy.stats import qmc
    unit = qmc.LatinHypercube(d=len(sampled), seed=np.random.default_rng(seed)).random(samples)
    scaled = qmc.scale(unit, [a.lo for a in sampled], [a.hi for a in sampled])
    sample_points = [{a.name: PARAMETERS[a.name].check(float(np.clip(v, a.lo, a.hi)))
                      for a, v in zip(sampled, row)} for row in scaled]
    return [{**g, **s} for g in grid_points for s in sample_points]


def run_seed(seed: int, index: int, repeat: int) -> int:
    """The deterministic seed of run ``repeat`` of point ``index`` of a sweep seeded ``seed``."""
    return int(np.random.SeedSequence([seed, index, repeat]).generate_state(1)[0])
