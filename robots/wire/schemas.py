"""Versioned wire messages between the server, the robot side and the operator.

Every message is a msgspec ``Struct`` with a ``v`` field equal to :data:`SCHEMA_VERSION`, encoded as
msgpack. :func:`decode` validates on receipt — payload size, schema version, types, array sizes,
ranges (every float field is bounded, so NaN and ±inf are rejected), robot id ∈ {1, 2} and a few
cross-field rules — and raises one exception type, :class:`MessageRejected`. :func:`encode` runs
the very same checks on what it produced, so nothing leaves a process that a receiver would reject.

Units: SI throughout (m, s, rad, N); stamps are ``time.time()`` seconds of the sender. Joint arrays
have 25 entries in LoLA order (``robots.nao_joints.LOLA_JOINTS``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import msgspec

from robots.nao_joints import JOINT_LIMITS_RAD, LOLA_JOINTS, N_JOINTS

SCHEMA_VERSION = 1
MAX_PAYLOAD_BYTES = 16_384          # any message larger than this is rejected unread
MAX_FOOTSTEPS = 16
MAX_PARAMS = 64
MAX_HAND_OFFSET_M = 0.1             # |component| bound of RobotCommand.hand_offset_m

JOINT_LIMIT_MARGIN_RAD = 0.02       # commanded targets may exceed a limit by this much (then clamped)

# --- bounded scalar types: a bound also rejects NaN and ±inf -------------------------------------
Meters = Annotated[float, msgspec.Meta(ge=-1e3, le=1e3)]          # positions in a pair's world, m
Speed = Annotated[float, msgspec.Meta(ge=-10.0, le=10.0)]         # m/s or rad/s
Accel = Annotated[float, msgspec.Meta(ge=-100.0, le=100.0)]       # m/s²
Angle = Annotated[float, msgspec.Meta(ge=-2 * math.pi, le=2 * math.pi)]   # rad
Unit = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]             # stiffness, fractions
Force = Annotated[float, msgspec.Meta(ge=-1e3, le=1e3)]           # N
Stamp = Annotated[float, msgspec.Meta(ge=0.0, le=1e11)]           # s since the epoch
Duration = Annotated[float, msgspec.Meta(ge=0.0, le=1e6)]         # s
HandOffset = Annotated[float, msgspec.Meta(ge=-MAX_HAND_OFFSET_M, le=MAX_HAND_OFFSET_M)]   # m
Seq = Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)]
Count = Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)]
Name = Annotated[str, msgspec.Meta(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.:-]+$")]
Text = Annotated[str, msgspec.Meta(max_length=256)]
RobotId = Literal[1, 2]
Joints = Annotated[list[Angle], msgspec.Meta(min_length=N_JOINTS, max_length=N_JOINTS)]
Stiffness = Annotated[list[Unit], msgspec.Meta(min_length=N_JOINTS, max_length=N_JOINTS)]
SafetyName = Literal["DISCONNECTED", "IDLE", "WALKING", "STOPPING", "SAFE"]
CommandMode = Literal["hold", "joints", "walk", "com", "stop"]
ServerState = Literal["STARTING", "RUNNING", "HALTED", "ESTOP"]

_OPTS: dict[str, Any] = {"forbid_unknown_fields": True, "kw_only": True}


class MessageRejected(Exception):
    """A received (or about to be sent) message failed validation; it must change nothing.

    ``code`` is a short category for counters (``size``, ``version``, ``decode``, ``nonfinite``,
    ``invalid``, ``robot``, ``params``, ``kind``); ``reason`` is ``"code: detail"`` for logs.
    """

    def __init__(self, code: str, detail: str = "") -> None:
        self.code = code
        self.detail = detail
        self.reason = f"{code}: {detail}" if detail else code
        super().__init__(self.reason)


class _Msg(msgspec.Struct, **_OPTS):
    v: int = SCHEMA_VERSION


class Footstep(msgspec.Struct, **_OPTS):
    """One planned footprint in the pair's world frame (ankle x, y, yaw); ``t_s`` is its
    landing time from now, ``lift_t_s`` its lift-off time from now (None: the robot decides)."""
    side: Literal["L", "R"]
    x_m: Meters
    y_m: Meters
    yaw_rad: Angle
    t_s: Annotated[float, msgspec.Meta(ge=0.0, le=60.0)]
    lift_t_s: Annotated[float, msgspec.Meta(ge=0.0, le=60.0)] | None = None


class ComRef(msgspec.Struct, **_OPTS):
    """CoM reference in the world frame: position m, velocity m/s, acceleration m/s² (x, y)."""
    pos_m: tuple[Meters, Meters]
    vel_m_s: tuple[Speed, Speed] = (0.0, 0.0)
    acc_m_s2: tuple[Accel, Accel] = (0.0, 0.0)


class RobotState(_Msg, **_OPTS):
    """What one robot side (bridge or simulator) reports every sensor cycle."""
    robot: RobotId
    seq: Seq
    stamp_s: Stamp
    joint_pos_rad: Joints                              # measured, LoLA order
    joint_stiffness: Stiffness
    safety: SafetyName
    # what the robot side last commanded its motors (LoLA order; None: no motors, e.g. the
    # simulator): with joint_pos_rad each motor's position error, Fig. 15's force sensor
    joint_target_rad: Joints | None = None
    backend: Name = "mock"
    com_pos_m: tuple[Meters, Meters] | None = None     # world x, y (None: backend can't tell)
    com_vel_m_s: tuple[Speed, Speed] | None = None
    torso_xyz_m: tuple[Meters, Meters, Meters] | None = None
    torso_rpy_rad: tuple[Angle, Angle, Angle] | None = None
    imu_angles_rad: tuple[Angle, Angle] = (0.0, 0.0)   # AngleX (roll), AngleY (pitch)
    gyro_rad_s: tuple[Speed, Speed, Speed] = (0.0, 0.0, 0.0)
    cop_left_m: tuple[Meters, Meters] | None = None    # FSR CoP in the left ankle frame
    cop_right_m: tuple[Meters, Meters] | None = None
    foot_force_n: tuple[Force, Force] = (0.0, 0.0)     # FSR total per foot (left, right)
    hand_force_n: tuple[Force, Force] | None = None    # object force on the hands, own torso x, y
    # downward force of the carried object on the hands (N, + down; eq. 29's F_z), from the
    # robot side's force observer (§8.2.1); None: the robot side can't tell
    hand_force_z_n: Force | None = None
    walking: bool = False
    estop: bool = False                                # e-stop latched on this robot side
    # how often this robot's world was reset (the simulator's Reset simulation; 0 on a NAO):
    # a change tells the server the pair restarted at its start pose
    world_epoch: Count = 0
    battery: Unit = 1.0
    last_cmd_seq: int = -1
    cmd_rejected: Count = 0
    cmd_overflow: Count = 0
    stop_reason: Text = ""
    # a fall is latched on this robot side (robots.fall_detector): it is stopped (STOPPING, SAFE
    # or DISCONNECTED, never IDLE or WALKING) and 'hold' cannot re-arm it until it is up again
    fallen: bool = False


class RobotCommand(_Msg, **_OPTS):
    """One server command to one robot; it must not be executed after ``valid_until_s``.

    Modes: ``hold`` (hold posture; re-arms a bridge from SAFE to IDLE), ``joints`` (track
    ``joint_pos_rad``), ``walk`` (walk engine at ``walk_vel``), ``com`` (CoM references and
    footsteps, the robot side's whole-body IK turns them into joints; ``joint_pos_rad``
    optional), ``stop`` (safe stop now).

    ``hand_offset_m`` (com mode; other modes ignore it): the arm compliance's hand displacement
    (Fig. 15) in the robot's own torso frame (x forward, y left, z up; m, each component within
    ± :data:`MAX_HAND_OFFSET_M`), added by the robot side's IK to both hand targets until the
    next command; None is no displacement.
    """
    robot: RobotId
    seq: Seq
    stamp_s: Stamp
    valid_until_s: Stamp
    mode: CommandMode
    joint_pos_rad: Joints | None = None
    stiffness: Stiffness | None = None
    com_ref: ComRef | None = None
    footsteps: Annotated[list[Footstep], msgspec.Meta(max_length=MAX_FOOTSTEPS)] = []
    walk_vel: tuple[Speed, Speed, Speed] | None = None     # vx m/s, vy m/s, wz rad/s
    hand_offset_m: tuple[HandOffset, HandOffset, HandOffset] | None = None  # own torso x, y, z


class Params(_Msg, **_OPTS):
    """Named float parameters from the operator; names and ranges are checked by the receiver."""
    seq: Seq
    stamp_s: Stamp
    operator: Name
    values: Annotated[dict[Name, Annotated[float, msgspec.Meta(ge=-1e9, le=1e9)]],
                      msgspec.Meta(max_length=MAX_PARAMS)]


class Goal(_Msg, **_OPTS):
    """Operator goal: a pose (x m, y m, yaw rad) in the world, or a velocity (vx, vy, wz)."""
    seq: Seq
    stamp_s: Stamp
    operator: Name
    pose: tuple[Meters, Meters, Angle] | None = None
    velocity: tuple[Speed, Speed, Speed] | None = None


class EStop(_Msg, **_OPTS):
    """Emergency stop: ``engage`` True stops, False releases; ``robot`` 0 means both."""
    seq: Seq
    stamp_s: Stamp
    operator: Name
    engage: bool
    reason: Text = ""
    robot: Literal[0, 1, 2] = 0


class LinkInfo(msgspec.Struct, **_OPTS):
    """The server's view of one robot link."""
    robot: RobotId
    alive: bool
    state_age_s: Duration
    last_seq: int = -1
    safety: SafetyName | None = None
    rejected: Count = 0


class ServerStatus(_Msg, **_OPTS):
    """Server health, published every tick."""
    seq: Seq
    stamp_s: Stamp
    state: ServerState
    period_s: Duration
    jitter_s: Duration
    overruns: Count
    tick_p99_s: Duration = 0.0
    links: Annotated[list[LinkInfo], msgspec.Meta(max_length=2)] = []
    rejected: Annotated[dict[Name, Count], msgspec.Meta(max_length=64)] = {}
    fsm_state: Annotated[int, msgspec.Meta(ge=0, le=5)] = 0      # §7 sync FSM state 1..5, 0 none
    fallbacks: Annotated[list[Text], msgspec.Meta(max_length=32)] = []
    message: Text = ""
    # a setting the server refused or a rebuild that failed, for NOTICE_S after it happened
    warning: Text = ""


SLIP_DIRECTIONS = ("along", "across")     # a slip in the pair's frame (SimControl.direction)


class SimControl(_Msg, **_OPTS):
    """Operator request to the kinematic simulator (never reaches a real robot).

    ``slip``: instantaneous position offset of ``robot`` by ``value`` m in the pair's frame,
    ``direction`` ``along`` its axis (+ from robot 1 toward robot 2) or ``across`` it (+ to
    the axis's left); ``step_error``: per-landing step-length error of ``value`` m; ``noise``:
    sensor-noise scale ``value`` (1 = nominal); ``reset``: back to the initial pose.
    """
    seq: Seq
    stamp_s: Stamp
    operator: Name
    action: Literal["slip", "step_error", "noise", "reset"]
    robot: Literal[0, 1, 2] = 0
    value: Annotated[float, msgspec.Meta(ge=-0.2, le=10.0)] = 0.0
    direction: Literal["along", "across"] = "along"


MAX_PREVIEW = 128                  # predicted trajectories are decimated to at most this many points
XY = tuple[Meters, Meters]


class RobotDiag(msgspec.Struct, **_OPTS):
    """What the controller computed for one robot this tick (world frame, m)."""
    robot: RobotId
    com_ref_m: XY                                      # integrated MPC CoM reference
    zmp_ref_m: XY                                      # planner's ZMP reference (after offsets)
    zmp_model_m: XY                                    # ZMP of the coupled model (eq. 2)
    zmp_measured_m: XY | None = None                   # from the robot side (FSR / simulator)
    com_measured_m: XY | None = None
    predicted_zmp_m: Annotated[list[XY], msgspec.Meta(max_length=MAX_PREVIEW)] = []
    predicted_com_m: Annotated[list[XY], msgspec.Meta(max_length=MAX_PREVIEW)] = []
    support_polygon_m: Annotated[list[XY], msgspec.Meta(max_length=16)] = []
    double_support: bool = True
    footsteps: Annotated[list[Footstep], msgspec.Meta(max_length=MAX_FOOTSTEPS)] = []
    interaction_force_n: Force = 0.0                   # K_eq Δ along x on this robot's CoM


class Diag(_Msg, **_OPTS):
    """The controller's per-tick diagnostics (for the console and the recorder)."""
    seq: Seq
    stamp_s: Stamp
    t_s: Duration                                      # controller time since start
    tick_s: Duration                                   # compute time of this tick
    controller: Name
    solver_status: Annotated[list[Text], msgspec.Meta(max_length=2)] = []   # x, y
    iterations: Count = 0
    solver_time_s: Duration = 0.0
    fallbacks: Annotated[list[Text], msgspec.Meta(max_length=8)] = []
    rel_disp_m: Meters = 0.0                           # model x_c2 − x_c1 − L
    rel_disp_measured_m: Meters | None = None          # from arm kinematics (eq. 21–24)
    rel_disp_bounds_m: tuple[Meters, Meters] | None = None
    fsm_state: Annotated[int, msgspec.Meta(ge=0, le=5)] = 0
    k_eq_n_per_m: Annotated[float, msgspec.Meta(ge=0.0, le=1e6)] = 0.0
    dominant_pole_abs: Annotated[float, msgspec.Meta(ge=0.0, le=10.0)] = 0.0
    stable: bool = True
    params: Annotated[dict[Name, Annotated[float, msgspec.Meta(ge=-1e9, le=1e9)]],
                      msgspec.Meta(max_length=MAX_PARAMS)] = {}
    goal_pose: tuple[Meters, Meters, Angle] | None = None
    goal_velocity: tuple[Speed, Speed, Speed] | None = None
    # the velocity the planner plans (vx m/s, vy m/s, wz rad/s, pair frame) and whether the
    # command asked for more than its step limits allow (then it was scaled down)
    planned_velocity: tuple[Speed, Speed, Speed] | None = None
    command_clipped: bool = False
    # the goal pose is reached: the plan stands at it and the measured pose needs no more
    # correction (PairController.goal_reached)
    goal_reached: bool = False
    walking: bool = False
    last_operator: Text = ""
    last_command: Text = ""
    robots: Annotated[list[RobotDiag], msgspec.Meta(max_length=2)] = []
    # eq. 29 from the robot sides' hand forces: m0 (kg) and robot 1's share m_1/m0; None until
    # both robot sides report a vertical hand force
    mass_est_kg: Annotated[float, msgspec.Meta(ge=0.0, le=1e3)] | None = None
    load_share_est_robot1: Unit | None = None
    slips_detected: Count = 0                          # measured-vs-predicted jumps so far
    # this tick's compute time per stage (s): estimation, plan, mpc, compliance
    stage_s: Annotated[dict[Name, Duration], msgspec.Meta(max_length=8)] = {}


MAX_OBSTACLES = 32
MAX_POLYGON = 16                   # vertices per obstacle
MAX_PATH = 128                     # poses of a published path
Pose2 = tuple[Meters, Meters, Angle]                # x m, y m, yaw rad


class ObstacleShape(msgspec.Struct, **_OPTS):
    """One obstacle of a world: a name and its polygon's vertices (world frame, m)."""
    name: Name
    polygon: Annotated[list[XY], msgspec.Meta(min_length=3, max_length=MAX_POLYGON)]


class World(_Msg, **_OPTS):
    """The world the server plans in (``server/world``, latest wins): the bounds' corners
    ((xmin, ymin), (xmax, ymax)) and the obstacles, as in a world file (``controller.world``,
    which the receiver also validates it with); ``revision`` counts the server's changes."""
    seq: Seq
    stamp_s: Stamp
    operator: Name
    bounds: tuple[XY, XY]
    obstacles: Annotated[list[ObstacleShape], msgspec.Meta(max_length=MAX_OBSTACLES)] = []
    revision: Count = 0


class WorldEdit(World, **_OPTS):
    """A console's edited world for the server (``server/world_edit``; control holder only)."""


class PathInfo(_Msg, **_OPTS):
    """The global path the server follows (``server/path``): its poses of the object's centre,
    the figures of the plan, the waypoint walked to now and what the follower does.

    ``state``: ``idle`` (no goal on a world), ``planning``, ``following``, ``blocked`` (the
    pair stopped in front of an obstacle, replanning), ``no_path`` (``reason`` says why),
    ``reached``."""
    seq: Seq
    stamp_s: Stamp
    state: Literal["idle", "planning", "following", "blocked", "no_path", "reached"]
    goal_pose: Pose2 | None = None
    found: bool = False
    poses: Annotated[list[Pose2], msgspec.Meta(max_length=MAX_PATH)] = []
    length_m: Annotated[float, msgspec.Meta(ge=0.0, le=1e4)] = 0.0
    turn_rad: Annotated[float, msgspec.Meta(ge=0.0, le=1e4)] = 0.0
    plan_time_s: Duration = 0.0
    min_clearance_m: Meters | None = None
    waypoint: Count = 0
    reason: Text = ""
    world_revision: Count = 0          # the world revision the path was planned in


KINDS: dict[str, type[msgspec.Struct]] = {
    "state": RobotState, "cmd": RobotCommand, "params": Params, "goal": Goal,
    "estop": EStop, "status": ServerStatus, "diag": Diag, "simctl": SimControl,
    "world": World, "world_edit": WorldEdit, "path": PathInfo}


class _Version(msgspec.Struct):
    v: Any = None


def enc_hook(obj: Any) -> Any:
    """numpy scalars and arrays (anything with ``tolist``) encode as Python numbers/lists."""
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise NotImplementedError(f"cannot encode {type(obj).__name__}")


_ENCODER = msgspec.msgpack.Encoder(enc_hook=enc_hook)
_DECODERS = {k: msgspec.msgpack.Decoder(t) for k, t in KINDS.items()}
_VERSION = msgspec.msgpack.Decoder(_Version)


def kind_of(msg: msgspec.Struct) -> str:
    """The kind name (key of :data:`KINDS`) of a message instance."""
    for name, typ in KINDS.items():
        if type(msg) is typ:
            return name
    raise MessageRejected("kind", f"not a wire message: {type(msg).__name__}")


def _has_nonfinite(obj: Any) -> bool:
    if isinstance(obj, float):
        return not math.isfinite(obj)
    if isinstance(obj, dict):
        return any(_has_nonfinite(x) for x in obj.values())
    if isinstance(obj, (list, tuple)):
        return any(_has_nonfinite(x) for x in obj)
    return False


def _check_rules(msg: Any, expect_robot: int | None) -> None:
    robot = getattr(msg, "robot", None)
    if expect_robot is not None and robot is not None and robot not in (0, expect_robot):
        raise MessageRejected("robot", f"robot {robot} on robot {expect_robot}'s topic")
    if isinstance(msg, RobotState) and msg.fallen and msg.safety in ("IDLE", "WALKING"):
        raise MessageRejected("invalid", f"a fallen robot side cannot be {msg.safety}")
    if isinstance(msg, RobotCommand):
        if msg.valid_until_s <= msg.stamp_s:
            raise MessageRejected("invalid", "valid_until_s must be after stamp_s")
        if msg.joint_pos_rad is not None:
            for name, q, (lo, hi) in zip(LOLA_JOINTS, msg.joint_pos_rad, JOINT_LIMITS_RAD):
                if not lo - JOINT_LIMIT_MARGIN_RAD <= q <= hi + JOINT_LIMIT_MARGIN_RAD:
                    raise MessageRejected("invalid", f"{name} target {q:.4f} outside [{lo}, {hi}]")
        if msg.mode == "walk" and msg.walk_vel is None and not msg.footsteps:
            raise MessageRejected("invalid", "walk mode needs walk_vel or footsteps")
        if msg.mode == "joints" and msg.joint_pos_rad is None:
            raise MessageRejected("invalid", "joints mode needs joint_pos_rad")
        if msg.mode == "com" and msg.com_ref is None:
            raise MessageRejected("invalid", "com mode needs com_ref")
    elif isinstance(msg, Goal) and (msg.pose is None) == (msg.velocity is None):
        raise MessageRejected("invalid", "a goal has exactly one of pose, velocity")
    elif isinstance(msg, World):
        (x0, y0), (x1, y1) = msg.bounds
        if not (x0 < x1 and y0 < y1):
            raise MessageRejected("invalid", "world bounds must be ((xmin, ymin), (xmax, ymax)) "
                                  "with xmin < xmax and ymin < ymax")


def check_params(msg: Params, ranges: Mapping[str, tuple[float, float]]) -> None:
    """Reject a :class:`Params` whose names are not in ``ranges`` or whose values fall outside."""
    for name, value in msg.values.items():
        if name not in ranges:
            raise MessageRejected("params", f"unknown parameter {name!r}")
        lo, hi = ranges[name]
        if not lo <= value <= hi:
            raise MessageRejected("params", f"{name}={value} outside [{lo}, {hi}]")


def decode(kind: str, payload: bytes, *, expect_robot: int | None = None,
           param_ranges: Mapping[str, tuple[float, float]] | None = None) -> Any:
    """Decode and validate one message of ``kind`` or raise :class:`MessageRejected`.

    ``expect_robot``: the robot id of the topic it came on (a message for another robot is
    rejected; an e-stop for robot 0 = both passes). ``param_ranges``: allowed (lo, hi) per
    parameter name for ``params`` messages (None: names not checked).
    """
    dec = _DECODERS.get(kind)
    if dec is None:
        raise MessageRejected("kind", f"unknown kind {kind!r}")
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise MessageRejected("size", f"{len(payload)} bytes > {MAX_PAYLOAD_BYTES}")
    try:
        version = _VERSION.decode(payload).v
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise MessageRejected("decode", str(exc)) from None
    if version != SCHEMA_VERSION:
        raise MessageRejected("version", f"v={version!r}, expected {SCHEMA_VERSION}")
    try:
        msg = dec.decode(payload)
    except msgspec.ValidationError as exc:
        try:
            nonfinite = _has_nonfinite(msgspec.msgpack.decode(payload))
        except Exception:      # noqa: BLE001 - only classifies an already rejected payload
            nonfinite = False
        raise MessageRejected("nonfinite" if nonfinite else "invalid", str(exc)) from None
    except msgspec.DecodeError as exc:
        raise MessageRejected("decode", str(exc)) from None
    _check_rules(msg, expect_robot)
    if param_ranges is not None and isinstance(msg, Params):
        check_params(msg, param_ranges)
    return msg


def encode(msg: msgspec.Struct) -> bytes:
    """Encode as msgpack after checking the result decodes and validates (else MessageRejected)."""
    kind = kind_of(msg)
    try:
        data = _ENCODER.encode(msg)
    except (TypeError, OverflowError, msgspec.EncodeError) as exc:
        raise MessageRejected("invalid", f"cannot encode: {exc}") from None
    decode(kind, data)
    return data


def json_schema(kind: str) -> dict[str, Any]:
    """The JSON Schema of one message kind (for the recorder's MCAP channels)."""
    if kind not in KINDS:
        raise MessageRejected("kind", f"unknown kind {kind!r}")
    return msgspec.json.schema(KINDS[kind])
