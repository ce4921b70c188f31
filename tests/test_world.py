"""The world file (issue 21 item 1): validation naming the field, the JSON form, the convex
split the local planner's map takes, and the pair's footprint and its clearance."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely

from controller.footprint import FootprintParams, footprint_clearance, pair_footprint
from controller.world import Obstacle, World, WorldError, parse_world, world_to_json
from server.app.cli import main
from server.app.world_file import CLUTTERED_ROOM, DEMO_ROOM, load_world
from server.pair.setup import Setup

SQUARE = [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]


def _world(obstacles: list, bounds: object = ((0, 0), (5, 4))) -> dict:
    return {"bounds": bounds, "obstacles": obstacles}


@pytest.mark.parametrize(("data", "field"), [
    ({"obstacles": []}, "bounds"),
    (_world([], bounds=[[0, 0], [0, 4]]), "bounds"),
    (_world([], bounds=[[0, 0], [5, float("inf")]]), "bounds[1][1]"),
    (_world([], bounds=[[0, 0]]), "bounds"),
    (_world([{"name": "a", "polygon": [[0, 0], [1, 0]]}]), "obstacles[0].polygon"),
    (_world([{"name": "a", "polygon": SQUARE},
             {"name": "b", "polygon": [[0, 0], [1, float("nan")], [1, 1]]}]),
     "obstacles[1].polygon[1][1]"),
    (_world([{"name": "a", "polygon": SQUARE},
             {"name": "b", "polygon": [[3, 0], [4, 1], [4, 0], [3, 1]]}]),
     "obstacles[1].polygon"),
    (_world([{"name": "a", "polygon": [[0, 0], [1, 0], [2, 0]]}]), "obstacles[0].polygon"),
    (_world([{"name": "a", "polygon": SQUARE}, {"name": "a", "polygon": SQUARE}]),
     "obstacles[1].name"),
    (_world([{"name": "  ", "polygon": SQUARE}]), "obstacles[0].name"),
    (_world([{"polygon": SQUARE}]), "obstacles[0].name"),
    (_world([{"name": "a", "polygon": SQUARE, "height": 1}]), "obstacles[0]"),
    (_world([{"name": "a", "polygon": [[0, 0], [1, 0], ["x", 1]]}]), "obstacles[0].polygon[2][0]"),
    ({"bounds": [[0, 0], [5, 4]], "walls": []}, "world"),
    ([], "world"),
])
def test_a_bad_world_is_refused_naming_the_field(data: object, field: str) -> None:
    with pytest.raises(WorldError) as err:
        parse_world(data)
    assert str(err.value).startswith(f"{field}:"), str(err.value)


def test_a_bad_world_file_names_the_file_and_the_field(tmp_path) -> None:
    bad = tmp_path / "room.json"
    bad.write_text(json.dumps(_world([{"name": "desk", "polygon": [[0, 0], [1, 1], [1, 0],
                                                                   [0, 1]]}])))
    with pytest.raises(WorldError, match=r"room\.json: obstacles\[0\]\.polygon: is not simple"):
        load_world(bad)
    (tmp_path / "broken.json").write_text("{\"bounds\": [[0, 0], [5, 4]],")
    with pytest.raises(WorldError, match=r"broken\.json: not JSON"):
        load_world(tmp_path / "broken.json")
    with pytest.raises(WorldError, match=r"missing\.json: cannot be read"):
        load_world(tmp_path / "missing.json")


@pytest.mark.parametrize("path", [DEMO_ROOM, CLUTTERED_ROOM])
def test_the_shipped_rooms_load_and_round_trip(path) -> None:
    world = load_world(path)
    assert parse_world(world_to_json(world)) == world
    assert json.loads(path.read_text()) == json.loads(json.dumps(world_to_json(world)))


def test_a_non_convex_obstacle_is_split_into_convex_parts_covering_it() -> None:
    ell = [[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]]
    world = parse_world(_world([{"name": "ell", "polygon": ell},
                                {"name": "tri", "polygon": [[4, 0], [4.5, 0], [4.5, 1]]}],
                               bounds=[[-1, -1], [6, 5]]))
    parts = world.obstacle_map().polygons
    assert len(parts) >= 3
    shapes = [shapely.Polygon(p) for p in parts]
    for s in shapes:
        assert s.convex_hull.area == pytest.approx(s.area, abs=1e-9)
    ell_parts = [s for s in shapes if s.intersects(shapely.Polygon(ell))]
    union = shapely.union_all(ell_parts)
    assert union.symmetric_difference(shapely.Polygon(ell)).area == pytest.approx(0, abs=1e-9)
    # the local planner's map sees the notch as free and the arm as an obstacle
    m = world.obstacle_map()
    assert m.hit(np.array([[2.0, 2.0], [2.2, 2.0], [2.2, 2.2], [2.0, 2.2]])) is None
    assert m.hit(np.array([[0.3, 2.0], [0.5, 2.0], [0.5, 2.2], [0.3, 2.2]])) is not None


def test_obstacles_are_added_replaced_and_removed_by_name() -> None:
    world = parse_world(_world([{"name": "bench", "polygon": SQUARE}]))
    moved = Obstacle("bench", ((3.0, 1.0), (4.0, 1.0), (4.0, 2.0)))
    w2 = world.with_obstacle(moved)
    assert w2.names() == ("bench",) and w2.obstacle("bench") == moved
    w3 = w2.with_obstacle(Obstacle("box", ((0.0, 0.0), (0.5, 0.0), (0.5, 0.5))))
    assert w3.names() == ("bench", "box")
    assert w3.without_obstacle("bench").names() == ("box",)
    assert world.obstacle("bench").polygon == tuple(map(tuple, SQUARE))     # unchanged
    with pytest.raises(KeyError, match="no obstacle named 'door'"):
        w3.without_obstacle("door")
    with pytest.raises(WorldError, match=r"obstacle\.polygon"):
        Obstacle("x", ((0.0, 0.0), (1.0, 1.0)))
    with pytest.raises(WorldError, match=r"obstacles\[1\]\.name"):
        World(world.bounds, (moved, moved))


def _footprint() -> FootprintParams:
    return FootprintParams.from_planner(Setup().planner_params())


def test_the_footprint_holds_both_robots_facing_each_other_across_the_object() -> None:
    fp = _footprint()
    pose = (2.0, 1.0, 0.7)
    r1, r2, obj = pair_footprint(pose, fp)
    u = np.array([math.cos(pose[2]), math.sin(pose[2])])
    half = 0.5 * fp.distance_m
    assert r1.mean(axis=0) == pytest.approx(np.array(pose[:2]) - half * u)
    assert r2.mean(axis=0) == pytest.approx(np.array(pose[:2]) + half * u)
    assert obj.mean(axis=0) == pytest.approx(np.array(pose[:2]))
    for poly, along, across in ((r1, fp.body_depth_m, fp.body_width_m),
                                (obj, fp.object_along_m, fp.object_across_m)):
        assert shapely.Polygon(poly).area == pytest.approx(along * across)
        edge = poly[1] - poly[0]
        assert np.linalg.norm(edge) == pytest.approx(along)
        assert abs(float(np.dot(edge / along, u))) == pytest.approx(1.0)


def test_footprint_clearance_is_the_distance_and_negative_when_colliding() -> None:
    fp = _footprint()
    reach = 0.5 * fp.distance_m + 0.5 * fp.body_depth_m         # along the axis at yaw 0
    world = parse_world(_world([{"name": "box", "polygon": [[3.0, 1.5], [3.5, 1.5],
                                                            [3.5, 2.5], [3.0, 2.5]]}],
                               bounds=[[0, 0], [6, 4]]))
    gap = 0.2
    pose = (3.0 - gap - reach, 2.0, 0.0)
    assert footprint_clearance(world, pose, fp) == pytest.approx(gap, abs=1e-9)
    into = (3.0 + 0.03 - reach, 2.0, 0.0)
    assert footprint_clearance(world, into, fp) == pytest.approx(-0.03, abs=1e-9)
    near_wall = (0.1 + reach, 2.0, 0.0)
    assert footprint_clearance(world, near_wall, fp) == pytest.approx(0.1, abs=1e-9)
    out = (reach - 0.05, 2.0, 0.0)
    assert footprint_clearance(world, out, fp) == pytest.approx(-0.05, abs=1e-9)
    with pytest.raises(ValueError, match="finite"):
        footprint_clearance(world, (float("nan"), 0.0, 0.0), fp)


def test_tandem_plan_rejects_a_bad_world_file_naming_it(tmp_path, capsys) -> None:
    bad = tmp_path / "room.json"
    bad.write_text(json.dumps(_world([{"name": "a", "polygon": SQUARE},
                                      {"name": "a", "polygon": SQUARE}])))
    assert main(["plan", "--world", str(bad), "--from", "0.5,0.5,0", "--to", "4,3,0"]) == 2
    err = capsys.readouterr().err
    assert "room.json: obstacles[1].name" in err
