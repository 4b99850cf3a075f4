"""A package's public names imported on first use (PEP 562), so that importing one submodule stays cheap."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_names"]


def lazy_names(
    package: str, namespace: dict[str, Any], public: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of ``package`` for names that live elsewhere.

    Parameters
    ----------
    package : str
        The package's name, for the error message.
    namespace : dict
        The package's ``globals()``: its own names, listed by ``dir`` beside the lazy ones.
    public : mapping of str to str
        Each lazy name and the module that defines it.

    Examples
    --------
    >>> public = {"train": "primitives.training.trainer"}
    >>> __getattr__, __dir__ = lazy_names(__name__, globals(), public)  # doctest: +SKIP
    """

    def __getattr__(name: str) -> Any:
        module = public.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    def __dir__() -> list[str]:
        return sorted([*namespace, *public])

    return __getattr__, __dir__
