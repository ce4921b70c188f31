"""The Viser operator console of a pair (a client of the state stream): see :mod:`.app`."""

from server.console.app import Console

__all__ = ["Console"]
