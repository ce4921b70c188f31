"""The server's messages to everyone: its health (:class:`ServerStatus`) and the controller's
per-tick diagnostics (:class:`Diag`, one :class:`RobotDiag` per robot).
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from robots.wire.fields import (
    MAX_FOOTSTEPS,
    STRUCT_OPTS,
    XY,
    Angle,
    Count,
    Duration,
    Force,
    Message,
    Meters,
    Name,
    ParamValues,
    RobotId,
    SafetyName,
    Seq,
    Speed,
    Stamp,
    Text,
    Unit,
)
from robots.wire.robot_messages import Footstep

MAX_PREVIEW = 128                  # predicted trajectories are decimated to at most this many points
ServerState = Literal["STARTING", "RUNNING", "HALTED", "ESTOP"]


class LinkInfo(msgspec.Struct, **STRUCT_OPTS):
    """The server's view of one robot link."""
    robot: RobotId
    alive: bool
    state_age_s: Duration
    last_seq: int = -1
    safety: SafetyName | None = None
    rejected: Count = 0


class ServerStatus(Message, **STRUCT_OPTS):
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


class RobotDiag(msgspec.Struct, **STRUCT_OPTS):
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


class Diag(Message, **STRUCT_OPTS):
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
    params: ParamValues = {}
    goal_pose: tuple[Meters, Meters, Angle] | None = None
    goal_velocity: tuple[Speed, Speed, Speed] | None = None
    # the velocity the planner plans (vx m/s, vy m/s, wz rad/s, pair frame) and whether the
    # command asked for more than its step limits allow (then it was scaled down)
    planned_velocity: tuple[Speed, Speed, Speed] | None = None
    command_clipped: bool = False
    # the goal pose is reached: the plan stands at it and the measured pose needs no more
    # correction (PairController.goal_reached)
    goal_reached: bool = False
    # the goal was closed out of corrections still off by (m, rad), measured; None otherwise
    # (PairController.goal_missed_by)
    goal_missed_by: tuple[Meters, Angle] | None = None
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
