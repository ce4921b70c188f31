"""The Viser operator console of a pair (a client of the state stream): see :mod:`.app`.

``Console`` is imported on first use, so that commands importing a light module of this
package (``security`` for ``tandem serve``'s options) don't pay for Viser and trimesh.
"""

from __future__ import annotations

__all__ = ["Console"]


def __getattr__(name: str):
    if name == "Console":
        from server.console.app import Console
        return Console
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
