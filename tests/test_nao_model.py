"""The NAO URDF against the published facts (docs/nao-facts.md)."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy

from robots import nao_urdf
from robots.nao_joints import LOLA_JOINTS
from robots.nao_model import NaoModel, couple_hip_yaw_pitch, default_model

# (lower, upper, velocity) in rad, rad/s, transcribed from the facts table.
FACTS_LIMITS = {
    "HeadYaw": (-2.08567, 2.08567, 8.27), "HeadPitch": (-0.67195, 0.51487, 7.19),
    "LShoulderPitch": (-2.08567, 2.08567, 8.27), "RShoulderPitch": (-2.08567, 2.08567, 8.27),
    "LShoulderRoll": (-0.31416, 1.32645, 7.19), "RShoulderRoll": (-1.32645, 0.31416, 7.19),
    "LElbowYaw": (-2.08567, 2.08567, 8.27), "RElbowYaw": (-2.08567, 2.08567, 8.27),
    "LElbowRoll": (-1.54462, -0.03491, 7.19), "RElbowRoll": (0.03491, 1.54462, 7.19),
    "LWristYaw": (-1.82387, 1.82387, 24.6), "RWristYaw": (-1.82387, 1.82387, 24.6),
    "LHand": (0.0, 1.0, 8.33), "RHand": (0.0, 1.0, 8.33),
    "LHipYawPitch": (-1.14529, 0.74072, 4.16),
    "LHipRoll": (-0.37944, 0.79046, 4.16), "RHipRoll": (-0.79046, 0.37944, 4.16),
    "LHipPitch": (-1.53589, 0.48398, 6.40), "RHipPitch": (-1.53589, 0.48398, 6.40),
    "LKneePitch": (-0.09233, 2.11255, 6.40), "RKneePitch": (-0.09233, 2.11255, 6.40),
    "LAnklePitch": (-1.18944, 0.92258, 6.40), "RAnklePitch": (-1.1863, 0.93201, 6.40),
    "LAnkleRoll": (-0.39776, 0.76899, 4.16), "RAnkleRoll": (-0.76899, 0.39776, 4.16),
}
FACTS_MASSES = [1.04956, 0.07842, 0.60533] + 2 * [0.09304, 0.15777, 0.06483, 0.07761, 0.18533,
                                                    0.06981, 0.14053, 0.38968, 0.30142, 0.13416, 0.17184]


@pytest.fixture(scope="module")
def model() -> NaoModel:
    return default_model()


def test_lola_order_is_25_known_joints(model: NaoModel) -> None:
    assert len(LOLA_JOINTS) == 25 == len(set(LOLA_JOINTS))
    assert set(LOLA_JOINTS) == set(FACTS_LIMITS)
    assert model.urdf.joint_map["RHipYawPitch"].mimic.joint == "LHipYawPitch"


def test_total_mass_equals_table_sum(model: NaoModel) -> None:
    assert model.total_mass == pytest.approx(sum(FACTS_MASSES), abs=1e-9)
    assert model.total_mass == pytest.approx(5.31, abs=0.01)


def test_limits_equal_facts_table(model: NaoModel) -> None:
    for i, name in enumerate(model.joint_names):
        lower, upper, velocity = FACTS_LIMITS[name]
        assert model.limits.lower[i] == pytest.approx(lower, abs=1e-9), name
        assert model.limits.upper[i] == pytest.approx(upper, abs=1e-9), name
        assert model.limits.velocity[i] == pytest.approx(velocity, abs=1e-9), name
    r = model.urdf.joint_map["RHipYawPitch"].limit
    assert (r.lower, r.upper) == pytest.approx(FACTS_LIMITS["LHipYawPitch"][:2])


def test_hip_yaw_pitch_axes_are_inclined_45_deg(model: NaoModel) -> None:
    h = np.sqrt(0.5)
    np.testing.assert_allclose(model.urdf.joint_map["LHipYawPitch"].axis, [0, h, -h], atol=1e-6)
    np.testing.assert_allclose(model.urdf.joint_map["RHipYawPitch"].axis, [0, h, h], atol=1e-6)


def test_right_side_mirrors_left_com(model: NaoModel) -> None:
    links = {link.name: link for link in model.urdf.robot.links}
    for left, right in (("LThigh", "RThigh"), ("LShoulder", "RShoulder"), ("l_ankle", "r_ankle")):
        cl, cr = links[left].inertial.origin[:3, 3], links[right].inertial.origin[:3, 3]
        np.testing.assert_allclose(cr, cl * [1, -1, 1])
        assert cl[1] != 0.0


def test_inertias_are_physical(model: NaoModel) -> None:
    for link in model.urdf.robot.links:
        if link.inertial is None:
            continue
        eig = np.linalg.eigvalsh(link.inertial.inertia)
        assert np.all(eig > 0), link.name
        assert eig[0] + eig[1] >= eig[2] - 1e-12, link.name  # triangle inequality


def test_clamp_reports_clamped_joints(model: NaoModel) -> None:
    q = np.zeros(25)
    q[model.index("LKneePitch")] = 3.0
    q[model.index("HeadPitch")] = -1.0
    result = model.clamp_to_limits(q)
    assert set(result.clamped) == {"LKneePitch", "HeadPitch", "LElbowRoll", "RElbowRoll"}  # 0 is outside elbows
    assert result.q[model.index("LKneePitch")] == pytest.approx(2.11255)
    assert model.within_limits(result.q) and not model.within_limits(q)


def test_hip_yaw_pitch_coupling_left_wins(model: NaoModel) -> None:
    both = couple_hip_yaw_pitch({"LHipYawPitch": -0.2, "RHipYawPitch": 0.4})
    assert both["LHipYawPitch"] == both["RHipYawPitch"] == -0.2
    assert couple_hip_yaw_pitch({"RHipYawPitch": 0.3})["LHipYawPitch"] == 0.3
    q = model.to_vector({"RHipYawPitch": 0.3, "HeadYaw": 0.1})
    assert q[model.index("LHipYawPitch")] == 0.3 and q[model.index("HeadYaw")] == 0.1
    assert model.to_mapping(q)["RHipYawPitch"] == 0.3


def test_unknown_joint_and_bad_vectors_raise(model: NaoModel) -> None:
    with pytest.raises(ValueError, match="unknown NAO joint"):
        model.to_vector({"LKnee": 0.1})
    with pytest.raises(ValueError, match="25 joint angles"):
        model.clamp_to_limits(np.zeros(24))
    with pytest.raises(ValueError, match="non-finite"):
        model.clamp_to_limits(np.full(25, np.nan))


def test_generator_reproduces_committed_urdf(tmp_path) -> None:
    path = nao_urdf.write_urdf(tmp_path, accent_rgba=(0.9, 0.2, 0.1, 1.0))
    fresh = yourdfpy.URDF.load(str(path), load_meshes=True)
    committed = yourdfpy.URDF.load(str(nao_urdf.ASSET_DIR / "nao.urdf"), load_meshes=False,
                                   build_scene_graph=False)
    assert fresh.actuated_joint_names == committed.actuated_joint_names
    for name, joint in committed.joint_map.items():
        np.testing.assert_allclose(fresh.joint_map[name].origin, joint.origin)
    assert 'rgba="0.9 0.2 0.1 1"' in path.read_text()
    meshes = [g for g in fresh.scene.geometry.values()]
    assert len(meshes) >= 20 and all(m.is_watertight for m in meshes)


def test_meshes_are_in_link_frames() -> None:
    import trimesh

    foot = trimesh.load(nao_urdf.ASSET_DIR / "meshes" / "l_ankle.stl")
    lo, hi = foot.bounds
    np.testing.assert_allclose([lo[0], lo[1], lo[2], hi[0], hi[1]],
                               [-0.047, -0.038, -nao_urdf.FOOT_HEIGHT, 0.110, 0.050], atol=1e-6)
    right = trimesh.load(nao_urdf.ASSET_DIR / "meshes" / "r_ankle.stl")
    np.testing.assert_allclose(right.bounds[:, 1], [-0.050, 0.038], atol=1e-6)
