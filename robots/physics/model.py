r"""The pair as a MuJoCo model: two copies of our URDF, the floor, the table and the grasp.

Built with ``mujoco.MjSpec`` from ``assets/nao/nao.urdf`` (written by ``robots.nao_urdf``): the
published masses, CoMs and joint limits come in unchanged; the URDF's ``RHipYawPitch`` mimic
becomes MuJoCo's joint equality (one motor). Added here:

- a free joint on each torso, placed on the kinematic simulator's standing posture
  (``robots.sim.SimPair``: CoM at z_c, hands on the table, both soles flat);
- position servos (25 channels in LoLA order: one actuator per joint, the arms' ten joints
  through tendons, below) with NAO-like gains and torque limits, and the motors' reflected
  rotor inertia as joint armature (:data:`MOTORS`); a servo's position target is its
  activation, an integrator whose control is the target's rate (MuJoCo moves a timed target
  on between two robot cycles; ``robots.physics.pair``);
- foot–floor contact: a sole box per foot, x ∈ [−0.047, 0.110], y ∈ [−0.038, 0.050] in the
  ankle frame (docs/nao-facts.md), Coulomb friction ``friction``; a torso box touches the floor
  only when a robot has fallen; nothing else collides;
- the table: a free body of mass m0 (its CoM ``load_x_on_table_m`` from the centre towards
  robot 2, which sets the load shares by the lever rule), ``object_length_m`` ×
  ``object_width_m`` × 2 cm;
- the grasp: the arm compliance of eq. 1 sits in the arms' joints (Fig. 15's joint-level
  scheme, :mod:`robots.physics.arms`): each arm's five joints are driven through a joint
  stiffness matrix that makes the hand yield K_i/2 along the torso's x and y (the two hands in
  parallel: K_i, ``RobotParams.stiffness_x/y_n_per_m``) and as stiffly as the servos
  vertically; each hand is tied rigidly to the table by a ``connect`` equality (position:
  the wrists free, so four hands do not over-constrain the table's rotation). The encoders see
  the hands yield, so eq. 21–24 measure Δ from them as on the NAO.

Motor figures (:data:`MOTORS`) are ESTIMATES, not sourced: docs/nao-facts.md has
no motor or torque data. Legs: a stall torque of 68 mN m and an 8300 rpm no-load speed for the
H25 leg motor with reductions 201.3 (hip yaw-pitch, hip roll, ankle roll) and 130.85 (hip,
knee, ankle pitch) are recalled from Aldebaran's motor table, not checked against it; they are
consistent with docs/nao-facts.md's 4.16 and 6.40 rad/s velocity limits (8300 rpm / 201.3 = 4.3 rad/s,
/ 130.85 = 6.6 rad/s), and give peak joint torques of 13.7 and 8.9 N m. Arms and head: 1.5 N m
(wrists, hands 0.4 N m), our guess for the smaller motors. Armature: an assumed 1.3 g cm² rotor
times the reduction squared. Gains (also estimates: the motor boards' position-loop gains are
not published): NAO's motor boards run a position loop whose torque saturates at stiffness ×
the peak torque; we take full torque at 1/30 rad (1.9°) of error in the legs (``kp = 30
τ_max``: 411 / 267 N m/rad at the hip roll / knee) and at 1/15 rad (3.8°) in the arms and
head. (The legs' gain sets how far the stance leg yields under the body's weight, which
changes between double and single support: at 15 τ_max each CoM sways ±2.5 mm about its
reference at the step frequency and the pair's Δ with it, and a slip takes 1.8 s to settle
within 5 mm, 2.5× the kinematic simulator's; at 30 τ_max 1.2 s; docs/physics.md, *Rigid-body
physics*.) Damping on the velocity error, k_v (q̇* − q̇), the target's velocity q̇* taken from
consecutive targets (an actuator per joint adds k_v q̇* to the position actuator's
kp (q* − q) − k_v q̇), k_v at MuJoCo's ``dampratio`` 1.5 of the joint's inertia in the
free-floating zero pose. The joint's total actuator torque is limited (``actfrcrange``) to
stiffness × the peak torque: a command's stiffness 0..1 scales it, as on the robot. (With
damping on q̇ alone the servos lag a moving target; critically damped at the zero pose the
stance legs, moving ≈ 10× that inertia, ring at ≈ 4 Hz, and the contact ZMP with them.)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import mujoco
import numpy as np

from controller.params import PairParams, check_ranges
from robots.nao_joints import JOINT_VEL_LIMITS_RAD_S, LOLA_JOINTS
from robots.nao_model import URDF_PATH
from robots.physics.arms import ArmServo, arm_indices, arm_servo, servo_map
from robots.physics.world_bodies import add_obstacles

ROBOTS = ("r1_", "r2_")
SIDES = ("l", "r")
FOOT_BOX_M = ((-0.047, 0.110), (-0.038, 0.050))      # left sole x, y range in the ankle frame
FOOT_HEIGHT_M = 0.04519
SOLE_THICKNESS_M = 0.01
TABLE_THICKNESS_M = 0.02
FINGER_MASS_KG = 0.001     # the URDF's l/r_fingers have no inertial; MuJoCo needs one to move

# joint name suffix → (peak torque N m, armature kg m²); see the module docstring
MOTORS: dict[str, tuple[float, float]] = {
    "HipYawPitch": (13.7, 0.0053), "HipRoll": (13.7, 0.0053), "AnkleRoll": (13.7, 0.0053),
    "HipPitch": (8.9, 0.0022), "KneePitch": (8.9, 0.0022), "AnklePitch": (8.9, 0.0022),
    "ShoulderPitch": (1.5, 0.0005), "ShoulderRoll": (1.5, 0.0005), "ElbowYaw": (1.5, 0.0005),
    "ElbowRoll": (1.5, 0.0005), "HeadYaw": (1.5, 0.0005), "HeadPitch": (1.5, 0.0005),
    "WristYaw": (0.4, 0.0001), "Hand": (0.4, 0.0001),
}
FULL_TORQUE_ERROR_RAD = 1.0 / 15.0        # arms, head: a servo's full torque at this error
LEG_FULL_TORQUE_ERROR_RAD = 1.0 / 30.0    # legs


def motor(joint: str) -> tuple[float, float]:
    """(peak torque N m, armature kg m²) of a LoLA joint."""
    for suffix, value in MOTORS.items():
        if joint.endswith(suffix):
            return value
    raise ValueError(f"no motor for joint {joint!r}")


@dataclass(frozen=True)
class PhysicsParams:
    """The physics pair. ``pair``: masses of the model (m0), stiffnesses K_i, table size;
    ``timestep_s``: MuJoCo's step; ``friction``: foot–floor Coulomb coefficient;
    ``kp_scale`` /
    ``leg_kp_scale`` / ``torque_scale``: multiply every gain / the leg gains / the peak
    torques (1 = NAO-like; the tests' wrong gain and weak motors); ``damp_ratio``: the servos'
    damping (MuJoCo's ``dampratio`` at the zero pose); ``load_x_on_table_m``: the table's CoM
    from its centre towards robot 2."""

    pair: PairParams = field(default_factory=lambda: _nao_pair())
    timestep_s: float = 1.0 / 540.0
    friction: float = 1.0
    kp_scale: float = 1.0
    leg_kp_scale: float = 1.0
    torque_scale: float = 1.0
    damp_ratio: float = 1.5
    load_x_on_table_m: float = 0.0
    # static obstacles on the floor: convex polygons ((x, y), …) in m (robots.physics.world_bodies)
    obstacles: tuple[tuple[tuple[float, float], ...], ...] = ()

    def __post_init__(self) -> None:
        check_ranges(self, {"timestep_s": (1e-4, 0.01, False), "friction": (0.05, 5.0, False),
                         "kp_scale": (1e-3, 100.0, False), "leg_kp_scale": (1e-3, 100.0, False),
                         "torque_scale": (1e-3, 100.0, False),
                         "damp_ratio": (0.0, 100.0, False),
                         "load_x_on_table_m": (-1.0, 1.0, False)})


def _nao_pair() -> PairParams:
    from robots.nao_pair import nao_pair
    return nao_pair()


@dataclass(frozen=True)
class StartPose:
    """The standing posture both robots start from (world frame): torso poses (2, 4, 4),
    joint angles (2, 25) LoLA order, the table centre (3,)."""
    torso_in_world: np.ndarray
    joints_rad: np.ndarray
    table_xyz_m: np.ndarray


@lru_cache(maxsize=4)
def start_pose(pair: PairParams) -> StartPose:
    """The kinematic simulator's initial posture for ``pair`` (its IK: CoM at the posture's
    height, feet flat, hands on the table's short edges)."""
    from robots.sim import SimPair, SimParams
    snap = SimPair(SimParams(pair=pair)).state()
    return StartPose(np.stack([r.torso_in_world for r in snap.robots]),
                     np.stack([r.joint_angles_rad for r in snap.robots]),
                     snap.object_in_world[:3, 3].copy())


def _quat(rot: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).ravel())
    return q


def _robot_spec(params: PhysicsParams, robot: int, q0: np.ndarray) -> mujoco.MjSpec:
    """One NAO from the URDF with actuators and feet (not yet placed)."""
    spec = mujoco.MjSpec.from_file(str(URDF_PATH))
    spec.compiler.fusestatic = False
    spec.compiler.discardvisual = True
    for side in SIDES:
        fingers = spec.body(f"{side}_fingers")
        fingers.mass, fingers.inertia = FINGER_MASS_KG, [1e-7, 1e-7, 1e-7]
        fingers.explicitinertial = True
    torso = spec.body("torso")
    torso.add_freejoint(name="root")
    torso.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.07, 0.08], pos=[0, 0, 0.03],
                   contype=2, conaffinity=1, friction=[params.friction, 0.005, 0.0001],
                   group=1, rgba=[0.8, 0.8, 0.8, 0.3], density=0.0)
    torso.add_site(name="imu")
    for side, sgn in zip(SIDES, (1.0, -1.0)):
        ankle = spec.body(f"{side}_ankle")
        (x0, x1), (y0, y1) = FOOT_BOX_M
        ys = (y0, y1) if sgn > 0 else (-y1, -y0)
        ankle.add_geom(name=f"{side}_sole", type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[(x1 - x0) / 2, (ys[1] - ys[0]) / 2, SOLE_THICKNESS_M / 2],
                       pos=[(x0 + x1) / 2, (ys[0] + ys[1]) / 2,
                            -FOOT_HEIGHT_M + SOLE_THICKNESS_M / 2],
                       contype=2, conaffinity=1, friction=[params.friction, 0.005, 0.0001],
                       density=0.0, rgba=[0.3, 0.3, 0.3, 1.0])
        ankle.add_site(name=f"{side}_sole_site", pos=[0, 0, -FOOT_HEIGHT_M])
    lo = _joint_limits(spec)
    servos = arm_servos(params, robot, q0)
    in_arm = {int(j) for sv in servos for j in sv.joints}
    for n, name in enumerate(LOLA_JOINTS):
        tau = motor(name)[0] * params.torque_scale
        j = spec.joint(name)
        j.armature = motor(name)[1]
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE  # all actuators together: the motor
        j.actfrcrange = [-tau, tau]
        if n in in_arm:
            continue
        _add_servo(spec, name, name, mujoco.mjtTrn.mjTRN_JOINT, _kp(params, name),
                   params.damp_ratio, lo[name])
    for side, sv in zip(SIDES, servos):                # the arms: tendons along K_q's axes
        for k in range(len(sv.joints)):
            tendon = spec.add_tendon(name=f"{side}_arm{k}")
            for j, coef in zip(sv.joints, sv.directions[:, k]):
                tendon.wrap_joint(LOLA_JOINTS[j], float(coef))
            _add_servo(spec, f"{side}_arm{k}", tendon.name, mujoco.mjtTrn.mjTRN_TENDON,
                       float(sv.gains[k]), params.damp_ratio, None)
    spec.joint("RHipYawPitch").armature = 0.0          # one motor, carried by the left joint
    return spec


def _joint_limits(spec: mujoco.MjSpec) -> dict[str, tuple[float, float]]:
    return {j.name: (float(j.range[0]), float(j.range[1])) for j in spec.joints
            if j.type == mujoco.mjtJoint.mjJNT_HINGE}


def _kp(params: PhysicsParams, name: str) -> float:
    """The position gain (N m/rad) of joint ``name``'s servo: full torque at
    :data:`FULL_TORQUE_ERROR_RAD` (legs: :data:`LEG_FULL_TORQUE_ERROR_RAD`)."""
    leg = any(name.endswith(s) for s in ("HipYawPitch", "HipRoll", "HipPitch", "KneePitch",
                                         "AnklePitch", "AnkleRoll"))
    if leg:
        return (motor(name)[0] * params.torque_scale / LEG_FULL_TORQUE_ERROR_RAD
                * params.kp_scale * params.leg_kp_scale)
    return motor(name)[0] * params.torque_scale / FULL_TORQUE_ERROR_RAD * params.kp_scale


def arm_servos(params: PhysicsParams, robot: int, q0: np.ndarray) -> list[ArmServo]:
    """Robot ``robot``'s (0/1) left and right arm stiffness matrices at the posture ``q0``."""
    r = params.pair.robots[robot]
    out = []
    for side in SIDES:
        idx = [LOLA_JOINTS[j] for j in arm_indices(side)]
        out.append(arm_servo(q0, side, np.array([_kp(params, n) for n in idx]),
                             (0.5 * r.stiffness_x_n_per_m, 0.5 * r.stiffness_y_n_per_m)))
    return out


def _add_servo(spec: mujoco.MjSpec, name: str, target: str, trn: mujoco.mjtTrn, kp: float,
               damp_ratio: float, actrange: tuple[float, float] | None) -> None:
    """A position servo on ``target`` (a joint or a tendon) and its velocity feedforward. The
    servo's position target is its activation, which moves at the rate its control sets (an
    integrator, within ``actrange``): MuJoCo moves a target on between two robot cycles."""
    a = spec.add_actuator(name=name, target=target, trntype=trn)
    a.set_to_position(kp=kp, dampratio=damp_ratio)
    a.dyntype = mujoco.mjtDyn.mjDYN_INTEGRATOR
    if actrange is not None:
        a.actrange = list(actrange)
        a.actlimited = mujoco.mjtLimited.mjLIMITED_TRUE
    ff = spec.add_actuator(name=name + "_ff", target=target, trntype=trn)
    ff.set_to_motor()                                 # k_v × the target's velocity


def build_spec(params: PhysicsParams, pose: StartPose) -> mujoco.MjSpec:
    """The world: floor, both robots at ``pose``, the table, the grasp equalities."""
    pair = params.pair
    world = mujoco.MjSpec()
    world.modelname = "tandem_pair"
    world.option.timestep = params.timestep_s
    world.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    world.option.jacobian = mujoco.mjtJacobian.mjJAC_DENSE     # 70 DoF: cheaper than sparse here
    world.compiler.autolimits = True
    world.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05],
                             contype=1, conaffinity=2, friction=[params.friction, 0.005, 0.0001],
                             rgba=[0.7, 0.7, 0.7, 1.0])
    world.worldbody.add_light(pos=[0.4, 0, 3.0], dir=[0, 0, -1])
    for i, prefix in enumerate(ROBOTS):
        t = pose.torso_in_world[i]
        frame = world.worldbody.add_frame(pos=t[:3, 3], quat=_quat(t[:3, :3]))
        world.attach(_robot_spec(params, i, pose.joints_rad[i]), prefix=prefix, frame=frame)
    table = world.worldbody.add_body(name="table", pos=pose.table_xyz_m)
    table.add_freejoint(name="table_root")
    length, width, m0 = pair.object_length_m, pair.object_width_m, pair.load_mass_kg
    table.add_geom(name="table_top", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[length / 2, width / 2, TABLE_THICKNESS_M / 2], contype=2,
                   conaffinity=1, density=0.0, rgba=[0.6, 0.43, 0.27, 1.0])
    table.mass = m0
    table.ipos = [params.load_x_on_table_m, 0.0, 0.0]
    table.inertia = [table.mass / 12.0 * (width ** 2 + TABLE_THICKNESS_M ** 2),
                     table.mass / 12.0 * (length ** 2 + TABLE_THICKNESS_M ** 2),
                     table.mass / 12.0 * (length ** 2 + width ** 2)]
    table.explicitinertial = True
    for prefix in ROBOTS:             # the grasp: each hand held on the table where it is
        for side in SIDES:
            world.add_equality(name=f"{prefix}{side}_grasp", type=mujoco.mjtEq.mjEQ_CONNECT,
                               objtype=mujoco.mjtObj.mjOBJ_BODY, name1=f"{prefix}{side}_hand",
                               name2="table", data=np.zeros(12))
    return world


@dataclass
class PairModel:
    """The compiled model and the indices the pair reads and writes."""

    model: mujoco.MjModel
    pose: StartPose
    qpos0: np.ndarray
    qpos_adr: np.ndarray        # (2, 25) qpos address of each LoLA joint
    dof_adr: np.ndarray         # (2, 25)
    act: np.ndarray             # (2, 25) actuator id of each channel (arms: the tendons)
    act_adr: np.ndarray         # (2, 25) its activation's address (the position target)
    ff_act: np.ndarray          # (2, 25) the servos' velocity feedforward (torque actuators)
    servo_map: np.ndarray       # (2, 25, 25) channel targets = servo_map @ joint targets
    jnt_range: np.ndarray       # (2, 25, 2) joint limits, rad
    arms: tuple                 # per robot: (left, right) ArmServo (the arms' compliance)
    jnt: np.ndarray             # (2, 25) joint ids
    tau_max: np.ndarray         # (25,) N m
    vel_max: np.ndarray         # (25,) rad/s
    root_qpos: np.ndarray       # (2,) qpos address of each robot's free joint
    root_body: np.ndarray       # (2,) torso body ids
    sole_geom: np.ndarray       # (2, 2) robot, side (left, right)
    sole_site: np.ndarray       # (2, 2)
    table_body: int
    table_qpos: int
    floor_geom: int


def build(params: PhysicsParams = PhysicsParams()) -> PairModel:
    """Compile the pair and place it on the start posture (``qpos0`` is that posture)."""
    pose = start_pose(params.pair)
    spec = build_spec(params, pose)
    add_obstacles(spec, params.obstacles)
    model = spec.compile()
    # the shared hip yaw-pitch motor: a stiff coupling (MuJoCo's default 20 ms is a spring)
    joint_eq = model.eq_type == mujoco.mjtEq.mjEQ_JOINT
    model.eq_solref[joint_eq] = (4.0 * params.timestep_s, 1.0)
    name = lambda kind, n: mujoco.mj_name2id(model, kind, n)   # noqa: E731
    J, B, G, S, A = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM,
                     mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_ACTUATOR)
    jid = np.array([[name(J, p + n) for n in LOLA_JOINTS] for p in ROBOTS])
    arms = [tuple(arm_servos(params, i, pose.joints_rad[i])) for i in (0, 1)]
    channels = list(LOLA_JOINTS)                 # the arm joints' channels: their tendons
    for side in SIDES:
        for k, j in enumerate(arm_indices(side)):
            channels[j] = f"{side}_arm{k}"
    act = np.array([[name(A, p + c) for c in channels] for p in ROBOTS])
    pm = PairModel(
        model=model, pose=pose, qpos0=model.qpos0.copy(),
        qpos_adr=model.jnt_qposadr[jid], dof_adr=model.jnt_dofadr[jid],
        act=act, act_adr=model.actuator_actadr[act],
        ff_act=np.array([[name(A, p + c + "_ff") for c in channels] for p in ROBOTS]),
        servo_map=np.stack([servo_map(arms[i]) for i in (0, 1)]), arms=tuple(arms),
        jnt_range=model.jnt_range[jid].copy(),
        jnt=jid,
        tau_max=np.array([motor(n)[0] for n in LOLA_JOINTS]) * params.torque_scale,
        vel_max=np.array(JOINT_VEL_LIMITS_RAD_S),
        root_qpos=np.array([model.jnt_qposadr[name(J, p + "root")] for p in ROBOTS]),
        root_body=np.array([name(B, p + "torso") for p in ROBOTS]),
        sole_geom=np.array([[name(G, f"{p}{s}_sole") for s in SIDES] for p in ROBOTS]),
        sole_site=np.array([[name(S, f"{p}{s}_sole_site") for s in SIDES] for p in ROBOTS]),
        table_body=name(B, "table"), table_qpos=int(model.jnt_qposadr[name(J, "table_root")]),
        floor_geom=name(G, "floor"))
    return pm
