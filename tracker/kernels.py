"""What the compiled kernels share: they compile on first use, and each can give way to its numpy reference.

Every numba kernel in ``tracker/`` is built by a module's own function the first time it is needed
(``LazyKernels``: numba's import and cache load stay off a start that never calls it) and cached on disk
(``jit``). Every kernel keeps its numpy reference beside it; inside ``references()`` the depth step's
kernels call those instead, so a whole run can be held to the references' records and results
(``tests/test_pair_kernels.py``, ``benchmarks/kernel_parity.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

_reference = False


def use_reference() -> bool:
    """True inside :func:`references`: the kernels' front functions run their numpy references."""
    return _reference


@contextmanager
def references() -> Iterator[None]:
    """Run the numpy references instead of the compiled kernels while inside."""
    global _reference
    before, _reference = _reference, True
    try:
        yield
    finally:
        _reference = before


def jit() -> Callable[[Callable], Any]:
    """numba's ``njit`` as every kernel here is compiled: cached on disk, without the GIL, and ``x / 0`` giving
    inf or NaN as numpy does (not an exception)."""
    import numba  # noqa: PLC0415  (a required dependency, imported when a kernel is first needed)

    return numba.njit(cache=True, nogil=True, error_model="numpy")


class LazyKernels:
    """A module's kernels by name, built by ``build`` (a function returning ``{name: kernel}``) on first use."""

    def __init__(self, build: Callable[[], dict[str, Any]]) -> None:
        self._build = build
        self._kernels: dict[str, Any] | None = None

    def __getitem__(self, name: str) -> Any:
        if self._kernels is None:
            self._kernels = self._build()
        return self._kernels[name]
