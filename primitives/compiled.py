"""Numba kernels compiled on first use and cached on disk where Numba can write its cache.

Numba is imported only when a kernel is first needed, so a process that never calls one does
not load it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["compile_kernel"]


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
        return numba.njit(cache=True, nogil=release_gil)(function)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return numba.njit(nogil=release_gil)(function)
