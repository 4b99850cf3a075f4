"""Numba kernels compiled on first use and cached on disk where Numba can write its cache.

Numba is imported only when a kernel is first needed, so a process that never calls one does
not load it. A kernel is compiled without the interpreter lock (``nogil``), so threads can
share it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["compile_kernel"]


def compile_kernel(function: Callable[..., Any]) -> Any:
    """``function`` compiled by Numba (``njit``, ``nogil``), loaded from Numba's cache when there.

    Where Numba finds no writeable place for its cache (a read-only installation without a
    writeable home), the kernel is compiled in this process instead, uncached.
    """
    import numba

    try:
        return numba.njit(cache=True, nogil=True)(function)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return numba.njit(nogil=True)(function)
