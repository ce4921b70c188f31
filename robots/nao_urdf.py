"""Write Tandem's own NAO H25 URDF and simple visual meshes from the published facts.

Run ``python -m robots.nao_urdf [--accent R G B A] [--out DIR]``. Numbers come from
``docs/nao-facts.md`` (link offsets in m, masses in kg, CoMs in m in the
link's joint frame); joint limits come from ``robots.nao_joints``. Geometry is our own (trimesh boxes,
capsules, spheres), each mesh expressed in its link frame. Left side is given; the right
side mirrors y. ``RHipYawPitch`` is a URDF mimic of ``LHipYawPitch`` (one motor).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from robots.nao_joints import JOINT_BY_NAME, MIMICKED_JOINT

if TYPE_CHECKING:  # trimesh (0.3-1 s to import) is imported where meshes are made: the IK
    import trimesh  # reads this module's link offsets at every start-up

ASSET_DIR = Path(__file__).resolve().parents[1] / "assets" / "nao"

# Link offsets (m), docs/nao-facts.md.
NECK_OFFSET_Z = 0.1265
SHOULDER_OFFSET_Y = 0.098
SHOULDER_OFFSET_Z = 0.100
UPPER_ARM_LENGTH = 0.105
ELBOW_OFFSET_Y = 0.015
LOWER_ARM_LENGTH = 0.05595
HAND_OFFSET_X = 0.05775
HAND_OFFSET_Z = 0.01231
HIP_OFFSET_Z = 0.085
HIP_OFFSET_Y = 0.050
THIGH_LENGTH = 0.100
TIBIA_LENGTH = 0.1029
FOOT_HEIGHT = 0.04519
SQRT_HALF = float(np.sqrt(0.5))

# link: (mass kg, CoM (x, y, z) m, inertia box size (x, y, z) m); left side.
MASS_TABLE: dict[str, tuple[float, tuple[float, float, float], tuple[float, float, float]]] = {
    "torso": (1.04956, (-0.00413, 0.0, 0.04342), (0.10, 0.15, 0.20)),
    "Neck": (0.07842, (0.0, 0.0, -0.02742), (0.03, 0.03, 0.05)),
    "Head": (0.60533, (-0.00112, 0.0, 0.05258), (0.11, 0.13, 0.12)),
    "Shoulder": (0.09304, (-0.00165, -0.02663, 0.00014), (0.04, 0.05, 0.04)),
    "Bicep": (0.15777, (0.02455, 0.00563, 0.0033), (0.11, 0.05, 0.05)),
    "Elbow": (0.06483, (-0.02744, 0.0, -0.00014), (0.05, 0.04, 0.04)),
    "ForeArm": (0.07761, (0.02556, 0.00281, 0.00076), (0.06, 0.04, 0.04)),
    "wrist": (0.18533, (0.03434, -0.00088, 0.00308), (0.08, 0.04, 0.05)),
    "Pelvis": (0.06981, (-0.00781, -0.01114, 0.02661), (0.05, 0.05, 0.05)),
    "Hip": (0.14053, (-0.01549, 0.00029, -0.00515), (0.06, 0.05, 0.05)),
    "Thigh": (0.38968, (0.00138, 0.00221, -0.05373), (0.07, 0.07, 0.12)),
    "Tibia": (0.30142, (0.00453, 0.00225, -0.04936), (0.06, 0.06, 0.11)),
    "AnklePitch": (0.13416, (0.00045, 0.00029, 0.00685), (0.05, 0.05, 0.05)),
    "ankle": (0.17184, (0.02542, 0.0033, -0.03239), (0.157, 0.088, 0.05)),
}


@dataclass(frozen=True)
class JointSpec:
    """One URDF joint; ``xyz`` in m in the parent link frame, limits in rad, rad/s."""

    name: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    axis: tuple[float, float, float] | None  # None: fixed joint
    lower: float = 0.0
    upper: float = 0.0
    velocity: float = 0.0
    mimic: str | None = None


def _motor(name: str, parent: str, child: str, xyz: tuple[float, float, float],
           axis: tuple[float, float, float], mimic: str | None = None) -> JointSpec:
    """A revolute joint whose limits are the motor's in ``robots.nao_joints`` (a mimic joint
    takes the limits of the joint it follows)."""
    j = JOINT_BY_NAME[mimic or name]
    return JointSpec(name, parent, child, xyz, axis, j.lower, j.upper, j.velocity, mimic)


def _arm(side: str) -> list[JointSpec]:
    s, p = (1.0, "L") if side == "L" else (-1.0, "R")
    lo = side.lower()
    return [
        _motor(f"{p}ShoulderPitch", "torso", f"{p}Shoulder", (0, s * SHOULDER_OFFSET_Y, SHOULDER_OFFSET_Z),
               (0, 1, 0)),
        _motor(f"{p}ShoulderRoll", f"{p}Shoulder", f"{p}Bicep", (0, 0, 0), (0, 0, 1)),
        _motor(f"{p}ElbowYaw", f"{p}Bicep", f"{p}Elbow", (UPPER_ARM_LENGTH, s * ELBOW_OFFSET_Y, 0), (1, 0, 0)),
        _motor(f"{p}ElbowRoll", f"{p}Elbow", f"{p}ForeArm", (0, 0, 0), (0, 0, 1)),
        _motor(f"{p}WristYaw", f"{p}ForeArm", f"{lo}_wrist", (LOWER_ARM_LENGTH, 0, 0), (1, 0, 0)),
        _motor(f"{p}Hand", f"{lo}_wrist", f"{lo}_fingers", (0, 0, 0), (1, 0, 0)),
        JointSpec(f"{lo}_hand_fixed", f"{lo}_wrist", f"{lo}_hand", (HAND_OFFSET_X, 0, -HAND_OFFSET_Z), None),
    ]


def _leg(side: str) -> list[JointSpec]:
    s, p = (1.0, "L") if side == "L" else (-1.0, "R")
    lo = side.lower()
    return [
        _motor(f"{p}HipYawPitch", "torso", f"{p}Pelvis", (0, s * HIP_OFFSET_Y, -HIP_OFFSET_Z),
               (0, SQRT_HALF, -s * SQRT_HALF), mimic=None if side == "L" else MIMICKED_JOINT),
        _motor(f"{p}HipRoll", f"{p}Pelvis", f"{p}Hip", (0, 0, 0), (1, 0, 0)),
        _motor(f"{p}HipPitch", f"{p}Hip", f"{p}Thigh", (0, 0, 0), (0, 1, 0)),
        _motor(f"{p}KneePitch", f"{p}Thigh", f"{p}Tibia", (0, 0, -THIGH_LENGTH), (0, 1, 0)),
        _motor(f"{p}AnklePitch", f"{p}Tibia", f"{p}AnklePitch", (0, 0, -TIBIA_LENGTH), (0, 1, 0)),
        _motor(f"{p}AnkleRoll", f"{p}AnklePitch", f"{lo}_ankle", (0, 0, 0), (1, 0, 0)),
        JointSpec(f"{lo}_sole_fixed", f"{lo}_ankle", f"{lo}_sole", (0, 0, -FOOT_HEIGHT), None),
    ]


def joint_specs() -> list[JointSpec]:
    """All joints, parents before children (head, arms, legs; left before right)."""
    head = [
        _motor("HeadYaw", "torso", "Neck", (0, 0, NECK_OFFSET_Z), (0, 0, 1)),
        _motor("HeadPitch", "Neck", "Head", (0, 0, 0), (0, 1, 0)),
    ]
    return head + _arm("L") + _arm("R") + _leg("L") + _leg("R")


def _table_key(link: str) -> str | None:
    """Mass-table key of a link name (``LThigh`` -> ``Thigh``, ``r_wrist`` -> ``wrist``)."""
    if link in MASS_TABLE:
        return link
    for prefix in ("L", "R", "l_", "r_"):
        if link.startswith(prefix) and link[len(prefix):] in MASS_TABLE:
            return link[len(prefix):]
    return None


def link_inertial(link: str) -> tuple[float, np.ndarray, np.ndarray] | None:
    """(mass kg, CoM m, 3x3 inertia kg m^2 about the CoM) of a link, right side mirrored."""
    key = _table_key(link)
    if key is None:
        return None
    mass, com, box = MASS_TABLE[key]
    c = np.array(com, dtype=float)
    if link.startswith(("R", "r_")):
        c[1] = -c[1]
    bx, by, bz = box
    inertia = mass / 12.0 * np.diag([by**2 + bz**2, bx**2 + bz**2, bx**2 + by**2])
    return mass, c, inertia


def _capsule(p0: tuple[float, float, float], p1: tuple[float, float, float], r: float) -> trimesh.Trimesh:
    import trimesh
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    length = float(np.linalg.norm(b - a))
    mesh = trimesh.creation.capsule(height=length, radius=r, count=[10, 10])
    direction = (b - a) / length
    mesh.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], direction))
    mesh.apply_translation((a + b) / 2.0)
    return mesh


def _box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> trimesh.Trimesh:
    import trimesh
    lo_, hi_ = np.asarray(lo, float), np.asarray(hi, float)
    mesh = trimesh.creation.box(extents=hi_ - lo_)
    mesh.apply_translation((lo_ + hi_) / 2.0)
    return mesh


def _sphere(center: tuple[float, float, float], r: float, scale=(1.0, 1.0, 1.0)) -> trimesh.Trimesh:
    import trimesh
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=r)
    mesh.apply_scale(scale)
    mesh.apply_translation(center)
    return mesh


def left_shapes() -> dict[str, tuple[trimesh.Trimesh, bool]]:
    """Visual mesh (in the link frame) and whether it takes the accent colour, per link key."""
    import trimesh
    u, lf, t = UPPER_ARM_LENGTH, LOWER_ARM_LENGTH, THIGH_LENGTH
    torso = trimesh.util.concatenate([
        _box((-0.045, -0.07, -0.05), (0.05, 0.07, 0.11)),
        _box((-0.04, -0.065, -0.085), (0.04, 0.065, -0.05)),
        _capsule((0, -0.075, SHOULDER_OFFSET_Z), (0, 0.075, SHOULDER_OFFSET_Z), 0.02),
    ])
    foot = trimesh.util.concatenate([
        _box((-0.047, -0.038, -FOOT_HEIGHT), (0.110, 0.050, -FOOT_HEIGHT + 0.02)),
        _box((-0.03, -0.025, -FOOT_HEIGHT + 0.02), (0.04, 0.03, -0.005)),
    ])
    hand = trimesh.util.concatenate([
        _box((0.0, -0.018, -0.028), (0.05, 0.018, 0.012)),
        _capsule((0.05, 0.0, -HAND_OFFSET_Z), (HAND_OFFSET_X + 0.01, 0.0, -HAND_OFFSET_Z), 0.012),
    ])
    return {
        "torso": (torso, True),
        "Neck": (_capsule((0, 0, -0.02), (0, 0, 0.0), 0.015), False),
        "Head": (_sphere((0.0, 0.0, 0.06), 0.06, (0.95, 1.1, 1.0)), True),
        "Shoulder": (_sphere((0, 0, 0), 0.026), False),
        "Bicep": (_capsule((0.0, 0.0, 0.0), (u, ELBOW_OFFSET_Y, 0.0), 0.024), True),
        "Elbow": (_sphere((0, 0, 0), 0.02), False),
        "ForeArm": (_capsule((0.0, 0.0, 0.0), (lf, 0.0, 0.0), 0.02), True),
        "wrist": (hand, False),
        "Pelvis": (_sphere((0, 0, 0), 0.022), False),
        "Thigh": (_capsule((0, 0, 0), (0, 0, -t), 0.034), True),
        "Tibia": (_capsule((0, 0, 0), (0, 0, -TIBIA_LENGTH), 0.03), True),
        "AnklePitch": (_sphere((0, 0, 0), 0.022), False),
        "ankle": (foot, True),
    }


def _link_names() -> list[str]:
    return ["torso"] + [j.child for j in joint_specs()]


def write_meshes(out_dir: Path = ASSET_DIR) -> dict[str, str]:
    """Write one binary STL per link that has geometry; returns link -> relative mesh path."""
    (out_dir / "meshes").mkdir(parents=True, exist_ok=True)
    shapes = left_shapes()
    paths: dict[str, str] = {}
    for link in _link_names():
        key = _table_key(link)
        if key not in shapes:
            continue
        mesh = shapes[key][0].copy()
        if link.startswith(("R", "r_")):
            mesh.apply_transform(np.diag([1.0, -1.0, 1.0, 1.0]))
            if mesh.volume < 0:
                mesh.invert()
        rel = f"meshes/{link}.stl"
        mesh.export(out_dir / rel)
        paths[link] = rel
    return paths


def _fmt(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in v)


def build_urdf(meshes: dict[str, str], accent_rgba=(0.15, 0.35, 0.85, 1.0),
               body_rgba=(0.92, 0.92, 0.90, 1.0), name: str = "nao") -> str:
    """URDF text; ``accent_rgba`` colours the shell parts (one colour per robot)."""
    shapes = left_shapes()
    out = [f'<?xml version="1.0"?>\n<robot name="{name}">',
           f'  <material name="accent"><color rgba="{_fmt(accent_rgba)}"/></material>',
           f'  <material name="body"><color rgba="{_fmt(body_rgba)}"/></material>']
    for link in _link_names():
        out.append(f'  <link name="{link}">')
        inertial = link_inertial(link)
        if inertial is not None:
            m, c, inertia = inertial
            out.append(f'    <inertial><origin xyz="{_fmt(c)}" rpy="0 0 0"/><mass value="{m:.6g}"/>'
                       f'<inertia ixx="{inertia[0, 0]:.6g}" ixy="0" ixz="0" iyy="{inertia[1, 1]:.6g}"'
                       f' iyz="0" izz="{inertia[2, 2]:.6g}"/></inertial>')
        if link in meshes:
            material = "accent" if shapes[_table_key(link)][1] else "body"
            out.append(f'    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><mesh filename="{meshes[link]}"/>'
                       f'</geometry><material name="{material}"/></visual>')
        out.append("  </link>")
    for j in joint_specs():
        kind = "fixed" if j.axis is None else "revolute"
        out.append(f'  <joint name="{j.name}" type="{kind}"><parent link="{j.parent}"/><child link="{j.child}"/>'
                   f'<origin xyz="{_fmt(j.xyz)}" rpy="0 0 0"/>')
        if j.axis is not None:
            out.append(f'    <axis xyz="{_fmt(j.axis)}"/><limit lower="{j.lower}" upper="{j.upper}"'
                       f' velocity="{j.velocity}" effort="1.5"/>')
        if j.mimic is not None:
            out.append(f'    <mimic joint="{j.mimic}" multiplier="1" offset="0"/>')
        out.append("  </joint>")
    out.append("</robot>\n")
    return "\n".join(out)


def write_urdf(out_dir: Path = ASSET_DIR, accent_rgba=(0.15, 0.35, 0.85, 1.0), name: str = "nao") -> Path:
    """Write ``out_dir/<name>.urdf`` and its meshes; returns the URDF path."""
    out_dir = Path(out_dir)
    meshes = write_meshes(out_dir)
    path = out_dir / f"{name}.urdf"
    path.write_text(build_urdf(meshes, accent_rgba=accent_rgba, name=name))
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ASSET_DIR, help="output folder")
    parser.add_argument("--accent", type=float, nargs=4, default=(0.15, 0.35, 0.85, 1.0), metavar="C",
                        help="accent colour RGBA in [0, 1]")
    parser.add_argument("--name", default="nao", help="robot name (and URDF file stem)")
    args = parser.parse_args(argv)
    print(write_urdf(args.out, tuple(args.accent), args.name))


if __name__ == "__main__":
    main()
