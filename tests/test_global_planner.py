"""The global planner (issue 21 item 2): refusals with their reasons, a path through the demo
room's door whose every walked pose keeps the clearance, replanning after the bench moved, the
segment walk being the local planner's, and ``tandem plan``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controller.footprint import footprint_clearance
from controller.global_planner import GlobalPlannerParams, plan_path
from controller.global_planner_walk import interpolate, path_walk, segment_steps, step_limit
from controller.planner import limit_advance
from controller.world import Obstacle, World, parse_world
from server.app.cli import main
from server.app.world_file import DEMO_ROOM, load_world
from server.pair.setup import Setup

WEST = (1.5, 2.5, 0.3)          # the demo room: west of the wall, east behind the bench
EAST = (6.9, 2.6, -1.2)


@pytest.fixture(scope="module")
def params() -> GlobalPlannerParams:
    return GlobalPlannerParams(Setup().planner_params(), time_budget_s=0.3)


@pytest.fixture(scope="module")
def demo() -> World:
    return load_world(DEMO_ROOM)


def _door_room(door_m: float) -> World:
    lo, hi = 2.5 - 0.5 * door_m, 2.5 + 0.5 * door_m
    return parse_world({"bounds": [[0, 0], [8, 5]], "obstacles": [
        {"name": "wall-south", "polygon": [[3.5, 0], [3.65, 0], [3.65, lo], [3.5, lo]]},
        {"name": "wall-north", "polygon": [[3.5, hi], [3.65, hi], [3.65, 5], [3.5, 5]]}]})


def _dense_clearance(world: World, plan, params: GlobalPlannerParams) -> float:
    """The least clearance over the walked path, interpolated every 2 mm of motion, computed
    pose by pose with footprint_clearance (not the planner's checker)."""
    walk = path_walk(plan.path, params.planner)
    dense = interpolate(walk, 0.002, params.footprint.radius_m)
    return min(footprint_clearance(world, tuple(p), params.footprint) for p in dense)


def test_a_path_through_the_demo_rooms_door_keeps_the_clearance_at_every_pose(demo, params):
    plan = plan_path(demo, WEST, EAST, params)
    assert plan.found, plan.reason
    assert plan.path[0] == WEST and plan.path[-1] == EAST
    walk = path_walk(plan.path, params.planner)
    crossing = walk[np.flatnonzero(np.diff(np.sign(walk[:, 0] - 3.575)))[0]]
    assert 2.2375 < crossing[1] < 2.7625                        # through the door
    least = _dense_clearance(demo, plan, params)
    assert least >= params.clearance_m - 1e-9
    assert plan.min_clearance_m == pytest.approx(least, abs=2e-3)
    assert plan.length_m >= math.dist(WEST[:2], EAST[:2])
    assert plan.walk_time_s <= plan.first_walk_time_s + 1e-9      # anytime: never worse
    # every segment ends where the local planner's goal command takes the pair, in a step or
    # more (a waypoint no step lands on would leave a follower waiting)
    for a, b in zip(plan.path[:-1], plan.path[1:]):
        steps = segment_steps(a, b, params.planner)
        assert len(steps) > 1 and tuple(steps[-1]) == pytest.approx(b)


def test_a_door_narrower_than_the_footprint_has_no_path(params):
    width = params.footprint.body_width_m
    plan = plan_path(_door_room(width - 0.02), (1.5, 2.5, 0.0), (6.0, 2.5, 0.0), params)
    assert not plan.found and plan.path == ()
    assert plan.reason.startswith("no way through"), plan.reason
    # the same room with the door 0.25 m wider than the footprint is passable
    wide = plan_path(_door_room(width + 0.25), (1.5, 2.5, 0.0), (6.0, 2.5, 0.0), params)
    assert wide.found, wide.reason


def test_a_goal_in_an_obstacle_or_outside_the_bounds_is_refused_with_its_reason(demo, params):
    bench = demo.obstacle("bench").geometry.centroid
    plan = plan_path(demo, WEST, (bench.x, bench.y, 0.0), params)
    assert not plan.found and plan.reason == "goal in collision (bench)"
    assert plan.min_clearance_m < 0.0
    near_wall = plan_path(demo, WEST, (1.0, 0.15, 0.0), params)      # 12.5 mm from the wall
    assert near_wall.reason == "goal in collision (wall)"
    outside = plan_path(demo, WEST, (9.0, 2.0, 0.0), params)
    assert not outside.found and outside.reason == "goal outside the bounds"
    start_in = plan_path(demo, (3.575, 1.0, 0.0), EAST, params)
    assert not start_in.found and start_in.reason.startswith("start in collision (wall-south")
    with pytest.raises(ValueError, match="start must be finite"):
        plan_path(demo, (float("nan"), 0.0, 0.0), EAST, params)
    with pytest.raises(ValueError, match="goal must be"):
        plan_path(demo, WEST, (1.0, 2.0), params)


def test_replanning_after_the_bench_moved_goes_around_it(demo, params):
    start, goal = (4.6, 1.0, 0.0), (7.0, 4.2, 0.0)
    plan = plan_path(demo, start, goal, params)
    assert plan.found, plan.reason
    walk = path_walk(plan.path, params.planner)
    pose = tuple(walk[len(walk) // 4])
    # move the bench onto the rest of the path
    x, y = walk[len(walk) // 2][:2]
    moved = demo.with_obstacle(Obstacle("bench", ((x - 0.2, y - 0.2), (x + 0.2, y - 0.2),
                                                  (x + 0.2, y + 0.2), (x - 0.2, y + 0.2))))
    assert _dense_clearance(moved, plan, params) < 0.0            # the old path is blocked
    again = plan_path(moved, pose, goal, params)
    assert again.found, again.reason
    assert _dense_clearance(moved, again, params) >= params.clearance_m - 1e-9


def test_the_segment_walk_is_the_local_planners_limit_advance(params):
    limit = step_limit(params.planner)
    rng = np.random.default_rng(7)
    for _ in range(400):
        wanted = tuple(rng.uniform(-1, 1, 3) * rng.choice([0.01, 0.1, 1.0, 3.0], 3)
                       * rng.choice([0.0, 1.0], 3))
        assert limit.advance(wanted) == pytest.approx(limit_advance(wanted, params.planner),
                                                      abs=1e-10)


def test_tandem_plan_prints_and_writes_the_plan(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code = main(["plan", "--world", str(DEMO_ROOM), "--from", "1.5,2.5,0.3",
                 "--to", "6.9,2.6,-1.2", "--json", str(out), "--budget", "0.1"])
    assert code == 0
    printed = capsys.readouterr().out
    report = json.loads(out.read_text())
    assert json.loads(printed[:printed.rindex("}") + 1]) == report
    for key in ("found", "path", "length_m", "turn_rad", "plan_time_s", "min_clearance_m",
                "reason"):
        assert key in report
    assert report["found"] and report["path"][-1] == pytest.approx([6.9, 2.6, -1.2])
    assert main(["plan", "--from", "1.5,2.5", "--to", "6.9,2.6,0"]) == 2
    assert "--from expects X,Y,YAW" in capsys.readouterr().err
    assert main(["plan", "--from", "1.5,2.5,0", "--to", "5.8,2.5,0"]) == 1      # the bench
    assert json.loads(capsys.readouterr().out)["reason"] == "goal in collision (bench)"
