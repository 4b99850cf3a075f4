"""What every benchmark shares: its flags, where the motion capture is, and what it leaves behind.

Every benchmark takes ``--json`` (one JSON object printed last) and ``--save`` (that object also
written to ``bench/results/NAME.json`` with the commit, the date, the machine and the settings it
ran with; ``python -m bench.docs`` makes ``docs/benchmarks.md`` from those files). A benchmark
that reads the real motion capture takes ``--mocap DIR`` (also ``--data DIR``, where the bench
has no ``--data`` of its own), default ``$PRIMITIVES_MOCAP``, else ``../shared/mocap`` beside the
checkout.

    parser = harness.parser(__doc__, mocap=True)
    parser.add_argument(...)
    args = harness.parse(parser)
    ...
    harness.finish(args, report)
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

__all__ = ["MOCAP_ENV", "RESULTS", "RESULTS_ENV", "finish", "machine", "mocap", "parse", "parser", "result_record"]

#: The environment variable that names the motion-capture folder (the layout of ``shared/mocap``).
MOCAP_ENV = "PRIMITIVES_MOCAP"
ROOT = Path(__file__).resolve().parents[1]
#: Where ``--save`` writes, one file per benchmark (``$PRIMITIVES_BENCH_RESULTS`` instead, when set).
RESULTS = Path(__file__).resolve().parent / "results"
RESULTS_ENV = "PRIMITIVES_BENCH_RESULTS"
_DEFAULT_MOCAP = ROOT.parent / "shared" / "mocap"


def mocap() -> Path:
    """The motion-capture folder: ``$PRIMITIVES_MOCAP``, else ``../shared/mocap`` beside the checkout."""
    return Path(os.environ.get(MOCAP_ENV) or _DEFAULT_MOCAP)


def parser(doc: str | None, mocap: bool = False, data_alias: bool = True) -> argparse.ArgumentParser:
    """An argument parser with the shared flags, described by the first paragraph of ``doc``.

    Parameters
    ----------
    doc : str
        The benchmark's module docstring.
    mocap : bool, optional
        Whether the benchmark reads the motion capture (``--mocap DIR``).
    data_alias : bool, optional
        With ``mocap``: ``--data DIR`` as another name for ``--mocap DIR`` (not where the
        benchmark's own ``--data`` means something else).
    """
    first = (doc or "").strip().split("\n\n")[0].replace("\n", " ")
    made = argparse.ArgumentParser(description=first, formatter_class=argparse.RawDescriptionHelpFormatter)
    made.add_argument("--json", action="store_true", help="print one JSON object last")
    made.add_argument(
        "--save",
        action="store_true",
        help="also write that object to bench/results/NAME.json with the commit, date, machine and settings",
    )
    if mocap:
        names = ["--mocap", "--data"] if data_alias else ["--mocap"]
        made.add_argument(
            *names,
            dest="mocap",
            type=Path,
            default=None,
            metavar="DIR",
            help=f"the motion-capture folder (default ${MOCAP_ENV}, else ../shared/mocap beside the checkout)",
        )
    return made


def parse(made: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse the flags; a ``--mocap DIR`` given becomes the folder that :func:`mocap` names."""
    args = made.parse_args(argv)
    folder = getattr(args, "mocap", None)
    if folder is not None:
        os.environ[MOCAP_ENV] = str(folder)
    return args


def _git(*command: str) -> str:
    try:
        done = subprocess.run(["git", *command], cwd=ROOT, capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return ""
    return done.stdout.strip()


def machine() -> dict[str, object]:
    """What the benchmark ran on: processor, cores, memory, operating system, Python."""
    memory = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                memory = round(int(line.split()[1]) / 1024 / 1024, 1)
    except OSError:
        pass
    return {
        "processor": platform.processor() or platform.machine(),
        "cores": os.cpu_count(),
        "memory_gib": memory,
        "system": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
    }


def _settings(args: argparse.Namespace) -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in sorted(vars(args).items()):
        if key in ("json", "save", "mocap"):
            continue
        out[key] = value if isinstance(value, bool | int | float | str | list | type(None)) else str(value)
    return out


def result_record(name: str, args: argparse.Namespace, report: Mapping[str, object]) -> dict[str, object]:
    """The file ``--save`` writes: the report with where and how it was made."""
    commit = _git("rev-parse", "HEAD")
    dirty = bool(_git("status", "--porcelain", "--untracked-files=no"))
    return {
        "bench": name,
        "command": " ".join(["python -m bench", name, *sys.argv[1:]]).replace(" --save", ""),
        "commit": commit[:12] + ("+changes" if dirty and commit else ""),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine(),
        "settings": _settings(args),
        "report": dict(report),
    }


def finish(args: argparse.Namespace, report: Mapping[str, object], name: str | None = None) -> None:
    """Print the report as one JSON object last (``--json``) and write it (``--save``)."""
    bench = name or Path(sys.argv[0]).stem
    if args.save:
        folder = Path(os.environ.get(RESULTS_ENV) or RESULTS)
        folder.mkdir(parents=True, exist_ok=True)
        record = result_record(bench, args, report)
        path = folder / f"{bench}.json"
        path.write_text(json.dumps(record, indent=1, default=float) + "\n")
        print(f"wrote {path}", file=sys.stderr)
    if args.json:
        print(json.dumps(report, default=float))
