"""The physics plant's compiled passes and float shortcuts give the very floats of the numpy code
they replace (robots/physics/pair.py, robots/backends/mujoco.py, robots/physics/plant.py)."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from robots.backends.base import FSR_POS_LEFT_M, FSR_POS_RIGHT_M
from robots.backends.mujoco import _SPLITS, _frame_pass
from robots.backends.sim import fsr_from_cop
from robots.physics import pair as P
from robots.physics import pair_kernels as K
from robots.physics.model import PhysicsParams
from robots.physics.truth import rel_pose_err_m
from robots.sim_physics import convex_hull, signed_distance
from robots.sim_sensors import quantize_encoder


def _same(a, b) -> bool:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def test_the_frame_pass_is_fsr_from_cop_and_the_hand_product_to_the_bit() -> None:
    rng = np.random.default_rng(5)
    for _ in range(3000):
        cops = rng.normal(size=(2, 2)) * 0.1
        cops[rng.random(2) < 0.2] = np.nan
        soles = rng.normal(size=(2, 3)) * (0.1, 0.1, 1.0)
        forces = rng.uniform(-5.0, 60.0, 2)
        torso = np.eye(4)
        torso[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        hand = rng.normal(size=3) * 10.0
        enc, stiff, rpy, gyro, com, vel = (rng.normal(size=n) for n in (25, 25, 3, 3, 3, 3))
        fsr, hand_torso, values = _frame_pass(cops, soles, forces, torso, hand, _SPLITS, enc,
                                              stiff, rpy, gyro, com, vel)
        assert _same(values, np.concatenate((enc, stiff, rpy[:2], gyro, com[:2], vel[:2],
                                             torso[:3, 3], rpy)))
        ref = np.zeros(8)
        for s, pos in enumerate((FSR_POS_LEFT_M, FSR_POS_RIGHT_M)):
            cx, cy = cops[s]
            if math.isfinite(cx) and math.isfinite(cy):
                x, y, yaw = soles[s]
                c, sn = math.cos(yaw), math.sin(yaw)
                dx, dy = cx - x, cy - y
                ref[4 * s:4 * s + 4] = fsr_from_cop((c * dx + sn * dy, -sn * dx + c * dy),
                                                    float(forces[s]), pos)
        assert _same(fsr, ref)
        assert _same(hand_torso, torso[:3, :3].T @ hand)


def test_the_support_pass_is_the_numpy_hull_and_margin_to_the_bit() -> None:
    rng = np.random.default_rng(11)
    for _ in range(3000):
        force = rng.choice([0.0, 0.5, 30.0], 2)
        pose = rng.normal(size=(2, 3)) * (0.1, 0.1, 1.0)
        zmp = rng.normal(size=2) * 0.08
        poly, margin = K.support_pass(force, pose, zmp)
        on = [s for s in (0, 1) if force[s] >= K.MIN_FOOT_FORCE_N]
        if not on:
            assert poly.shape == (0, 2) and margin == -math.inf
            continue
        rot = np.array([[[math.cos(pose[s, 2]), math.sin(pose[s, 2])],
                         [-math.sin(pose[s, 2]), math.cos(pose[s, 2])]] for s in on])
        ref = convex_hull((K.SOLE_LOCAL[on] @ rot + pose[on, None, :2]).reshape(-1, 2))
        assert _same(poly, ref)
        assert margin == signed_distance(ref, zmp)


def test_the_targets_pass_is_the_numpy_formulas_to_the_bit() -> None:
    rng = np.random.default_rng(2)
    lo, hi = -rng.uniform(0.5, 2.0, 25), rng.uniform(0.5, 2.0, 25)
    v_max, kv = rng.uniform(4.0, 7.0, 25), rng.uniform(0.1, 2.0, 25)
    rows = np.stack([lo, hi, -v_max, v_max, kv])
    a = np.eye(25)
    a[:5, :5] = np.linalg.qr(rng.normal(size=(5, 5)))[0]
    act_at = rng.permutation(50)[:25]
    idx = np.concatenate((np.arange(25), 25 + np.arange(25), np.arange(10), 3 + np.arange(10),
                          act_at))
    for slope_from, timed in ((0, True), (1, True), (2, True), (2, False)):
        q, prev_q, prev_v = rng.normal(size=(3, 25)) * np.array([[1.5], [1.5], [3.0]])
        dt, prev_dt = 0.008, 0.009
        bias, ctrl, act = rng.normal(size=70), np.zeros(100), np.zeros(50)
        k, k_set = np.full(25, 0.9), np.full(25, 0.9)
        k_set[slope_from] = 0.8 if slope_from else 0.9
        qc, slope, status = K.targets_pass(q, k, k_set, prev_q, prev_v, dt, prev_dt, slope_from,
                                            timed, rows, a, bias, ctrl, idx, act)
        assert status == (1 if slope_from else 0)
        ref_q = np.minimum(np.maximum(q, lo), hi)
        ref_slope = ref_ahead = np.zeros(25)
        if slope_from:
            ref_slope = ref_ahead = (ref_q - prev_q) / dt
            if slope_from == 2:
                ref_ahead = ref_slope + (ref_slope - prev_v) * (dt / (dt + prev_dt))
        hold = np.zeros(25)
        hold[np.arange(10)] = bias[3 + np.arange(10)]
        velocity = np.minimum(np.maximum(ref_slope, -v_max), v_max)
        rate = np.zeros(25)
        if timed and slope_from:
            rate = np.minimum(np.maximum(ref_ahead, -v_max), v_max)
            rate = np.minimum(np.maximum(rate, (lo - ref_q) / dt), (hi - ref_q) / dt)
        assert _same(qc, ref_q) and _same(slope, ref_slope)
        assert _same(act[act_at], a @ ref_q)                  # the servos' position targets
        assert _same(ctrl[:25], a @ rate)                     # … and their rates
        assert _same(ctrl[25:50], kv * (a @ velocity) + a @ hold)
    bad = np.full(25, 0.9)
    bad[3] = math.nan
    before = ctrl.copy(), act.copy()
    assert K.targets_pass(q, bad, k_set, prev_q, prev_v, dt, prev_dt, 2, True, rows, a, bias,
                           ctrl, idx, act)[2] == -1
    assert _same(ctrl, before[0]) and _same(act, before[1])


def _numpy_measure(pair: P.PhysicsPair) -> dict[str, np.ndarray]:
    """The snapshot's figures by numpy, as ``PhysicsPair._measure`` made them before its pass."""
    d, pm = pair.data, pair.pm
    b = pm.root_body
    rot = d.xmat[b].reshape(2, 3, 3)
    out = {"q": d.qpos[pm.qpos_adr], "enc": quantize_encoder(d.qpos[pm.qpos_adr]),
           "gyro": (rot.transpose(0, 2, 1) @ d.cvel[b][:, :3, None])[..., 0],
           "com": d.subtree_com[b], "com_vel": d.subtree_linvel[b]}
    sole = d.site_xmat[pm.sole_site.ravel()].reshape(2, 2, 9)
    out["rpy"] = np.stack([np.arctan2(rot[:, 2, 1], rot[:, 2, 2]),
                           np.arcsin(np.clip(-rot[:, 2, 0], -1.0, 1.0)),
                           np.arctan2(rot[:, 1, 0], rot[:, 0, 0])], axis=1)
    out["sole_yaw"] = np.arctan2(sole[..., 3], sole[..., 0])
    f = d.cfrc_ext[pair._ankles]
    p = d.subtree_com[pair._ankle_roots]
    fz = np.maximum(f[:, 5], 0.0)
    mom = np.stack([p[:, 0] * f[:, 5] - f[:, 1] - p[:, 2] * f[:, 3],
                    p[:, 1] * f[:, 5] + f[:, 0] - p[:, 2] * f[:, 4]], axis=1)
    mom[fz <= 0.0] = 0.0
    out["force"] = fz.reshape(2, 2)
    total = (fz[0::2] + fz[1::2])[:, None]
    out["zmp"] = np.full((2, 2), math.nan)
    loaded = total[:, 0] > 0.0
    out["zmp"][loaded] = (mom[0::2] + mom[1::2])[loaded] / total[loaded]
    return out


def test_the_measure_pass_gives_numpy_s_snapshot() -> None:
    pair = P.PhysicsPair(PhysicsParams(), timed_targets=True)
    rng = np.random.default_rng(1)
    q0 = pair.pm.pose.joints_rad
    for k in range(40):
        for i in (0, 1):
            pair.set_targets(i, q0[i] + rng.normal(size=25) * 0.01, np.full(25, 0.9),
                             t_s=k / 120)
        pair.step(1 / 120)
        snap = pair.snapshot()
        ref = _numpy_measure(pair)
        for i, r in enumerate(snap.robots):
            assert _same(r.joint_pos_rad, ref["q"][i]) and _same(r.encoders_rad, ref["enc"][i])
            assert _same(r.gyro_rad_s, ref["gyro"][i]) and _same(r.rpy_rad, ref["rpy"][i])
            assert _same(r.com_m, ref["com"][i]) and _same(r.com_vel_m_s, ref["com_vel"][i])
            assert _same(r.sole_pose[:, 2], ref["sole_yaw"][i])
            assert _same(r.foot_force_n, ref["force"][i]) and _same(r.zmp_m, ref["zmp"][i])
            assert _same(r.torso_in_world[:3, :3], pair.data.xmat[pair.pm.root_body[i]]
                         .reshape(3, 3))
        c = snap.robots[1].com_m - snap.robots[0].com_m
        assert snap.rel_disp_m == float(np.hypot(c[0], c[1])) - pair.distance_m
    fields = {cls: {f.name for f in dataclasses.fields(cls)}
              for cls in (P.PhysicsSnapshot, P.RobotPhysics)}
    assert set(vars(snap)) == fields[P.PhysicsSnapshot]          # made in one step, every field
    assert all(set(vars(r)) == fields[P.RobotPhysics] for r in snap.robots)


def test_the_measure_does_not_move_the_physics() -> None:
    """_measure only reads MuJoCo's state (its two MuJoCo calls fill derived quantities)."""
    pair = P.PhysicsPair(PhysicsParams())
    before = pair.data.qpos.copy(), pair.data.qvel.copy()
    mujoco.mj_step(pair.model, pair.data)
    before = pair.data.qpos.copy(), pair.data.qvel.copy()
    pair._measure()
    assert _same(pair.data.qpos, before[0]) and _same(pair.data.qvel, before[1])


def test_the_relative_pose_error_on_floats_is_numpy_s_norm_to_the_bit() -> None:
    """The truth's relative pose error is numpy's product and norm of the torsos, to the bit."""
    rng = np.random.default_rng(8)
    for _ in range(5000):
        t1, t2 = np.eye(4), np.eye(4)
        t1[:3, :3], t2[:3, :3] = (np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(2))
        t1[:3, 3], t2[:3, 3] = rng.normal(size=3) * 0.3, rng.normal(size=3) * 0.3 + (0.6, 0, 0)
        est = t1[:3, :3].T @ (t2[:3, 3] - t1[:3, 3]) + rng.normal(size=3) * 10.0 ** rng.uniform(-6, 0)
        v = est - t1[:3, :3].T @ (t2[:3, 3] - t1[:3, 3])
        assert rel_pose_err_m(est.tolist(), t1, t2) == math.sqrt(v @ v)
