"""``tandem analyze poles``: dominant closed-loop pole vs K_eq for each m0 (§6.4, Fig. 5)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from controller.params import CONTROLLERS, MpcParams, PairParams
from controller.stability import critical_k_eq, pole_sweep, unstable_intervals

PAPER_MPC = MpcParams(controller="mpc", horizon_steps=72, q_e=1.0, r=1e-6, q_x=0.0, q_d=0.0)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("analyze", help="stability analysis")
    what = p.add_subparsers(dest="analysis", metavar="ANALYSIS")
    what.required = True
    poles = what.add_parser("poles", help="dominant closed-loop pole vs K_eq (Fig. 5)")
    poles.add_argument("--m0", type=float, nargs="+", default=[1.0, 2.0],
                       help="carried masses (kg)")
    poles.add_argument("--keq-min", type=float, default=10.0, help="N/m")
    poles.add_argument("--keq-max", type=float, default=300.0, help="N/m")
    poles.add_argument("--keq-step", type=float, default=1.0, help="N/m")
    poles.add_argument("--controller", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS),
                       help="formulations to analyse (default: all)")
    poles.add_argument("--q-d", type=float, default=0.0,
                       help="Q_d of eq. 19 (0 = eq. 17 as in the paper's §6.4)")
    poles.add_argument("--json", type=Path, help="write the sweep as JSON")
    poles.add_argument("--plot", type=Path, help="write the z-plane / |λ| figure (PNG)")
    poles.set_defaults(func=run_poles)


def run_poles(args: argparse.Namespace) -> int:
    if not (0 < args.keq_min < args.keq_max) or args.keq_step <= 0:
        raise ValueError("need 0 < --keq-min < --keq-max and --keq-step > 0")
    ks = np.arange(args.keq_min, args.keq_max + 1e-9, args.keq_step)
    out: dict = {"k_eq_n_per_m": ks.tolist(), "controllers": {},
                 "settings": {"horizon_s": PAPER_MPC.horizon_steps / 60.0, "r_over_q": 1e-6,
                              "q_x": 0.0, "q_d": args.q_d, "sample_period_s": 1 / 60.0}}
    sweeps: dict = {}
    crit = None
    for name in args.controller:
        params = PAPER_MPC.replace(controller=name, q_d=args.q_d)
        out["controllers"][name] = {}
        sweeps[name] = {}
        for m0 in args.m0:
            pair = PairParams(load_mass_kg=m0)
            crit = critical_k_eq(pair.with_k_eq(50.0))
            poles = pole_sweep(pair, params, ks)
            mags = np.abs(poles)
            sweeps[name][m0] = (ks, poles)
            intervals = unstable_intervals(ks, mags)
            out["controllers"][name][f"{m0:g}"] = {
                "m0_kg": m0,
                "poles": [{"k_eq_n_per_m": float(k), "real": float(p.real), "imag": float(p.imag),
                           "abs": float(abs(p))} for k, p in zip(ks, poles)],
                "unstable_k_eq_intervals": [list(iv) for iv in intervals],
                "max_abs": float(mags.max()),
                "k_eq_at_max_abs": float(ks[int(np.argmax(mags))]),
                "k_eq_critical_n_per_m": crit,
            }
            iv = ", ".join(f"[{a:g}, {b:g}]" for a, b in intervals) or "none"
            print(f"{name:13s} m0={m0:g} kg  max|λ|={mags.max():.5f} at K_eq="
                  f"{ks[int(np.argmax(mags))]:g} N/m  |λ|≥1 for K_eq in {iv}")
    if crit is not None:
        print(f"K_eq* (det C_pos = 0, pole at z = 1 when Q_d = 0): {crit:.2f} N/m")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
        print(f"wrote {args.json}")
    if args.plot:
        from server.runs.figures import plot_poles
        plot_poles(sweeps, args.plot, crit)
        print(f"wrote {args.plot}")
    return 0
