"""Frozen dataclass instances made in one step: a 60 Hz tick builds a dozen, and a frozen
dataclass's ``__init__`` sets each field with its own ``object.__setattr__``."""

from __future__ import annotations

from typing import TypeVar

T = TypeVar("T")


def frozen(cls: type[T], **values: object) -> T:
    """``cls(**values)`` of a frozen dataclass without ``__post_init__``, given every field:
    the same object, its fields set in one ``__dict__`` update."""
    obj = object.__new__(cls)
    obj.__dict__.update(values)
    return obj
