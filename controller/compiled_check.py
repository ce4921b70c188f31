"""The checked mode of the ahead-of-time kernels (``TANDEM_KERNELS=checked``, the test suite's):
each call's arguments checked against the kernel's signature as numba's JIT dispatcher checks
them, since the build's wrappers read an argument of another dtype, ndim, layout or kind as if
it were the signature's."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
from numba._dispatcher import compute_fingerprint
from numba.core import sigutils
from numba.core.registry import cpu_target
from numba.core.typing.typeof import Purpose


class Checked:
    """An ahead-of-time function behind the JIT's refusal: ``TypeError`` naming the kernel and
    the first argument whose type does not convert to the signature's (numba's conversion
    rules: the dtype and ndim, a C layout where the signature says ``::1``, a writable array
    where it does not say ``readonly``, a scalar of a convertible kind)."""

    def __init__(self, name: str, signature: str, func: Callable[..., Any]) -> None:
        self._name, self._func = name, func
        self._wanted = sigutils.normalize_signature(signature)[0]
        self._passed: set[tuple[bytes, ...]] = set()    # the arguments' type fingerprints that convert
        self.__doc__ = func.__doc__

    def __call__(self, *args: Any) -> Any:
        try:
            key = tuple(map(compute_fingerprint, args))
        except NotImplementedError:          # an argument without one: its type, every call
            key = None
        if key not in self._passed:
            self._check(args)
            if key is not None:
                self._passed.add(key)
        return self._func(*args)

    def _check(self, args: tuple[Any, ...]) -> None:
        """The arguments' types against the signature's; TypeError at the first that does not
        convert."""
        if len(args) != len(self._wanted):
            raise TypeError(f"{self._name}: {len(args)} arguments, its signature "
                            f"{self._wanted} takes {len(self._wanted)}")
        for i, (value, wanted) in enumerate(zip(args, self._wanted, strict=True)):
            try:
                got = numba.typeof(value, Purpose.argument)
            except ValueError:
                got = numba.types.pyobject
            if cpu_target.typing_context.can_convert(got, wanted) is None:
                raise TypeError(f"{self._name}: argument {i} is {got}, its signature wants "
                                f"{wanted}")
