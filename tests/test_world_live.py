"""The world served live (issue 21): `tandem serve --world` and `tandem sim --world` as separate
processes over real Zenoh on 127.0.0.1; a bad world file stops the server before it starts."""

from __future__ import annotations

import contextlib
import json
import subprocess
import threading

import pytest
from procs import ROOT, TANDEM, WireNode, running_pair, wait_for
from test_estop import Rig, walking
from test_server_e2e import goal, start

from controller import planner as lp
from controller.world import Obstacle, World, world_to_json
from robots.wire import schemas, topics
from server.live.loop import ServerLoop
from server.live.world_link import world_message
from server.pair.setup import Setup

ROOM = World(((-1.0, -1.5), (3.0, 1.5)))
# beside the straight way to the goal: robot 2's body would pass 8 cm from it, under the
# planned clearance, while the goal itself keeps it
POST = Obstacle("post", ((1.1, 0.22), (1.2, 0.22), (1.2, 0.45), (1.1, 0.45)))
GOAL = (1.2, 0.0, 0.0)
STEP_S = 0.6                   # one step period (GaitParams)
ESTOP_PAIR = "estop"          # test_estop's rig reads its keys


class PathWatch:
    """Every PathInfo and Diag the tester hears (controller time for the Diag)."""

    def __init__(self, node, pair: str) -> None:
        self.lock = threading.Lock()
        self.paths: list[schemas.PathInfo] = []
        self.diags: list[schemas.Diag] = []
        self.reached_t: float | None = None       # controller time when the path was reached
        node.subscribe(topics.path_key(pair), "path", self._on_path)
        node.subscribe(topics.diag_key(pair), "diag", self._on(self.diags))

    def _on_path(self, m: schemas.PathInfo) -> None:
        with self.lock:
            self.paths.append(m)
            if m.state == "reached" and self.reached_t is None and self.diags:
                self.reached_t = self.diags[-1].t_s

    def _on(self, box: list):
        def put(m) -> None:
            with self.lock:
                box.append(m)
        return put

    def last_path(self) -> schemas.PathInfo | None:
        with self.lock:
            return self.paths[-1] if self.paths else None


@pytest.mark.parametrize("command", ["serve", "run"])
def test_a_bad_world_file_refuses_to_start(tmp_path, command):
    bad = tmp_path / "room.json"
    data = world_to_json(ROOM)
    data["obstacles"] = [{"name": "bench", "polygon": [[0, 0], [1, 1], [1, 0], [0, 1]]}]
    bad.write_text(json.dumps(data))
    proc = subprocess.run([*TANDEM, command, "--world", str(bad), "--headless" if
                           command == "serve" else "--duration=1"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "obstacles[0].polygon" in proc.stderr and "not simple" in proc.stderr
    assert "started" not in proc.stdout          # nothing started (tandem run prints each)


def test_the_live_loop_replans_around_a_new_obstacle(tmp_path):
    room = tmp_path / "room.json"
    room.write_text(json.dumps(world_to_json(ROOM)))
    world = ["--world", str(room)]
    with running_pair(tmp_path, ("--headless", *world), sim_args=tuple(world)) as pair:
        w = start(pair)
        watch = PathWatch(pair.node, pair.name)
        goal(pair, 1, pose=GOAL)
        first = wait_for(lambda: (p := watch.last_path()) and p.state == "following" and p, 10.0)
        assert first and first.found and first.world_revision == 1, watch.last_path()
        assert wait_for(lambda: watch.diags and watch.diags[-1].walking, 5.0), pair.log("server")
        edit = world_message(ROOM.with_obstacle(POST), 1, "tester", 0, schemas.WorldEdit)
        pair.node.publish(topics.world_edit_key(pair.name), edit)

        def replanned():
            p = watch.last_path()
            return p and p.world_revision == 2 and p.state == "following" and p
        new = wait_for(replanned, 10.0)
        assert new, f"{watch.last_path()}\n{pair.log('server')}"
        assert new.poses != first.poses and new.min_clearance_m >= 0.05, new
        with watch.lock:
            t_replan = watch.diags[-1].t_s         # the new path is being followed
        assert wait_for(lambda: watch.last_path().state == "reached" and watch.diags[-1].goal_reached,
                        60.0, 0.1), f"{watch.last_path()}\n{pair.log('server')}"
        with watch.lock:
            diags = [d for d in watch.diags if d.robots and t_replan <= d.t_s <= watch.reached_t]
        # from the replan to the arrival the pair keeps walking: no standing longer than a
        # step (controller time), and the robots never touched the post (the simulator says)
        standing = [d.t_s for d in diags if not d.walking]
        longest = 0.0
        if standing:
            runs, run0, prev = [], standing[0], standing[0]
            for t in standing[1:]:
                if t - prev > 0.05:
                    runs.append(prev - run0)
                    run0 = t
                prev = t
            longest = max(runs + [prev - run0])
        assert longest <= STEP_S, (longest, standing[:5])
        assert "obstacle contact" not in pair.log("sim")
        assert watch.diags[-1].goal_pose == pytest.approx(GOAL)
        assert w.last_status().state == "RUNNING"


class WorldRig(Rig):
    """test_estop's rig, its server loop planning through ROOM."""

    def __init__(self) -> None:
        self.node = WireNode(ESTOP_PAIR)
        self.loop = ServerLoop(self.node, Setup(), world=ROOM)
        self.loop.links.on_liveliness("sim", True)
        self.k = self.seq = 0

    def pose_goal(self, pose) -> None:
        self.loop.inbox.on_goal(schemas.Goal(pose=pose, **self._next()))


@contextlib.contextmanager
def following():
    """A WorldRig running, following the path to GOAL."""
    rig = WorldRig()
    try:
        rig.tick(30)
        rig.pose_goal(GOAL)
        assert wait_for(lambda: rig.tick() or rig.loop.world.follower.state == "following",
                        20.0), rig.loop.world.follower.state
        yield rig
    finally:
        rig.loop.world.close()
        rig.loop.outbox.close()


def test_an_estop_drops_the_path_and_a_goal_sent_while_latched_is_not_planned():
    """Issue 24's e-stop semantics with a world: the path being followed is dropped, a pose
    goal sent while latched is refused (never planned), the release does not take it up."""
    with following() as rig:
        rig.tick(60)
        assert walking(rig.com_since(0))
        rig.estop(True)
        rig.tick()
        assert rig.loop.world.follower.state == "idle"
        rig.pose_goal(GOAL)
        rig.tick(12, pause_s=0.01)
        assert rig.last_diag().last_command.startswith("refused goal"), rig.last_diag()
        assert rig.loop.world.follower.state == "idle" and rig.loop.world.follower.goal is None
        rig.estop(False)
        mark = rig.mark()
        rig.tick(240)
        assert rig.loop.state == "RUNNING", rig.loop.message
        # nothing walks it off again: the controller's command is a stop and no path is
        # followed (whether the pair stands is test_estop's, over the same rig)
        assert isinstance(rig.loop.ctrl.command, lp.StopCommand), rig.loop.ctrl.command
        assert rig.loop.world.follower.state == "idle" and rig.mark() > mark
        paths = [m for k, m in rig.node.sent if k == topics.path_key(ESTOP_PAIR)]
        assert paths[-1].state == "idle" and not paths[-1].poses


def status_warning(rig: WorldRig) -> str:
    """The warning of the last ServerStatus the loop published."""
    return [m for k, m in rig.node.sent if k == topics.status_key(ESTOP_PAIR)][-1].warning


def test_an_obstacle_put_on_the_goal_stops_the_pair_with_the_reason():
    """A world edit that leaves no path (a box on the goal): the pair is stopped, and the
    server's warning and its path message say why; a bad edit changes nothing."""
    with following() as rig:
        bad = world_message(ROOM, 1, "peer", 0, schemas.WorldEdit)
        bad.obstacles.append(schemas.ObstacleShape(name="x", polygon=[(0, 0), (1, 1), (1, 0),
                                                                         (0, 1)]))
        rig.loop.inbox.on_world(bad)
        rig.tick()
        assert "obstacles[0].polygon" in status_warning(rig)
        assert rig.loop.world.follower.revision == 1                 # nothing changed
        box = Obstacle("box", ((1.1, -0.1), (1.3, -0.1), (1.3, 0.1), (1.1, 0.1)))
        rig.loop.inbox.on_world(world_message(ROOM.with_obstacle(box), 2, "peer", 0,
                                              schemas.WorldEdit))
        assert wait_for(lambda: rig.tick() or rig.loop.world.follower.state == "no_path",
                        20.0), rig.loop.world.follower.state
        rig.tick(3)
        assert isinstance(rig.loop.ctrl.command, lp.StopCommand)
        warning = status_warning(rig)
        assert "no path" in warning and "goal in collision (box)" in warning, warning
        paths = [m for k, m in rig.node.sent if k == topics.path_key(ESTOP_PAIR)]
        assert paths[-1].state == "no_path" and "box" in paths[-1].reason
