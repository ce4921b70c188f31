"""Wire schemas: round trips, and every kind of bad message rejected with one exception type."""

from __future__ import annotations

import math
import time

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robots.wire import schemas
from robots.wire.schemas import MessageRejected, decode, encode

STAND = [0.0, 0.0, 1.4, 0.2, -1.4, -0.5, 0.0, 0.0, 0.0, -0.45, 0.9, -0.45, 0.0,
         0.0, -0.45, 0.9, -0.45, 0.0, 1.4, -0.2, 1.4, 0.5, 0.0, 0.3, 0.3]


def examples() -> dict[str, msgspec.Struct]:
    """One valid message of every kind."""
    t = time.time()
    return {
        "state": schemas.RobotState(robot=1, seq=3, stamp_s=t, joint_pos_rad=STAND,
                                    joint_stiffness=[0.8] * 25, safety="IDLE",
                                    com_pos_m=(0.1, 0.0), cop_left_m=(0.01, 0.0)),
        "cmd": schemas.RobotCommand(
            robot=2, seq=7, stamp_s=t, valid_until_s=t + 0.1, mode="com", joint_pos_rad=STAND,
            stiffness=[0.9] * 25, com_ref=schemas.ComRef(pos_m=(0.2, -0.1), vel_m_s=(0.1, 0.0)),
            footsteps=[schemas.Footstep(side="L", x_m=0.04, y_m=0.05, yaw_rad=0.0, t_s=0.4)],
            walk_vel=(0.05, 0.0, 0.1), hand_offset_m=(0.012, -0.003, 0.0)),
        "params": schemas.Params(seq=1, stamp_s=t, operator="op1", values={"k_eq": 120.0}),
        "goal": schemas.Goal(seq=1, stamp_s=t, operator="op1", pose=(1.0, 0.0, 0.0)),
        "estop": schemas.EStop(seq=1, stamp_s=t, operator="op1", engage=True, reason="test"),
        "status": schemas.ServerStatus(
            seq=1, stamp_s=t, state="RUNNING", period_s=1 / 60, jitter_s=1e-4, overruns=0,
            links=[schemas.LinkInfo(robot=1, alive=True, state_age_s=0.01)],
            rejected={"nonfinite": 2}, fsm_state=3),
        "simctl": schemas.SimControl(seq=2, stamp_s=t, operator="op1", action="slip", robot=2,
                                     value=0.02),
        "diag": schemas.Diag(
            seq=4, stamp_s=t, t_s=1.5, tick_s=4e-4, controller="mpc-terminal",
            solver_status=["closed-form", "solved"], rel_disp_m=0.01, fsm_state=2,
            params={"q_d": 1e-4}, robots=[schemas.RobotDiag(
                robot=1, com_ref_m=(0.0, 0.0), zmp_ref_m=(0.03, 0.05), zmp_model_m=(0.03, 0.04),
                predicted_zmp_m=[(0.03, 0.05)] * 72, support_polygon_m=[(0, 0), (0.1, 0), (0, 0.1)],
                footsteps=[schemas.Footstep(side="L", x_m=0.04, y_m=0.05, yaw_rad=0.0, t_s=0.4)])]),
        "world": schemas.World(seq=1, stamp_s=t, operator="server", bounds=((-1.0, -2.0), (4.0, 2.0)),
                               obstacles=[schemas.ObstacleShape(
                                   name="bench", polygon=[(1.0, 0.5), (1.5, 0.5), (1.5, 0.9)])]),
        "world_edit": schemas.WorldEdit(seq=2, stamp_s=t, operator="op1",
                                        bounds=((-1.0, -2.0), (4.0, 2.0)), revision=1),
        "path": schemas.PathInfo(seq=3, stamp_s=t, state="following", goal_pose=(2.0, 1.0, 0.5),
                                 found=True, poses=[(0.4, 0.0, 0.0), (2.0, 1.0, 0.5)],
                                 length_m=1.9, turn_rad=0.5, plan_time_s=0.05,
                                 min_clearance_m=0.08, waypoint=1),
    }


def as_dict(msg: msgspec.Struct) -> dict:
    return msgspec.to_builtins(msg)


def raw(obj: object) -> bytes:
    return msgspec.msgpack.encode(obj)


def rejected_code(kind: str, payload: bytes, **kw: object) -> str:
    with pytest.raises(MessageRejected) as info:
        decode(kind, payload, **kw)
    return info.value.code


@pytest.mark.parametrize("kind", sorted(schemas.KINDS))
def test_round_trip_every_kind(kind: str) -> None:
    msg = examples()[kind]
    assert decode(kind, encode(msg)) == msg
    assert schemas.kind_of(msg) == kind
    assert "v" in schemas.json_schema(kind)["$defs"][type(msg).__name__]["properties"]


@pytest.mark.parametrize("kind", sorted(schemas.KINDS))
def test_wrong_version_oversize_garbage_rejected(kind: str) -> None:
    d = as_dict(examples()[kind])
    assert rejected_code(kind, raw({**d, "v": schemas.SCHEMA_VERSION + 1})) == "version"
    assert rejected_code(kind, raw({k: x for k, x in d.items() if k != "v"})) == "version"
    assert rejected_code(kind, b"\x00" * (schemas.MAX_PAYLOAD_BYTES + 1)) == "size"
    assert rejected_code(kind, b"\xc1garbage") == "decode"
    assert rejected_code(kind, raw({**d, "unexpected": 1})) == "invalid"


@pytest.mark.parametrize("kind", ["state", "cmd"])
@pytest.mark.parametrize("robot", [0, 3, -1, "1", 1.0])
def test_unknown_robot_rejected(kind: str, robot: object) -> None:
    d = as_dict(examples()[kind])
    assert rejected_code(kind, raw({**d, "robot": robot})) == "invalid"


def test_robot_on_the_wrong_topic_rejected() -> None:
    assert rejected_code("cmd", encode(examples()["cmd"]), expect_robot=1) == "robot"
    assert decode("cmd", encode(examples()["cmd"]), expect_robot=2).robot == 2
    assert decode("estop", encode(examples()["estop"]), expect_robot=1).robot == 0


def _float_paths(obj: object, path: tuple = ()) -> list[tuple]:
    if isinstance(obj, float):
        return [path]
    if isinstance(obj, dict):
        return [p for k, x in obj.items() for p in _float_paths(x, path + (k,))]
    if isinstance(obj, list):
        return [p for i, x in enumerate(obj) for p in _float_paths(x, path + (i,))]
    return []


def _set(obj: object, path: tuple, value: object) -> None:
    for key in path[:-1]:
        obj = obj[key]          # type: ignore[index]
    obj[path[-1]] = value       # type: ignore[index]


KIND_PATHS = [(k, p) for k, m in examples().items() for p in _float_paths(as_dict(m))]


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(KIND_PATHS), st.sampled_from([math.nan, math.inf, -math.inf]))
def test_any_non_finite_float_rejected(kind_path: tuple, bad: float) -> None:
    kind, path = kind_path
    d = as_dict(examples()[kind])
    _set(d, path, bad)
    assert rejected_code(kind, raw(d)) == "nonfinite"


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(sorted(schemas.KINDS)), st.binary(max_size=2048))
def test_arbitrary_bytes_never_crash_the_decoder(kind: str, payload: bytes) -> None:
    try:
        msg = decode(kind, payload)
    except MessageRejected:
        return
    assert isinstance(msg, schemas.KINDS[kind])


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**63, 2**63 - 1) | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=30) | st.dictionaries(st.text(max_size=8), inner,
                                                                 max_size=4), max_leaves=40)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(sorted(schemas.KINDS)), st.data())
def test_mutated_fields_are_rejected_or_valid_and_finite(kind: str, data: st.DataObject) -> None:
    d = as_dict(examples()[kind])
    key = data.draw(st.sampled_from(sorted(d)))
    d[key] = data.draw(json_values)
    try:
        msg = decode(kind, raw(d))
    except MessageRejected as exc:
        assert exc.code in {"version", "invalid", "nonfinite", "decode"}
        return
    assert all(math.isfinite(x) for x in _floats(as_dict(msg)))
    assert msg.v == schemas.SCHEMA_VERSION


def _floats(obj: object) -> list[float]:
    if isinstance(obj, float):
        return [obj]
    if isinstance(obj, dict):
        return [f for x in obj.values() for f in _floats(x)]
    if isinstance(obj, list):
        return [f for x in obj for f in _floats(x)]
    return []


@pytest.mark.parametrize("n", [24, 26, 0])
def test_joint_array_size_enforced(n: int) -> None:
    d = as_dict(examples()["cmd"])
    d["joint_pos_rad"] = [0.0] * n
    assert rejected_code("cmd", raw(d)) == "invalid"


def test_command_rules() -> None:
    d = as_dict(examples()["cmd"])
    assert rejected_code("cmd", raw({**d, "valid_until_s": d["stamp_s"]})) == "invalid"
    far = list(STAND)
    far[10] = 2.5                                    # LKneePitch beyond 2.11255 rad
    assert rejected_code("cmd", raw({**d, "joint_pos_rad": far})) == "invalid"
    assert rejected_code("cmd", raw({**d, "mode": "joints", "joint_pos_rad": None})) == "invalid"
    assert rejected_code("cmd", raw({**d, "mode": "walk", "walk_vel": None,
                                     "footsteps": []})) == "invalid"
    assert rejected_code("cmd", raw({**d, "mode": "dance"})) == "invalid"
    assert rejected_code("cmd", raw({**d, "footsteps": [d["footsteps"][0]] * 17})) == "invalid"


def test_hand_offset_bounded_finite_three_components() -> None:
    d = as_dict(examples()["cmd"])
    assert decode("cmd", raw({**d, "hand_offset_m": [0.1, -0.1, 0.05]})).hand_offset_m == (
        0.1, -0.1, 0.05)
    old = {k: x for k, x in d.items() if k != "hand_offset_m"}      # a sender without it
    assert decode("cmd", raw(old)).hand_offset_m is None
    for bad, code, where in (([math.nan, 0.0, 0.0], "nonfinite", "hand_offset_m[0]"),
                             ([0.0, 0.0, -math.inf], "nonfinite", "hand_offset_m[2]"),
                             ([0.0, 0.11, 0.0], "invalid", "hand_offset_m[1]"),
                             ([0.01, 0.0], "invalid", "hand_offset_m"),
                             ([0.01, 0.0, 0.0, 0.0], "invalid", "hand_offset_m"),
                             ("0.01", "invalid", "hand_offset_m")):
        with pytest.raises(MessageRejected) as info:
            decode("cmd", raw({**d, "hand_offset_m": bad}))
        assert info.value.code == code and where in info.value.reason, (bad, info.value.reason)
    with pytest.raises(MessageRejected):
        encode(msgspec.structs.replace(examples()["cmd"], hand_offset_m=(0.2, 0.0, 0.0)))


def test_goal_needs_exactly_one_target() -> None:
    d = as_dict(examples()["goal"])
    assert rejected_code("goal", raw({**d, "velocity": [0.1, 0.0, 0.0]})) == "invalid"
    assert rejected_code("goal", raw({**d, "pose": None})) == "invalid"


def test_params_checked_by_name_and_range() -> None:
    payload = encode(examples()["params"])
    assert decode("params", payload, param_ranges={"k_eq": (0.0, 500.0)}).values["k_eq"] == 120
    assert rejected_code("params", payload, param_ranges={"k_eq": (0.0, 100.0)}) == "params"
    assert rejected_code("params", payload, param_ranges={"other": (0.0, 1.0)}) == "params"


def test_encode_refuses_what_a_receiver_would_reject() -> None:
    cmd = examples()["cmd"]
    bad = msgspec.structs.replace(cmd, walk_vel=(math.nan, 0.0, 0.0))
    with pytest.raises(MessageRejected):
        encode(bad)
    with pytest.raises(MessageRejected):
        encode(msgspec.structs.replace(cmd, robot=3))
    with pytest.raises(MessageRejected):
        decode("nonsense", encode(cmd))
