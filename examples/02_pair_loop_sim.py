"""02 — The pair loop over the kinematic simulator, in one process.

Runs the server's own pair tick (:class:`server.pair.controller.PairController`, what
``tandem serve`` runs at 60 Hz) over the kinematic simulator of ``tandem sim`` behind two
ordinary bridges (same safety state machine, force observer and wire messages as on a NAO),
stepped in lockstep and faster than real time. The scenario is ``slip-recover``: the pair
stands 1 s, walks at 0.03 m/s, and robot 2 slips 2 cm forward 2 s into the walk; the arm
encoders measure the slip (eq. 21–24), the state feedback re-anchors the MPC and the pair
settles back to its rest distance (see docs/closed-loop.md).

Run it from the repository root::

    .venv/bin/python examples/02_pair_loop_sim.py                 # the whole scenario
    .venv/bin/python examples/02_pair_loop_sim.py --seconds 4     # cut short
    .venv/bin/python examples/02_pair_loop_sim.py --plot out/slip-recover.png

It prints the run's metrics (the keys of ``tandem scenario slip-recover --plant sim --json F``)
and takes a few seconds.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from server.runs.pair_run import pair_scenario, plot_recovery, run_pair_scenario


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=None,
                    help="simulated seconds to run (default: the whole scenario)")
    ap.add_argument("--plot", type=Path, default=None, metavar="FILE.png",
                    help="also plot Δ (true, measured, model) and the FSM state")
    args = ap.parse_args(argv)

    spec = pair_scenario("slip-recover")
    res = run_pair_scenario(spec, "sim", duration_s=args.seconds)
    m = res.metrics
    print(f"{m['scenario']} over the {m['plant']!r} plant: {m['ticks']} ticks, "
          f"{m['duration_s']:.2f} s simulated, {m['realtime_factor']:.1f}x real time")
    settle = "never" if m["settle_s"] is None else f"after {m['settle_s']:.2f} s"
    print(f"  slip at t = {res.disturbance_s:.2f} s; settled (|Δ| <= 5 mm for good) {settle}")
    print(f"  max true |Δ| {1000 * m['max_abs_rel_disp_true_m']:.2f} mm, "
          f"final {1000 * m['final_abs_rel_disp_true_m']:.2f} mm, "
          f"arm-limit ticks {m['arm_limit_ticks']}, would have fallen: {m['would_have_fallen']}")
    print(f"  FSM transitions {m['fsm_transitions']}, slips detected {m['slips_detected']}, "
          f"mass estimate {m['mass_est_kg']:.3f} kg (true {m['load_mass_true_kg']:.3f})")
    if args.plot is not None:
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        plot_recovery(res, args.plot, "slip-recover (kinematic simulator)")
        print(f"  plot: {args.plot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
