"""The simulators' fast paths give the very floats of the numpy code they replace."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from controller.footsteps import convex_hull as reference_hull
from controller.footsteps import sole_corners
from robots.physics.pair import PhysicsPair
from robots.sim_physics import convex_hull, polygon_distance
from robots.sim_sensors import (
    ENCODER_COUNT_RAD,
    SensorModel,
    SensorParams,
    fsr_pass,
    quantize_encoder,
    sole_centres,
)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def test_the_compiled_hull_is_the_reference_hull_to_the_bit() -> None:
    rng = np.random.default_rng(7)
    for _ in range(2000):
        k = int(rng.integers(3, 12))
        x, y, yaw = rng.normal(size=3) * (0.1, 0.1, 1.0)
        dx = rng.choice([0.0, 0.05, float(rng.normal() * 0.1)])     # collinear edges, too
        yaw2 = yaw if rng.random() < 0.5 else yaw + float(rng.normal() * 0.01)
        feet = np.vstack([sole_corners(x, y, yaw, "left"),
                          sole_corners(x + dx, y - 0.1, yaw2, "right")])
        for pts in (rng.normal(size=(k, 2)), np.round(rng.normal(size=(k, 2)), 1),
                    rng.integers(-2, 3, size=(k, 2)).astype(float), feet, feet[:4]):
            assert _same(convex_hull(pts), reference_hull(pts))


def test_the_support_polygon_is_the_soles_hull() -> None:
    pair = PhysicsPair()
    for _ in range(5):
        pair.step(1.0 / 120.0)
    r = pair.snapshot().robots[0]
    corners = np.vstack([sole_corners(*r.sole_pose[s], side)
                         for s, side in enumerate(("left", "right"))])
    assert _same(r.support_polygon_m, reference_hull(corners))
    lifted = dataclasses.replace(r, foot_force_n=np.array([50.0, 0.0]))
    assert _same(lifted.support_polygon_m, reference_hull(corners[:4]))


def _reference_fsr(zmp, soles, noise):
    """The FSRs' CoPs and ZMP as the simulator's foot_pressure and fsr made them on floats."""
    zx, zy = float(zmp[0]), float(zmp[1])
    on = [i for i in (0, 1) if soles[i] is not None]
    centres = {i: soles[i].mean(axis=0).tolist() for i in on}
    w = [0.0, 0.0]
    if len(on) == 1:
        w[on[0]] = 1.0
    elif len(on) == 2:
        (ax, ay), (bx, by) = centres[0], centres[1]
        ex, ey = bx - ax, by - ay
        t = min(max(((zx - ax) * ex + (zy - ay) * ey) / max(ex * ex + ey * ey, 1e-12), 0.0), 1.0)
        w = [1.0 - t, t]
    if not on:
        return np.full((2, 2), np.nan) + noise, np.full(2, np.nan)
    mx = sum(w[i] * centres[i][0] for i in on)
    my = sum(w[i] * centres[i][1] for i in on)
    cop = [[math.nan, math.nan], [math.nan, math.nan]]
    for i in on:
        cop[i] = list(polygon_distance(soles[i], centres[i][0] + zx - mx,
                                       centres[i][1] + zy - my)[1:])
    c = (np.array(cop) + noise).tolist()
    rows = [(wi * c[i][0], wi * c[i][1]) for i, wi in enumerate(w) if wi > 0.0]
    zmp_meas = np.array([rows[0][0] + rows[1][0], rows[0][1] + rows[1][1]] if len(rows) == 2
                        else rows[0])
    return np.array(c), zmp_meas


def test_the_fsr_pass_is_the_lever_rule_on_floats_to_the_bit() -> None:
    rng = np.random.default_rng(23)
    for n in range(3000):
        x, y, yaw = rng.normal(size=3) * (0.1, 0.1, 1.0)
        feet = [sole_corners(x, y + 0.05, yaw, "left"),
                sole_corners(x + rng.normal() * 0.05, y - 0.05, yaw + rng.normal() * 0.2, "right")]
        soles = [None if rng.random() < 0.25 else f for f in feet]
        zmp = np.array([x, y]) + rng.normal(size=2) * rng.choice([0.01, 0.1])
        noise = rng.normal(0.0, 0.003, (2, 2)) if n % 2 else np.zeros((2, 2))
        arrays = np.array([np.zeros((4, 2)) if c is None else c for c in soles])
        for new, ref in zip(fsr_pass(zmp, arrays, sole_centres(soles), noise),
                            _reference_fsr(zmp, soles, noise)):
            assert _same(new, ref)


def _reference_measure(params, rng, zmp, soles, q, q_kept, yaw, force_true):
    """One robot's measurements as the simulator's four sensor methods drew them in turn."""
    noise = rng.normal(0.0, params.fsr_noise_m, (2, 2)) if params.fsr_noise_m > 0.0 \
        else np.zeros((2, 2))
    cop, zmp_meas = _reference_fsr(zmp, soles, noise)
    if q_kept is not None and params.encoder_noise_counts == 0.0:
        q_meas = q_kept
    else:
        if params.encoder_noise_counts > 0.0:
            q = q + rng.normal(0.0, params.encoder_noise_counts * ENCODER_COUNT_RAD, q.shape)
        q_meas = quantize_encoder(q)
    imu = np.array([0.0 + params.imu_bias_rad[0], 0.0 + params.imu_bias_rad[1], yaw])
    if params.imu_noise_rad > 0.0:
        imu += rng.normal(0.0, params.imu_noise_rad, 3)
    force = force_true + np.asarray(params.force_bias_n)
    if params.force_noise_n > 0.0:
        force = force + rng.normal(0.0, params.force_noise_n, 3)
    return cop, zmp_meas, q_meas, imu, force


def test_one_draw_measures_as_the_four_sensors_in_turn_to_the_bit() -> None:
    rng = np.random.default_rng(29)
    for n in range(1500):
        x, y, yaw = rng.normal(size=3) * (0.1, 0.1, 1.0)
        feet = [sole_corners(x, y + 0.05, yaw, "left"), sole_corners(x, y - 0.05, yaw, "right")]
        soles = [None if rng.random() < 0.2 else f for f in feet]
        zmp = np.array([x, y]) + rng.normal(size=2) * 0.05
        on = rng.random(4) < 0.6
        params = SensorParams(fsr_noise_m=0.003 * on[0], encoder_noise_counts=1.5 * on[1],
                              imu_noise_rad=0.005 * on[2], force_noise_n=0.3 * on[3],
                              imu_bias_rad=(0.01, -0.02), seed=n)
        q, force_true = rng.normal(size=25), rng.normal(size=3) * 5.0
        q_kept = quantize_encoder(q) if rng.random() < 0.5 else None
        model, twin = SensorModel(params, n % 2), SensorModel(params, n % 2)
        arrays = np.array([np.zeros((4, 2)) if c is None else c for c in soles])
        for _ in range(2):                         # the second with the generators moved on
            new = model.measure(zmp, arrays, sole_centres(soles), q, q_kept, float(yaw),
                                force_true)
            ref = _reference_measure(params, twin.rng, zmp, soles, q, q_kept, float(yaw),
                                     force_true)
            for a, b in zip(new, ref):
                assert _same(a, b)


def test_an_estimate_given_again_is_the_estimate_made_again() -> None:
    """The eq. 21–22 estimator's kept estimate (the same joints' bytes) is a new estimator's,
    to the bit; other joints, a signed zero among them, are estimated anew."""
    from robots.sim_estimation import RelativePoseEstimator

    rng = np.random.default_rng(3)
    est = RelativePoseEstimator(0.6, 0.4, 0.5)
    q1, q2 = rng.uniform(-0.3, 0.3, 25), rng.uniform(-0.3, 0.3, 25)
    q1[4] = 0.0
    signed = q1.copy()
    signed[4] = -0.0
    for a, b in ((q1, q2), (q1.tolist(), q2.tolist()), (signed, q2), (q2, q1), (q2, q1)):
        got, fresh = est.estimate(a, b), RelativePoseEstimator(0.6, 0.4, 0.5).estimate(a, b)
        assert _same(got.t_r1_r2, fresh.t_r1_r2) and _same(got.com_offset_m, fresh.com_offset_m)
    assert est.estimate(q2, q1) is est.estimate(q2.copy(), q1.copy())


def test_the_draws_taken_ahead_are_the_generators_stream_to_the_bit() -> None:
    """A sensor model's draws taken ahead are, call after call, its generator's
    ``standard_normal(n)``: across refills, with the count changing, and after a reseed."""
    model, twin = SensorModel(SensorParams(), 1), np.random.default_rng([0, 1])
    rng = np.random.default_rng(5)
    for k in range(600):
        if k == 400:
            model.reseed(7)
            twin = np.random.default_rng([7, 1])
        n = int(rng.choice([1, 4, 10, 35]))
        assert _same(model._normals(n), twin.standard_normal(n))
