"""Authorization: our one small policy (who may put and read which key of a pair), turned into
Zenoh's ``access_control`` block for the router. Default deny.

Identities are certificate common names ``<pair>/<role>`` (:mod:`server.net.keys`). Keys in
:data:`POLICY` are relative to ``tandem/<pair>/``:

=============  ===================================================  ========================
role           may put                                              may subscribe to
=============  ===================================================  ========================
server         robot/1|2/cmd, server/status, server/diag,           robot states, goal,
               server/world, server/path                            params, estop,
                                                                    world_edit
bridge-i       robot/i/state                                        robot/i/cmd, estop
sim            robot/1|2/state                                      robot cmds, estop, sim/ctl,
                                                                    world
console        server/goal, server/params, server/estop, sim/ctl,   robot states, world, path
               server/world_edit
recorder       (nothing)                                            every key of its pair's
                                                                    topic table, each by name
=============  ===================================================  ========================

Every identity known to the router may subscribe to every pair's status and diag, and watch
its own pair's liveliness (``alive/*``); each declares only its own liveliness token.

The router applies the rules on both flows of each client's link: a put *ingress* from the
sender's link, its delivery *egress* to each subscriber's link; a subscription declared ingress,
and passed egress to the publishers (so they know where to send). Each grant is therefore two
rules, one per flow, never one rule for both (which would let a publisher read or a reader put).

Every subscription grant is an exact key, never a wildcard, and so must every subscriber's key
expression be. Zenoh's access control allows a message when one of the subject's rule keys
*includes* the message's key expression. A subscription to ``tandem/P/**`` passes the
recorder's ingress rule if that rule grants ``**``, but no publisher's egress rule (which names
its exact keys) includes it, so no publisher hears of it, and a Zenoh client's publisher sends
only to subscribers it has heard of. The recorder then records only what another, exact
subscriber pulled through the router. :func:`access_control` refuses a wildcard grant.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from robots.wire.topics import ROBOT_KINDS, ROBOTS, TOPICS, check_pair, relative
from server.net.keys import ROLES, common_name


@dataclasses.dataclass(frozen=True)
class Grant:
    """What one role may do in its pair (keys relative to ``tandem/<pair>/``)."""
    put: tuple[str, ...] = ()
    subscribe: tuple[str, ...] = ()
    alive: str = ""                      # its liveliness token


_STATES = (relative("state", 1), relative("state", 2))
_CMDS = (relative("cmd", 1), relative("cmd", 2))
_OPERATOR = (relative("goal"), relative("params"), relative("estop"), relative("simctl"),
             relative("world_edit"))
_EVERY_TOPIC = tuple(relative(kind, robot) for kind in TOPICS
                     for robot in (ROBOTS if kind in ROBOT_KINDS else (None,)))
POLICY: dict[str, Grant] = {
    "server": Grant(put=(*_CMDS, relative("status"), relative("diag"), relative("world"),
                         relative("path")),
                    subscribe=(*_STATES, *_OPERATOR[:3], relative("world_edit")),
                    alive="alive/server"),
    **{f"bridge-{i}": Grant(put=(relative("state", i),),
                            subscribe=(relative("cmd", i), relative("estop")), alive=f"alive/bridge{i}")
       for i in (1, 2)},
    "sim": Grant(put=_STATES, subscribe=(*_CMDS, relative("estop"), relative("simctl"),
                                         relative("world")), alive="alive/sim"),
    "console": Grant(put=_OPERATOR, subscribe=(*_STATES, relative("world"), relative("path")),
                     alive="alive/console-$*"),
    "recorder": Grant(subscribe=_EVERY_TOPIC, alive="alive/recorder-$*"),
}
EVERYONE_SUBSCRIBE = (relative("status"), relative("diag"))
assert set(POLICY) == set(ROLES)

_IN, _OUT = "ingress", "egress"
_WATCH_IN = ("declare_liveliness_subscriber", "liveliness_query")
_WATCH_OUT = ("liveliness_token", "reply")


def _rule(rule_id: str, flow: str, messages: Sequence[str], keys: Sequence[str]) -> dict:
    return {"id": rule_id, "permission": "allow", "flows": [flow], "messages": list(messages),
            "key_exprs": list(keys)}


def _grant_rules(cn: str, pair: str, grant: Grant) -> list[dict]:
    """The allow rules of one identity: each grant once per flow."""
    def keys(rel: Sequence[str]) -> list[str]:
        return [f"tandem/{pair}/{k}" for k in rel]
    watch = keys(("alive/*",))
    rules = [_rule(f"{cn} watch in", _IN, _WATCH_IN, watch),
             _rule(f"{cn} watch out", _OUT, _WATCH_OUT, watch)]
    if grant.alive:
        rules.append(_rule(f"{cn} token", _IN, ["liveliness_token"], keys((grant.alive,))))
    if grant.put:
        rules += [_rule(f"{cn} put", _IN, ["put"], keys(grant.put)),
                  _rule(f"{cn} put interest", _OUT, ["declare_subscriber"], keys(grant.put))]
    if grant.subscribe:
        rules += [_rule(f"{cn} subscribe", _IN, ["declare_subscriber"], keys(grant.subscribe)),
                  _rule(f"{cn} receive", _OUT, ["put"], keys(grant.subscribe))]
    return rules


def access_control(pairs: Sequence[str], policy: dict[str, Grant] | None = None) -> dict[str, Any]:
    """Zenoh's ``access_control`` config block for ``pairs`` under ``policy`` (default
    :data:`POLICY`): default deny, one subject per identity ``<pair>/<role>``."""
    policy = POLICY if policy is None else policy
    if not pairs:
        raise ValueError("the access control needs at least one pair (--pair)")
    if len(set(pairs)) != len(pairs):
        raise ValueError(f"pairs repeated: {list(pairs)}")
    for role, grant in policy.items():
        wild = [k for k in grant.subscribe if "*" in k]
        if wild:
            raise ValueError(f"role {role!r}: subscription grant {wild} has a wildcard; name "
                             "each key (a wildcard subscription reaches no publisher through "
                             "the router)")
    rules: list[dict] = []
    subjects: list[dict] = []
    policies: list[dict] = []
    status = [f"tandem/{check_pair(p)}/{k}" for p in pairs for k in EVERYONE_SUBSCRIBE]
    rules += [_rule("everyone subscribe", _IN, ["declare_subscriber"], status),
              _rule("everyone receive", _OUT, ["put"], status)]
    for pair in pairs:
        for role, grant in policy.items():
            cn = common_name(pair, role)
            own = _grant_rules(cn, pair, grant)
            rules += own
            subjects.append({"id": cn, "cert_common_names": [cn]})
            policies.append({"id": cn, "subjects": [cn],
                             "rules": [r["id"] for r in own] + ["everyone subscribe",
                                                                "everyone receive"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}
