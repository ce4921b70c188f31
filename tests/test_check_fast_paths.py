"""The range and finiteness checks' float shortcuts decide as their general tests do."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller import compliance
from controller.params import check_range

_VALUES = (0.0, -0.0, 1.0, -1.0, 0.5, 1.0 + 1e-16, 1.0000000000000002, -1e-300, 5e-324,
           math.nan, -math.nan, math.inf, -math.inf, 1, 0, True, False, np.float64(0.5),
           np.float64(math.nan), np.float32(0.5), "0.5", None)
_RANGES = ((0.0, 1.0, False), (0.0, 1.0, True), (-1.0, 1.0, True), (-1.0, 1.0, False),
           (0.5, 0.5, False), (0.5, 0.5, True))


def _general_range(value: object, lo: float, hi: float, lo_open: bool) -> bool:
    """check_range's general test: True when it raises."""
    return isinstance(value, bool) or not isinstance(value, (int, float)) \
        or not math.isfinite(value) or value < lo or value > hi or (lo_open and value == lo)


@pytest.mark.parametrize(("lo", "hi", "lo_open"), _RANGES)
def test_check_range_raises_exactly_where_its_general_test_does(lo: float, hi: float,
                                                                lo_open: bool) -> None:
    for value in _VALUES:
        try:
            check_range("owner", "name", value, lo, hi, lo_open)
            raised = False
        except ValueError:
            raised = True
        assert raised == _general_range(value, lo, hi, lo_open), (value, lo, hi, lo_open)


def test_finite_gives_float_of_the_value_and_refuses_what_it_did() -> None:
    for value in _VALUES:
        general = isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value)
        if general:
            with pytest.raises(ValueError):
                compliance._finite("name", value)
            continue
        got = compliance._finite("name", value)
        assert type(got) is float and math.copysign(1.0, got) == math.copysign(1.0, value)
        assert got == float(value)
