"""The benchmarks as a package: listed, each answering --help, tiny runs ending in one JSON object."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bench import benchmarks
from bench.docs import load, render

ROOT = Path(__file__).resolve().parents[2]


def _run(*args: str, env: dict[str, str] | None = None, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=env, check=False
    )


def test_every_benchmark_is_listed_and_answers_help() -> None:
    found = benchmarks()
    scripts = {p.stem for p in (ROOT / "bench").glob("*.py") if "\ndef main(" in p.read_text()} - {"__main__", "docs"}
    assert set(found) == scripts and len(found) >= 20
    listing = _run("-m", "bench", "--help")
    assert listing.returncode == 0 and all(name in listing.stdout for name in found)
    # Every --help in one process (the imports are paid once), as `python -m bench NAME --help`.
    probe = (
        "import sys\nfrom bench.__main__ import main\ncodes = {}\n"
        f"for name in {sorted(found)!r}:\n"
        "    try:\n        main([name, '--help'])\n    except SystemExit as e:\n        codes[name] = e.code\n"
        "print(codes)\n"
    )
    done = _run("-c", probe)
    assert done.returncode == 0, done.stderr[-2000:]
    codes = eval(done.stdout.strip().splitlines()[-1])
    assert codes == dict.fromkeys(found, 0)
    assert "--json" in done.stdout and "--save" in done.stdout and "--mocap DIR" in done.stdout


def test_a_benchmark_without_its_data_says_where_it_looked(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere"
    done = _run("-m", "bench", "train_time", "--mocap", str(missing))
    assert done.returncode != 0 and str(missing) in done.stderr and "--mocap DIR" in done.stderr
    env = {**os.environ, "PRIMITIVES_MOCAP": str(missing)}
    done = _run("bench/decoders.py", env=env)
    assert done.returncode != 0 and str(missing) in done.stderr


@pytest.mark.parametrize(
    "argv",
    [
        ["library_paths", "--repeat", "1"],
        ["attacks", "--rounds", "2", "--batches", "6", "--per-kind", "2"],
        ["soak", "--malformed", "200", "--flood", "200", "--queries", "30", "--max-performers", "50"],
    ],
    ids=lambda argv: argv[0],
)
def test_a_tiny_run_prints_one_json_object_last_and_saves_it(argv: list[str], tmp_path: Path) -> None:
    env = {**os.environ, "PRIMITIVES_BENCH_RESULTS": str(tmp_path)}
    done = _run("-m", "bench", *argv, "--json", "--save", env=env)
    assert done.returncode == 0, (done.stdout[-2000:], done.stderr[-2000:])
    report = json.loads(done.stdout.strip().splitlines()[-1])
    saved = json.loads((tmp_path / f"{argv[0]}.json").read_text())
    assert saved["report"] == report and saved["bench"] == argv[0]
    assert saved["command"].startswith(f"python -m bench {argv[0]}") and "--save" not in saved["command"]
    assert saved["commit"] and saved["machine"]["cores"] and saved["settings"]
    assert f"## {argv[0]}" in render([saved])
    if argv[0] == "attacks":
        assert report["forge"]["forged_delivered"] == 0 and report["forge"]["own_delivered"] > 0
        assert report["types"]["all_schema"] and report["sigterm"]["uncounted"] == 0
        assert report["layouts"]["newcomer_accepted_after_s"] is not None


def test_the_benchmark_page_is_what_the_results_give() -> None:
    page = ROOT / "docs" / "benchmarks.md"
    assert load(), "no results in bench/results"
    assert page.read_text() == render(load()), "docs/benchmarks.md is stale: run python -m bench.docs"
    assert "python -m bench.docs" in page.read_text()
