"""The URDF arrays' on-disk cache (robots.nao_model): exactly what yourdfpy parses, invalidated by a
changed URDF, a corrupt file parsed again, a read-only folder tolerated, and no yourdfpy at a
warm start-up."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yourdfpy

from robots.kinematics import NaoKinematics
from robots.nao_joints import LOLA_JOINTS
from robots.nao_model import (
    URDF_PATH,
    NaoModel,
    UrdfArrays,
    cache_path,
    load_urdf_arrays,
    parse_urdf_arrays,
)

ROOT = Path(__file__).resolve().parents[1]


def _assert_same_arrays(a: UrdfArrays, b: UrdfArrays) -> None:
    for f in dataclasses.fields(UrdfArrays):
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert x.dtype.kind == y.dtype.kind and x.shape == y.shape, f.name
        np.testing.assert_array_equal(x, y, err_msg=f.name)     # bit for bit; NaN == NaN


def _cache_digest(path: Path) -> str:
    with np.load(path, allow_pickle=False) as z:
        return str(z["urdf_sha256"])


def test_cache_gives_exactly_the_parsed_arrays(tmp_path: Path) -> None:
    first = NaoModel(cache_dir=tmp_path)                      # a miss: parsed, then written
    assert [p.name for p in tmp_path.iterdir()] == [cache_path(URDF_PATH, tmp_path).name]
    cached = NaoModel(cache_dir=tmp_path)                     # a hit
    _assert_same_arrays(cached.arrays, parse_urdf_arrays(URDF_PATH.read_bytes()))
    _assert_same_arrays(cached.arrays, first.arrays)
    urdf = yourdfpy.URDF.load(str(URDF_PATH), load_meshes=False, build_scene_graph=False)
    for i, name in enumerate(LOLA_JOINTS):
        lim = urdf.joint_map[name].limit
        assert (cached.limits.lower[i], cached.limits.upper[i], cached.limits.velocity[i]) == \
            (lim.lower, lim.upper, lim.velocity), name
    assert cached.link_masses == {link.name: link.inertial.mass for link in urdf.robot.links
                                  if link.inertial is not None}
    for j, joint in enumerate(urdf.robot.joints):
        np.testing.assert_array_equal(cached.arrays.joint_origin[j], joint.origin)
    parsed_kin, cached_kin = NaoKinematics(NaoModel(cache_dir=None)), NaoKinematics(cached)
    assert parsed_kin.link_names == cached_kin.link_names
    for x, y in zip(parsed_kin.packed, cached_kin.packed):
        np.testing.assert_array_equal(x, y)


def test_a_hit_reads_the_file_not_the_urdf(tmp_path: Path) -> None:
    """A cache holding the URDF's digest is what the model uses (here one limit altered in it)."""
    NaoModel(cache_dir=tmp_path)
    path = cache_path(URDF_PATH, tmp_path)
    with np.load(path, allow_pickle=False) as z:
        content = {k: z[k] for k in z.files}
    row = list(content["joint_name"]).index("HeadYaw")
    content["joint_upper"] = content["joint_upper"].copy()
    content["joint_upper"][row] = 1.25
    np.savez(path, **content)
    assert NaoModel(cache_dir=tmp_path).limits.upper[LOLA_JOINTS.index("HeadYaw")] == 1.25
    assert NaoModel(cache_dir=None).limits.upper[LOLA_JOINTS.index("HeadYaw")] == 2.08567


def test_changed_urdf_invalidates_the_cache(tmp_path: Path) -> None:
    urdf, cache = tmp_path / "nao.urdf", tmp_path / "cache"
    shutil.copy(URDF_PATH, urdf)
    before = NaoModel(urdf, cache_dir=cache)
    digest = _cache_digest(cache_path(urdf, cache))
    old = '<limit lower="-0.67195" upper="0.51487" velocity="7.19"'         # HeadPitch's
    assert urdf.read_text().count(old) == 1
    urdf.write_text(urdf.read_text().replace(old, old.replace('upper="0.51487"', 'upper="0.4"')))
    after = NaoModel(urdf, cache_dir=cache)
    i = LOLA_JOINTS.index("HeadPitch")
    assert before.limits.upper[i] == 0.51487 and after.limits.upper[i] == 0.4
    assert _cache_digest(cache_path(urdf, cache)) != digest       # rewritten for the new content
    _assert_same_arrays(NaoModel(urdf, cache_dir=cache).arrays, parse_urdf_arrays(urdf.read_bytes()))
    assert sorted(p.name for p in cache.iterdir()) == [cache_path(urdf, cache).name]   # no temp left


def _garbage(path: Path) -> None:
    path.write_bytes(b"not an npz at all\x00\x01")


def _empty(path: Path) -> None:
    path.write_bytes(b"")


def _truncated(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _rewrite(path: Path, **changes) -> None:
    with np.load(path, allow_pickle=False) as z:
        content = {k: z[k] for k in z.files}
    content.update(changes)
    np.savez(path, **{k: v for k, v in content.items() if v is not None})


def _missing_array(path: Path) -> None:
    _rewrite(path, joint_axis=None)


def _wrong_shape(path: Path) -> None:
    _rewrite(path, joint_origin=np.zeros((3, 4, 4)))


def _non_finite(path: Path) -> None:
    with np.load(path, allow_pickle=False) as z:
        origin = z["joint_origin"].copy()
    origin[0, 0, 3] = np.nan
    _rewrite(path, joint_origin=origin)


def _other_format(path: Path) -> None:
    _rewrite(path, cache_format=np.int64(0))


@pytest.mark.parametrize("corrupt", [_garbage, _empty, _truncated, _missing_array, _wrong_shape,
                                     _non_finite, _other_format])
def test_corrupt_cache_falls_back_to_parsing(tmp_path: Path, corrupt) -> None:
    NaoModel(cache_dir=tmp_path)
    path = cache_path(URDF_PATH, tmp_path)
    corrupt(path)
    parsed = parse_urdf_arrays(URDF_PATH.read_bytes())
    _assert_same_arrays(NaoModel(cache_dir=tmp_path).arrays, parsed)
    _assert_same_arrays(load_urdf_arrays(URDF_PATH, tmp_path), parsed)    # and rewritten, valid


def test_unwritable_cache_folder_parses_each_time(tmp_path: Path) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    model = NaoModel(cache_dir=blocker / "cache")           # its parent is a file: mkdir fails
    _assert_same_arrays(model.arrays, parse_urdf_arrays(URDF_PATH.read_bytes()))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_urdf_without_a_joints_limits_is_refused(tmp_path: Path) -> None:
    urdf = tmp_path / "nao.urdf"
    text = URDF_PATH.read_text()
    limit = '<limit lower="-0.67195" upper="0.51487" velocity="7.19" effort="1.5"/>'
    assert text.count(limit) == 1
    urdf.write_text(text.replace(limit, '<limit upper="0.51487" velocity="7.19" effort="1.5"/>'))
    for _ in range(2):                                      # a miss, then a hit
        with pytest.raises(ValueError, match=r"no finite limits .*\['HeadPitch'\]"):
            NaoModel(urdf, cache_dir=tmp_path / "cache")


def test_urdf_is_parsed_lazily_and_warm_start_up_skips_yourdfpy() -> None:
    NaoModel()                                              # fills the shared cache if missing
    code = ("import sys\nfrom robots.kinematics import default_kinematics\n"
            "kin = default_kinematics()\n"
            "print('yourdfpy' in sys.modules, 'trimesh' in sys.modules)\n"
            "kin.model.urdf.joint_map\n"
            "print('yourdfpy' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False", "True"]
