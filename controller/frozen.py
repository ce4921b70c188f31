"""Frozen dataclass instances made in one step: a 60 Hz tick builds a dozen, and a frozen
dataclass's ``__init__`` sets each field with its own ``object.__setattr__``."""

from __future__ import annotations

from typing import TypeVar

T = TypeVar("T")
_new = object.__new__              # bound once: two attribute reads fewer per object
_set = object.__setattr__


def frozen(cls: type[T], **values: object) -> T:
    """``cls(**values)`` of a frozen dataclass without ``__post_init__``, given every field:
    the same object, the keywords' dict its ``__dict__`` (:func:`frozen_from`)."""
    return frozen_from(cls, values)


def frozen_from(cls: type[T], values: dict[str, object]) -> T:
    """:func:`frozen` of every field given as one dict made for it (a literal: the keywords'
    dict is not made, nor copied), which becomes the object's ``__dict__``."""
    obj = _new(cls)
    _set(obj, "__dict__", values)
    return obj
