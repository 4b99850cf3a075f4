"""Numba kernels compiled on first use and cached on disk where Numba can write its cache.

Numba is imported only when a kernel is first needed, so a process that never calls one does
not load it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["compile_kernel", "kernel_of", "loaded"]

#: Every kernel made by :func:`compile_kernel` in this process, by its function's qualified name.
_made: dict[str, Any] = {}
#: The same kernels by function and ``release_gil``, so that a second call returns the first's.
_by_function: dict[tuple[Callable[..., Any], bool], Any] = {}


def compile_kernel(function: Callable[..., Any], release_gil: bool = True) -> Any:
    """``function`` compiled by Numba (``njit``), loaded from Numba's cache when there.

    Where Numba finds no writeable place for its cache (a read-only installation without a
    writeable home), the kernel is compiled in this process instead, uncached.

    ``release_gil``: the kernel runs without the interpreter lock (``nogil``), so that threads
    share long kernels. A kernel of microseconds on a latency path keeps the lock: giving it
    back and taking it again lets another thread run in between, for up to the interpreter's
    switch interval (5 ms).
    """
    import numba

    try:
        kernel = numba.njit(cache=True, nogil=release_gil)(function)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        kernel = numba.njit(nogil=release_gil)(function)
    _made[f"{function.__module__}.{function.__qualname__}"] = kernel
    return kernel


def kernel_of(function: Callable[..., Any], release_gil: bool = True) -> Any:
    """:func:`compile_kernel`'s kernel of ``function``, made once per process: a caller asks for
    it where it runs it, with no module state of its own."""
    made = _by_function.get((function, release_gil))
    if made is None:
        made = _by_function[(function, release_gil)] = compile_kernel(function, release_gil)
    return made


def loaded() -> dict[str, int]:
    """The kernels made in this process, each with how many signatures it has compiled or
    loaded from the cache so far (0: made, never called).

    A latency path checks with it that its warm-up left nothing to load: a kernel's first
    call compiles it or loads it from the cache (milliseconds, up to seconds uncached).
    """
    return {name: len(kernel.signatures) for name, kernel in _made.items()}
