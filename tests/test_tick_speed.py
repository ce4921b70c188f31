"""The server tick's shortcuts give what the long way gives, to the bit."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller import pair_frame, series
from controller import planner as lp
from controller.frame_observer import FrameObserverParams, FrameObserverState, observe_planar
from controller.mpc import CentralizedController
from controller.pair_frame import planned_yaw
from controller.params import MpcParams
from controller.stability import stability_report
from robots.nao_model import as_joint_vector
from server.pair.controller import PairController
from server.pair.setup import Setup
from server.runs.pair_loop import drive_pair, scenario_setup
from server.runs.plants import make_plant


def test_the_stability_report_of_a_built_controller_is_the_one_built_alone() -> None:
    pair = Setup().pair
    for mpc in (MpcParams(), MpcParams(constrain_zmp=True, constrain_rel_disp=True),
                MpcParams(controller="lqr"), MpcParams(controller="mpc-terminal")):
        built = CentralizedController(pair, mpc).axes["x"]
        assert stability_report(pair, mpc, built) == stability_report(pair, mpc)


def _fields(obj: object) -> set[str]:
    return {f.name for f in dataclasses.fields(obj)}


def test_the_ticks_frozen_results_hold_every_field() -> None:
    """``controller.frozen.frozen`` is given every field where a tick builds its results."""
    setup = scenario_setup("sim")
    ctrl, outs = PairController(setup), []
    plant = make_plant("sim", setup)
    drive_pair(plant, ctrl, 40, lambda t, c: lp.VelocityCommand(0.03) if t > 0.2 else None,
               on_output=lambda k, out: outs.append(out))
    out = outs[-1]
    objs = [out, *out.robots, out.result, *out.result.axes.values(), *ctrl.arms, *ctrl.mass,
            ctrl.observer, ctrl.plan, ctrl.estimator().estimate(np.zeros(25), np.zeros(25))]
    for obj in [*objs, plant.truth(), plant._truth()]:
        assert _fields(obj) <= set(vars(obj)), type(obj).__name__
    assert out == dataclasses.replace(out) and out.diag_robots


def test_the_one_sum_finiteness_checks_decide_as_the_elementwise_ones() -> None:
    with np.errstate(over="ignore"):
        assert as_joint_vector(np.full(25, 1e308)) is not None    # finite; the sum overflows
    for bad in (math.nan, math.inf, -math.inf):
        q = np.zeros(25)
        q[7] = bad
        with pytest.raises(ValueError, match="non-finite joint angles"):
            as_joint_vector(q)
    params = FrameObserverParams(max_innovation_m=10.0)
    state, corr, slip = observe_planar(FrameObserverState(), (1e308, 0.0), (1e308, 0.0),
                                       (1.0, 0.0), params, 1e308)
    assert corr == (0.0, 0.0) and not slip
    for i in range(7):
        args = [0.0] * 7
        args[i] = math.nan
        with pytest.raises(ValueError, match="must be finite"):
            observe_planar(FrameObserverState(), tuple(args[0:2]), tuple(args[2:4]),
                           tuple(args[4:6]), params, args[6])


def test_the_compiled_estimate_refuses_a_non_finite_joint_as_the_checked_one() -> None:
    est = PairController(scenario_setup("sim")).estimator()
    for robot in (0, 1):
        for bad in (math.nan, math.inf):
            q = [np.zeros(25), np.zeros(25)]
            q[robot][11] = bad
            for checked in (False, True):
                with pytest.raises(ValueError, match="non-finite joint angles"):
                    est.estimate(*q, checked=checked)


def test_the_planned_yaw_skips_only_steps_that_move_no_sample() -> None:
    """The steps lifted after planned_yaw's last time move none of its samples: with a far
    time added, which every step moves, the samples before it are the same to the bit."""
    ctrl = PairController(Setup())
    ctrl.set_command(lp.VelocityCommand(0.03, 0.0, 0.1))
    seen = 0
    for k in range(240):
        assert ctrl.tick(k / 60, 1 / 60, (None, None)).ok
        t = k / 60 + np.array([0.0]) if k % 2 else k / 60 + np.arange(0, 73) / 60
        skipped = planned_yaw(ctrl.plan, t)
        every = planned_yaw(ctrl.plan, np.append(t, 1e6))[:-1]
        assert skipped.tobytes() == every.tobytes()
        seen += any(st.lift_s > t[-1] for st in ctrl.plan.steps)
    assert seen > 100
    step = ctrl.plan.steps[0]                # the cached sole yaws are shared: read-only
    assert not any(a.flags.writeable for a in (*step.sole_turn_rad, step.before.sole_yaws_rad))


def test_the_series_unwrap_and_gradient_are_numpys_to_the_bit() -> None:
    rng = np.random.default_rng(25)
    for trial in range(3000):
        n = int(rng.integers(1, 80))
        p = np.cumsum(rng.normal(0.0, 2.0, n))
        if trial % 3 == 0:                  # a jump of exactly ±π (np.unwrap's boundary case)
            p[rng.integers(0, n)] = p[0] + math.pi * rng.choice([-1.0, 1.0])
        if trial % 7 == 0:                  # on a grid of π/2: many exact boundaries
            p = np.round(p * 2.0 / math.pi) * (math.pi / 2.0)
        if trial % 11 == 0:
            p[rng.integers(0, n)] = math.nan
        if trial % 2 == 1:                  # no jump: a heading's horizon, signed zeros in it
            p = np.cumsum(rng.normal(0.0, 0.05, n))
            p[rng.integers(0, n, 3)] = -0.0
        assert series.unwrap(p).tobytes() == np.unwrap(p).tobytes()
        if n > 1:
            h = float(rng.uniform(1e-3, 1.0))
            assert series.gradient(p, h).tobytes() == np.gradient(p, h).tobytes()


def _state_to_frame_the_long_way(state, frame):
    """pair_frame.state_to_frame with array operations: shift, rotate, less the rest rates."""
    x, y = state["x"].copy(), state["y"].copy()
    x[[0, 3]] += -frame.origin_m[0]
    y[[0, 3]] += -frame.origin_m[1]
    c, s = math.cos(-frame.yaw_rad), math.sin(-frame.yaw_rad)
    out = {"x": c * x - s * y, "y": s * x + c * y}
    for a, ax in enumerate(("x", "y")):
        out[ax][4] -= frame.rest_vel_m_s[a]
        out[ax][5] -= frame.rest_acc_m_s2[a]
    return out


def _next_state_to_world_the_long_way(state, frame):
    """pair_frame.next_state_to_world with array operations: the rest, rotate, shift."""
    x, y = state["x"].copy(), state["y"].copy()
    for a, v in enumerate((x, y)):
        v[3:] += (frame.next_rest_m[a], frame.next_rest_vel_m_s[a], frame.next_rest_acc_m_s2[a])
    c, s = math.cos(frame.yaw_rad), math.sin(frame.yaw_rad)
    out = {"x": c * x - s * y, "y": s * x + c * y}
    out["x"][[0, 3]] += frame.origin_m[0]
    out["y"][[0, 3]] += frame.origin_m[1]
    return out


def test_the_pair_frames_float_state_conversions_are_the_array_ones_to_the_bit() -> None:
    """state_to_frame, next_state_to_world and the short vectors' rotation in floats give the
    array operations' values."""
    rng = np.random.default_rng(25)
    for _ in range(300):
        yaws = np.cumsum(rng.normal(0.0, 0.02, 8)) + rng.uniform(-math.pi, math.pi)
        frame = pair_frame.pair_frame(yaws[0], yaws[1:], 0.6, 1 / 60, rng.normal(0.0, 2.0, 2),
                                      rng.normal(0.0, 0.01, (2, 2)))
        state = {ax: rng.normal(0.0, 1.0, 6) for ax in ("x", "y")}
        for fast, slow in ((pair_frame.state_to_frame, _state_to_frame_the_long_way),
                           (pair_frame.next_state_to_world, _next_state_to_world_the_long_way)):
            got, want = fast(state, frame), slow(state, frame)
            assert all(got[ax].tobytes() == want[ax].tobytes() for ax in ("x", "y"))
        x, y = rng.normal(0.0, 1.0, (2, 2))
        got, want = pair_frame._rotated_vectors(x, y, yaws[0]), pair_frame._rotate_xy(x, y, yaws[0])
        assert all(g.tobytes() == w.tobytes() for g, w in zip(got, want))


def test_the_heading_read_from_the_ticks_horizon_is_the_one_time_planned_yaw() -> None:
    """PairController.yaw_rad reads the first of the horizon's planned yaws, which the tick's
    frame reads too: the planned_yaw of the one time now, to the bit; the pair's axis is its
    cosine and sine."""
    ctrl = PairController(Setup())
    ctrl.set_command(lp.VelocityCommand(0.03, 0.0, 0.1))
    turned = 0
    for k in range(240):
        assert ctrl.tick(k / 60, 1 / 60, (None, None)).ok
        one = float(planned_yaw(ctrl.plan, np.array([k / 60]))[0])
        assert ctrl.yaw_rad.hex() == one.hex() or not ctrl._turned()
        axis = (math.cos(ctrl.yaw_rad), math.sin(ctrl.yaw_rad))     # the kept axis is its own
        assert [v.hex() for v in ctrl._axis_xy()] == [v.hex() for v in axis]
        turned += ctrl._turned() and one != 0.0
    assert turned > 100


def _filled_soles(times, lifts, spans, y0, turn, start) -> np.ndarray:
    """The soles' yaws as a step-by-step numpy fill writes them (each step over the times it
    has lifted by, in order)."""
    yaws = np.broadcast_to(start[..., None], (2, 2, len(times))).copy()
    for k in range(len(lifts)):
        w = np.clip((times - lifts[k]) / spans[k], 0.0, 1.0)
        w = w * w * (3.0 - 2.0 * w)
        live = times >= lifts[k]
        yaws[..., live] = (y0[..., k:k + 1] + w[None, None, :] * turn[..., k:k + 1])[..., live]
    return yaws


def test_the_compiled_sole_yaws_are_the_step_by_step_fill_to_the_bit() -> None:
    """heading_kernels.turned_soles, its shared yaws spread over the times, is the numpy fill,
    steps out of order, times on a lift, before every step and after, sorted and not, a signed
    zero and a NaN time among them; sorted times share the yaws of a phase."""
    from controller.heading_kernels import turned_soles

    rng = np.random.default_rng(21)
    shared = 0
    for n in range(1, 600):
        m = 1 + n % 4
        lifts = rng.uniform(0.0, 1.0, m)
        spans = np.maximum(rng.uniform(-0.1, 0.4, m), 1e-9)
        times = rng.uniform(-0.2, 1.6, 1 + n % 80)
        times[0] = lifts[n % m]
        if n % 5 == 0:
            times[-1] = math.nan
        y0, turn = rng.uniform(-4.0, 4.0, (2, 2, m)), rng.uniform(-0.3, 0.3, (2, 2, m))
        turn[0, 0, 0] = -0.0
        start = rng.uniform(-4.0, 4.0, (2, 2))
        if n % 2:
            times[1:] = np.sort(times[1:])
        soles, index = turned_soles(times, lifts, spans, y0, turn, start)
        got = np.ascontiguousarray(np.moveaxis(soles[index], 0, -1))
        assert got.tobytes() == _filled_soles(times, lifts, spans, y0, turn, start).tobytes()
        shared += len(soles) < len(times)
    assert shared > 200


def test_the_spread_headings_are_the_unwrapped_ones_to_the_bit() -> None:
    """heading_kernels.spread_headings spreads the distinct headings over the times and unwraps
    them as series.unwrap does, or says it cannot (a jump of π or more, a NaN)."""
    from controller.heading_kernels import spread_headings

    rng = np.random.default_rng(4)
    refused = 0
    for trial in range(2000):
        m = int(rng.integers(1, 50))
        headings = np.cumsum(rng.normal(0.0, (0.01, 0.5, 2.0)[trial % 3], m)) % (2 * math.pi) - math.pi
        if trial % 5 == 0:
            headings[rng.integers(0, m)] = (-0.0, math.nan)[trial % 2]
        index = np.sort(rng.integers(0, m, int(rng.integers(0, 80))))
        got, jump_free = spread_headings(headings, index)
        refused += not jump_free
        if jump_free:
            assert got.tobytes() == series.unwrap(headings[index]).tobytes()
        else:
            assert not np.abs(np.diff(headings[index])).max() < math.pi
    assert 100 < refused < 1900


def _circular_mean(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.arctan2(np.sin(a) + np.sin(b), np.cos(a) + np.cos(b))


def test_the_planned_yaw_is_the_step_by_step_fills_to_the_bit() -> None:
    """planned_yaw of a turning pair's plans, tick after tick, is the headings of the numpy
    fill of its steps' sole yaws."""
    ctrl = PairController(Setup())
    ctrl.set_command(lp.VelocityCommand(0.03, 0.0, 0.15))
    for k in range(200):
        assert ctrl.tick(k / 60, 1 / 60, (None, None)).ok
        t = k / 60 + np.arange(0, 73) / 60
        steps = ctrl.plan.steps
        yaws = _filled_soles(t, np.array([st.lift_s for st in steps]),
                             np.array([max(st.land_s - st.lift_s, 1e-9) for st in steps]),
                             np.concatenate([st.sole_turn_rad[0] for st in steps] or
                                            [np.zeros((2, 2, 0))], axis=-1),
                             np.concatenate([st.sole_turn_rad[1] for st in steps] or
                                            [np.zeros((2, 2, 0))], axis=-1),
                             ctrl.plan.start.sole_yaws_rad)
        torso = _circular_mean(yaws[:, 0], yaws[:, 1])
        expected = series.unwrap(_circular_mean(torso[0], torso[1] - np.pi))
        assert planned_yaw(ctrl.plan, t).tobytes() == expected.tobytes()


def test_the_frames_references_are_each_corners_rotation_to_the_bit() -> None:
    """references_to_frame's products, made once per corner coordinate, are the rotation of
    each reference and each bound box corner about the frame's origin (``_rotate_xy``)."""
    from controller.mpc_types import AxisReference

    rng = np.random.default_rng(8)
    for _ in range(200):
        n = int(rng.integers(2, 40))
        frame = pair_frame.pair_frame(float(rng.uniform(-3, 3)), rng.uniform(-3, 3, n), 0.6,
                                      1 / 60, rng.uniform(-2, 2, 2), rng.uniform(-1, 1, (2, 2)))
        lo = {ax: rng.uniform(-2, 0, (n, 2)) for ax in "xy"}
        refs = {ax: AxisReference(rng.uniform(-2, 2, (n, 2)), lo[ax], lo[ax] + 0.2) for ax in "xy"}
        got = pair_frame.references_to_frame(refs, frame)
        ox, oy = frame.origin_m
        shift = pair_frame._zmp_shift(frame)[1:n + 1]
        rx, ry = pair_frame._rotate_xy(refs["x"].zmp_ref_m - ox, refs["y"].zmp_ref_m - oy,
                                       -frame.yaw_rad)
        corners = [pair_frame._rotate_xy(cx - ox, cy - oy, -frame.yaw_rad)
                   for cx in (refs["x"].zmp_min_m, refs["x"].zmp_max_m)
                   for cy in (refs["y"].zmp_min_m, refs["y"].zmp_max_m)]
        for a, ref in ((0, rx), (1, ry)):
            b = np.stack([c[a] for c in corners])
            ax = got["xy"[a]]
            assert ax.zmp_ref_m.tobytes() == (ref - shift[:, :, a]).tobytes()
            assert ax.zmp_min_m.tobytes() == (b.min(axis=0) - shift[:, :, a]).tobytes()
            assert ax.zmp_max_m.tobytes() == (b.max(axis=0) - shift[:, :, a]).tobytes()


def test_a_replaced_result_is_dataclasses_replace() -> None:
    """pair_frame._replaced gives dataclasses.replace's fields, a cached prediction left
    behind."""
    from controller.mpc_types import AxisPlan, ControlResult

    plan = AxisPlan(np.zeros(2), np.ones(6), "ok", 3, 1e-4, None, 1, 0,
                    trajectories=lambda: (np.zeros((2, 2)), np.zeros((2, 2))))
    assert plan.predicted_com_m.shape == (2, 2)        # cached on the old plan
    new = lambda: (np.ones((3, 2)), np.ones((3, 2)))   # noqa: E731
    got = pair_frame._replaced(plan, jerk_m_s3=np.ones(2), trajectories=new)
    want = dataclasses.replace(plan, jerk_m_s3=np.ones(2), trajectories=new)
    for f in dataclasses.fields(AxisPlan):
        a, b = getattr(got, f.name), getattr(want, f.name)
        assert (a.tobytes() == b.tobytes()) if isinstance(a, np.ndarray) else a == b
    assert got.predicted_com_m.shape == (3, 2)
    result = ControlResult(True, None, {"x": plan}, {"x": np.zeros(2)})
    assert pair_frame._replaced(result, axes={}) == dataclasses.replace(result, axes={})


def test_the_kept_zmp_gain_is_the_models_and_the_heading_test_is_ptps() -> None:
    """The turning tick's ZMP gain (CentralizedController.zmp_acc_gain_s2) is the models' C[:, 5]
    per axis to the bit, read-only; its 'is the heading moving' test (max > min) is np.ptp > 0."""
    ctrl = CentralizedController(Setup().pair, MpcParams())
    rebuilt = np.array([ctrl.models[ax].c[:, 5] for ax in ("x", "y")])
    assert ctrl.zmp_acc_gain_s2.tobytes() == rebuilt.tobytes()
    assert ctrl.zmp_acc_gain_s2.shape == rebuilt.shape and not ctrl.zmp_acc_gain_s2.flags.writeable
    rng = np.random.default_rng(3)
    series_ = [np.zeros(5), np.full(5, -0.0), np.array([0.0, -0.0]), np.array([1.0]),
               np.array([0.1, np.nan]), np.array([np.inf, np.inf]), np.array([-np.inf, np.inf]),
               np.cumsum(rng.normal(size=73) * 1e-3)]
    with np.errstate(invalid="ignore"):
        for y in series_:
            assert (y.max() > y.min()) == (np.ptp(y) > 0.0), y


def test_the_compiled_pair_frame_is_numpys_to_the_bit() -> None:
    """pair_frame's compiled pass (controller.frame_kernels) gives the numpy frame's fields to
    the bit on jump-free horizons (signed zeros, still and turning ones, short ones), and a
    horizon with a jump or a NaN goes the numpy way."""
    rng = np.random.default_rng(11)
    compiled = 0
    for trial in range(600):
        n = int(rng.integers(2, 80))
        scale = (1e-4, 1e-2, 0.3, 1.0)[trial % 4]
        horizon = np.cumsum(rng.normal(size=n) * scale) + rng.normal() * 3.0
        now = float(horizon[0] - rng.normal() * scale)
        if trial % 7 == 0:
            horizon[rng.integers(0, n)] = -0.0
        if trial % 11 == 0:
            now, horizon[:] = -0.0, 0.0
        if trial % 13 == 0:
            horizon[rng.integers(0, n)] = np.nan
        args = (now, horizon, (0.5, 0.62, 1.0)[trial % 3], (1 / 60, 0.02)[trial % 2],
                rng.normal(size=2), rng.normal(size=(2, 2)) * 0.03)
        compiled += bool(pair_frame.rest_headings(now, horizon)[2])
        got, ref = pair_frame.pair_frame(*args), pair_frame._numpy_frame(*args)
        for f in dataclasses.fields(ref):
            a, b = np.asarray(getattr(got, f.name)), np.asarray(getattr(ref, f.name))
            assert a.shape == b.shape and a.tobytes() == b.tobytes(), (trial, f.name)
    assert compiled > 400
