"""The install step writes the packages' bytecode (robots.warm_up.byte_compile), so that a
process started with PYTHONDONTWRITEBYTECODE set does not compile every module from source."""

from __future__ import annotations

import importlib.util

from controller import compiled
from robots import warm_up


def test_each_package_gets_its_bytecode_and_a_broken_file_is_reported(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(compiled, "ROOT", tmp_path)
    for package in warm_up.PACKAGES:
        (tmp_path / package).mkdir()
        (tmp_path / package / "ok.py").write_text("X = 1\n")
    assert warm_up.byte_compile()
    for package in warm_up.PACKAGES:
        assert (tmp_path / package / importlib.util.cache_from_source("ok.py")).exists()
    (tmp_path / "robots" / "broken.py").write_text("def (:\n")
    assert not warm_up.byte_compile()


def test_the_install_wrote_the_project_s_bytecode() -> None:
    """``tests/conftest.py`` runs the install step before the suite: every module of the
    packages has a current ``.pyc``."""
    stale = []
    for package in warm_up.PACKAGES:
        for source in (compiled.ROOT / package).rglob("*.py"):
            pyc = source.parent / importlib.util.cache_from_source(source.name)
            if not pyc.exists() or pyc.stat().st_mtime < source.stat().st_mtime:
                stale.append(str(source.relative_to(compiled.ROOT)))
    assert not stale, stale
