"""Robot backends behind one interface (:class:`Backend`): ``mock``, ``lola``, ``naoqi``."""

from __future__ import annotations

from typing import Any

from robots.backends.base import Backend, BackendCapabilities, BackendError, SensorFrame, cop_from_fsr

BACKENDS = ("mock", "lola", "naoqi")


def make_backend(name: str, **options: Any) -> Backend:
    """Build a backend by name; ``options`` go to its constructor (e.g. ``socket_path``,
    ``url``). Imports lazily so ``qi`` is only needed for ``naoqi``."""
    if name == "mock":
        from robots.backends.mock import MockBackend
        return MockBackend(**options)
    if name == "lola":
        from robots.backends.lola import LolaBackend
        return LolaBackend(**options)
    if name == "naoqi":
        from robots.backends.naoqi import NaoqiBackend
        return NaoqiBackend(**options)
    raise ValueError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")


__all__ = ["BACKENDS", "Backend", "BackendCapabilities", "BackendError", "SensorFrame",
           "cop_from_fsr", "make_backend"]
