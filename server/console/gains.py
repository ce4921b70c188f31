"""Client-side assessment of a slider setting before it is sent (no GUI, no I/O).

:func:`assess` maps the tunables' values onto the parameter dataclasses of the plant the server
runs (:func:`server_setup`, the :class:`~server.pair.controller.Setup` that ``tandem serve``
starts with; :func:`server.pair.tuning.apply_values` as in the server, which also checks the FSM
thresholds with :class:`SyncParams`), and computes the closed-loop dominant pole with
:func:`controller.stability.stability_report` — the same call the server makes for
``Diag.dominant_pole_abs``, so the tuning panel and the status show one number.
A setting that is not ``ok`` (unstable, or |λ| ≥ CRITICAL_BAND) must be confirmed before it is
sent.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass

from controller.params import k_eq
from controller.stability import CRITICAL_BAND, StabilityReport, stability_report
from server.pair.setup import Setup
from server.pair.tuning import apply_values, current_values


@functools.cache
def server_setup() -> Setup:
    """The set-up a fresh ``tandem serve`` runs (``ServerLoop``'s default: NAO pair geometry,
    its MPC weights and FSM thresholds)."""
    return Setup()


def default_values() -> dict[str, float]:
    """The tunables as a fresh server runs them."""
    s = server_setup()
    return current_values(s.pair, s.mpc, s.sync, s)


@dataclass(frozen=True)
class Assessment:
    """A slider setting judged: ``error`` (invalid, never sent) or a stability report."""
    values: dict[str, float]
    k_eq_n_per_m: float
    report: StabilityReport | None
    error: str = ""

    @property
    def valid(self) -> bool:
        return not self.error and self.report is not None

    @property
    def ok(self) -> bool:
        """Sendable without confirmation."""
        return self.valid and self.report is not None and self.report.ok

    @property
    def verdict(self) -> str:
        if self.error:
            return "INVALID"
        assert self.report is not None
        if not self.report.stable:
            return "UNSTABLE"
        return "NEAR CRITICAL" if self.report.near_critical else "stable"

    def markdown(self, applied: bool = False) -> str:
        """The pole read-out for the tuning panel (``applied``: this setting was sent, so no
        confirmation is pending)."""
        lines = [f"**K_eq = {self.k_eq_n_per_m:.1f} N/m** (K1 K2 / (K1 + K2))"]
        if self.error:
            lines.append(f"**INVALID** — {self.error}")
            return "  \n".join(lines)
        r = self.report
        assert r is not None
        crit = (f"K_eq* = {r.k_eq_critical_n_per_m:.1f} N/m puts a pole at 1 with Q_d = 0"
                if r.k_eq_critical_n_per_m else "no K_eq* for this pair")
        lines.append(f"dominant pole |λ| = **{r.magnitude:.5f}** with these weights "
                     f"(Q_d = {self.values.get('q_d', 0.0):g}; {crit})")
        if r.ok:
            lines.append("stable")
        elif applied:
            lines.append(f"**{self.verdict}** (|λ| ≥ {CRITICAL_BAND} or ≥ 1): "
                         "confirmed and sent")
        else:
            lines.append(f"**{self.verdict}** (|λ| ≥ {CRITICAL_BAND} or ≥ 1): "
                         "needs confirmation before it is applied")
        return "  \n".join(lines)


def assess(values: Mapping[str, float]) -> Assessment:
    """Judge a complete or partial set of tunable values (missing ones take defaults)."""
    full = default_values()
    full.update({k: float(v) for k, v in values.items()})
    keq = k_eq(full["k1_n_per_m"], full["k2_n_per_m"])
    base = server_setup()
    try:
        pair, mpc, _ = apply_values(base.pair, base.mpc, base.sync, full)
        report = stability_report(pair, mpc)
    except ValueError as exc:
        return Assessment(full, keq, None, str(exc))
    return Assessment(full, keq, report)
