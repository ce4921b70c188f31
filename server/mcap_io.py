"""What a Tandem MCAP recording is: constants shared by the recorder and the replay, and the map
from a Zenoh key to its message kind. Imports no Zenoh (the replay must not hold a session)."""

from __future__ import annotations

PROFILE = "tandem"                     # MCAP header profile of our recordings
METADATA_NAME = "tandem"               # metadata record: pair, schema version, start time
STATS_NAME = "tandem.stats"            # metadata record written on close: counts and drops
SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
MCAP_MAGIC = b"\x89MCAP0\r\n"


def kind_of_key(pair: str, key: str) -> tuple[str, int | None] | None:
    """``(kind, robot)`` of a key under ``tandem/<pair>/`` (robot None for server topics), or
    None when the key is not one of the pair's message topics.

    ``robot/N/state`` → state, ``robot/N/cmd`` → cmd, ``server/{status,diag,params,goal,estop}``
    → that name, ``sim/ctl`` → simctl.
    """
    prefix = f"tandem/{pair}/"
    if not key.startswith(prefix):
        return None
    parts = key[len(prefix):].split("/")
    if len(parts) == 3 and parts[0] == "robot" and parts[1] in ("1", "2") \
            and parts[2] in ("state", "cmd"):
        return parts[2], int(parts[1])
    if len(parts) == 2 and parts[0] == "server" and parts[1] in (
            "status", "diag", "params", "goal", "estop"):
        return parts[1], None
    if parts == ["sim", "ctl"]:
        return "simctl", None
    return None
