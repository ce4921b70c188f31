"""The one decorator of the project's compiled kernels, :func:`kernel`: the ahead-of-time build's
function when the build is current, else numba's JIT.

The install step (``python -m robots.warm_up``, :mod:`robots.kernel_build`) compiles every kernel
with a signature into one extension module (``numba.pycc``, the same numba compiler on the same
Python source, for this CPU) under ``build/``, beside a manifest naming the source files it was
built from and their digest with this CPU's identity (another CPU sees a stale build). A process
whose manifest digest matches the sources calls the extension's functions and never imports
numba; otherwise (no build, a stale one, or ``TANDEM_KERNELS=jit``, which the build itself runs
under so that pycc compiles the calls between kernels) every kernel is
``numba.njit(signature, cache=True, nogil=True)`` as before.
``TANDEM_KERNELS=checked`` (the test suite's) calls the build's functions behind a check of
their arguments against their signatures (:mod:`controller.compiled_check`), the JIT's refusal.

A kernel without a signature is a helper called from kernels; in the ahead-of-time mode one
called from Python (a test) is compiled by numba on its first call, its callees as well.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from collections.abc import Callable
from functools import cache
from importlib.util import find_spec, module_from_spec, spec_from_file_location
from pathlib import Path
from types import FunctionType, ModuleType
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

ROOT = Path(__file__).resolve().parents[1]
BUILD_DIR = ROOT / "build"
MANIFEST = BUILD_DIR / "kernels.json"
MODE_ENV = "TANDEM_KERNELS"
JIT, CHECKED = "jit", "checked"             # its values besides the default (unset)
JIT_OPTIONS = dict(cache=True, nogil=True)


class Kernel:
    """One decorated function: its Python source function, signature and exported name."""

    def __init__(self, py_func: FunctionType, signature: str | None) -> None:
        self.py_func = py_func
        self.signature = signature
        self.export_name = f"{py_func.__module__}.{py_func.__name__}".replace(".", "__")
        self._jitted: Callable[..., Any] | None = None

    def jitted(self) -> Callable[..., Any]:
        """numba's JIT dispatcher of this kernel, its kernel callees swapped for theirs."""
        if self._jitted is None:
            import numba

            f = self.py_func
            glob = dict(f.__globals__)
            for name in f.__code__.co_names:     # the kernels it calls
                callee = _KERNEL_OF.get(id(glob.get(name)))
                if callee is not None and callee is not self:
                    glob[name] = callee.jitted()
            copy = FunctionType(f.__code__, glob, f.__name__, f.__defaults__, f.__closure__)
            copy.__qualname__, copy.__module__, copy.__doc__ = f.__qualname__, f.__module__, f.__doc__
            self._jitted = _njit(numba, copy, self.signature)
        return self._jitted


class _Lazy:
    """A kernel absent from the ahead-of-time build, compiled by numba on its first call."""

    def __init__(self, k: Kernel) -> None:
        self._kernel = k
        self.__doc__ = k.py_func.__doc__

    def __call__(self, *args: Any) -> Any:
        return self._kernel.jitted()(*args)


KERNELS: list[Kernel] = []                   # every decorated function, in import order
_KERNEL_OF: dict[int, Kernel] = {}           # id of what the decorator returned -> its kernel


CPU_FIELDS = ("vendor_id", "cpu family", "model", "model name", "flags",          # x86's
              "CPU implementer", "CPU architecture", "CPU variant", "CPU part", "Features")  # ARM's


def cpu_identity() -> bytes:
    """This CPU's model and instruction-set extensions, which the build's code is for
    (``target_cpu='host'``): :data:`CPU_FIELDS` of ``/proc/cpuinfo``'s first processor, else
    the machine's architecture."""
    try:
        with open("/proc/cpuinfo") as f:
            first = f.read(1 << 16).split("\n\n", 1)[0]
    except OSError:
        return os.uname().machine.encode()
    return "\n".join(line for line in first.splitlines()
                     if line.split(":")[0].strip() in CPU_FIELDS).encode()


def source_digest(sources: list[str]) -> str:
    """SHA-256 of the Python tag, this CPU (:func:`cpu_identity`) and the named files (paths
    relative to the repository root)."""
    h = hashlib.sha256(sys.implementation.cache_tag.encode() + b"\0" + cpu_identity() + b"\0")
    for rel in sources:
        h.update(rel.encode() + b"\0" + (ROOT / rel).read_bytes() + b"\0")
    return h.hexdigest()


def current_manifest() -> dict[str, Any] | None:
    """The build's manifest when its digest matches the sources it names, else None."""
    try:
        manifest = json.loads(MANIFEST.read_text())
        return manifest if manifest["digest"] == source_digest(manifest["sources"]) else None
    except (OSError, ValueError, KeyError, TypeError):
        return None


@cache
def build() -> ModuleType | None:
    """The ahead-of-time extension this process uses (decided once, at the first kernel), or
    None: numba's JIT."""
    manifest = None if os.environ.get(MODE_ENV) == JIT else current_manifest()
    if manifest is None:
        return None
    try:
        spec = spec_from_file_location(manifest["module"], BUILD_DIR / manifest["file"])
        module = module_from_spec(spec)
        spec.loader.exec_module(module)
    except (ImportError, OSError):
        return None
    _load_blas_alone()
    return module


def _load_blas_alone() -> None:
    """The build's products reach BLAS and LAPACK as numba's code does, through
    ``scipy.linalg.cython_blas`` and ``cython_lapack`` (numpy's BLAS: the same bits), imported
    at their first product. Imported by name they first run all of ``scipy.linalg``'s
    ``__init__`` (0.24–0.26 s of a scenario's start-up here); loaded on their own, under the
    same names, 0.04 s. If that fails, the first product imports them as before."""
    if "scipy.linalg" in sys.modules:
        return
    try:
        scipy_spec = find_spec("scipy")
        linalg = Path(scipy_spec.origin).parent / "linalg"
        for name in ("cython_blas", "cython_lapack"):
            full = f"scipy.linalg.{name}"
            if full in sys.modules:
                continue
            path = next(linalg.glob(f"{name}.*.so"), None) or next(linalg.glob(f"{name}.*.pyd"))
            spec = spec_from_file_location(full, path)
            module = module_from_spec(spec)
            sys.modules[full] = module
            try:
                spec.loader.exec_module(module)
            except BaseException:
                del sys.modules[full]
                raise
    except Exception:      # noqa: BLE001 - an unusual scipy: imported the usual way instead
        return


def _njit(numba: ModuleType, py_func: FunctionType, signature: str | None) -> Callable[..., Any]:
    if signature is None:
        return numba.njit(**JIT_OPTIONS)(py_func)
    return numba.njit(signature, **JIT_OPTIONS)(py_func)


def kernel(signature: str | None = None) -> Callable[[F], F]:
    """Compile the decorated function: ``signature`` (numba's string form, e.g.
    ``"f8(f8[::1], i8)"``) for an entry point called from Python, none for a helper."""

    def decorate(py_func: F) -> F:
        k, ext = Kernel(py_func, signature), build()
        if ext is None:
            import numba

            bound = k._jitted = _njit(numba, py_func, signature)
        elif signature is not None and hasattr(ext, k.export_name):
            bound = getattr(ext, k.export_name)
            if os.environ.get(MODE_ENV) == CHECKED:
                from controller.compiled_check import Checked

                bound = Checked(f"{py_func.__module__}.{py_func.__qualname__}", signature, bound)
        else:
            bound = _Lazy(k)
        KERNELS.append(k)
        _KERNEL_OF[id(bound)] = k
        return bound

    return decorate
