"""The key layout (robots.wire.topics): every kind's key parses back to that kind."""

import pytest

from robots.wire import topics


@pytest.mark.parametrize("kind", sorted(topics.TOPICS))
def test_every_key_parses_back(kind: str) -> None:
    robots = topics.ROBOTS if kind in topics.ROBOT_KINDS else (None,)
    for robot in robots:
        key = topics.key("lab-a", kind, robot)
        assert key.startswith("tandem/lab-a/")
        assert topics.parse("lab-a", key) == (kind, robot)
        assert topics.parse("lab-b", key) is None          # another pair's key is not ours


def test_bad_keys_and_names_are_refused() -> None:
    assert topics.parse("p", "tandem/p/robot/3/state") is None
    assert topics.parse("p", "tandem/p/server/nothing") is None
    assert topics.parse("p", "tandem/p/alive/server") is None
    with pytest.raises(ValueError, match="robot must be 1 or 2"):
        topics.key("p", "cmd", 3)
    with pytest.raises(ValueError, match="unknown message kind"):
        topics.key("p", "telemetry")
    with pytest.raises(ValueError, match="pair name"):
        topics.key("a/b", "diag")
    with pytest.raises(ValueError, match="role"):
        topics.alive_key("p", "x/y")
