"""Live uPlot charts (numeric x axis: controller time in s) and the status panel.

Charts: ZMP and its reference per robot (x and y, cm, relative to the robot's CoM reference so
they read after metres of walking), the CoM distance x_c2 − x_c1 − L (model and measured) with
its eq. 20 bounds, the interaction force per robot, and the compute per tick (the tick's time
and OSQP's, auto-scaled). The status panel shows the
server state, FSM state, loop rate and overruns, each robot's link (liveliness, state age),
fallbacks, rejected messages and who sent the last commands. Both are shared by all clients.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import viser
import viser.uplot as uplot

from robots.wire import schemas
from server.console.commands import Sent
from server.console.feed import History, Snapshot

BLUE, RED, GREY = "rgb(60,120,230)", "rgb(220,70,60)", "rgb(120,120,120)"
LIGHT_BLUE, LIGHT_RED = "rgba(60,120,230,0.45)", "rgba(220,70,60,0.45)"
MAX_POINTS = 300            # per series and update (10 s at 60 Hz decimated to 30 Hz)
# charts whose y axis spans at least ± this (their unit): at standstill the interaction force
# (K_eq·Δ of the model) moves by ~0.01 N with the arm encoders' quantization, which an
# auto-scaled axis would blow up into a swing (docs/console.md)
MIN_HALF_SPAN = {"Interaction force [N]": 1.0}
Y_RANGE_STEP = 0.5          # the fixed y range moves in these steps (its unit)
REL_DISP_CHART = "CoM distance x_c2 − x_c1 − L [cm]"
FSM_NAMES = {0: "0 (controller not running)", 1: "1 nominal", 2: "2 too close",
             3: "3 arms at limit (close)",
             4: "4 too far", 5: "5 arms at limit (far)"}


def fsm_text(d: schemas.Diag) -> str:
    """The synchronization FSM as a Diag reports it; 0 with robots in it is a controller that
    runs without the FSM (a §8.1 walk planned in advance, as the demos replay)."""
    if d.fsm_state == 0 and d.robots:
        return "off (a walk planned in advance, §8.1)"
    return FSM_NAMES.get(d.fsm_state, str(d.fsm_state))


# chart title -> (y label, [(column, legend, colour, dashed)])
CHARTS: dict[str, tuple[str, list[tuple[str, str, str, bool]]]] = {
    "ZMP − CoM ref, robot 1 [cm]": ("cm", [
        ("zmp1_x", "x", BLUE, False), ("zmp1_ref_x", "x ref", BLUE, True),
        ("zmp1_y", "y", LIGHT_BLUE, False), ("zmp1_ref_y", "y ref", LIGHT_BLUE, True)]),
    "ZMP − CoM ref, robot 2 [cm]": ("cm", [
        ("zmp2_x", "x", RED, False), ("zmp2_ref_x", "x ref", RED, True),
        ("zmp2_y", "y", LIGHT_RED, False), ("zmp2_ref_y", "y ref", LIGHT_RED, True)]),
    REL_DISP_CHART: ("cm", [("rel_disp", "Δ model", "black", False),
                            ("rel_disp_measured", "Δ measured", "darkorange", False),
                            ("rel_disp_lo", "e⁻", GREY, True),
                            ("rel_disp_hi", "e⁺", GREY, True)]),
    "Interaction force [N]": ("N", [("force1", "robot 1", BLUE, False),
                                    ("force2", "robot 2", RED, False)]),
    "Compute per tick [ms]": ("ms", [("tick_ms", "tick", "teal", False),
                                     ("solve_ms", "QP solver (0: closed form)", "purple", False),
                                     ("estimation_ms", "estimation", "olive", True),
                                     ("plan_ms", "plan", "orange", True),
                                     ("mpc_ms", "MPC", "brown", True),
                                     ("compliance_ms", "arms + outputs", "grey", True)]),
}


def solver_text(d: schemas.Diag) -> str:
    """What the MPC did this tick: OSQP's time, or that the closed form sufficed (OSQP is only
    called when a bound would bind, so 0 ms is then the true solver time)."""
    statuses = set(d.solver_status)
    if not d.robots:
        return "controller not running (the server is not RUNNING)"
    if d.controller == "lqr" or statuses == {"lqr"}:
        how = "LQR preview (no QP)"
    elif statuses <= {"closed-form"}:
        how = "closed form (no bound active, QP solver not called)"
    else:
        how = (f"QP {d.solver_time_s * 1e3:.2f} ms, {d.iterations} it "
               f"({', '.join(d.solver_status)})")
    return f"{how}; tick {d.tick_s * 1e3:.2f} ms"


def estimates_text(d: schemas.Diag) -> str:
    """The estimators of §8.2 (eq. 21–24 Δ, eq. 29 mass) and the slip detector."""
    meas = "not reported" if d.rel_disp_measured_m is None else \
        f"{d.rel_disp_measured_m * 100:+.2f} cm (model {d.rel_disp_m * 100:+.2f} cm)"
    mass = "not reported" if d.mass_est_kg is None else f"{d.mass_est_kg:.2f} kg"
    share = "—" if d.load_share_est_robot1 is None else f"{d.load_share_est_robot1:.2f}"
    return (f"**Estimates:** Δ measured {meas} · m0 est {mass} (robot 1 share {share}) · "
            f"**slips detected {d.slips_detected}**")


class PlotPanel:
    """The charts, in a panel of the shared GUI docked on the left."""

    def __init__(self, gui: Any) -> None:
        self.handles: dict[str, tuple[Any, list[str]]] = {}
        self._version = -1
        self._ranges: dict[str, tuple[float, float]] = {}
        self.panel = gui.add_panel()
        with self.panel.add_tab("Plots"):
            for title, (ylabel, series) in CHARTS.items():
                cols = [c for c, *_ in series]
                spec = [uplot.Series(label="t [s]")] + [
                    uplot.Series(label=leg, stroke=col, width=1.5,
                                 **({"dash": (6.0, 4.0)} if dashed else {}))
                    for _, leg, col, dashed in series]
                empty = tuple(np.zeros(2) for _ in range(len(series) + 1))
                handle = gui.add_uplot(
                    empty, tuple(spec), title=title, aspect=2.0,
                    scales={"x": uplot.Scale(time=False, auto=True),
                            "y": uplot.Scale(auto=True)},
                    axes=(uplot.Axis(label="t [s]"), uplot.Axis(label=ylabel)),
                    legend=uplot.Legend(show=True))
                self.handles[title] = (handle, cols)
        self.panel.dock_left()

    def _floor_range(self, name: str, handle: Any, series: list[np.ndarray]) -> None:
        """Give chart ``name`` a y range of at least ±MIN_HALF_SPAN, widened (in steps of
        Y_RANGE_STEP) to hold its data; sent only when it changes."""
        half = MIN_HALF_SPAN[name]
        values = np.concatenate([s[np.isfinite(s)] for s in series] or [np.zeros(0)])
        lo = min(-half, float(values.min()) if values.size else 0.0)
        hi = max(half, float(values.max()) if values.size else 0.0)
        rng = (math.floor(lo / Y_RANGE_STEP) * Y_RANGE_STEP,
               math.ceil(hi / Y_RANGE_STEP) * Y_RANGE_STEP)
        if self._ranges.get(name) != rng:
            self._ranges[name] = rng
            handle.scales = {"x": uplot.Scale(time=False, auto=True),
                             "y": uplot.Scale(auto=False, range=rng)}

    def update(self, history: History) -> None:
        """Push the newest window of history to every chart (if anything arrived)."""
        if history.version == self._version:
            return
        self._version = history.version
        win = history.window()
        if len(win["t_s"]) < 2:
            return
        step = -(-len(win["t_s"]) // MAX_POINTS)            # ceil: at most MAX_POINTS a series
        win = {k: v[::step] for k, v in win.items()}
        t = win["t_s"]
        measured = win["rel_disp_measured"]
        if not np.isfinite(measured).any():    # the robot sides report no arm kinematics
            win["rel_disp_measured"] = win["rel_disp"]
        title = REL_DISP_CHART + ("" if np.isfinite(measured).any() else
                                  " (Δ measured: not reported)")
        for name, (handle, cols) in self.handles.items():
            handle.data = (t,) + tuple(np.nan_to_num(win[c], nan=0.0) for c in cols)
            if name in MIN_HALF_SPAN:
                self._floor_range(name, handle, [win[c] for c in cols])
            if name == REL_DISP_CHART and handle.title != title:
                handle.title = title


def status_markdown(snap: Snapshot, alive: set[str], sent: Iterable[Sent], refused_ws: int
                    ) -> str:
    """The status panel's text for one snapshot."""
    lines: list[str] = []
    st = snap.status
    if st is None:
        lines.append("**Server:** no status received")
    else:
        s = st.msg
        rate = 1.0 / s.period_s if s.period_s > 0 else 0.0
        lines.append(f"**Server: {s.state}** "
                     f"(status age {st.age_s:.2f} s) {s.message}")
        lines.append(f"**FSM:** {FSM_NAMES.get(s.fsm_state, s.fsm_state)} · loop {rate:.1f} Hz, "
                     f"jitter {s.jitter_s * 1e3:.2f} ms, tick p99 {s.tick_p99_s * 1e3:.2f} ms, "
                     f"**overruns {s.overruns}**")
        for link in s.links:
            lines.append(f"**Link robot {link.robot}:** {'alive' if link.alive else '**DOWN**'}"
                         f", state age {link.state_age_s * 1e3:.0f} ms, safety {link.safety}, "
                         f"rejected {link.rejected}")
        lines.append(f"**Fallbacks:** {', '.join(s.fallbacks) or 'none'} · **rejected:** "
                     + (", ".join(f"{k} {v}" for k, v in s.rejected.items()) or "none"))
    for rid in (1, 2):
        rec = snap.states.get(rid)
        if rec is None:
            lines.append(f"**Robot {rid} (console view):** no state received")
        else:
            m = rec.msg
            lines.append(f"**Robot {rid} (console view):** {m.safety}, {m.backend}, state age "
                         f"{rec.age_s * 1e3:.0f} ms{', E-STOP latched' if m.estop else ''}"
                         f"{', walking' if m.walking else ''}")
    if snap.diag is not None:
        d = snap.diag.msg
        lines.append(f"**Controller:** {d.controller}, K_eq {d.k_eq_n_per_m:.1f} N/m, |λ| "
                     f"{d.dominant_pole_abs:.4f}{'' if d.stable else ' **UNSTABLE**'}, "
                     f"Δ {d.rel_disp_m * 100:+.2f} cm, "
                     f"FSM {fsm_text(d)}")
        lines.append(f"**MPC:** {solver_text(d)}")
        lines.append(estimates_text(d))
        if d.last_command:
            lines.append(f"**Last command (server):** `{d.last_operator}`: {d.last_command}")
    roles = sorted(alive)
    lines.append(f"**Alive:** {', '.join(roles) or 'none'} · refused cross-origin WebSockets: "
                 f"{refused_ws}")
    recent = list(sent)[-4:]
    if recent:
        lines.append("**Sent from this console:**")
        lines += [f"- {'sent' if s.ok else 'REFUSED'} `{s.operator}`: {s.text}" for s in reversed(recent)]
    return "  \n".join(lines)


def add_status(gui: Any, order: float = 2.0) -> viser.GuiMarkdownHandle:
    """The status folder's markdown handle."""
    with gui.add_folder("Status", order=order):
        return gui.add_markdown("**Server:** waiting for data")
