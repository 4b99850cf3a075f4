"""The README's Python quickstart runs as written (a doctest), in a folder of its own."""

from __future__ import annotations

import doctest
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_readme_quickstart_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # it writes a motion and a vocabulary
    result = doctest.testfile(str(README), module_relative=False, optionflags=doctest.ELLIPSIS, verbose=False)
    assert result.attempted >= 8 and result.failed == 0
    assert (tmp_path / "synthetic.vocab").is_file()


def test_the_readme_is_for_users() -> None:
    text = README.read_text()
    assert len(text.splitlines()) <= 400
    assert "pip install -e . && primitives demo" in text and 'pip install -e ".[test]" && python -m pytest' in text
    for page in ("method", "evaluation", "service", "security", "ros2", "robot", "benchmarks"):
        assert f"docs/{page}.md" in text and (README.parent / "docs" / f"{page}.md").is_file()
