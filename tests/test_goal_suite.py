"""The goal suite and the velocity walks (``tandem scenario goals|walk``): real plants through
the server's own pair loop, short runs; the metrics come from the run."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controller import planner as lp
from robots.physics.plant import ZMP_EDGE_M
from server.app.cli import main
from server.runs import goal_suite as gs
from server.runs.pair_loop import scenario_setup


def _goal(name: str) -> gs.Goal:
    return gs.select_goals(name)[0]


def test_the_suite_covers_the_issue_and_names_are_checked():
    assert len(gs.GOALS) >= 12 and len(set(gs.GOAL_NAMES)) == len(gs.GOALS)
    deltas = [g.legs[-1][1] for g in gs.GOALS]
    assert {(0.0, 0.0, math.pi / 2), (0.0, 0.0, -math.pi / 2), (0.0, 0.0, math.pi)} <= set(deltas)
    assert {(0.0, 0.3, 0.0), (0.0, -0.3, 0.0)} <= set(deltas)
    assert any(len(g.legs) >= 3 for g in gs.GOALS)
    with pytest.raises(ValueError, match="unknown goal"):
        gs.select_goals("turn-left-90,nowhere")


def test_a_quarter_turn_in_place_on_the_model_is_reached_no_faster_than_the_planner_allows():
    r = gs.run_goal(_goal("turn-left-90"), "model")
    assert r["reached"] and r["ended_by"] == "reached" and not r["fell"], r
    assert r["centre_err_m"] < 0.005 and r["yaw_err_rad"] < 0.02, r
    params = scenario_setup("model").planner_params()
    fastest_s = (math.pi / 2) / lp.max_pair_turn_rad(params) * params.gait.step_period_s
    assert fastest_s * 0.95 <= r["time_s"] <= r["budget_s"], r
    assert r["arm_limit_ticks"] == 0 and r["ik_failures"] == 0, r
    assert len(r["trace"]["footsteps"]) >= fastest_s / params.gait.step_period_s
    path = np.asarray(r["trace"]["path"])
    assert path[-1, 3] == pytest.approx(math.pi / 2, abs=0.02)   # the object turned with it


def test_a_goal_out_of_time_is_not_reached_and_stops_at_its_budget():
    g = gs.Goal("short", ((0.0, (0.0, 0.3, 0.0)),), budget_s=2.0)
    r = gs.run_goal(g, "model")
    assert not r["reached"] and r["ended_by"] == "timeout" and r["time_s"] is None, r
    assert r["duration_s"] == pytest.approx(gs.STAND_S + 2.0, abs=0.05), r
    assert r["centre_err_m"] > 0.2, r                   # most of the 0.3 m still to go
    summary = gs.check([r], "model")
    assert not summary["all_met"]
    assert summary["targets"]["reached true"]["fail"] == ["short"]
    assert summary["targets"]["centre_err_m <= 0.02"]["fail"] == ["short"]


def test_the_budget_is_the_planners_own_time_and_a_later_leg_counts_from_its_send_time():
    params = scenario_setup("model").planner_params()
    start, dt = (0.4, 0.0, 0.0), 1 / 60
    turn = gs.Goal("a", ((0.0, (0.0, 0.0, math.pi)),))
    later = gs.Goal("b", ((0.0, (0.3, 0.0, 0.0)), (3.0, (0.0, 0.0, math.pi))))
    t_turn = gs.planned_time_s(start, turn, params, dt)
    fastest_s = math.pi / lp.max_pair_turn_rad(params) * params.gait.step_period_s
    assert fastest_s <= t_turn <= fastest_s + 4 * params.gait.step_period_s
    assert gs.planned_time_s(start, later, params, dt) > 3.0 + 0.9 * t_turn
    assert gs.budget_s(start, turn, params, dt) >= t_turn + gs.BUDGET_SLACK_S
    assert gs.planned_time_s(start, turn, params, dt, cap_s=1.0) is None


def test_a_side_step_in_the_kinematic_simulator_reports_its_measured_safety_figures():
    r = gs.run_goal(_goal("side-left-0.3"), "sim")
    assert r["reached"] and r["centre_err_m"] <= 0.02 and r["yaw_err_rad"] <= 0.05, r
    margins = np.asarray(r["trace"]["zmp_margin"])[:, 1]
    assert r["min_zmp_margin_m"] == pytest.approx(margins.min(), abs=1e-9), r
    inside = r["zmp_inside_support_ratio"]
    assert 0.0 < inside <= 1.0 and (inside == 1.0) == bool(margins.min() >= ZMP_EDGE_M), r
    assert isinstance(r["ik_failures"], int) and r["ik_failures"] >= 0
    assert r["final_feet_err_m"] < 0.005 and r["final_feet_yaw_err_rad"] < 0.01, r
    assert r["max_feet_err_m"] < 0.005 and r["max_feet_yaw_err_rad"] < 0.01, r
    assert len(r["trace"]["footsteps_true"]) >= len(r["trace"]["footsteps"]) - 2
    assert r["max_abs_rel_disp_true_m"] < 0.05 and not r["fell"], r


def test_a_walk_along_the_object_in_physics_reports_the_contact_zmp_and_the_feet():
    r = gs.run_goal(_goal("forward-0.3"), "mujoco")
    assert r["reached"] and not r["fell"] and r["fell_at_s"] is None, r
    assert r["centre_err_m"] <= 0.02 and r["yaw_err_rad"] <= 0.05, r
    assert 0.0 < r["zmp_inside_support_ratio"] <= 1.0 and r["arm_limit_ticks"] is None, r
    margins = np.asarray(r["trace"]["zmp_margin"])[:, 1]
    assert r["min_zmp_margin_m"] == pytest.approx(margins.min(), abs=1e-9), r
    assert 0.0 <= r["final_feet_err_m"] < 0.03 and r["final_feet_yaw_err_rad"] < 0.05, r


def test_a_walk_and_turn_in_physics_reaches_its_goal_within_the_budget():
    """The combined move (0.5 m, 0.3 m, 0.8 rad) in MuJoCo, closed on the measured pose: within
    its time budget and the suite's targets. It ran out of time (7.6 cm, 72 mrad off, still
    correcting) while the frame observer took a turn's lateral lag into ô (τ 1.5 s across)."""
    r = gs.run_goal(_goal("diag-0.5-0.3-turn-0.8"), "mujoco")
    assert r["reached"] and r["ended_by"] == "reached" and not r["fell"], r["ended_by"]
    assert r["centre_err_m"] <= 0.02 and r["yaw_err_rad"] <= 0.05, r
    assert r["time_s"] <= r["budget_s"], (r["time_s"], r["budget_s"])


def test_a_velocity_walk_reports_the_speed_the_planner_gives(tmp_path):
    """Commanded 0.10 m/s; the planner clips each step to ``max_advance_m``, and the object's
    centre moves at that speed, not the commanded one."""
    out = tmp_path / "walk.json"
    rc = main(["scenario", "walk", "--plant", "model", "--set", "vx=0.10", "--set",
               "duration_s=8", "--set", "tail_s=1", "--no-progress", "--json", str(out)])
    assert rc == 0
    r = json.loads(out.read_text())
    params = scenario_setup("model").planner_params()
    cap = params.max_advance_m / params.gait.step_period_s
    assert r["commanded"] == [0.10, 0.0, 0.0]
    assert 0.7 * cap <= r["achieved"][0] <= 1.05 * cap, r["achieved"]
    assert abs(r["achieved"][1]) < 0.005 and abs(r["planned"][0] - r["achieved"][0]) < 0.01
    if r["planner_velocity"] is not None:        # what the console shows: the speed it gets
        assert r["planner_velocity"][0] == pytest.approx(r["achieved"][0], abs=0.005)
        assert r["planner_clipped"] is True
    assert "max_abs_rel_disp_true_m" in r and r["summary"]["targets"]


def test_the_command_writes_the_json_and_check_fails_on_a_missed_target(tmp_path):
    out = tmp_path / "goals.json"
    argv = ["scenario", "goals", "--plant", "model", "--goals", "backward-0.3",
            "--no-progress", "--json", str(out), "--plot", str(tmp_path / "g.png")]
    assert main(argv) == 0
    rep = json.loads(out.read_text())
    (r,) = rep["goals"]
    for key in ("reached", "centre_err_m", "yaw_err_rad", "time_s", "fell", "min_zmp_margin_m",
                "zmp_inside_support_ratio", "max_abs_rel_disp_true_m", "arm_limit_ticks",
                "ik_failures"):
        assert key in r, key
    assert (tmp_path / "g.png").stat().st_size > 10_000
    assert main(argv + ["--check"]) == (0 if rep["summary"]["all_met"] else 1)
    # the figure again from the JSON, beside itself as the other plant: no run
    both = tmp_path / "both.png"
    assert main(["scenario", "goals", "--from", str(out), "--compare", str(out),
                 "--plot", str(both)]) == 0
    assert both.stat().st_size > (tmp_path / "g.png").stat().st_size
    # out of time: not reached, a missed target, and --check says so
    short = ["scenario", "goals", "--plant", "model", "--goals", "side-left-0.3", "--set",
             "budget_s=1.5", "--no-progress", "--json", str(out)]
    assert main(short) == 0 and main(short + ["--check"]) == 1
    (r,) = json.loads(out.read_text())["goals"]
    assert not r["reached"] and r["ended_by"] == "timeout" and r["budget_s"] == 1.5
