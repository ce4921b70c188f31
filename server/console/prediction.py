"""What a tuning change would do to the relative displacement Δ, predicted before it is sent:
the server's own pair loop over the kinematic simulator (:func:`server.runs.pair_run.
run_pair_scenario`) with the candidate parameters, walking with a slip of robot 2, judged
against the arms' range (the FSM's arms-at-limit thresholds ε2 and ε4, §7).

:class:`Predictor` runs one prediction at a time on its own thread, latest request wins, so a
dragged slider costs one run per pause, never one per step of the drag, and never a tick of
the server (it runs in the console's process).
"""

from __future__ import annotations

import dataclasses
import logging
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from server.pair.tuning import apply_values
from server.runs import pair_run

log = logging.getLogger("tandem.console")

PREDICTION_PLANT = "sim"
PREDICTION_SLIP_M = 0.01          # robot 2 slips this far along the pair's axis while walking
NEAR_LIMIT = 0.8                  # a worst |Δ| beyond this share of the arms' range: confirm
STEADY_SHARE = 0.5                # a steady |Δ| beyond this share of the arms' range: confirm
PREDICTION_WALK = pair_run.PairScenario("tuning-prediction", n_steps=6, speed_m_s=0.03,
                                        slip_robot=2, slip_m=PREDICTION_SLIP_M, tail_s=3.0)


@dataclass(frozen=True)
class DeltaPrediction:
    """Δ over the prediction walk (m): its worst |Δ|, its value at the end (the steady state
    the pair settles to), the settling time after the slip (s; None: never within 5 mm), and
    the arms' range (ε2, ε4) of these parameters. ``error``: the run failed (its reason)."""

    worst_abs_m: float
    steady_m: float
    settle_s: float | None
    arm_range_m: tuple[float, float]
    error: str = ""

    @property
    def near_limit(self) -> bool:
        """Whether the change should be confirmed: near the arms' range, not settling, or
        failing."""
        reach = min(-self.arm_range_m[0], self.arm_range_m[1])
        return bool(self.error) or self.worst_abs_m >= NEAR_LIMIT * reach or \
            abs(self.steady_m) >= STEADY_SHARE * reach or self.settle_s is None

    def markdown(self) -> str:
        lo, hi = (100 * v for v in self.arm_range_m)
        head = (f"Predicted Δ ({PREDICTION_PLANT}, {100 * PREDICTION_SLIP_M:.0f} cm slip while "
                f"walking):")
        if self.error:
            return f"{head} **the run failed**: {self.error}"
        settle = "**never settles**" if self.settle_s is None else \
            f"settles in {self.settle_s:.1f} s"
        flag = " — **near the arms' limit**" if self.near_limit else ""
        return (f"{head} worst |Δ| **{100 * self.worst_abs_m:.1f} cm**, steady "
                f"{100 * self.steady_m:+.1f} cm, {settle}; arms' range {lo:+.1f} … "
                f"{hi:+.1f} cm{flag}")


def predict(values: Mapping[str, float]) -> DeltaPrediction:
    """Run the prediction walk with the tunables ``values`` (a complete set).

    Raises:
        ValueError: the values are not a valid parameter set.
    """
    base = pair_run.scenario_setup(PREDICTION_PLANT)
    pair, mpc, sync = apply_values(base.pair, base.mpc, base.sync, dict(values))
    setup = dataclasses.replace(base, pair=pair, mpc=mpc, sync=sync)
    arms = (sync.eps2_m, sync.eps4_m)
    try:
        res = pair_run.run_pair_scenario(PREDICTION_WALK, PREDICTION_PLANT, setup=setup)
    except RuntimeError as exc:              # the controller failed or a robot side stopped
        return DeltaPrediction(float("inf"), float("inf"), None, arms, str(exc))
    m = res.metrics
    return DeltaPrediction(float(m["max_abs_rel_disp_true_m"]),
                           float(res.rel_disp_true_m[-1]), m["settle_s"], arms)


class Predictor:
    """Predictions on one worker thread, the latest request first; ``on_done(values,
    prediction)`` runs on that thread after each."""

    def __init__(self, on_done: Callable[[dict[str, float], DeltaPrediction], None]) -> None:
        self._on_done = on_done
        self._cv = threading.Condition()
        self._request: dict[str, float] | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="console-predict", daemon=True)
        self._thread.start()

    def request(self, values: Mapping[str, float]) -> None:
        """Predict ``values`` next (replacing a request not yet started)."""
        with self._cv:
            self._request = dict(values)
            self._cv.notify()

    def close(self) -> None:
        with self._cv:
            self._closed = True
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while self._request is None and not self._closed:
                    self._cv.wait()
                if self._closed:
                    return
                values, self._request = self._request, None
            try:
                prediction = predict(values)
            except Exception as exc:     # noqa: BLE001 - the worker must outlive a bad run
                log.exception("tuning prediction failed")
                prediction = DeltaPrediction(float("inf"), float("inf"), None, (0.0, 0.0),
                                             str(exc))
            try:
                self._on_done(values, prediction)
            except Exception:            # noqa: BLE001 - a closing page must not end the worker
                log.debug("tuning prediction callback failed", exc_info=True)
