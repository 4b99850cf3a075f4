"""The project's benchmarks: ``python -m bench NAME [--mocap DIR] [--json] [--save]``.

``python -m bench --help`` lists them; each module of this package with a ``main()`` is one,
also runnable as ``python bench/NAME.py``. The shared flags and the results files are
:mod:`bench.harness`'s; ``python -m bench.docs`` makes ``docs/benchmarks.md`` from the results.
"""

from __future__ import annotations

import ast
from pathlib import Path

__all__ = ["benchmarks"]

#: Modules of this package that are helpers, not benchmarks.
HELPERS = frozenset({"__init__", "__main__", "common", "docs", "harness", "loadgen", "peers"})


def benchmarks() -> dict[str, str]:
    """Every benchmark by name, with the first line of its docstring (read without importing it)."""
    out: dict[str, str] = {}
    for path in sorted(Path(__file__).resolve().parent.glob("*.py")):
        if path.stem in HELPERS:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        if not any(isinstance(node, ast.FunctionDef) and node.name == "main" for node in tree.body):
            continue
        doc = ast.get_docstring(tree) or ""
        out[path.stem] = doc.strip().splitlines()[0] if doc.strip() else ""
    return out
