"""The ahead-of-time build of every compiled kernel (:mod:`controller.compiled`): one extension
module, compiled by ``numba.pycc`` from the kernels' Python source for this CPU, under ``build/``.

``numba.pycc`` is numba's own ahead-of-time compiler (marked "pending deprecation" by numba);
it compiles the same source with the same numba and LLVM as the JIT, so the two give the same
bits (``tests/test_compiled_kernels.py``). The build runs in numba's JIT mode
(``TANDEM_KERNELS=jit``): the kernels are then numba dispatchers, which pycc compiles calls to.
``robots.warm_up`` runs it when the manifest is not current.
"""

from __future__ import annotations

import ast
import fcntl
import importlib
import json
import os
import re
import sys
import tempfile
from pathlib import Path
from unittest import mock

from controller import compiled
from controller.compiled import BUILD_DIR, MANIFEST, ROOT

PACKAGES = ("controller", "robots")
BUILD_SOURCES = (Path(__file__), Path(__file__).with_name("kernel_unpickle.c"))   # the build's own


def kernel_files() -> list[Path]:
    """The project's modules that define kernels (they import :func:`controller.compiled.kernel`)."""
    return [path for pkg in PACKAGES for path in sorted((ROOT / pkg).rglob("*.py"))
            if re.search(r"^from controller\.compiled import kernel$", path.read_text(), re.M)]


def kernel_modules() -> list[str]:
    """The dotted names of :func:`kernel_files`."""
    return [".".join(p.relative_to(ROOT).with_suffix("").parts) for p in kernel_files()]


def current() -> bool:
    """Whether the build is current: its manifest's digest matches and it covers every kernel
    module (one added since the build is not in the manifest's sources)."""
    manifest = compiled.current_manifest()
    return manifest is not None and {str(p.relative_to(ROOT)) for p in kernel_files()} <= set(
        manifest["sources"])


def _sources(modules: list[str]) -> list[str]:
    """The files the kernels are compiled from: their modules and the project modules those
    import (constants are frozen into the compiled code), relative to the repository root."""
    files = set()
    for name in modules:
        path = Path(sys.modules[name].__file__)
        files.add(path)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [f"{node.module}.{a.name}" for a in node.names] + [node.module]
            else:
                continue
            files.update(Path(sys.modules[n].__file__) for n in names
                         if n.split(".")[0] in PACKAGES and n in sys.modules)
    return sorted(str(p.relative_to(ROOT)) for p in files)


def build() -> Path:
    """Compile every kernel with a signature into ``build/``'s extension and write the manifest
    that names it (atomically, last); returns the extension's path. Runs under numba's JIT mode."""
    import numba.pycc.compiler
    from numba.pycc import CC

    modules = kernel_modules()
    for name in modules:
        importlib.import_module(name)
    if compiled.build() is not None:
        raise RuntimeError(f"the build runs on numba's JIT ({compiled.MODE_ENV}=jit)")
    sources = sorted({*_sources(modules), *(str(p.relative_to(ROOT)) for p in BUILD_SOURCES)})
    digest = compiled.source_digest(sources)
    module = f"kernels_{digest[:16]}"
    class MemoCC(CC):
        """pycc with numba's unpickling of constants memoised (``kernel_unpickle.c``), as the
        JIT's is: the boxing of an array returned unpickles its type."""

        _mixin_sources = [*CC._mixin_sources, str(BUILD_SOURCES[1])]

        def _get_mixin_defines(self) -> list[tuple[str, object]]:
            return [*super()._get_mixin_defines(), ("numba_unpickle", "numba_unpickle_uncached")]

    cc = MemoCC(module)
    cc.target_cpu = "host"            # the JIT's code: this CPU's instructions
    for k in compiled.KERNELS:
        if k.signature is not None:
            cc.export(k.export_name, k.signature)(k.py_func)

    class ReleaseGilFlags(numba.pycc.compiler.Flags):
        """pycc's compile flags with the GIL released in the exported functions (``nogil``)."""

        def __init__(self, *copy_of: numba.pycc.compiler.Flags) -> None:
            super().__init__(*copy_of)
            self.release_gil = True

    BUILD_DIR.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory(dir=BUILD_DIR) as out, \
            mock.patch.object(numba.pycc.compiler, "Flags", ReleaseGilFlags):
        cc.output_dir = out           # then moved: a process may have the previous file mapped
        cc.compile()
        os.replace(Path(out) / cc.output_file, BUILD_DIR / cc.output_file)
    manifest = dict(module=module, file=cc.output_file, digest=digest, sources=sources)
    with tempfile.NamedTemporaryFile("w", dir=BUILD_DIR, delete=False) as f:
        json.dump(manifest, f, indent=1)
    os.chmod(f.name, 0o644)
    os.replace(f.name, MANIFEST)
    for old in BUILD_DIR.glob("kernels_*"):
        if old.name != cc.output_file:
            old.unlink()
    return BUILD_DIR / cc.output_file


def build_if_stale() -> bool:
    """:func:`build` unless the manifest is current (one process at a time); True if it built."""
    BUILD_DIR.mkdir(exist_ok=True)
    with open(BUILD_DIR / "kernels.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if current():
            return False
        build()
        return True
