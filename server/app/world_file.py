"""Reading a world file (issue 21's JSON form of :class:`controller.world.World`) at the edge."""

from __future__ import annotations

import json
from pathlib import Path

from controller.world import World, WorldError, parse_world

WORLDS_DIR = Path(__file__).resolve().parents[2] / "assets" / "worlds"
DEMO_ROOM = WORLDS_DIR / "demo_room.json"
CLUTTERED_ROOM = WORLDS_DIR / "cluttered_room.json"


def load_world(path: str | Path) -> World:
    """The world in the JSON file ``path``.

    Args:
        path: the file (metres, world frame).
    Returns:
        The validated :class:`World`.
    Raises:
        WorldError: naming the file and the failing field (or why it could not be read).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise WorldError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise WorldError(f"{path}: not JSON (line {exc.lineno}, column {exc.colno}: "
                         f"{exc.msg})") from None
    try:
        return parse_world(data)
    except WorldError as exc:
        raise WorldError(f"{path}: {exc}") from None
