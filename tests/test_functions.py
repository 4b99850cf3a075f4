"""No function of the project's packages is over 60 body lines (a Numba kernel excepted)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 60
#: Kernels compiled by Numba: one loop nest each, split only at a cost (``primitives/compiled.py``).
KERNELS = {("primitives/isomap/dijkstra.py", "_rows")}


def body_lines(source: list[str], node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines of the body holding code (not blank, not only a comment), the docstring left out."""
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]
    if not body:
        return 0
    last = max(n.end_lineno or n.lineno for n in body)
    return sum(1 for line in source[body[0].lineno - 1 : last] if line.strip() and not line.strip().startswith("#"))


def test_no_function_is_over_60_body_lines() -> None:
    long = []
    for package in ("primitives", "service", "models", "clients"):
        for path in sorted((ROOT / package).rglob("*.py")):
            source = path.read_text(encoding="utf-8").splitlines()
            for node in ast.walk(ast.parse("\n".join(source))):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    where = (str(path.relative_to(ROOT)), node.name)
                    if where not in KERNELS and body_lines(source, node) > LIMIT:
                        long.append((*where, body_lines(source, node)))
    assert not long, f"functions over {LIMIT} body lines: {long}"
