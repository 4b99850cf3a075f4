"""``python -m bench NAME [flags]``: run one benchmark, as ``python bench/NAME.py [flags]`` would."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

from bench import benchmarks


def _usage(found: dict[str, str]) -> str:
    width = max(len(name) for name in found)
    lines = [
        "usage: python -m bench NAME [--mocap DIR] [--json] [--save] [flags of NAME]",
        "",
        "Runs one benchmark; `python -m bench NAME --help` lists its flags. Benchmarks:",
        *(f"  {name:<{width}}  {line}" for name, line in found.items()),
        "",
        "--save writes bench/results/NAME.json; python -m bench.docs makes docs/benchmarks.md from those.",
    ]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    found = benchmarks()
    if not argv or argv[0] in ("-h", "--help"):
        print(_usage(found))
        return 0
    name, rest = argv[0], argv[1:]
    if name not in found:
        print(f"python -m bench: no benchmark {name!r}\n\n{_usage(found)}", file=sys.stderr)
        return 2
    path = Path(__file__).resolve().parent / f"{name}.py"
    sys.argv = [str(path), *rest]
    runpy.run_path(str(path), run_name="__main__")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
