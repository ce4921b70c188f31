"""Slips across the pair's axis are corrected (issue 24 item 6), through the server's own pair
loop over the kinematic simulator and the MuJoCo physics: ``slip-lateral`` (robot 2 slips 2 cm
to the axis's left while walking), ``slip-while-turning`` (robot 1 slips 2 cm across mid-turn)
and a slip of a standing pair, which only a realignment step can take up. Targets: settled
(|Δ| and the slip's lateral offset within 5 mm for good) within 4 s, both within 5 mm at the
end, the ZMP inside the feet throughout."""

from __future__ import annotations

import dataclasses

import pytest

from server.runs import pair_run

SETTLE_S = 4.0
BAND_M = 0.005


def _check(m: dict) -> None:
    assert m["slips_detected"] >= 1, m
    assert m["settle_s"] is not None and m["settle_s"] <= SETTLE_S, m
    assert m["final_abs_rel_disp_true_m"] <= BAND_M, m
    assert m["max_abs_lateral_offset_m"] >= 0.015, m          # the slip was there
    assert m["final_abs_lateral_offset_m"] <= BAND_M, m
    assert m["min_zmp_margin_m"] is not None and m["min_zmp_margin_m"] > 0.0, m
    if "fell" in m:
        assert not m["fell"] and m["zmp_inside_support_ratio"] == 1.0, m


@pytest.mark.parametrize("name,plant", [("slip-lateral", "sim"), ("slip-while-turning", "sim"),
                                        ("slip-lateral", "mujoco")])
def test_a_slip_across_the_axis_is_corrected(name, plant):
    _check(pair_run.run_pair_scenario(pair_run.pair_scenario(name), plant).metrics)


STANDING = pair_run.PairScenario("stand-slip", n_steps=0, walk_s=0.0, stand_s=0.5, speed_m_s=0.0,
                                 slip_robot=2, slip_m=0.03, slip_direction="across",
                                 slip_time_s=1.0, tail_s=5.0)


@pytest.mark.parametrize("plant,slip_m", [("sim", 0.03), ("mujoco", -0.03)])
def test_a_standing_pair_steps_back_in_line(plant, slip_m):
    """No command after the slip: the CoM alone cannot take 3 cm up; the FSM's realignment step
    does (the pair steps in place, robot 2 sideways in its own frame)."""
    last: list = []
    res = pair_run.run_pair_scenario(dataclasses.replace(STANDING, slip_m=slip_m), plant,
                                     observe=lambda p, truth: bool(last.append(truth)))
    _check(res.metrics)
    feet = last[-1].feet_m_rad
    if plant == "sim":                   # the simulator: robot 2's feet back in line too
        (l1, r1), (l2, r2) = feet
        assert abs(0.5 * (l2[1] + r2[1]) - 0.5 * (l1[1] + r1[1])) <= BAND_M, feet
