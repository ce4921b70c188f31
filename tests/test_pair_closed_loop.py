"""The paper's loop closed on measurements (§7, §8.2): the frame observer, the FSR force
observer behind real backends, and the recovery scenarios through the server's own tick."""

from __future__ import annotations

import dataclasses
import math
import time

import msgspec
import numpy as np
import pytest

from controller import planner as lp
from controller.frame_observer import FrameObserverParams, FrameObserverState, observe
from robots.backends.lola import LolaBackend
from robots.bridge import Bridge, BridgeConfig, Safety
from robots.fakes.lola_server import FakeLola
from robots.force_observer import hand_force_z_n
from robots.nao_model import default_model
from robots.nao_pair import nao_pair
from server.pair.controller import PairController, make_command
from server.pair.setup import Setup
from server.runs import pair_run, plants

G = 9.81


# --- frame observer --------------------------------------------------------------------------
def test_observer_takes_a_jump_whole_and_filters_small_errors():
    p = FrameObserverParams(jump_threshold_m=0.005, time_constant_s=0.3)
    s, corr, slip = observe(FrameObserverState(), 0.02, 0.0, p, 1 / 60)
    assert slip and corr == pytest.approx(0.02) and s.offset_m == pytest.approx(0.02)
    assert s.slips == 1
    s2, corr2, slip2 = observe(s, 0.003, 0.0, p, 1 / 60)
    assert not slip2 and 0.0 < corr2 < 0.003 * (1 / 60) / 0.3 * 1.01
    assert s2.slips == 1 and s2.offset_m == pytest.approx(0.02 + corr2)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_observer_refuses_non_finite_input(bad):
    with pytest.raises(ValueError, match="finite"):
        observe(FrameObserverState(), bad, 0.0, FrameObserverParams(), 1 / 60)


# --- force observer --------------------------------------------------------------------------
def test_force_observer_reads_the_load_off_the_feet_and_refuses_a_lifted_robot():
    m = default_model().total_mass
    assert hand_force_z_n(np.full(8, (m + 0.5) * G / 8), m) == pytest.approx(0.5 * G)
    assert hand_force_z_n(np.full(8, 0.3 * m * G / 8), m) is None      # feet barely loaded
    assert hand_force_z_n(np.array([math.nan] + [1.0] * 7), m) is None


def test_force_observer_behind_the_lola_backend_gives_the_known_load():
    """A 0.6 kg share of the load on the hands: the fake robot end's feet carry the robot's
    weight plus 5.9 N; the bridge's RobotState says so within 15 %."""
    load_kg = 0.6
    with FakeLola() as fake:
        fake.fsr = [(default_model().total_mass + load_kg) * G / 8] * 8
        bridge = Bridge(LolaBackend(fake.socket_path), BridgeConfig(robot=1, read_timeout_s=0.1))
        bridge.start()
        try:
            deadline = time.monotonic() + 5.0
            while bridge.state is not Safety.IDLE and time.monotonic() < deadline:
                time.sleep(0.01)
            state = bridge.make_state(bridge.last_frame)
        finally:
            bridge.stop()
    assert state.hand_force_z_n == pytest.approx(load_kg * G, rel=0.15)


def test_simulated_pair_weighs_its_load_within_15_percent():
    setup = Setup(pair=nao_pair().replace(load_mass_kg=1.6, load_share_robot1=0.5))
    plant = plants.SimPlant(setup.pair)
    for _ in range(30):
        plant.step()
    forces = [st.hand_force_z_n for st in plant.states()]
    for f in forces:
        assert f == pytest.approx(0.8 * G, rel=0.15)


# --- recovery through the server's tick -------------------------------------------------------
def _metrics(name: str, plant: str = "sim", setup: Setup | None = None, **changes) -> dict:
    spec = dataclasses.replace(pair_run.pair_scenario(name), **changes)
    return pair_run.run_pair_scenario(spec, plant, setup=setup).metrics


@pytest.mark.parametrize("name", ["slip-recover", "slip-recover-r1"])
def test_a_2cm_slip_settles_within_4s_without_arm_limit_or_fall(name):
    m = _metrics(name)
    assert m["settle_s"] is not None and m["settle_s"] <= 4.0, m
    assert m["max_abs_rel_disp_true_m"] <= 0.035, m
    assert m["arm_limit_ticks"] == 0 and not m["would_have_fallen"], m
    assert m["fsm_transitions"] <= 6 and m["slips_detected"] >= 1, m
    assert m["min_zmp_margin_m"] > 0.0, m
    assert m["mass_est_kg"] == pytest.approx(1.0, rel=0.15)


def test_persistent_short_landings_stay_within_15mm():
    m = _metrics("step-error")
    assert m["max_abs_rel_disp_true_m"] <= 0.015, m
    assert m["arm_limit_ticks"] == 0 and not m["would_have_fallen"], m
    assert m["fsm_transitions"] <= 6 and m["min_zmp_margin_m"] > 0.0, m


def test_the_loop_needs_no_reported_com():
    """Δ comes from the arms: a plant whose robots report no CoM recovers the same way."""
    class NoCom(plants.SimPlant):
        def states(self):
            return tuple(msgspec.structs.replace(s, com_pos_m=None, com_vel_m_s=None)
                         for s in super().states())
    spec = pair_run.pair_scenario("slip-recover")
    setup = pair_run.scenario_setup("sim")
    with_com = pair_run.run_pair_scenario(spec, "sim", setup=setup)
    without = pair_run.run_pair_scenario(spec, NoCom(setup.pair), setup=setup)
    np.testing.assert_allclose(without.rel_disp_true_m, with_com.rel_disp_true_m, atol=1e-9)
    assert without.metrics["settle_s"] is not None and without.metrics["settle_s"] <= 4.0


def test_without_state_feedback_the_slip_does_not_settle():
    """The detector can fail: with the observer made blind (threshold 0.5 m, τ 100 s) the MPC
    runs open loop and the 2 cm slip stays (the old server's behaviour)."""
    blind = Setup(pair=nao_pair(), observer=FrameObserverParams(0.5, 100.0))
    m = _metrics("slip-recover", setup=blind)
    assert m["settle_s"] is None or m["settle_s"] > 4.0, m


def test_model_plant_recovers_like_the_paper_model():
    m = _metrics("slip-recover", plant="model")
    assert m["settle_s"] is not None and m["settle_s"] <= 4.0, m
    assert m["mass_est_kg"] == pytest.approx(1.0, abs=1e-6)


def test_force_observer_reads_the_spring_off_the_centre_of_pressure():
    """Standing pair, robot 2 slipped 2 cm away: the arm springs pull each robot towards the
    other with K_eq Δ = 1 N (+x in each robot's own frame). The bridges' horizontal force
    observer (CoP against eq. 2, FK of the encoders) reads the change within 0.35 N over a bias
    under 0.5 N (the simulator's eq. 2 uses the model's 5.1 kg robot, the FSRs the URDF's
    5.3 kg); walking it reports nothing."""
    plant = plants.SimPlant(nao_pair())

    def mean_force(ticks: int = 60) -> list[float]:
        """Each robot's observed F_x averaged over ``ticks`` (the readings are noisy)."""
        seen = [[], []]
        for _ in range(ticks):
            plant.step()
            for i, st in enumerate(plant.states()):
                assert st.hand_force_n is not None
                seen[i].append(st.hand_force_n[0])
        return [float(np.mean(v[ticks // 2:])) for v in seen]
    before = mean_force()
    plant.slip(2, 0.02)
    after = mean_force()
    spring = float(plant.clock.snapshot.spring_force_n[0])
    assert spring == pytest.approx(1.0, abs=0.05)
    for b, a in zip(before, after):
        assert abs(b) < 0.5
        assert a - b == pytest.approx(spring, abs=0.35)
    ctrl = PairController(Setup(pair=nao_pair()))
    ctrl.set_command(lp.VelocityCommand(0.03))
    walking = []
    for k in range(120):
        out = ctrl.tick(k / 60, 1 / 60, plant.states())
        for r in (1, 2):
            plant.command(r, make_command(r, 10_000 + 2 * k + r, "com", out.robots[r - 1],
                                          validity_s=30.0))
        plant.step()
        walking += [st.hand_force_n for st in plant.states() if st.walking]
    assert len(walking) > 50 and all(f is None for f in walking)


def test_fig14_offset_fires_in_the_live_tick_on_a_detected_slip():
    """With zmp_ref_offset_on_error the re-anchored state is a measured-vs-predicted jump for
    the MPC too: robot 2's ZMP reference moves by the slip (Fig. 14), as in §8.1."""
    from controller.params import MpcParams
    setup = Setup(pair=nao_pair(), rel_source="com",
                  mpc=MpcParams(q_d=1e-4, zmp_ref_offset_on_error=True))
    plant = plants.ModelPlant(setup)
    ctrl = PairController(setup)
    ctrl.set_command(lp.VelocityCommand(0.03))
    offsets = []
    for k in range(180):
        if k == 90:
            plant.slip(2, 0.02)
        out = ctrl.tick(k / 60, 1 / 60, plant.states())
        offsets.append(out.result.zmp_ref_offset_m["x"].copy())
        for r in (1, 2):
            plant.command(r, make_command(r, k * 2 + r, "com", out.robots[r - 1]))
        plant.step()
    assert np.allclose(offsets[89], 0.0)
    assert offsets[-1][1] == pytest.approx(0.02, abs=1e-6) and offsets[-1][0] == 0.0
    assert out.slips_detected == 1


def test_the_same_loop_drives_the_physics_through_a_slip():
    """`tandem scenario slip-recover --plant mujoco`: the server's tick over the MuJoCo pair
    (issue 13's plant) recovers from the 2 cm slip without falling."""
    pytest.importorskip("mujoco")
    m = _metrics("slip-recover", plant="mujoco")
    assert m["fell"] is False and not m["would_have_fallen"], m
    assert m["zmp_inside_support_ratio"] >= 0.99, m
    assert m["settle_s"] is not None and m["settle_s"] <= 4.0, m
    assert m["max_abs_rel_disp_true_m"] <= 0.035 and m["slips_detected"] >= 1, m


def test_the_pair_turns_a_quarter_together() -> None:
    """The `turn` scenario on the kinematic simulator: walking and turning at the planner's
    cap, the pair turns as far as its 28 steps allow (each robot's sideways motion, L/2 per
    radian, bounds the turn per step: lp.max_pair_turn_rad) and stays within a centimetre of
    its rest distance (a tick that held the model in the world's axes pulled the robots apart
    by metres)."""
    spec = pair_run.pair_scenario("turn")
    m = pair_run.run_pair_scenario(spec, "sim").metrics
    cap = lp.max_pair_turn_rad(pair_run.scenario_setup("sim").planner_params())
    assert m["heading_rad"] > 0.95 * spec.n_steps * cap
    assert m["max_abs_rel_disp_true_m"] < 0.01
    assert m["arm_limit_ticks"] == 0
    assert not m["would_have_fallen"]
