"""The rigid-body physics plant (robots/physics, robots/backends/mujoco.py): it can fall and says
so, its statics agree with the coupled ZMP model (eq. 8–9), the table's weight is shared by the
lever rule, and it runs behind the ordinary bridges, in lockstep and live on Zenoh."""

from __future__ import annotations

import time

import numpy as np
import pytest
from procs import running_pair, wait_for
from test_server_e2e import goal, start

from controller.model import coupled_zmp_model
from controller.params import RobotParams
from robots.backends.base import BackendError
from robots.backends.mujoco import MujocoBackend
from robots.backends.sim import SimClock
from robots.nao_pair import nao_pair
from robots.physics.model import PhysicsParams
from robots.physics.pair import PhysicsPair
from robots.physics.plant import MujocoPlant
from robots.sim_estimation import RelativePoseEstimator
from robots.sim_physics import load_share_robot1
from server.runs.physics_run import run_physics


def stand(plant: MujocoPlant, seconds: float) -> None:
    """No commands: each bridge holds the posture it first measured."""
    for _ in range(int(round(seconds / plant.period_s))):
        plant.step()


@pytest.mark.parametrize("wrong", [{"leg_kp_scale": 0.02}, {"torque_scale": 0.05}])
def test_wrong_gain_or_motor_falls_and_is_reported(wrong):
    good = MujocoPlant(PhysicsParams(), robot_cycles=1)
    bad = MujocoPlant(PhysicsParams(**wrong), robot_cycles=1)
    stand(good, 2.0)
    stand(bad, 2.0)
    assert not good.metrics()["fell"]
    assert not good.truth().fell
    m = bad.metrics()
    assert m["fell"] and bad.truth().fell, m
    assert bad.fell_at_s is not None and 0.0 < bad.fell_at_s <= 2.0
    z = [s.torso_xyz_m[2] for s in bad.states()]
    assert min(z) < 0.25, z                    # the wire state shows the collapse too


def test_static_contact_zmp_matches_the_coupled_model():
    """Robot 2 displaced 1 cm (its arms yield, the hands stay on the table), held still: each
    robot's ZMP from its foot contact forces equals eq. 8–9 with the physics' masses, CoMs and
    hand positions, ±5 mm."""
    pair = PhysicsPair(PhysicsParams())
    snap = pair.state()
    q0 = pair.pm.pose.joints_rad
    grip_x = lambda s: [np.mean([pair.data.xpos[h][0] for h in pair._hand_body[i]])  # noqa: E731
                        for i in (0, 1)]
    c0 = [r.com_m[0] for r in snap.robots]
    h0 = [h - c for h, c in zip(grip_x(snap), c0)]        # x^{h,ref}: the hands w.r.t. the CoM
    dist = c0[1] - c0[0]                                  # L: the springs' rest spacing
    pair.slip(1, 0.01)
    for _ in range(90):                                   # 1.5 s at 60 Hz, joints held
        for i in (0, 1):
            pair.set_targets(i, q0[i], np.full(25, 0.9))
        pair.step(1.0 / 60.0)
    snap = pair.state()
    assert not snap.fell
    r = snap.robots
    base = nao_pair()
    robots = [RobotParams(mass_kg=float(pair.model.body_subtreemass[pair.pm.root_body[i]]),
                          com_height_m=float(r[i].com_m[2]), hand_ref_x_m=float(h0[i]),
                          stiffness_x_n_per_m=base.robots[i].stiffness_x_n_per_m,
                          stiffness_y_n_per_m=base.robots[i].stiffness_y_n_per_m)
              for i in (0, 1)]
    model = coupled_zmp_model(base.replace(robot1=robots[0], robot2=robots[1],
                                           distance_m=float(dist)), "x")
    zmp = model.zmp(np.array([r[0].com_m[0], 0.0, 0.0, r[1].com_m[0], 0.0, 0.0]))
    # stretched: the arms pull the robots together, as eq. 1's K_i/2 per hand says
    pull = [float(rr.hand_force_n[0]) for rr in r]
    assert snap.rel_disp_m - (dist - base.distance_m) > 0.003 and min(pull[0], -pull[1]) > 0.2, pull
    for i in (0, 1):
        assert abs(r[i].zmp_m[0] - zmp[i]) < 0.005, (i, r[i].zmp_m, zmp)
    # the spring pulls: each ZMP moved towards the partner from where the load alone puts it
    no_spring = coupled_zmp_model(base.replace(robot1=robots[0], robot2=robots[1],
                                               distance_m=float(r[1].com_m[0] - r[0].com_m[0])),
                                  "x").zmp(np.array([r[0].com_m[0], 0, 0, r[1].com_m[0], 0, 0]))
    assert zmp[0] > no_spring[0] and zmp[1] < no_spring[1]


@pytest.mark.parametrize("load_x", [0.1, -0.15])
def test_table_weight_shared_as_load_share_robot1_says(load_x):
    """The table's CoM ``load_x`` towards robot 2: the hands' measured vertical forces, on the
    wire (RobotState.hand_force_z_n), split m0 g by the lever rule."""
    params = PhysicsParams(load_x_on_table_m=load_x)
    plant = MujocoPlant(params, robot_cycles=1)
    stand(plant, 1.0)
    f = [s.hand_force_z_n for s in plant.states()]
    m0g = params.pair.load_mass_kg * params.pair.gravity_m_s2
    assert abs(sum(f) - m0g) < 0.02 * m0g, f
    share = load_share_robot1(load_x, params.pair.object_length_m)
    assert abs(f[0] / sum(f) - share) < 0.02, (f, share)
    assert not plant.metrics()["fell"]


def test_pair_walks_behind_the_bridges_without_falling():
    """The server's controller, the bridges' ComWalker and the physics, lockstep: 4 s of the
    symmetric walk (five steps)."""
    run = run_physics("symmetric", duration_s=4.0)
    m = run.metrics
    assert not m["fell"], m
    assert m["zmp_inside_support_ratio"] >= 0.95, m
    assert m["max_abs_rel_disp_true_m"] <= 0.01, m
    assert m["ik_failures"] == 0 and m["safety"] == ["WALKING", "WALKING"], m
    assert run.torso_z_m.min() > 0.28


def test_arm_encoders_measure_delta_in_physics():
    """The compliance is in the arms' joints (Fig. 15), so Δ from the arm encoders on the wire
    (eq. 21–24, the server's ``rel_source="arms"``) agrees with the true Δ within 2 mm while
    the pair walks, through robot 2's 2 cm slip and back (max error measured: 1.1 mm)."""
    from server.runs.pair_loop import scenario_setup
    from server.runs.pair_run import pair_scenario, run_pair_scenario
    setup = scenario_setup("mujoco")
    assert setup.rel_source == "arms"
    pair = setup.pair
    est = RelativePoseEstimator(pair.object_length_m, pair.object_width_m, pair.object_length_m)
    err, true = [], []

    def observe(plant, truth):
        states = plant.states()
        e = est.estimate(np.asarray(states[0].joint_pos_rad), np.asarray(states[1].joint_pos_rad))
        err.append(float(e.com_offset_m[0]) - pair.distance_m - truth.rel_disp_m)
        true.append(truth.rel_disp_m)
        return False
    res = run_pair_scenario(pair_scenario("slip-recover"), "mujoco", setup, observe=observe,
                            duration_s=4.0)
    assert not res.metrics["fell"] and max(true) > 0.015, max(true)   # walked, slipped
    assert max(abs(e) for e in err) < 0.002, max(abs(e) for e in err)
    # the server measured the same: its Δ_meas (one tick earlier) follows the true Δ
    meas = res.rel_disp_measured_m[1:]
    assert np.nanmax(np.abs(meas - res.rel_disp_true_m[:-1])) < 0.003


def test_kinematic_plant_runs_the_same_loop():
    """The kinematic simulator behind the same bridges and loop: its CoMs follow their
    references, so Δ stays within a millimetre; it cannot fall, its monitors would say so."""
    run = run_physics("symmetric", duration_s=3.0, plant="sim")
    m = run.metrics
    assert m["plant"] == "sim" and not m["fell"], m
    assert m["max_abs_rel_disp_true_m"] < 1e-3 and m["zmp_inside_support_ratio"] == 1.0, m
    assert run.torso_z_m.min() > 0.28


@pytest.mark.parametrize("j", [3, 10])           # LShoulderRoll (an arm tendon), LKneePitch
def test_timed_targets_move_on_along_their_velocity_within_the_limits(j: int):
    """A lockstep robot side's targets (``timed_targets``): between two targets each servo's
    position target (its activation) moves on along the targets' velocity, second order
    (three targets on a parabola give its slope at the last), and never past the joint limit:
    one moving out at the limit holds there, one that would pass it by the next target's time
    reaches it then; a wall-clock robot side's target holds."""
    h = PhysicsParams().timestep_s
    n, acc = 9, 2.0                        # 9 MuJoCo steps per target; rad/s²
    dt = n * h

    def last_target(timed: bool, q_at) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pair = PhysicsPair(PhysicsParams(), timed_targets=timed)
        q0 = pair.pm.pose.joints_rad
        for k in range(3):
            q = q0[0].copy()
            q[j] = q_at(q0[0, j], k)
            pair.set_targets(0, q, np.full(25, 0.9), t_s=k * dt)
            pair.set_targets(1, q0[1], np.full(25, 0.9), t_s=k * dt)
            pair.step(dt)
        return pair.data.act[pair.pm.act_adr[0]], q, pair.pm.servo_map[0]

    parabola = lambda q0, k: q0 + 0.5 * acc * (k * dt) ** 2          # noqa: E731
    target, q, a = last_target(True, parabola)
    moved = q.copy()
    moved[j] += acc * 2 * dt * n * h                  # its slope at the last target, n steps on
    assert np.allclose(target, a @ moved, atol=1e-9)
    target, q, a = last_target(False, parabola)
    assert np.allclose(target, a @ q, atol=1e-12)     # held
    hi = PhysicsPair(PhysicsParams()).pm.jnt_range[0, j, 1]
    target, q, a = last_target(True, lambda q0, k: hi - 0.02 + 0.01 * k)   # at the limit
    assert np.allclose(target, a @ q, atol=1e-12)     # held there, not beyond
    target, q, a = last_target(True, lambda q0, k: hi - 0.04 + 0.015 * k)  # 0.01 rad short
    q[j] = hi
    assert np.allclose(target, a @ q, atol=1e-12)     # at the limit by the next target


def test_steps_that_are_not_whole_mujoco_steps_keep_the_physics_on_the_callers_time():
    """1/120 s cycles at a 1/540 s step: 4 and 5 steps in turn, the physics' time within half
    a step of the time asked for after every cycle (rounding each alone would lose 1/1080 s
    a cycle)."""
    pair = PhysicsPair(PhysicsParams())
    h = pair.model.opt.timestep
    for k in range(1, 25):
        pair.step(1.0 / 120.0)
        assert abs(pair.t_s - k / 120.0) <= 0.5 * h + 1e-12, k
    assert pair.tick == 24


def test_bad_targets_are_refused_and_change_nothing():
    pair = PhysicsPair(PhysicsParams())
    clock = SimClock(pair, 240.0)
    backend = MujocoBackend(clock, 1)
    ctrl, act = pair.data.ctrl.copy(), pair.data.act.copy()
    q = pair.pm.pose.joints_rad[0].copy()
    q[3] = np.nan
    with pytest.raises(BackendError):
        backend.send(q, np.full(25, 0.9))
    with pytest.raises(ValueError):
        pair.set_targets(0, np.full(25, np.inf), np.full(25, 0.9))
    with pytest.raises(ValueError):
        pair.slip(1, float("nan"))
    assert np.array_equal(pair.data.ctrl, ctrl) and np.array_equal(pair.data.act, act)
    with pytest.raises(ValueError):
        PhysicsParams(timestep_s=0.0)
    with pytest.raises(ValueError):
        MujocoPlant(PhysicsParams(), period_s=float("nan"))


def test_live_physics_pair_walks_to_a_goal(tmp_path):
    """`tandem sim --physics mujoco` with `tandem serve` on loopback (Δ from the arm encoders,
    the default): a goal 9 cm ahead. The robot side runs on the physics' time, so on a loaded
    machine the walk takes longer in wall time; the test waits on the robots' states — walked
    more than halfway, then standing — with a deadline only against a hang, and then checks
    where they stopped."""
    with running_pair(tmp_path, server_args=("--headless",),
                      sim_args=("--physics", "mujoco")) as pair:
        w = start(pair)
        assert [w.last_state(r).backend for r in (1, 2)] == ["mujoco", "mujoco"]
        x0 = [w.last_state(r).com_pos_m[0] for r in (1, 2)]
        t0 = time.monotonic()
        goal(pair, 1, pose=(0.4 + 0.09, 0.0, 0.0))

        def moved(frac: float) -> bool:
            s = [w.last_state(r) for r in (1, 2)]
            return all(s[i].com_pos_m[0] - x0[i] > frac * 0.09 for i in (0, 1))

        def stopped() -> bool:
            s = [w.last_state(r) for r in (1, 2)]
            halted = any(st.safety not in ("IDLE", "STANDING", "WALKING") for st in s)
            return halted or (moved(0.5) and not any(st.walking for st in s))
        assert wait_for(stopped, 300.0, 0.1), \
            f"{[w.last_state(r).com_pos_m for r in (1, 2)]}\n{pair.log('sim')}"
        s = [w.last_state(r) for r in (1, 2)]
        assert all(st.safety in ("IDLE", "STANDING", "WALKING") for st in s), \
            f"{[st.safety for st in s]}\n{pair.log('server')}\n{pair.log('sim')}"
        assert all(abs(s[i].com_pos_m[0] - x0[i] - 0.09) < 0.02 for i in (0, 1)), \
            [st.com_pos_m for st in s]
        with w.lock:
            z = [m.torso_xyz_m[2] for r in (1, 2) for t, m in w.states[r] if t >= t0]
        assert min(z) > 0.28, min(z)               # upright all along (physics' torso pose)
        assert w.last_status().state == "RUNNING", f"{pair.log('server')}\n{pair.log('sim')}"
